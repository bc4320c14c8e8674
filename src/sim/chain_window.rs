//! The sampled window of the measurement chain ([`super::measurement_chain`]) in blocks of
//! [`BLOCK`] samples whose cosine and sine tables stay in the L1 cache; a window whose fitted
//! sinusoids repeat within half of it takes the periodic path of chain_window_periodic.rs, which
//! uses the same block tables and kernels over one period.
//!
//! The window's tables `cos ω_f t_n`, `sin ω_f t_n` (t_n = n/f_s, every fitted frequency and mains
//! harmonic f) would be N × 2F values, 1.5 MB for N = 5000 and 8 coils with mains: read twice a
//! window (synthesis and projection), they came from beyond L2 (benches/metal.rs
//! `chain_5000_adc16_mains`; figures in the README's "Speed"). Speed, not numerics, is why this
//! file exists. Write the sample index `n = A + j`, with `A` a multiple of [`BLOCK`] (the block's
//! start) and `0 ≤ j < BLOCK`. By the angle-addition formulas, with
//! `(c_A, s_A) = (cos ω A/f_s, sin ω A/f_s)` and `(c_j, s_j)` the same at `j`:
//!
//! - synthesis: `a cos ω t_n + b sin ω t_n = a' c_j + b' s_j`, with the coefficients rotated to
//!   the block's start, `a' = a c_A + b s_A`, `b' = b c_A − a s_A`;
//! - projection: `Σ_j x_n cos ω t_n = c_A P_c − s_A P_s` and `Σ_j x_n sin ω t_n = s_A P_c + c_A P_s`
//!   with the block's own sums `P_c = Σ_j x_n c_j`, `P_s = Σ_j x_n s_j`.
//!
//! So one table of [`BLOCK`] samples (the same for every block) and one anchor `(c_A, s_A)` per
//! block and frequency replace the window's tables. All of them are exact `sin_cos` values made
//! in [`WindowTables::new`]: there is no recurrence, and each sample's cosine is off the direct
//! `cos ω t_n` by a few ulp, whatever N (checked against `sin_cos` in the tests below). A
//! recurrence `e^{jω(n+1)/f_s} = e^{jωn/f_s} e^{jω/f_s}` would drift by about one ulp a step and
//! carry a latency chain through every sample; the angle addition has neither.
//!
//! The two inner loops (synthesis and projection, [`BlockKernels`]) are written three times:
//! plain loops over fixed-size arrays, and on x86-64 CPUs with AVX-512F, or else AVX2 and FMA
//! (`is_x86_feature_detected!`), the same operations in `std::arch` intrinsics (the compiler's
//! own vectorisation of the plain projection transposed its lanes with shuffles; the AVX-512
//! kernels are in chain_window_avx512.rs). Every multiply–add is fused, rounded once:
//! `f64::mul_add` in the plain loops, `vfmadd` in the intrinsics. That halves the floating-point
//! instructions of the window, which bound it (benches/metal.rs `chain_5000_adc16_mains`, README
//! "Speed"), and keeps both paths to the same bits
//! (`the_avx2_window_equals_the_baseline_window_to_the_bit`): Rust neither fuses nor reorders
//! floating-point operations on its own. On a CPU without FMA, `mul_add` is exact in software and
//! slow, so the plain path is the correct fallback, not a fast one.

use super::measurement_chain::round_half_away;
use std::f64::consts::PI;

/// Samples per block: the table of a block is `BLOCK · 2F` values, 22 KB for the 8 coils and
/// 3 mains harmonics of the benchmark, within a 32 KB L1 data cache.
pub(super) const BLOCK: usize = 128;

/// Partial sums of one projection column (two AVX2 registers of f64, or one AVX-512 register).
const LANES: usize = 8;

/// Columns projected together (AVX2 kernels): four columns of [`LANES`] partial sums keep eight
/// multiply–adds in flight.
const GROUP: usize = 4;

/// The padding of the window's normals and of each block: a multiple of every kernel's
/// synthesis step (the plain kernel's [`CHUNK`], AVX2's 32 samples, AVX-512's 64).
const CHUNK: usize = 64;

/// The block tables of one chain's window.
#[derive(Clone, Debug)]
pub(super) struct WindowTables {
    /// Samples per window N.
    n: usize,
    /// Fitted frequencies K (the first 2K columns).
    bins: usize,
    /// Mains harmonics modelled: 0 or 3 (the last 6 columns).
    harmonics: usize,
    /// Column-major (2F × [`BLOCK`], F = bins + harmonics): column `2f` is `cos(2π f_f j/f_s)`,
    /// column `2f + 1` the sine, j = 0 … BLOCK − 1; the fitted frequencies first, then the mains
    /// harmonics h f_m.
    local: Vec<f64>,
    /// Per block b and frequency f, at `[2(b F + f)]`: `cos, sin` of `2π f_f (b · BLOCK)/f_s`.
    anchors: Vec<f64>,
    /// The tables by periods when the fitted columns repeat within half the window
    /// (chain_window_periodic.rs); the window then takes that path.
    periodic: Option<Box<PeriodicTables>>,
    /// On the block path, the mains harmonics as three columns over their period when they
    /// repeat within half the window (the tables then hold no mains columns): the mains signal
    /// is made over that period once a window and added to each block's samples.
    mains_period: Option<Box<WindowTables>>,
}

/// One window's inputs ([`WindowTables::window`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct WindowInput<'a> {
    /// The fitted coefficients (2K: pairs `a, b` of `a cos + b sin`, V).
    pub(super) coef: &'a [f64],
    /// The mains weights (6, the same layout; given exactly when the tables model mains).
    pub(super) mains: Option<&'a [f64; 6]>,
    /// The white noise per sample σ (V).
    pub(super) sigma: f64,
    /// The ADC step (V), if any.
    pub(super) step: Option<f64>,
}

/// Scratch buffers of one window.
#[derive(Clone, Debug, Default)]
pub(super) struct WindowScratch {
    /// The window's standard normals, one a sample in sample order (N, padded to [`CHUNK`]).
    pub(super) normals: Vec<f64>,
    /// Coefficients rotated to the block's start (2F).
    rotated: Vec<f64>,
    /// One block's signal.
    block: Vec<f64>,
    /// One block's projections (2K).
    local_proj: Vec<f64>,
    /// The periodic path's fitted signal over one period (chain_window_periodic.rs).
    fit_signal: Vec<f64>,
    /// The periodic path's mains signal over its period.
    mains_signal: Vec<f64>,
    /// The periodic path's samples folded onto one period.
    folded: Vec<f64>,
}

