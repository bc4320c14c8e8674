//! A constant-velocity Kalman filter over the 6-DOF pose on ℝ³ × SO(3): a multiplicative
//! (error-state) filter with a rotation-vector error (docs/MODEL.md "Kalman filtering", "Beyond
//! the paper"), and its Rauch–Tung–Striebel smoother.
//!
//! # Why an error state and not a quaternion state
//! A quaternion in the state vector has four components for three degrees of freedom: its
//! covariance is singular along the unit-norm constraint, and every update leaves the sphere and
//! has to be renormalised by hand, which the covariance does not know about. Euler angles (the
//! 5-DOF filter's φ, θ) have poles where a component is undefined. The multiplicative filter
//! (Lefferts, Markley & Shuster 1982; Markley 2003, "Attitude error representations for Kalman
//! filtering", J. Guid. Control Dyn. 26) keeps the rotation as a unit quaternion outside the
//! linear algebra and estimates a small rotation vector `δθ` about it: a minimal, three-component
//! error with no singularity anywhere on SO(3). It is also exactly the parameterisation of the
//! 6-DOF solver ([`crate::sim::pose6_solver`]: `R ← exp([ω]×) R`, world frame), so the solve's
//! covariance `σ² (JᵀJ)⁻¹` is the measurement covariance of the filter without any conversion.
//!
//! # The model
//! Nominal state: position `p`, rotation `R` (`world_from_sensor`), velocity `v`, angular velocity
//! `ω` (world frame; m, m/s, rad/s). Truth = nominal ⊞ error, with the error
//! `e = (δp, δθ, δv, δω)` (12 components, in this order): `p = p̂ + δp`, `R = exp([δθ]×) R̂`,
//! `v = v̂ + δv`, `ω = ω̂ + δω`.
//!
//! - Motion: `p ← p + v Δt`, `R ← exp([ω Δt]×) R`, `v`, `ω` constant. To first order the error
//!   moves as `δp ← δp + Δt δv`, `δθ ← Φ δθ + J_l(ω̂ Δt) Δt δω` with `Φ = exp([ω̂ Δt]×)` (the
//!   rotation of the step) and `J_l` the left Jacobian of `exp` ([`left_jacobian`]).
//! - Process noise: the discrete white-noise acceleration model per coordinate, as the 5-DOF
//!   filter's ([`super::constant_velocity_kalman::process_covariance`]), σ_a for position and
//!   for the rotation-vector components.
//! - Measurement: a 6-DOF solve `(p_z, R_z)` with covariance `R₆` (6×6, in `(δp, δθ)`);
//!   innovation `ν = (p_z − p̂, log(R_z R̂ᵀ))` (the shortest rotation, |ν_θ| ≤ π, so no
//!   unwrapping), `H = [I₆ 0]`; Joseph-form update of `P`.
//! - Injection and reset: `p̂ += δp`, `R̂ ← exp([δθ]×) R̂`, …, and the error covariance is carried
//!   to the new nominal with `G = diag(I, I − ½[δθ]×, I, I)`: `P ← G P Gᵀ` (Markley 2003).
//!
//! The smoother runs backward with the same ⊞/⊟: `C_k = P_{k|k} F_kᵀ P_{k+1|k}⁻¹`,
//! `x_{k|N} = x_{k|k} ⊞ C_k (x_{k+1|N} ⊟ x_{k+1|k})`,
//! `P_{k|N} = P_{k|k} + C_k (P_{k+1|N} − P_{k+1|k}) C_kᵀ`, where `a ⊟ b = (p_a − p_b, log(R_a R_bᵀ),
//! v_a − v_b, ω_a − ω_b)`.

use super::constant_velocity_kalman::{ProcessNoise, process_covariance};
use crate::sim::SimError;
use crate::sim::pose6::{Pose6, quat_exp, quat_log};
use glam::{DMat3, DQuat, DVec3};
use nalgebra::{SMatrix, SVector};

/// The error state `(δp, δθ, δv, δω)`, SI.
pub type ErrorState = SVector<f64, 12>;
/// A 12×12 error covariance.
pub type ErrorCov = SMatrix<f64, 12, 12>;
/// A 6-DOF measurement error `(δp, δθ)` (m, rad).
pub type Measurement6 = SVector<f64, 6>;
/// A 6×6 measurement covariance (m², rad²).
pub type Measurement6Cov = SMatrix<f64, 6, 6>;

