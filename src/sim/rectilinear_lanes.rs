//! The quadrature members of a *rectilinear* segment family (a printed square spiral's turns:
//! every segment in one plane and along one of two perpendicular directions of it) four at a
//! time, in the family's own board frame, where most terms of the Biot–Savart sum vanish.
//!
//! **Why.** A solve with the spiral model spends about half its time summing the families'
//! members ([`super::member_lanes`], `members_gradient` in `perf record` of
//! `solve_near_start_spiral`). In a frame `(u, w, n̂)` with `n̂` the board's normal and `u`, `w`
//! along its sides, a segment along `u` from `(x1, y, z0)` to `(x2, y, z0)` seen from `P` has
//! `r1 = (X1, Y, h)`, `r2 = (X2, Y, h)` (`X = P_u − x`, `Y = P_w − y`, `h = P_n − z0`) and, with
//! `L = X1 − X2`:
//! `v = r1 × r2 = L (0, −h, Y)`, `r1·r2 = X1 X2 + Y² + h²`, `n × L = (0, n_z L, −n_y L)`,
//! `n·v = L (n_z Y − n_y h)` and `∇f = P r1 + Q r2 = (X1 P + X2 Q, Y (P + Q), h (P + Q))`
//! (the formulas of [`super::member_lanes`]); a segment along `w` alike with the roles of the
//! coordinates exchanged. That is about 35 multiplications a segment for the field and `∇(n·B)`
//! instead of 53, and the vertices' common height saves a third of every offset and norm. The
//! point and the sensor axis are turned into the board frame once per family, the results back.
//! Measured in benches/field_models.rs (`solve_near_start_spiral`, README "Speed").
//!
//! The members lie at least about a centimetre from `P` (the family's rule guarantees it,
//! [`super::segment_family`]), so `q = a c + r1·r2 > 0` and no lane tests for a point on the
//! wire. The AVX2 build (`rectilinear_lanes_avx2.rs`, chosen at run time) does the same IEEE
//! operations in the same order, without fused multiply–add, so the two are equal to the bit
//! (`the_avx2_rectilinear_lanes_equal_the_baseline_lanes_to_the_bit`). The results agree with
//! the general lanes to rounding (`rectilinear_lanes_equal_the_general_lanes`).

use super::discrete_gauss::DiscreteRule;
use super::member_lanes::{LANES, Lanes, gradient_coefficients};
use glam::DVec3;

/// A family's members at a rule's nodes in board coordinates, in chunks of [`LANES`] (the last
/// padded with node 0 at weight 0).
#[derive(Debug, Clone)]
pub struct RectilinearRule {
    /// The board frame: `u`, `w` along the sides, `n̂ = u × w` the normal (unit vectors, in the
    /// frame of the family's vertices).
    pub(super) frame: [DVec3; 3],
    /// The board's offset `n̂·v` (m) of every vertex.
    pub(super) z0: f64,
    /// Vertices per member (the period + 1).
    pub(super) per_member: usize,
    /// Whether segment `j` of a member runs along `u` (else along `w`).
    pub(super) along_u: Vec<bool>,
    /// Chunk k's vertex j's `u` and `w` coordinates (m) at `k · per_member + j`.
    pub(super) x: Vec<Lanes>,
    pub(super) y: Vec<Lanes>,
    pub(super) weights: Vec<Lanes>,
}

