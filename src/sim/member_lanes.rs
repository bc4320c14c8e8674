//! The quadrature members of a segment family ([`super::segment_family`]) and the track's other
//! segments four at a time: the Biot–Savart sum of their segments, and its gradient along one
//! direction, in four lanes.
//!
//! **Why by hand.** The spiral model spends its time in these sums (README "Speed"); a member at
//! a fractional turn index differs from the next only in its vertices, so the members are
//! independent, identical work — the case for SIMD. Rust has no stable portable SIMD, and
//! building for a newer CPU than x86-64 would stop the binary running on older machines. So the
//! lanes here are plain `[f64; 4]` arrays (any CPU; the compiler vectorises them in part), and
//! `member_lanes_avx2.rs` does the same with AVX2 intrinsics, chosen at run time by
//! `is_x86_feature_detected!` (the compiler's own vectorisation of the plain lanes ran half in
//! 128-bit halves and spilled to the stack). Both do the same IEEE operations in the same order —
//! no fused multiply–add, a fixed lane count and a fixed order of the final reduction — so their
//! results are equal to the bit on every machine
//! (`the_avx2_lanes_equal_the_baseline_lanes_to_the_bit`). Measured in benches/field_models.rs
//! (`coil_field_spiral_one_point`, `derivatives_8_channels_spiral`, `solve_near_start_spiral`).
//!
//! **Formulas.** Per segment from `A` to `B` at `P` (Hanson & Hirshman 2002, as in
//! [`super::spiral`]): `r1 = P − A`, `r2 = P − B`, `a = |r1|`, `c = |r2|`, `q = a c + r1·r2`,
//! `v = r1 × r2`, `f = (a + c)/(a c q)`, `B = v f` (per `μ0 I/(4π)`). Along a unit direction
//! `n`: `∇(n·B) = f (n × L) + (n·v) ∇f` with `L = B − A` and
//! `∇f = (r̂1 + r̂2)/(a c q) − f [r1/a² + r2/c² + (c r̂1 + a r̂2 + r1 + r2)/q] = P r1 + Q r2` with
//! `P = 1/(a² c q) − f (1/a² + c/(a q) + 1/q)` and `Q = 1/(a c² q) − f (1/c² + a/(c q) + 1/q)`
//! (no cancellation: the large terms near the wire share their sign); one division gives both
//! `1/c = q/(c q)` and `1/q = c/(c q)`. The members are far from the wire (the
//! family's rule guarantees it), so no lane tests for a point on a segment; `q > 0` there.

use super::discrete_gauss::DiscreteRule;
use super::loop_field::MIN_WIRE_DISTANCE_M;
use glam::DVec3;

/// Lanes per chunk of members.
pub const LANES: usize = 4;

/// One f64 per lane.
pub type Lanes = [f64; LANES];

/// A family's members at a rule's nodes, in chunks of [`LANES`]: each chunk's member vertices
/// `v_j(t) = base_j + step_j·t` (m) computed once, and its weights. The last chunk is padded
/// with node 0 at weight 0 (a real member, so its terms are finite, times 0).
#[derive(Debug, Clone)]
pub struct LaneRule {
    /// Vertices per member (the period + 1).
    per_member: usize,
    /// Chunk k's vertex j at `k · per_member + j`.
    vertices: Vec<V4>,
    weights: Vec<Lanes>,
}

impl LaneRule {
    /// The members of the family `base`, `step` (m) at the nodes of `rule`.
    pub fn new(rule: &DiscreteRule, base: &[DVec3], step: &[DVec3]) -> Self {
        let chunks = rule.nodes.len().div_ceil(LANES);
        let lane = |v: &[f64], fill: f64, k: usize| -> Lanes {
            std::array::from_fn(|l| v.get(k * LANES + l).copied().unwrap_or(fill))
        };
        let vertices = (0..chunks)
            .flat_map(|k| {
                let t = lane(&rule.nodes, rule.nodes[0], k);
                base.iter().zip(step).map(move |(b, d)| V4 {
                    x: std::array::from_fn(|l| b.x + d.x * t[l]),
                    y: std::array::from_fn(|l| b.y + d.y * t[l]),
                    z: std::array::from_fn(|l| b.z + d.z * t[l]),
                })
            })
            .collect();
        Self {
            per_member: base.len(),
            vertices,
            weights: (0..chunks).map(|k| lane(&rule.weights, 0.0, k)).collect(),
        }
    }

