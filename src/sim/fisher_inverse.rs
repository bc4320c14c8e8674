//! The inverse of a normal matrix `JᵀJ` (a Fisher information up to σ²) with a scale-free
//! singularity test, for the Cramér–Rao bounds of the 5-DOF pose (`experiments::crlb`) and the
//! 6-DOF one ([`super::pose6_solver::crlb6_at`]).

use nalgebra::{Cholesky, SMatrix};

/// Columns are scaled to unit norm before the rank test; a reciprocal condition number below
/// this counts as singular.
pub const MIN_RECIPROCAL_CONDITION: f64 = 1e-12;

/// `(JᵀJ)⁻¹` of an N×N normal matrix, or `None` when it is singular to within
/// [`MIN_RECIPROCAL_CONDITION`] after scaling its columns to unit norm (so that metres and
/// radians do not bias the test).
///
/// The scaled matrix `B` (unit diagonal) is inverted by Cholesky; its reciprocal condition number
/// is estimated as `1 / (tr B · tr B⁻¹)`, which lies within a factor N² below the 2-norm one
/// `λ_min / λ_max` (for an N×N positive definite matrix `λ_max ≤ tr B ≤ N λ_max` and
/// `1/λ_min ≤ tr B⁻¹ ≤ N/λ_min`; here `tr B = N`). Cholesky rather than an eigendecomposition
/// because the layout objectives invert one matrix per pose and evaluation: it is several times
/// cheaper (`benches/optimizer.rs`, `crlb_726`).
pub fn inverse_normal_matrix<const N: usize>(a: &SMatrix<f64, N, N>) -> Option<SMatrix<f64, N, N>> {
    let d: [f64; N] = std::array::from_fn(|i| a[(i, i)].sqrt());
    if d.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return None;
    }
    let b = SMatrix::<f64, N, N>::from_fn(|i, j| a[(i, j)] / (d[i] * d[j]));
    let b_inv = Cholesky::new(b)?.inverse();
    let trace_inv = b_inv.trace();
    if !(trace_inv.is_finite() && trace_inv > 0.0)
        || 1.0 / (N as f64 * trace_inv) <= MIN_RECIPROCAL_CONDITION
        || (0..N).any(|i| b_inv[(i, i)] <= 0.0)
    {
        return None;
    }
    Some(SMatrix::<f64, N, N>::from_fn(|i, j| {
        b_inv[(i, j)] / (d[i] * d[j])
    }))
}
