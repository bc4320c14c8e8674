//! Cramér–Rao lower bounds of the 5-DOF pose — beyond the paper (issue 3, item 4).
//!
//! With white Gaussian noise of standard deviation σ on each of the k channels, the Fisher
//! information of the pose is `F = JᵀJ / σ²` (Kay, "Fundamentals of Statistical Signal
//! Processing: Estimation Theory", eq. 3.31), J the k×5 Jacobian of the voltages. J is taken in a
//! well-conditioned parametrisation: the position (x, y, z) and two small rotation angles (a, b)
//! of the axis in its tangent plane, `n' ≈ n + a e1 + b e2` with `(e1, e2)` from
//! [`tangent_basis`] — the (φ, θ) parametrisation is singular at θ = 0 and π, where ∂U/∂φ
//! vanishes. The covariance of any unbiased estimator is at least `F⁻¹ = σ² (JᵀJ)⁻¹`, and
//!
//! - `position_std_m = √(trace of the position block of F⁻¹)`: the smallest achievable RMS of the
//!   3-D position error `|x̂ − x|`, metres;
//! - `axis_std_rad = √(trace of the angle block)`: the smallest RMS of the angle between the true
//!   and the estimated axis (to first order `√(a² + b²)`), radians.
//!
//! The bound is local (first order in σ): it is what the least-squares solve of eq. 4 attains when
//! the noise is small against the signal, and it is checked against the Monte-Carlo spread of
//! repeated noisy solves ([`monte_carlo_spread`]). Both scale linearly with σ. Where J has rank
//! below 5 (fewer than five useful channels) or the pose is on a coil centre, there is no bound:
//! [`crlb_at`] returns `None`.

use crate::sim::direction::{angle_between, tangent_basis};
use crate::sim::forward_model::ChannelDerivatives;
use crate::sim::pose_solver::solve_with_retries;
use crate::sim::pose6::Pose6;
use crate::sim::pose6_solver::crlb6_at;
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{ForwardModel, Layout, NoiseModel, Pose, SimError, SolverOptions};
use nalgebra::Matrix5;
use rayon::prelude::*;

/// The lower bounds at one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrlbStd {
    /// Lower bound of the RMS 3-D position error, metres.
    pub position_std_m: f64,
    /// Lower bound of the RMS axis angle error, radians.
    pub axis_std_rad: f64,
}

pub use crate::sim::fisher_inverse::{MIN_RECIPROCAL_CONDITION, inverse_normal_matrix};

/// `JᵀJ` (no σ) in the tangent parametrisation `(x, y, z, a, b)`; `None` on a coil centre.
pub fn normal_matrix(model: &ForwardModel, pose: &Pose) -> Option<Matrix5<f64>> {
    let axis = pose.axis();
    let (e1, e2) = tangent_basis(axis);
    let mut derivs = vec![ChannelDerivatives::default(); model.n_coils()];
    model
        .derivatives_at(pose.position, axis, &mut derivs)
        .ok()?;
    let mut a = Matrix5::zeros();
    for c in &derivs {
        let row = c.tangent_row(e1, e2);
        for i in 0..5 {
            for j in 0..5 {
                a[(i, j)] += row[i] * row[j];
            }
        }
    }
    Some(a)
}

/// The Cramér–Rao bounds at `pose` for noise σ = `sigma_v` volts per channel (see the module
/// documentation). `None` where the Fisher matrix is singular or the pose is on a coil centre.
pub fn crlb_at(model: &ForwardModel, pose: &Pose, sigma_v: f64) -> Option<CrlbStd> {
    let inv = inverse_normal_matrix(&normal_matrix(model, pose)?)?;
    let sigma = sigma_v.abs();
    let position_var = inv[(0, 0)] + inv[(1, 1)] + inv[(2, 2)];
    let axis_var = inv[(3, 3)] + inv[(4, 4)];
    Some(CrlbStd {
        position_std_m: sigma * position_var.sqrt(),
        axis_std_rad: sigma * axis_var.sqrt(),
    })
}

/// The bounds of `layout` at every pose, in parallel; `None` entries where singular.
/// With [`NoiseModel::None`] every bound is 0.
pub fn crlb_map(
    layout: &Layout,
    poses: &[Pose],
    noise: NoiseModel,
) -> Result<Vec<Option<CrlbStd>>, SimError> {
    let model = ForwardModel::new(layout)?;
    let sigma = noise.sigma_v();
    Ok(poses
        .par_iter()
        .map(|p| crlb_at(&model, p, sigma))
        .collect())
}

