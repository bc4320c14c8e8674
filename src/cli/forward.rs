//! `emtsim forward`: simulated voltages for poses (paper eqs. 1–3).

use crate::sim::csv_io::{read_poses, write_voltages_flat};
use crate::sim::layout_file::load_layout;
use crate::sim::{ForwardModel, NoiseModel, SimError};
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
    let noise = NoiseModel::from_dbw(args.noise_dbw);
    let model = ForwardModel::new(&layout)?;
    let k = model.n_coils();
    let mut voltages = vec![0.0; poses.len() * k];
    // The first pose on a coil centre, if any (the lowest index, whatever the thread count).
    let on_coil = voltages
        .par_chunks_mut(k.max(1))
        .zip(poses.par_iter())
        .enumerate()
        .filter_map(|(j, (u, pose))| match model.voltages(pose, u) {
            Ok(()) => {
                noise.apply_indexed(u, args.seed, j as u64);
                None
            }
            Err(e) => Some((j, e)),
        })
        .min_by_key(|(j, _)| *j);
    if let Some((j, e)) = on_coil {
        return Err(match e {
            SimError::PoseOnCoil { coil, .. } => SimError::File {
                path: args.poses.clone(),
                line: j + 2,
                field: "x_mm,y_mm,z_mm".into(),
                reason: format!(
                    "the pose is at the centre of coil {coil}, where the dipole field is singular"
                ),
            },
            other => other,
        }
        .into());
    }
    write_voltages_flat(&args.out, k, &voltages)?;
    Ok(())
}
