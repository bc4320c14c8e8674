//! A raw 5-DOF solve as the measurement `z = (x, y, z, φ, θ)` of the constant-velocity filter
//! ([`ConstantVelocityKalman`]; docs/MODEL.md "Kalman filtering"), shared by the Kalman
//! experiment and the stream's tracker so that both filter the same way.
//!
//! From the second sample on (a prediction exists):
//! 1. `R` is linearised at the *prediction*, not at the raw solve. Evaluated at the raw pose, `R`
//!    follows the sample's own noise (a raw position nearer the coils gets a smaller `R`), which
//!    weights the samples by their errors and biases the track.
//! 2. The raw axis is written in the chart of the prediction: of `(φ + 2πk, θ + 2πm)` and
//!    `(φ + π + 2πk, −θ + 2πm)` nearest to it, the one of smaller Mahalanobis distance
//!    `νᵀ (P_pred + R)⁻¹ ν` over the angle block. Near θ = 0 or π, where φ is uncertain, this
//!    picks the chart point the filter expects rather than the one of smaller `|Δφ| + |Δθ|`.
//! 3. φ is left out where `√R_φφ` exceeds the limit given (near a pole, where the raw φ error is
//!    `axis error / sin θ`, far from Gaussian); the position–angle covariance of `R` is then
//!    dropped (the linearisation's coupling is not to be trusted there).
//! 4. Where φ is used, the second-order bias of the chart ([`chart_bias`]) is taken off the raw
//!    angles. The solve's axis error is a zero-mean tangent vector, but its (φ, θ) are not
//!    zero-mean: θ drifts away from the pole by `σ_φ-tangent² cot θ / 2`. Through the
//!    position–angle correlation of `R` that small bias reached the position, and at a tracker's
//!    rate, where the filter averages the noise away, it was what remained: preset b at
//!    −100 dBW, 100 Hz, smoothed position RMS 0.156 mm with it, 0.068 mm without (mean of seeds
//!    0–7; `tests/kalman.rs`).
//!
//! The first sample has no prediction: its `R` is at the raw pose as written in the caller's
//! chart, with step 3.

use super::constant_velocity_kalman::{Measurement, MeasurementCov, State, StateCov};
use crate::sim::Pose;
use crate::sim::direction::wrap_angle;
use glam::DVec3;
use std::f64::consts::PI;

/// The expected chart error `(E[δφ], E[δθ])` (rad) of an axis whose error is a zero-mean
/// Gaussian tangent vector with the chart covariance `r` (the angle block `r[(3..5, 3..5)]`, rad²)
/// at polar angle `theta` (rad), to second order in the error.
///
/// With the tangent error `a e_θ + b e_φ/|e_φ|` (so `δφ ≈ b / sin θ`, `δθ ≈ a`):
/// `θ = θ₀ + a + b² cot θ₀ / 2` and `φ = φ₀ + b / sin θ₀ − a b cot θ₀ / sin θ₀`, so with
/// `var b = R_φφ sin²θ₀` and `cov(a, b) = R_θφ sin θ₀`:
/// `E[δθ] = R_φφ sin θ₀ cos θ₀ / 2`, `E[δφ] = −R_θφ cot θ₀`.
///
/// `None` at a pole (`|sin θ| < 1e-9`), where the expansion does not hold; it is meant for
/// `√R_φφ` well below 1 rad.
pub fn chart_bias(theta: f64, r: &MeasurementCov) -> Option<(f64, f64)> {
    let (s, c) = theta.sin_cos();
    if s.abs() < 1e-9 {
        return None;
    }
    Some((-r[(4, 3)] * c / s, r[(3, 3)] * s * c / 2.0))
}

/// The pose of the first five state components.
pub fn state_pose(x: &State) -> Pose {
    Pose::new(DVec3::new(x[0], x[1], x[2]), x[3], x[4])
}

/// A raw solve made ready for the filter's update (module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseMeasurement {
    /// `(x, y, z, φ, θ)`, m and rad, in the chart of the prediction.
    pub z: Measurement,
    /// Its covariance, m² and rad².
    pub r: MeasurementCov,
    /// Whether φ takes part in the update.
    pub use_phi: bool,
}