impl WindowTables {
    /// The tables for the fitted frequencies `fitted` (Hz) and, if `mains_hz`, the mains
    /// harmonics `h · mains_hz`, h = 1, 2, 3, at `sample_rate_hz` over `n` samples: by periods
    /// when the fitted frequencies repeat within half the window, else by blocks.
    pub(super) fn new(
        fitted: &[f64],
        mains_hz: Option<f64>,
        sample_rate_hz: f64,
        n: usize,
    ) -> Self {
        if let Some(p) = PeriodicTables::new(fitted, mains_hz, sample_rate_hz, n) {
            let mut t = Self::blocks(fitted, mains_hz, sample_rate_hz, n);
            t.periodic = Some(Box::new(p));
            return t;
        }
        // Fitted columns that do not repeat, mains that do: the mains over their period, added
        // to each block's samples, instead of six more columns a sample.
        let harmonics = mains_hz.map(|fm| [fm, 2.0 * fm, 3.0 * fm]);
        let mains_period = harmonics
            .and_then(|h| Some((h, common_period(&h, sample_rate_hz, n / 2)?)))
            .map(|(h, pm)| Box::new(Self::blocks(&h, None, sample_rate_hz, pm)));
        match mains_period {
            Some(m) => Self {
                mains_period: Some(m),
                ..Self::blocks(fitted, None, sample_rate_hz, n)
            },
            None => Self::blocks(fitted, mains_hz, sample_rate_hz, n),
        }
    }

    /// The samples of one period when the window takes the periodic path (`None`: by blocks).
    pub(super) fn period(&self) -> Option<usize> {
        self.periodic.as_ref().map(|p| p.fit.n)
    }

    /// [`Self::new`] by blocks only, whatever the frequencies.
    pub(super) fn blocks(
        fitted: &[f64],
        mains_hz: Option<f64>,
        sample_rate_hz: f64,
        n: usize,
    ) -> Self {
        let mut freqs = fitted.to_vec();
        let harmonics = if let Some(fm) = mains_hz {
            freqs.extend((1..=3).map(|h| h as f64 * fm));
            3
        } else {
            0
        };
        // The phase 2π f t with t = index/f_s, as measurement_chain.rs builds its fit tables.
        let cos_sin = |f: f64, index: usize| {
            let (s, c) = (2.0 * PI * f * (index as f64 / sample_rate_hz)).sin_cos();
            [c, s]
        };
        let mut local = vec![0.0; 2 * freqs.len() * BLOCK];
        for (fi, &f) in freqs.iter().enumerate() {
            for j in 0..BLOCK {
                let [c, s] = cos_sin(f, j);
                local[2 * fi * BLOCK + j] = c;
                local[(2 * fi + 1) * BLOCK + j] = s;
            }
        }
        let anchors = (0..n.div_ceil(BLOCK))
            .flat_map(|b| freqs.iter().flat_map(move |&f| cos_sin(f, b * BLOCK)))
            .collect();
        Self {
            n,
            bins: fitted.len(),
            harmonics,
            local,
            anchors,
            periodic: None,
            mains_period: None,
        }
    }

    /// The blocks of the n samples: each one's first sample, its length (at most [`BLOCK`]; the
    /// kernels take it padded to [`CHUNK`]) and its anchors (every column's frequency).
    fn block_spans(&self) -> impl Iterator<Item = (usize, usize, &[f64])> {
        let cols = 2 * (self.bins + self.harmonics);
        self.anchors
            .chunks_exact(cols)
            .enumerate()
            .map(move |(b, anchors)| {
                let start = b * BLOCK;
                (start, (self.n - start).min(BLOCK), anchors)
            })
    }

    /// The noise-free signal `Σ_c w_c A_jc` of this table's columns (no mains harmonics) over
    /// its n samples, block by block, into `out` (n padded to [`CHUNK`]; the padding holds the
    /// columns' continuation).
    #[inline(always)]
    fn synthesise_all<K: BlockKernels>(
        &self,
        kernels: K,
        w: &[f64],
        rotated: &mut Vec<f64>,
        out: &mut [f64],
    ) {
        const ZEROS: [f64; BLOCK] = [0.0; BLOCK];
        debug_assert_eq!(self.harmonics, 0);
        rotated.resize(2 * self.bins, 0.0);
        for (start, len, anchors) in self.block_spans() {
            let padded = len.next_multiple_of(CHUNK);
            rotate(w, anchors, rotated);
            // σ = 0: the kernel's `σ z + s` is s itself.
            kernels.synthesise(
                self,
                rotated,
                0.0,
                &ZEROS[..padded],
                &mut out[start..start + padded],
            );
        }
    }

    /// The projections `proj = Aᵀ x` of `x` (n samples padded with zeros to [`CHUNK`]) on this
    /// table's columns, block by block.
    #[inline(always)]
    fn project_all<K: BlockKernels>(
        &self,
        kernels: K,
        x: &[f64],
        local: &mut Vec<f64>,
        proj: &mut [f64],
    ) {
        let m = 2 * self.bins;
        debug_assert_eq!(self.harmonics, 0);
        local.resize(m, 0.0);
        proj.fill(0.0);
        for (start, len, anchors) in self.block_spans() {
            let padded = len.next_multiple_of(CHUNK);
            kernels.project(self, &x[start..start + padded], local);
            accumulate_block(proj, local, anchors);
        }
    }

