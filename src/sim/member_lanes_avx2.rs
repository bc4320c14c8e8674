//! The AVX2 build of [`super::member_lanes`]'s sums (members and separate segments), written with `std::arch`
//! intrinsics: the compiler's own vectorisation of the plain lanes left half the work in
//! 128-bit halves and spilled the lanes to the stack (measured in benches/field_models.rs,
//! `solve_near_start_spiral`). Each function does exactly the operations of the plain lanes, in
//! the same order and without fused multiply–add, so the two are equal to the bit
//! (`the_avx2_lanes_equal_the_baseline_lanes_to_the_bit`); read the plain version for the
//! formulas.

use super::loop_field::MIN_WIRE_DISTANCE_M;
use super::member_lanes::{LANES, LaneRule, SegmentLanes, V4};
use glam::DVec3;
use std::arch::x86_64::{
    __m256d, _CMP_GT_OQ, _CMP_LT_OQ, _mm256_add_pd, _mm256_and_pd, _mm256_cmp_pd, _mm256_div_pd,
    _mm256_loadu_pd, _mm256_movemask_pd, _mm256_mul_pd, _mm256_or_pd, _mm256_set1_pd,
    _mm256_setzero_pd, _mm256_sqrt_pd, _mm256_storeu_pd, _mm256_sub_pd,
};

/// Four lanes of a 3-vector.
#[derive(Clone, Copy)]
pub(super) struct V {
    pub(super) x: __m256d,
    pub(super) y: __m256d,
    pub(super) z: __m256d,
}

#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn add(a: __m256d, b: __m256d) -> __m256d {
    _mm256_add_pd(a, b)
}

#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn sub(a: __m256d, b: __m256d) -> __m256d {
    _mm256_sub_pd(a, b)
}

#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn mul(a: __m256d, b: __m256d) -> __m256d {
    _mm256_mul_pd(a, b)
}

#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn splat(v: f64) -> __m256d {
    _mm256_set1_pd(v)
}

#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn load(v: &[f64; LANES]) -> __m256d {
    // SAFETY: `v` holds four f64; the load is unaligned.
    unsafe { _mm256_loadu_pd(v.as_ptr()) }
}

/// `x` where `q > 0`, else +0 (the plain lanes' `if q > 0.0 { x } else { 0.0 }`).
#[inline]
#[target_feature(enable = "avx2")]
fn where_positive(q: __m256d, x: __m256d) -> __m256d {
    _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(q, _mm256_setzero_pd()), x)
}

/// `p − v`.
#[inline]
#[target_feature(enable = "avx2")]
fn offset(p: &V, v: &V4) -> V {
    V {
        x: sub(p.x, load(&v.x)),
        y: sub(p.y, load(&v.y)),
        z: sub(p.z, load(&v.z)),
    }
}

#[inline]
#[target_feature(enable = "avx2")]
fn norm(v: &V) -> __m256d {
    _mm256_sqrt_pd(add(add(mul(v.x, v.x), mul(v.y, v.y)), mul(v.z, v.z)))
}

#[inline]
#[target_feature(enable = "avx2")]
fn zero() -> V {
    V {
        x: _mm256_setzero_pd(),
        y: _mm256_setzero_pd(),
        z: _mm256_setzero_pd(),
    }
}

/// `acc + s·w`.
#[inline]
#[target_feature(enable = "avx2")]
fn accumulate(acc: V, s: V, w: __m256d) -> V {
    V {
        x: add(acc.x, mul(s.x, w)),
        y: add(acc.y, mul(s.y, w)),
        z: add(acc.z, mul(s.z, w)),
    }
}

/// The lanes of `v` as an array.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn store(v: __m256d) -> [f64; LANES] {
    let mut l = [0.0f64; LANES];
    // SAFETY: `l` holds four f64; the store is unaligned.
    unsafe { _mm256_storeu_pd(l.as_mut_ptr(), v) };
    l
}

/// The lanes of `a` summed in lane order, `((a0 + a1) + a2) + a3`.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn sum_lanes(a: __m256d) -> f64 {
    let l = store(a);
    ((l[0] + l[1]) + l[2]) + l[3]
}

/// The lanes summed in lane order.
#[inline]
#[target_feature(enable = "avx2")]
fn reduce(v: &V) -> DVec3 {
    DVec3::new(sum_lanes(v.x), sum_lanes(v.y), sum_lanes(v.z))
}

/// `r1 · r2`.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn dot(r1: &V, r2: &V) -> __m256d {
    add(add(mul(r1.x, r2.x), mul(r1.y, r2.y)), mul(r1.z, r2.z))
}

/// `r1 × r2`.
#[inline]
#[target_feature(enable = "avx2")]
fn cross(r1: &V, r2: &V) -> V {
    V {
        x: sub(mul(r1.y, r2.z), mul(r1.z, r2.y)),
        y: sub(mul(r1.z, r2.x), mul(r1.x, r2.z)),
        z: sub(mul(r1.x, r2.y), mul(r1.y, r2.x)),
    }
}

