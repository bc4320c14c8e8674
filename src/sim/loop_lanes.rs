//! Four coaxial turns of a winding at once: [`LoopFilament::axial_parts`] in AVX2 lanes, one lane
//! per quadrature node (or turn) of a [`super::solenoid::Solenoid`] layer.
//!
//! A solenoid's field sums the two axial functions `(B_z, B_ρ/ρ)` of 4–16 quadrature nodes per
//! layer, each a run of Bulirsch's `cel` iteration with a square root and a division per step, and
//! in the scalar loop every node waits on the one before. Here four nodes share the vector
//! instructions. The operations are those of `loop_field::unit_loop` in its order, without fused
//! multiply–add, and a lane whose iteration has converged keeps its state while the others go on
//! (the scalar loop's `break`), so every lane equals the scalar result to the bit
//! (`loop_lanes_equal_the_scalar_turns_to_the_bit`). Read `unit_loop` for the formulas.
//!
//! The lanes run on x86-64 CPUs with AVX2 (`is_x86_feature_detected!`); elsewhere, the scalar
//! function runs lane by lane.

use super::loop_field::LoopFilament;

/// Lanes of one call.
pub(super) const LANES: usize = 4;

/// Four turns and a point in the frame of each, one per lane: the turns' radii (m) and currents
/// (A), and the point's distance from each turn's axis and height above its plane (m). The
/// turns of a winding share radius, current and distance ([`Self::coaxial`]); the coils of a
/// layout under the `loop` model have one each ([`super::loop_channel_lanes`]).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct TurnLanes {
    pub(super) radius_m: [f64; LANES],
    pub(super) current_a: [f64; LANES],
    pub(super) rho_m: [f64; LANES],
    pub(super) z_m: [f64; LANES],
}

impl TurnLanes {
    /// Four coaxial turns of `filament` at distance `rho` (m) from their axis and the heights
    /// `z` (m).
    pub(super) fn coaxial(filament: &LoopFilament, rho: f64, z: [f64; LANES]) -> Self {
        Self {
            radius_m: [filament.radius_m; LANES],
            current_a: [filament.current_a; LANES],
            rho_m: [rho; LANES],
            z_m: z,
        }
    }

    /// Lane `l`'s turn.
    fn filament(&self, l: usize) -> LoopFilament {
        LoopFilament {
            radius_m: self.radius_m[l],
            current_a: self.current_a[l],
        }
    }
}

/// `[B_z; 4]` and `[B_ρ/ρ; 4]` (T, T/m) of the first `real` lanes of `t` (the others are ignored
/// and their outputs unspecified), each lane [`LoopFilament::axial_parts`] to the bit. `None`
/// when a real lane is within 1 µm of its wire.
pub(super) fn axial_parts4(t: &TurnLanes, real: usize) -> Option<([f64; LANES], [f64; LANES])> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was found on this CPU.
        return unsafe { avx2_kernel::axial_parts4(t, real) };
    }
    let (mut bz, mut h) = ([0.0; LANES], [0.0; LANES]);
    for l in 0..real {
        [bz[l], h[l]] = t.filament(l).axial_parts(t.rho_m[l], t.z_m[l])?;
    }
    Some((bz, h))
}

/// `[B_z, B_ρ/ρ, ∂B_z/∂ρ, ∂B_z/∂z]` (T, T/m, T/m, T/m; four lanes each) of `t`, as
/// [`axial_parts4`] does for [`LoopFilament::axial_parts_and_derivatives`] (the derivatives
/// through the iteration of `loop_field::unit_loop_gradient`).
pub(super) fn axial_derivatives4(t: &TurnLanes, real: usize) -> Option<[[f64; LANES]; 4]> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was found on this CPU.
        return unsafe { avx2_kernel::axial_derivatives4(t, real) };
    }
    let mut out = [[0.0; LANES]; 4];
    for l in 0..real {
        let d = t
            .filament(l)
            .axial_parts_and_derivatives(t.rho_m[l], t.z_m[l])?;
        for (o, v) in out.iter_mut().zip(d) {
            o[l] = v;
        }
    }
    Some(out)
}

