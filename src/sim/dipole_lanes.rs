//! The dipole channels of a [`super::ForwardModel`] four at a time: eq. 3's voltages and their
//! derivatives in AVX2 lanes, one lane per transmitter coil.
//!
//! A solve evaluates the eight channels of a layout about ten times (3.3 derivative and 6.6
//! voltage evaluations from a near start), and the scalar loop spends most of that time waiting
//! on each channel's division and square root in turn. Here the coils' centres and scaled moments
//! are stored by component in chunks of four ([`DipoleLanes::new`]), and each chunk is one
//! vector of differences, one division and one square root. The operations are those of the
//! scalar loop in `forward_model.rs`, in the same order and without fused multiply–add, so both
//! give the same bits (`dipole_lanes_equal_the_scalar_channels_to_the_bit`); read that loop for
//! the formulas. Padding lanes (past the last coil) have a zero moment and are ignored.
//!
//! The lanes are used only on x86-64 CPUs with AVX2 (`is_x86_feature_detected!`, checked once
//! when the model is built) and only when every channel is a dipole; otherwise the scalar loop
//! runs. A point within [`MIN_DISTANCE_M`] of a coil centre, or a non-finite distance, makes the
//! lanes give up (`false`), and the scalar loop then reports which coil.

use super::dipole::MIN_DISTANCE_M;
use super::forward_model::ChannelDerivatives;
use super::member_lanes::{LANES, V4};
use glam::DVec3;

/// The dipole channels by component, in chunks of [`LANES`] coils.
#[derive(Clone, Debug)]
pub(super) struct DipoleLanes {
    /// Coil centres, m.
    centres: Vec<V4>,
    /// Scaled moments `k_i`, V·m³ (zero in padding lanes).
    moments: Vec<V4>,
    /// Number of coils (the lanes past it are padding).
    n: usize,
}

impl DipoleLanes {
    /// The lanes of the channels `(centre, k)`, or `None` when this CPU has no AVX2 (the scalar
    /// loop is then as fast as plain lanes would be).
    pub(super) fn new(channels: impl ExactSizeIterator<Item = (DVec3, DVec3)>) -> Option<Self> {
        if !avx2() {
            return None;
        }
        let n = channels.len();
        let chunks = n.div_ceil(LANES);
        let zero = V4 {
            x: [0.0; LANES],
            y: [0.0; LANES],
            z: [0.0; LANES],
        };
        let mut centres = vec![zero; chunks];
        let mut moments = vec![zero; chunks];
        for (i, (c, k)) in channels.enumerate() {
            let (j, l) = (i / LANES, i % LANES);
            (centres[j].x[l], centres[j].y[l], centres[j].z[l]) = (c.x, c.y, c.z);
            (moments[j].x[l], moments[j].y[l], moments[j].z[l]) = (k.x, k.y, k.z);
        }
        Some(Self {
            centres,
            moments,
            n,
        })
    }

    /// The voltages (V) of every channel into `out` (one per coil); `false`, with `out`
    /// partly written, when a coil centre is within [`MIN_DISTANCE_M`] of `position` or a
    /// distance is not finite.
    pub(super) fn voltages(&self, position: DVec3, axis: DVec3, out: &mut [f64]) -> bool {
        debug_assert_eq!(out.len(), self.n);
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `new` built the lanes only after finding AVX2.
        unsafe {
            avx2_kernels::voltages(self, position, axis, out)
        }
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("dipole lanes exist only on x86-64")
    }

    /// The derivatives of every channel into `out`, as [`Self::voltages`].
    pub(super) fn derivatives(
        &self,
        position: DVec3,
        axis: DVec3,
        out: &mut [ChannelDerivatives],
    ) -> bool {
        debug_assert_eq!(out.len(), self.n);
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `new` built the lanes only after finding AVX2.
        unsafe {
            avx2_kernels::derivatives(self, position, axis, out)
        }
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("dipole lanes exist only on x86-64")
    }
}

