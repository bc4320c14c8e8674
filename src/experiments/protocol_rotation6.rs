//! The rotation test of the accuracy protocol ([`super::accuracy_protocol`]) for a 6-DOF
//! sensor (docs/MODEL.md "Beyond the paper"): what a 5-DOF sensor cannot show, the turn about
//! its own axis, beside the protocol's turn about the world z axis.
//!
//! At the protocol's rotation centre the sensor starts with its mean coil axis along +x
//! (`R₀ = Ry(90°)` after the fixed rotation taking the mean axis to the sensor z axis) and turns
//! in `rotation_steps` steps of `rotation_step_rad`:
//! - **about z**: `R_k = Rz(k Δ) R₀` (the 5-DOF protocol's turn, the mean axis staying
//!   perpendicular to z);
//! - **roll**: `R_k = R₀ Rₐ(k Δ)`, a turn about the sensor's own mean axis `a`.
//!
//! Each orientation is measured `samples` times with white noise (sample `s` of orientation k of
//! turn t draws stream `first_stream + (t (steps + 1) + k) samples + s`) and solved from the truth
//! ([`solve6`], as the protocol's solves); the mean rotation of the samples is the normalised sum
//! of their quaternions, each taken on the hemisphere of the truth (the chordal L2 mean, exact
//! to second order in the spread). The measured step is the rotation angle of
//! `R̄_{k+1} R̄_kᵀ`, its error the measured step minus Δ: mean, SD (signed) and largest |error|.

use super::accuracy_protocol::{ProtocolConfig, Spread};
use crate::sim::measurement_simulator::MeasurementSimulator;
use crate::sim::pose_solver::SolverOptions;
use crate::sim::pose6::{Pose6, quat_log};
use crate::sim::pose6_solver::solve6;
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{ForwardModel, Layout, NoiseModel, SimError};
use glam::{DQuat, DVec3};
use rayon::prelude::*;

/// The outcome of the 6-DOF rotation test.
#[derive(Clone, Debug, PartialEq)]
pub struct Rotation6Result {
    /// Step errors of the turn about z, rad.
    pub about_z_errors_rad: Vec<f64>,
    /// Step errors of the roll about the sensor's mean axis, rad.
    pub roll_errors_rad: Vec<f64>,
    /// Failed solves over both turns.
    pub failed: usize,
}

impl Rotation6Result {
    /// Spread of the about-z step errors, degrees.
    pub fn about_z_deg(&self) -> Spread {
        Spread::of(&deg(&self.about_z_errors_rad))
    }

    /// Spread of the roll step errors, degrees.
    pub fn roll_deg(&self) -> Spread {
        Spread::of(&deg(&self.roll_errors_rad))
    }

    /// `{"about_z_error_deg": {"mean", "sd", "max"}, "roll_error_deg": {…}, "failed"}`.
    pub fn to_json(&self) -> serde_json::Value {
        let s = |r: Spread| serde_json::json!({"mean": r.mean, "sd": r.sd, "max": r.max_abs});
        serde_json::json!({
            "about_z_error_deg": s(self.about_z_deg()),
            "roll_error_deg": s(self.roll_deg()),
            "failed": self.failed,
        })
    }
}

fn deg(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| x.to_degrees()).collect()
}

/// The true orientations of both turns (module documentation): `[about z, roll]`, each
/// `rotation_steps + 1` rotations.
pub fn rotation6_poses(config: &ProtocolConfig, mean_axis: DVec3) -> [Vec<Pose6>; 2] {
    let align = DQuat::from_rotation_arc(mean_axis, DVec3::Z);
    let r0 = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2) * align;
    let step = config.rotation_step_rad;
    let n = config.rotation_steps + 1;
    let c = config.rotation_centre;
    [
        (0..n)
            .map(|k| Pose6::new(c, DQuat::from_rotation_z(k as f64 * step) * r0))
            .collect(),
        (0..n)
            .map(|k| Pose6::new(c, r0 * DQuat::from_axis_angle(mean_axis, k as f64 * step)))
            .collect(),
    ]
}

/// Runs both turns on the 6-DOF sensor of `layout` measured by its true system (distorters, and
/// its `[electronics]` chain unless `noise` is `None`) with `noise` (seed, streams from
/// `first_stream`). Errors for a layout without `[[sensor.coil]]` tables, an unobservable roll,
/// fewer than two samples or a pose on a coil.
pub fn rotation_test6(
    layout: &Layout,
    noise: NoiseModel,
    seed: u64,
    first_stream: u64,
    config: &ProtocolConfig,
) -> Result<Rotation6Result, SimError> {
    let coils = &layout.sensor_coils;
    if coils.is_empty() {
        return Err(SimError::invalid(
            "sensor",
            "the 6-DOF rotation test needs [[sensor.coil]] tables",
        ));
    }
    SensorCoilPlacement::check_all(coils)?;
    if config.samples < 2 || config.rotation_steps == 0 {
        return Err(SimError::invalid(
            "samples",
            "the rotation test needs two samples and one step",
        ));
    }
    let mean_axis = SensorCoilPlacement::mean_axis(coils)
        .ok_or_else(|| SimError::invalid("sensor", "the coil axes cancel out"))?;
    // The true system (distorters, chain) measures; the tracker's undistorted model solves.
    let sim = MeasurementSimulator::new(layout, noise, seed)?;
    let model = ForwardModel::new(&Layout {
        sensor_coils: Vec::new(),
        ..layout.clone()
    })?;
    let options = SolverOptions::for_noise_sigma(sim.solver_sigma_v());
    let m = model.n_coils() * coils.len();
    let samples = config.samples as u64;
    let mut out = Rotation6Result {
        about_z_errors_rad: Vec::new(),
        roll_errors_rad: Vec::new(),
        failed: 0,
    };
    for (t, poses) in rotation6_poses(config, mean_axis).iter().enumerate() {
        let mut means = Vec::with_capacity(poses.len());
        for (k, truth) in poses.iter().enumerate() {
            let base = first_stream + (t * poses.len() + k) as u64 * samples;
            let solves: Vec<(DQuat, bool)> = (0..samples)
                .into_par_iter()
                .map(|s| {
                    let mut u = vec![0.0; m];
                    sim.measure6_in_phase(noise, seed, coils, truth, base + s, &mut u)?;
                    let r = solve6(&model, coils, &u, truth, options)?;
                    Ok((r.pose.rotation, r.converged))
                })
                .collect::<Result<_, SimError>>()?;
            out.failed += solves.iter().filter(|(_, c)| !c).count();
            let sum = solves
                .iter()
                .fold(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0), |acc, (q, _)| {
                    let q = if q.dot(truth.rotation) < 0.0 { -*q } else { *q };
                    acc + q
                });
            means.push(sum.normalize());
        }
        let errors = means
            .windows(2)
            .map(|w| quat_log(w[1] * w[0].inverse()).length() - config.rotation_step_rad)
            .collect();
        if t == 0 {
            out.about_z_errors_rad = errors;
        } else {
            out.roll_errors_rad = errors;
        }
    }
    Ok(out)
}