/// `a + b`.
#[inline]
#[target_feature(enable = "avx2")]
fn plus(a: &V, b: &V) -> V {
    V {
        x: add(a.x, b.x),
        y: add(a.y, b.y),
        z: add(a.z, b.z),
    }
}

/// `n` in every lane.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn splat3(n: DVec3) -> V {
    V {
        x: splat(n.x),
        y: splat(n.y),
        z: splat(n.z),
    }
}

/// Lanes `[f64; 4]` × 3 as a vector.
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn load3(v: &V4) -> V {
    V {
        x: load(&v.x),
        y: load(&v.y),
        z: load(&v.z),
    }
}

/// One segment's `v f` (`segment_field` of the plain lanes).
#[inline]
#[target_feature(enable = "avx2")]
fn segment_field(r1: &V, r2: &V, a: __m256d, c: __m256d) -> V {
    let q = add(mul(a, c), dot(r1, r2));
    let f = where_positive(q, _mm256_div_pd(add(a, c), mul(mul(a, c), q)));
    let v = cross(r1, r2);
    V {
        x: mul(v.x, f),
        y: mul(v.y, f),
        z: mul(v.z, f),
    }
}

/// `f`, `P`, `Q` and `1/c` of a segment (`gradient_coefficients` of the plain lanes).
#[inline]
#[target_feature(enable = "avx2")]
pub(super) fn gradient_coefficients(
    a: __m256d,
    c: __m256d,
    inv_a: __m256d,
    q: __m256d,
) -> (__m256d, __m256d, __m256d, __m256d) {
    let inv_cq = _mm256_div_pd(splat(1.0), mul(c, q));
    let ic = mul(q, inv_cq);
    let iq = mul(c, inv_cq);
    let f_ac = mul(inv_a, inv_cq);
    let f = mul(add(a, c), f_ac);
    let pp = sub(
        mul(f_ac, inv_a),
        mul(f, add(add(mul(inv_a, inv_a), mul(mul(c, iq), inv_a)), iq)),
    );
    let qq = sub(
        mul(f_ac, ic),
        mul(f, add(add(mul(ic, ic), mul(mul(a, iq), ic)), iq)),
    );
    (f, pp, qq, ic)
}

/// One segment's `v f`, `∇(n·B)` and `1/c` (`segment_gradient` of the plain lanes).
#[inline]
#[target_feature(enable = "avx2")]
fn segment_gradient(
    r1: &V,
    r2: &V,
    a: __m256d,
    c: __m256d,
    inv_a: __m256d,
    n: &V,
) -> (V, V, __m256d) {
    let q = add(mul(a, c), dot(r1, r2));
    let (f, pp, qq, ic) = gradient_coefficients(a, c, inv_a, q);
    let gx = add(mul(r1.x, pp), mul(r2.x, qq));
    let gy = add(mul(r1.y, pp), mul(r2.y, qq));
    let gz = add(mul(r1.z, pp), mul(r2.z, qq));
    let v = cross(r1, r2);
    let (lx, ly, lz) = (sub(r1.x, r2.x), sub(r1.y, r2.y), sub(r1.z, r2.z));
    let nv = add(add(mul(n.x, v.x), mul(n.y, v.y)), mul(n.z, v.z));
    let ncl_x = sub(mul(n.y, lz), mul(n.z, ly));
    let ncl_y = sub(mul(n.z, lx), mul(n.x, lz));
    let ncl_z = sub(mul(n.x, ly), mul(n.y, lx));
    (
        V {
            x: where_positive(q, mul(v.x, f)),
            y: where_positive(q, mul(v.y, f)),
            z: where_positive(q, mul(v.z, f)),
        },
        V {
            x: where_positive(q, add(mul(ncl_x, f), mul(gx, nv))),
            y: where_positive(q, add(mul(ncl_y, f), mul(gy, nv))),
            z: where_positive(q, add(mul(ncl_z, f), mul(gz, nv))),
        },
        ic,
    )
}

