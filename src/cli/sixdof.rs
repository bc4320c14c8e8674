//! The 6-DOF branches of `forward`, `solve` and `accuracy` (taken when the layout's sensor has
//! `[[sensor.coil]]` tables), and `emtsim experiment roll`.
//!
//! Files: poses `x_mm,y_mm,z_mm,qw,qx,qy,qz`; voltages `u<c>_<i>_v` (sensor coil c, transmitter
//! i); solve output `x_mm,y_mm,z_mm,qw,qx,qy,qz,residual_v,iterations,converged,reason` (a
//! row that cannot be solved: empty numbers and its reason).

use super::common::{
    NoiseArgs, json_num, noise_label, print_json, progress_bar, progress_bar_bytes,
};
use super::solve::{stream_solves, unsolved_reason, warn_unsolved_reports};
use crate::experiments::roll_experiment::roll_experiment;
use crate::experiments::sixdof_accuracy::{
    Accuracy6Summary, accuracy6_with, poses6_of, write_accuracy6,
};
use crate::sim::csv_io::{push_fields, write_numeric_flat};
use crate::sim::csv_stream::stream_rows;
use crate::sim::error_metrics::Stats;
use crate::sim::global_search::{GlobalSearch, PreparedSearch};
use crate::sim::measurement_simulator::{Measured, MeasurementSimulator};
use crate::sim::pose_solver::SolverOptions;
use crate::sim::pose6::Pose6;
use crate::sim::pose6_csv::{
    SOLVE6_HEADER, pose6_columns, read_poses6, read_poses6_with_lines, read_voltage6_rows,
    solve6_fields, voltage6_header, write_solves6,
};
use crate::sim::pose6_solver::{Solve6Report, initial_pose_from_coils, solve6, solve6_from_guess};
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{ForwardModel, Layout, NoiseModel, SimError, TestVolume};
use anyhow::{Result, bail};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// `forward` with a 6-DOF sensor: the layout's true system (its distorters and `[electronics]`
/// chain, [`MeasurementSimulator::measure6_with`]), with the quadrature columns
/// `q<c>_<i>_v` after the in-phase ones where `quadrature`. Streamed block by block, as the
/// 5-DOF `forward`, where the poses file is plain and every pose can be measured
/// (`forward6_streamed`); otherwise read whole, with the error that names the line.
pub fn forward6(
    layout: &Layout,
    poses_path: &Path,
    noise: NoiseModel,
    seed: u64,
    out: &Path,
    quadrature: bool,
) -> Result<()> {
    let sim = MeasurementSimulator::new(layout, noise, seed)?;
    super::experiment_protocol::print_chain_warnings(&sim);
    let coils = &layout.sensor_coils;
    let m = sim.n_coils() * coils.len();
    let mut header = voltage6_header(coils.len(), sim.n_coils());
    if quadrature {
        header.extend(
            (1..=coils.len()).flat_map(|c| (1..=sim.n_coils()).map(move |i| format!("q{c}_{i}_v"))),
        );
    }
    let width = header.len();
    if forward6_streamed(&sim, coils, poses_path, out, &header, quadrature)? {
        return Ok(());
    }
    let poses = read_poses6_with_lines(poses_path)?;
    // Row-major in one buffer; the first pose that cannot be measured (the lowest line, whatever
    // the thread count) is the error.
    let mut values = vec![0.0; poses.len() * width];
    // Counted in steps of 64 poses, as the 5-DOF `forward`'s whole-file path.
    let bar = progress_bar(poses.len() as u64, "forward");
    let failed = values
        .par_chunks_mut(width)
        .zip(poses.par_iter())
        .enumerate()
        .inspect(|(j, _)| {
            if j % 64 == 63 {
                bar.inc(64);
            }
        })
        .map_init(
            || Measured::zeros(m),
            |meas, (j, (row, (line, pose)))| {
                measure6_row(&sim, coils, pose, j as u64, meas, row)
                    .err()
                    .map(|e| (*line, e))
            },
        )
        .flatten()
        .min_by_key(|(line, _)| *line);
    bar.finish_and_clear();
    if let Some((line, e)) = failed {
        return Err(match e {
            SimError::PoseOnCoil { coil, .. } => coil_on_transmitter(poses_path, line, coil),
            other => other,
        }
        .into());
    }
    write_numeric_flat(out, &header, &values)?;
    Ok(())
}

