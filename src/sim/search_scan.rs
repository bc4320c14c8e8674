//! The kernel of [`super::search_lattice::PreparedLattice::scan`]: for a measurement `U`, at every
//! point of a lattice the residual of the best axis, from the point's channel fields `M` and
//! `(MᵀM)⁻¹` precomputed per layout.
//!
//! Written by hand because the scan is a third of `solve` without `--init` and is bound by
//! memory and by the latency of its sums, not by its flops:
//! - the fields are stored as `f32` and `(MᵀM)⁻¹` as its six distinct entries in `f64` (144
//!   bytes a point of 8 channels instead of 264), all arithmetic in `f64`;
//! - the residual comes from the normal equations instead of a second pass over the channels:
//!   with `b = MᵀU`, `y = (MᵀM)⁻¹ b`, `n = y/|y|` and `s = y·b`, `|M n − U|² = |U|² − 2 s/|y| +
//!   s/|y|²`. The inverse is kept in `f64` because the identity needs `MᵀM y = b`: through an
//!   `f32` inverse its rounding would be amplified by the condition of `MᵀM` (large beside a
//!   coil); as it is, only `b` carries the fields' rounding, an error of about 1e-7 of
//!   `Σ |fₖ·n| |uₖ|`, far below the cost of any lattice point the search compares;
//! - `b` is summed in two halves (even and odd channels), which halves the chain of dependent
//!   additions.
//!
//! The data are stored in blocks of [`LANES`] points, component by component, so that the loops
//! run across points: the plain kernel for the compiler to vectorise (SSE2 on any x86-64), and
//! where the CPU has AVX2 (chosen at run time) the same operations in intrinsics, which the
//! vectoriser had compiled into spills and shuffles (2.2–2.4 → 1.1–1.7 ms for 20 scans of the
//! 9261-point grid, `emtsim bench --compare`, 2026-12-17). Measured against the previous
//! kernel (`f64` data, the residual summed channel by channel), both copied into a stand-alone
//! program on synthetic data of 8 channels, one thread, the best of 7 runs on the 2-core
//! development machine while it was shared: 38.7 → 23.6 ns a
//! point for 19,000 points (the first pass's lattices) and 66 → 27 ns for 64,000 (a second
//! pass's). In `solve` without `--init` (preset b, −100 dBW, `perf record`) the scan's samples
//! went from 1.09 to 0.77 times those of `PoseSolver::step`, whose code did not change.

/// Points per block.
pub const LANES: usize = 4;

/// Entries per point of `(MᵀM)⁻¹` as stored: `xx, xy, xz, yy, yz, zz`.
pub const INVERSE_ENTRIES: usize = 6;

/// The fields of one block's lanes, entry `e` (coil `e / 3`, component `e % 3`), as `f64`.
#[inline(always)]
fn field_lanes(block: &[f32], e: usize) -> [f64; LANES] {
    let lanes: &[f32; LANES] = block[e * LANES..(e + 1) * LANES]
        .try_into()
        .expect("a block holds whole lanes");
    std::array::from_fn(|l| f64::from(lanes[l]))
}

/// Entry `e` of one block's `(MᵀM)⁻¹` lanes.
#[inline(always)]
fn inverse_lanes(block: &[f64], e: usize) -> [f64; LANES] {
    block[e * LANES..(e + 1) * LANES]
        .try_into()
        .expect("a block holds whole lanes")
}

/// `(MᵀM)⁻¹ b` from the six stored entries.
#[inline(always)]
pub fn apply_inverse(i: [f64; INVERSE_ENTRIES], b: [f64; 3]) -> [f64; 3] {
    [
        i[0] * b[0] + i[1] * b[1] + i[2] * b[2],
        i[1] * b[0] + i[3] * b[1] + i[4] * b[2],
        i[2] * b[0] + i[4] * b[1] + i[5] * b[2],
    ]
}

