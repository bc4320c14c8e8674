//! `emtsim accuracy`: the accuracy experiment of paper section 3.2 for one layout.

use super::common::{
    LayoutSource, NoiseArgs, parse_grid, print_json, progress_bar, summary_json, summary_table,
};
use crate::sim::csv_io::{read_poses_with_lines, write_accuracy};
use crate::sim::{AccuracySweep, SimError, TestVolume};
use anyhow::Result;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `emtsim accuracy`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub layout: LayoutSource,
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// Seed of the noise (one stream per pose).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// True poses from a CSV file (x_mm,y_mm,z_mm,phi_deg,theta_deg) instead of the paper's 726.
    #[arg(long, value_name = "FILE")]
    pub poses: Option<PathBuf>,
    /// A user grid instead of the paper's: xmin,xmax,xstep,ymin,ymax,ystep,zmin,zmax,zstep (mm);
    /// x varies fastest, and the orientation sweeps as in the paper (φ = θ = −180° + j·360°/n).
    #[arg(
        long,
        value_name = "MM",
        value_delimiter = ',',
        allow_hyphen_values = true,
        conflicts_with = "poses"
    )]
    pub grid: Option<Vec<f64>>,
    /// Write the per-pose report here.
    #[arg(long, value_name = "OUT")]
    pub csv: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `emtsim accuracy`.
pub fn run(args: &Args) -> Result<()> {
    let start = Instant::now();
    super::output_path::check_optional_output("--csv", args.csv.as_deref())?;
    let layout = args.layout.load()?;
    let noise = args.noise.model_for(&layout)?;
    if !layout.sensor_coils.is_empty() {
        let volume = match &args.grid {
            Some(g) => Some(TestVolume::grid_with_sweep("user grid", parse_grid(g)?)),
            None => None,
        };
        return super::sixdof::accuracy6_cli(
            &layout,
            volume,
            args.poses.as_ref(),
            noise,
            args.seed,
            args.csv.as_ref(),
            args.json,
        );
    }
    // The 1-based line of each pose of a --poses file, for an error about one pose.
    let mut lines = Vec::new();
    let sweep = match (&args.poses, &args.grid) {
        (Some(path), _) => {
            let (l, poses) = read_poses_with_lines(path)?.into_iter().unzip();
            lines = l;
            let volume = TestVolume::from_poses(&path.display().to_string(), poses);
            AccuracySweep::new(&layout, volume, noise, args.seed)?
        }
        // A grid's poses are computed as they are solved, not held (10⁶ poses: 40 MB less).
        (None, Some(g)) => AccuracySweep::over_grid(&layout, parse_grid(g)?, noise, args.seed)?,
        (None, None) => AccuracySweep::new(&layout, TestVolume::paper(), noise, args.seed)?,
    };
    let n = sweep.len();
    let bar = progress_bar(n as u64, "accuracy");
    let report = |done: usize, _| {
        bar.set_position(done as u64);
        true
    };
    let on_file = |e: SimError| match (e, &args.poses) {
        (SimError::PoseOnCoil { pose, coil }, Some(path)) if pose < lines.len() => SimError::File {
            path: path.clone(),
            line: lines[pose],
            field: "x_mm,y_mm,z_mm".into(),
            reason: format!(
                "the pose is at the centre of coil {coil}, where the dipole field is singular"
            ),
        },
        (e, _) => e,
    };
    // Without --csv only the summary is kept (24 bytes a pose, see `run_summary_with_progress`).
    let summary = match &args.csv {
        Some(path) => {
            let result = sweep.run_with_progress(report).map_err(on_file)?;
            bar.finish_and_clear();
            write_accuracy(path, &result.poses)?;
            result.summary
        }
        None => {
            let summary = sweep.run_summary_with_progress(report).map_err(on_file)?;
            bar.finish_and_clear();
            summary
        }
    };
    let elapsed = start.elapsed().as_secs_f64();
    let sim = sweep.simulator();
    super::experiment_protocol::print_chain_warnings(sim);
    if args.json {
        let mut v = super::common::with_model(
            summary_json(&layout.name, n, noise, args.seed, &summary, elapsed),
            &layout,
        );
        super::experiment_protocol::add_chain_json(&mut v, sim);
        print_json(&v)?;
    } else {
        println!(
            "layout {} — {} poses, {}, seed {}",
            layout.name,
            n,
            super::experiment_protocol::simulator_noise_label(sim),
            args.seed
        );
        if !layout.description.is_empty() {
            println!("{}", layout.description);
        }
        print!("{}", summary_table(&summary));
        println!("elapsed {elapsed:.3} s");
    }
    Ok(())
}
