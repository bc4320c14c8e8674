//! The quadrature members of a segment family ([`super::segment_family`]) four at a time: the
//! Biot–Savart sum of each member's segments, and its gradient along one direction, evaluated
//! in four lanes that the compiler turns into vector instructions.
//!
//! **Why by hand.** The spiral model spends its time in these sums (README "Speed"); a member at
//! a fractional turn index differs from the next only in its vertices, so the members are
//! independent, identical work — the case for SIMD. Rust has no stable portable SIMD, and
//! building for a newer CPU than x86-64 would stop the binary running on older machines, so the
//! lanes are plain `[f64; 4]` arrays written in straight-line loops and compiled twice: once
//! for the baseline (SSE2, two lanes per instruction) and once with AVX2 enabled (four), chosen
//! at run time by `is_x86_feature_detected!`. Both builds do the same IEEE operations in the
//! same order — no fused multiply–add, a fixed lane count and a fixed order of the final
//! reduction — so their results are equal to the bit on every machine
//! (`the_avx2_lanes_equal_the_baseline_lanes_to_the_bit`). Measured in benches/field_models.rs
//! (`coil_field_spiral_one_point`, `derivatives_8_channels_spiral`).
//!
//! **Formulas.** Per segment from `A` to `B` at `P` (Hanson & Hirshman 2002, as in
//! [`super::spiral`]): `r1 = P − A`, `r2 = P − B`, `a = |r1|`, `c = |r2|`, `q = a c + r1·r2`,
//! `v = r1 × r2`, `f = (a + c)/(a c q)`, `B = v f` (per `μ0 I/(4π)`). Along a unit direction
//! `n`: `∇(n·B) = f (n × L) + (n·v) ∇f` with `L = B − A` and
//! `∇f = (r̂1 + r̂2)/(a c q) − f [r1/a² + r2/c² + (c r̂1 + a r̂2 + r1 + r2)/q]`; one division
//! gives both `1/c = q/(c q)` and `1/q = c/(c q)`. The members are far from the wire (the
//! family's rule guarantees it), so no lane tests for a point on a segment; `q > 0` there.

use super::discrete_gauss::DiscreteRule;
use glam::DVec3;

/// Lanes per chunk of members.
pub const LANES: usize = 4;

type Lanes = [f64; LANES];

/// A rule's nodes and weights in chunks of [`LANES`]; the last chunk is padded with node 0 at
/// weight 0 (a real member, so its terms are finite, times 0).
#[derive(Debug, Clone)]
pub struct LaneRule {
    nodes: Vec<Lanes>,
    weights: Vec<Lanes>,
}

impl LaneRule {
    /// The chunks of `rule`.
    pub fn new(rule: &DiscreteRule) -> Self {
        let chunks = rule.nodes.len().div_ceil(LANES);
        let lane = |v: &[f64], fill: f64, k: usize| -> Lanes {
            std::array::from_fn(|l| v.get(k * LANES + l).copied().unwrap_or(fill))
        };
        Self {
            nodes: (0..chunks)
                .map(|k| lane(&rule.nodes, rule.nodes[0], k))
                .collect(),
            weights: (0..chunks).map(|k| lane(&rule.weights, 0.0, k)).collect(),
        }
    }
}

/// A 3-vector in each lane.
#[derive(Clone, Copy)]
struct V4 {
    x: Lanes,
    y: Lanes,
    z: Lanes,
}

