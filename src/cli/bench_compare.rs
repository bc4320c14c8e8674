//! `emtsim bench --compare`: each fast path beside the code it replaced (issue 12), in one process
//! on the same data, so the ratios are measured side by side. The replaced code is kept here, in
//! its old form, only for this comparison.

use crate::sim::search_lattice::PreparedLattice;
use crate::sim::{AccuracySweep, ForwardModel, Layout};
use anyhow::Result;
use glam::{DMat3, DVec3};
use std::hint::black_box;
use std::io::Write;
use std::time::Instant;

/// Old and new seconds of each comparison.
pub struct Comparison {
    rows: Vec<(&'static str, f64, f64)>,
}

impl Comparison {
    /// `{"name": {"before_s": …, "after_s": …, "speedup": …}, …}`.
    pub fn json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for (name, old, new) in &self.rows {
            m.insert(
                name.to_string(),
                serde_json::json!({"before_s": old, "after_s": new, "speedup": old / new}),
            );
        }
        serde_json::Value::Object(m)
    }

    /// A text table.
    pub fn table(&self) -> String {
        let mut out =
            String::from("side by side (best of 3):        before      after   speedup\n");
        for (name, old, new) in &self.rows {
            out += &format!(
                "  {name:<30}{:>8.2} ms{:>8.2} ms{:>8.1}x\n",
                old * 1e3,
                new * 1e3,
                old / new
            );
        }
        out
    }
}

fn best_of_3(mut f: impl FnMut()) -> f64 {
    (0..3)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Runs the comparisons.
pub fn compare(
    layout: &Layout,
    sweep: &AccuracySweep,
    measured: &[Vec<f64>],
) -> Result<Comparison> {
    let model = ForwardModel::new(layout)?;
    let mut rows = Vec::new();

    // CSV writing: 10^6 rows of 8 voltages, into memory.
    let poses = super::bench::million_poses();
    let mut volts = vec![0.0; poses.len() * 8];
    for (u, p) in volts.chunks_mut(8).zip(&poses) {
        model.voltages(p, u)?;
    }
    let old = best_of_3(|| {
        let mut w = csv::WriterBuilder::new().from_writer(Vec::with_capacity(200 << 20));
        for r in volts.chunks(8) {
            w.write_record(r.iter().map(|v| format!("{v}"))).unwrap();
        }
        black_box(w.into_inner().unwrap());
    });
    let new = best_of_3(|| {
        black_box(crate::sim::csv_fast_path::format_rows(
            volts.len() / 8,
            |j, buf| {
                for (i, v) in volts[j * 8..(j + 1) * 8].iter().enumerate() {
                    if i > 0 {
                        buf.push(b',');
                    }
                    crate::sim::float_format::push_f64(buf, *v);
                }
            },
        ));
    });
    rows.push(("csv_write_1e6x8", old, new));

    // CSV reading: 10^6 poses from memory.
    let mut text = Vec::new();
    writeln!(text, "x_mm,y_mm,z_mm,phi_deg,theta_deg")?;
    for p in &poses {
        let [a, b, c, d, e] = p.to_mm_deg();
        writeln!(text, "{a},{b},{c},{d},{e}")?;
    }
    let header: Vec<String> = crate::sim::csv_io::POSES_HEADER
        .iter()
        .map(|s| s.to_string())
        .collect();
    let old = best_of_3(|| {
        let mut r = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(&text[..]);
        let mut rows = Vec::new();
        for rec in r.records() {
            let rec = rec.unwrap();
            let row: Vec<f64> = rec.iter().map(|f| f.parse().unwrap()).collect();
            rows.push(row);
        }
        black_box(rows);
    });
    let new = best_of_3(|| {
        black_box(crate::sim::csv_fast_path::parse_numeric(&text, &header));
    });
    rows.push(("csv_read_1e6x5", old, new));

    // The search's Cartesian grid (30 mm over the padded volume, 9261 points), scanned for 20
    // measurements: fields, MᵀM and angles recomputed at every point, against the precomputed
    // lattice (one thread each).
    let points: Vec<DVec3> = (0..21)
        .flat_map(|iz| {
            (0..21).flat_map(move |iy| {
                (0..21).map(move |ix| {
                    DVec3::new(-0.3, -0.3, 0.0) + DVec3::new(ix as f64, iy as f64, iz as f64) * 0.03
                })
            })
        })
        .collect();
    let lattice =
        PreparedLattice::new(&model, [21, 21, 21], false, points.iter().map(|p| Some(*p)));
    let mut fields = vec![DVec3::ZERO; 8];
    let old = best_of_3(|| {
        for u in measured.iter().take(20) {
            for p in &points {
                black_box(old_seed(&model, u, *p, &mut fields));
            }
        }
    });
    let mut costs = Vec::new();
    let new = best_of_3(|| {
        for u in measured.iter().take(20) {
            lattice.scan(u, &mut costs);
            black_box(&costs);
        }
    });
    rows.push(("search_grid_scan_x20", old, new));

    // The 726-pose sweep, all threads: chunks of 128 poses joined between chunks, against one loop.
    let n = sweep.len();
    let old = best_of_3(|| {
        let mut out = Vec::with_capacity(n);
        let mut start = 0;
        while start < n {
            let end = (start + 128).min(n);
            out.extend(sweep.run_range(start..end).unwrap());
            start = end;
        }
        black_box(crate::sim::SweepResult::from_poses(out));
    });
    let new = best_of_3(|| {
        black_box(sweep.run_summary_with_progress(|_, _| true).unwrap());
    });
    rows.push(("sweep_726_summary", old, new));
    Ok(Comparison { rows })
}

/// The search's seed at one point as it was computed before the lattices were precomputed.
fn old_seed(
    model: &ForwardModel,
    measured: &[f64],
    p: DVec3,
    fields: &mut [DVec3],
) -> Option<(crate::sim::Pose, f64)> {
    model.axis_gradients_at(p, fields).ok()?;
    let mut mtm = DMat3::ZERO;
    let mut mtu = DVec3::ZERO;
    for (f, m) in fields.iter().zip(measured) {
        mtm += DMat3::from_cols(*f * f.x, *f * f.y, *f * f.z);
        mtu += *f * *m;
    }
    if mtm.determinant().abs() < 1e-300 {
        return None;
    }
    let n = (mtm.inverse() * mtu).try_normalize()?;
    let cost: f64 = fields
        .iter()
        .zip(measured)
        .map(|(f, m)| (f.dot(n) - m) * (f.dot(n) - m))
        .sum();
    let (phi, theta) = crate::sim::direction::angles_from_axis(n)?;
    Some((crate::sim::Pose::new(p, phi, theta), cost))
}