#[cfg(target_arch = "x86_64")]
mod avx2_kernel {
    use super::super::constants::MU0;
    use super::super::loop_field::{CEL_TOLERANCE, MIN_WIRE_DISTANCE_M};
    use super::super::member_lanes_avx2::{add, mul, splat, store, sub};
    use super::{LANES, TurnLanes};
    use std::arch::x86_64::{
        __m256d, _CMP_GT_OQ, _CMP_LE_OQ, _CMP_NGE_UQ, _CMP_NLT_UQ, _mm256_andnot_pd,
        _mm256_blendv_pd, _mm256_cmp_pd, _mm256_div_pd, _mm256_loadu_pd, _mm256_movemask_pd,
        _mm256_or_pd, _mm256_sqrt_pd, _mm256_xor_pd,
    };
    use std::f64::consts::{FRAC_PI_2, PI};

    #[inline]
    #[target_feature(enable = "avx2")]
    fn div(a: __m256d, b: __m256d) -> __m256d {
        _mm256_div_pd(a, b)
    }

    /// The four lanes of `v`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn load(v: &[f64; LANES]) -> __m256d {
        // SAFETY: `v` holds four f64; the load is unaligned.
        unsafe { _mm256_loadu_pd(v.as_ptr()) }
    }

    /// `|x|`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn abs(x: __m256d) -> __m256d {
        _mm256_andnot_pd(splat(-0.0), x)
    }

    /// `new` in the lanes of `mask`, `old` elsewhere.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn select(mask: __m256d, new: __m256d, old: __m256d) -> __m256d {
        _mm256_blendv_pd(old, new, mask)
    }

    /// What both kernels compute first of a unit turn at `(ρ, z)` (units of the radius):
    /// `1 ∓ ρ`, `z²`, `α²`, `β²`, `α`, `β`, `k_c = α/β` and `1 + k_c`.
    struct Turn {
        omr: __m256d,
        opr: __m256d,
        z2: __m256d,
        alpha2: __m256d,
        beta2: __m256d,
        alpha: __m256d,
        beta: __m256d,
        kc: __m256d,
        opk: __m256d,
    }

    /// [`Turn`] at `(ρ, z)`, or `None` when a real lane (below `real`) fails the scalar test:
    /// `α² < min_dist²` (`min_dist2`, per lane) or NaN ("not ≥", unordered true), or `β²` not
    /// finite.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn turn(rho: __m256d, z: __m256d, min_dist2: __m256d, real: usize) -> Option<Turn> {
        let one = splat(1.0);
        let omr = sub(one, rho);
        let opr = add(one, rho);
        let z2 = mul(z, z);
        let alpha2 = add(mul(omr, omr), z2);
        let beta2 = add(mul(opr, opr), z2);
        let near = _mm256_cmp_pd::<_CMP_NGE_UQ>(alpha2, min_dist2);
        let not_finite = _mm256_cmp_pd::<_CMP_NLT_UQ>(abs(beta2), splat(f64::INFINITY));
        let bad = _mm256_movemask_pd(_mm256_or_pd(near, not_finite)) as u32;
        if bad & ((1u32 << real) - 1) != 0 {
            return None;
        }
        let alpha = _mm256_sqrt_pd(alpha2);
        let beta = _mm256_sqrt_pd(beta2);
        let kc = div(alpha, beta);
        Some(Turn {
            omr,
            opr,
            z2,
            alpha2,
            beta2,
            alpha,
            beta,
            kc,
            opk: add(one, kc),
        })
    }

    /// `−x`, exactly (the sign bit flipped, as the scalar unary minus).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn neg(x: __m256d) -> __m256d {
        _mm256_xor_pd(x, splat(-0.0))
    }

    /// [`super::axial_derivatives4`]: `LoopFilament::axial_parts_and_derivatives` and
    /// `unit_loop_gradient` lane by lane.
    #[target_feature(enable = "avx2")]
    pub(super) fn axial_derivatives4(lanes: &TurnLanes, real: usize) -> Option<[[f64; LANES]; 4]> {
        let c = splat;
        let one = c(1.0);
        let a = load(&lanes.radius_m);
        let inv_a = div(one, a);
        let z = mul(load(&lanes.z_m), inv_a);
        let rho = mul(load(&lanes.rho_m), inv_a);
        let min_dist = mul(c(MIN_WIRE_DISTANCE_M), inv_a);
        let t = turn(rho, z, mul(min_dist, min_dist), real)?;
        let (omr, opr, z2, alpha2, beta2) = (t.omr, t.opr, t.z2, t.alpha2, t.beta2);
        let (alpha, beta, kc, opk) = (t.alpha, t.beta, t.kc, t.opk);
        let ia2 = div(one, alpha2);
        let ib2 = div(one, beta2);
        let iopk = div(one, opk);
        let w = add(sub(one, mul(rho, rho)), z2);
        let iab3 = div(one, mul(mul(alpha, beta2), beta));
        let kc_r = mul(mul(c(-2.0), w), iab3);
        let kc_z = mul(mul(mul(c(4.0), rho), z), iab3);
        let az1 = mul(mul(c(2.0), w), ib2);
        let az1_r = mul(neg(add(mul(c(4.0), rho), mul(mul(c(2.0), opr), az1))), ib2);
        let az1_z = mul(mul(mul(mul(mul(c(8.0), rho), z), opr), ib2), ib2);
        let u = mul(mul(mul(mul(c(2.0), rho), opr), ib2), iopk);
        let u_r = sub(
            mul(mul(mul(c(2.0), add(one, mul(c(2.0), rho))), ib2), iopk),
            mul(u, add(mul(mul(c(2.0), opr), ib2), mul(kc_r, iopk))),
        );
        let u_z = mul(neg(u), add(mul(mul(c(2.0), z), ib2), mul(kc_z, iopk)));
        let omu = sub(one, u);
        let bz1 = mul(mul(c(4.0), kc), omu);
        let bz1_r = mul(c(4.0), sub(mul(kc_r, omu), mul(kc, u_r)));
        let bz1_z = mul(c(4.0), sub(mul(kc_z, omu), mul(kc, u_z)));
        let zero = c(0.0);
        let (mut az, mut bz, mut az_k, mut bz_k) = (az1, bz1, zero, zero);
        let (mut ar, mut br) = (az1_r, bz1_r);
        let (mut a_z, mut b_z) = (az1_z, bz1_z);
        let (mut ax, mut bx) = (one, mul(mul(c(2.0), kc), iopk));
        let (mut p, mut em, mut e) = (opk, opk, kc);
        let (mut p_k, mut em_k, mut e_k) = (one, one, one);
        let tol = c(CEL_TOLERANCE);
        let mut active = _mm256_cmp_pd::<_CMP_GT_OQ>(abs(sub(one, kc)), tol);
        for _ in 0..40 {
            if _mm256_movemask_pd(active) == 0 {
                break;
            }
            let sq = _mm256_sqrt_pd(e);
            let qc = mul(c(2.0), sq);
            let qc_k = div(e_k, sq);
            let e_k1 = add(mul(qc_k, em), mul(qc, em_k));
            let e1 = mul(qc, em);
            let ip = div(one, p);
            let ip_k = mul(mul(neg(p_k), ip), ip);
            let az1 = add(az, mul(bz, ip));
            let az_k1 = add(az_k, add(mul(bz_k, ip), mul(bz, ip_k)));
            let ar1 = add(ar, mul(br, ip));
            let a_z1 = add(a_z, mul(b_z, ip));
            let ax1 = add(ax, mul(bx, ip));
            let g = mul(e1, ip);
            let g_k = add(mul(e_k1, ip), mul(e1, ip_k));
            let bz1 = mul(c(2.0), add(bz, mul(az, g)));
            let bz_k1 = mul(c(2.0), add(add(bz_k, mul(az_k, g)), mul(az, g_k)));
            let br1 = mul(c(2.0), add(br, mul(ar, g)));
            let b_z1 = mul(c(2.0), add(b_z, mul(a_z, g)));
            let bx1 = mul(c(2.0), add(bx, mul(ax, g)));
            let p1 = add(p, g);
            let p_k1 = add(p_k, g_k);
            let em1 = add(em, qc);
            let em_k1 = add(em_k, qc_k);
            let done = _mm256_cmp_pd::<_CMP_LE_OQ>(abs(sub(em, qc)), mul(em, tol));
            let keep = |new: __m256d, old: __m256d| select(active, new, old);
            (e, e_k) = (keep(e1, e), keep(e_k1, e_k));
            (az, az_k, ar, a_z, ax) = (
                keep(az1, az),
                keep(az_k1, az_k),
                keep(ar1, ar),
                keep(a_z1, a_z),
                keep(ax1, ax),
            );
            (bz, bz_k, br, b_z, bx) = (
                keep(bz1, bz),
                keep(bz_k1, bz_k),
                keep(br1, br),
                keep(b_z1, b_z),
                keep(bx1, bx),
            );
            (p, p_k, em, em_k) = (
                keep(p1, p),
                keep(p_k1, p_k),
                keep(em1, em),
                keep(em_k1, em_k),
            );
            active = _mm256_andnot_pd(done, active);
        }
        let sum = add(em, p);
        let id = div(one, mul(em, sum));
        let dl_k = mul(neg(add(mul(em_k, sum), mul(em, add(em_k, p_k)))), id);
        let half_pi = c(FRAC_PI_2);
        let nz = add(bz, mul(az, em));
        let cz = mul(mul(half_pi, nz), id);
        let cz_k = mul(
            mul(half_pi, id),
            add(add(add(bz_k, mul(az_k, em)), mul(az, em_k)), mul(nz, dl_k)),
        );
        let cz_r = add(mul(mul(half_pi, add(br, mul(ar, em))), id), mul(cz_k, kc_r));
        let cz_z = add(
            mul(mul(half_pi, add(b_z, mul(a_z, em))), id),
            mul(cz_k, kc_z),
        );
        let x = mul(mul(half_pi, add(bx, mul(ax, em))), id);
        let inv = div(ia2, beta);
        let bz_r = mul(
            inv,
            sub(
                cz_r,
                mul(cz, sub(mul(opr, ib2), mul(mul(c(2.0), omr), ia2))),
            ),
        );
        let bz_z = mul(inv, sub(cz_z, mul(mul(cz, z), add(ib2, mul(c(2.0), ia2)))));
        let h = mul(mul(mul(mul(c(4.0), z), x), inv), ib2);
        let scale = div(mul(c(MU0), load(&lanes.current_a)), mul(c(PI), a));
        let s = mul(scale, inv_a);
        Some([
            store(mul(scale, mul(cz, inv))),
            store(mul(s, h)),
            store(mul(s, bz_r)),
            store(mul(s, bz_z)),
        ])
    }

    /// [`super::axial_parts4`]: `LoopFilament::axial_parts` and `unit_loop` lane by lane.
    #[target_feature(enable = "avx2")]
    pub(super) fn axial_parts4(
        lanes: &TurnLanes,
        real: usize,
    ) -> Option<([f64; LANES], [f64; LANES])> {
        let a = load(&lanes.radius_m);
        let z = div(load(&lanes.z_m), a);
        let rho = div(load(&lanes.rho_m), a);
        let min_dist = div(splat(MIN_WIRE_DISTANCE_M), a);
        let (one, two) = (splat(1.0), splat(2.0));
        let t = turn(rho, z, mul(min_dist, min_dist), real)?;
        let (opr, z2, alpha2, beta2, beta, kc, opk) =
            (t.opr, t.z2, t.alpha2, t.beta2, t.beta, t.kc, t.opk);
        let mut az = div(mul(two, add(sub(one, mul(rho, rho)), z2)), beta2);
        let mut bz = mul(
            mul(splat(4.0), kc),
            sub(one, div(mul(mul(two, rho), opr), mul(beta2, opk))),
        );
        let mut ax = one;
        let mut bx = div(mul(two, kc), opk);
        let mut p = opk;
        let mut em = opk;
        let mut e = kc;
        let tol = splat(CEL_TOLERANCE);
        let mut active = _mm256_cmp_pd::<_CMP_GT_OQ>(abs(sub(one, kc)), tol);
        for _ in 0..40 {
            if _mm256_movemask_pd(active) == 0 {
                break;
            }
            let qc = mul(two, _mm256_sqrt_pd(e));
            let e_new = mul(qc, em);
            let ip = div(one, p);
            let az_new = add(az, mul(bz, ip));
            let ax_new = add(ax, mul(bx, ip));
            let g = mul(e_new, ip);
            let bz_new = mul(two, add(bz, mul(az, g)));
            let bx_new = mul(two, add(bx, mul(ax, g)));
            let p_new = add(p, g);
            let em_new = add(em, qc);
            let done = _mm256_cmp_pd::<_CMP_LE_OQ>(abs(sub(em, qc)), mul(em, tol));
            e = select(active, e_new, e);
            az = select(active, az_new, az);
            ax = select(active, ax_new, ax);
            bz = select(active, bz_new, bz);
            bx = select(active, bx_new, bx);
            p = select(active, p_new, p);
            em = select(active, em_new, em);
            active = _mm256_andnot_pd(done, active);
        }
        let denom = mul(em, add(em, p));
        let half_pi = splat(FRAC_PI_2);
        let cz = div(mul(half_pi, add(bz, mul(az, em))), denom);
        let x = div(mul(half_pi, add(bx, mul(ax, em))), denom);
        let inv = div(one, mul(beta, alpha2));
        let bz_unit = mul(cz, inv);
        let h_unit = div(mul(mul(mul(splat(4.0), z), x), inv), beta2);
        let scale_v = div(mul(splat(MU0), load(&lanes.current_a)), mul(splat(PI), a));
        let out_bz = mul(scale_v, bz_unit);
        let out_h = div(mul(scale_v, h_unit), a);
        Some((store(out_bz), store(out_h)))
    }
}