impl V4 {
    /// `p − (base + step·t)` in each lane: `P` relative to the members' vertex.
    #[inline(always)]
    fn from_vertex(p: DVec3, base: DVec3, step: DVec3, t: &Lanes) -> Self {
        Self {
            x: std::array::from_fn(|l| p.x - (base.x + step.x * t[l])),
            y: std::array::from_fn(|l| p.y - (base.y + step.y * t[l])),
            z: std::array::from_fn(|l| p.z - (base.z + step.z * t[l])),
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
pub fn members_sum(base: &[DVec3], step: &[DVec3], rule: &LaneRule, p: DVec3) -> DVec3 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { members_sum_avx2(base, step, rule, p) };
    }
    members_sum_lanes(base, step, rule, p)
}

/// [`members_sum`] and `∇(n·B)` (m⁻², per `μ0 I/(4π)`) for the unit direction `n`.
pub fn members_sum_and_axis_gradient(
    base: &[DVec3],
    step: &[DVec3],
    rule: &LaneRule,
    p: DVec3,
    n: DVec3,
) -> (DVec3, DVec3) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { members_gradient_avx2(base, step, rule, p, n) };
    }
    members_gradient_lanes(base, step, rule, p, n)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn members_sum_avx2(base: &[DVec3], step: &[DVec3], rule: &LaneRule, p: DVec3) -> DVec3 {
    members_sum_lanes(base, step, rule, p)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn members_gradient_avx2(
    base: &[DVec3],
    step: &[DVec3],
    rule: &LaneRule,
    p: DVec3,
    n: DVec3,
) -> (DVec3, DVec3) {
    members_gradient_lanes(base, step, rule, p, n)
}

/// The baseline build of [`members_sum`] (public for the bit-equality test).
#[doc(hidden)]
#[inline(always)]
pub fn members_sum_lanes(base: &[DVec3], step: &[DVec3], rule: &LaneRule, p: DVec3) -> DVec3 {
    let mut acc = V4 {
        x: [0.0; LANES],
        y: [0.0; LANES],
        z: [0.0; LANES],
    };
    for (t, w) in rule.nodes.iter().zip(&rule.weights) {
        let mut r1 = V4::from_vertex(p, base[0], step[0], t);
        let mut a = r1.norm();
        let mut s = V4 {
            x: [0.0; LANES],
            y: [0.0; LANES],
            z: [0.0; LANES],
        };
        for j in 1..base.len() {
            let r2 = V4::from_vertex(p, base[j], step[j], t);
            let c = r2.norm();
            for l in 0..LANES {
                let q = a[l] * c[l] + (r1.x[l] * r2.x[l] + r1.y[l] * r2.y[l] + r1.z[l] * r2.z[l]);
                let f = (a[l] + c[l]) / (a[l] * c[l] * q);
                s.x[l] += (r1.y[l] * r2.z[l] - r1.z[l] * r2.y[l]) * f;
                s.y[l] += (r1.z[l] * r2.x[l] - r1.x[l] * r2.z[l]) * f;
                s.z[l] += (r1.x[l] * r2.y[l] - r1.y[l] * r2.x[l]) * f;
            }
            r1 = r2;
            a = c;
        }
        for l in 0..LANES {
            acc.x[l] += s.x[l] * w[l];
            acc.y[l] += s.y[l] * w[l];
            acc.z[l] += s.z[l] * w[l];
        }
    }
    reduce(&acc)
}

/// The baseline build of [`members_sum_and_axis_gradient`] (public for the bit-equality test).
#[doc(hidden)]
#[inline(always)]
pub fn members_gradient_lanes(
    base: &[DVec3],
    step: &[DVec3],
    rule: &LaneRule,
    p: DVec3,
    n: DVec3,
) -> (DVec3, DVec3) {
    let zero = V4 {
        x: [0.0; LANES],
        y: [0.0; LANES],
        z: [0.0; LANES],
    };
    let (mut acc_b, mut acc_g) = (zero, zero);
    for (t, w) in rule.nodes.iter().zip(&rule.weights) {
        let mut r1 = V4::from_vertex(p, base[0], step[0], t);
        let mut a = r1.norm();
        let mut inv_a: Lanes = std::array::from_fn(|l| 1.0 / a[l]);
        let (mut sb, mut sg) = (zero, zero);
        for j in 1..base.len() {
            let r2 = V4::from_vertex(p, base[j], step[j], t);
            let c = r2.norm();
            let mut inv_c = [0.0; LANES];
            for l in 0..LANES {
                let (r1x, r1y, r1z) = (r1.x[l], r1.y[l], r1.z[l]);
                let (r2x, r2y, r2z) = (r2.x[l], r2.y[l], r2.z[l]);
                let q = a[l] * c[l] + (r1x * r2x + r1y * r2y + r1z * r2z);
                // One division for 1/c and 1/q.
                let inv_cq = 1.0 / (c[l] * q);
                let ic = q * inv_cq;
                let iq = c[l] * inv_cq;
                inv_c[l] = ic;
                let f_ac = inv_a[l] * inv_cq;
                let f = (a[l] + c[l]) * f_ac;
                let (u1x, u1y, u1z) = (r1x * inv_a[l], r1y * inv_a[l], r1z * inv_a[l]);
                let (u2x, u2y, u2z) = (r2x * ic, r2y * ic, r2z * ic);
                let (ia2, ic2) = (inv_a[l] * inv_a[l], ic * ic);
                let gfx = (u1x + u2x) * f_ac
                    - (r1x * ia2 + r2x * ic2 + (u1x * c[l] + u2x * a[l] + r1x + r2x) * iq) * f;
                let gfy = (u1y + u2y) * f_ac
                    - (r1y * ia2 + r2y * ic2 + (u1y * c[l] + u2y * a[l] + r1y + r2y) * iq) * f;
                let gfz = (u1z + u2z) * f_ac
                    - (r1z * ia2 + r2z * ic2 + (u1z * c[l] + u2z * a[l] + r1z + r2z) * iq) * f;
                let vx = r1y * r2z - r1z * r2y;
                let vy = r1z * r2x - r1x * r2z;
                let vz = r1x * r2y - r1y * r2x;
                // L = B − A = r1 − r2.
                let (lx, ly, lz) = (r1x - r2x, r1y - r2y, r1z - r2z);
                let nv = n.x * vx + n.y * vy + n.z * vz;
                sb.x[l] += vx * f;
                sb.y[l] += vy * f;
                sb.z[l] += vz * f;
                sg.x[l] += (n.y * lz - n.z * ly) * f + gfx * nv;
                sg.y[l] += (n.z * lx - n.x * lz) * f + gfy * nv;
                sg.z[l] += (n.x * ly - n.y * lx) * f + gfz * nv;
            }
            r1 = r2;
            a = c;
            inv_a = inv_c;
        }
        for l in 0..LANES {
            acc_b.x[l] += sb.x[l] * w[l];
            acc_b.y[l] += sb.y[l] * w[l];
            acc_b.z[l] += sb.z[l] * w[l];
            acc_g.x[l] += sg.x[l] * w[l];
            acc_g.y[l] += sg.y[l] * w[l];
            acc_g.z[l] += sg.z[l] * w[l];
        }
    }
    (reduce(&acc_b), reduce(&acc_g))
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
            let lanes = LaneRule::new(&rule);
            for &p in &points {
                let (mut b, mut gn) = (DVec3::ZERO, DVec3::ZERO);
                for (&t, &w) in rule.nodes.iter().zip(&rule.weights) {
                    let vertex = |j: usize| base[j] + step[j] * t;
                    b += polyline_sum::<false>(base.len(), vertex, p).unwrap() * w;
                    let (_, g) = polyline_sum_and_gradient::<false>(base.len(), vertex, p).unwrap();
                    gn += g.transpose() * n * w;
                }
                let bl = members_sum(&base, &step, &lanes, p);
                let (bl2, gl) = members_sum_and_axis_gradient(&base, &step, &lanes, p, n);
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

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_lanes_equal_the_baseline_lanes_to_the_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: nothing to compare");
            return;
        }
        let (base, step, points) = family();
        let n = DVec3::new(0.3, -0.4, 0.866).normalize();
        let bits = |v: DVec3| v.to_array().map(f64::to_bits);
        for m in [3usize, 6, 9] {
            let lanes = LaneRule::new(&discrete_rule(24, m));
            for &p in &points {
                // SAFETY: AVX2 checked above.
                let (b4, (b4g, g4)) = unsafe {
                    (
                        members_sum_avx2(&base, &step, &lanes, p),
                        members_gradient_avx2(&base, &step, &lanes, p, n),
                    )
                };
                let b2 = members_sum_lanes(&base, &step, &lanes, p);
                let (b2g, g2) = members_gradient_lanes(&base, &step, &lanes, p, n);
                assert_eq!(bits(b4), bits(b2), "{p}");
                assert_eq!(bits(b4g), bits(b2g), "{p}");
                assert_eq!(bits(g4), bits(g2), "{p}");
            }
        }
    }
}
