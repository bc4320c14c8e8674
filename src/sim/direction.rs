//! Axis directions from yaw φ and pitch θ, and the angle conventions of docs/MODEL.md "Conventions".
//!
//! `n(φ, θ) = (sin θ cos φ, sin θ sin φ, cos θ)`. The pairs `(φ, θ)`, `(φ + π, −θ)` and
//! `(φ + 2πk, θ + 2πm)` describe the same axis; [`normalize_angles`] maps every pair to the
//! canonical one with θ ∈ [0, π] and φ ∈ (−π, π]. At θ = 0 or π the yaw is undefined (any φ gives
//! the same axis); the canonical form then keeps φ as given (wrapped).

use glam::DVec3;
use std::f64::consts::PI;

/// Unit axis `n(φ, θ)` (eq. 2, eq. 3), angles in radians.
#[inline]
pub fn axis_from_angles(phi: f64, theta: f64) -> DVec3 {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    DVec3::new(st * cp, st * sp, ct)
}

/// Partial derivatives `(∂n/∂φ, ∂n/∂θ)` of [`axis_from_angles`].
#[inline]
pub fn axis_derivatives(phi: f64, theta: f64) -> (DVec3, DVec3) {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    (
        DVec3::new(-st * sp, st * cp, 0.0),
        DVec3::new(ct * cp, ct * sp, -st),
    )
}

/// Yaw and pitch `(φ, θ)` of a non-zero vector, canonical (θ ∈ [0, π], φ ∈ (−π, π]).
/// Returns `None` for a zero or non-finite vector, whose direction is undefined.
pub fn angles_from_axis(v: DVec3) -> Option<(f64, f64)> {
    let len = v.length();
    if !(len.is_finite() && len > 0.0) {
        return None;
    }
    let u = v / len;
    let theta = u.z.clamp(-1.0, 1.0).acos();
    let phi = if u.x == 0.0 && u.y == 0.0 {
        0.0
    } else {
        u.y.atan2(u.x)
    };
    Some((wrap_angle(phi), theta))
}

/// Wraps an angle into (−π, π].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let mut w = a.rem_euclid(2.0 * PI); // [0, 2π)
    if w > PI {
        w -= 2.0 * PI;
    }
    w
}

/// Wraps an angle in degrees into (−180°, 180°].
#[inline]
pub fn wrap_deg(a: f64) -> f64 {
    let mut w = a.rem_euclid(360.0);
    if w > 180.0 {
        w -= 360.0;
    }
    w
}

/// Canonical `(φ, θ)` of the same axis: θ ∈ [0, π], φ ∈ (−π, π] (docs/MODEL.md "Conventions").
pub fn normalize_angles(phi: f64, theta: f64) -> (f64, f64) {
    let t = wrap_angle(theta); // (−π, π]
    if t < 0.0 {
        (wrap_angle(phi + PI), -t)
    } else {
        (wrap_angle(phi), t)
    }
}

/// Angle between two axes in radians, in [0, π]; robust for nearly parallel axes (atan2 form).
pub fn angle_between(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// Two unit vectors `(e1, e2)` that with `n` form a right-handed orthonormal basis. Used as the
/// tangent plane of the sensor axis by the pose solver; defined for every unit `n`.
pub fn tangent_basis(n: DVec3) -> (DVec3, DVec3) {
    // Branch-free basis of Duff et al. (2017), "Building an orthonormal basis, revisited".
    let sign = 1.0_f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// Rotates unit `n` by the tangent vector `t` (exponential map on the sphere): the result is
/// `n cos|t| + t̂ sin|t|`, again a unit vector.
pub fn rotate_on_sphere(n: DVec3, t: DVec3) -> DVec3 {
    let angle = t.length();
    if angle < 1e-300 {
        return n;
    }
    (n * angle.cos() + t * (angle.sin() / angle)).normalize()
}

/// Unwraps a sequence of angles (radians) so that consecutive values differ by at most π, as a
/// time series must be before it is filtered (docs/MODEL.md "Conventions").
pub fn unwrap_angles(values: &mut [f64]) {
    for i in 1..values.len() {
        let d = wrap_angle(values[i] - values[i - 1]);
        values[i] = values[i - 1] + d;
    }
}

/// The representation of the axis `(φ, θ)` closest to `(ref_phi, ref_theta)` among all the
/// equivalent pairs `(φ + 2πk, θ + 2πm)` and `(φ + π + 2πk, −θ + 2πm)`: the unwrapping step for a
/// time series of 5-DOF orientations (closest in the sense of `|Δφ| + |Δθ|`).
pub fn closest_equivalent(phi: f64, theta: f64, ref_phi: f64, ref_theta: f64) -> (f64, f64) {
    let candidate = |p: f64, t: f64| {
        let p = ref_phi + wrap_angle(p - ref_phi);
        let t = ref_theta + wrap_angle(t - ref_theta);
        (p, t)
    };
    let a = candidate(phi, theta);
    let b = candidate(phi + PI, -theta);
    let cost = |(p, t): (f64, f64)| (p - ref_phi).abs() + (t - ref_theta).abs();
    if cost(b) < cost(a) { b } else { a }
}