/// The nominal state of the filter (module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nominal6 {
    /// Position, m.
    pub position: DVec3,
    /// `world_from_sensor`.
    pub rotation: DQuat,
    /// Velocity, m/s.
    pub velocity: DVec3,
    /// Angular velocity in the world frame, rad/s.
    pub angular_velocity: DVec3,
}

impl Nominal6 {
    /// The pose part.
    pub fn pose(&self) -> Pose6 {
        Pose6::new(self.position, self.rotation)
    }

    /// `self ⊞ e`.
    pub fn plus(&self, e: &ErrorState) -> Self {
        let v = |i: usize| DVec3::new(e[i], e[i + 1], e[i + 2]);
        Self {
            position: self.position + v(0),
            rotation: (quat_exp(v(3)) * self.rotation).normalize(),
            velocity: self.velocity + v(6),
            angular_velocity: self.angular_velocity + v(9),
        }
    }

    /// `self ⊟ other`: the error that takes `other` to `self`.
    pub fn minus(&self, other: &Self) -> ErrorState {
        let parts = [
            self.position - other.position,
            quat_log(self.rotation * other.rotation.inverse()),
            self.velocity - other.velocity,
            self.angular_velocity - other.angular_velocity,
        ];
        ErrorState::from_fn(|i, _| parts[i / 3][i % 3])
    }

    /// The motion over `dt_s`.
    pub fn predicted(&self, dt_s: f64) -> Self {
        Self {
            position: self.position + self.velocity * dt_s,
            rotation: (quat_exp(self.angular_velocity * dt_s) * self.rotation).normalize(),
            ..*self
        }
    }
}

/// The error transition `F` of one step at angular velocity `omega` (module documentation).
pub fn error_transition(dt_s: f64, omega: DVec3) -> ErrorCov {
    let step = omega * dt_s;
    let phi = DMat3::from_quat(quat_exp(step));
    let jl = left_jacobian(step);
    let mut f = ErrorCov::identity();
    for i in 0..3 {
        f[(i, i + 6)] = dt_s;
        for j in 0..3 {
            f[(3 + i, 3 + j)] = phi.col(j)[i];
            f[(3 + i, 9 + j)] = jl.col(j)[i] * dt_s;
        }
    }
    f
}

/// The left Jacobian of `exp` on SO(3): `exp(φ + δ) ≈ exp(J_l(φ) δ) exp(φ)`,
/// `J_l = I + (1 − cos a)/a² [φ]× + (a − sin a)/a³ [φ]×²`, `a = |φ|` (series below 1e-4 rad).
pub fn left_jacobian(phi: DVec3) -> DMat3 {
    let a = phi.length();
    let k = DMat3::from_cols(
        DVec3::new(0.0, phi.z, -phi.y),
        DVec3::new(-phi.z, 0.0, phi.x),
        DVec3::new(phi.y, -phi.x, 0.0),
    );
    let (c1, c2) = if a < 1e-4 {
        (0.5 - a * a / 24.0, 1.0 / 6.0 - a * a / 120.0)
    } else {
        ((1.0 - a.cos()) / (a * a), (a - a.sin()) / (a * a * a))
    };
    DMat3::IDENTITY + k * c1 + k * k * c2
}

/// The process covariance `Q` in the order `(δp, δθ, δv, δω)`.
pub fn process_covariance6(dt_s: f64, noise: &ProcessNoise) -> ErrorCov {
    // The 5-DOF model's Q has (x, y, z, φ, θ, rates); its per-coordinate 2×2 blocks are the same.
    let q5 = process_covariance(dt_s, noise);
    let (pos, ang) = ((q5[(0, 0)], q5[(0, 5)], q5[(5, 5)]), {
        (q5[(3, 3)], q5[(3, 8)], q5[(8, 8)])
    });
    let mut q = ErrorCov::zeros();
    for i in 0..3 {
        for (base, (a, b, c)) in [(0, pos), (3, ang)] {
            let (x, r) = (base + i, base + i + 6);
            q[(x, x)] = a;
            q[(x, r)] = b;
            q[(r, x)] = b;
            q[(r, r)] = c;
        }
    }
    q
}

/// The prior and posterior of one step, and the transition from this step to the next (for the
/// smoother).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterStep6 {
    /// `x_{k|k−1}` (step 0: the initial state).
    pub prior: Nominal6,
    /// `P_{k|k−1}`.
    pub prior_cov: ErrorCov,
    /// `x_{k|k}`.
    pub posterior: Nominal6,
    /// `P_{k|k}`.
    pub posterior_cov: ErrorCov,
}

