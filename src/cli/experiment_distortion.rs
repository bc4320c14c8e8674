//! `emtsim experiment distortion`: accuracy with metal against without, its detection, and the
//! error against the sensor–metal distance.

use super::common::OptionalLayoutSource;
use super::common::{NoiseArgs, json_num, parse_grid, print_json, progress_bar};
use crate::experiments::distortion_experiment::{
    DETECTION_ERROR_M, Detection, DistortionPose, DistortionSetup, FlagThresholds, MetalPose,
    SWEEP_DISTANCES_M, SweepPoint, error_stats_mm, sweep_distance,
};
use crate::experiments::distortion_experiment6::{
    DistortionPose6, DistortionSetup6, sweep_distance6,
};
use crate::experiments::sixdof_accuracy::poses6_of;
use crate::sim::csv_io::write_rows;
use crate::sim::distorter::{Distorter, PlaneDistorter, PlaneMaterial, SphereDistorter};
use crate::sim::distorter_file::{distorter_key_line, parse_distorters};
use crate::sim::measurement_simulator::MeasurementSimulator;
use crate::sim::pose6::Pose6;
use crate::sim::{Layout, NoiseModel, Pose, SimError, TestVolume};
use anyhow::{Context, Result, bail};
use glam::DVec3;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `emtsim experiment distortion`.
#[derive(clap::Args, Debug)]
pub struct DistortionArgs {
    #[command(flatten)]
    pub layout: OptionalLayoutSource,
    /// A TOML file of `[[distorter]]` tables, added to the layout's own.
    #[arg(long, value_name = "FILE")]
    pub distorter: Option<PathBuf>,
    /// A sphere: x,y,z,radius (mm),conductivity (S/m),relative permeability.
    #[arg(
        long,
        value_name = "X,Y,Z,R,SIGMA,MUR",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub sphere: Vec<f64>,
    /// A plane: x,y,z (a point, mm),nx,ny,nz (normal, towards the tracker),conductor|ferromagnetic.
    #[arg(
        long,
        value_name = "X,Y,Z,NX,NY,NZ,MATERIAL",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub plane: Vec<String>,
    /// Noise on the voltages (default −100 dBW).
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// Seed of the noise (one stream per pose; with and without metal draw the same noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A user grid instead of the paper's 726 poses: xmin,xmax,xstep,ymin,ymax,ystep,zmin,zmax,zstep (mm).
    #[arg(
        long,
        value_name = "MM",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub grid: Option<Vec<f64>>,
    /// Also sweep the distance between the sensor and the (first) distorter: 5 … 300 mm.
    #[arg(long)]
    pub sweep_distance: bool,
    /// The sensor pose of the distance sweep: x,y,z (mm),phi,theta (deg); for a 6-DOF sensor
    /// optionally a sixth number, its roll (deg; default: equal to phi, as the test poses).
    #[arg(
        long,
        value_name = "X,Y,Z,PHI,THETA",
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "0,0,200,0,90"
    )]
    pub sensor: Vec<f64>,
    /// Write the per-pose report here.
    #[arg(long, value_name = "OUT")]
    pub csv: Option<PathBuf>,
    /// Print one JSON object instead of the tables.
    #[arg(long)]
    pub json: bool,
}

fn cli_sphere(v: &[f64]) -> Result<Distorter> {
    if v.len() != 6 {
        bail!(
            "--sphere: expected 6 numbers x,y,z,radius (mm),conductivity (S/m),relative permeability, got {}",
            v.len()
        );
    }
    Ok(Distorter::Sphere(SphereDistorter {
        centre: DVec3::new(v[0], v[1], v[2]) * 1e-3,
        radius_m: v[3] * 1e-3,
        conductivity_s_per_m: v[4],
        relative_permeability: v[5],
    }))
}

