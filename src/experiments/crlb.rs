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
use crate::sim::{ForwardModel, Layout, NoiseModel, Pose, SimError, SolverOptions};
use nalgebra::{Cholesky, Matrix5};
use rayon::prelude::*;

/// The lower bounds at one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CrlbStd {
    /// Lower bound of the RMS 3-D position error, metres.
    pub position_std_m: f64,
    /// Lower bound of the RMS axis angle error, radians.
    pub axis_std_rad: f64,
}

/// Columns are scaled to unit norm before the rank test; a reciprocal condition number below
/// this counts as singular.
pub const MIN_RECIPROCAL_CONDITION: f64 = 1e-12;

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

/// `(JᵀJ)⁻¹`, or `None` when JᵀJ is singular to within [`MIN_RECIPROCAL_CONDITION`] after
/// scaling its columns to unit norm (so that metres and radians do not bias the test).
///
/// The scaled matrix `B` (unit diagonal) is inverted by Cholesky; its reciprocal condition number
/// is estimated as `1 / (tr B · tr B⁻¹)`, which lies within a factor 25 below the 2-norm one
/// `λ_min / λ_max` (for a 5×5 positive definite matrix `λ_max ≤ tr B ≤ 5 λ_max` and
/// `1/λ_min ≤ tr B⁻¹ ≤ 5/λ_min`). Cholesky rather than an eigendecomposition because the layout
/// objectives invert one matrix per pose and evaluation: it is several times cheaper
/// (`benches/optimizer.rs`, `crlb_726`).
pub fn inverse_normal_matrix(a: &Matrix5<f64>) -> Option<Matrix5<f64>> {
    let d: [f64; 5] = std::array::from_fn(|i| a[(i, i)].sqrt());
    if d.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return None;
    }
    let b = Matrix5::from_fn(|i, j| a[(i, j)] / (d[i] * d[j]));
    let b_inv = Cholesky::new(b)?.inverse();
    let trace_inv = b_inv.trace();
    if !(trace_inv.is_finite() && trace_inv > 0.0)
        || 1.0 / (5.0 * trace_inv) <= MIN_RECIPROCAL_CONDITION
        || (0..5).any(|i| b_inv[(i, i)] <= 0.0)
    {
        return None;
    }
    Some(Matrix5::from_fn(|i, j| b_inv[(i, j)] / (d[i] * d[j])))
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