impl PoseMeasurement {
    /// The first sample: `raw` as written (the caller picks its chart), `R = r_at(raw)`.
    pub fn first(raw: &Pose, max_phi_std_rad: f64, r_at: impl Fn(&Pose) -> MeasurementCov) -> Self {
        Self::finish(raw, r_at(raw), max_phi_std_rad)
    }

    /// A later sample: `raw` against the filter's prediction (`prior_state`, `prior_cov`, after
    /// its predict step), `R = r_at(prediction)`, steps 1–4 of the module documentation.
    pub fn at_prediction(
        raw: &Pose,
        prior_state: &State,
        prior_cov: &StateCov,
        max_phi_std_rad: f64,
        r_at: impl Fn(&Pose) -> MeasurementCov,
    ) -> Self {
        let predicted = state_pose(prior_state);
        let r = r_at(&predicted);
        let (phi, theta) = unwrap_to_prediction(raw, &predicted, prior_cov, &r);
        let mut m = Self::finish(&Pose::new(raw.position, phi, theta), r, max_phi_std_rad);
        if m.use_phi
            && let Some((b_phi, b_theta)) = chart_bias(predicted.theta, &m.r)
        {
            m.z[3] -= b_phi;
            m.z[4] -= b_theta;
        }
        m
    }

    fn finish(z: &Pose, mut r: MeasurementCov, max_phi_std_rad: f64) -> Self {
        let use_phi = r[(3, 3)].sqrt() <= max_phi_std_rad;
        if !use_phi {
            // Near a pole the linearised covariance couples position and θ strongly (the φ
            // column of J vanishes), and the filter, trusting that coupling, let one raw sample's
            // position error through in full (layout b, seed 64, t = 89 s: the filtered y moved
            // 7.7 mm on a 4.5 mm-std measurement and stayed off). There the position and angle
            // blocks are used as independent.
            for i in 0..3 {
                for j in 3..5 {
                    r[(i, j)] = 0.0;
                    r[(j, i)] = 0.0;
                }
            }
        }
        let p = z.position;
        Self {
            z: Measurement::new(p.x, p.y, p.z, z.phi, z.theta),
            r,
            use_phi,
        }
    }
}

