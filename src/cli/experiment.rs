//! `emtsim experiment calibration|kalman`: the paper's calibration (sections 4.2, 5.2) and Kalman
//! (sections 4.3, 5.3) experiments, as docs/MODEL.md pins them down.

use super::common::{NoiseArgs, OptionalLayoutSource, noise_label, print_json, progress_bar};
use crate::experiments::calibration::write_history_csv;
use crate::experiments::calibration_experiment::{
    CalibrationExperiment, CalibrationExperimentConfig, CalibrationExperimentResult,
    PAPER_SAMPLE_COUNTS, TRACKING_NOISE_DBW,
};
use crate::experiments::constant_velocity_kalman::ProcessNoise;
use crate::experiments::kalman_experiment::{
    KalmanConfig, KalmanExperiment, MeasurementStd, RmsErrors, write_kalman_csv,
};
use anyhow::{Result, bail};
use std::path::PathBuf;
use std::time::Instant;

/// Options of `emtsim experiment`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Which experiment.
    #[command(subcommand)]
    pub which: Which,
}

/// The experiments.
#[derive(clap::Subcommand, Debug)]
pub enum Which {
    /// Calibration of the transmitter pose errors: a layout (the paper's b, or --preset /
    /// --layout) shifted by Table 2 × scale, calibrated from the 726 test poses (or a subset)
    /// measured without noise unless --noise-dbw is given, judged by tracking sweeps at
    /// −100 dBW.
    Calibration(CalibrationArgs),
    /// Kalman filtering of a tracked constant-velocity trajectory (100 samples at 1 Hz).
    Kalman(KalmanArgs),
    /// What a field model costs: voltages from the truth model (e.g. solenoid windings), solved
    /// with the model under test (e.g. the dipole) from the true pose.
    ModelMismatch(super::model_mismatch::Args),
    /// The roll error of a two-coil 6-DOF sensor against the angle between its coils, by
    /// Monte-Carlo beside the Cramér–Rao bound.
    Roll(super::sixdof::RollArgs),
    /// The standard accuracy protocol (Hummel et al. 2005): jitter, 50 mm grid distance errors,
    /// the 32-step rotation test, trueness and precision.
    Protocol(super::experiment_protocol::ProtocolArgs),
    /// Accuracy with metal near the tracker against without, its detection by the fit residual
    /// and the quadrature, and the error against the sensor–metal distance.
    Distortion(super::experiment_distortion::DistortionArgs),
}

/// Options of `emtsim experiment calibration`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "--preset or --layout gives the nominal layout (default: the paper's b). The true \
                  layout is it with coil i shifted by row i mod 8 of Table 2, times --scale; the \
                  layout's distorters and [electronics] are left out (the experiment isolates the \
                  coil pose errors). A 6-DOF sensor ([[sensor.coil]]) is calibrated from each of \
                  its coils at the 6-DOF test poses, and its tracking sweeps are 6-DOF solves."
)]
pub struct CalibrationArgs {
    #[command(flatten)]
    pub layout: OptionalLayoutSource,
    /// Factor on the Table 2 shifts (the paper uses 1, 10 and 100; valid 0 to 1000).
    #[arg(long, default_value_t = 1.0, value_name = "K")]
    pub scale: f64,
    /// Noise on the measured voltages (default: none). The tracking sweeps that judge the result
    /// always use −100 dBW.
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// How many of the 726 test poses to calibrate from, evenly spaced in index (pose ⌊k·726/N⌋).
    /// Several comma-separated counts run the sweep over samples, e.g. 50,100,200,400,726.
    #[arg(
        long,
        value_name = "N[,N…]",
        value_delimiter = ',',
        default_value = "726",
        conflicts_with = "sweep_samples"
    )]
    pub samples: Vec<usize>,
    /// The sweep over samples of the paper's Figure 8: 50,100,200,300,400,500,600,726.
    #[arg(long)]
    pub sweep_samples: bool,
    /// Seed of the measurement noise (the tracking sweeps use seed + 1).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the calibration history here (one run only).
    #[arg(long, value_name = "H.csv")]
    pub history: Option<PathBuf>,
    /// Print one JSON object: the run with the most samples, and with a sweep also `by_samples`,
    /// the array of every run.
    #[arg(long)]
    pub json: bool,
}