    /// The chunks: each one's member vertices and weights.
    pub(super) fn chunks(&self) -> impl Iterator<Item = (&[V4], &Lanes)> {
        self.vertices.chunks(self.per_member).zip(&self.weights)
    }
}

/// A 3-vector in each lane.
#[derive(Clone, Copy, Debug)]
pub(super) struct V4 {
    pub(super) x: Lanes,
    pub(super) y: Lanes,
    pub(super) z: Lanes,
}

impl V4 {
    const ZERO: Self = Self {
        x: [0.0; LANES],
        y: [0.0; LANES],
        z: [0.0; LANES],
    };

    /// `p − v` in each lane: `P` relative to a vertex of the members.
    #[inline(always)]
    fn from_vertex(p: DVec3, v: &V4) -> Self {
        Self {
            x: std::array::from_fn(|l| p.x - v.x[l]),
            y: std::array::from_fn(|l| p.y - v.y[l]),
            z: std::array::from_fn(|l| p.z - v.z[l]),
        }
    }

    #[inline(always)]
    fn norm(&self) -> Lanes {
        std::array::from_fn(|l| {
            (self.x[l] * self.x[l] + self.y[l] * self.y[l] + self.z[l] * self.z[l]).sqrt()
        })
    }
}

/// The sum of the lanes of `acc` in lane order.
#[inline(always)]
fn reduce(acc: &V4) -> DVec3 {
    let sum = |v: &Lanes| ((v[0] + v[1]) + v[2]) + v[3];
    DVec3::new(sum(&acc.x), sum(&acc.y), sum(&acc.z))
}

/// `Σ_nodes w_t Σ_j B_seg(v_j(t), v_{j+1}(t))` at `p` (m⁻¹, per `μ0 I/(4π)`), the members'
/// vertices `v_j(t) = base[j] + step[j]·t` (m).
pub fn members_sum(rule: &LaneRule, p: DVec3) -> DVec3 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { super::member_lanes_avx2::members_sum(rule, p) };
    }
    members_sum_lanes(rule, p)
}

/// [`members_sum`] and `∇(n·B)` (m⁻², per `μ0 I/(4π)`) for the unit direction `n`.
pub fn members_sum_and_axis_gradient(rule: &LaneRule, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { super::member_lanes_avx2::members_gradient(rule, p, n) };
    }
    members_gradient_lanes(rule, p, n)
}

/// One segment's field per `μ0 I/(4π)`, `v f` (module docs), in one lane; 0 where `q ≤ 0` (a
/// point on the segment; the exact segments test for it before).
#[inline(always)]
fn segment_field(r1: [f64; 3], r2: [f64; 3], a: f64, c: f64) -> [f64; 3] {
    let q = a * c + (r1[0] * r2[0] + r1[1] * r2[1] + r1[2] * r2[2]);
    let f = if q > 0.0 { (a + c) / (a * c * q) } else { 0.0 };
    [
        (r1[1] * r2[2] - r1[2] * r2[1]) * f,
        (r1[2] * r2[0] - r1[0] * r2[2]) * f,
        (r1[0] * r2[1] - r1[1] * r2[0]) * f,
    ]
}

/// A segment's `f = (a + c)/(a c q)` and the coefficients `P`, `Q` of `∇f = P r1 + Q r2`
/// (module docs) from `a`, `c`, `1/a` and `q`, with `1/c` (the next segment's `1/a`): two
/// coefficients per lane instead of ∇f's nine terms per component, and one division for both
/// `1/c = q/(c q)` and `1/q = c/(c q)`.
#[inline(always)]
pub(super) fn gradient_coefficients(a: f64, c: f64, inv_a: f64, q: f64) -> (f64, f64, f64, f64) {
    let inv_cq = 1.0 / (c * q);
    let ic = q * inv_cq;
    let iq = c * inv_cq;
    let f_ac = inv_a * inv_cq;
    let f = (a + c) * f_ac;
    let pp = f_ac * inv_a - f * ((inv_a * inv_a + (c * iq) * inv_a) + iq);
    let qq = f_ac * ic - f * ((ic * ic + (a * iq) * ic) + iq);
    (f, pp, qq, ic)
}