/// Sample `index` of the 6-DOF `forward` at `pose` into `row`: the `C·N` in-phase amplitudes, and
/// where `row` is twice as wide the quadrature ones after them (without them, the quadrature
/// noise is not drawn: the in-phase values are the same either way).
fn measure6_row(
    sim: &MeasurementSimulator,
    coils: &[SensorCoilPlacement],
    pose: &Pose6,
    index: u64,
    meas: &mut Measured,
    row: &mut [f64],
) -> std::result::Result<(), SimError> {
    let m = sim.n_coils() * coils.len();
    if row.len() == m {
        return sim.measure6_in_phase(sim.noise, sim.seed, coils, pose, index, row);
    }
    sim.measure6(coils, pose, index, meas)?;
    row[..m].copy_from_slice(&meas.in_phase);
    row[m..].copy_from_slice(&meas.quadrature);
    Ok(())
}

/// The error of a pose on `line` of the poses file `path` that puts a sensor coil at the centre
/// of transmitter `coil` (1-based).
fn coil_on_transmitter(path: &Path, line: usize, coil: usize) -> SimError {
    SimError::File {
        path: path.to_path_buf(),
        line,
        field: "x_mm,y_mm,z_mm".into(),
        reason: format!(
            "a sensor coil is at the centre of transmitter {coil}, where the dipole field is singular"
        ),
    }
}

/// The 6-DOF `forward` streamed ([`stream_rows`]), with a progress bar over the poses file's
/// bytes: the bytes of the whole-file path's [`write_numeric_flat`]. Returns `false`, having written nothing, where the
/// file is not plain, holds a value out of range or a zero quaternion, or a pose cannot be
/// measured: the whole-file path then reports it.
fn forward6_streamed(
    sim: &MeasurementSimulator,
    coils: &[SensorCoilPlacement],
    poses_path: &Path,
    out: &Path,
    header: &[String],
    quadrature: bool,
) -> Result<bool> {
    let m = sim.n_coils() * coils.len();
    let width = header.len();
    let (pose_header, pose_ranges) = pose6_columns();
    let input_bytes = std::fs::metadata(poses_path).map_or(0, |m| m.len());
    let bar = progress_bar_bytes(input_bytes, "forward");
    // The header line, which the stream reads before its blocks.
    bar.inc(pose_header.join(",").len() as u64 + 1);
    let streamed = stream_rows(
        (poses_path, &pose_header, &pose_ranges),
        None,
        out,
        header,
        |first, rows, _, out| {
            let mut u = vec![0.0; width];
            let mut meas = Measured::zeros(if quadrature { m } else { 0 });
            rows.chunks_exact(7).enumerate().all(|(k, r)| {
                let measured = <[f64; 7]>::try_from(r)
                    .ok()
                    .and_then(|r| Pose6::from_mm_quat(r).ok())
                    .is_some_and(|pose| {
                        measure6_row(sim, coils, &pose, (first + k) as u64, &mut meas, &mut u)
                            .is_ok()
                    });
                if !measured || !u.iter().all(|v| v.is_finite()) {
                    return false;
                }
                push_fields(out, &u);
                out.push(b'\n');
                true
            })
        },
        &|bytes| bar.inc(bytes),
    )?;
    bar.finish_and_clear();
    Ok(streamed)
}

/// `solve` with a 6-DOF sensor: from `--init` poses, or from the coils' 5-DOF solutions (the
/// global search of `solve` over `--search-mm` per coil).
pub fn solve6_cli(
    layout: &Layout,
    args: &super::solve::Args,
    search: &GlobalSearch,
    options: SolverOptions,
) -> Result<()> {
    let (voltages_path, init, out) = (&args.voltages, args.init.as_ref(), &args.out);
    let model = ForwardModel::new(layout)?;
    let coils = &layout.sensor_coils;
    // The lattices of the coils' search depend only on the layout: prepared once for all rows
    // and coils, and only when a row has no initial pose.
    let prepared = std::sync::OnceLock::new();
    let prepared = || prepared.get_or_init(|| search.prepare(&model));
    if solve6_streamed(args, &model, coils, &prepared, options)? {
        return Ok(());
    }
    // The whole-file path: every check names its file, line and field.
    let rows = read_voltage6_rows(voltages_path, coils.len(), model.n_coils())?;
    let voltages = rows.to_rows();
    let starts: Vec<Option<Pose6>> = match init {
        Some(path) => {
            let init = read_poses6(path)?;
            if init.len() != voltages.len() {
                bail!(
                    "{}: {} poses, but {} has {} rows of voltages",
                    path.display(),
                    init.len(),
                    voltages_path.display(),
                    voltages.len()
                );
            }
            init.into_iter().map(Some).collect()
        }
        None => vec![None; voltages.len()],
    };
    let bar = progress_bar(voltages.len() as u64, "solve");
    // A row that cannot be solved is written with its reason, and the others go on (as 5-DOF).
    let reports: Vec<Result<Solve6Report, String>> = voltages
        .par_iter()
        .zip(&starts)
        .map(|(u, start)| {
            bar.inc(1);
            solve6_row(&model, coils, u, start.as_ref(), prepared, options).map_err(unsolved_reason)
        })
        .collect();
    bar.finish_and_clear();
    write_solves6(out, &reports)?;
    warn_unsolved_reports(&reports, args, |j| rows.line(j));
    Ok(())
}

