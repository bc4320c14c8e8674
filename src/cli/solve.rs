//! `emtsim solve`: poses from measured voltages (paper eq. 4).
//!
//! With `--init`, each row is solved from its initial pose (with the retries of docs/MODEL.md); when
//! every start from it fails, the row is solved as without `--init` and the better of the two kept.
//! Without it,
//! each pose is found without knowing the truth: a coarse grid search over the search box in which
//! the axis at each grid point comes from linear least squares, then Levenberg–Marquardt from the
//! best candidates (see `sim::global_search`).
//!
//! Files in the plain form emtsim writes are streamed block by block (`solve_streamed`), so a
//! run of any length holds a few blocks, not its files; any other file is read whole, with the
//! errors that name its line and field.

use super::common::{LayoutSource, progress_bar, progress_bar_bytes};
use crate::sim::Pose;
use crate::sim::csv_io::{
    SOLVE_HEADER, SolvedFields, pose_columns, push_solved_fields, push_unsolved_fields, read_poses,
    read_voltage_rows, solve_fields, solved_is_finite, voltage_header, write_solves,
};
use crate::sim::csv_stream::stream_rows;
use crate::sim::global_search::{GlobalSearch, PreparedSearch, solve_from_guess};
use crate::sim::pose_solver::SolverOptions;
use crate::sim::size_limits::SEARCH_GRID_POINTS;
use crate::sim::valid_range::{POSITION_MM, RESIDUAL_TOL_V, SEARCH_STEP_MM, VOLTAGE_V, ValidRange};
use crate::sim::{ForwardModel, SimError, SolveReport};
use anyhow::{Result, bail};
use glam::DVec3;
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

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
    let (search, options) = search_and_options(args)?;
    if !layout.sensor_coils.is_empty() {
        return super::sixdof::solve6_cli(&layout, args, &search, options);
    }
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
                solve_from_guess(&model, u, p, options, prepared).map_err(unsolved_reason)
            })
            .collect(),
        None => {
            let prepared = prepared();
            voltages()
                .map(|u| {
                    bar.inc(1);
                    prepared.solve(u, options).map_err(unsolved_reason)
                })
                .collect()
        }
    };
    bar.finish_and_clear();
    write_solves(&args.out, &reports)?;
    warn_unsolved_reports(&reports, args, |j| rows.line(j));
    Ok(())
}

/// The warning of [`warn_unsolved`] for the rows of `reports` that could not be solved, if any;
/// `line(j)` is the line of row `j` in the voltages file.
pub(super) fn warn_unsolved_reports<T>(
    reports: &[Result<T, String>],
    args: &Args,
    line: impl Fn(usize) -> usize,
) {
    let mut failed = reports
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.as_ref().err().map(|e| (i, e)));
    if let Some((row, reason)) = failed.next() {
        warn_unsolved(failed.count() + 1, reports.len(), args, line(row), reason);
    }
}

/// The search without `--init` and the solver's options of `args`, each checked against its
/// range (`--residual-tol-v`, `--search-mm`, `--search-step-mm`, the grid's size limit): 5- and
/// 6-DOF alike.
pub(super) fn search_and_options(args: &Args) -> Result<(GlobalSearch, SolverOptions)> {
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
    Ok((search, options))
}

/// Why a row could not be solved, for its row of the solves file: a row that cannot be solved
/// gives its reason, and the others go on.
pub(super) fn unsolved_reason(e: SimError) -> String {
    match e {
        SimError::PoseOnCoil { coil, .. } => format!(
            "the estimate reached the centre of coil {coil}, where the dipole field is singular"
        ),
        e => e.to_string(),
    }
}

/// The warning that `count` of `total` rows could not be solved, naming the first by its
/// 1-based `line` of the voltages file.
fn warn_unsolved(count: usize, total: usize, args: &Args, line: usize, reason: &str) {
    eprintln!(
        "emtsim: warning: {count} of {total} rows could not be solved and are written as not \
         converged with their reason (the first: {}:{line}: {reason})",
        args.voltages.display(),
    );
}