impl RectilinearRule {
    /// The members of the family `base`, `step` (m) at the nodes of `rule`, when every vertex
    /// lies in the plane `n̂·v = z0` and every segment, in the first and the last of the
    /// `members`, runs along one of two perpendicular in-plane directions to within `tol` (m);
    /// `None` otherwise.
    pub fn new(
        rule: &DiscreteRule,
        base: &[DVec3],
        step: &[DVec3],
        members: usize,
        plane: (DVec3, f64),
        tol: f64,
    ) -> Option<Self> {
        let (normal, z0) = plane;
        let last = (members.max(1) - 1) as f64;
        let in_plane = |t: f64| {
            base.iter()
                .zip(step)
                .all(|(b, d)| (normal.dot(*b + *d * t) - z0).abs() <= tol)
        };
        if !in_plane(0.0) || !in_plane(last) {
            return None;
        }
        let segment = |j: usize, t: f64| (base[j + 1] + step[j + 1] * t) - (base[j] + step[j] * t);
        let longest = (0..base.len() - 1)
            .map(|j| segment(j, 0.0))
            .max_by(|a, b| a.length_squared().total_cmp(&b.length_squared()))?;
        let u = (longest - normal * normal.dot(longest)).try_normalize()?;
        let w = normal.cross(u);
        let mut along_u = Vec::with_capacity(base.len() - 1);
        for j in 0..base.len() - 1 {
            let ends = [segment(j, 0.0), segment(j, last)];
            let off_u = ends.iter().all(|s| s.dot(w).abs() <= tol);
            let off_w = ends.iter().all(|s| s.dot(u).abs() <= tol);
            match (off_u, off_w) {
                (true, _) => along_u.push(true),
                (false, true) => along_u.push(false),
                (false, false) => return None,
            }
        }
        let chunks = rule.nodes.len().div_ceil(LANES);
        let lane = |v: &[f64], fill: f64, k: usize| -> Lanes {
            std::array::from_fn(|l| v.get(k * LANES + l).copied().unwrap_or(fill))
        };
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for k in 0..chunks {
            let t = lane(&rule.nodes, rule.nodes[0], k);
            for (b, d) in base.iter().zip(step) {
                let v = |l: usize| *b + *d * t[l];
                x.push(std::array::from_fn(|l| u.dot(v(l))));
                y.push(std::array::from_fn(|l| w.dot(v(l))));
            }
        }
        Some(Self {
            frame: [u, w, normal],
            z0,
            per_member: base.len(),
            along_u,
            x,
            y,
            weights: (0..chunks).map(|k| lane(&rule.weights, 0.0, k)).collect(),
        })
    }

    /// `p` in board coordinates `(P_u, P_w, h)`.
    #[inline(always)]
    pub(super) fn board_from_local(&self, p: DVec3) -> DVec3 {
        let [u, w, n] = self.frame;
        DVec3::new(u.dot(p), w.dot(p), n.dot(p) - self.z0)
    }

    /// A direction in board coordinates.
    #[inline(always)]
    pub(super) fn board_from_local_direction(&self, d: DVec3) -> DVec3 {
        let [u, w, n] = self.frame;
        DVec3::new(u.dot(d), w.dot(d), n.dot(d))
    }

    /// A vector in board coordinates back in the vertices' frame.
    #[inline(always)]
    pub(super) fn local_from_board(&self, v: DVec3) -> DVec3 {
        let [u, w, n] = self.frame;
        u * v.x + w * v.y + n * v.z
    }
}

/// `Σ_nodes w_t Σ_j B_seg` at `p` (m⁻¹, per `μ0 I/(4π)`): [`super::member_lanes::members_sum`]
/// of the same members.
pub fn rectilinear_sum(rule: &RectilinearRule, p: DVec3) -> DVec3 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { super::rectilinear_lanes_avx2::rectilinear_sum(rule, p) };
    }
    rectilinear_sum_lanes(rule, p)
}

/// [`rectilinear_sum`] and `∇(n·B)` (m⁻², per `μ0 I/(4π)`) for the unit direction `n`:
/// [`super::member_lanes::members_sum_and_axis_gradient`] of the same members.
pub fn rectilinear_sum_and_axis_gradient(
    rule: &RectilinearRule,
    p: DVec3,
    n: DVec3,
) -> (DVec3, DVec3) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { super::rectilinear_lanes_avx2::rectilinear_gradient(rule, p, n) };
    }
    rectilinear_gradient_lanes(rule, p, n)
}