/// Whether this CPU runs the AVX2 kernels.
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2_kernels {
    use super::super::member_lanes::LANES;
    use super::super::member_lanes_avx2::{V, add, dot, load3, mul, splat, splat3, store, sub};
    use super::{ChannelDerivatives, DipoleLanes, MIN_DISTANCE_M};
    use glam::DVec3;
    use std::arch::x86_64::{
        __m256d, _CMP_LT_OQ, _CMP_NLT_UQ, _mm256_and_pd, _mm256_cmp_pd, _mm256_div_pd,
        _mm256_movemask_pd, _mm256_or_pd, _mm256_sqrt_pd,
    };

    /// What both kernels need of chunk `j`: `d = p − c`, the moments, `r⁻²`, `r⁻³`, and the
    /// number of real lanes (coils, not padding).
    struct Chunk {
        d: V,
        k: V,
        inv_r2: __m256d,
        inv_r3: __m256d,
        real: usize,
    }

    /// Chunk `j` at `p`, or `None` when a real lane is on a coil: `r² < r_min²` or `r²` not
    /// finite (the scalar loop's test, `!(r² < ∞)` for the latter, NaN included).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn chunk(lanes: &DipoleLanes, j: usize, p: &V) -> Option<Chunk> {
        let real = (lanes.n - j * LANES).min(LANES);
        let c = load3(&lanes.centres[j]);
        let d = V {
            x: sub(p.x, c.x),
            y: sub(p.y, c.y),
            z: sub(p.z, c.z),
        };
        let r2 = dot(&d, &d);
        let near = _mm256_cmp_pd::<_CMP_LT_OQ>(r2, splat(MIN_DISTANCE_M * MIN_DISTANCE_M));
        let abs = _mm256_and_pd(r2, splat(f64::from_bits(!(1u64 << 63))));
        let not_finite = _mm256_cmp_pd::<_CMP_NLT_UQ>(abs, splat(f64::INFINITY));
        let bad = _mm256_movemask_pd(_mm256_or_pd(near, not_finite)) as u32;
        if bad & ((1u32 << real) - 1) != 0 {
            return None;
        }
        let inv_r2 = _mm256_div_pd(splat(1.0), r2);
        Some(Chunk {
            d,
            k: load3(&lanes.moments[j]),
            inv_r2,
            inv_r3: mul(inv_r2, _mm256_sqrt_pd(inv_r2)),
            real,
        })
    }

    /// [`DipoleLanes::voltages`]: `U = r⁻³ (3 (n·d)(k·d) r⁻² − n·k)`.
    #[target_feature(enable = "avx2")]
    pub(super) fn voltages(
        lanes: &DipoleLanes,
        position: DVec3,
        axis: DVec3,
        out: &mut [f64],
    ) -> bool {
        let p = splat3(position);
        let a = splat3(axis);
        for j in 0..lanes.centres.len() {
            let Some(c) = chunk(lanes, j, &p) else {
                return false;
            };
            let (d, k, inv_r2, inv_r3, real) = (c.d, c.k, c.inv_r2, c.inv_r3, c.real);
            let u = mul(
                inv_r3,
                sub(
                    mul(mul(mul(splat(3.0), dot(&a, &d)), dot(&k, &d)), inv_r2),
                    dot(&a, &k),
                ),
            );
            let u = store(u);
            // A full chunk as one fixed-size copy: the slice of `real` values was a `memmove`
            // call, 1.6 % of a solve (preset b at −100 dBW, `perf record`).
            match out.get_mut(j * LANES..(j + 1) * LANES) {
                Some(full) if real == LANES => full.copy_from_slice(&u),
                _ => out[j * LANES..j * LANES + real].copy_from_slice(&u[..real]),
            }
        }
        true
    }

    /// [`DipoleLanes::derivatives`]: `∂U/∂n = r⁻³ (3 (k·d) r⁻² d − k)`, `U = n·∂U/∂n` and
    /// `∂U/∂x = r⁻⁵ (3 (n (k·d) + k (n·d) + d (n·k)) − 15 (k·d)(n·d) r⁻² d)`.
    #[target_feature(enable = "avx2")]
    pub(super) fn derivatives(
        lanes: &DipoleLanes,
        position: DVec3,
        axis: DVec3,
        out: &mut [ChannelDerivatives],
    ) -> bool {
        let p = splat3(position);
        let a = splat3(axis);
        let three = splat(3.0);
        for j in 0..lanes.centres.len() {
            let Some(c) = chunk(lanes, j, &p) else {
                return false;
            };
            let (d, k, inv_r2, inv_r3, real) = (c.d, c.k, c.inv_r2, c.inv_r3, c.real);
            let inv_r5 = mul(inv_r3, inv_r2);
            let kd = dot(&k, &d);
            let nd = dot(&a, &d);
            let nk = dot(&a, &k);
            let s = mul(mul(three, kd), inv_r2);
            let d_axis = V {
                x: mul(inv_r3, sub(mul(s, d.x), k.x)),
                y: mul(inv_r3, sub(mul(s, d.y), k.y)),
                z: mul(inv_r3, sub(mul(s, d.z), k.z)),
            };
            let t = mul(mul(mul(splat(15.0), kd), nd), inv_r2);
            let position_component = |ac: __m256d, kc: __m256d, dc: __m256d| {
                mul(
                    inv_r5,
                    sub(
                        mul(three, add(add(mul(ac, kd), mul(kc, nd)), mul(dc, nk))),
                        mul(dc, t),
                    ),
                )
            };
            let gx = store(position_component(a.x, k.x, d.x));
            let gy = store(position_component(a.y, k.y, d.y));
            let gz = store(position_component(a.z, k.z, d.z));
            let voltage = store(dot(&a, &d_axis));
            let (ax, ay, az) = (store(d_axis.x), store(d_axis.y), store(d_axis.z));
            for l in 0..real {
                out[j * LANES + l] = ChannelDerivatives {
                    voltage: voltage[l],
                    d_position: DVec3::new(gx[l], gy[l], gz[l]),
                    d_axis: DVec3::new(ax[l], ay[l], az[l]),
                };
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::super::SimError;
    use super::super::channel_buf::ChannelBuf;
    use super::super::forward_model::{ChannelDerivatives, ForwardModel};
    use super::super::presets::preset;
    use glam::DVec3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn unit(rng: &mut ChaCha8Rng) -> DVec3 {
        loop {
            let v = DVec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }

    /// Layouts of 5 to 13 coils (one to four chunks, every padding), random points and axes:
    /// the lanes' voltages and derivatives equal the loop's to the bit, and a point 0.5 µm from
    /// a coil centre is the same error (the lanes give up, the loop names the coil).
    #[test]
    fn dipole_lanes_equal_the_scalar_channels_to_the_bit() {
        if !super::avx2() {
            eprintln!("no AVX2 on this CPU: the lanes are never used");
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let b = preset("b").unwrap();
        for n in 5..=13 {
            let mut layout = b.clone();
            layout.coils.truncate(n.min(8));
            for j in 8..n {
                let mut c = b.coils[j % 8].clone();
                c.position += DVec3::new(0.0, 0.0, 0.04 * (j - 7) as f64);
                c.theta = rng.random_range(0.0..std::f64::consts::PI);
                layout.coils.push(c);
            }
            let lanes = ForwardModel::new(&layout).unwrap();
            assert!(lanes.has_lanes());
            let scalar = lanes.clone().without_lanes();
            let mut got = vec![0.0; n];
            let mut want = vec![0.0; n];
            let mut got_d = ChannelBuf::<ChannelDerivatives>::new(n);
            let mut want_d = ChannelBuf::<ChannelDerivatives>::new(n);
            for _ in 0..200 {
                let p = DVec3::new(
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.05..0.6),
                );
                let a = unit(&mut rng);
                lanes.voltages_at(p, a, &mut got).unwrap();
                scalar.voltages_at(p, a, &mut want).unwrap();
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "{n} coils at {p}");
                lanes.derivatives_at(p, a, &mut got_d).unwrap();
                scalar.derivatives_at(p, a, &mut want_d).unwrap();
                for (g, w) in got_d.iter().zip(want_d.iter()) {
                    let parts = |c: &ChannelDerivatives| {
                        let (p, n) = (c.d_position, c.d_axis);
                        [c.voltage, p.x, p.y, p.z, n.x, n.y, n.z].map(f64::to_bits)
                    };
                    assert_eq!(parts(g), parts(w), "{n} coils at {p}");
                }
            }
            let last = n - 1;
            let on_coil = layout.coils[last].position + DVec3::new(3e-7, -2e-7, 2e-7);
            let a = unit(&mut rng);
            for e in [
                lanes.voltages_at(on_coil, a, &mut got).unwrap_err(),
                lanes.derivatives_at(on_coil, a, &mut got_d).unwrap_err(),
            ] {
                assert!(
                    matches!(e, SimError::PoseOnCoil { coil, .. } if coil == n),
                    "{n} coils: {e}"
                );
            }
        }
    }
}
