//! `emtsim calibrate`: estimate the transmitter coils' pose errors from measured data (paper
//! section 2.2), for a real system with a reference tracker or for simulated data.

use super::common::{LayoutSource, json_num, print_json, progress_bar};
use crate::experiments::calibration::{
    Calibration, CalibrationOptions, coil_errors, coil_measurements6, write_history_csv,
};
use crate::sim::csv_io::{read_poses, read_voltages};
use crate::sim::layout_file::{load_layout, save_layout};
use crate::sim::pose6_csv::{read_poses6, read_voltage6_rows};
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{Layout, Pose};
use anyhow::{Context, Result, anyhow, bail};
use serde_json::json;
use std::path::PathBuf;

/// Options of `emtsim calibrate`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "--preset or --layout gives the nominal layout, the starting point. With a 6-DOF \
layout ([[sensor.coil]] tables) the files are 6-DOF poses and voltages, and each sensor coil at each \
pose is one measurement of the transmitters at its world position and axis."
)]
pub struct Args {
    /// The nominal layout, the starting point.
    #[command(flatten)]
    pub layout: LayoutSource,
    /// The sensor poses from the reference system (x_mm,y_mm,z_mm,phi_deg,theta_deg; for a 6-DOF
    /// sensor x_mm,y_mm,z_mm,qw,qx,qy,qz).
    #[arg(long, value_name = "P.csv")]
    pub poses: PathBuf,
    /// The voltages measured at those poses, one row per pose (u1_v,…, one column per coil; for a
    /// 6-DOF sensor u1_1_v,…,u2_N_v).
    #[arg(long, value_name = "U.csv")]
    pub voltages: PathBuf,
    /// Write the calibrated layout here (TOML).
    #[arg(long, value_name = "CALIBRATED.toml")]
    pub out: PathBuf,
    /// Write the history per iteration (iteration,residual_v,coil_position_error_sum_mm,…).
    #[arg(long, value_name = "H.csv")]
    pub history: Option<PathBuf>,
    /// The true layout, when known (simulated data): adds the coil errors to the history and the
    /// summary.
    #[arg(long, value_name = "TRUE.toml")]
    pub truth: Option<PathBuf>,
    /// Most Levenberg–Marquardt iterations.
    #[arg(long, default_value_t = CalibrationOptions::default().max_iterations, value_name = "N")]
    pub max_iterations: usize,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// The measurements of `--poses` and `--voltages`: one per pose of a one-coil sensor, or, for a
/// 6-DOF sensor (6-DOF poses and voltages files), one per sensor coil and pose at the coil's
/// world pose ([`coil_measurements6`]); and the number of poses in the files.
fn read_measurements(args: &Args, nominal: &Layout) -> Result<(Vec<Pose>, Vec<Vec<f64>>, usize)> {
    let sensor_coils = nominal.sensor_coils.len();
    let n = nominal.coils.len();
    let count_error = |voltages: usize, poses: usize| {
        anyhow!(
            "{}: {voltages} rows of voltages, but {} has {poses} poses (one row per pose is needed)",
            args.voltages.display(),
            args.poses.display(),
        )
    };
    if sensor_coils == 0 {
        let poses = read_poses(&args.poses)?;
        let voltages = read_voltages(&args.voltages, n)?;
        if poses.len() != voltages.len() {
            return Err(count_error(voltages.len(), poses.len()));
        }
        let count = poses.len();
        return Ok((poses, voltages, count));
    }
    SensorCoilPlacement::check_all(&nominal.sensor_coils)?;
    let poses = read_poses6(&args.poses)?;
    let voltages = read_voltage6_rows(&args.voltages, sensor_coils, n)?.to_rows();
    if poses.len() != voltages.len() {
        return Err(count_error(voltages.len(), poses.len()));
    }
    let (p, u) = coil_measurements6(&nominal.sensor_coils, &poses, &voltages);
    Ok((p, u, poses.len()))
}

/// Runs `emtsim calibrate`.
pub fn run(args: &Args) -> Result<()> {
    super::output_path::check_output("--out", &args.out)?;
    super::output_path::check_optional_output("--history", args.history.as_deref())?;
    crate::sim::size_limits::ITERATIONS.check(args.max_iterations as u64)?;
    let nominal = args.layout.load()?;
    let truth = args.truth.as_deref().map(load_layout).transpose()?;
    if let (Some(t), Some(path)) = (&truth, &args.truth)
        && t.coils.len() != nominal.coils.len()
    {
        bail!(
            "{}: {} coils, but the nominal layout {} has {}",
            path.display(),
            t.coils.len(),
            args.layout.describe(),
            nominal.coils.len()
        );
    }
    let (poses, voltages, pose_count) = read_measurements(args, &nominal)?;
    if args.max_iterations == 0 {
        bail!("--max-iterations: must be at least 1");
    }
    let options = CalibrationOptions {
        max_iterations: args.max_iterations,
        ..CalibrationOptions::default()
    };
    let mut cal = Calibration::new(&nominal, &poses, &voltages, options)
        .with_context(|| format!("{} with {}", args.poses.display(), args.voltages.display()))?;
    if let Some(t) = &truth {
        cal = cal.with_truth(t);
    }
    let bar = progress_bar(args.max_iterations as u64, "calibrate");
    crate::experiments::run_steps(&mut cal, &crate::experiments::Cancel::new(), |_, p| {
        bar.set_position(p.done as u64)
    })?;
    bar.finish_and_clear();
    let mut calibrated = cal.current_layout();
    calibrated.name = format!("{}-calibrated", nominal.name);
    calibrated.description = format!(
        "{} — calibrated from {} poses ({} iterations, RMS residual {:.3e} V)",
        if nominal.description.is_empty() {
            &nominal.name
        } else {
            &nominal.description
        },
        pose_count,
        cal.iterations(),
        cal.residual_v()
    );
    save_layout(&calibrated, &args.out)?;
    if let Some(path) = &args.history {
        write_history_csv(path, cal.history())?;
    }
    let first = cal.history()[0];
    let shifts = cal.shifts();
    // The angle each coil's axis turned, degrees: at a pole (θ = 0° or 180°, coils 1 and 7 of
    // b) φ is undefined and its shift says nothing (b calibrated from its own voltages shifted
    // coil 1's φ by 65.5° and turned its axis by 0.0003°).
    let axis_turn_deg: Vec<f64> = nominal
        .coils
        .iter()
        .zip(&calibrated.coils)
        .map(|(a, b)| a.axis().angle_between(b.axis()).to_degrees())
        .collect();
    let errors = truth
        .as_ref()
        .map(|t| (coil_errors(&nominal, t), coil_errors(&calibrated, t)));
    if args.json {
        let max = |e: &[crate::experiments::calibration::CoilError], pos: bool| {
            e.iter()
                .map(|c| {
                    if pos {
                        c.position_mm
                    } else {
                        c.orientation_deg
                    }
                })
                .fold(0.0, f64::max)
        };
        let mut value = json!({
            "model": nominal.model_name(),
            "poses": pose_count,
            "sensor_coils": nominal.sensor_coils.len().max(1),
            "iterations": cal.iterations(),
            "converged": cal.converged(),
            "residual_v": {"before": json_num(first.residual_v), "after": json_num(cal.residual_v())},
            "shifts": shifts.iter().zip(&axis_turn_deg).map(|(s, turn)| json!({
                "dx_mm": s[0] * 1e3, "dy_mm": s[1] * 1e3, "dz_mm": s[2] * 1e3,
                "dphi_deg": s[3].to_degrees(), "dtheta_deg": s[4].to_degrees(),
                "daxis_deg": turn,
            })).collect::<Vec<_>>(),
        });
        if let Some((before, after)) = &errors {
            value["max_coil_position_error_mm"] =
                json!({"before": max(before, true), "after": max(after, true)});
            value["max_coil_orientation_error_deg"] =
                json!({"before": max(before, false), "after": max(after, false)});
        }
        print_json(&value)?;
    } else {
        let sensor = match nominal.sensor_coils.len() {
            0 => String::new(),
            c => format!(
                " of a {c}-coil 6-DOF sensor ({} coil measurements)",
                poses.len()
            ),
        };
        println!(
            "calibrated {} from {} poses{sensor}: {} iterations, {}",
            nominal.name,
            pose_count,
            cal.iterations(),
            if cal.converged() {
                "converged"
            } else {
                "NOT converged (iteration limit or no descent)"
            }
        );
        println!(
            "RMS residual per channel: {:.4e} V before, {:.4e} V after",
            first.residual_v,
            cal.residual_v()
        );
        let mut header = format!(
            "{:>5}{:>11}{:>11}{:>11}{:>12}{:>12}{:>12}",
            "coil", "dx_mm", "dy_mm", "dz_mm", "dphi_deg", "dtheta_deg", "daxis_deg"
        );
        if errors.is_some() {
            header += &format!("{:>14}{:>14}", "pos_err_mm", "axis_err_deg");
        }
        println!("{header}");
        for (i, s) in shifts.iter().enumerate() {
            let mut line = format!(
                "{:>5}{:>11.4}{:>11.4}{:>11.4}{:>12.4}{:>12.4}{:>12.4}",
                i + 1,
                s[0] * 1e3,
                s[1] * 1e3,
                s[2] * 1e3,
                s[3].to_degrees(),
                s[4].to_degrees(),
                axis_turn_deg[i]
            );
            if let Some((_, after)) = &errors {
                line += &format!(
                    "{:>14.3e}{:>14.3e}",
                    after[i].position_mm, after[i].orientation_deg
                );
            }
            println!("{line}");
        }
        println!("wrote {}", args.out.display());
    }
    if !cal.converged() {
        eprintln!(
            "emtsim: warning: the calibration did not converge (stopped after {} iterations)",
            cal.iterations()
        );
    }
    Ok(())
}