/// Scans every block of `fields` (per block, `3 n` entries of [`LANES`] `f32`) and `inverse`
/// (per block, [`INVERSE_ENTRIES`] of [`LANES`] `f64`) for `measured` into `costs` ([`LANES`] a
/// block); a cost is `NaN` where the axis is undetermined.
pub fn scan(fields: &[f32], inverse: &[f64], n: usize, measured: &[f64], costs: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { scan_avx2(fields, inverse, n, measured, costs) };
        return;
    }
    scan_blocks(fields, inverse, n, measured, costs);
}

/// [`scan_blocks`] in AVX2 intrinsics, the same operations in the same order (so the same
/// bits; no fused multiply–add). Left to the vectoriser, the lane-wise loop kept the six sums
/// `b` in halves of registers and spilled them to the stack, with a shuffle for every multiply
/// (about 50 instructions a pair of channels, against 12 here).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn scan_avx2(fields: &[f32], inverse: &[f64], n: usize, measured: &[f64], costs: &mut [f64]) {
    use std::arch::x86_64::{
        __m256d, _CMP_GT_OQ, _CMP_LT_OQ, _mm_loadu_ps, _mm256_add_pd, _mm256_and_pd,
        _mm256_blendv_pd, _mm256_cmp_pd, _mm256_cvtps_pd, _mm256_div_pd, _mm256_loadu_pd,
        _mm256_mul_pd, _mm256_set1_pd, _mm256_setzero_pd, _mm256_sqrt_pd, _mm256_storeu_pd,
        _mm256_sub_pd,
    };
    if n == 0 {
        return;
    }
    let (used, uu) = used_channels(n, measured);
    // Entry `e` of a block's fields, as four `f64` lanes.
    let field = |f: &[f32], e: usize| -> __m256d {
        let lanes: &[f32; LANES] = f[e * LANES..(e + 1) * LANES]
            .try_into()
            .expect("a block holds whole lanes");
        // SAFETY: `lanes` is four readable `f32` (unaligned loads are allowed).
        _mm256_cvtps_pd(unsafe { _mm_loadu_ps(lanes.as_ptr()) })
    };
    let inverse_entry = |inv: &[f64], e: usize| -> __m256d {
        let lanes: &[f64; LANES] = inv[e * LANES..(e + 1) * LANES]
            .try_into()
            .expect("a block holds whole lanes");
        // SAFETY: `lanes` is four readable `f64`.
        unsafe { _mm256_loadu_pd(lanes.as_ptr()) }
    };
    let (add, mul) = (_mm256_add_pd, _mm256_mul_pd);
    let uu4 = _mm256_set1_pd(uu);
    let (one, two) = (_mm256_set1_pd(1.0), _mm256_set1_pd(2.0));
    let (zero, inf, nan) = (
        _mm256_setzero_pd(),
        _mm256_set1_pd(f64::INFINITY),
        _mm256_set1_pd(f64::NAN),
    );
    for ((f, inv), out) in blocks(fields, inverse, n, costs) {
        let mut b = [zero; 6];
        let mut k = 0;
        while k + 1 < used {
            for h in 0..2 {
                let m = _mm256_set1_pd(measured[k + h]);
                for c in 0..3 {
                    b[3 * h + c] = add(b[3 * h + c], mul(field(f, 3 * (k + h) + c), m));
                }
            }
            k += 2;
        }
        if k < used {
            let m = _mm256_set1_pd(measured[k]);
            for c in 0..3 {
                b[c] = add(b[c], mul(field(f, 3 * k + c), m));
            }
        }
        let i: [__m256d; INVERSE_ENTRIES] = std::array::from_fn(|e| inverse_entry(inv, e));
        let (bx, by, bz) = (add(b[0], b[3]), add(b[1], b[4]), add(b[2], b[5]));
        let yx = add(add(mul(i[0], bx), mul(i[1], by)), mul(i[2], bz));
        let yy = add(add(mul(i[1], bx), mul(i[3], by)), mul(i[4], bz));
        let yz = add(add(mul(i[2], bx), mul(i[4], by)), mul(i[5], bz));
        let s = add(add(mul(yx, bx), mul(yy, by)), mul(yz, bz));
        let norm2 = add(add(mul(yx, yx), mul(yy, yy)), mul(yz, yz));
        let rcp = _mm256_div_pd(one, _mm256_sqrt_pd(norm2));
        let q = mul(s, rcp);
        // `rcp.is_finite() && rcp > 0.0`: rcp ≥ 0 or NaN, so below ∞ and above 0 (ordered).
        let valid = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(rcp, zero),
            _mm256_cmp_pd::<_CMP_LT_OQ>(rcp, inf),
        );
        let cost = add(_mm256_sub_pd(uu4, mul(two, q)), mul(q, rcp));
        let lanes: &mut [f64; LANES] = out.try_into().expect("a block holds whole lanes");
        // SAFETY: `lanes` is four writable `f64`.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), _mm256_blendv_pd(nan, cost, valid)) };
    }
}

