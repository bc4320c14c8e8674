//! A printed square spiral coil as straight filaments, and the exact Biot–Savart field of a
//! polyline (README "Field models"; the track as in the Anser EMT design).
//!
//! Geometry, in the coil's frame (axis +z, centre at the origin): the top layer (z = +board/2)
//! starts at an outer corner and runs `4·T` straight segments counter-clockwise about +z, `T`
//! turns per layer, with lengths `s, s, s, s − p, s − p, s − 2p, s − 2p, …` (side `s`, pitch
//! `p = track + gap`), i.e. inwards by one pitch every half turn; a via joins it to the bottom
//! layer (z = −board/2), which runs the same lengths in reverse order and the same sense of
//! rotation back outwards, its last segment one pitch short (the leads lie side by side). The
//! first side points along `(cos γ, sin γ)` (γ = `spiral_angle`), and the outer square is centred
//! on the origin. A final straight segment closes the track from its end back to its start (the
//! feed; its twisted return leads carry no net field), so the far field is that of a dipole with
//! the polygon's vector area times I. The current is I_t in every filament.
//!
//! The field of one segment from `A` to `B` at `P` (Hanson & Hirshman 2002): with `r1 = P − A`,
//! `r2 = P − B`, `B = μ0 I/(4π) · (r1 × r2)(|r1| + |r2|) / (|r1| |r2| (|r1| |r2| + r1·r2))`, which
//! is exact, stable far away and zero on the segment's extension; singular on the segment itself
//! (`None` within [`MIN_WIRE_DISTANCE_M`]).
//!
//! [`polyline_field`] and [`polyline_field_and_gradient`] are the exact sums over every segment
//! (one square root per vertex: neighbouring segments share their vertex's distance); the coil
//! model sums the track's repeating turns by quadrature instead ([`super::segment_family`]),
//! checked against these.

use super::constants::MU0_OVER_4PI;
use super::field_model::CoilGeometry;
use super::loop_field::MIN_WIRE_DISTANCE_M;
use glam::{DMat3, DVec3};

/// The vertices (m, the coil frame) of the closed spiral track of `geometry`: the first vertex is
/// repeated at the end.
pub fn spiral_vertices(geometry: &CoilGeometry) -> Vec<DVec3> {
    let t = geometry.spiral_turns as usize;
    let s = geometry.side_m;
    let p = geometry.spiral_pitch_m();
    let n = 4 * t; // segments per layer
    let top_len = |k: usize| -> f64 {
        if k == 0 {
            s
        } else {
            s - p * ((k - 1) / 2) as f64
        }
    };
    let g = geometry.spiral_angle_rad;
    let dir = |q: usize| {
        let a = g + q as f64 * std::f64::consts::FRAC_PI_2;
        DVec3::new(a.cos(), a.sin(), 0.0)
    };
    let half = 0.5 * geometry.board_m;
    let start = -0.5 * s * (dir(0) + dir(1)) + DVec3::new(0.0, 0.0, half);
    let mut v = Vec::with_capacity(2 * n + 3);
    v.push(start);
    let mut cur = start;
    for k in 0..n {
        cur += dir(k % 4) * top_len(k);
        v.push(cur);
    }
    // The via to the bottom layer.
    cur.z = -half;
    v.push(cur);
    for j in 0..n {
        let len = if j + 1 == n {
            s - p
        } else {
            top_len(n - 1 - j)
        };
        cur += dir((n + j) % 4) * len;
        v.push(cur);
    }
    v.push(start);
    v
}

/// Whether the spiral fits its side: the innermost side `s − (2T − 1)·p` must stay positive
/// with room for the track, i.e. `2 T (track + gap) < side`.
pub fn spiral_fits(geometry: &CoilGeometry) -> bool {
    2.0 * geometry.spiral_turns as f64 * geometry.spiral_pitch_m() < geometry.side_m
}

/// Vector area `½ Σ v_k × v_{k+1}` (m²) of a closed polyline; times I it is the moment.
pub fn polyline_vector_area(vertices: &[DVec3]) -> DVec3 {
    vertices.windows(2).map(|w| w[0].cross(w[1])).sum::<DVec3>() * 0.5
}

/// Field (T) of straight filaments along `vertices` (m) carrying `current_a` at `p`: the exact
/// sum over every segment. `None` within 1 µm of a filament.
pub fn polyline_field(vertices: &[DVec3], current_a: f64, p: DVec3) -> Option<DVec3> {
    let b = polyline_sum::<true>(vertices.len(), |k| vertices[k], p)?;
    Some(b * (MU0_OVER_4PI * current_a))
}

/// `Σ_k (r1 × r2)(a + c)/(a c (a c + r1·r2))` over the segments of the polyline of `count`
/// vertices `vertex(0…count−1)` at `p` (`r1 = p − v_k`, `r2 = p − v_{k+1}`, `a = |r1|`,
/// `c = |r2|`): the field per `μ0 I/(4π)`, in m⁻¹. Neighbouring segments share their vertex's
/// distance, so each vertex costs one square root. `None` within 1 µm of a segment.
///
/// With `CHECK = false` the 1 µm test is left out: for points that are provably far from every
/// segment (the quadrature's members, [`super::segment_family`]); it then never returns `None`.
#[inline]
pub(crate) fn polyline_sum<const CHECK: bool>(
    count: usize,
    vertex: impl Fn(usize) -> DVec3,
    p: DVec3,
) -> Option<DVec3> {
    let mut b = DVec3::ZERO;
    if count < 2 {
        return Some(b);
    }
    let mut r1 = p - vertex(0);
    let mut a = r1.length();
    for k in 1..count {
        let r2 = p - vertex(k);
        let c = r2.length();
        let q = a * c + r1.dot(r2);
        let v = r1.cross(r2);
        if CHECK && on_segment(r1 - r2, r1, v, a, c) {
            return None;
        }
        if q > 0.0 {
            b += v * ((a + c) / (a * c * q));
        }
        r1 = r2;
        a = c;
    }
    Some(b)
}

