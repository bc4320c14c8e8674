//! `emtsim crlb`: Cramér–Rao lower bounds of the pose over a grid (beyond the paper; see
//! `experiments::crlb`), of the 5-DOF pose or, for a layout with `[[sensor.coil]]` tables, of the
//! 6-DOF one.

use super::common::{LayoutSource, NoiseArgs, noise_label, print_json};
use crate::experiments::crlb::{crlb_map, crlb6_map};
use crate::sim::csv_io::write_rows;
use crate::sim::measurement_simulator::MeasurementSimulator;
use crate::sim::pose6::Pose6;
use crate::sim::{Layout, NoiseModel, Pose, Stats, TestVolume};
use anyhow::{Result, bail};
use std::path::PathBuf;
use std::time::Instant;

/// Header of the CRLB CSV.
pub const CRLB_HEADER: [&str; 7] = [
    "x_mm",
    "y_mm",
    "z_mm",
    "phi_deg",
    "theta_deg",
    "position_std_mm",
    "axis_std_deg",
];

/// Header of the CRLB CSV of a 6-DOF sensor.
pub const CRLB6_HEADER: [&str; 10] = [
    "x_mm",
    "y_mm",
    "z_mm",
    "qw",
    "qx",
    "qy",
    "qz",
    "position_std_mm",
    "rotation_std_deg",
    "roll_std_deg",
];

/// Options of `emtsim crlb`.
#[derive(clap::Args, Debug)]
#[command(after_help = CRLB_HELP)]
pub struct Args {
    #[command(flatten)]
    pub layout: LayoutSource,
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// Grid xmin,xmax,xstep,ymin,ymax,ystep,zmin,zmax,zstep in mm (inclusive ranges)
    /// [default: the paper's 726 test poses].
    #[arg(
        long,
        value_name = "MM,…",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub grid: Option<Vec<f64>>,
    /// Sensor yaw at every grid point, degrees (with --theta-deg). Default: the paper's sweep
    /// phi = theta = -180 + j*360/n degrees at point j.
    #[arg(
        long,
        value_name = "DEG",
        allow_hyphen_values = true,
        requires = "theta_deg"
    )]
    pub phi_deg: Option<f64>,
    /// Sensor pitch at every grid point, degrees (with --phi-deg).
    #[arg(
        long,
        value_name = "DEG",
        allow_hyphen_values = true,
        requires = "phi_deg"
    )]
    pub theta_deg: Option<f64>,
    /// 6-DOF sensor: its roll at every grid point, degrees (with --phi-deg and --theta-deg; the
    /// orientation is Rz(phi) Ry(theta) Rz(roll)). Default: the roll equals the yaw, as in the
    /// 6-DOF accuracy sweep.
    #[arg(
        long,
        value_name = "DEG",
        allow_hyphen_values = true,
        requires = "phi_deg"
    )]
    pub roll_deg: Option<f64>,
    /// Output CSV: x_mm,y_mm,z_mm,phi_deg,theta_deg,position_std_mm,axis_std_deg; for a 6-DOF
    /// sensor x_mm,y_mm,z_mm,qw,qx,qy,qz, then position_std_mm,rotation_std_deg,roll_std_deg
    /// (empty bounds where the Fisher matrix is singular).
    #[arg(long, value_name = "OUT")]
    pub csv: PathBuf,
    /// Print one JSON summary object instead of the text summary.
    #[arg(long)]
    pub json: bool,
}

const CRLB_HELP: &str = "\
The Cramer-Rao lower bound: Fisher information F = J^T J / sigma^2 with J the Jacobian of the
channel voltages in position (x, y, z) and two tangent-plane angles of the sensor axis;
position_std = sqrt(trace of the position block of F^-1) bounds the RMS 3-D position error,
axis_std = sqrt(trace of the angle block) the RMS axis angle error. Both scale with sigma
(-100 dBW: sigma = 10 uV). A single z layer of the grid is a slice map.

With a 6-DOF sensor (a layout with [[sensor.coil]] tables) J is the Jacobian of all its coils'
channels in position and a small rotation vector w (world frame): position_std bounds the RMS
3-D position error, rotation_std = sqrt(trace of the rotation block) the RMS rotation angle
error, roll_std the RMS roll error about the sensor's mean coil axis.";