/// The channels of `measured` that the scan uses (those beyond it count as zero, as `take(n)`
/// in the seed) and `|U|²` over them.
#[inline(always)]
fn used_channels(n: usize, measured: &[f64]) -> (usize, f64) {
    let used = n.min(measured.len());
    (used, measured[..used].iter().map(|m| m * m).sum())
}

/// Per block of [`LANES`] points of `n` channels: its fields, its `(MᵀM)⁻¹` entries and its
/// costs.
#[inline(always)]
fn blocks<'a>(
    fields: &'a [f32],
    inverse: &'a [f64],
    n: usize,
    costs: &'a mut [f64],
) -> impl Iterator<Item = ((&'a [f32], &'a [f64]), &'a mut [f64])> {
    fields
        .chunks_exact(3 * n * LANES)
        .zip(inverse.chunks_exact(INVERSE_ENTRIES * LANES))
        .zip(costs.chunks_exact_mut(LANES))
}

/// The scan over all blocks; written lane-wise so that it vectorises on any x86-64 (LLVM's
/// vectoriser is easily put off by the loops' shape; `scan_avx2` does not rely on it). The
/// costs go to a slice by whole blocks: handed to a closure that scattered them into the local
/// minima's padded array, the lanes were computed one by one.
#[inline(always)]
fn scan_blocks(fields: &[f32], inverse: &[f64], n: usize, measured: &[f64], costs: &mut [f64]) {
    if n == 0 {
        return;
    }
    let (used, uu) = used_channels(n, measured);
    for ((f, inv), out) in blocks(fields, inverse, n, costs) {
        // b = MᵀU, the even channels in b[0..3], the odd in b[3..6], by plain index loops
        // (written with iterators over pairs of channels, the lanes were computed one by one).
        let mut b = [[0.0f64; LANES]; 6];
        let mut k = 0;
        while k + 1 < used {
            for h in 0..2 {
                let m = measured[k + h];
                let e = 3 * (k + h);
                let (fx, fy, fz) = (
                    field_lanes(f, e),
                    field_lanes(f, e + 1),
                    field_lanes(f, e + 2),
                );
                for l in 0..LANES {
                    b[3 * h][l] += fx[l] * m;
                    b[3 * h + 1][l] += fy[l] * m;
                    b[3 * h + 2][l] += fz[l] * m;
                }
            }
            k += 2;
        }
        if k < used {
            let m = measured[k];
            let (fx, fy, fz) = (
                field_lanes(f, 3 * k),
                field_lanes(f, 3 * k + 1),
                field_lanes(f, 3 * k + 2),
            );
            for l in 0..LANES {
                b[0][l] += fx[l] * m;
                b[1][l] += fy[l] * m;
                b[2][l] += fz[l] * m;
            }
        }
        let i: [[f64; LANES]; INVERSE_ENTRIES] = std::array::from_fn(|e| inverse_lanes(inv, e));
        // One loop from the sums to the stored cost: split into loops over arrays of lanes
        // (the cost, then whether the axis is determined), LLVM vectorised two lanes of four.
        for l in 0..LANES {
            let (bx, by, bz) = (b[0][l] + b[3][l], b[1][l] + b[4][l], b[2][l] + b[5][l]);
            let yx = i[0][l] * bx + i[1][l] * by + i[2][l] * bz;
            let yy = i[1][l] * bx + i[3][l] * by + i[4][l] * bz;
            let yz = i[2][l] * bx + i[4][l] * by + i[5][l] * bz;
            let s = yx * bx + yy * by + yz * bz;
            let rcp = 1.0 / (yx * yx + yy * yy + yz * yz).sqrt();
            let q = s * rcp;
            let valid = rcp.is_finite() && rcp > 0.0;
            out[l] = if valid {
                (uu - 2.0 * q) + q * rcp
            } else {
                f64::NAN
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DMat3, DVec3};
    use rand::{Rng, SeedableRng};

    /// The kernel's costs are the definition's, `Σ (fₖ·n − uₖ)²` summed channel by channel in
    /// `f64` at the normalised least-squares axis `n`, to rounding (1e-12 of `|U|²`), on random
    /// points of 5 to 9 channels (odd counts included), with fields that `f32` holds exactly so
    /// that only the arithmetic differs; the run-time AVX2 path and the plain one agree bit for
    /// bit; a measurement orthogonal to every field has no axis (NaN).
    #[test]
    fn scan_costs_equal_the_residual_at_the_best_axis() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for case in 0..200 {
            let n = rng.random_range(5..10);
            let points = rng.random_range(1..4 * LANES);
            let blocks = points.div_ceil(LANES);
            let mut fields = vec![0.0f32; blocks * 3 * n * LANES];
            let mut inverse = vec![0.0; blocks * INVERSE_ENTRIES * LANES];
            let mut truth = Vec::new();
            let measured: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            for s in 0..points {
                let (block, l) = (s / LANES, s % LANES);
                let f: Vec<DVec3> = (0..n)
                    .map(|_| {
                        DVec3::from_array(std::array::from_fn(|_| {
                            f64::from(rng.random_range(-1.0f32..1.0))
                        }))
                    })
                    .collect();
                let mtm = f.iter().fold(DMat3::ZERO, |a, f| {
                    a + DMat3::from_cols(*f * f.x, *f * f.y, *f * f.z)
                });
                let inv = mtm.inverse();
                for (k, fk) in f.iter().enumerate() {
                    for c in 0..3 {
                        fields[block * 3 * n * LANES + (3 * k + c) * LANES + l] = fk[c] as f32;
                    }
                }
                let upper = [inv.x_axis.x, inv.y_axis.x, inv.z_axis.x];
                let upper = upper
                    .into_iter()
                    .chain([inv.y_axis.y, inv.z_axis.y, inv.z_axis.z]);
                for (e, v) in upper.enumerate() {
                    inverse[block * INVERSE_ENTRIES * LANES + e * LANES + l] = v;
                }
                let mtu = f
                    .iter()
                    .zip(&measured)
                    .fold(DVec3::ZERO, |a, (f, m)| a + *f * *m);
                let axis = (inv * mtu).normalize();
                let cost: f64 = f
                    .iter()
                    .zip(&measured)
                    .map(|(f, m)| (f.dot(axis) - m).powi(2))
                    .sum();
                truth.push(cost);
            }
            let uu: f64 = measured[..n].iter().map(|m| m * m).sum();
            let mut got = vec![f64::NAN; blocks * LANES];
            scan(&fields, &inverse, n, &measured, &mut got);
            let mut plain = vec![f64::NAN; blocks * LANES];
            scan_blocks(&fields, &inverse, n, &measured, &mut plain);
            for (s, want) in truth.iter().enumerate() {
                assert!(
                    (got[s] - want).abs() <= 1e-12 * uu,
                    "case {case}, point {s} of {n} channels: {} against {want}",
                    got[s]
                );
                assert_eq!(
                    got[s].to_bits(),
                    plain[s].to_bits(),
                    "case {case}, point {s}"
                );
            }
        }
        // Fields all along x and a measurement along y: MᵀU = 0, no axis.
        let fields = vec![1.0f32; 3 * 5 * LANES];
        let inverse = vec![1.0; INVERSE_ENTRIES * LANES];
        let measured = [1.0, -1.0, 1.0, -1.0, 0.0];
        let mut got = [0.0; LANES];
        scan(&fields, &inverse, 5, &measured, &mut got);
        assert!(got.iter().all(|c| c.is_nan()), "{got:?}");
    }
}