/// Whether a point at `r1 = P − A` is within 1 µm of the segment `l = B − A`.
#[inline]
fn on_segment(l: DVec3, r1: DVec3, cross: DVec3, a: f64, c: f64) -> bool {
    let l2 = l.length_squared();
    let eps = MIN_WIRE_DISTANCE_M;
    if a < eps || c < eps {
        return true;
    }
    let t = r1.dot(l);
    // Perpendicular distance |r1 × l|/|l| = |r1 × r2|/|l| (r2 = r1 − l).
    t > 0.0 && t < l2 && cross.length_squared() < eps * eps * l2
}

/// Field (T) and gradient `∂B_a/∂x_b` (T/m) of the polyline at `p`: the exact sum over every
/// segment. `None` within 1 µm of a filament. With `f = (a + c)/(a c q)`, `a = |r1|`,
/// `c = |r2|`, `q = a c + r1·r2`: `∂B/∂P = K (f [L]× + v ⊗ ∇f)`, `L = B − A`, `v = r1 × r2`,
/// `∇f = f [(r̂1 + r̂2)/(a + c) − r1/a² − r2/c² − (c r̂1 + a r̂2 + r1 + r2)/q]`.
pub fn polyline_field_and_gradient(
    vertices: &[DVec3],
    current_a: f64,
    p: DVec3,
) -> Option<(DVec3, DMat3)> {
    let (b, g) = polyline_sum_and_gradient::<true>(vertices.len(), |k| vertices[k], p)?;
    let k = MU0_OVER_4PI * current_a;
    Some((b * k, g * k))
}

/// [`polyline_sum`] and its gradient (m⁻², per `μ0 I/(4π)`), one square root per vertex;
/// `CHECK` as there.
#[inline]
pub(crate) fn polyline_sum_and_gradient<const CHECK: bool>(
    count: usize,
    vertex: impl Fn(usize) -> DVec3,
    p: DVec3,
) -> Option<(DVec3, DMat3)> {
    let mut b = DVec3::ZERO;
    let mut g = DMat3::ZERO;
    walk_segment_gradients::<CHECK>(count, vertex, p, |l, v, f, grad_f| {
        b += v * f;
        // ∂v/∂P_j = L × e_j: column j of the skew matrix [L]×.
        let skew = DMat3::from_cols(
            DVec3::new(0.0, l.z, -l.y),
            DVec3::new(-l.z, 0.0, l.x),
            DVec3::new(l.y, -l.x, 0.0),
        );
        let outer = DMat3::from_cols(v * grad_f.x, v * grad_f.y, v * grad_f.z);
        g += skew * f + outer;
    })?;
    Some((b, g))
}

/// [`polyline_sum`] and the gradient of its component along the unit vector `n`,
/// `∇(n·B) = Σ f (n × L) + (n·v) ∇f` (m⁻², per `μ0 I/(4π)`): the column of the Jacobian that a
/// sensor along `n` needs, without the 3×3 matrix. `CHECK` as there.
#[inline]
pub(crate) fn polyline_sum_and_axis_gradient<const CHECK: bool>(
    count: usize,
    vertex: impl Fn(usize) -> DVec3,
    p: DVec3,
    n: DVec3,
) -> Option<(DVec3, DVec3)> {
    let mut b = DVec3::ZERO;
    let mut gn = DVec3::ZERO;
    walk_segment_gradients::<CHECK>(count, vertex, p, |l, v, f, grad_f| {
        b += v * f;
        gn += n.cross(l) * f + grad_f * n.dot(v);
    })?;
    Some((b, gn))
}

/// Calls `add(L, v, f, ∇f)` for every segment of the polyline at `p` with `q > 0` (the terms of
/// [`polyline_field_and_gradient`]); `None` within 1 µm of a segment when `CHECK`.
#[inline(always)]
fn walk_segment_gradients<const CHECK: bool>(
    count: usize,
    vertex: impl Fn(usize) -> DVec3,
    p: DVec3,
    mut add: impl FnMut(DVec3, DVec3, f64, DVec3),
) -> Option<()> {
    if count < 2 {
        return Some(());
    }
    let mut r1 = p - vertex(0);
    let mut a = r1.length();
    let mut inv_a = 1.0 / a;
    for k in 1..count {
        let r2 = p - vertex(k);
        let c = r2.length();
        let inv_c = 1.0 / c;
        let l = r1 - r2;
        let q = a * c + r1.dot(r2);
        let v = r1.cross(r2);
        if CHECK && on_segment(l, r1, v, a, c) {
            return None;
        }
        if q > 0.0 {
            let inv_q = 1.0 / q;
            // f/(a + c) = 1/(a c q): no division by a + c.
            let f_ac = inv_a * inv_c * inv_q;
            let f = (a + c) * f_ac;
            let u1 = r1 * inv_a;
            let u2 = r2 * inv_c;
            let grad_f = (u1 + u2) * f_ac
                - (r1 * (inv_a * inv_a)
                    + r2 * (inv_c * inv_c)
                    + (u1 * c + u2 * a + r1 + r2) * inv_q)
                    * f;
            add(l, v, f, grad_f);
        }
        r1 = r2;
        a = c;
        inv_a = inv_c;
    }
    Some(())
}
