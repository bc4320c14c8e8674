//! The AVX2 build of [`super::rectilinear_lanes`]'s sums, written with `std::arch` intrinsics
//! (as [`super::member_lanes_avx2`], whose helpers it shares). Each function does exactly the
//! operations of the plain lanes, in the same order and without fused multiply–add, so the two
//! are equal to the bit (`the_avx2_rectilinear_lanes_equal_the_baseline_lanes_to_the_bit`); read
//! the plain version for the formulas.

use super::member_lanes_avx2::{add, gradient_coefficients, load, mul, splat, sub, sum_lanes};
use super::rectilinear_lanes::RectilinearRule;
use glam::DVec3;
use std::arch::x86_64::{__m256d, _mm256_div_pd, _mm256_setzero_pd, _mm256_sqrt_pd};

/// `X = P_u − x`, `Y = P_w − y` of one vertex and its distance `√((X² + Y²) + h²)`.
#[inline]
#[target_feature(enable = "avx2")]
fn vertex(
    pbx: __m256d,
    pby: __m256d,
    hh: __m256d,
    x: &[f64; 4],
    y: &[f64; 4],
) -> (__m256d, __m256d, __m256d) {
    let big_x = sub(pbx, load(x));
    let big_y = sub(pby, load(y));
    let a = _mm256_sqrt_pd(add(add(mul(big_x, big_x), mul(big_y, big_y)), hh));
    (big_x, big_y, a)
}

/// A point in board coordinates as lanes: `P_u`, `P_w`, `h`, `h²` and `−h`.
#[inline]
#[target_feature(enable = "avx2")]
fn board_splats(pb: DVec3) -> (__m256d, __m256d, __m256d, __m256d, __m256d) {
    (
        splat(pb.x),
        splat(pb.y),
        splat(pb.z),
        splat(pb.z * pb.z),
        splat(-pb.z),
    )
}

/// Three lanes' sums, each in lane order, as a vector.
#[inline]
#[target_feature(enable = "avx2")]
fn total(v: &[__m256d; 3]) -> DVec3 {
    DVec3::new(sum_lanes(v[0]), sum_lanes(v[1]), sum_lanes(v[2]))
}

/// The members' field sum ([`super::rectilinear_lanes::rectilinear_sum`]).
#[target_feature(enable = "avx2")]
pub(super) fn rectilinear_sum(rule: &RectilinearRule, p: DVec3) -> DVec3 {
    let pb = rule.board_from_local(p);
    let (pbx, pby, h, hh, neg_h) = board_splats(pb);
    let zero = _mm256_setzero_pd();
    let mut acc = [zero; 3];
    let m = rule.per_member;
    for (k, w) in rule.weights.iter().enumerate() {
        let (xs, ys) = (&rule.x[k * m..(k + 1) * m], &rule.y[k * m..(k + 1) * m]);
        let (mut x1, mut y1, mut a) = vertex(pbx, pby, hh, &xs[0], &ys[0]);
        let mut s = [zero; 3];
        for j in 1..m {
            let (x2, y2, c) = vertex(pbx, pby, hh, &xs[j], &ys[j]);
            if rule.along_u[j - 1] {
                let q = add(mul(a, c), add(mul(x1, x2), add(mul(y1, y1), hh)));
                let lf = mul(sub(x1, x2), _mm256_div_pd(add(a, c), mul(mul(a, c), q)));
                s[1] = add(s[1], mul(lf, neg_h));
                s[2] = add(s[2], mul(lf, y1));
            } else {
                let q = add(mul(a, c), add(mul(y1, y2), add(mul(x1, x1), hh)));
                let lf = mul(sub(y1, y2), _mm256_div_pd(add(a, c), mul(mul(a, c), q)));
                s[0] = add(s[0], mul(lf, h));
                s[2] = add(s[2], mul(lf, sub(load(&xs[j - 1]), pbx)));
            }
            (x1, y1, a) = (x2, y2, c);
        }
        let w = load(w);
        for i in 0..3 {
            acc[i] = add(acc[i], mul(s[i], w));
        }
    }
    rule.local_from_board(total(&acc))
}

/// The members' field sum and `∇(n·B)`
/// ([`super::rectilinear_lanes::rectilinear_sum_and_axis_gradient`]).
#[target_feature(enable = "avx2")]
pub(super) fn rectilinear_gradient(rule: &RectilinearRule, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
    let pb = rule.board_from_local(p);
    let nb = rule.board_from_local_direction(n);
    let (pbx, pby, h, hh, neg_h) = board_splats(pb);
    let (nbx, nby, nbz) = (splat(nb.x), splat(nb.y), splat(nb.z));
    let (nxh, nyh) = (splat(nb.x * pb.z), splat(nb.y * pb.z));
    let one = splat(1.0);
    let zero = _mm256_setzero_pd();
    let (mut acc_b, mut acc_g) = ([zero; 3], [zero; 3]);
    let m = rule.per_member;
    for (k, w) in rule.weights.iter().enumerate() {
        let (xs, ys) = (&rule.x[k * m..(k + 1) * m], &rule.y[k * m..(k + 1) * m]);
        let (mut x1, mut y1, mut a) = vertex(pbx, pby, hh, &xs[0], &ys[0]);
        let mut inv_a = _mm256_div_pd(one, a);
        let (mut sb, mut sg) = ([zero; 3], [zero; 3]);
        for j in 1..m {
            let (x2, y2, c) = vertex(pbx, pby, hh, &xs[j], &ys[j]);
            let u_side = rule.along_u[j - 1];
            let dot = if u_side {
                add(mul(x1, x2), add(mul(y1, y1), hh))
            } else {
                add(mul(y1, y2), add(mul(x1, x1), hh))
            };
            let (f, pp, qq, ic) = gradient_coefficients(a, c, inv_a, add(mul(a, c), dot));
            let pq = add(pp, qq);
            inv_a = ic;
            if u_side {
                let ll = sub(x1, x2);
                let lf = mul(ll, f);
                let nv = mul(ll, sub(mul(nbz, y1), nyh));
                sb[1] = add(sb[1], mul(lf, neg_h));
                sb[2] = add(sb[2], mul(lf, y1));
                sg[0] = add(sg[0], mul(add(mul(x1, pp), mul(x2, qq)), nv));
                sg[1] = add(sg[1], add(mul(nbz, lf), mul(mul(y1, pq), nv)));
                sg[2] = add(sg[2], sub(mul(mul(h, pq), nv), mul(nby, lf)));
            } else {
                let ll = sub(y1, y2);
                let lf = mul(ll, f);
                let nv = mul(ll, sub(nxh, mul(nbz, x1)));
                sb[0] = add(sb[0], mul(lf, h));
                sb[2] = add(sb[2], mul(lf, sub(load(&xs[j - 1]), pbx)));
                sg[0] = add(sg[0], sub(mul(mul(x1, pq), nv), mul(nbz, lf)));
                sg[1] = add(sg[1], mul(add(mul(y1, pp), mul(y2, qq)), nv));
                sg[2] = add(sg[2], add(mul(mul(h, pq), nv), mul(nbx, lf)));
            }
            (x1, y1, a) = (x2, y2, c);
        }
        let w = load(w);
        for i in 0..3 {
            acc_b[i] = add(acc_b[i], mul(sb[i], w));
            acc_g[i] = add(acc_g[i], mul(sg[i], w));
        }
    }
    (
        rule.local_from_board(total(&acc_b)),
        rule.local_from_board(total(&acc_g)),
    )
}