/// One segment's field `v f` and `∇(n·B)` per `μ0 I/(4π)` (module docs) in one lane, given
/// `1/a`; returns them with `1/c` (the next segment's `1/a`, valid where `q > 0`, which holds
/// for every member of a rule). Both are 0 where `q ≤ 0` (a point on the segment, which the
/// exact segments test for before).
#[inline(always)]
fn segment_gradient(
    r1: [f64; 3],
    r2: [f64; 3],
    a: f64,
    c: f64,
    inv_a: f64,
    n: DVec3,
) -> ([f64; 3], [f64; 3], f64) {
    let q = a * c + (r1[0] * r2[0] + r1[1] * r2[1] + r1[2] * r2[2]);
    let (f, pp, qq, ic) = gradient_coefficients(a, c, inv_a, q);
    let grad_f: [f64; 3] = std::array::from_fn(|k| r1[k] * pp + r2[k] * qq);
    let v = [
        r1[1] * r2[2] - r1[2] * r2[1],
        r1[2] * r2[0] - r1[0] * r2[2],
        r1[0] * r2[1] - r1[1] * r2[0],
    ];
    // L = B − A = r1 − r2.
    let l = [r1[0] - r2[0], r1[1] - r2[1], r1[2] - r2[2]];
    let nv = n.x * v[0] + n.y * v[1] + n.z * v[2];
    let n_cross_l = [
        n.y * l[2] - n.z * l[1],
        n.z * l[0] - n.x * l[2],
        n.x * l[1] - n.y * l[0],
    ];
    let keep = q > 0.0;
    (
        std::array::from_fn(|k| if keep { v[k] * f } else { 0.0 }),
        std::array::from_fn(|k| {
            if keep {
                n_cross_l[k] * f + grad_f[k] * nv
            } else {
                0.0
            }
        }),
        ic,
    )
}

/// Lane `l` of `v` as an array.
#[inline(always)]
fn lane(v: &V4, l: usize) -> [f64; 3] {
    [v.x[l], v.y[l], v.z[l]]
}

/// `acc[l] += s[l] · w[l]` for every lane.
#[inline(always)]
fn accumulate(acc: &mut V4, s: &V4, w: &Lanes) {
    for l in 0..LANES {
        acc.x[l] += s.x[l] * w[l];
        acc.y[l] += s.y[l] * w[l];
        acc.z[l] += s.z[l] * w[l];
    }
}

/// `acc[l] += t` for lane `l`.
#[inline(always)]
fn add_lane(acc: &mut V4, l: usize, t: [f64; 3]) {
    acc.x[l] += t[0];
    acc.y[l] += t[1];
    acc.z[l] += t[2];
}

/// The baseline build of [`members_sum`].
#[inline(always)]
fn members_sum_lanes(rule: &LaneRule, p: DVec3) -> DVec3 {
    let mut acc = V4::ZERO;
    for (vertices, w) in rule.chunks() {
        let mut r1 = V4::from_vertex(p, &vertices[0]);
        let mut a = r1.norm();
        let mut s = V4::ZERO;
        for v in &vertices[1..] {
            let r2 = V4::from_vertex(p, v);
            let c = r2.norm();
            for l in 0..LANES {
                add_lane(
                    &mut s,
                    l,
                    segment_field(lane(&r1, l), lane(&r2, l), a[l], c[l]),
                );
            }
            r1 = r2;
            a = c;
        }
        accumulate(&mut acc, &s, w);
    }
    reduce(&acc)
}

/// The baseline build of [`members_sum_and_axis_gradient`].
#[inline(always)]
fn members_gradient_lanes(rule: &LaneRule, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
    let (mut acc_b, mut acc_g) = (V4::ZERO, V4::ZERO);
    for (vertices, w) in rule.chunks() {
        let mut r1 = V4::from_vertex(p, &vertices[0]);
        let mut a = r1.norm();
        let mut inv_a: Lanes = std::array::from_fn(|l| 1.0 / a[l]);
        let (mut sb, mut sg) = (V4::ZERO, V4::ZERO);
        for v in &vertices[1..] {
            let r2 = V4::from_vertex(p, v);
            let c = r2.norm();
            for l in 0..LANES {
                let (b, g, ic) =
                    segment_gradient(lane(&r1, l), lane(&r2, l), a[l], c[l], inv_a[l], n);
                add_lane(&mut sb, l, b);
                add_lane(&mut sg, l, g);
                inv_a[l] = ic;
            }
            r1 = r2;
            a = c;
        }
        accumulate(&mut acc_b, &sb, w);
        accumulate(&mut acc_g, &sg, w);
    }
    (reduce(&acc_b), reduce(&acc_g))
}