/// One row of the 6-DOF `solve`: from its initial pose (falling back on the coils' search where
/// no start from it converges, [`solve6_from_guess`]), or without one from the coils' 5-DOF
/// solutions.
fn solve6_row<'p, 'm: 'p>(
    model: &ForwardModel,
    coils: &[SensorCoilPlacement],
    u: &[f64],
    start: Option<&Pose6>,
    prepared: impl Fn() -> &'p PreparedSearch<'m>,
    options: SolverOptions,
) -> Result<Solve6Report, SimError> {
    match start {
        Some(p) => solve6_from_guess(model, coils, u, p, options, prepared),
        None => {
            let start = initial_pose_from_coils(model, coils, u, prepared(), options)?;
            solve6(model, coils, u, &start, options)
        }
    }
}

/// The 6-DOF `emtsim solve` streamed as the 5-DOF one is (`solve::solve_streamed`,
/// [`stream_rows`]): the voltages, and with `--init` the initial poses beside them, block
/// by block, so that no file is held whole; the bytes and the warning of the whole-file path,
/// a row that cannot be solved written with its reason. Returns `false`, having written
/// nothing, where the files are not plain, do not pair up, or hold a value out of range or a
/// zero quaternion: the whole-file path then reports the error.
fn solve6_streamed<'p, 'm: 'p>(
    args: &super::solve::Args,
    model: &ForwardModel,
    coils: &[SensorCoilPlacement],
    prepared: &(impl Fn() -> &'p PreparedSearch<'m> + Sync),
    options: SolverOptions,
) -> Result<bool> {
    let n = coils.len() * model.n_coils();
    let (pose_header, pose_ranges) = pose6_columns();
    stream_solves(
        args,
        &voltage6_header(coils.len(), model.n_coils()),
        (&pose_header, &pose_ranges),
        &SOLVE6_HEADER,
        |first, values, guesses, out, unsolved| {
            (0..values.len() / n).all(|k| {
                let u = &values[k * n..(k + 1) * n];
                let start = match args.init {
                    // A zero quaternion: the whole-file reader's error.
                    Some(_) => match <[f64; 7]>::try_from(&guesses[k * 7..(k + 1) * 7])
                        .ok()
                        .and_then(|row| Pose6::from_mm_quat(row).ok())
                    {
                        Some(p) => Some(p),
                        None => return false,
                    },
                    None => None,
                };
                let r = solve6_row(model, coils, u, start.as_ref(), prepared, options);
                unsolved.push_row(out, first + k, r.map(|r| solve6_fields(&r)))
            })
        },
    )
}

fn stats_json(s: &Stats) -> serde_json::Value {
    serde_json::json!({
        "mean": json_num(s.mean), "rms": json_num(s.rms), "max": json_num(s.max),
        "p95": json_num(s.p95), "median": json_num(s.median),
    })
}

/// `accuracy` with a 6-DOF sensor: the test volume's poses with a roll (`poses6_of`) or a 6-DOF
/// poses file; table or JSON; per-pose CSV.
pub fn accuracy6_cli(
    layout: &Layout,
    volume: Option<TestVolume>,
    poses_path: Option<&PathBuf>,
    noise: NoiseModel,
    seed: u64,
    csv: Option<&PathBuf>,
    json: bool,
) -> Result<()> {
    let start = std::time::Instant::now();
    let (lines, poses): (Vec<usize>, Vec<Pose6>) = match poses_path {
        Some(p) => read_poses6_with_lines(p)?.into_iter().unzip(),
        None => (
            Vec::new(),
            poses6_of(&volume.unwrap_or_else(TestVolume::paper)),
        ),
    };
    // A pose of a file with a sensor coil on a transmitter: its file and line, as the 5-DOF one.
    let sim = MeasurementSimulator::new(layout, noise, seed)?;
    super::experiment_protocol::print_chain_warnings(&sim);
    let results = accuracy6_with(layout, &sim, &poses).map_err(|e| match (e, poses_path) {
        (SimError::PoseOnCoil { pose, coil }, Some(path)) if pose < lines.len() => {
            coil_on_transmitter(path, lines[pose], coil)
        }
        (e, _) => e,
    })?;
    let summary = Accuracy6Summary::of(&results);
    if let Some(path) = csv {
        write_accuracy6(path, &results)?;
    }
    let elapsed = start.elapsed().as_secs_f64();
    if json {
        let mut v = serde_json::json!({
            "layout": layout.name,
            "sensor_coils": layout.sensor_coils.len(),
            "poses": poses.len(),
            "noise_dbw": sim.noise_dbw(),
            "seed": seed,
            "position_mm": stats_json(&summary.position_mm),
            "rotation_deg": stats_json(&summary.rotation_deg),
            "roll_deg": stats_json(&summary.roll_deg),
            "failed": summary.failed,
            "elapsed_s": elapsed,
        });
        if let Some(e) = sim.electronics_json() {
            v["electronics"] = e;
        }
        print_json(&super::common::with_model(v, layout))?;
    } else {
        println!(
            "layout {} — 6-DOF sensor of {} coils, {} poses, {}, seed {}",
            layout.name,
            layout.sensor_coils.len(),
            poses.len(),
            super::experiment_protocol::simulator_noise_label(&sim),
            seed
        );

        print!("{}", super::common::summary6_table(&summary));
        println!("failed solves: {}", summary.failed);
        println!("elapsed {elapsed:.3} s");
    }
    Ok(())
}

