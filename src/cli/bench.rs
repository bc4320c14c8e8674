//! `emtsim bench`: the speed figures of the core, measured in-process.

use super::table3::table3;
use crate::sim::pose_solver::solve_with_retries;
use crate::sim::presets::preset;
use crate::sim::{AccuracySweep, ForwardModel, NoiseModel, TestVolume};
use anyhow::Result;
use std::hint::black_box;
use std::time::Instant;

/// Options of `emtsim bench`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs `emtsim bench`.
pub fn run(args: &Args) -> Result<()> {
    let layout = preset("b")?;
    let sweep = AccuracySweep::new(&layout, TestVolume::paper(), NoiseModel::Dbw(-100.0), 1)?;
    let model = ForwardModel::new(&layout)?;
    let measured: Vec<Vec<f64>> = (0..sweep.volume.len())
        .map(|j| sweep.measured(j))
        .collect::<Result<_, _>>()?;

    // One solve: the median over 5 passes of the 726 test poses, each timed per pose.
    let mut per_solve = Vec::new();
    for _ in 0..5 {
        for (j, u) in measured.iter().enumerate() {
            let t = Instant::now();
            black_box(solve_with_retries(
                &model,
                u,
                &sweep.volume.poses[j],
                sweep.options,
            )?);
            per_solve.push(t.elapsed().as_secs_f64());
        }
    }
    let solve_us = median(per_solve) * 1e6;

    // Field evaluations: one channel's voltage at one pose.
    let mut out = vec![0.0; model.n_coils()];
    let reps = 200;
    let t = Instant::now();
    for _ in 0..reps {
        for p in &sweep.volume.poses {
            model.voltages(p, &mut out)?;
            black_box(&out);
        }
    }
    let evals = (reps * sweep.volume.len() * model.n_coils()) as f64;
    let evals_per_s = evals / t.elapsed().as_secs_f64();

    let t = Instant::now();
    black_box(table3(1)?);
    let table3_s = t.elapsed().as_secs_f64();

    // `emtsim table3` as a user runs it: a new process, start-up included (median of 5).
    let exe = std::env::current_exe()?;
    let mut runs = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        let status = std::process::Command::new(&exe)
            .args(["table3", "--json"])
            .stdout(std::process::Stdio::null())
            .status()?;
        anyhow::ensure!(status.success(), "emtsim table3 failed: {status}");
        runs.push(t.elapsed().as_secs_f64());
    }
    let table3_process_s = median(runs);

    if args.json {
        super::common::print_json(&serde_json::json!({
            "solve_median_us": solve_us,
            "field_evaluations_per_s": evals_per_s,
            "table3_wall_s": table3_s,
            "table3_process_wall_s": table3_process_s,
            "threads": rayon::current_num_threads(),
        }))?;
    } else {
        println!("one solve (layout b, -100 dBW, median of 3630): {solve_us:.2} us");
        println!(
            "field evaluations (one channel at one pose):    {:.1} million/s",
            evals_per_s / 1e6
        );
        println!(
            "table3 (5808 solves, {} threads), in-process:   {:.1} ms",
            rayon::current_num_threads(),
            table3_s * 1e3
        );
        println!(
            "emtsim table3 as a new process (median of 5):  {:.1} ms",
            table3_process_s * 1e3
        );
    }
    Ok(())
}