/// `P − A`, `P − B`, their lengths, and whether any lane is within 1 µm of its segment
/// (`chunk_offsets` of the plain lanes).
#[inline]
#[target_feature(enable = "avx2")]
fn chunk_offsets(p: &V, a: &V4, b: &V4) -> (V, V, __m256d, __m256d, bool) {
    let (a, b) = (load3(a), load3(b));
    let r1 = V {
        x: sub(p.x, a.x),
        y: sub(p.y, a.y),
        z: sub(p.z, a.z),
    };
    let r2 = V {
        x: sub(p.x, b.x),
        y: sub(p.y, b.y),
        z: sub(p.z, b.z),
    };
    let (ra, rc) = (norm(&r1), norm(&r2));
    let seg = V {
        x: sub(r1.x, r2.x),
        y: sub(r1.y, r2.y),
        z: sub(r1.z, r2.z),
    };
    let l2 = dot(&seg, &seg);
    let t = dot(&r1, &seg);
    let v = cross(&r1, &r2);
    let v2 = dot(&v, &v);
    let eps = splat(MIN_WIRE_DISTANCE_M);
    let eps2 = splat(MIN_WIRE_DISTANCE_M * MIN_WIRE_DISTANCE_M);
    let zero = _mm256_setzero_pd();
    let near_end = _mm256_or_pd(
        _mm256_cmp_pd::<_CMP_LT_OQ>(ra, eps),
        _mm256_cmp_pd::<_CMP_LT_OQ>(rc, eps),
    );
    let beside = _mm256_and_pd(
        _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(t, zero),
            _mm256_cmp_pd::<_CMP_LT_OQ>(t, l2),
        ),
        _mm256_cmp_pd::<_CMP_LT_OQ>(v2, mul(eps2, l2)),
    );
    let on_wire = _mm256_movemask_pd(_mm256_or_pd(near_end, beside)) != 0;
    (r1, r2, ra, rc, on_wire)
}

/// The separate segments' field sum ([`super::member_lanes::segments_sum`]).
#[target_feature(enable = "avx2")]
pub(super) fn segments_sum(segments: &SegmentLanes, p: DVec3) -> Option<DVec3> {
    let p = splat3(p);
    let mut acc = zero();
    for (a, b, w) in segments.chunks() {
        let (r1, r2, ra, rc, on_wire) = chunk_offsets(&p, a, b);
        if on_wire {
            return None;
        }
        // 0 + term, as the plain lanes sum it (turns a −0 into +0).
        let s = plus(&zero(), &segment_field(&r1, &r2, ra, rc));
        acc = accumulate(acc, s, load(w));
    }
    Some(reduce(&acc))
}

/// The separate segments' field sum and `∇(n·B)`
/// ([`super::member_lanes::segments_sum_and_axis_gradient`]).
#[target_feature(enable = "avx2")]
pub(super) fn segments_gradient(
    segments: &SegmentLanes,
    p: DVec3,
    n: DVec3,
) -> Option<(DVec3, DVec3)> {
    let (p, n) = (splat3(p), splat3(n));
    let (mut acc_b, mut acc_g) = (zero(), zero());
    for (a, b, w) in segments.chunks() {
        let (r1, r2, ra, rc, on_wire) = chunk_offsets(&p, a, b);
        if on_wire {
            return None;
        }
        let inv_a = _mm256_div_pd(splat(1.0), ra);
        let (fb, fg, _) = segment_gradient(&r1, &r2, ra, rc, inv_a, &n);
        let w = load(w);
        acc_b = accumulate(acc_b, plus(&zero(), &fb), w);
        acc_g = accumulate(acc_g, plus(&zero(), &fg), w);
    }
    Some((reduce(&acc_b), reduce(&acc_g)))
}

/// The members' field sum ([`super::member_lanes::members_sum`]).
#[target_feature(enable = "avx2")]
pub(super) fn members_sum(rule: &LaneRule, p: DVec3) -> DVec3 {
    let p = splat3(p);
    let mut acc = zero();
    for (vertices, w) in rule.chunks() {
        let mut r1 = offset(&p, &vertices[0]);
        let mut a = norm(&r1);
        let mut s = zero();
        for v in &vertices[1..] {
            let r2 = offset(&p, v);
            let c = norm(&r2);
            s = plus(&s, &segment_field(&r1, &r2, a, c));
            r1 = r2;
            a = c;
        }
        acc = accumulate(acc, s, load(w));
    }
    reduce(&acc)
}

/// The members' field sum and `∇(n·B)`
/// ([`super::member_lanes::members_sum_and_axis_gradient`]).
#[target_feature(enable = "avx2")]
pub(super) fn members_gradient(rule: &LaneRule, p: DVec3, n: DVec3) -> (DVec3, DVec3) {
    let (p, n) = (splat3(p), splat3(n));
    let (mut acc_b, mut acc_g) = (zero(), zero());
    for (vertices, w) in rule.chunks() {
        let mut r1 = offset(&p, &vertices[0]);
        let mut a = norm(&r1);
        let mut inv_a = _mm256_div_pd(splat(1.0), a);
        let (mut sb, mut sg) = (zero(), zero());
        for v in &vertices[1..] {
            let r2 = offset(&p, v);
            let c = norm(&r2);
            let (b, g, ic) = segment_gradient(&r1, &r2, a, c, inv_a, &n);
            sb = plus(&sb, &b);
            sg = plus(&sg, &g);
            r1 = r2;
            a = c;
            inv_a = ic;
        }
        let w = load(w);
        acc_b = accumulate(acc_b, sb, w);
        acc_g = accumulate(acc_g, sg, w);
    }
    (reduce(&acc_b), reduce(&acc_g))
}
