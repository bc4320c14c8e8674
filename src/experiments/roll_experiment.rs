//! `emtsim experiment roll`: the roll error of a two-coil 6-DOF sensor against the angle α
//! between its coils, by Monte-Carlo beside the Cramér–Rao bound.
//!
//! For each α the sensor has two coils at the origin with axes `±α/2` from the sensor z axis in
//! its x–z plane (`n(0°, α/2)` and `n(180°, α/2)`), the electrical parameters of the layout's
//! sensor. At every test pose, `draws` noisy measurements (seed, stream `pose · draws + draw`)
//! are solved from the truth. Reported per α: the RMS roll error over all solves, the RMS over the
//! poses of the Cramér–Rao roll std ([`crlb6_at`]), and the model's (docs/MODEL.md) approximation
//! `σ_axis / (√2 sin(α/2))` with `σ_axis` the per-component axis bound of one coil at the
//! sensor pose with its position known ([`axis_std_known_position`]: the two coils share the
//! position, which the 6-DOF fit then measures from both).

use crate::sim::direction::tangent_basis;
use crate::sim::forward_model::ChannelDerivatives;
use crate::sim::pose_solver::SolverOptions;
use crate::sim::pose6::{Pose6, Pose6Errors};
use crate::sim::pose6_solver::{crlb6_at, solve6, voltages6};
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{ForwardModel, Layout, NoiseModel, SimError};
use glam::DVec3;
use rayon::prelude::*;

/// One coil angle's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RollRow {
    /// Angle between the coil axes, degrees.
    pub coil_angle_deg: f64,
    /// RMS roll error of the Monte-Carlo solves, degrees.
    pub roll_rms_deg: f64,
    /// RMS over the poses of the Cramér–Rao roll std, degrees.
    pub roll_crlb_deg: f64,
    /// RMS over the poses of `σ_axis/(√2 sin(α/2))`, degrees.
    pub roll_approx_deg: f64,
    /// RMS rotation angle error, degrees.
    pub rotation_rms_deg: f64,
    /// RMS position error, mm.
    pub position_rms_mm: f64,
    /// Solves that did not converge.
    pub failed: usize,
    /// Solves in all (poses × draws).
    pub solves: usize,
}

/// The two-coil sensor at angle `alpha_rad` (module documentation).
pub fn two_coil_sensor(alpha_rad: f64) -> Vec<SensorCoilPlacement> {
    let h = (alpha_rad / 2.0).to_degrees();
    vec![
        SensorCoilPlacement::from_mm_deg(0.0, h, [0.0; 3]),
        SensorCoilPlacement::from_mm_deg(180.0, h, [0.0; 3]),
    ]
}

/// Runs the experiment over `angles_deg` at `poses` (module documentation). Errors for an angle
/// outside (0°, 180°), a noise-free run (the roll error is then zero) or a pose on a coil.
pub fn roll_experiment(
    base: &Layout,
    angles_deg: &[f64],
    poses: &[Pose6],
    draws: usize,
    noise: NoiseModel,
    seed: u64,
) -> Result<Vec<RollRow>, SimError> {
    let sigma = noise.sigma_v();
    if sigma == 0.0 {
        return Err(SimError::invalid(
            "noise",
            "the roll experiment needs noise",
        ));
    }
    if draws == 0 || poses.is_empty() {
        return Err(SimError::invalid(
            "draws",
            "needs at least one pose and one draw",
        ));
    }
    let options = SolverOptions::for_noise_sigma(sigma);
    let model = ForwardModel::new(&Layout {
        sensor_coils: Vec::new(),
        ..base.clone()
    })?;
    let mut rows = Vec::with_capacity(angles_deg.len());
    for &alpha in angles_deg {
        if !(alpha > 0.0 && alpha < 180.0) {
            return Err(SimError::invalid(
                "coil angle",
                format!("{alpha}° must be between 0° and 180°"),
            ));
        }
        let coils = two_coil_sensor(alpha.to_radians());
        let mean_axis = DVec3::Z;
        let m = model.n_coils() * coils.len();
        let mut crlb2 = 0.0;
        let mut approx2 = 0.0;
        for p in poses {
            let c = crlb6_at(&model, &coils, p, sigma)?.ok_or_else(|| {
                SimError::invalid("pose", "the Fisher information is singular there")
            })?;
            crlb2 += c.roll_rad * c.roll_rad;
            let (cp, ca) = p.coil_in_world(&coils[0]);
            let axis = axis_std_known_position(&model, cp, ca, sigma)?;
            let a = axis / (2f64.sqrt() * (alpha.to_radians() / 2.0).sin());
            approx2 += a * a;
        }
        let errors: Vec<(Pose6Errors, bool)> = (0..poses.len() * draws)
            .into_par_iter()
            .map(|k| {
                let truth = &poses[k / draws];
                let mut u = vec![0.0; m];
                voltages6(&model, &coils, truth, &mut u)?;
                noise.apply_indexed(&mut u, seed, k as u64);
                let r = solve6(&model, &coils, &u, truth, options)?;
                Ok((Pose6Errors::between(truth, &r.pose, mean_axis), r.converged))
            })
            .collect::<Result<_, SimError>>()?;
        let n = errors.len() as f64;
        let rms = |f: &dyn Fn(&Pose6Errors) -> f64| {
            (errors.iter().map(|(e, _)| f(e).powi(2)).sum::<f64>() / n).sqrt()
        };
        rows.push(RollRow {
            coil_angle_deg: alpha,
            roll_rms_deg: rms(&|e| e.roll_rad).to_degrees(),
            roll_crlb_deg: (crlb2 / poses.len() as f64).sqrt().to_degrees(),
            roll_approx_deg: (approx2 / poses.len() as f64).sqrt().to_degrees(),
            rotation_rms_deg: rms(&|e| e.rotation_rad).to_degrees(),
            position_rms_mm: rms(&|e| e.position_m) * 1e3,
            failed: errors.iter().filter(|(_, c)| !c).count(),
            solves: errors.len(),
        });
    }
    Ok(rows)
}

/// The per-component Cramér–Rao std (rad) of one coil's axis at `position` (m) with axis `axis`
/// when the position is known: `σ √(tr(A⁻¹)/2)` with `A` the 2×2 normal matrix of the axis
/// tangent columns `∂U/∂n · e1`, `∂U/∂n · e2`. Errors on a coil centre; NaN where `A` is
/// singular.
pub fn axis_std_known_position(
    model: &ForwardModel,
    position: DVec3,
    axis: DVec3,
    sigma_v: f64,
) -> Result<f64, SimError> {
    let mut d = vec![ChannelDerivatives::default(); model.n_coils()];
    model.derivatives_at(position, axis, &mut d)?;
    let (e1, e2) = tangent_basis(axis);
    let (mut a11, mut a12, mut a22) = (0.0, 0.0, 0.0);
    for c in &d {
        let r = c.tangent_row(e1, e2);
        a11 += r[3] * r[3];
        a12 += r[3] * r[4];
        a22 += r[4] * r[4];
    }
    let det = a11 * a22 - a12 * a12;
    if det <= 0.0 {
        return Ok(f64::NAN);
    }
    Ok(sigma_v * ((a11 + a22) / det / 2.0).sqrt())
}