#[cfg(test)]
mod tests {
    use super::super::loop_field::LoopFilament;
    use super::{LANES, TurnLanes, axial_derivatives4, axial_parts4};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random points around a 15 mm turn — near the axis, in its plane, next to the wire and far
    /// away — four heights at a time with 1 to 4 real lanes: the lanes equal
    /// `LoopFilament::axial_parts` and `axial_parts_and_derivatives` to the bit, and a lane
    /// 0.36 µm from the wire makes the call `None`, as the scalar functions are.
    #[test]
    fn loop_lanes_equal_the_scalar_turns_to_the_bit() {
        let f = LoopFilament {
            radius_m: 0.015,
            current_a: 207.0 * 0.1,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut mixed_calls = 0;
        for case in 0..4000 {
            let rho = match case % 4 {
                0 => rng.random_range(0.0..1e-8),
                1 => f.radius_m * rng.random_range(0.9..1.1),
                2 => rng.random_range(0.0..0.5),
                _ => rng.random_range(0.0..200.0),
            };
            let z: [f64; LANES] = std::array::from_fn(|l| match (case / 4 + l) % 4 {
                0 => 0.0,
                1 => rng.random_range(-1e-4..1e-4),
                2 => rng.random_range(-0.5..0.5),
                _ => rng.random_range(-150.0..150.0),
            });
            let real = 1 + case % LANES;
            let got = axial_parts4(&TurnLanes::coaxial(&f, rho, z), real);
            let want: Option<Vec<[f64; 2]>> = (0..real).map(|l| f.axial_parts(rho, z[l])).collect();
            match (got, want) {
                (Some((bz, h)), Some(want)) => {
                    for l in 0..real {
                        assert_eq!(
                            [bz[l].to_bits(), h[l].to_bits()],
                            want[l].map(f64::to_bits),
                            "rho {rho}, z {}",
                            z[l]
                        );
                    }
                    mixed_calls += usize::from(z[..real].iter().any(|&v| v != z[0]));
                }
                (None, None) => {}
                (got, want) => panic!("rho {rho}, z {z:?}: {got:?} against {want:?}"),
            }
            let got = axial_derivatives4(&TurnLanes::coaxial(&f, rho, z), real);
            let want: Option<Vec<[f64; 4]>> = (0..real)
                .map(|l| f.axial_parts_and_derivatives(rho, z[l]))
                .collect();
            match (got, want) {
                (Some(got), Some(want)) => {
                    for l in 0..real {
                        let lane = got.map(|g| g[l].to_bits());
                        assert_eq!(lane, want[l].map(f64::to_bits), "rho {rho}, z {}", z[l]);
                    }
                }
                (None, None) => {}
                (got, want) => panic!("rho {rho}, z {z:?}: {got:?} against {want:?}"),
            }
        }
        assert!(mixed_calls > 1000, "too few calls with distinct lanes");
        let z = [0.01, 2e-7, 0.02, 0.03];
        assert!(axial_parts4(&TurnLanes::coaxial(&f, f.radius_m + 3e-7, z), 4).is_none());
        assert!(axial_derivatives4(&TurnLanes::coaxial(&f, f.radius_m + 3e-7, z), 4).is_none());
        assert!(f.axial_parts(f.radius_m + 3e-7, 2e-7).is_none());
    }
}
