use emtsim::sim::*;
fn main() {
    let t = std::time::Instant::now();
    for id in presets::preset_ids() {
        let l = presets::preset(id).unwrap();
        let s = AccuracySweep::new(&l, TestVolume::paper(), NoiseModel::Dbw(-100.0), 1).unwrap();
        let r = s.run().unwrap();
        let m: f64 = (0..726)
            .map(|j| s.measured(j).unwrap().iter().map(|u| u.abs()).sum::<f64>() / 8.0)
            .sum::<f64>()
            / 726.0;
        let (pp, po) = presets::paper_table3(id).unwrap();
        let it: usize = r.poses.iter().map(|p| p.solve.iterations).sum();
        println!(
            "{id}: pos mean {:.2} rms {:.2} max {:.2} p95 {:.2} | paper {:?} | ori mean {:.2} rms {:.2} max {:.2} p95 {:.2} axis mean {:.2} | paper {:?} failed {} mean|U| {:.1} mV it {}",
            r.summary.position_mm.mean,
            r.summary.position_mm.rms,
            r.summary.position_mm.max,
            r.summary.position_mm.p95,
            pp,
            r.summary.orientation_deg.mean,
            r.summary.orientation_deg.rms,
            r.summary.orientation_deg.max,
            r.summary.orientation_deg.p95,
            r.summary.axis_deg.mean,
            po,
            r.summary.failed,
            m * 1e3,
            it
        );
    }
    println!("{:?}", t.elapsed());
    for id in ["g", "h"] {
        let l = presets::preset(id).unwrap();
        let s = AccuracySweep::new(&l, TestVolume::paper(), NoiseModel::Dbw(-100.0), 1).unwrap();
        let r = s.run().unwrap();
        for (j, p) in r.poses.iter().enumerate() {
            if !p.solve.converged {
                println!(
                    "{id} {j} truth {:?} est {:?} res {:e} it {} starts {} err {:?}",
                    p.truth.to_mm_deg(),
                    p.solve.pose.to_mm_deg(),
                    p.solve.residual_v,
                    p.solve.iterations,
                    p.solve.starts,
                    p.errors
                );
            }
        }
    }
}
#[allow(dead_code)]
fn dbg_fail() {}