/// Separate segments (m), four to a chunk: the parts of a track outside its families, summed
/// exactly. The last chunk is padded with copies of the first segment at weight 0.
#[derive(Debug, Clone)]
pub struct SegmentLanes {
    starts: Vec<V4>,
    ends: Vec<V4>,
    weights: Vec<Lanes>,
}

impl SegmentLanes {
    /// The segments `(A, B)`.
    pub fn new(segments: &[(DVec3, DVec3)]) -> Self {
        let chunks = segments.len().div_ceil(LANES);
        let pick = |k: usize, l: usize| segments.get(k * LANES + l).unwrap_or(&segments[0]);
        let v4 = |k: usize, end: fn(&(DVec3, DVec3)) -> DVec3| V4 {
            x: std::array::from_fn(|l| end(pick(k, l)).x),
            y: std::array::from_fn(|l| end(pick(k, l)).y),
            z: std::array::from_fn(|l| end(pick(k, l)).z),
        };
        Self {
            starts: (0..chunks).map(|k| v4(k, |s| s.0)).collect(),
            ends: (0..chunks).map(|k| v4(k, |s| s.1)).collect(),
            weights: (0..chunks)
                .map(|k| {
                    std::array::from_fn(|l| {
                        if k * LANES + l < segments.len() {
                            1.0
                        } else {
                            0.0
                        }
                    })
                })
                .collect(),
        }
    }

    /// The chunks: each one's segment starts, ends and weights.
    pub(super) fn chunks(&self) -> impl Iterator<Item = (&V4, &V4, &Lanes)> {
        self.starts
            .iter()
            .zip(&self.ends)
            .zip(&self.weights)
            .map(|((a, b), w)| (a, b, w))
    }
}

/// `P − A` and `P − B` of a chunk of segments, their lengths, and whether any lane's point is
/// within 1 µm of its segment (the test of [`super::spiral`]).
#[inline(always)]
fn chunk_offsets(p: DVec3, a: &V4, b: &V4) -> (V4, V4, Lanes, Lanes, bool) {
    let r1 = V4 {
        x: std::array::from_fn(|l| p.x - a.x[l]),
        y: std::array::from_fn(|l| p.y - a.y[l]),
        z: std::array::from_fn(|l| p.z - a.z[l]),
    };
    let r2 = V4 {
        x: std::array::from_fn(|l| p.x - b.x[l]),
        y: std::array::from_fn(|l| p.y - b.y[l]),
        z: std::array::from_fn(|l| p.z - b.z[l]),
    };
    let (ra, rc) = (r1.norm(), r2.norm());
    let mut on_wire = false;
    let eps = MIN_WIRE_DISTANCE_M;
    for l in 0..LANES {
        let (u, w) = (lane(&r1, l), lane(&r2, l));
        let seg = [u[0] - w[0], u[1] - w[1], u[2] - w[2]];
        let l2 = seg[0] * seg[0] + seg[1] * seg[1] + seg[2] * seg[2];
        let t = u[0] * seg[0] + u[1] * seg[1] + u[2] * seg[2];
        let v = [
            u[1] * w[2] - u[2] * w[1],
            u[2] * w[0] - u[0] * w[2],
            u[0] * w[1] - u[1] * w[0],
        ];
        let v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        on_wire |= ra[l] < eps || rc[l] < eps || (t > 0.0 && t < l2 && v2 < eps * eps * l2);
    }
    (r1, r2, ra, rc, on_wire)
}

/// `Σ B_seg` over `segments` at `p` (m⁻¹, per `μ0 I/(4π)`); `None` within 1 µm of one.
pub fn segments_sum(segments: &SegmentLanes, p: DVec3) -> Option<DVec3> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { super::member_lanes_avx2::segments_sum(segments, p) };
    }
    segments_sum_lanes(segments, p)
}