fn cli_plane(v: &[String]) -> Result<Distorter> {
    if v.len() != 7 {
        bail!(
            "--plane: expected x,y,z (mm),nx,ny,nz,conductor|ferromagnetic (7 values), got {}",
            v.len()
        );
    }
    let mut n = [0.0; 6];
    for (i, s) in v[..6].iter().enumerate() {
        n[i] = s
            .trim()
            .parse()
            .with_context(|| format!("--plane: value {} '{s}' is not a number", i + 1))?;
    }
    let material = match v[6].trim() {
        "conductor" => PlaneMaterial::Conductor,
        "ferromagnetic" => PlaneMaterial::Ferromagnetic,
        other => bail!("--plane: material '{other}' is neither conductor nor ferromagnetic"),
    };
    let normal = DVec3::new(n[3], n[4], n[5]);
    Ok(Distorter::Plane(PlaneDistorter {
        point: DVec3::new(n[0], n[1], n[2]) * 1e-3,
        normal: normal.try_normalize().unwrap_or(normal),
        material,
    }))
}

fn pose_row(p: &DistortionPose) -> Vec<String> {
    let mut r: Vec<String> = p.truth.to_mm_deg().iter().map(|v| v.to_string()).collect();
    r.extend([
        (p.with_metal.position_m * 1e3).to_string(),
        (p.without_metal.position_m * 1e3).to_string(),
        p.with_metal.axis_rad.to_degrees().to_string(),
        p.without_metal.axis_rad.to_degrees().to_string(),
        p.residual_v.to_string(),
        p.quadrature_v.to_string(),
        p.flagged.to_string(),
        p.converged.to_string(),
    ]);
    r
}

/// The CSV header of the per-pose report.
pub const CSV_HEADER: [&str; 13] = [
    "x_mm",
    "y_mm",
    "z_mm",
    "phi_deg",
    "theta_deg",
    "pos_err_metal_mm",
    "pos_err_clean_mm",
    "axis_err_metal_deg",
    "axis_err_clean_deg",
    "residual_v",
    "quadrature_v",
    "flagged",
    "converged",
];

fn sweep_json<P: MetalPose>(points: &[SweepPoint<P>], orientation: &str) -> serde_json::Value {
    serde_json::Value::Array(
        points
            .iter()
            .map(|p| match &p.result {
                Ok(r) => {
                    let mut v = serde_json::json!({
                        "distance_mm": p.distance_m * 1e3,
                        "position_error_mm": json_num(r.position_errors_m().0 * 1e3),
                        "residual_v": json_num(r.residual_v()),
                        "quadrature_v": json_num(r.quadrature_v()),
                        "flagged": r.flagged(),
                    });
                    v[format!("{orientation}_error_deg")] =
                        json_num(r.orientation_error_rad().to_degrees());
                    v
                }
                Err(why) => serde_json::json!({"distance_mm": p.distance_m * 1e3, "skipped": why}),
            })
            .collect(),
    )
}

/// The CSV header of the per-pose report of a 6-DOF sensor.
pub const CSV6_HEADER: [&str; 17] = [
    "x_mm",
    "y_mm",
    "z_mm",
    "qw",
    "qx",
    "qy",
    "qz",
    "pos_err_metal_mm",
    "pos_err_clean_mm",
    "rot_err_metal_deg",
    "rot_err_clean_deg",
    "roll_err_metal_deg",
    "roll_err_clean_deg",
    "residual_v",
    "quadrature_v",
    "flagged",
    "converged",
];

fn pose6_row(p: &DistortionPose6) -> Vec<String> {
    let mut r: Vec<String> = p.truth.to_mm_quat().iter().map(|v| v.to_string()).collect();
    r.extend(
        [
            p.with_metal.position_m * 1e3,
            p.without_metal.position_m * 1e3,
            p.with_metal.rotation_rad.to_degrees(),
            p.without_metal.rotation_rad.to_degrees(),
            p.with_metal.roll_rad.to_degrees(),
            p.without_metal.roll_rad.to_degrees(),
            p.residual_v,
            p.quadrature_v,
        ]
        .map(|v| v.to_string()),
    );
    r.extend([p.flagged.to_string(), p.converged.to_string()]);
    r
}