/// Options of `emtsim experiment roll`.
#[derive(clap::Args, Debug)]
pub struct RollArgs {
    /// The transmitters (`--preset`, default b, or `--layout`; a layout's sensor coils are
    /// replaced).
    #[command(flatten)]
    pub layout: super::common::OptionalLayoutSource,
    /// Angles between the two coils, degrees.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "5,10,20,45,90",
        value_name = "DEG"
    )]
    pub coil_angles: Vec<f64>,
    /// Noise on the voltages (default −100 dBW).
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// Noisy measurements per pose.
    #[arg(long, default_value_t = 20)]
    pub draws: usize,
    /// Use every k-th of the paper's 726 test poses (with the roll of `accuracy`).
    #[arg(long, default_value_t = 11, value_name = "K")]
    pub pose_stride: usize,
    /// Seed of the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object {"rows": [...]}.
    #[arg(long)]
    pub json: bool,
}

/// Runs `emtsim experiment roll`.
pub fn run_roll(args: &RollArgs) -> Result<()> {
    let layout = args.layout.load_or("b")?;
    super::common::note_coils_only(
        &layout,
        "experiment roll",
        "its Monte-Carlo is compared with the Cramér–Rao bound of white noise",
    );
    if args.pose_stride == 0 {
        bail!("--pose-stride: must be at least 1");
    }
    let noise = args.noise.model()?;
    let poses: Vec<Pose6> = poses6_of(&TestVolume::paper())
        .into_iter()
        .step_by(args.pose_stride)
        .collect();
    let rows = roll_experiment(
        &layout,
        &args.coil_angles,
        &poses,
        args.draws,
        noise,
        args.seed,
    )?;
    if args.json {
        let rows: Vec<serde_json::Value> = rows
            .iter()
            .map(|r| {
                serde_json::json!({
                    "coil_angle_deg": r.coil_angle_deg,
                    "roll_rms_deg": json_num(r.roll_rms_deg),
                    "roll_crlb_deg": json_num(r.roll_crlb_deg),
                    "roll_approx_deg": json_num(r.roll_approx_deg),
                    "rotation_rms_deg": json_num(r.rotation_rms_deg),
                    "position_rms_mm": json_num(r.position_rms_mm),
                    "failed": r.failed,
                    "solves": r.solves,
                })
            })
            .collect();
        print_json(
            &serde_json::json!({ "layout": layout.name, "poses": poses.len(),
            "draws": args.draws, "noise_dbw": noise.dbw(), "rows": rows }),
        )?;
    } else {
        println!(
            "roll error of a two-coil sensor, layout {}, {} poses × {} draws, {}",
            layout.name,
            poses.len(),
            args.draws,
            noise_label(noise)
        );
        println!(
            "{:>10}{:>14}{:>14}{:>16}{:>14}{:>12}{:>8}",
            "angle deg",
            "roll rms deg",
            "CRLB deg",
            "approx deg",
            "rot rms deg",
            "pos rms mm",
            "failed"
        );
        for r in &rows {
            println!(
                "{:>10}{:>14.5}{:>14.5}{:>16.5}{:>14.5}{:>12.4}{:>8}",
                r.coil_angle_deg,
                r.roll_rms_deg,
                r.roll_crlb_deg,
                r.roll_approx_deg,
                r.rotation_rms_deg,
                r.position_rms_mm,
                r.failed
            );
        }
        println!("approx: sigma_axis/(sqrt2 sin(alpha/2)), sigma_axis of one coil per component");
    }
    Ok(())
}