/// The filter (module documentation).
#[derive(Clone, Debug)]
pub struct ErrorStateKalman6 {
    x: Nominal6,
    p: ErrorCov,
    q: ErrorCov,
    dt_s: f64,
}

impl ErrorStateKalman6 {
    /// A filter initialised from a first measurement `z` with covariance `r`, the velocities zero
    /// with standard deviations `rate_std = [m/s, rad/s]`. Errors for a non-positive time step,
    /// negative or non-finite noise.
    pub fn from_measurement(
        z: &Pose6,
        r: &Measurement6Cov,
        rate_std: [f64; 2],
        dt_s: f64,
        noise: ProcessNoise,
    ) -> Result<Self, SimError> {
        // The 5-DOF filter checks the same parameters.
        super::constant_velocity_kalman::ConstantVelocityKalman::new(
            Default::default(),
            Default::default(),
            dt_s,
            noise,
        )?;
        let mut p = ErrorCov::zeros();
        p.fixed_view_mut::<6, 6>(0, 0).copy_from(r);
        for i in 6..12 {
            let s = if i < 9 { rate_std[0] } else { rate_std[1] };
            p[(i, i)] = s * s;
        }
        Ok(Self {
            x: Nominal6 {
                position: z.position,
                rotation: z.rotation,
                velocity: DVec3::ZERO,
                angular_velocity: DVec3::ZERO,
            },
            p,
            q: process_covariance6(dt_s, &noise),
            dt_s,
        })
    }

    /// The nominal state.
    pub fn state(&self) -> &Nominal6 {
        &self.x
    }

    /// The error covariance.
    pub fn covariance(&self) -> &ErrorCov {
        &self.p
    }

    /// Time step, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The transition that [`Self::predict`] would apply now.
    pub fn transition(&self) -> ErrorCov {
        error_transition(self.dt_s, self.x.angular_velocity)
    }

    /// `Q`.
    pub fn process_covariance(&self) -> &ErrorCov {
        &self.q
    }

    /// Predicts one step: the nominal moves, `P ← F P Fᵀ + Q`.
    pub fn predict(&mut self) -> (&Nominal6, &ErrorCov) {
        let f = self.transition();
        self.x = self.x.predicted(self.dt_s);
        self.p = f * self.p * f.transpose() + self.q;
        self.p = (self.p + self.p.transpose()) * 0.5;
        (&self.x, &self.p)
    }

    /// The innovation `(p_z − p̂, log(R_z R̂ᵀ))` of the measurement `z`.
    pub fn innovation(&self, z: &Pose6) -> Measurement6 {
        let d = [
            z.position - self.x.position,
            quat_log(z.rotation * self.x.rotation.inverse()),
        ];
        Measurement6::from_fn(|i, _| d[i / 3][i % 3])
    }

    /// Updates with the measurement `z` of covariance `r` (Joseph form, then injection and reset).
    /// Returns the normalised innovation squared `νᵀ S⁻¹ ν` (χ² with 6 degrees of freedom for a
    /// consistent filter). Errors when `S` is not positive definite; the state is then unchanged.
    pub fn update(&mut self, z: &Pose6, r: &Measurement6Cov) -> Result<f64, SimError> {
        let nu = self.innovation(z);
        let s = self.p.fixed_view::<6, 6>(0, 0) + r;
        let chol = s.cholesky().ok_or_else(|| {
            SimError::invalid(
                "measurement covariance",
                "the innovation covariance is not positive definite",
            )
        })?;
        // K = P Hᵀ S⁻¹  ⇔  S Kᵀ = H P.
        let hp: SMatrix<f64, 6, 12> = self.p.fixed_view::<6, 12>(0, 0).into_owned();
        let k: SMatrix<f64, 12, 6> = chol.solve(&hp).transpose();
        let nis = nu.dot(&chol.solve(&nu));
        let dx = k * nu;
        let mut i_kh = ErrorCov::identity();
        let mut block = i_kh.fixed_view_mut::<12, 6>(0, 0);
        block -= k;
        let p = i_kh * self.p * i_kh.transpose() + k * r * k.transpose();
        self.x = self.x.plus(&dx);
        let mut g = ErrorCov::identity();
        let (a, b, c) = (dx[3] * 0.5, dx[4] * 0.5, dx[5] * 0.5);
        // I − ½[δθ]×.
        let skew = [[0.0, c, -b], [-c, 0.0, a], [b, -a, 0.0]];
        for (i, row) in skew.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                g[(3 + i, 3 + j)] += v;
            }
        }
        self.p = g * p * g.transpose();
        self.p = (self.p + self.p.transpose()) * 0.5;
        Ok(nis)
    }
}