/// Runs `emtsim experiment distortion`.
pub fn run(args: &DistortionArgs) -> Result<()> {
    let start = Instant::now();
    let mut layout = args.layout.load_or("b")?;
    let own = layout.distorters.len();
    let mut file_text = None;
    if let Some(path) = &args.distorter {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
            path: path.clone(),
            source,
        })?;
        layout.distorters.extend(parse_distorters(&text, path)?);
        file_text = Some((path.clone(), text));
    }
    if !args.sphere.is_empty() {
        layout.distorters.push(cli_sphere(&args.sphere)?);
    }
    if !args.plane.is_empty() {
        layout.distorters.push(cli_plane(&args.plane)?);
    }
    if let Err(e) = layout.validate() {
        // Errors of the distorters from the file name its line.
        if let (
            SimError::InvalidDistorterValue {
                distorter: k,
                field: key,
                reason,
            },
            Some((path, text)),
        ) = (&e, &file_text)
        {
            let (k, key) = (*k, key.as_str());
            let from_file = layout.distorters.len()
                - own
                - usize::from(!args.sphere.is_empty())
                - usize::from(!args.plane.is_empty());
            if k > own && k <= own + from_file {
                let line = distorter_key_line(text, k - own - 1, key);
                bail!(SimError::File {
                    path: path.clone(),
                    line,
                    field: format!("distorter {}: {key}", k - own),
                    reason: reason.clone(),
                });
            }
        }
        return Err(e.into());
    }
    let noise = args.noise.model_for(&layout)?;
    let volume = match &args.grid {
        Some(g) => TestVolume::grid_with_sweep("user grid", parse_grid(g)?),
        None => TestVolume::paper(),
    };
    if !layout.sensor_coils.is_empty() {
        return run6(args, &layout, noise, &volume, start);
    }
    let setup = DistortionSetup::new(&layout, noise, args.seed)?;
    super::experiment_protocol::print_chain_warnings(setup.simulator());
    let bar = progress_bar(volume.len() as u64, "distortion");
    let poses = setup.run_volume(&volume, |done, _| {
        bar.set_position(done as u64);
        true
    })?;
    bar.finish_and_clear();
    let sweep = if args.sweep_distance {
        if args.sensor.len() != 5 {
            bail!("--sensor: expected 5 numbers x,y,z (mm),phi,theta (deg)");
        }
        let s = &args.sensor;
        let sensor = Pose::from_mm_deg(s[0], s[1], s[2], s[3], s[4]);
        Some(sweep_distance(
            &without_distorters(&layout),
            &layout.distorters[0],
            &sensor,
            &SWEEP_DISTANCES_M,
            noise,
            args.seed,
        )?)
    } else {
        None
    };
    let report = Report {
        layout: &layout,
        sim: setup.simulator(),
        thresholds: setup.thresholds,
        seed: args.seed,
        start,
    };
    report.finish(
        args,
        &poses,
        (&CSV_HEADER, pose_row),
        sweep.as_deref(),
        ("axis", "axis error (deg)"),
        serde_json::Map::new(),
        || {},
    )
}

/// `layout` without its distorters: the base of the distance sweep, which places the first of
/// them alone.
fn without_distorters(layout: &Layout) -> Layout {
    Layout {
        distorters: Vec::new(),
        ..layout.clone()
    }
}

/// The per-pose CSV of a run: its header and the row of a pose.
type CsvFormat<'a, P> = (&'a [&'a str], fn(&P) -> Vec<String>);

/// A column's statistics in the JSON summary.
fn stats(s: &crate::sim::Stats) -> serde_json::Value {
    serde_json::json!({"mean": json_num(s.mean), "rms": json_num(s.rms), "max": json_num(s.max),
        "p95": json_num(s.p95), "median": json_num(s.median)})
}

/// The summary of a run, 5- or 6-DOF.
struct Report<'a> {
    layout: &'a Layout,
    sim: &'a MeasurementSimulator,
    thresholds: FlagThresholds,
    seed: u64,
    start: Instant,
}