    /// Samples and demodulates one window of `input` into `proj` (2K): `proj = Aᵀ x` with the
    /// samples `x_n = Q(Σ_k coef_k A_nk + σ z_n + Σ_h mains_h T_hn)`, `A` the fitted cosines and sines
    /// (column 2k: `cos ω_k t_n`, 2k + 1: `sin ω_k t_n`), `T` the mains harmonics' (6 columns,
    /// the same layout), z = `sc.normals` (drawn by the caller), and Q the rounding to
    /// `step` (V) where given. Returns the largest `|x_n|` before rounding (V), for the caller's
    /// clipping test. `mains` is needed exactly when the tables have the mains harmonics.
    pub(super) fn window(
        &self,
        input: WindowInput,
        sc: &mut WindowScratch,
        proj: &mut [f64],
    ) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if let Some(k) = avx512::Kernels::new() {
            // SAFETY: `Kernels::new` found AVX-512F on this CPU.
            return unsafe { self.window_avx512(k, input, sc, proj) };
        }
        #[cfg(target_arch = "x86_64")]
        if let Some(k) = avx2::Kernels::new() {
            // SAFETY: `Kernels::new` found AVX2 and FMA on this CPU.
            return unsafe { self.window_avx2(k, input, sc, proj) };
        }
        self.window_body(Plain, input, sc, proj)
    }

    /// [`Self::window`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn window_avx2(
        &self,
        kernels: avx2::Kernels,
        input: WindowInput,
        sc: &mut WindowScratch,
        proj: &mut [f64],
    ) -> f64 {
        self.window_body(kernels, input, sc, proj)
    }

    /// [`Self::window`] compiled for AVX-512F.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx2,fma")]
    fn window_avx512(
        &self,
        kernels: avx512::Kernels,
        input: WindowInput,
        sc: &mut WindowScratch,
        proj: &mut [f64],
    ) -> f64 {
        self.window_body(kernels, input, sc, proj)
    }

    /// The body of [`Self::window`], inlined into each build, with the block kernels `K`.
    #[inline(always)]
    fn window_body<K: BlockKernels>(
        &self,
        kernels: K,
        input: WindowInput,
        sc: &mut WindowScratch,
        proj: &mut [f64],
    ) -> f64 {
        if let Some(p) = &self.periodic {
            return p.window_body(kernels, input, sc, proj);
        }
        let WindowInput {
            coef,
            mains,
            sigma,
            step,
        } = input;
        let m = 2 * self.bins;
        let freqs = self.bins + self.harmonics;
        let cols = 2 * freqs;
        assert_eq!(coef.len(), m);
        assert_eq!(proj.len(), m);
        assert_eq!(
            mains.is_some(),
            self.harmonics > 0 || self.mains_period.is_some()
        );
        sc.normals.resize(self.n.next_multiple_of(CHUNK), 0.0);
        sc.normals[self.n..].fill(0.0);
        let mains_signal = self.mains_period.as_ref().zip(mains).map(|(t, w)| {
            sc.mains_signal.resize(t.n.next_multiple_of(CHUNK), 0.0);
            t.synthesise_all(kernels, w, &mut sc.rotated, &mut sc.mains_signal);
            (t.n, &sc.mains_signal)
        });
        sc.rotated.resize(cols, 0.0);
        sc.block.resize(BLOCK, 0.0);
        sc.local_proj.resize(m, 0.0);
        proj.fill(0.0);
        let mut peak = [0.0f64; LANES];
        let quantiser = Quantiser::new(step);
        for (start, len, anchors) in self.block_spans() {
            let padded = len.next_multiple_of(CHUNK);
            let (fit, rest) = sc.rotated.split_at_mut(m);
            rotate(coef, &anchors[..m], fit);
            if let Some(w) = mains.filter(|_| self.harmonics > 0) {
                rotate(w, &anchors[m..], rest);
            }
            let z = &sc.normals[start..start + padded];
            let block = &mut sc.block[..padded];
            kernels.synthesise(self, &sc.rotated, sigma, z, block);
            if let Some((pm, signal)) = mains_signal {
                // `+ m` after `σ z + s`, as the mains columns are added in the kernels.
                let mut j = 0;
                while j < len {
                    let r = (start + j) % pm;
                    let run = (pm - r).min(len - j);
                    for (x, m) in block[j..j + run].iter_mut().zip(&signal[r..r + run]) {
                        *x += m;
                    }
                    j += run;
                }
            }
            // Samples past the window (the last block's padding) are neither quantised nor fitted.
            block[len..].fill(0.0);
            kernels.quantise(quantiser, block, &mut peak);
            kernels.project(self, block, &mut sc.local_proj);
            accumulate_block(proj, &sc.local_proj, &anchors[..m]);
        }
        peak.iter().fold(0.0f64, |a, &p| a.max(p))
    }
}

/// A step that is a power of two (a range of 2^e V, as ±2 V) has an exact reciprocal, and
/// `v · (1/step)` is then `v / step` to the bit (both are v scaled by a power of two, rounded
/// once): a multiplication instead of a division per sample (speed). `None` for other steps.
fn exact_inverse(step: f64) -> Option<f64> {
    let inverse = 1.0 / step;
    let power_of_two = step.is_normal() && step.to_bits() & ((1u64 << 52) - 1) == 0;
    (power_of_two && inverse.is_normal()).then_some(inverse)
}

/// Adds one block's projections `local` (pairs `P_c, P_s`), turned from the block's start to
/// the window's by its anchors (pairs `c_A, s_A`), to `proj` (module documentation).
#[inline(always)]
fn accumulate_block(proj: &mut [f64], local: &[f64], anchors: &[f64]) {
    for ((p, l), a) in proj
        .chunks_exact_mut(2)
        .zip(local.chunks_exact(2))
        .zip(anchors.chunks_exact(2))
    {
        p[0] += a[0] * l[0] - a[1] * l[1];
        p[1] += a[1] * l[0] + a[0] * l[1];
    }
}

#[path = "chain_window_periodic.rs"]
mod periodic;
use periodic::{PeriodicTables, Quantiser, Run, common_period};

/// The two inner loops of a block, once in plain code ([`Plain`]) and once in AVX2 and FMA
/// intrinsics (`avx2::Kernels`): the same fused multiply–adds in the same order, so the same bits.
trait BlockKernels: Copy {
    /// One block's samples before the ADC, into `block` (a multiple of [`CHUNK`] samples): per
    /// sample the fitted columns `Σ_k r_k A_jk` (in the order of k, from 0), then `+ σ z`, then
    /// the mains `Σ_h r_h T_jh` summed on their own (from 0) and added — the order of the
    /// window's formula. `rotated`: the coefficients at the block's start (2F); `z` the block's
    /// normals.
    fn synthesise(
        self,
        t: &WindowTables,
        rotated: &[f64],
        sigma: f64,
        z: &[f64],
        block: &mut [f64],
    );

    /// One block's projections `P_c = Σ_j x_j A_jc` on the 2K fitted columns, into `out`
    /// (`block` a multiple of [`CHUNK`] samples): per column [`LANES`] partial sums (sample j
    /// into lane j mod LANES, in sample order), then added in the order of the lanes.
    fn project(self, t: &WindowTables, block: &[f64], out: &mut [f64]);

    /// The periodic path's samples of one run (chain_window_periodic.rs): each
    /// `q(σ z + s (+ m))` added to `folded`, its magnitude before `q` to `peak` (sample i of a
    /// whole step of [`LANES`] into lane i, the samples of a last partial step into lane 0).
    #[inline(always)]
    fn fold(self, run: &Run, q: Quantiser, folded: &mut [f64], peak: &mut [f64; LANES]) {
        run.fold(q, folded, peak);
    }

