//! `emtsim solve`: poses from measured voltages (paper eq. 4).
//!
//! With `--init`, each row is solved from its initial pose (with the retries of docs/MODEL.md); when
//! every start from it fails, the row is solved as without `--init` and the better of the two kept.
//! Without it,
//! each pose is found without knowing the truth: a coarse grid search over the search box in which
//! the axis at each grid point comes from linear least squares, then Levenberg–Marquardt from the
//! best candidates (see `sim::global_search`).

use super::common::progress_counter;
use super::common::{LayoutSource, progress_bar};
use crate::sim::Pose;
use crate::sim::csv_io::{
    SOLVE_HEADER, pose_columns, push_solve_fields, read_poses, read_voltage_rows, solve_is_finite,
    voltage_header, write_solves,
};
use crate::sim::csv_stream::stream_paired_rows;
use crate::sim::global_search::{GlobalSearch, PreparedSearch, solve_from_guess};
use crate::sim::pose_solver::SolverOptions;
use crate::sim::size_limits::SEARCH_GRID_POINTS;
use crate::sim::valid_range::VOLTAGE_V;
use crate::sim::valid_range::{POSITION_MM, RESIDUAL_TOL_V, SEARCH_STEP_MM};
use crate::sim::{ForwardModel, SimError, SolveReport};
use anyhow::{Result, bail};
use glam::DVec3;
use rayon::prelude::*;
use std::path::PathBuf;

/// Options of `emtsim solve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub layout: LayoutSource,
    /// Measured voltages (u1_v,…, one column per coil; for a 6-DOF sensor u1_1_v,…,u2_N_v:
    /// sensor coil, then transmitter).
    #[arg(long, value_name = "FILE")]
    pub voltages: PathBuf,
    /// Initial poses, one per row of voltages (x_mm,y_mm,z_mm,phi_deg,theta_deg; for a 6-DOF
    /// sensor x_mm,y_mm,z_mm,qw,qx,qy,qz).
    #[arg(long, value_name = "FILE")]
    pub init: Option<PathBuf>,
    /// Output CSV (x_mm,y_mm,z_mm,phi_deg,theta_deg,residual_v,iterations,converged,reason). A row
    /// that cannot be solved (no candidate pose, a pose on a coil) is written as not converged,
    /// with empty pose fields and the reason; the other rows are solved as usual.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// A solve counts as converged when its RMS residual per channel is at most this (V; valid
    /// 1e-15 to 10 V).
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
    /// Grid spacing of the search without --init, mm (valid 1 to 1000 mm; the grid may have at
    /// most 1 000 000 points).
    #[arg(long, default_value_t = 30.0, value_name = "MM")]
    pub search_step_mm: f64,
}