impl Report<'_> {
    /// The JSON summary of `poses` (the caller adds the sweep and what only its sensor has).
    fn json<P: MetalPose>(&self, poses: &[P]) -> serde_json::Value {
        let detection = Detection::of(poses);
        let (with, without) = error_stats_mm(poses);
        let th = self.thresholds;
        let mut v = serde_json::json!({
            "layout": self.layout.name,
            "noise_dbw": self.sim.noise_dbw(),
            "seed": self.seed,
            "poses": poses.len(),
            "distorters": self.layout.distorters.len(),
            "position_mm_with_metal": stats(&with),
            "position_mm_without_metal": stats(&without),
            "detection": {
                "error_threshold_mm": DETECTION_ERROR_M * 1e3,
                "residual_threshold_v": th.residual_v,
                "quadrature_threshold_v": th.quadrature_v,
                "poses_over_1mm": detection.over_1mm,
                "flagged": detection.flagged,
                "recall": detection.recall,
                "false_alarms": detection.false_alarms,
                "poses_raised_over_1mm": detection.raised_over_1mm,
                "raised_recall": detection.raised_recall,
            },
            "failed": poses.iter().filter(|p| !p.converged()).count(),
            "elapsed_s": self.start.elapsed().as_secs_f64(),
        });
        if let Some(e) = self.sim.electronics_json() {
            v["electronics"] = e;
        }
        v
    }

    /// The end of a run of either sensor: the per-pose CSV (`header`, `row`), then the JSON
    /// object with `extra` added, or the text summary with `extra_text` after it; and the
    /// distance sweep (`orientation`: its JSON key's stem and its column's title).
    #[allow(clippy::too_many_arguments)]
    fn finish<P: MetalPose>(
        &self,
        args: &DistortionArgs,
        poses: &[P],
        (header, row): CsvFormat<'_, P>,
        sweep: Option<&[SweepPoint<P>]>,
        orientation: (&str, &str),
        extra: serde_json::Map<String, serde_json::Value>,
        extra_text: impl FnOnce(),
    ) -> Result<()> {
        if let Some(path) = &args.csv {
            let header: Vec<String> = header.iter().map(|s| s.to_string()).collect();
            write_rows(path, &header, poses.iter().map(row))?;
        }
        if args.json {
            let mut v = self.json(poses);
            if let Some(o) = v.as_object_mut() {
                o.extend(extra);
            }
            if let Some(s) = sweep {
                v["sweep"] = sweep_json(s, orientation.0);
            }
            return print_json(&v);
        }
        self.print(poses);
        extra_text();
        if let Some(points) = sweep {
            print_sweep(points, &args.sensor, orientation.1);
        }
        println!("elapsed {:.3} s", self.start.elapsed().as_secs_f64());
        Ok(())
    }

    /// The text summary of `poses`.
    fn print<P: MetalPose>(&self, poses: &[P]) {
        let detection = Detection::of(poses);
        let (with, without) = error_stats_mm(poses);
        let th = self.thresholds;
        let sensor = match self.layout.sensor_coils.len() {
            0 => String::new(),
            c => format!(", 6-DOF sensor of {c} coils"),
        };
        println!(
            "distortion: layout {}{sensor}, {} distorter(s), {} poses, {}, seed {}",
            self.layout.name,
            self.layout.distorters.len(),
            poses.len(),
            super::experiment_protocol::simulator_noise_label(self.sim),
            self.seed
        );
        println!(
            "{:<28}{:>10}{:>10}{:>10}{:>10}{:>10}",
            "position error (mm)", "mean", "rms", "max", "p95", "median"
        );
        for (name, s) in [("with metal", &with), ("without metal", &without)] {
            println!(
                "{name:<28}{:>10.3}{:>10.3}{:>10.3}{:>10.3}{:>10.3}",
                s.mean, s.rms, s.max, s.p95, s.median
            );
        }
        println!(
            "flag: residual > {:.3e} V or quadrature > {:.3e} V (noise alone exceeds each with probability 1e-3)",
            th.residual_v, th.quadrature_v
        );
        let percent = |r: Option<f64>| r.map_or("n/a".into(), |r| format!("{:.1} %", r * 100.0));
        println!(
            "poses with error > 1 mm: {}, flagged {} (recall {}); flagged with error <= 1 mm (false alarms): {}; flagged in all: {}",
            detection.over_1mm,
            detection.over_1mm_flagged,
            percent(detection.recall),
            detection.false_alarms,
            detection.flagged
        );
        println!(
            "poses whose error the metal raised by > 1 mm: {}, flagged {} (recall {})",
            detection.raised_over_1mm,
            detection.raised_flagged,
            percent(detection.raised_recall),
        );
        println!(
            "failed solves with metal: {}",
            poses.iter().filter(|p| !p.converged()).count()
        );
    }
}

