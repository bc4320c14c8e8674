//! A constant-velocity Kalman filter over the 5-DOF pose (paper section 2.3; docs/MODEL.md "Kalman
//! filtering").
//!
//! State `x = (x, y, z, φ, θ, ẋ, ẏ, ż, φ̇, θ̇)` (m, rad, m/s, rad/s); measurement `z = (x, y, z, φ, θ)`
//! of a pose solve, with its covariance `R` given per update (it varies strongly over a track).
//!
//! - Motion: `x_{k+1} = F x_k + w_k`, `F = [I  Δt·I; 0  I]`.
//! - Process noise: the discrete white-noise acceleration model (Bar-Shalom, Li & Kirubarajan,
//!   "Estimation with Applications to Tracking and Navigation", 2001, §6.3.2): the acceleration is
//!   constant within each interval and drawn independently, `a ~ N(0, σ_a²)` per coordinate, so
//!   per coordinate `Q = σ_a² [Δt⁴/4  Δt³/2; Δt³/2  Δt²]`. `σ_a` is
//!   [`ProcessNoise::position_m_s2`] for x, y, z and [`ProcessNoise::angle_rad_s2`] for φ, θ.
//! - Update: `S = H P Hᵀ + R`, `K = P Hᵀ S⁻¹`, `P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ` (Joseph form,
//!   which stays symmetric positive definite in floating point), `H = [I 0]`.
//!
//! Written by hand with nalgebra's fixed-size matrices (`SMatrix<f64, 10, 10>`, on the stack)
//! rather than with a filter crate: the filter is a dozen lines of linear algebra, the
//! measurement covariance changes every sample and angles need unwrapping before the update,
//! which generic filter crates do not provide; nalgebra gives the Cholesky solves. Its speed is
//! measured in `benches/experiments.rs` (`kalman_run`).

use crate::sim::SimError;
use nalgebra::{DMatrix, DVector, SMatrix, SVector};

/// The filter state `(x, y, z, φ, θ, ẋ, ẏ, ż, φ̇, θ̇)`, SI.
pub type State = SVector<f64, 10>;
/// A 10×10 state covariance.
pub type StateCov = SMatrix<f64, 10, 10>;
/// A pose measurement `(x, y, z, φ, θ)` (m, rad).
pub type Measurement = SVector<f64, 5>;
/// A 5×5 measurement covariance.
pub type MeasurementCov = SMatrix<f64, 5, 5>;

/// Standard deviations of the white acceleration per interval (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProcessNoise {
    /// For x, y, z, m/s².
    pub position_m_s2: f64,
    /// For φ, θ, rad/s².
    pub angle_rad_s2: f64,
}

/// The transition matrix `F = [I Δt·I; 0 I]`.
pub fn transition(dt_s: f64) -> StateCov {
    let mut f = StateCov::identity();
    for i in 0..5 {
        f[(i, i + 5)] = dt_s;
    }
    f
}

/// The process covariance `Q` of the discrete white-noise acceleration model.
pub fn process_covariance(dt_s: f64, noise: &ProcessNoise) -> StateCov {
    let mut q = StateCov::zeros();
    let (t2, t3, t4) = (dt_s * dt_s, dt_s.powi(3), dt_s.powi(4));
    for i in 0..5 {
        let s2 = if i < 3 {
            noise.position_m_s2
        } else {
            noise.angle_rad_s2
        }
        .powi(2);
        q[(i, i)] = s2 * t4 / 4.0;
        q[(i, i + 5)] = s2 * t3 / 2.0;
        q[(i + 5, i)] = s2 * t3 / 2.0;
        q[(i + 5, i + 5)] = s2 * t2;
    }
    q
}

/// The prior (after predict) and posterior (after update) of one filter step, kept for the
/// Rauch–Tung–Striebel smoother.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilterStep {
    /// `x_{k|k−1}` (for the first step: the initial state).
    pub prior_state: State,
    /// `P_{k|k−1}`.
    pub prior_cov: StateCov,
    /// `x_{k|k}`.
    pub posterior_state: State,
    /// `P_{k|k}`.
    pub posterior_cov: StateCov,
}

/// The filter. See the module documentation.
#[derive(Clone, Debug)]
pub struct ConstantVelocityKalman {
    x: State,
    p: StateCov,
    f: StateCov,
    q: StateCov,
    dt_s: f64,
    last_nis: Option<f64>,
}