/// Options of `emtsim experiment kalman`.
#[derive(clap::Args, Debug)]
pub struct KalmanArgs {
    #[command(flatten)]
    pub layout: OptionalLayoutSource,
    /// Noise on the voltages (default −100 dBW).
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// Seed of the noise (one stream per sample).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Process noise: white acceleration std of x, y, z per interval, mm/s² (valid 0 to 1e6).
    #[arg(long, default_value_t = KalmanConfig::default().process_accel_std.position_m_s2 * 1e3, value_name = "MM_S2")]
    pub process_accel_mm_s2: f64,
    /// Process noise: white angular acceleration std per interval, °/s² (valid 0 to 1e6): of φ,
    /// θ for a 5-DOF sensor (default 0.01), of the rotation vector for a 6-DOF sensor (default
    /// 0.1: the paper's trajectory with roll turns its angular velocity by about 0.09 °/s²).
    #[arg(long, value_name = "DEG_S2")]
    pub process_accel_deg_s2: Option<f64>,
    /// A constant measurement std of x, y, z (mm) instead of the one derived from the noise level
    /// (σ²(JᵀJ)⁻¹ at each sample: 5-DOF at the filter's prediction, 6-DOF at the solve; valid
    /// 1e-6 to 10000 mm); give --measurement-std-deg with it.
    #[arg(long, value_name = "MM", requires = "measurement_std_deg")]
    pub measurement_std_mm: Option<f64>,
    /// A constant measurement std of φ, θ (degrees; valid 1e-6 to 360); give --measurement-std-mm
    /// with it.
    #[arg(long, value_name = "DEG", requires = "measurement_std_mm")]
    pub measurement_std_deg: Option<f64>,
    /// Write per sample the true, raw, filtered and smoothed poses and their errors here (a
    /// 6-DOF sensor: poses as x_mm,y_mm,z_mm,qw,qx,qy,qz, errors as position, rotation, roll).
    #[arg(long, value_name = "OUT")]
    pub csv: Option<PathBuf>,
    /// Samples per second along the paper's 100 s track (the paper: 1 Hz, 100 samples; valid
    /// 0.01 to 1000 Hz), or `chain`: the update rate of the layout's measurement chain
    /// (`[electronics]`: one demodulation window a sample). The filter's Δt is its inverse.
    #[arg(long, value_name = "HZ|chain", default_value = "1")]
    pub rate_hz: String,
    /// Print one JSON object {"samples", "rate_hz", "raw", "filtered", "smoothed"}.
    #[arg(long)]
    pub json: bool,
}

/// The samples per second of `--rate-hz` on `layout`: a number in its valid range, or `chain`,
/// the update rate of the layout's measurement chain. A rate above the chain's is allowed (each
/// sample is still one window) with a warning that no tracker with that chain delivers it.
pub fn kalman_rate_hz(value: &str, layout: &crate::sim::Layout) -> Result<f64> {
    let chain = crate::sim::measurement_chain::MeasurementChain::new(layout)?;
    let chain_rate = chain.as_ref().map(|c| c.update_rate_hz());
    let rate = if value.trim() == "chain" {
        chain_rate.ok_or_else(|| {
            anyhow::anyhow!(
                "--rate-hz: chain needs a layout with [electronics] (a measurement chain)"
            )
        })?
    } else {
        let r: f64 = value.trim().parse().map_err(|_| {
            anyhow::anyhow!("--rate-hz: {value:?} is neither a number of Hz nor `chain`")
        })?;
        crate::sim::valid_range::KALMAN_RATE_HZ.check_field("--rate-hz", r)?;
        r
    };
    if let Some(c) = chain_rate
        && rate > c * (1.0 + 1e-12)
    {
        eprintln!(
            "warning: --rate-hz {rate} is above the measurement chain's update rate {c:.6} Hz: \
             each sample is one window, but a tracker with this chain delivers at most {c:.6} Hz"
        );
    }
    Ok(rate)
}

/// Runs `emtsim experiment …`.
pub fn run(args: &Args) -> Result<()> {
    match &args.which {
        Which::Calibration(a) => run_calibration(a),
        Which::Kalman(a) => run_kalman(a),
        Which::ModelMismatch(a) => super::model_mismatch::run(a),
        Which::Roll(a) => super::sixdof::run_roll(a),
        Which::Protocol(a) => super::experiment_protocol::run(a),
        Which::Distortion(a) => super::experiment_distortion::run(a),
    }
}

