//! `emtsim forward`: simulated voltages for poses (paper eqs. 1–3).

use super::common::{LayoutSource, progress_bar, progress_bar_bytes};
use crate::sim::csv_io::{
    pose_columns, push_fields, read_poses_with_lines, voltage_header, write_numeric_flat,
};
use crate::sim::csv_stream::stream_rows;
use crate::sim::measurement_simulator::{Measured, MeasurementSimulator};
use crate::sim::pose::Pose;
use crate::sim::{NoiseModel, SimError};
use anyhow::{Result, bail};
use rayon::prelude::*;
use std::path::PathBuf;

/// Options of `emtsim forward`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub layout: LayoutSource,
    /// Sensor poses (x_mm,y_mm,z_mm,phi_deg,theta_deg; for a 6-DOF sensor x_mm,y_mm,z_mm,qw,qx,qy,qz).
    #[arg(long, value_name = "FILE")]
    pub poses: PathBuf,
    /// Add white Gaussian noise at this level (dBW, valid −300 to −20); noise-free without it.
    #[arg(long, value_name = "DB", allow_hyphen_values = true)]
    pub noise_dbw: Option<f64>,
    /// Seed of the noise (one stream per pose).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output CSV (u1_v,…,uN_v, one row per pose; for a 6-DOF sensor u1_1_v,…,u2_N_v: sensor
    /// coil, then transmitter).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Add the quadrature voltages q1_v,…,qN_v after the in-phase ones (non-zero with
    /// distorters or a measurement chain; for a 6-DOF sensor q1_1_v,…,q2_N_v).
    #[arg(long)]
    pub quadrature: bool,
}

/// Runs `emtsim forward`.
pub fn run(args: &Args) -> Result<()> {
    super::output_path::check_output("--out", &args.out)?;
    let layout = args.layout.load()?;
    if let Some(db) = args.noise_dbw {
        crate::sim::valid_range::NOISE_DBW.check_field("--noise-dbw", db)?;
    }
    let noise = if layout.electronics.is_some() {
        if args.noise_dbw.is_some() {
            bail!(
                "--noise-dbw: the layout's [electronics] sets the noise (its chain is sampled); drop --noise-dbw"
            );
        }
        crate::sim::measurement_simulator::CHAIN_NOISE
    } else {
        NoiseModel::from_dbw(args.noise_dbw)
    };
    if !layout.sensor_coils.is_empty() {
        return super::sixdof::forward6(
            &layout,
            &args.poses,
            noise,
            args.seed,
            &args.out,
            args.quadrature,
        );
    }
    let sim = MeasurementSimulator::new(&layout, noise, args.seed)?;
    if let Some(c) = sim.chain() {
        for w in c.warnings() {
            eprintln!("warning: {w}");
        }
    }
    let n = sim.n_coils();
    let width = if args.quadrature { 2 * n } else { n };
    let mut header = voltage_header(n);
    if args.quadrature {
        header.extend((1..=n).map(|i| format!("q{i}_v")));
    }
    // Streamed where the poses file is plain and every pose can be measured; otherwise the
    // whole-file path below, which reports the error.
    let (pose_header, pose_ranges) = pose_columns();
    let input_bytes = std::fs::metadata(&args.poses).map_or(0, |m| m.len());
    let bar = progress_bar_bytes(input_bytes, "forward");
    // The header line, which the stream reads before its blocks.
    bar.inc(pose_header.join(",").len() as u64 + 1);
    let streamed = stream_rows(
        (&args.poses, &pose_header, &pose_ranges),
        None,
        &args.out,
        &header,
        |first, rows, _, out| {
            let mut m = Measured::zeros(n);
            rows.chunks_exact(5).enumerate().all(|(k, r)| {
                let pose = Pose::from_mm_deg(r[0], r[1], r[2], r[3], r[4]);
                let ok = sim.measure(&pose, (first + k) as u64, &mut m).is_ok()
                    && m.in_phase.iter().all(|v| v.is_finite())
                    && (!args.quadrature || m.quadrature.iter().all(|v| v.is_finite()));
                if ok {
                    push_fields(out, &m.in_phase);
                    if args.quadrature {
                        out.push(b',');
                        push_fields(out, &m.quadrature);
                    }
                    out.push(b'\n');
                }
                ok
            })
        },
        &|bytes| bar.inc(bytes),
    )?;
    bar.finish_and_clear();
    if streamed {
        return Ok(());
    }
    let (lines, poses): (Vec<usize>, Vec<_>) =
        read_poses_with_lines(&args.poses)?.into_iter().unzip();
    let mut values = vec![0.0; poses.len() * width];
    // Counted in steps of 64 poses: an atomic add on the bar's state a pose would cost more than
    // the dipole's measurement.
    let bar = progress_bar(poses.len() as u64, "forward");
    // The first pose on a coil, if any (the lowest index, whatever the thread count).
    let on_coil = values
        .par_chunks_mut(width.max(1))
        .zip(poses.par_iter())
        .enumerate()
        .inspect(|(j, _)| {
            if j % 64 == 63 {
                bar.inc(64);
            }
        })
        .map_init(
            || Measured::zeros(n),
            |m, (j, (row, pose))| match sim.measure(pose, j as u64, m) {
                Ok(()) => {
                    row[..n].copy_from_slice(&m.in_phase);
                    if args.quadrature {
                        row[n..].copy_from_slice(&m.quadrature);
                    }
                    None
                }
                Err(e) => Some((j, e)),
            },
        )
        .flatten()
        .min_by_key(|(j, _)| *j);
    bar.finish_and_clear();
    if let Some((j, e)) = on_coil {
        return Err(match e {
            SimError::PoseOnCoil { coil, .. } => SimError::File {
                path: args.poses.clone(),
                line: lines[j],
                field: "x_mm,y_mm,z_mm".into(),
                reason: format!("the pose is on coil {coil} (at its centre for the dipole model, within 1 um of a filament otherwise), where the field is singular"),
            },
            other => other,
        }
        .into());
    }
    write_numeric_flat(&args.out, &header, &values)?;
    Ok(())
}