impl ConstantVelocityKalman {
    /// A filter at state `x0` with covariance `p0`, time step `dt_s` (s).
    /// Errors for a non-positive or non-finite time step or noise.
    pub fn new(x0: State, p0: StateCov, dt_s: f64, noise: ProcessNoise) -> Result<Self, SimError> {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return Err(SimError::invalid(
                "dt_s",
                format!("{dt_s} must be a positive number"),
            ));
        }
        for (name, v) in [
            ("position_m_s2", noise.position_m_s2),
            ("angle_rad_s2", noise.angle_rad_s2),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(SimError::invalid(
                    format!("process noise {name}"),
                    format!("{v} must be ≥ 0"),
                ));
            }
        }
        Ok(Self {
            x: x0,
            p: p0,
            f: transition(dt_s),
            q: process_covariance(dt_s, &noise),
            dt_s,
            last_nis: None,
        })
    }

    /// A filter initialised from a first measurement `z` with covariance `r`, the rates zero with
    /// standard deviations `velocity_std = [m/s, rad/s]`.
    pub fn from_measurement(
        z: &Measurement,
        r: &MeasurementCov,
        velocity_std: [f64; 2],
        dt_s: f64,
        noise: ProcessNoise,
    ) -> Result<Self, SimError> {
        let mut x0 = State::zeros();
        x0.fixed_rows_mut::<5>(0).copy_from(z);
        let mut p0 = StateCov::zeros();
        p0.fixed_view_mut::<5, 5>(0, 0).copy_from(r);
        for i in 0..5 {
            let s = if i < 3 {
                velocity_std[0]
            } else {
                velocity_std[1]
            };
            p0[(i + 5, i + 5)] = s * s;
        }
        Self::new(x0, p0, dt_s, noise)
    }

    /// Time step, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The current state estimate.
    pub fn state(&self) -> &State {
        &self.x
    }

    /// The current state covariance.
    pub fn covariance(&self) -> &StateCov {
        &self.p
    }

    /// `F`.
    pub fn transition(&self) -> &StateCov {
        &self.f
    }

    /// `Q`.
    pub fn process_covariance(&self) -> &StateCov {
        &self.q
    }

    /// The normalised innovation squared `νᵀ S⁻¹ ν` of the last update (χ² with 5 degrees of
    /// freedom for a consistent filter).
    pub fn last_nis(&self) -> Option<f64> {
        self.last_nis
    }

    /// Predicts one step ahead: `x ← F x`, `P ← F P Fᵀ + Q`. Returns the prior.
    pub fn predict(&mut self) -> (&State, &StateCov) {
        self.x = self.f * self.x;
        self.p = self.f * self.p * self.f.transpose() + self.q;
        self.p = (self.p + self.p.transpose()) * 0.5;
        (&self.x, &self.p)
    }

    /// The innovation `ν = z − H x` and its covariance `S = H P Hᵀ + R`.
    pub fn innovation(&self, z: &Measurement, r: &MeasurementCov) -> (Measurement, MeasurementCov) {
        let nu = z - self.x.fixed_rows::<5>(0);
        let s = self.p.fixed_view::<5, 5>(0, 0) + r;
        (nu, s)
    }

    /// Updates with the measurement `z` of covariance `r` (Joseph form). Returns the posterior
    /// state. Errors when `S` is not positive definite (e.g. a non-finite `r`); the state is then
    /// unchanged.
    pub fn update(&mut self, z: &Measurement, r: &MeasurementCov) -> Result<&State, SimError> {
        let (nu, s) = self.innovation(z, r);
        let chol = s.cholesky().ok_or_else(|| {
            SimError::invalid(
                "measurement covariance",
                "the innovation covariance is not positive definite",
            )
        })?;
        // K = P Hᵀ S⁻¹  ⇔  S Kᵀ = H P.
        let hp: SMatrix<f64, 5, 10> = self.p.fixed_view::<5, 10>(0, 0).into_owned();
        let k: SMatrix<f64, 10, 5> = chol.solve(&hp).transpose();
        self.last_nis = Some(nu.dot(&chol.solve(&nu)));
        self.x += k * nu;
        let mut i_kh = StateCov::identity();
        let mut block = i_kh.fixed_view_mut::<10, 5>(0, 0);
        block -= k;
        self.p = i_kh * self.p * i_kh.transpose() + k * r * k.transpose();
        self.p = (self.p + self.p.transpose()) * 0.5;
        Ok(&self.x)
    }

    /// Updates with the components of `z` marked in `used` only, with the marginal covariance of
    /// those components (the sub-block of `r`). Dropping a component is the limit of an infinite
    /// variance for it: e.g. φ where the axis is near θ = 0 or π and φ is undefined. With no
    /// component used, the state is left as predicted.
    pub fn update_components(
        &mut self,
        z: &Measurement,
        r: &MeasurementCov,
        used: [bool; 5],
    ) -> Result<&State, SimError> {
        if used.iter().all(|&u| u) {
            return self.update(z, r);
        }
        let idx: Vec<usize> = (0..5).filter(|&i| used[i]).collect();
        let m = idx.len();
        if m == 0 {
            self.last_nis = None;
            return Ok(&self.x);
        }
        let nu = DVector::from_iterator(m, idx.iter().map(|&i| z[i] - self.x[i]));
        let r_sub = DMatrix::from_fn(m, m, |a, b| r[(idx[a], idx[b])]);
        let s = DMatrix::from_fn(m, m, |a, b| self.p[(idx[a], idx[b])]) + &r_sub;
        let chol = s.cholesky().ok_or_else(|| {
            SimError::invalid(
                "measurement covariance",
                "the innovation covariance is not positive definite",
            )
        })?;
        // K = P Hᵀ S⁻¹  ⇔  S Kᵀ = H P.
        let hp = DMatrix::from_fn(m, 10, |a, c| self.p[(idx[a], c)]);
        let k = chol.solve(&hp).transpose();
        self.last_nis = Some(nu.dot(&chol.solve(&nu)));
        let dx = &k * &nu;
        for i in 0..10 {
            self.x[i] += dx[i];
        }
        let mut i_kh = StateCov::identity();
        for (a, &col) in idx.iter().enumerate() {
            for row in 0..10 {
                i_kh[(row, col)] -= k[(row, a)];
            }
        }
        let krk = &k * r_sub * k.transpose();
        self.p = i_kh * self.p * i_kh.transpose() + StateCov::from_fn(|a, b| krk[(a, b)]);
        self.p = (self.p + self.p.transpose()) * 0.5;
        Ok(&self.x)
    }
}