    /// One block's samples (a multiple of [`LANES`]) quantised by `q` in place, each one's
    /// magnitude before it into `peak` (sample i into lane i mod [`LANES`]).
    #[inline(always)]
    fn quantise(self, q: Quantiser, block: &mut [f64], peak: &mut [f64; LANES]) {
        #[inline(always)]
        fn each(block: &mut [f64], peak: &mut [f64; LANES], q: impl Fn(f64) -> f64) {
            for x in block.chunks_exact_mut(LANES) {
                for (p, v) in peak.iter_mut().zip(x.iter_mut()) {
                    *p = p.max(v.abs());
                    *v = q(*v);
                }
            }
        }
        match q {
            Quantiser::None => {
                for x in block.chunks_exact(LANES) {
                    for (p, v) in peak.iter_mut().zip(x) {
                        *p = p.max(v.abs());
                    }
                }
            }
            Quantiser::Inverse { step, inverse } => {
                each(block, peak, |v| round_half_away(v * inverse) * step)
            }
            Quantiser::Divide { step } => each(block, peak, |v| round_half_away(v / step) * step),
        }
    }
}

/// The plain loops, vectorised by the compiler where it can.
#[derive(Clone, Copy)]
struct Plain;

impl BlockKernels for Plain {
    #[inline(always)]
    fn synthesise(
        self,
        t: &WindowTables,
        rotated: &[f64],
        sigma: f64,
        z: &[f64],
        block: &mut [f64],
    ) {
        let m = 2 * t.bins;
        let (fit, mains) = rotated.split_at(m);
        let (fit_cols, mains_cols) = t.local.split_at(m * BLOCK);
        for (at, (x, z)) in (0..)
            .step_by(CHUNK)
            .zip(block.chunks_exact_mut(CHUNK).zip(z.chunks_exact(CHUNK)))
        {
            let mut s = [0.0; CHUNK];
            for (col, &r) in fit_cols.chunks_exact(BLOCK).zip(fit) {
                for (s, a) in s.iter_mut().zip(&col[at..at + CHUNK]) {
                    *s = r.mul_add(*a, *s);
                }
            }
            for (s, z) in s.iter_mut().zip(z) {
                *s = sigma.mul_add(*z, *s);
            }
            if !mains.is_empty() {
                let mut v = [0.0; CHUNK];
                for (col, &r) in mains_cols.chunks_exact(BLOCK).zip(mains) {
                    for (v, a) in v.iter_mut().zip(&col[at..at + CHUNK]) {
                        *v = r.mul_add(*a, *v);
                    }
                }
                for (s, v) in s.iter_mut().zip(v) {
                    *s += v;
                }
            }
            x.copy_from_slice(&s);
        }
    }

    #[inline(always)]
    fn project(self, t: &WindowTables, block: &[f64], out: &mut [f64]) {
        let m = 2 * t.bins;
        let cols = &t.local[..m * BLOCK];
        let mut acc = [0.0; LANES];
        for (o, col) in out.iter_mut().zip(cols.chunks_exact(BLOCK)) {
            acc.fill(0.0);
            for (x, c) in block.chunks_exact(LANES).zip(col.chunks_exact(LANES)) {
                for ((a, x), c) in acc.iter_mut().zip(x).zip(c) {
                    *a = x.mul_add(*c, *a);
                }
            }
            *o = lanes_sum(&acc);
        }
    }
}

/// The [`LANES`] partial sums of a projection added in order.
#[inline(always)]
fn lanes_sum(acc: &[f64; LANES]) -> f64 {
    acc.iter().fold(0.0, |s, a| s + a)
}

