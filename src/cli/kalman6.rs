//! `emtsim experiment kalman` with a 6-DOF sensor (a layout with `[[sensor.coil]]` tables): the
//! multiplicative filter of [`crate::experiments::kalman6_experiment`] on the paper's trajectory
//! with roll.

use super::common::{print_json, progress_bar};
use super::experiment::KalmanArgs;
use crate::experiments::constant_velocity_kalman::ProcessNoise;
use crate::experiments::kalman_experiment::MeasurementStd;
use crate::experiments::kalman6_experiment::{
    Kalman6Config, Kalman6Experiment, Rms6Errors, write_kalman6_csv,
};
use crate::sim::{Layout, NoiseModel};
use anyhow::Result;
use std::time::Instant;

/// Runs the 6-DOF Kalman experiment with the options of `experiment kalman` (checked by the
/// caller).
pub fn run_kalman6(
    args: &KalmanArgs,
    layout: &Layout,
    noise: NoiseModel,
    measurement_std: MeasurementStd,
    rate_hz: f64,
    start: Instant,
) -> Result<()> {
    let defaults = Kalman6Config::default();
    let deg_s2 = args
        .process_accel_deg_s2
        .unwrap_or_else(|| defaults.process_accel_std.angle_rad_s2.to_degrees());
    let config = Kalman6Config {
        process_accel_std: ProcessNoise {
            position_m_s2: args.process_accel_mm_s2 * 1e-3,
            angle_rad_s2: deg_s2.to_radians(),
        },
        measurement_std,
        dt_s: 1.0 / rate_hz,
        ..defaults
    };
    let trajectory = crate::experiments::kalman6_experiment::Trajectory6::paper_every(config.dt_s)
        .ok_or_else(|| anyhow::anyhow!("--rate-hz: {rate_hz} Hz is not a rate"))?;
    let mut exp = Kalman6Experiment::with_trajectory(layout, noise, args.seed, config, trajectory)?;
    let n = exp.trajectory().base.samples;
    let bar = progress_bar(n as u64, "kalman");
    let mut stepped = Ok(());
    while !exp.is_finished() {
        if let Err(e) = exp.step() {
            stepped = Err(e);
            break;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Err(e) = stepped {
        anyhow::bail!("the run stopped after {} samples: {e}", exp.samples().len());
    }
    let sim = exp.simulator().clone();
    super::experiment_protocol::print_chain_warnings(&sim);
    let result = exp.finish();
    if let Some(path) = &args.csv {
        write_kalman6_csv(path, &result)?;
    }
    if args.json {
        let mut v = super::common::with_model(result.to_json(), layout);
        super::experiment_protocol::add_chain_json(&mut v, &sim);
        return print_json(&v);
    }
    println!(
        "Kalman experiment (6-DOF sensor of {} coils): layout {}, {}, seed {}, {} samples at {} Hz",
        result.sensor_coils,
        layout.name,
        super::experiment_protocol::simulator_noise_label(&sim),
        args.seed,
        result.samples.len(),
        1.0 / config.dt_s
    );
    println!(
        "the paper's trajectory with the roll following the yaw; error-state filter on SO(3): \
         process noise {} mm/s², {} °/s²; measurement noise {}",
        args.process_accel_mm_s2,
        deg_s2,
        match measurement_std {
            MeasurementStd::FromNoiseLevel =>
                "from the noise level, sigma^2 (J^T J)^-1 per solve".to_string(),
            MeasurementStd::Fixed {
                position_m,
                angle_rad,
            } => format!(
                "fixed {} mm, {} deg",
                position_m * 1e3,
                angle_rad.to_degrees()
            ),
        }
    );
    println!(
        "{:<12}{:>18}{:>18}{:>18}",
        "RMS error", "position (mm)", "rotation (deg)", "roll (deg)"
    );
    let row = |name: &str, r: &Rms6Errors| {
        println!(
            "{name:<12}{:>18.3}{:>18.3}{:>18.3}",
            r.position_rms_mm, r.rotation_rms_deg, r.roll_rms_deg
        );
    };
    row("raw", &result.raw);
    row("filtered", &result.filtered);
    row("smoothed", &result.smoothed);
    println!("failed raw solves: {}", result.failed_solves);
    println!("elapsed {:.3} s", start.elapsed().as_secs_f64());
    Ok(())
}