/// Step 2 of the module documentation: the raw angles in the chart of `predicted`.
fn unwrap_to_prediction(
    raw: &Pose,
    predicted: &Pose,
    prior_cov: &StateCov,
    r: &MeasurementCov,
) -> (f64, f64) {
    let (ref_phi, ref_theta) = (predicted.phi, predicted.theta);
    let near = |p: f64, t: f64| {
        (
            ref_phi + wrap_angle(p - ref_phi),
            ref_theta + wrap_angle(t - ref_theta),
        )
    };
    let s = nalgebra::Matrix2::new(
        prior_cov[(3, 3)] + r[(3, 3)],
        prior_cov[(3, 4)] + r[(3, 4)],
        prior_cov[(4, 3)] + r[(4, 3)],
        prior_cov[(4, 4)] + r[(4, 4)],
    );
    let chol = s.cholesky();
    let candidates = [near(raw.phi, raw.theta), near(raw.phi + PI, -raw.theta)];
    let mut best = candidates[0];
    let mut best_d = f64::INFINITY;
    for c in candidates {
        let nu = nalgebra::Vector2::new(c.0 - ref_phi, c.1 - ref_theta);
        let d = chol
            .as_ref()
            .map_or(nu.norm_squared(), |ch| nu.dot(&ch.solve(&nu)));
        if d < best_d {
            best_d = d;
            best = c;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::direction::{angles_from_axis, axis_derivatives, axis_from_angles};
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// `chart_bias` against a Monte Carlo of tangent errors converted to (φ, θ) exactly.
    #[test]
    fn chart_bias_is_the_mean_chart_error_of_a_tangent_gaussian() {
        let (phi0, theta0) = (40f64.to_radians(), 30f64.to_radians());
        // Tangent std along e_θ and along the unit e_φ, and their correlation.
        let (sa, sb, rho) = (0.04, 0.06, 0.5);
        let (e_phi, e_theta) = axis_derivatives(phi0, theta0);
        let e_phi_unit = e_phi / e_phi.length();
        let n0 = axis_from_angles(phi0, theta0);
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let n = 400_000;
        let (mut sum_phi, mut sum_theta, mut sq_phi, mut sq_theta) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..n {
            let g1: f64 = StandardNormal.sample(&mut rng);
            let g2: f64 = StandardNormal.sample(&mut rng);
            let a = sa * g1;
            let b = sb * (rho * g1 + (1.0 - rho * rho).sqrt() * g2);
            // The exponential map: a rotation by |t| about n × t.
            let t = a * e_theta + b * e_phi_unit;
            let len = t.length();
            let axis = n0 * len.cos() + t / len * len.sin();
            let (p, th) = angles_from_axis(axis).unwrap();
            let (dp, dt) = (wrap_angle(p - phi0), th - theta0);
            sum_phi += dp;
            sum_theta += dt;
            sq_phi += dp * dp;
            sq_theta += dt * dt;
        }
        let nf = n as f64;
        let (m_phi, m_theta) = (sum_phi / nf, sum_theta / nf);
        let se_phi = (sq_phi / nf - m_phi * m_phi).sqrt() / nf.sqrt();
        let se_theta = (sq_theta / nf - m_theta * m_theta).sqrt() / nf.sqrt();
        // The chart covariance of the same errors: δφ = b / sin θ₀, δθ = a.
        let s = theta0.sin();
        let mut r = MeasurementCov::zeros();
        r[(3, 3)] = sb * sb / (s * s);
        r[(4, 4)] = sa * sa;
        r[(3, 4)] = rho * sa * sb / s;
        r[(4, 3)] = r[(3, 4)];
        let (b_phi, b_theta) = chart_bias(theta0, &r).unwrap();
        // b_θ = 3.1e-3 rad, b_φ = −4.2e-3 rad; standard errors ≈ 6e-5 and 1.9e-4; the
        // expansion's next terms are O(σ⁴) ≈ 1e-5. Four standard errors plus 5 % of the bias.
        assert!(
            (m_theta - b_theta).abs() <= 4.0 * se_theta + 0.05 * b_theta.abs(),
            "θ: Monte Carlo {m_theta:e} ± {se_theta:e}, formula {b_theta:e}"
        );
        assert!(
            (m_phi - b_phi).abs() <= 4.0 * se_phi + 0.05 * b_phi.abs(),
            "φ: Monte Carlo {m_phi:e} ± {se_phi:e}, formula {b_phi:e}"
        );
        // Not a trivially small bias: both are many standard errors from zero.
        assert!(b_theta.abs() > 20.0 * se_theta && b_phi.abs() > 10.0 * se_phi);
    }

    #[test]
    fn chart_bias_is_none_at_a_pole() {
        let r = MeasurementCov::identity();
        assert!(chart_bias(0.0, &r).is_none());
        assert!(chart_bias(PI, &r).is_none());
        assert!(chart_bias(0.5, &r).is_some());
    }

    /// The raw axis comes back in the chart of the prediction: (φ + π, −θ) of the same axis is
    /// picked when the prediction sits on that side.
    #[test]
    fn the_raw_angles_are_written_in_the_predictions_chart() {
        let raw = Pose::new(
            DVec3::new(0.0, 0.0, 0.3),
            30f64.to_radians(),
            60f64.to_radians(),
        );
        let mut prior = State::zeros();
        prior[2] = 0.3;
        prior[3] = (30.0f64 + 180.0 + 360.0).to_radians();
        prior[4] = -61f64.to_radians();
        let p = StateCov::identity() * 1e-4;
        let r_at = |_: &Pose| MeasurementCov::identity() * 1e-4;
        let m = PoseMeasurement::at_prediction(&raw, &prior, &p, 10f64.to_radians(), r_at);
        assert!(m.use_phi);
        let same = axis_from_angles(m.z[3], m.z[4]).dot(raw.axis());
        assert!(
            (same - 1.0).abs() < 1e-6,
            "the same axis up to the bias correction"
        );
        assert!((m.z[3] - prior[3]).abs() < 0.01 && (m.z[4] - prior[4]).abs() < 0.03);
    }
}