pub fn run(args: &Args) -> Result<()> {
    let start = Instant::now();
    super::output_path::check_output("--csv", &args.csv)?;
    let layout = args.layout.load()?;
    // With `[electronics]` the bound is that of the chain's white-noise amplitude σ (as the
    // workbench's CRLB map); the metal is not in the tracker's model, so not in its bound.
    let bound = BoundNoise::of(&layout, &args.noise)?;
    let noise = bound.noise;
    super::common::note_metal_left_out(&layout, "crlb", "the bound of the tracker's own model");
    let mut volume = match &args.grid {
        Some(g) => TestVolume::grid_with_sweep("grid", super::common::parse_grid(g)?),
        None => TestVolume::paper(),
    };
    if let (Some(phi), Some(theta)) = (args.phi_deg, args.theta_deg) {
        crate::sim::valid_range::ANGLE_DEG.check_field("--phi-deg", phi)?;
        crate::sim::valid_range::ANGLE_DEG.check_field("--theta-deg", theta)?;
        for p in &mut volume.poses {
            *p = Pose::new(p.position, phi.to_radians(), theta.to_radians());
        }
    }
    if !layout.sensor_coils.is_empty() {
        return run6(args, &layout, &bound, &volume, start);
    }
    if args.roll_deg.is_some() {
        bail!(
            "--roll-deg: layout {} has a 5-DOF sensor (no [[sensor.coil]] tables), whose roll \
             is not measured",
            layout.name
        );
    }
    let bounds = crlb_map(&layout, &volume.poses, noise)?;
    let header: Vec<String> = CRLB_HEADER.map(String::from).to_vec();
    let rows = volume.poses.iter().zip(&bounds).map(|(p, b)| {
        let mut r: Vec<String> = p.to_mm_deg().map(|v| v.to_string()).to_vec();
        match b {
            Some(b) => {
                r.push((b.position_std_m * 1e3).to_string());
                r.push(b.axis_std_rad.to_degrees().to_string());
            }
            None => r.extend([String::new(), String::new()]),
        }
        r
    });
    write_rows(&args.csv, &header, rows)?;
    let pos: Vec<f64> = bounds
        .iter()
        .flatten()
        .map(|b| b.position_std_m * 1e3)
        .collect();
    let axis: Vec<f64> = bounds
        .iter()
        .flatten()
        .map(|b| b.axis_std_rad.to_degrees())
        .collect();
    let singular = bounds.len() - pos.len();
    let elapsed = start.elapsed().as_secs_f64();
    let (ps, axs) = (Stats::of(&pos), Stats::of(&axis));
    if args.json {
        let stats = stats_json;
        print_json(&super::common::with_model(
            bound.with_electronics(serde_json::json!({
                "layout": layout.name, "poses": bounds.len(), "noise_dbw": noise.dbw(), "singular": singular,
                "position_std_mm": stats(&ps), "axis_std_deg": stats(&axs), "elapsed_s": elapsed,
            })),
            &layout,
        ))?;
    } else {
        println!(
            "layout {}: CRLB at {} poses, {} -> {}",
            layout.name,
            bounds.len(),
            bound.label,
            args.csv.display()
        );
        println!(
            "position std (mm): mean {:.4}  rms {:.4}  max {:.4}  median {:.4}",
            ps.mean, ps.rms, ps.max, ps.median
        );
        println!(
            "axis std (deg):    mean {:.4}  rms {:.4}  max {:.4}  median {:.4}",
            axs.mean, axs.rms, axs.max, axs.median
        );
        println!("singular poses: {singular}; elapsed {elapsed:.3} s");
    }
    Ok(())
}

/// The amplitude noise a bound is of: the white-noise level given, or with `[electronics]` the
/// chain's white-noise amplitude σ (its `noise_dbw`, as the workbench's CRLB map).
struct BoundNoise {
    noise: NoiseModel,
    label: String,
    electronics: Option<serde_json::Value>,
}