/// [`segments_sum`] and `∇(n·B)` (m⁻²) for the unit direction `n`.
pub fn segments_sum_and_axis_gradient(
    segments: &SegmentLanes,
    p: DVec3,
    n: DVec3,
) -> Option<(DVec3, DVec3)> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { super::member_lanes_avx2::segments_gradient(segments, p, n) };
    }
    segments_gradient_lanes(segments, p, n)
}

/// The baseline build of [`segments_sum`].
#[inline(always)]
fn segments_sum_lanes(segments: &SegmentLanes, p: DVec3) -> Option<DVec3> {
    let mut acc = V4::ZERO;
    for (a, b, w) in segments.chunks() {
        let (r1, r2, ra, rc, on_wire) = chunk_offsets(p, a, b);
        if on_wire {
            return None;
        }
        let mut s = V4::ZERO;
        for l in 0..LANES {
            add_lane(
                &mut s,
                l,
                segment_field(lane(&r1, l), lane(&r2, l), ra[l], rc[l]),
            );
        }
        accumulate(&mut acc, &s, w);
    }
    Some(reduce(&acc))
}

/// The baseline build of [`segments_sum_and_axis_gradient`].
#[inline(always)]
fn segments_gradient_lanes(segments: &SegmentLanes, p: DVec3, n: DVec3) -> Option<(DVec3, DVec3)> {
    let (mut acc_b, mut acc_g) = (V4::ZERO, V4::ZERO);
    for (a, b, w) in segments.chunks() {
        let (r1, r2, ra, rc, on_wire) = chunk_offsets(p, a, b);
        if on_wire {
            return None;
        }
        let (mut sb, mut sg) = (V4::ZERO, V4::ZERO);
        for l in 0..LANES {
            let (fb, fg, _) =
                segment_gradient(lane(&r1, l), lane(&r2, l), ra[l], rc[l], 1.0 / ra[l], n);
            add_lane(&mut sb, l, fb);
            add_lane(&mut sg, l, fg);
        }
        accumulate(&mut acc_b, &sb, w);
        accumulate(&mut acc_g, &sg, w);
    }
    Some((reduce(&acc_b), reduce(&acc_g)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::discrete_gauss::discrete_rule;
    use crate::sim::spiral::{polyline_sum, polyline_sum_and_gradient};

    /// A square member of side 60 mm drifting inwards and upwards, and points 5–300 mm away.
    fn family() -> (Vec<DVec3>, Vec<DVec3>, Vec<DVec3>) {
        let base: Vec<DVec3> = [
            (-1.0, -1.0),
            (1.0, -1.0),
            (1.0, 1.0),
            (-1.0, 1.0),
            (-1.0, -1.0),
        ]
        .iter()
        .map(|&(x, y)| DVec3::new(0.03 * x, 0.03 * y, 0.0))
        .collect();
        let step: Vec<DVec3> = base
            .iter()
            .map(|v| DVec3::new(-v.x, -v.y, 0.0) * 0.02 + DVec3::Z * 1e-4)
            .collect();
        let points = (0..40)
            .map(|k| {
                let a = k as f64 * 0.7;
                let r = 0.005 + 0.3 * (k as f64 / 40.0).powi(2);
                DVec3::new(0.05 * a.cos(), 0.04 * a.sin(), r)
            })
            .collect();
        (base, step, points)
    }

    #[test]
    fn lanes_equal_the_member_by_member_sums() {
        let (base, step, points) = family();
        let n = DVec3::new(0.3, -0.4, 0.866).normalize();
        for m in [2usize, 4, 5, 7, 9] {
            let rule = discrete_rule(20, m);
            let lanes = LaneRule::new(&rule, &base, &step);
            for &p in &points {
                let (mut b, mut gn) = (DVec3::ZERO, DVec3::ZERO);
                for (&t, &w) in rule.nodes.iter().zip(&rule.weights) {
                    let vertex = |j: usize| base[j] + step[j] * t;
                    b += polyline_sum::<false>(base.len(), vertex, p).unwrap() * w;
                    let (_, g) = polyline_sum_and_gradient::<false>(base.len(), vertex, p).unwrap();
                    gn += g.transpose() * n * w;
                }
                let bl = members_sum(&lanes, p);
                let (bl2, gl) = members_sum_and_axis_gradient(&lanes, p, n);
                assert!((bl - b).length() <= 1e-14 * b.length(), "{m} {p}: {bl} {b}");
                assert!(
                    (bl2 - b).length() <= 1e-14 * b.length(),
                    "{m} {p}: {bl2} {b}"
                );
                assert!(
                    (gl - gn).length() <= 1e-13 * gn.length(),
                    "{m} {p}: {gl} {gn}"
                );
            }
        }
    }

    /// Seven separate segments (two chunks, one padded): sums against the scalar polyline sums
    /// segment by segment, and `None` within 1 µm of one of them.
    #[test]
    fn segment_lanes_equal_the_scalar_sums_and_refuse_a_point_on_a_wire() {
        let (base, step, points) = family();
        let segments: Vec<(DVec3, DVec3)> = (0..7)
            .map(|k| {
                let t = k as f64 * 3.1;
                let j = k % 4;
                (base[j] + step[j] * t, base[j + 1] + step[j + 1] * t)
            })
            .collect();
        let lanes = SegmentLanes::new(&segments);
        let n = DVec3::new(-0.6, 0.0, 0.8);
        for &p in &points {
            let (mut b, mut gn) = (DVec3::ZERO, DVec3::ZERO);
            for &(a, e) in &segments {
                let v = [a, e];
                b += polyline_sum::<true>(2, |k| v[k], p).unwrap();
                let (_, g) = polyline_sum_and_gradient::<true>(2, |k| v[k], p).unwrap();
                gn += g.transpose() * n;
            }
            let bl = segments_sum(&lanes, p).unwrap();
            let (bl2, gl) = segments_sum_and_axis_gradient(&lanes, p, n).unwrap();
            assert!((bl - b).length() <= 1e-14 * b.length(), "{p}: {bl} {b}");
            assert!((bl2 - b).length() <= 1e-14 * b.length(), "{p}: {bl2} {b}");
            assert!((gl - gn).length() <= 1e-13 * gn.length(), "{p}: {gl} {gn}");
        }
        let (a, e) = segments[5];
        let on_wire = a.lerp(e, 0.4) + (e - a).any_orthonormal_vector() * 0.5e-6;
        assert!(segments_sum(&lanes, on_wire).is_none());
        assert!(segments_sum_and_axis_gradient(&lanes, on_wire, n).is_none());
        assert!(segments_sum(&lanes, on_wire + DVec3::Z * 1e-3).is_some());
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_lanes_equal_the_baseline_lanes_to_the_bit() {
        use crate::sim::member_lanes_avx2 as avx2;
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: nothing to compare");
            return;
        }
        let (base, step, points) = family();
        let n = DVec3::new(0.3, -0.4, 0.866).normalize();
        let bits = |v: DVec3| v.to_array().map(f64::to_bits);
        for m in [3usize, 6, 9] {
            let lanes = LaneRule::new(&discrete_rule(24, m), &base, &step);
            for &p in &points {
                // SAFETY: AVX2 checked above.
                let (b4, (b4g, g4)) = unsafe {
                    (
                        avx2::members_sum(&lanes, p),
                        avx2::members_gradient(&lanes, p, n),
                    )
                };
                let b2 = members_sum_lanes(&lanes, p);
                let (b2g, g2) = members_gradient_lanes(&lanes, p, n);
                assert_eq!(bits(b4), bits(b2), "{p}");
                assert_eq!(bits(b4g), bits(b2g), "{p}");
                assert_eq!(bits(g4), bits(g2), "{p}");
            }
        }
        let segments: Vec<(DVec3, DVec3)> = (0..4).map(|j| (base[j], base[j + 1])).collect();
        let lanes = SegmentLanes::new(&segments[..3]);
        for &p in &points {
            // SAFETY: AVX2 checked above.
            let (b4, (b4g, g4)) = unsafe {
                (
                    avx2::segments_sum(&lanes, p).unwrap(),
                    avx2::segments_gradient(&lanes, p, n).unwrap(),
                )
            };
            let (b2g, g2) = segments_gradient_lanes(&lanes, p, n).unwrap();
            assert_eq!(
                bits(b4),
                bits(segments_sum_lanes(&lanes, p).unwrap()),
                "{p}"
            );
            assert_eq!(bits(b4g), bits(b2g), "{p}");
            assert_eq!(bits(g4), bits(g2), "{p}");
        }
    }
}