/// The RTS smoother over the filter's steps (module documentation), with `dt_s` the time step.
/// Returns one smoothed nominal state per step. Errors when a prior covariance is not positive
/// definite.
pub fn rts_smooth6(
    steps: &[FilterStep6],
    dt_s: f64,
) -> Result<Vec<(Nominal6, ErrorCov)>, SimError> {
    let n = steps.len();
    let Some(last) = steps.last() else {
        return Ok(Vec::new());
    };
    let mut out = vec![(last.posterior, last.posterior_cov); n];
    for k in (0..n - 1).rev() {
        let now = &steps[k];
        let next = &steps[k + 1];
        let f = error_transition(dt_s, now.posterior.angular_velocity);
        let chol = next.prior_cov.cholesky().ok_or_else(|| {
            SimError::invalid(
                format!("filter step {}", k + 1),
                "the prior covariance is not positive definite",
            )
        })?;
        // C_k = P_{k|k} Fᵀ P⁻¹  ⇔  P C_kᵀ = F P_{k|k}.
        let c = chol.solve(&(f * now.posterior_cov)).transpose();
        let (x_next, p_next) = out[k + 1];
        let x = now.posterior.plus(&(c * x_next.minus(&next.prior)));
        let mut p = now.posterior_cov + c * (p_next - next.prior_cov) * c.transpose();
        p = (p + p.transpose()) * 0.5;
        out[k] = (x, p);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal() -> Nominal6 {
        Nominal6 {
            position: DVec3::new(0.01, -0.02, 0.3),
            rotation: Pose6::from_zyz(DVec3::ZERO, 0.3, 1.2, -0.4).rotation,
            velocity: DVec3::new(1e-3, 2e-3, 3e-3),
            angular_velocity: DVec3::new(0.01, -0.03, 0.02),
        }
    }

    #[test]
    fn plus_and_minus_are_inverse() {
        let x = nominal();
        let e = ErrorState::from_fn(|i, _| (i as f64 - 5.0) * 0.013);
        let back = x.plus(&e).minus(&x);
        assert!((back - e).norm() < 1e-12, "{}", (back - e).norm());
    }

    /// The error transition against finite differences of the nominal motion: perturb the
    /// error, predict both, compare the predicted difference with `F e` (first order).
    #[test]
    fn error_transition_matches_the_motion_to_first_order() {
        let x = nominal();
        let dt = 1.0;
        let f = error_transition(dt, x.angular_velocity);
        for i in 0..12 {
            let h = 1e-6;
            let mut e = ErrorState::zeros();
            e[i] = h;
            let moved = x.plus(&e).predicted(dt).minus(&x.predicted(dt)) / h;
            let col = f.column(i);
            // Residual of order h (1e-6).
            assert!(
                (moved - col).norm() < 1e-5 * (1.0 + col.norm()),
                "column {i}: {moved} vs {col}"
            );
        }
    }

    #[test]
    fn an_update_with_an_exact_measurement_moves_towards_it() {
        let z = Pose6::new(
            DVec3::new(0.0, 0.0, 0.3),
            quat_exp(DVec3::new(0.0, 0.0, 0.2)),
        );
        let r = Measurement6Cov::identity() * 1e-6;
        let mut f = ErrorStateKalman6::from_measurement(
            &z,
            &r,
            [0.01, 0.1],
            1.0,
            ProcessNoise {
                position_m_s2: 1e-5,
                angle_rad_s2: 1e-4,
            },
        )
        .unwrap();
        let target = Pose6::new(
            z.position + DVec3::X * 1e-3,
            quat_exp(DVec3::X * 0.01) * z.rotation,
        );
        f.predict();
        let before = f.innovation(&target).norm();
        f.update(&target, &r).unwrap();
        let after = f.innovation(&target).norm();
        // Equal prior and measurement variances (1e-6 + velocity terms): at least halfway.
        assert!(after < 0.5 * before, "{after} vs {before}");
    }
}
