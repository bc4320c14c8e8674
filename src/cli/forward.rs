//! `emtsim forward`: simulated voltages for poses (paper eqs. 1–3).

use crate::sim::csv_io::{read_poses, voltage_header, write_rows, write_voltages};
use crate::sim::layout_file::load_layout;
use crate::sim::measurement_simulator::{Measured, MeasurementSimulator};
use crate::sim::{NoiseModel, SimError};
use anyhow::{Result, bail};
use rayon::prelude::*;
use std::path::PathBuf;

/// Options of `emtsim forward`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The layout TOML file.
    #[arg(long, value_name = "FILE")]
    pub layout: PathBuf,
    /// Sensor poses (x_mm,y_mm,z_mm,phi_deg,theta_deg).
    #[arg(long, value_name = "FILE")]
    pub poses: PathBuf,
    /// Add white Gaussian noise at this level (dBW); noise-free without it.
    #[arg(long, value_name = "DB", allow_hyphen_values = true)]
    pub noise_dbw: Option<f64>,
    /// Seed of the noise (one stream per pose).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output CSV (u1_v,…,uN_v, one row per pose).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Add the quadrature voltages q1_v,…,qN_v after the in-phase ones (non-zero with
    /// distorters or a measurement chain).
    #[arg(long)]
    pub quadrature: bool,
}

/// Runs `emtsim forward`.
pub fn run(args: &Args) -> Result<()> {
    let layout = load_layout(&args.layout)?;
    let poses = read_poses(&args.poses)?;
    if let Some(db) = args.noise_dbw
        && !db.is_finite()
    {
        bail!("--noise-dbw: {db} is not a finite number");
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
    let sim = MeasurementSimulator::new(&layout, noise, args.seed)?;
    if let Some(c) = sim.chain() {
        for w in c.warnings() {
            eprintln!("warning: {w}");
        }
    }
    let measured: Vec<Measured> = poses
        .par_iter()
        .enumerate()
        .map(|(j, pose)| {
            let mut m = Measured::zeros(sim.n_coils());
            sim.measure(pose, j as u64, &mut m).map_err(|e| match e {
                SimError::PoseOnCoil { coil, .. } => SimError::File {
                    path: args.poses.clone(),
                    line: j + 2,
                    field: "x_mm,y_mm,z_mm".into(),
                    reason: format!("the pose is on coil {coil} (at its centre for the dipole model, within 1 um of a filament otherwise), where the field is singular"),
                },
                other => other,
            })?;
            Ok(m)
        })
        .collect::<Result<_, SimError>>()?;
    if args.quadrature {
        let n = sim.n_coils();
        let mut header = voltage_header(n);
        header.extend((1..=n).map(|i| format!("q{i}_v")));
        write_rows(
            &args.out,
            &header,
            measured.iter().map(|m| {
                m.in_phase
                    .iter()
                    .chain(&m.quadrature)
                    .map(|v| format!("{v}"))
                    .collect::<Vec<_>>()
            }),
        )?;
    } else {
        let voltages: Vec<Vec<f64>> = measured.into_iter().map(|m| m.in_phase).collect();
        write_voltages(&args.out, &voltages)?;
    }
    Ok(())
}
