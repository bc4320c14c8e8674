//! `emtsim experiment protocol`: the standard accuracy protocol (Hummel et al. 2005) on a layout.

use super::common::OptionalLayoutSource;
use super::common::{NoiseArgs, noise_label, print_json, progress_bar};
use crate::experiments::accuracy_protocol::{AccuracyProtocol, ProtocolConfig, aurora};
use crate::sim::constants::PAPER_NOISE_DBW;
use crate::sim::measurement_simulator::MeasurementSimulator;
use anyhow::{Result, bail};
use std::time::Instant;

/// Options of `emtsim experiment protocol`.
#[derive(clap::Args, Debug)]
pub struct ProtocolArgs {
    #[command(flatten)]
    pub layout: OptionalLayoutSource,
    /// Noise on the voltages (default −100 dBW).
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// Seed of the noise (one stream per sample).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Solves per grid position and per rotation step.
    #[arg(long, default_value_t = 100, value_name = "N")]
    pub samples: usize,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// The noise of a run for people: the chain's update rate and white-noise σ, or the AWGN level.
pub fn simulator_noise_label(sim: &MeasurementSimulator) -> String {
    match sim.chain() {
        Some(c) => format!(
            "measurement chain (update rate {:.3} Hz, white-noise amplitude sigma {:.3e} V = AWGN at {:.2} dBW)",
            c.update_rate_hz(),
            c.amplitude_sigma_v(),
            sim.noise_dbw().unwrap_or(f64::NAN)
        ),
        None => noise_label(sim.noise),
    }
}

/// With a chain in use: `noise_dbw` (the AWGN level of its white-noise prediction) and
/// `"electronics": {"update_rate_hz", "amplitude_sigma_v"}` into the JSON summary `v`.
pub fn add_chain_json(v: &mut serde_json::Value, sim: &MeasurementSimulator) {
    if let Some(e) = sim.electronics_json() {
        v["noise_dbw"] = serde_json::json!(sim.noise_dbw());
        v["electronics"] = e;
    }
}

/// Prints the chain's warnings on stderr.
pub fn print_chain_warnings(sim: &MeasurementSimulator) {
    if let Some(c) = sim.chain() {
        for w in c.warnings() {
            eprintln!("warning: {w}");
        }
    }
}

/// Runs `emtsim experiment protocol`.
pub fn run(args: &ProtocolArgs) -> Result<()> {
    let start = Instant::now();
    let layout = args.layout.load_or("b")?;
    let is_preset = args.layout.layout.is_none();
    let noise = args.noise.model_for(&layout)?;
    if args.samples < 2 {
        bail!("--samples: {} is fewer than 2", args.samples);
    }
    let config = ProtocolConfig {
        samples: args.samples,
        ..ProtocolConfig::standard()
    };
    let simulator = MeasurementSimulator::new(&layout, noise, args.seed)?;
    print_chain_warnings(&simulator);
    let label = simulator_noise_label(&simulator);
    let mut protocol = AccuracyProtocol::new(&layout, simulator, config.clone())?;
    let bar = progress_bar(protocol.total_steps() as u64, "protocol");
    while let Some((done, _)) = protocol.step() {
        bar.set_position(done as u64);
    }
    bar.finish_and_clear();
    let result = protocol.finish()?;
    // A 6-DOF sensor: the rotation test of its full rotation, with the streams after the 5-DOF
    // protocol's.
    let rotation6 = if layout.sensor_coils.is_empty() {
        None
    } else {
        let first = (config.positions() + config.rotation_steps + 1) as u64 * config.samples as u64;
        Some(crate::experiments::protocol_rotation6::rotation_test6(
            &layout, noise, args.seed, first, &config,
        )?)
    };
    if args.json {
        let mut v = result.to_json();
        if let Some(r) = &rotation6 {
            v["rotation6"] = r.to_json();
        }
        return print_json(&v);
    }
    let c = &result.config;
    let comparable = is_preset && noise.dbw() == Some(PAPER_NOISE_DBW);
    println!(
        "accuracy protocol (Hummel et al. 2005): layout {}, {label}, seed {}",
        layout.name, args.seed
    );
    println!(
        "grid {}x{}x{} positions {} mm apart from ({}, {}, {}) mm, sensor axis phi {} deg theta {} deg, {} samples each; \
         rotation {} steps of {} deg about z at ({}, {}, {}) mm",
        c.grid_count[0],
        c.grid_count[1],
        c.grid_count[2],
        c.grid_step_m * 1e3,
        c.grid_min.x * 1e3,
        c.grid_min.y * 1e3,
        c.grid_min.z * 1e3,
        c.grid_axis.0.to_degrees(),
        c.grid_axis.1.to_degrees(),
        c.samples,
        c.rotation_steps,
        c.rotation_step_rad.to_degrees(),
        c.rotation_centre.x * 1e3,
        c.rotation_centre.y * 1e3,
        c.rotation_centre.z * 1e3,
    );
    let (jm, jx) = result.per_position_mm(|p| p.jitter_m);
    let (tm, tx) = result.per_position_mm(|p| p.trueness_m);
    let (pm, px) = result.per_position_mm(|p| p.precision_m);
    let d = result.distance_error_mm();
    let r = result.rotation_error_deg();
    let aurora_col = |s: String| if comparable { s } else { String::new() };
    println!(
        "{:<34}{:>34}{:>30}",
        "",
        "emtsim",
        aurora_col("NDI Aurora (Hummel 2005)".into())
    );
    println!(
        "{:<34}{:>34}{:>30}",
        "jitter (mm), mean / max",
        format!("{jm:.4} / {jx:.4}"),
        aurora_col(format!("{:.2}", aurora::JITTER_MM))
    );
    println!(
        "{:<34}{:>34}{:>30}",
        "distance error (mm), mean ± SD",
        format!("{:.4} ± {:.4}", d.mean, d.sd),
        aurora_col(format!(
            "{:.2} ± {:.2}",
            aurora::DISTANCE_ERROR_MEAN_MM,
            aurora::DISTANCE_ERROR_SD_MM
        ))
    );
    println!(
        "{:<34}{:>34}{:>30}",
        "distance error (mm), range",
        format!("{:.4} … {:.4}", d.min, d.max),
        aurora_col(format!(
            "{:.2} … {:.2}",
            aurora::DISTANCE_ERROR_RANGE_MM.0,
            aurora::DISTANCE_ERROR_RANGE_MM.1
        ))
    );
    println!(
        "{:<34}{:>34}",
        "rotation error (deg), mean ± SD",
        format!("{:.4} ± {:.4}", r.mean, r.sd)
    );
    println!(
        "{:<34}{:>34}",
        "rotation error (deg), max |err|",
        format!("{:.4}", r.max_abs)
    );
    println!(
        "{:<34}{:>34}",
        "trueness (mm), mean / max",
        format!("{tm:.4} / {tx:.4}")
    );
    println!(
        "{:<34}{:>34}",
        "precision (mm), mean / max",
        format!("{pm:.4} / {px:.4}")
    );
    println!(
        "{} neighbour pairs, {} positions, failed solves: {} of {}",
        result.distance_errors_m.len(),
        result.positions.len(),
        result.failed(),
        result.solves()
    );
    if comparable {
        println!(
            "the Aurora figures are a real tracker's, measured with its own field generator and \
             electronics: a reference for scale, not a prediction of this layout"
        );
    }
    if let Some(r) = &rotation6 {
        let (z, l) = (r.about_z_deg(), r.roll_deg());
        println!(
            "6-DOF sensor ({} coils), white noise: rotation step error about z {:.4} ± {:.4} deg (max {:.4}), \
             about its own axis (roll) {:.4} ± {:.4} deg (max {:.4}), failed {}",
            layout.sensor_coils.len(),
            z.mean,
            z.sd,
            z.max_abs,
            l.mean,
            l.sd,
            l.max_abs,
            r.failed
        );
    }
    println!("elapsed {:.3} s", start.elapsed().as_secs_f64());
    Ok(())
}
