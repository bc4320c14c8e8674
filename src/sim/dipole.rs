//! The magnetic dipole field (paper eq. 1) and its spatial gradient.
//!
//! `B(x) = μ0/4π · (3 d (m·d)/|d|⁵ − m/|d|³)`, `d = x − r` (docs/MODEL.md "Forward model"). The field is
//! singular at `d = 0`; these functions return `None` there (|d| below [`MIN_DISTANCE_M`]).

use super::constants::MU0_OVER_4PI;
use glam::{DMat3, DVec3};

/// Distances below this (1 µm) are treated as the singular point of the dipole.
pub const MIN_DISTANCE_M: f64 = 1e-6;

/// Flux density in tesla at `field_point` of a dipole of moment `moment` (A·m²) at `centre`.
/// `None` at the centre, where eq. 1 is singular.
pub fn dipole_field(centre: DVec3, moment: DVec3, field_point: DVec3) -> Option<DVec3> {
    let d = field_point - centre;
    let r2 = d.length_squared();
    if r2 < MIN_DISTANCE_M * MIN_DISTANCE_M || !r2.is_finite() {
        return None;
    }
    let inv_r2 = 1.0 / r2;
    let inv_r3 = inv_r2 * inv_r2.sqrt();
    let md = moment.dot(d);
    Some(MU0_OVER_4PI * inv_r3 * (3.0 * md * inv_r2 * d - moment))
}

/// Gradient `∂B_a/∂x_b` (T/m) of [`dipole_field`]; symmetric (the field is curl- and
/// divergence-free away from the source):
/// `μ0/4π · [3(δ_ab (m·d) + d_a m_b + m_a d_b)/|d|⁵ − 15 d_a d_b (m·d)/|d|⁷]`.
pub fn dipole_gradient(centre: DVec3, moment: DVec3, field_point: DVec3) -> Option<DMat3> {
    let d = field_point - centre;
    let r2 = d.length_squared();
    if r2 < MIN_DISTANCE_M * MIN_DISTANCE_M || !r2.is_finite() {
        return None;
    }
    let inv_r2 = 1.0 / r2;
    let inv_r5 = inv_r2 * inv_r2 * inv_r2.sqrt();
    let md = moment.dot(d);
    let outer = |a: DVec3, b: DVec3| DMat3::from_cols(a * b.x, a * b.y, a * b.z);
    let g = DMat3::from_diagonal(DVec3::splat(3.0 * md))
        + (outer(d, moment) + outer(moment, d)) * 3.0
        - outer(d, d) * (15.0 * md * inv_r2);
    Some(g * (MU0_OVER_4PI * inv_r5))
}