/// The lower bounds at one pose of a 6-DOF sensor (a layout with `[[sensor.coil]]` tables), from
/// the components of [`crlb6_at`]: the covariance `σ² (JᵀJ)⁻¹` of `(δx, δy, δz, ωx, ωy, ωz)`,
/// `ω` the small rotation vector in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crlb6Std {
    /// Lower bound of the RMS 3-D position error, metres: `√(tr Σ_p)`.
    pub position_std_m: f64,
    /// Lower bound of the RMS rotation angle error (the angle of `R̂ Rᵀ`, to first order `|ω|`),
    /// radians: `√(tr Σ_ω)`.
    pub rotation_std_rad: f64,
    /// Lower bound of the RMS roll error about the sensor's mean coil axis `m = R ā`, radians:
    /// `√(mᵀ Σ_ω m)`.
    pub roll_std_rad: f64,
}

/// The 6-DOF bounds of `layout`'s sensor coils at every pose, in parallel; `None` entries where
/// the Fisher matrix is singular or a sensor coil is on a transmitter's centre. With
/// [`NoiseModel::None`] every bound is 0. Errors when the layout has no valid 6-DOF sensor.
pub fn crlb6_map(
    layout: &Layout,
    poses: &[Pose6],
    noise: NoiseModel,
) -> Result<Vec<Option<Crlb6Std>>, SimError> {
    let coils = &layout.sensor_coils;
    SensorCoilPlacement::check_all(coils)?;
    let model = ForwardModel::new(&Layout {
        sensor_coils: Vec::new(),
        ..layout.clone()
    })?;
    let sigma = noise.sigma_v().abs();
    poses
        .par_iter()
        .map(|p| match crlb6_at(&model, coils, p, sigma) {
            Ok(c) => Ok(c.map(|c| Crlb6Std {
                position_std_m: c.position_m.iter().map(|s| s * s).sum::<f64>().sqrt(),
                rotation_std_rad: c.rotation_rad.iter().map(|s| s * s).sum::<f64>().sqrt(),
                roll_std_rad: c.roll_rad,
            })),
            Err(SimError::PoseOnCoil { .. }) => Ok(None),
            Err(e) => Err(e),
        })
        .collect()
}

/// The spread of repeated noisy solves at one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonteCarloSpread {
    /// RMS of the 3-D position error over the draws, metres.
    pub position_rms_m: f64,
    /// RMS of the axis angle error over the draws, radians.
    pub axis_rms_rad: f64,
    /// Number of noise draws.
    pub draws: usize,
    /// Draws whose solve did not converge (their errors are included).
    pub failed: usize,
}

/// Solves `draws` noisy measurements of `pose` (noise from [`NoiseModel::stream`]`(seed, d)` for
/// draw d), each from the true pose with the retries of docs/MODEL.md, and returns the RMS errors: the
/// empirical counterpart of [`crlb_at`]. In parallel.
pub fn monte_carlo_spread(
    model: &ForwardModel,
    pose: &Pose,
    noise: NoiseModel,
    draws: usize,
    seed: u64,
) -> Result<MonteCarloSpread, SimError> {
    let clean = model.voltages_vec(pose)?;
    let options = SolverOptions::for_noise_sigma(noise.sigma_v());
    let results: Vec<(f64, f64, bool)> = (0..draws)
        .into_par_iter()
        .map(|d| {
            let mut u = clean.clone();
            noise.apply_indexed(&mut u, seed, d as u64);
            let r = solve_with_retries(model, &u, pose, options)?;
            Ok((
                pose.position.distance_squared(r.pose.position),
                angle_between(pose.axis(), r.pose.axis()).powi(2),
                r.converged,
            ))
        })
        .collect::<Result<_, SimError>>()?;
    let n = results.len().max(1) as f64;
    Ok(MonteCarloSpread {
        position_rms_m: (results.iter().map(|r| r.0).sum::<f64>() / n).sqrt(),
        axis_rms_rad: (results.iter().map(|r| r.1).sum::<f64>() / n).sqrt(),
        draws,
        failed: results.iter().filter(|r| !r.2).count(),
    })
}