fn run_calibration(args: &CalibrationArgs) -> Result<()> {
    super::output_path::check_optional_output("--history", args.history.as_deref())?;
    crate::sim::valid_range::CALIBRATION_SCALE.check_field("--scale", args.scale)?;
    let noise = args.noise.model_or(None)?;
    let samples: Vec<usize> = if args.sweep_samples {
        PAPER_SAMPLE_COUNTS.to_vec()
    } else {
        args.samples.clone()
    };
    if samples.is_empty() {
        bail!("--samples: give at least one count");
    }
    if let Some(&n) = samples.iter().find(|&&n| !(5..=726).contains(&n)) {
        bail!("--samples: {n} is outside 5 … 726 (the test poses)");
    }
    if args.history.is_some() && samples.len() > 1 {
        bail!("--history: only with a single --samples count");
    }
    let layout = args.layout.load_or("b")?;
    super::common::note_coils_only(
        &layout,
        "the calibration experiment",
        "it isolates the coil pose errors",
    );
    let start = Instant::now();
    let bar = progress_bar(samples.len() as u64, "calibration");
    let mut results = Vec::with_capacity(samples.len());
    for &n in &samples {
        let cfg = CalibrationExperimentConfig {
            scale: args.scale,
            noise,
            samples: n,
            seed: args.seed,
        };
        let mut exp = CalibrationExperiment::new(&layout, &cfg)?;
        crate::experiments::run_steps(&mut exp, &crate::experiments::Cancel::new(), |_, _| {})?;
        results.push(exp.finish()?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Some(path) = &args.history {
        write_history_csv(path, &results[0].history)?;
    }
    if args.json {
        let main = results
            .iter()
            .max_by_key(|r| r.config.samples)
            .expect("at least one run");
        let mut value = main.to_json();
        value["model"] = serde_json::json!(layout.model_name());
        if results.len() > 1 {
            value["by_samples"] = serde_json::Value::Array(
                results
                    .iter()
                    .map(CalibrationExperimentResult::to_json)
                    .collect(),
            );
        }
        print_json(&value)?;
        return Ok(());
    }
    let sensor = if layout.sensor_coils.is_empty() {
        String::new()
    } else {
        format!(" ({}-coil 6-DOF sensor)", layout.sensor_coils.len())
    };
    println!(
        "calibration experiment: {}{sensor}, Table 2 shifts x {}, measured with {}, seed {}",
        args.layout.describe_or("b"),
        args.scale,
        noise_label(noise),
        args.seed
    );
    println!(
        "coil errors: max over the {} coils (position |r_est - r_true|, orientation = angle between axes); \
         tracking: RMS position error over the 726 test poses at {TRACKING_NOISE_DBW} dBW, measured with the true layout",
        layout.coils.len()
    );
    println!(
        "{:>8}{:>6}{:>6} |{:>12}{:>12} |{:>12}{:>12} |{:>10}{:>10}{:>10}",
        "samples",
        "iter",
        "conv",
        "pos before",
        "pos after",
        "axis before",
        "axis after",
        "tr before",
        "tr after",
        "tr true"
    );
    println!("{:>20} |{:>24} |{:>24} |{:>30}", "", "mm", "deg", "mm");
    for r in &results {
        println!(
            "{:>8}{:>6}{:>6} |{:>12.4}{:>12.3e} |{:>12.4}{:>12.3e} |{:>10.3}{:>10.3}{:>10.3}",
            r.config.samples,
            r.iterations,
            if r.converged { "yes" } else { "no" },
            r.max_coil_position_error_mm.before,
            r.max_coil_position_error_mm.after,
            r.max_coil_orientation_error_deg.before,
            r.max_coil_orientation_error_deg.after,
            r.tracking_position_rms_mm.before,
            r.tracking_position_rms_mm.after,
            r.tracking_position_rms_mm.unshifted
        );
        if let Some(t) = &r.tracking_rotation_rms_deg {
            println!(
                "{:>20} |{:>50} |{:>10.3}{:>10.3}{:>10.3}  (6-DOF rotation RMS, deg)",
                "", "", t.before, t.after, t.unshifted
            );
        }
    }
    println!("elapsed {:.3} s", start.elapsed().as_secs_f64());
    Ok(())
}

fn run_kalman(args: &KalmanArgs) -> Result<()> {
    let start = Instant::now();
    super::output_path::check_optional_output("--csv", args.csv.as_deref())?;
    let layout = args.layout.load_or("b")?;
    // With `[electronics]` the layout's chain sets the noise (as in `accuracy`).
    let noise = args.noise.model_for(&layout)?;
    use crate::sim::valid_range::{
        MEASUREMENT_STD_DEG, MEASUREMENT_STD_MM, PROCESS_ACCEL_DEG_S2, PROCESS_ACCEL_MM_S2,
    };
    PROCESS_ACCEL_MM_S2.check_field("--process-accel-mm-s2", args.process_accel_mm_s2)?;
    if let Some(v) = args.process_accel_deg_s2 {
        PROCESS_ACCEL_DEG_S2.check_field("--process-accel-deg-s2", v)?;
    }
    let measurement_std = match (args.measurement_std_mm, args.measurement_std_deg) {
        (Some(mm), Some(deg)) => {
            MEASUREMENT_STD_MM.check_field("--measurement-std-mm", mm)?;
            MEASUREMENT_STD_DEG.check_field("--measurement-std-deg", deg)?;
            MeasurementStd::Fixed {
                position_m: mm * 1e-3,
                angle_rad: deg.to_radians(),
            }
        }
        _ => MeasurementStd::FromNoiseLevel,
    };
    let rate_hz = kalman_rate_hz(&args.rate_hz, &layout)?;
    if !layout.sensor_coils.is_empty() {
        return super::kalman6::run_kalman6(args, &layout, noise, measurement_std, rate_hz, start);
    }
    let process_accel_deg_s2 = args.process_accel_deg_s2.unwrap_or_else(|| {
        KalmanConfig::default()
            .process_accel_std
            .angle_rad_s2
            .to_degrees()
    });
    let config = KalmanConfig {
        process_accel_std: ProcessNoise {
            position_m_s2: args.process_accel_mm_s2 * 1e-3,
            angle_rad_s2: process_accel_deg_s2.to_radians(),
        },
        measurement_std,
        dt_s: 1.0 / rate_hz,
        ..KalmanConfig::default()
    };
    let trajectory = crate::experiments::kalman_experiment::Trajectory::paper_every(config.dt_s)
        .ok_or_else(|| anyhow::anyhow!("--rate-hz: {rate_hz} Hz is not a rate"))?;
    let mut exp = KalmanExperiment::with_trajectory(&layout, noise, args.seed, config, trajectory)?;
    let n = exp.trajectory().samples;
    let bar = progress_bar(n as u64, "kalman");
    let stepped =
        crate::experiments::run_steps(&mut exp, &crate::experiments::Cancel::new(), |_, _| {
            bar.inc(1)
        });
    bar.finish_and_clear();
    if let Some(e) = exp.error() {
        bail!("the run stopped after {} samples: {e}", exp.samples().len());
    }
    stepped?;
    let sim = exp.simulator().clone();
    super::experiment_protocol::print_chain_warnings(&sim);
    let result = exp.finish();
    if let Some(path) = &args.csv {
        write_kalman_csv(path, &result)?;
    }
    if args.json {
        let mut v = super::common::with_model(result.to_json(), &layout);
        super::experiment_protocol::add_chain_json(&mut v, &sim);
        return print_json(&v);
    }
    println!(
        "Kalman experiment: layout {}, {}, seed {}, {} samples at {} Hz",
        layout.name,
        super::experiment_protocol::simulator_noise_label(&sim),
        args.seed,
        result.samples.len(),
        1.0 / config.dt_s
    );
    println!(
        "constant-velocity filter: process noise {} mm/s², {} °/s²; measurement noise {}",
        args.process_accel_mm_s2,
        process_accel_deg_s2,
        match measurement_std {
            MeasurementStd::FromNoiseLevel =>
                "from the noise level, sigma^2 (J^T J)^-1 at each sample's prediction".to_string(),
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
        "{:<12}{:>18}{:>18}{:>24}",
        "RMS error", "position (mm)", "axis angle (deg)", "|dphi|+|dtheta| (deg)"
    );
    let row = |name: &str, r: &RmsErrors| {
        println!(
            "{name:<12}{:>18.3}{:>18.3}{:>24.3}",
            r.position_rms_mm, r.axis_rms_deg, r.orientation_rms_deg
        );
    };
    row("raw", &result.raw);
    row("filtered", &result.filtered);
    row("smoothed", &result.smoothed);
    if config.dt_s == 1.0 {
        println!(
            "paper: raw 5.28 mm / 5.51 deg, filtered 0.82 mm / 0.69 deg (orientation as |dphi|+|dtheta|)"
        );
    }
    println!(
        "note: |dphi|+|dtheta| is dominated by the samples where the true axis sits on a pole \
         (theta = 0 or 180 deg), where phi is undefined; the axis angle has no such trap"
    );
    println!("failed raw solves: {}", result.failed_solves);
    println!("elapsed {:.3} s", start.elapsed().as_secs_f64());
    Ok(())
}
