//! The block kernels of the sampled window ([`super::BlockKernels`]) in AVX-512F intrinsics: the
//! same fused multiply–adds as the plain and AVX2 kernels in the same order, eight samples (or
//! eight partial sums) to a register, so the same bits
//! (`the_avx512_window_equals_the_baseline_window_to_the_bit`).
//!
//! Speed is why it exists: the window is bound by its multiply–adds, and on the development VM
//! (Xeon Skylake-SP, two 512-bit FMA units) a 512-bit FMA costs what a 256-bit one does, so
//! these kernels do the window's arithmetic in half the instructions (benches/metal.rs
//! `chain_5000_adc16_mains`, figures in the README's "Speed").

use super::{BLOCK, BlockKernels, CHUNK, LANES, WindowTables, lanes_sum};
use std::arch::x86_64::{
    __m512d, _mm512_add_pd, _mm512_fmadd_pd, _mm512_loadu_pd, _mm512_set1_pd, _mm512_setzero_pd,
    _mm512_storeu_pd,
};

/// Samples synthesised together: eight registers, eight chains of dependent multiply–adds in
/// flight (two units of four cycles' latency).
const STEP: usize = 64;

/// Registers of a synthesis step.
const VECTORS: usize = STEP / 8;

/// Columns projected together: one register of [`LANES`] partial sums each, eight chains.
const GROUP: usize = 8;

/// A token that this CPU has AVX-512F (made only by [`Kernels::new`]).
#[derive(Clone, Copy)]
pub(super) struct Kernels(());

impl Kernels {
    /// The kernels if this CPU has AVX-512F.
    pub(super) fn new() -> Option<Self> {
        std::arch::is_x86_feature_detected!("avx512f").then_some(Self(()))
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
        // SAFETY: a `Kernels` exists only on a CPU with AVX-512F.
        unsafe { synthesise(t, rotated, sigma, z, block) }
    }

    #[inline(always)]
    fn project(self, t: &WindowTables, block: &[f64], out: &mut [f64]) {
        // SAFETY: a `Kernels` exists only on a CPU with AVX-512F.
        unsafe { project(t, block, out) }
    }
}

/// Eight f64 from `v[at..at + 8]`.
#[inline]
#[target_feature(enable = "avx512f")]
fn load(v: &[f64], at: usize) -> __m512d {
    let v = &v[at..at + 8];
    // SAFETY: `v` holds eight f64 (sliced above); the load is unaligned.
    unsafe { _mm512_loadu_pd(v.as_ptr()) }
}

/// `v[at..at + 8] = x`.
#[inline]
#[target_feature(enable = "avx512f")]
fn store(v: &mut [f64], at: usize, x: __m512d) {
    let v = &mut v[at..at + 8];
    // SAFETY: `v` holds eight f64 (sliced above); the store is unaligned.
    unsafe { _mm512_storeu_pd(v.as_mut_ptr(), x) }
}

/// `s_i = r · col[at + 8i..] + s_i` for the registers of a step.
#[inline]
#[target_feature(enable = "avx512f")]
fn add_column(s: &mut [__m512d; VECTORS], r: f64, col: &[f64], at: usize) {
    let r = _mm512_set1_pd(r);
    let col = &col[at..at + STEP];
    for (i, s) in s.iter_mut().enumerate() {
        *s = _mm512_fmadd_pd(r, load(col, 8 * i), *s);
    }
}

/// [`BlockKernels::synthesise`], [`STEP`] samples at a time; the fitted sums are stored before
/// the mains' are made (as in the AVX2 kernel), so that sixteen accumulators are never live.
#[target_feature(enable = "avx512f")]
fn synthesise(t: &WindowTables, rotated: &[f64], sigma: f64, z: &[f64], block: &mut [f64]) {
    const { assert!(CHUNK.is_multiple_of(STEP) && BLOCK.is_multiple_of(STEP)) };
    let m = 2 * t.bins;
    let (fit, mains) = rotated.split_at(m);
    let (fit_cols, mains_cols) = t.local.split_at(m * BLOCK);
    let sigma = _mm512_set1_pd(sigma);
    let zero = _mm512_setzero_pd();
    for at in (0..block.len()).step_by(STEP) {
        let mut s = [zero; VECTORS];
        for (col, &r) in fit_cols.chunks_exact(BLOCK).zip(fit) {
            add_column(&mut s, r, col, at);
        }
        for (i, s) in s.into_iter().enumerate() {
            store(
                block,
                at + 8 * i,
                _mm512_fmadd_pd(sigma, load(z, at + 8 * i), s),
            );
        }
        if !mains.is_empty() {
            let mut v = [zero; VECTORS];
            for (col, &r) in mains_cols.chunks_exact(BLOCK).zip(mains) {
                add_column(&mut v, r, col, at);
            }
            for (i, v) in v.into_iter().enumerate() {
                store(block, at + 8 * i, _mm512_add_pd(load(block, at + 8 * i), v));
            }
        }
    }
}

/// [`BlockKernels::project`]: [`GROUP`] columns at a time, then the rest two at a time (2K is
/// even).
#[target_feature(enable = "avx512f")]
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

/// The projections of the `G` columns from `c0`, each with its [`LANES`] = 8 partial sums in one
/// register (sample j in lane j mod 8, as the plain kernel adds them).
#[inline]
#[target_feature(enable = "avx512f")]
fn project_group<const G: usize>(t: &WindowTables, block: &[f64], c0: usize, out: &mut [f64]) {
    const { assert!(LANES == 8) };
    let cols: [&[f64]; G] =
        std::array::from_fn(|g| &t.local[(c0 + g) * BLOCK..(c0 + g + 1) * BLOCK]);
    let mut acc = [_mm512_setzero_pd(); G];
    for at in (0..block.len()).step_by(LANES) {
        let x = load(block, at);
        for (a, col) in acc.iter_mut().zip(&cols) {
            *a = _mm512_fmadd_pd(x, load(col, at), *a);
        }
    }
    for (o, acc) in out.iter_mut().zip(acc) {
        let mut lanes = [0.0; LANES];
        store(&mut lanes, 0, acc);
        *o = lanes_sum(&lanes);
    }
}