/// `emtsim solve` streamed ([`stream_rows`]): the voltages (and with `--init` the initial
/// poses beside them) read block by block, each block solved on a worker thread and written in
/// order, so that no file is held whole (10⁶ rows of 8 coils with `--init` held 234 MB). The
/// bytes and the warning are those of the whole-file path, rows that cannot be solved written
/// with their reason. Returns `false`, having written nothing, where the files are not in
/// emtsim's plain form, a value is out of range or the files' rows differ in number: the
/// whole-file path then reports the error.
fn solve_streamed<'p, 'm: 'p>(
    args: &Args,
    model: &ForwardModel,
    options: SolverOptions,
    prepared: impl Fn() -> &'p PreparedSearch<'m> + Sync,
) -> Result<bool> {
    let n = model.n_coils();
    let (pose_header, pose_ranges) = pose_columns();
    stream_solves(
        args,
        &voltage_header(n),
        (&pose_header, &pose_ranges),
        &SOLVE_HEADER,
        |first, values, guesses, out, unsolved| {
            let rows = values.len() / n;
            if args.init.is_some() {
                (0..rows).all(|k| {
                    let (u, p) = (&values[k * n..(k + 1) * n], &guesses[k * 5..(k + 1) * 5]);
                    let guess = Pose::from_mm_deg(p[0], p[1], p[2], p[3], p[4]);
                    let r = solve_from_guess(model, u, &guess, options, &prepared);
                    unsolved.push_row(out, first + k, r.map(|r| solve_fields(&r)))
                })
            } else {
                (0..rows).all(|k| {
                    let r = prepared().solve(&values[k * n..(k + 1) * n], options);
                    unsolved.push_row(out, first + k, r.map(|r| solve_fields(&r)))
                })
            }
        },
    )
}

/// A streamed `emtsim solve`, 5- or 6-DOF ([`stream_rows`]): the voltages (columns `voltages`,
/// each within [`VOLTAGE_V`]) and, with `--init`, the initial poses (`poses`: their header and
/// ranges) row for row beside them, into `--out` under `out_header`, with a progress bar over the
/// voltages file's bytes. `solve_rows(first, values, guesses, out, unsolved)` appends the rows
/// of a block (its first row's index, the voltages and the guesses row-major) through
/// [`UnsolvedRows::push_row`], `false` to give up; the rows that could not be solved are warned
/// of once the stream has finished. Returns `false`, having written nothing, where the stream
/// gave up: the whole-file path then reports the error.
pub(super) fn stream_solves<const N: usize>(
    args: &Args,
    voltages: &[String],
    poses: (&[String], &[&ValidRange]),
    out_header: &[&str; N],
    solve_rows: impl Fn(usize, &[f64], &[f64], &mut Vec<u8>, &UnsolvedRows) -> bool + Sync,
) -> Result<bool> {
    let voltage_ranges = vec![&VOLTAGE_V; voltages.len()];
    let header: Vec<String> = out_header.iter().map(|s| s.to_string()).collect();
    let input_bytes = std::fs::metadata(&args.voltages).map_or(0, |m| m.len());
    let bar = progress_bar_bytes(input_bytes, "solve");
    // The header line, which the stream reads before its blocks (plain: the columns and a `\n`).
    bar.inc(voltages.join(",").len() as u64 + 1);
    let unsolved = UnsolvedRows::default();
    let streamed = stream_rows(
        (&args.voltages, voltages, &voltage_ranges),
        args.init.as_deref().map(|p| (p, poses.0, poses.1)),
        &args.out,
        &header,
        |first, values, guesses, out| {
            unsolved.count(values.len() / voltages.len());
            solve_rows(first, values, guesses, out, &unsolved)
        },
        &|bytes| bar.inc(bytes),
    )?;
    bar.finish_and_clear();
    if streamed {
        unsolved.warn(args);
    }
    Ok(streamed)
}

/// The rows a streamed solve has seen and those it could not solve (how many, and the first:
/// its 0-based row and reason), for [`warn_unsolved`]; 5- and 6-DOF alike.
#[derive(Default)]
pub(super) struct UnsolvedRows {
    unsolved: Mutex<(usize, Option<(usize, String)>)>,
    total: AtomicUsize,
}

impl UnsolvedRows {
    /// Counts `rows` more rows seen.
    fn count(&self, rows: usize) {
        self.total.fetch_add(rows, Ordering::Relaxed);
    }

    /// Appends row `index` (0-based) of a solves file with its line end: the solved fields, or
    /// the row not solved with its reason (and counts it). `false`, with nothing appended, where
    /// a solved number is not finite: the whole-file path's error.
    pub(super) fn push_row<const N: usize>(
        &self,
        out: &mut Vec<u8>,
        index: usize,
        r: Result<SolvedFields<N>, SimError>,
    ) -> bool {
        match r {
            Ok(f) if solved_is_finite(&f) => push_solved_fields(out, &f),
            Ok(_) => return false,
            Err(e) => {
                let reason = unsolved_reason(e);
                push_unsolved_fields(out, N, &reason);
                if let Ok(mut u) = self.unsolved.lock() {
                    u.0 += 1;
                    if u.1.as_ref().is_none_or(|(first, _)| index < *first) {
                        u.1 = Some((index, reason));
                    }
                }
            }
        }
        out.push(b'\n');
        true
    }

    /// The warning of [`warn_unsolved`], if some row could not be solved.
    fn warn(self, args: &Args) {
        let (count, first) = self.unsolved.into_inner().unwrap_or_default();
        if let Some((row, reason)) = first {
            // A streamed file is plain: row `j` is on line `j + 2`.
            warn_unsolved(count, self.total.into_inner(), args, row + 2, &reason);
        }
    }
}