/// The block kernels in AVX2 intrinsics (the compiler's own vectorisation of the plain loops
/// transposed the projection's lanes with shuffles, benches/metal.rs `chain_5000_adc16_mains`).
#[cfg(target_arch = "x86_64")]
#[path = "chain_window_avx512.rs"]
mod avx512;

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::super::member_lanes_avx2::{add, splat};
    use super::{
        BLOCK, BlockKernels, CHUNK, GROUP, LANES, Quantiser, Run, WindowTables, lanes_sum,
    };

    use std::arch::x86_64::{
        __m256d, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_setzero_pd, _mm256_storeu_pd,
    };

    /// A token that this CPU has AVX2 and FMA (made only by [`Kernels::new`]).
    #[derive(Clone, Copy)]
    pub(super) struct Kernels(());

    impl Kernels {
        /// The kernels if this CPU has AVX2 and FMA.
        pub(super) fn new() -> Option<Self> {
            (std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma"))
            .then_some(Self(()))
        }
    }

    impl BlockKernels for Kernels {
        #[inline(always)]
        fn synthesise(
            self,
            t: &WindowTables,
            rotated: &[f64],
            sigma: f64,
            z: &[f64],
            block: &mut [f64],
        ) {
            // SAFETY: a `Kernels` exists only on a CPU with AVX2.
            unsafe { synthesise(t, rotated, sigma, z, block) }
        }

        #[inline(always)]
        fn project(self, t: &WindowTables, block: &[f64], out: &mut [f64]) {
            // SAFETY: a `Kernels` exists only on a CPU with AVX2.
            unsafe { project(t, block, out) }
        }

        #[inline(always)]
        fn fold(self, run: &Run, q: Quantiser, folded: &mut [f64], peak: &mut [f64; LANES]) {
            // SAFETY: a `Kernels` exists only on a CPU with AVX2 and FMA.
            unsafe { fold(run, q, folded, peak) }
        }

        #[inline(always)]
        fn quantise(self, q: Quantiser, block: &mut [f64], peak: &mut [f64; LANES]) {
            // SAFETY: a `Kernels` exists only on a CPU with AVX2 and FMA.
            unsafe { quantise(q, block, peak) }
        }
    }

    /// `round_half_away` (measurement_chain.rs) on a register: |y| rounded to the nearest
    /// integer, halves to even (exact, and |y| itself from 2⁵² on); a half rounded down to even
    /// moved up; the sign of y put back. The same value as the scalar function for every y.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn round_half_away(y: __m256d) -> __m256d {
        use std::arch::x86_64::{
            _CMP_EQ_OQ, _MM_FROUND_NO_EXC, _MM_FROUND_TO_NEAREST_INT, _mm256_and_pd,
            _mm256_andnot_pd, _mm256_cmp_pd, _mm256_or_pd, _mm256_round_pd, _mm256_sub_pd,
        };
        let sign = splat(-0.0);
        let a = _mm256_andnot_pd(sign, y);
        let r = _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(a);
        let halves = _mm256_cmp_pd::<_CMP_EQ_OQ>(_mm256_sub_pd(r, a), splat(-0.5));
        let r = add(r, _mm256_and_pd(halves, splat(1.0)));
        _mm256_or_pd(r, _mm256_and_pd(sign, y))
    }

    /// `q(v)` for the quantiser `Q` (0 none, 1 `· inverse`, 2 `/ step`), then `· step`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn quantised<const Q: u8>(v: __m256d, step: __m256d, inverse: __m256d) -> __m256d {
        use std::arch::x86_64::{_mm256_div_pd, _mm256_mul_pd};
        match Q {
            0 => v,
            1 => _mm256_mul_pd(round_half_away(_mm256_mul_pd(v, inverse)), step),
            _ => _mm256_mul_pd(round_half_away(_mm256_div_pd(v, step)), step),
        }
    }

    /// [`BlockKernels::quantise`] eight samples a step in two registers, each operation of the
    /// plain loop as one instruction (`f64::max` as `vmaxpd`, the same for values that are not
    /// NaN), so the same bits.
    #[target_feature(enable = "avx2,fma")]
    fn quantise(q: Quantiser, block: &mut [f64], peak: &mut [f64; LANES]) {
        match q {
            Quantiser::None => quantise_with::<0>(1.0, 1.0, block, peak),
            Quantiser::Inverse { step, inverse } => quantise_with::<1>(step, inverse, block, peak),
            Quantiser::Divide { step } => quantise_with::<2>(step, 1.0, block, peak),
        }
    }

    /// [`quantise`] with the quantiser `Q` of [`quantised`].
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn quantise_with<const Q: u8>(
        step: f64,
        inverse: f64,
        block: &mut [f64],
        peak: &mut [f64; LANES],
    ) {
        use std::arch::x86_64::{_mm256_andnot_pd, _mm256_max_pd};
        let (step, inverse, sign) = (splat(step), splat(inverse), splat(-0.0));
        let mut pk = [load(peak, 0), load(peak, 4)];
        for at in (0..block.len()).step_by(LANES) {
            for (h, pk) in pk.iter_mut().enumerate() {
                let i = at + 4 * h;
                let v = load(block, i);
                *pk = _mm256_max_pd(*pk, _mm256_andnot_pd(sign, v));
                if Q != 0 {
                    store(block, i, quantised::<Q>(v, step, inverse));
                }
            }
        }
        store(peak, 0, pk[0]);
        store(peak, 4, pk[1]);
    }

    /// [`BlockKernels::fold`] eight samples a step in two registers, each operation of the plain
    /// `Run::fold` as one instruction (`f64::max` as `vmaxpd`: the same for values that are not
    /// NaN), so the same bits; the samples of a last partial step by the plain code. The
    /// compiler's own vectorisation of the plain loop reloaded its constants every step.
    #[target_feature(enable = "avx2,fma")]
    fn fold(run: &Run, q: Quantiser, folded: &mut [f64], peak: &mut [f64; LANES]) {
        match q {
            Quantiser::None => fold_with::<0>(run, 1.0, 1.0, folded, peak),
            Quantiser::Inverse { step, inverse } => {
                fold_with::<1>(run, step, inverse, folded, peak)
            }
            Quantiser::Divide { step } => fold_with::<2>(run, step, 1.0, folded, peak),
        }
        let whole = folded.len() - folded.len() % LANES;
        let rest = Run {
            fit: &run.fit[whole..],
            mains: run.mains.map(|m| &m[whole..]),
            z: &run.z[whole..],
            sigma: run.sigma,
        };
        let mut rest_peak = [0.0; LANES];
        rest.fold(q, &mut folded[whole..], &mut rest_peak);
        peak[0] = peak[0].max(rest_peak[0]);
    }

    /// The whole steps of [`fold`] with the quantiser `Q`: 0 none, 1 `· inverse`, 2 `/ step`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn fold_with<const Q: u8>(
        run: &Run,
        step: f64,
        inverse: f64,
        folded: &mut [f64],
        peak: &mut [f64; LANES],
    ) {
        use std::arch::x86_64::{_mm256_andnot_pd, _mm256_max_pd};
        let (sigma, step_v, inverse_v, sign) =
            (splat(run.sigma), splat(step), splat(inverse), splat(-0.0));
        let mut pk = [load(peak, 0), load(peak, 4)];
        let whole = folded.len() - folded.len() % LANES;
        for at in (0..whole).step_by(LANES) {
            for (h, pk) in pk.iter_mut().enumerate() {
                let i = at + 4 * h;
                let mut v = fmadd(sigma, load(run.z, i), load(run.fit, i));
                if let Some(m) = run.mains {
                    v = add(v, load(m, i));
                }
                *pk = _mm256_max_pd(*pk, _mm256_andnot_pd(sign, v));
                let x = quantised::<Q>(v, step_v, inverse_v);
                store(folded, i, add(load(folded, i), x));
            }
        }
        store(peak, 0, pk[0]);
        store(peak, 4, pk[1]);
    }

    /// Four f64 from `v[at..at + 4]`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn load(v: &[f64], at: usize) -> __m256d {
        let v = &v[at..at + 4];
        // SAFETY: `v` holds four f64 (sliced above); the load is unaligned.
        unsafe { _mm256_loadu_pd(v.as_ptr()) }
    }

    /// `v[at..at + 4] = x`.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn store(v: &mut [f64], at: usize, x: __m256d) {
        let v = &mut v[at..at + 4];
        // SAFETY: `v` holds four f64 (sliced above); the store is unaligned.
        unsafe { _mm256_storeu_pd(v.as_mut_ptr(), x) }
    }

    /// `a · b + c`, rounded once (as `f64::mul_add`).
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn fmadd(a: __m256d, b: __m256d, c: __m256d) -> __m256d {
        _mm256_fmadd_pd(a, b, c)
    }

    /// Samples synthesised together.
    const STEP: usize = 32;

    /// Vectors of a step.
    const VECTORS: usize = STEP / 4;

    /// `s_i = r · col[at + 4i..] + s_i` for the vectors of a step.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn add_column(s: &mut [__m256d; VECTORS], r: f64, col: &[f64], at: usize) {
        let r = splat(r);
        let col = &col[at..at + STEP];
        for (i, s) in s.iter_mut().enumerate() {
            *s = fmadd(r, load(col, 4 * i), *s);
        }
    }

    /// [`BlockKernels::synthesise`], [`STEP`] = 32 samples (eight vectors) at a time: each
    /// vector's sum is a chain of dependent multiply–adds, and eight chains keep the two FMA
    /// units busy through their latency (with four, the window took about as long without FMA as
    /// with it). The fitted sums are stored before the mains' are made, so that the sixteen
    /// accumulators are never live at once.
    #[target_feature(enable = "avx2,fma")]
    fn synthesise(t: &WindowTables, rotated: &[f64], sigma: f64, z: &[f64], block: &mut [f64]) {
        const { assert!(CHUNK.is_multiple_of(STEP) && BLOCK.is_multiple_of(STEP)) };
        let m = 2 * t.bins;
        let (fit, mains) = rotated.split_at(m);
        let (fit_cols, mains_cols) = t.local.split_at(m * BLOCK);
        let sigma = splat(sigma);
        let zero = _mm256_setzero_pd();
        for at in (0..block.len()).step_by(STEP) {
            let mut s = [zero; VECTORS];
            for (col, &r) in fit_cols.chunks_exact(BLOCK).zip(fit) {
                add_column(&mut s, r, col, at);
            }
            for (i, s) in s.into_iter().enumerate() {
                store(block, at + 4 * i, fmadd(sigma, load(z, at + 4 * i), s));
            }
            if !mains.is_empty() {
                let mut v = [zero; VECTORS];
                for (col, &r) in mains_cols.chunks_exact(BLOCK).zip(mains) {
                    add_column(&mut v, r, col, at);
                }
                for (i, v) in v.into_iter().enumerate() {
                    store(block, at + 4 * i, add(load(block, at + 4 * i), v));
                }
            }
        }
    }

    /// [`BlockKernels::project`]: [`GROUP`] columns at a time (a last group of 2: 2K is even).
    #[target_feature(enable = "avx2,fma")]
    fn project(t: &WindowTables, block: &[f64], out: &mut [f64]) {
        let m = 2 * t.bins;
        let mut c0 = 0;
        while c0 < m {
            if m - c0 >= GROUP {
                project_group::<GROUP>(t, block, c0, &mut out[c0..c0 + GROUP]);
                c0 += GROUP;
            } else {
                project_group::<2>(t, block, c0, &mut out[c0..c0 + 2]);
                c0 += 2;
            }
        }
    }

    /// The projections of the `G` columns from `c0`, each with [`LANES`] = 8 partial sums in two
    /// vectors (with G = 4, eight independent additions in flight).
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    fn project_group<const G: usize>(t: &WindowTables, block: &[f64], c0: usize, out: &mut [f64]) {
        const { assert!(LANES == 8) };
        let zero = _mm256_setzero_pd();
        let cols: [&[f64]; G] =
            std::array::from_fn(|g| &t.local[(c0 + g) * BLOCK..(c0 + g + 1) * BLOCK]);
        let mut acc = [[zero; 2]; G];
        for at in (0..block.len()).step_by(LANES) {
            let x = [load(block, at), load(block, at + 4)];
            for (acc, col) in acc.iter_mut().zip(&cols) {
                for (h, (a, x)) in acc.iter_mut().zip(x).enumerate() {
                    *a = fmadd(x, load(col, at + 4 * h), *a);
                }
            }
        }
        for (o, acc) in out.iter_mut().zip(&acc) {
            let mut lanes = [0.0; LANES];
            store(&mut lanes, 0, acc[0]);
            store(&mut lanes, 4, acc[1]);
            *o = lanes_sum(&lanes);
        }
    }
}