/// The sum of four lanes in lane order.
#[inline(always)]
fn sum4(v: &Lanes) -> f64 {
    ((v[0] + v[1]) + v[2]) + v[3]
}

/// The offsets `X = P_u − x`, `Y = P_w − y` of one vertex in every lane and its distance.
#[inline(always)]
fn vertex(pb: DVec3, hh: f64, x: &Lanes, y: &Lanes) -> (Lanes, Lanes, Lanes) {
    let big_x: Lanes = std::array::from_fn(|l| pb.x - x[l]);
    let big_y: Lanes = std::array::from_fn(|l| pb.y - y[l]);
    let a = std::array::from_fn(|l| ((big_x[l] * big_x[l] + big_y[l] * big_y[l]) + hh).sqrt());
    (big_x, big_y, a)
}

/// The baseline build of [`rectilinear_sum`], in board coordinates.
#[inline(always)]
pub(super) fn rectilinear_sum_lanes(rule: &RectilinearRule, p: DVec3) -> DVec3 {
    let pb = rule.board_from_local(p);
    let (h, hh) = (pb.z, pb.z * pb.z);
    let mut acc = [[0.0f64; LANES]; 3];
    let m = rule.per_member;
    for (k, w) in rule.weights.iter().enumerate() {
        let (xs, ys) = (&rule.x[k * m..(k + 1) * m], &rule.y[k * m..(k + 1) * m]);
        let (mut x1, mut y1, mut a) = vertex(pb, hh, &xs[0], &ys[0]);
        let mut s = [[0.0f64; LANES]; 3];
        for j in 1..m {
            let (x2, y2, c) = vertex(pb, hh, &xs[j], &ys[j]);
            for l in 0..LANES {
                if rule.along_u[j - 1] {
                    let q = a[l] * c[l] + (x1[l] * x2[l] + (y1[l] * y1[l] + hh));
                    let lf = (x1[l] - x2[l]) * ((a[l] + c[l]) / ((a[l] * c[l]) * q));
                    s[1][l] += lf * -h;
                    s[2][l] += lf * y1[l];
                } else {
                    let q = a[l] * c[l] + (y1[l] * y2[l] + (x1[l] * x1[l] + hh));
                    let lf = (y1[l] - y2[l]) * ((a[l] + c[l]) / ((a[l] * c[l]) * q));
                    s[0][l] += lf * h;
                    s[2][l] += lf * (xs[j - 1][l] - pb.x);
                }
            }
            (x1, y1, a) = (x2, y2, c);
        }
        for (acc_i, s_i) in acc.iter_mut().zip(&s) {
            for l in 0..LANES {
                acc_i[l] += s_i[l] * w[l];
            }
        }
    }
    rule.local_from_board(DVec3::new(sum4(&acc[0]), sum4(&acc[1]), sum4(&acc[2])))
}

