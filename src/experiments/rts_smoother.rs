//! The Rauch–Tung–Striebel fixed-interval smoother (Rauch, Tung & Striebel 1965) over the
//! constant-velocity model of [`super::constant_velocity_kalman`].
//!
//! Backward over the filter's steps, from the last (`x_{N|N}` is its own smoothed estimate):
//! `C_k = P_{k|k} Fᵀ P_{k+1|k}⁻¹`,
//! `x_{k|N} = x_{k|k} + C_k (x_{k+1|N} − x_{k+1|k})`,
//! `P_{k|N} = P_{k|k} + C_k (P_{k+1|N} − P_{k+1|k}) C_kᵀ`.
//! `C_k` is found by a Cholesky solve with `P_{k+1|k}` (symmetric positive definite whenever the
//! filter's is), never by an explicit inverse.

use super::constant_velocity_kalman::{FilterStep, State, StateCov};
use crate::sim::SimError;

/// Smoothed states and covariances, one per filter step, in time order.
///
/// `steps[k]` holds the prior and posterior of step k (the prior of step 0 is not used);
/// `transition` is the `F` from step k to step k+1. Errors when a prior covariance is not
/// positive definite.
pub fn rts_smooth(
    steps: &[FilterStep],
    transition: &StateCov,
) -> Result<Vec<(State, StateCov)>, SimError> {
    let n = steps.len();
    let mut out = vec![(State::zeros(), StateCov::zeros()); n];
    let Some(last) = steps.last() else {
        return Ok(out);
    };
    out[n - 1] = (last.posterior_state, last.posterior_cov);
    for k in (0..n - 1).rev() {
        let now = &steps[k];
        let next = &steps[k + 1];
        let chol = next.prior_cov.cholesky().ok_or_else(|| {
            SimError::invalid(
                format!("filter step {}", k + 1),
                "the prior covariance is not positive definite",
            )
        })?;
        // C_k = P_{k|k} Fᵀ P⁻¹  ⇔  P C_kᵀ = F P_{k|k} (P_{k|k} symmetric).
        let c = chol.solve(&(transition * now.posterior_cov)).transpose();
        let (x_next, p_next) = out[k + 1];
        let x = now.posterior_state + c * (x_next - next.prior_state);
        let mut p = now.posterior_cov + c * (p_next - next.prior_cov) * c.transpose();
        p = (p + p.transpose()) * 0.5;
        out[k] = (x, p);
    }
    Ok(out)
}