/// The coefficients `w` (pairs `a, b` of `a cos + b sin`) rotated to a block's start by its
/// anchors (pairs `c_A, s_A`): `a' = a c_A + b s_A`, `b' = b c_A − a s_A` (module documentation).
#[inline(always)]
fn rotate(w: &[f64], anchors: &[f64], out: &mut [f64]) {
    for ((r, w), a) in out
        .chunks_exact_mut(2)
        .zip(w.chunks_exact(2))
        .zip(anchors.chunks_exact(2))
    {
        r[0] = w[0] * a[0] + w[1] * a[1];
        r[1] = w[1] * a[0] - w[0] * a[1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frequencies with integer and non-integer cycles, a window that is not a whole number of
    /// blocks, and mains: the cases the block decomposition could get wrong.
    /// Tables, coefficients, mains weights and the exact rows of a test window.
    type Case = (WindowTables, Vec<f64>, [f64; 6], Vec<Vec<f64>>);

    fn tables() -> Case {
        let t = tables_for(&APERIODIC_FITTED, 50.3);
        assert_eq!(t.0.period(), None);
        assert!(t.0.mains_period.is_none());
        t
    }

    /// Tables of `fitted` (five frequencies) and mains at `mains_hz` over 1037 samples at 50 kHz,
    /// coefficients, mains weights and the exact `sin_cos` rows of every sample (the fitted
    /// columns, then the mains').
    fn tables_for(fitted: &[f64], mains_hz: f64) -> Case {
        let (fs, n) = (50_000.0, 1000 + 37);
        assert_eq!(fitted.len(), 5);
        let t = WindowTables::new(fitted, Some(mains_hz), fs, n);
        let coef: Vec<f64> = (0..10).map(|i| 0.01 * (i as f64 - 4.3)).collect();
        let mains = [1e-3, -2e-3, 5e-4, 7e-4, -3e-4, 1e-4];
        let freqs: Vec<f64> = fitted
            .iter()
            .copied()
            .chain((1..=3).map(|h| h as f64 * mains_hz))
            .collect();
        let rows = (0..n)
            .map(|s| {
                freqs
                    .iter()
                    .flat_map(|f| {
                        let (sn, cs) = (2.0 * PI * f * (s as f64 / fs)).sin_cos();
                        [cs, sn]
                    })
                    .collect()
            })
            .collect();
        (t, coef, mains, rows)
    }

    /// Fitted frequencies that do not repeat within the window with mains that do (100 Hz:
    /// every 500 samples): the block path with the mains over their period.
    fn tables_with_periodic_mains() -> Case {
        let t = tables_for(&APERIODIC_FITTED, 100.0);
        assert_eq!(t.0.period(), None);
        assert_eq!(t.0.mains_period.as_ref().map(|m| m.n), Some(500));
        assert_eq!(t.0.harmonics, 0);
        t
    }

    /// Fitted frequencies with integer and non-integer cycles that do not repeat within half
    /// the window.
    const APERIODIC_FITTED: [f64; 5] = [1000.0, 1100.0, 1234.5, 2000.0, 7_777.7];

    /// Fitted frequencies that repeat together every 500 samples at 50 kHz (periods 50, 500,
    /// 25, 100 and 10), within half of the 1037-sample window: the periodic path.
    const PERIODIC_FITTED: [f64; 5] = [1000.0, 1100.0, 2000.0, 3500.0, 5000.0];

    /// Periodic fitted columns with mains that repeat too (100 Hz: every 500 samples) and with
    /// mains that do not (50.3 Hz).
    fn periodic_tables() -> [Case; 2] {
        [100.0, 50.3].map(|mains_hz| {
            let t = tables_for(&PERIODIC_FITTED, mains_hz);
            assert_eq!(t.0.period(), Some(500));
            let pm =
                t.0.periodic
                    .as_ref()
                    .and_then(|p| p.mains.as_ref())
                    .map(|m| m.n);
            assert_eq!(pm, Some(if mains_hz == 100.0 { 500 } else { 1037 }));
            t
        })
    }

    /// Standard-normal-like values (a fixed sequence, not random: the tests compare paths).
    fn pseudo_normals(n: usize) -> Vec<f64> {
        let mut x = 0.3_f64;
        (0..n)
            .map(|_| {
                x = (x * 3.7 + 0.61).fract();
                (x - 0.5) * 4.0
            })
            .collect()
    }

    /// The block tables' signal (rotated coefficients times one block's table) equals the
    /// signal summed from the exact `sin_cos` of every sample, to 1e-12 of the signal's scale
    /// `Σ |coefficients|`. The reference's own phase `2π f t_n` is rounded to an ulp of its
    /// ~1000 rad here, 1.1e-13 rad, and the blocks' split phases less; a wrong anchor or rotation
    /// is off by the signal itself.
    #[test]
    fn the_block_synthesis_equals_the_exact_sin_cos_signal() {
        let (t, coef, mains, rows) = tables();
        let weights: Vec<f64> = coef.iter().chain(&mains).copied().collect();
        let scale: f64 = weights.iter().map(|w| w.abs()).sum();
        let mut rotated = vec![0.0; weights.len()];
        let mut block = vec![0.0; BLOCK];
        let z = vec![0.0; BLOCK];
        let mut worst = 0.0f64;
        for (b, anchors) in t.anchors.chunks_exact(weights.len()).enumerate() {
            rotate(&weights, anchors, &mut rotated);
            Plain.synthesise(&t, &rotated, 0.0, &z, &mut block);
            for (j, x) in block.iter().enumerate() {
                let Some(row) = rows.get(b * BLOCK + j) else {
                    break;
                };
                let fit: f64 = row[..10].iter().zip(&coef).map(|(a, c)| a * c).sum();
                let m: f64 = row[10..].iter().zip(&mains).map(|(a, c)| a * c).sum();
                worst = worst.max((x - (fit + m)).abs());
            }
        }
        assert!(worst <= 1e-12 * scale, "worst {worst:e}, scale {scale:e}");
    }

    /// A noise-free window without an ADC: `Aᵀ x` from the blocks equals `Aᵀ A c + Aᵀ T w` from
    /// the exact `sin_cos` tables to 1e-12 of the largest projection, and the peak is the exact
    /// signal's to 1e-12 (the reference's phases are rounded to 1.1e-13 rad, above).
    #[test]
    fn a_noise_free_window_projects_like_the_exact_sin_cos_tables() {
        for (t, coef, mains, rows) in [tables(), tables_with_periodic_mains()] {
            assert_projects_like_exact_tables(&t, &coef, &mains, &rows);
        }
    }

    /// The same for the periodic path, with mains that repeat and mains that do not: the
    /// folding and the period's tables are exact to rounding.
    #[test]
    fn a_noise_free_periodic_window_projects_like_the_exact_sin_cos_tables() {
        for (t, coef, mains, rows) in periodic_tables() {
            assert_projects_like_exact_tables(&t, &coef, &mains, &rows);
        }
    }

    fn assert_projects_like_exact_tables(
        t: &WindowTables,
        coef: &[f64],
        mains: &[f64; 6],
        rows: &[Vec<f64>],
    ) {
        let mut sc = WindowScratch {
            normals: vec![0.0; rows.len()],
            ..Default::default()
        };
        let mut proj = vec![0.0; 10];
        let input = WindowInput {
            coef,
            mains: Some(mains),
            sigma: 0.0,
            step: None,
        };
        let peak = t.window(input, &mut sc, &mut proj);
        let mut exact = [0.0; 10];
        let mut exact_peak = 0.0f64;
        for row in rows {
            let x: f64 = row[..10].iter().zip(coef).map(|(a, c)| a * c).sum::<f64>()
                + row[10..].iter().zip(mains).map(|(a, c)| a * c).sum::<f64>();
            exact_peak = exact_peak.max(x.abs());
            for (e, a) in exact.iter_mut().zip(&row[..10]) {
                *e += a * x;
            }
        }
        let largest = exact.iter().fold(0.0f64, |a, e| a.max(e.abs()));
        for (p, e) in proj.iter().zip(&exact) {
            assert!((p - e).abs() <= 1e-12 * largest, "{p} vs {e}");
        }
        assert!((peak - exact_peak).abs() <= 1e-12 * exact_peak);
    }

    /// With noise and a coarse ADC (step 1 mV, the signal's scale tens of mV) the periodic path
    /// gives the window of blocks: the same quantised samples (a sample whose value before the
    /// ADC differs in its last bits between the paths could round the other way, one chance in
    /// about 10¹¹ a sample), so the projections agree to 1e-12 of the largest and the peaks to
    /// 1e-12; without an ADC likewise. The same for the block path with the mains over their
    /// period against the mains as columns. The block path's own accuracy is checked above.
    #[test]
    fn the_periodic_window_equals_the_window_of_blocks() {
        let aperiodic = (APERIODIC_FITTED, tables_with_periodic_mains());
        let periodic = periodic_tables().map(|t| (PERIODIC_FITTED, t));
        for (mains_hz, (fitted, (t, coef, mains, rows))) in [100.0, 100.0, 50.3]
            .into_iter()
            .zip([aperiodic].into_iter().chain(periodic))
        {
            let blocks = WindowTables::blocks(&fitted, Some(mains_hz), 50_000.0, rows.len());
            assert_same_window(&blocks, &t, &coef, &mains, rows.len());
        }
    }

    /// The windows of `a` and `b` (tables of the same frequencies), with noise and a coarse ADC
    /// of either kind and without one, to 1e-12 (the test above).
    fn assert_same_window(
        a: &WindowTables,
        b: &WindowTables,
        coef: &[f64],
        mains: &[f64; 6],
        n: usize,
    ) {
        let normals = pseudo_normals(n);
        for step in [Some(1e-3), Some(2f64.powi(-10)), None] {
            let run = |t: &WindowTables| {
                let mut sc = WindowScratch {
                    normals: normals.clone(),
                    ..Default::default()
                };
                let mut p = vec![0.0; 10];
                let input = WindowInput {
                    coef,
                    mains: Some(mains),
                    sigma: 2e-3,
                    step,
                };
                let peak = t.window(input, &mut sc, &mut p);
                (peak, p)
            };
            let ((k0, p0), (k1, p1)) = (run(a), run(b));
            let largest = p0.iter().fold(0.0f64, |a, e| a.max(e.abs()));
            assert!((k0 - k1).abs() <= 1e-12 * k0, "peak {k0} vs {k1}");
            for (x, y) in p0.iter().zip(&p1) {
                assert!(
                    (x - y).abs() <= 1e-12 * largest,
                    "{x} vs {y}, step {step:?}"
                );
            }
        }
    }

    /// A power-of-two ADC step's reciprocal divides to the bit (the window's multiplication
    /// instead of a division): `v · (1/step) = v / step` for steps of 2⁻¹⁴ V (16 bits over ±2 V),
    /// 2⁻³⁰ and 8 V, over values from far below a step to far above.
    #[test]
    fn a_power_of_two_steps_reciprocal_divides_to_the_bit() {
        for step in [2f64.powi(-14), 2f64.powi(-30), 8.0] {
            let inverse = 1.0 / step;
            let mut x = 0.123_f64;
            for i in 0..100_000 {
                x = (x * 3.7 + 0.61).fract();
                let v = (x - 0.5) * 10f64.powi(i % 24 - 12);
                assert_eq!(
                    (v * inverse).to_bits(),
                    (v / step).to_bits(),
                    "{v:e} / {step:e}"
                );
            }
        }
    }

    /// A window with noise and mains by the plain kernels and by `simd` (a window function of the
    /// same tables and arguments), compared to the bit: its peak and projections, with a coarse
    /// ADC and without one (where the quantiser would hide a difference in the samples' last
    /// bits, the unquantised projections show it); by blocks and by periods.
    fn assert_same_bits_as_plain(
        simd: impl Fn(&WindowTables, WindowInput, &mut WindowScratch, &mut [f64]) -> f64,
    ) {
        let [periodic, aperiodic_mains] = periodic_tables();
        let cases = [
            tables(),
            tables_with_periodic_mains(),
            periodic,
            aperiodic_mains,
        ];
        for (t, coef, mains, rows) in cases {
            let sc = WindowScratch {
                normals: pseudo_normals(rows.len()),
                ..Default::default()
            };
            for step in [Some(1e-3), Some(2f64.powi(-10)), None] {
                let (mut p0, mut p1) = (vec![0.0; 10], vec![0.0; 10]);
                let input = WindowInput {
                    coef: &coef,
                    mains: Some(&mains),
                    sigma: 1e-3,
                    step,
                };
                let k0 = t.window_body(Plain, input, &mut sc.clone(), &mut p0);
                let k1 = simd(&t, input, &mut sc.clone(), &mut p1);
                assert_eq!(k0.to_bits(), k1.to_bits(), "peak, step {step:?}");
                for (a, b) in p0.iter().zip(&p1) {
                    assert_eq!(a.to_bits(), b.to_bits(), "projection, step {step:?}");
                }
            }
        }
    }

    #[test]
    fn the_avx2_window_equals_the_baseline_window_to_the_bit() {
        #[cfg(target_arch = "x86_64")]
        if let Some(k) = avx2::Kernels::new() {
            assert_same_bits_as_plain(|t, input, sc, p| {
                // SAFETY: this CPU has AVX2 and FMA (checked above).
                unsafe { t.window_avx2(k, input, sc, p) }
            });
        }
    }

    /// The AVX2 fold quantises like the plain one at the quantiser's hard cases: halves (away
    /// from zero, either sign), the largest double below ½, ±0, integers from 2⁵² on, and a
    /// partial last step; with a power-of-two step (multiplied by its reciprocal) and another
    /// (divided), each sample's `round_half_away(v / step) · step` to the bit.
    #[test]
    fn the_avx2_fold_rounds_the_hard_cases_like_the_plain_fold() {
        #[cfg(target_arch = "x86_64")]
        if let Some(k) = avx2::Kernels::new() {
            let units = [
                -2.5,
                -0.5,
                0.5,
                1.5,
                2.5,
                0.499_999_999_999_999_94,
                -0.0,
                0.0,
                4_503_599_627_370_497.0,
                -3.0,
                7.5,
                -7.5,
                1e-300,
                -1e17,
                0.5000000000000001,
                3.4999999999999996,
                -1.5,
                2.0,
                11.5,
            ];
            for step in [2f64.powi(-10), 0.1] {
                let fit: Vec<f64> = units.iter().map(|u| u * step).collect();
                let z = vec![0.0; fit.len()];
                let run = Run {
                    fit: &fit,
                    mains: None,
                    z: &z,
                    sigma: 0.0,
                };
                let q = Quantiser::new(Some(step));
                let (mut f0, mut f1) = (vec![0.0; fit.len()], vec![0.0; fit.len()]);
                let (mut k0, mut k1) = ([0.0; LANES], [0.0; LANES]);
                Plain.fold(&run, q, &mut f0, &mut k0);
                k.fold(&run, q, &mut f1, &mut k1);
                for (i, (a, b)) in f0.iter().zip(&f1).enumerate() {
                    assert_eq!(a.to_bits(), b.to_bits(), "sample {i}, step {step}");
                    // The fold adds each sample to a zero: −0 becomes +0.
                    let v = 0.0f64.mul_add(0.0, fit[i]);
                    let expected = 0.0 + round_half_away(v / step) * step;
                    assert_eq!(a.to_bits(), expected.to_bits(), "sample {i}, step {step}");
                }
                assert_eq!(k0.map(f64::to_bits), k1.map(f64::to_bits));
            }
        }
    }

    #[test]
    fn the_avx512_window_equals_the_baseline_window_to_the_bit() {
        #[cfg(target_arch = "x86_64")]
        if let Some(k) = avx512::Kernels::new() {
            assert_same_bits_as_plain(|t, input, sc, p| {
                // SAFETY: this CPU has AVX-512F (checked above).
                unsafe { t.window_avx512(k, input, sc, p) }
            });
        }
    }
}