/// The baseline build of [`rectilinear_sum_and_axis_gradient`], in board coordinates.
#[inline(always)]
pub(super) fn rectilinear_gradient_lanes(
    rule: &RectilinearRule,
    p: DVec3,
    n: DVec3,
) -> (DVec3, DVec3) {
    let pb = rule.board_from_local(p);
    let nb = rule.board_from_local_direction(n);
    let (h, hh) = (pb.z, pb.z * pb.z);
    let (nxh, nyh) = (nb.x * h, nb.y * h);
    let (mut acc_b, mut acc_g) = ([[0.0f64; LANES]; 3], [[0.0f64; LANES]; 3]);
    let m = rule.per_member;
    for (k, w) in rule.weights.iter().enumerate() {
        let (xs, ys) = (&rule.x[k * m..(k + 1) * m], &rule.y[k * m..(k + 1) * m]);
        let (mut x1, mut y1, mut a) = vertex(pb, hh, &xs[0], &ys[0]);
        let mut inv_a: Lanes = std::array::from_fn(|l| 1.0 / a[l]);
        let (mut sb, mut sg) = ([[0.0f64; LANES]; 3], [[0.0f64; LANES]; 3]);
        for j in 1..m {
            let (x2, y2, c) = vertex(pb, hh, &xs[j], &ys[j]);
            for l in 0..LANES {
                let (a, c, ia) = (a[l], c[l], inv_a[l]);
                // The common part of the general lanes: f, and ∇f = P r1 + Q r2.
                let dot = if rule.along_u[j - 1] {
                    x1[l] * x2[l] + (y1[l] * y1[l] + hh)
                } else {
                    y1[l] * y2[l] + (x1[l] * x1[l] + hh)
                };
                let (f, pp, qq, ic) = gradient_coefficients(a, c, ia, a * c + dot);
                let pq = pp + qq;
                inv_a[l] = ic;
                if rule.along_u[j - 1] {
                    // v = L (0, −h, Y), n × L = (0, n_z L, −n_y L), ∇f = (X1 P + X2 Q, Y(P+Q), h(P+Q)).
                    let ll = x1[l] - x2[l];
                    let lf = ll * f;
                    let nv = ll * (nb.z * y1[l] - nyh);
                    sb[1][l] += lf * -h;
                    sb[2][l] += lf * y1[l];
                    sg[0][l] += (x1[l] * pp + x2[l] * qq) * nv;
                    sg[1][l] += nb.z * lf + (y1[l] * pq) * nv;
                    sg[2][l] += (h * pq) * nv - nb.y * lf;
                } else {
                    // v = L (h, 0, −X), n × L = (−n_z L, 0, n_x L), ∇f = (X(P+Q), Y1 P + Y2 Q, h(P+Q)).
                    let ll = y1[l] - y2[l];
                    let lf = ll * f;
                    let nv = ll * (nxh - nb.z * x1[l]);
                    sb[0][l] += lf * h;
                    sb[2][l] += lf * (xs[j - 1][l] - pb.x);
                    sg[0][l] += (x1[l] * pq) * nv - nb.z * lf;
                    sg[1][l] += (y1[l] * pp + y2[l] * qq) * nv;
                    sg[2][l] += (h * pq) * nv + nb.x * lf;
                }
            }
            (x1, y1, a) = (x2, y2, c);
        }
        for i in 0..3 {
            for l in 0..LANES {
                acc_b[i][l] += sb[i][l] * w[l];
                acc_g[i][l] += sg[i][l] * w[l];
            }
        }
    }
    let total = |acc: &[Lanes; 3]| DVec3::new(sum4(&acc[0]), sum4(&acc[1]), sum4(&acc[2]));
    (
        rule.local_from_board(total(&acc_b)),
        rule.local_from_board(total(&acc_g)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::discrete_gauss::discrete_rule;
    use crate::sim::member_lanes::{LaneRule, members_sum, members_sum_and_axis_gradient};

    /// A square member of side 60 mm shrinking by 2 × 1.2 mm a turn, in a board turned by
    /// 0.3 rad about a tilted normal (so no side lies along a coordinate axis), 0.8 mm off the
    /// origin; and points 5–300 mm from it, above and below.
    fn family() -> (Vec<DVec3>, Vec<DVec3>, (DVec3, f64), Vec<DVec3>) {
        let normal = DVec3::new(0.2, -0.1, 1.0).normalize();
        let u0 = normal.any_orthonormal_vector();
        let (s, c) = 0.3f64.sin_cos();
        let u = u0 * c + normal.cross(u0) * s;
        let w = normal.cross(u);
        let origin = normal * 0.0008;
        let corners = [
            (-1.0, -1.0),
            (1.0, -1.0),
            (1.0, 1.0),
            (-1.0, 1.0),
            (-1.0, -1.0),
        ];
        let at = |x: f64, y: f64| origin + u * x + w * y;
        let base: Vec<DVec3> = corners
            .iter()
            .map(|&(x, y)| at(0.03 * x, 0.03 * y))
            .collect();
        let step: Vec<DVec3> = corners
            .iter()
            .map(|&(x, y)| u * (-0.0012 * x) + w * (-0.0012 * y))
            .collect();
        let points = (0..40)
            .map(|k| {
                let a = k as f64 * 0.7;
                let r = 0.005 + 0.3 * (k as f64 / 40.0).powi(2);
                let side = if k % 3 == 0 { -1.0 } else { 1.0 };
                origin + u * (0.05 * a.cos()) + w * (0.04 * a.sin()) + normal * (side * r)
            })
            .collect();
        (base, step, (normal, normal.dot(origin)), points)
    }

    #[test]
    fn rectilinear_lanes_equal_the_general_lanes() {
        let (base, step, plane, points) = family();
        let n = DVec3::new(0.3, -0.4, 0.866).normalize();
        for m in [2usize, 4, 5, 7, 9] {
            let rule = discrete_rule(20, m);
            let general = LaneRule::new(&rule, &base, &step);
            let rect = RectilinearRule::new(&rule, &base, &step, 20, plane, 1e-14).unwrap();
            // The sides alternate between the two directions.
            assert!(rect.along_u.len() == 4 && rect.along_u.windows(2).all(|s| s[0] != s[1]));
            for &p in &points {
                let b = members_sum(&general, p);
                let (b2, g) = members_sum_and_axis_gradient(&general, p, n);
                let br = rectilinear_sum(&rect, p);
                let (br2, gr) = rectilinear_sum_and_axis_gradient(&rect, p, n);
                assert!((br - b).length() <= 1e-13 * b.length(), "{m} {p}: {br} {b}");
                assert!(
                    (br2 - b2).length() <= 1e-13 * b.length(),
                    "{m} {p}: {br2} {b2}"
                );
                assert!((gr - g).length() <= 1e-13 * g.length(), "{m} {p}: {gr} {g}");
            }
        }
    }

    /// A member with a diagonal side, or one off the plane, has no rectilinear form.
    #[test]
    fn a_diagonal_side_has_no_rectilinear_form() {
        let (mut base, step, plane, _) = family();
        let rule = discrete_rule(20, 4);
        let (u, w) = (base[1] - base[0], base[2] - base[1]);
        base[2] += u * 0.1;
        assert!(RectilinearRule::new(&rule, &base, &step, 20, plane, 1e-12).is_none());
        base[2] -= u * 0.1;
        assert!(RectilinearRule::new(&rule, &base, &step, 20, plane, 1e-12).is_some());
        base[2] += w.cross(u).normalize() * 1e-3;
        assert!(RectilinearRule::new(&rule, &base, &step, 20, plane, 1e-12).is_none());
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_rectilinear_lanes_equal_the_baseline_lanes_to_the_bit() {
        use crate::sim::rectilinear_lanes_avx2 as avx2;
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: nothing to compare");
            return;
        }
        let (base, step, plane, points) = family();
        let n = DVec3::new(0.3, -0.4, 0.866).normalize();
        let bits = |v: DVec3| v.to_array().map(f64::to_bits);
        for m in [3usize, 6, 9] {
            let rect = RectilinearRule::new(&discrete_rule(24, m), &base, &step, 24, plane, 1e-14)
                .unwrap();
            for &p in &points {
                // SAFETY: AVX2 checked above.
                let (b4, (b4g, g4)) = unsafe {
                    (
                        avx2::rectilinear_sum(&rect, p),
                        avx2::rectilinear_gradient(&rect, p, n),
                    )
                };
                let (b2g, g2) = rectilinear_gradient_lanes(&rect, p, n);
                assert_eq!(bits(b4), bits(rectilinear_sum_lanes(&rect, p)), "{p}");
                assert_eq!(bits(b4g), bits(b2g), "{p}");
                assert_eq!(bits(g4), bits(g2), "{p}");
            }
        }
    }
}
