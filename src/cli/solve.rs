//! `emtsim solve`: poses from measured voltages (paper eq. 4).
//!
//! With `--init`, each row is solved from its initial pose (with the retries of SPEC); when every
//! start from it fails, the row is solved as without `--init` and the better of the two kept. Without it,
//! each pose is found without knowing the truth: a coarse grid search over the search box in which
//! the axis at each grid point comes from linear least squares, then Levenberg–Marquardt from the
//! best candidates (see `sim::global_search`).

use super::common::progress_bar;
use crate::sim::csv_io::{read_poses, read_voltages, write_solves};
use crate::sim::global_search::{GlobalSearch, solve_from_guess};
use crate::sim::layout_file::load_layout;
use crate::sim::pose_solver::SolverOptions;
use crate::sim::{ForwardModel, SolveReport};
use anyhow::{Result, bail};
use glam::DVec3;
use rayon::prelude::*;
use std::path::PathBuf;

/// Options of `emtsim solve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The layout TOML file.
    #[arg(long, value_name = "FILE")]
    pub layout: PathBuf,
    /// Measured voltages (u1_v,…, one column per coil).
    #[arg(long, value_name = "FILE")]
    pub voltages: PathBuf,
    /// Initial poses, one per row of voltages (x_mm,y_mm,z_mm,phi_deg,theta_deg).
    #[arg(long, value_name = "FILE")]
    pub init: Option<PathBuf>,
    /// Output CSV (x_mm,y_mm,z_mm,phi_deg,theta_deg,residual_v,iterations,converged).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// A solve counts as converged when its RMS residual per channel is at most this (V).
    #[arg(long, default_value_t = 1e-4, value_name = "V")]
    pub residual_tol_v: f64,
    /// Search box without --init: xmin,xmax,ymin,ymax,zmin,zmax in mm.
    #[arg(
        long,
        value_name = "MM",
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "-300,300,-300,300,0,600"
    )]
    pub search_mm: Vec<f64>,
    /// Grid spacing of the search without --init, mm.
    #[arg(long, default_value_t = 30.0, value_name = "MM")]
    pub search_step_mm: f64,
}

/// Runs `emtsim solve`.
pub fn run(args: &Args) -> Result<()> {
    let layout = load_layout(&args.layout)?;
    let model = ForwardModel::new(&layout)?;
    let voltages = read_voltages(&args.voltages, model.n_coils())?;
    if !(args.residual_tol_v > 0.0 && args.residual_tol_v.is_finite()) {
        bail!(
            "--residual-tol-v: {} must be a positive number",
            args.residual_tol_v
        );
    }
    let options = SolverOptions {
        residual_tol_v: args.residual_tol_v,
        ..SolverOptions::default()
    };
    let b = &args.search_mm;
    if b.len() != 6
        || b.iter().any(|v| !v.is_finite())
        || b[0] >= b[1]
        || b[2] >= b[3]
        || b[4] >= b[5]
    {
        bail!("--search-mm: expected xmin,xmax,ymin,ymax,zmin,zmax with each min below its max");
    }
    if args.search_step_mm.is_nan() || args.search_step_mm <= 0.0 {
        bail!("--search-step-mm: {} must be positive", args.search_step_mm);
    }
    let search = GlobalSearch {
        min: DVec3::new(b[0], b[2], b[4]) * 1e-3,
        max: DVec3::new(b[1], b[3], b[5]) * 1e-3,
        step_m: args.search_step_mm * 1e-3,
        ..GlobalSearch::default()
    };
    let init = match &args.init {
        Some(path) => {
            let init = read_poses(path)?;
            if init.len() != voltages.len() {
                bail!(
                    "{}: {} poses, but {} has {} rows of voltages",
                    path.display(),
                    init.len(),
                    args.voltages.display(),
                    voltages.len()
                );
            }
            Some(init)
        }
        None => None,
    };
    let bar = progress_bar(voltages.len() as u64, "solve");
    // The lattices of the search depend only on the layout: prepared once for all rows, and only
    // built with --init when some row needs the fallback.
    let prepared = std::sync::OnceLock::new();
    let prepared = || prepared.get_or_init(|| search.prepare(&model));
    let reports: Vec<SolveReport> = match &init {
        Some(init) => voltages
            .par_iter()
            .zip(init)
            .map(|(u, p)| {
                bar.inc(1);
                solve_from_guess(&model, u, p, options, prepared)
            })
            .collect::<Result<_, _>>()?,
        None => {
            let prepared = prepared();
            voltages
                .par_iter()
                .map(|u| {
                    bar.inc(1);
                    prepared.solve(u, options)
                })
                .collect::<Result<_, _>>()?
        }
    };
    bar.finish_and_clear();
    write_solves(&args.out, &reports)?;
    Ok(())
}