/// Runs `emtsim solve`.
pub fn run(args: &Args) -> Result<()> {
    super::output_path::check_output("--out", &args.out)?;
    let layout = args.layout.load()?;
    let model = ForwardModel::new(&layout)?;
    if !layout.sensor_coils.is_empty() {
        return super::sixdof::solve6_cli(&layout, args);
    }
    RESIDUAL_TOL_V.check_field("--residual-tol-v", args.residual_tol_v)?;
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
    SEARCH_STEP_MM.check_field("--search-step-mm", args.search_step_mm)?;
    if let Some(v) = b.iter().find(|v| POSITION_MM.check(**v).is_err()) {
        bail!("--search-mm: {v} mm is outside {}", POSITION_MM.describe());
    }
    let points: f64 = [(b[0], b[1]), (b[2], b[3]), (b[4], b[5])]
        .iter()
        .map(|(lo, hi)| ((hi - lo) / args.search_step_mm).floor() + 1.0)
        .product();
    SEARCH_GRID_POINTS.check_f64(points)?;
    let search = GlobalSearch {
        min: DVec3::new(b[0], b[2], b[4]) * 1e-3,
        max: DVec3::new(b[1], b[3], b[5]) * 1e-3,
        step_m: args.search_step_mm * 1e-3,
        ..GlobalSearch::default()
    };
    // The lattices of the search depend only on the layout: prepared once for all rows, and with
    // --init only when some row needs the fallback.
    let prepared = std::sync::OnceLock::new();
    let prepared = || prepared.get_or_init(|| search.prepare(&model));
    if solve_streamed(args, &model, options, prepared)? {
        return Ok(());
    }
    // The whole-file path: every check names its file, line and field; a row that cannot be
    // solved is written with its reason. Row-major in one buffer (a vector per row cost 10⁶
    // allocations for 10⁶ rows).
    let rows = read_voltage_rows(&args.voltages, model.n_coils())?;
    let voltages = || rows.values.par_chunks_exact(model.n_coils());
    let init = match &args.init {
        Some(path) => {
            let init = read_poses(path)?;
            if init.len() != rows.len() {
                bail!(
                    "{}: {} poses, but {} has {} rows of voltages",
                    path.display(),
                    init.len(),
                    args.voltages.display(),
                    rows.len()
                );
            }
            Some(init)
        }
        None => None,
    };
    let bar = progress_bar(rows.len() as u64, "solve");
    // A row that cannot be solved gives its reason; the others go on.
    let why = |e: SimError| match e {
        SimError::PoseOnCoil { coil, .. } => format!(
            "the estimate reached the centre of coil {coil}, where the dipole field is singular"
        ),
        e => e.to_string(),
    };
    let reports: Vec<Result<SolveReport, String>> = match &init {
        // The bar counts in steps of 64 rows here: one increment a solve of a few µs (an atomic
        // add on the bar's shared state) was 3.6 % of the run.
        Some(init) => voltages()
            .zip(init)
            .enumerate()
            .map(|(j, (u, p))| {
                if j % 64 == 63 {
                    bar.inc(64);
                }
                solve_from_guess(&model, u, p, options, prepared).map_err(why)
            })
            .collect(),
        None => {
            let prepared = prepared();
            voltages()
                .map(|u| {
                    bar.inc(1);
                    prepared.solve(u, options).map_err(why)
                })
                .collect()
        }
    };
    bar.finish_and_clear();
    write_solves(&args.out, &reports)?;
    let failed: Vec<(usize, &String)> = reports
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.as_ref().err().map(|e| (i, e)))
        .collect();
    if let Some((i, reason)) = failed.first() {
        eprintln!(
            "emtsim: warning: {} of {} rows could not be solved and are written as not converged \
             with their reason (the first: {}:{}: {reason})",
            failed.len(),
            reports.len(),
            args.voltages.display(),
            i + 2
        );
    }
    Ok(())
}

/// `emtsim solve` streamed ([`stream_paired_rows`]): the voltages (and with `--init` the initial
/// poses beside them) read block by block, each block solved on a worker thread and written in
/// order, so that no file is held whole (10⁶ rows of 8 coils with `--init` held 234 MB). The
/// bytes are those of the whole-file path. Returns `false`, having written nothing, where the
/// files are not in emtsim's plain form, a value is out of range, the files' rows differ in
/// number, or a row cannot be solved: the whole-file path then reports the error or writes the
/// row with its reason.
fn solve_streamed<'p, 'm: 'p>(
    args: &Args,
    model: &ForwardModel,
    options: SolverOptions,
    prepared: impl Fn() -> &'p PreparedSearch<'m> + Sync,
) -> Result<bool> {
    let n = model.n_coils();
    let voltage_ranges = vec![&VOLTAGE_V; n];
    let voltages = voltage_header(n);
    let (pose_header, pose_ranges) = pose_columns();
    let header: Vec<String> = SOLVE_HEADER.iter().map(|s| s.to_string()).collect();
    let bar = progress_counter("solve");
    let row = |out: &mut Vec<u8>, r: Result<SolveReport, SimError>| match r {
        Ok(r) if solve_is_finite(&r) => {
            push_solve_fields(out, &r);
            out.push(b'\n');
            true
        }
        _ => false,
    };
    let streamed = stream_paired_rows(
        (&args.voltages, &voltages, &voltage_ranges),
        args.init
            .as_deref()
            .map(|p| (p, pose_header.as_slice(), pose_ranges.as_slice())),
        &args.out,
        &header,
        |_, values, guesses, out| {
            let solved = if args.init.is_some() {
                values
                    .chunks_exact(n)
                    .zip(guesses.chunks_exact(5))
                    .all(|(u, p)| {
                        let guess = Pose::from_mm_deg(p[0], p[1], p[2], p[3], p[4]);
                        row(out, solve_from_guess(model, u, &guess, options, &prepared))
                    })
            } else {
                values.chunks_exact(n).all(|u| {
                    bar.inc(1);
                    row(out, prepared().solve(u, options))
                })
            };
            if args.init.is_some() {
                bar.inc((values.len() / n) as u64);
            }
            solved
        },
    )?;
    bar.finish_and_clear();
    Ok(streamed)
}