/// The distance sweep's table; `orientation` names its orientation column.
fn print_sweep<P: MetalPose>(points: &[SweepPoint<P>], sensor: &[f64], orientation: &str) {
    println!("distance sweep (first distorter, sensor at {sensor:?} mm/deg):");
    println!(
        "{:>14}{:>18}{:>22}{:>14}{:>14}{:>9}",
        "distance (mm)", "pos error (mm)", orientation, "residual (V)", "quad (V)", "flag"
    );
    for p in points {
        match &p.result {
            Ok(r) => println!(
                "{:>14.1}{:>18.4}{:>22.4}{:>14.3e}{:>14.3e}{:>9}",
                p.distance_m * 1e3,
                r.position_errors_m().0 * 1e3,
                r.orientation_error_rad().to_degrees(),
                r.residual_v(),
                r.quadrature_v(),
                if r.flagged() { "yes" } else { "no" }
            ),
            Err(why) => println!("{:>14.1}  skipped: {why}", p.distance_m * 1e3),
        }
    }
}

/// The experiment with a 6-DOF sensor: the volume's poses with the roll equal to the yaw
/// ([`poses6_of`]), [`DistortionSetup6`].
fn run6(
    args: &DistortionArgs,
    layout: &Layout,
    noise: NoiseModel,
    volume: &TestVolume,
    start: Instant,
) -> Result<()> {
    let setup = DistortionSetup6::new(layout, noise, args.seed)?;
    super::experiment_protocol::print_chain_warnings(setup.simulator());
    let poses6 = poses6_of(volume);
    let bar = progress_bar(poses6.len() as u64, "distortion");
    let poses = setup.run_poses(&poses6, |done, _| {
        bar.set_position(done as u64);
        true
    })?;
    bar.finish_and_clear();
    let sweep = if args.sweep_distance {
        let s = &args.sensor;
        if !(5..=6).contains(&s.len()) {
            bail!("--sensor: expected x,y,z (mm),phi,theta[,roll] (deg) for a 6-DOF sensor");
        }
        let roll = s.get(5).copied().unwrap_or(s[3]);
        let sensor = Pose6::from_zyz(
            DVec3::new(s[0], s[1], s[2]) * 1e-3,
            s[3].to_radians(),
            s[4].to_radians(),
            roll.to_radians(),
        );
        Some(sweep_distance6(
            &without_distorters(layout),
            &layout.distorters[0],
            &sensor,
            &SWEEP_DISTANCES_M,
            noise,
            args.seed,
        )?)
    } else {
        None
    };
    let report = Report {
        layout,
        sim: setup.simulator(),
        thresholds: setup.thresholds,
        seed: args.seed,
        start,
    };
    let rotation = |with: bool| {
        crate::sim::Stats::of(
            &poses
                .iter()
                .map(|p| {
                    let e = if with { p.with_metal } else { p.without_metal };
                    e.rotation_rad.to_degrees()
                })
                .collect::<Vec<_>>(),
        )
    };
    let (rot_with, rot_without) = (rotation(true), rotation(false));
    let mut extra = serde_json::Map::new();
    extra.insert("sensor_coils".into(), layout.sensor_coils.len().into());
    extra.insert("rotation_deg_with_metal".into(), stats(&rot_with));
    extra.insert("rotation_deg_without_metal".into(), stats(&rot_without));
    report.finish(
        args,
        &poses,
        (&CSV6_HEADER, pose6_row),
        sweep.as_deref(),
        ("rotation", "rotation error (deg)"),
        extra,
        || {
            println!(
                "{:<28}{:>10}{:>10}{:>10}{:>10}{:>10}",
                "rotation error (deg)", "mean", "rms", "max", "p95", "median"
            );
            for (name, s) in [("with metal", &rot_with), ("without metal", &rot_without)] {
                println!(
                    "{name:<28}{:>10.3}{:>10.3}{:>10.3}{:>10.3}{:>10.3}",
                    s.mean, s.rms, s.max, s.p95, s.median
                );
            }
        },
    )
}