impl BoundNoise {
    fn of(layout: &Layout, args: &NoiseArgs) -> Result<Self> {
        if layout.electronics.is_none() {
            let noise = args.model()?;
            return Ok(Self {
                noise,
                label: noise_label(noise),
                electronics: None,
            });
        }
        let sim = MeasurementSimulator::new(layout, args.model_for(layout)?, 0)?;
        Ok(Self {
            noise: sim.noise_dbw().map_or(NoiseModel::None, NoiseModel::Dbw),
            label: super::experiment_protocol::simulator_noise_label(&sim),
            electronics: sim.electronics_json(),
        })
    }

    /// `v` with `"electronics"` where a chain sets the noise.
    fn with_electronics(&self, mut v: serde_json::Value) -> serde_json::Value {
        if let Some(e) = &self.electronics {
            v["electronics"] = e.clone();
        }
        v
    }
}

/// The summary of a column of bounds in the JSON object.
fn stats_json(s: &Stats) -> serde_json::Value {
    serde_json::json!({"mean": s.mean, "rms": s.rms, "max": s.max, "median": s.median})
}

/// `crlb` with a 6-DOF sensor: the orientations of `volume` with the roll equal to the yaw, or
/// `--roll-deg`, and the bounds of [`crlb6_map`].
fn run6(
    args: &Args,
    layout: &Layout,
    bound: &BoundNoise,
    volume: &TestVolume,
    start: Instant,
) -> Result<()> {
    let noise = bound.noise;
    if let Some(roll) = args.roll_deg {
        crate::sim::valid_range::ANGLE_DEG.check_field("--roll-deg", roll)?;
    }
    let poses: Vec<Pose6> = volume
        .poses
        .iter()
        .map(|p| {
            let roll = args.roll_deg.map_or(p.phi, f64::to_radians);
            Pose6::from_zyz(p.position, p.phi, p.theta, roll)
        })
        .collect();
    let bounds = crlb6_map(layout, &poses, noise)?;
    let header: Vec<String> = CRLB6_HEADER.map(String::from).to_vec();
    let rows = poses.iter().zip(&bounds).map(|(p, b)| {
        let mut r: Vec<String> = p.to_mm_quat().map(|v| v.to_string()).to_vec();
        match b {
            Some(b) => {
                r.push((b.position_std_m * 1e3).to_string());
                r.push(b.rotation_std_rad.to_degrees().to_string());
                r.push(b.roll_std_rad.to_degrees().to_string());
            }
            None => r.extend([String::new(), String::new(), String::new()]),
        }
        r
    });
    write_rows(&args.csv, &header, rows)?;
    let column = |f: fn(&crate::experiments::Crlb6Std) -> f64| {
        Stats::of(&bounds.iter().flatten().map(f).collect::<Vec<_>>())
    };
    let ps = column(|b| b.position_std_m * 1e3);
    let rot = column(|b| b.rotation_std_rad.to_degrees());
    let roll = column(|b| b.roll_std_rad.to_degrees());
    let singular = bounds.iter().filter(|b| b.is_none()).count();
    let elapsed = start.elapsed().as_secs_f64();
    if args.json {
        print_json(&super::common::with_model(
            bound.with_electronics(serde_json::json!({
                "layout": layout.name, "sensor_coils": layout.sensor_coils.len(),
                "poses": bounds.len(), "noise_dbw": noise.dbw(), "singular": singular,
                "position_std_mm": stats_json(&ps), "rotation_std_deg": stats_json(&rot),
                "roll_std_deg": stats_json(&roll), "elapsed_s": elapsed,
            })),
            layout,
        ))?;
    } else {
        println!(
            "layout {}: 6-DOF CRLB ({} sensor coils) at {} poses, {} -> {}",
            layout.name,
            layout.sensor_coils.len(),
            bounds.len(),
            bound.label,
            args.csv.display()
        );
        for (name, s) in [
            ("position std (mm):", &ps),
            ("rotation std (deg):", &rot),
            ("roll std (deg):", &roll),
        ] {
            println!(
                "{name:<20}mean {:.4}  rms {:.4}  max {:.4}  median {:.4}",
                s.mean, s.rms, s.max, s.median
            );
        }
        println!("singular poses: {singular}; elapsed {elapsed:.3} s");
    }
    Ok(())
}
