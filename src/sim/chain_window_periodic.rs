//! The sampled window when its sinusoids repeat within it: [`PeriodicTables`].
//!
//! A frequency f sampled at f_s repeats after P samples when `f P / f_s` is an integer. The
//! fitted frequencies of a frequency-multiplexed tracker make a whole number of cycles in the
//! window (else the fit leaks, measurement_chain.rs warns), and designers choose round ones:
//! 1000, 1100, …, 1700 Hz at 100 kHz repeat together after P = 1000 samples of a 5000-sample
//! window, 50 Hz mains after 2000. With P the common period of the fitted columns and `P_m` the
//! mains' (`A_{n+P, c} = A_{n c}`, `T_{n+P_m, h} = T_{n h}`), the window of [`super::WindowTables`]
//! becomes, exactly in real arithmetic:
//!
//! - synthesis: the fitted signal `Σ_k coef_k A_nk` is made once, over one period (P samples),
//!   and the mains over `P_m`; each sample is `x_n = Q(s_{n mod P} + σ z_n + m_{n mod P_m})`,
//!   the noise and the quantiser per sample as before;
//! - projection: `Σ_n x_n A_nc = Σ_{r<P} A_rc F_r` with the folded samples
//!   `F_r = Σ_{n ≡ r (mod P)} x_n`; with an ADC the `x_n` are integer multiples of its step, so
//!   the folding adds them without rounding.
//!
//! The window's 2K + 6 multiply–adds a sample become about (2K P + 6 P_m) / N + 2 (the noise,
//! the mains, the quantiser and the fold are per sample): for the example above, 38 → 7.6.
//! The synthesis over the period and the projection of `F` use the block tables and kernels of
//! chain_window.rs on tables of P (and P_m) samples, so each value of a column is still an exact
//! `sin_cos` to a few ulp. Speed is why this file exists (benches/metal.rs
//! `chain_5000_adc16_mains`, README "Speed").
//!
//! The periods are found to rounding: `f P / f_s` within 4 ulp of an integer m. A frequency that
//! is not exactly periodic, off by δ cycles a period, would shift the phase of the repeated
//! columns by at most 2π δ N / P over the window; at 4 ulp of m that is about 10⁻¹³ rad for the
//! example, the size of the rounding of the direct phase `2π f t_n` itself. Windows whose fitted
//! period exceeds half the window gain little and take the block path.

use super::{BlockKernels, CHUNK, LANES, WindowInput, WindowScratch, WindowTables};

/// The tables of a window whose fitted columns repeat every `fit.n` samples (module
/// documentation).
#[derive(Clone, Debug)]
pub(super) struct PeriodicTables {
    /// Samples of the window N.
    n: usize,
    /// The fitted columns over one period P (`fit.n`), without mains harmonics.
    pub(super) fit: WindowTables,
    /// The mains harmonics h f_m (h = 1, 2, 3) as three "fitted" columns over their period
    /// `P_m` (`mains.n`; N when they do not repeat within half the window).
    pub(super) mains: Option<WindowTables>,
}

/// The least P in `1..=limit` for which `f P / f_s` is an integer to rounding (within 4 ulp of
/// the nearest one); `None` if there is none.
pub(super) fn samples_per_period(freq_hz: f64, sample_rate_hz: f64, limit: usize) -> Option<usize> {
    (1..=limit).find(|&p| {
        let cycles = freq_hz * p as f64 / sample_rate_hz;
        let m = cycles.round();
        m >= 1.0 && (cycles - m).abs() <= 4.0 * f64::EPSILON * m
    })
}

/// The least common period of `freqs` (Hz) at `sample_rate_hz` if it is at most `limit`
/// samples, else `None`.
pub(super) fn common_period(freqs: &[f64], sample_rate_hz: f64, limit: usize) -> Option<usize> {
    let gcd = |mut a: usize, mut b: usize| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    freqs.iter().try_fold(1usize, |p, &f| {
        let q = samples_per_period(f, sample_rate_hz, limit)?;
        let lcm = (p / gcd(p, q)).checked_mul(q)?;
        (lcm <= limit).then_some(lcm)
    })
}

impl PeriodicTables {
    /// The periodic tables of a window of `n` samples, if its fitted frequencies repeat within
    /// `n / 2` samples (the mains, if any, in tables of their own period or of `n`).
    pub(super) fn new(
        fitted: &[f64],
        mains_hz: Option<f64>,
        sample_rate_hz: f64,
        n: usize,
    ) -> Option<Self> {
        let p = common_period(fitted, sample_rate_hz, n / 2)?;
        let mains = mains_hz.map(|fm| {
            let harmonics = [fm, 2.0 * fm, 3.0 * fm];
            let pm = common_period(&harmonics, sample_rate_hz, n / 2).unwrap_or(n);
            WindowTables::blocks(&harmonics, None, sample_rate_hz, pm)
        });
        Some(Self {
            n,
            fit: WindowTables::blocks(fitted, None, sample_rate_hz, p),
            mains,
        })
    }

    /// [`WindowTables::window`] by the periods (module documentation), with the kernels `K`:
    /// the same arguments, the same result to rounding.
    #[inline(always)]
    pub(super) fn window_body<K: BlockKernels>(
        &self,
        kernels: K,
        input: WindowInput,
        sc: &mut WindowScratch,
        proj: &mut [f64],
    ) -> f64 {
        let WindowInput {
            coef,
            mains,
            sigma,
            step,
        } = input;
        let p = self.fit.n;
        assert_eq!(mains.is_some(), self.mains.is_some());
        sc.normals.resize(self.n.next_multiple_of(CHUNK), 0.0);
        sc.fit_signal.resize(p.next_multiple_of(CHUNK), 0.0);
        self.fit
            .synthesise_all(kernels, coef, &mut sc.rotated, &mut sc.fit_signal);
        let tables = self.mains.as_ref().zip(mains);
        if let Some((t, w)) = tables {
            sc.mains_signal.resize(t.n.next_multiple_of(CHUNK), 0.0);
            t.synthesise_all(kernels, w, &mut sc.rotated, &mut sc.mains_signal);
        }
        // The folded samples, zero past P up to the last block's padding.
        sc.folded.clear();
        sc.folded.resize(p.next_multiple_of(CHUNK), 0.0);
        let pm = tables.map_or(usize::MAX, |(t, _)| t.n);
        let quantiser = Quantiser::new(step);
        let mut peak = [0.0f64; LANES];
        let mut at = 0;
        while at < self.n {
            let (r, rm) = (at % p, at % pm);
            let len = (p - r).min(pm - rm).min(self.n - at);
            let run = Run {
                fit: &sc.fit_signal[r..r + len],
                mains: tables.map(|_| &sc.mains_signal[rm..rm + len]),
                z: &sc.normals[at..at + len],
                sigma,
            };
            kernels.fold(&run, quantiser, &mut sc.folded[r..r + len], &mut peak);
            at += len;
        }
        self.fit
            .project_all(kernels, &sc.folded, &mut sc.local_proj, proj);
        peak.iter().fold(0.0f64, |a, &p| a.max(p))
    }
}

/// The ADC of a window: none, a step with an exact reciprocal (a power of two: multiply by it),
/// or another step (divide by it).
#[derive(Clone, Copy, Debug)]
pub(super) enum Quantiser {
    /// No ADC: the samples as they are.
    None,
    /// `round_half_away(v · inverse) · step`, `inverse = 1/step` exactly.
    Inverse { step: f64, inverse: f64 },
    /// `round_half_away(v / step) · step`.
    Divide { step: f64 },
}

impl Quantiser {
    /// The quantiser of an ADC step (V), if any.
    pub(super) fn new(step: Option<f64>) -> Self {
        match step {
            None => Self::None,
            Some(step) => match super::exact_inverse(step) {
                Some(inverse) => Self::Inverse { step, inverse },
                None => Self::Divide { step },
            },
        }
    }
}

/// One stretch of the window over which the sample index runs through both periods without
/// wrapping: the fitted signal, the mains (if any) and the normals of its samples.
pub(super) struct Run<'a> {
    pub(super) fit: &'a [f64],
    pub(super) mains: Option<&'a [f64]>,
    pub(super) z: &'a [f64],
    pub(super) sigma: f64,
}

impl Run<'_> {
    /// [`Self::fold_with`] by the quantiser `q` (the plain kernels' `BlockKernels::fold`).
    #[inline(always)]
    pub(super) fn fold(&self, q: Quantiser, folded: &mut [f64], peak: &mut [f64; LANES]) {
        use super::round_half_away;
        match q {
            Quantiser::None => self.fold_with(folded, peak, |v| v),
            Quantiser::Inverse { step, inverse } => {
                self.fold_with(folded, peak, |v| round_half_away(v * inverse) * step)
            }
            Quantiser::Divide { step } => {
                self.fold_with(folded, peak, |v| round_half_away(v / step) * step)
            }
        }
    }

    /// Adds each sample `quantise(σ z + s (+ m))` (in that order, the block path's) to `folded`
    /// and its magnitude before quantising to `peak` (lane by lane). Each step of [`LANES`]
    /// samples is three loops of the same operation on every lane, which the compiler turns into
    /// vector instructions (one loop doing all three per sample stayed scalar).
    #[inline(always)]
    fn fold_with(
        &self,
        folded: &mut [f64],
        peak: &mut [f64; LANES],
        quantise: impl Fn(f64) -> f64,
    ) {
        let len = folded.len();
        let whole = len - len % LANES;
        for at in (0..whole).step_by(LANES) {
            let s = &self.fit[at..at + LANES];
            let z = &self.z[at..at + LANES];
            let mut v = [0.0; LANES];
            for ((v, s), z) in v.iter_mut().zip(s).zip(z) {
                *v = self.sigma.mul_add(*z, *s);
            }
            if let Some(m) = self.mains {
                for (v, m) in v.iter_mut().zip(&m[at..at + LANES]) {
                    *v += m;
                }
            }
            for (p, v) in peak.iter_mut().zip(&v) {
                *p = p.max(v.abs());
            }
            for (f, v) in folded[at..at + LANES].iter_mut().zip(&v) {
                *f += quantise(*v);
            }
        }
        for i in whole..len {
            let mut v = self.sigma.mul_add(self.z[i], self.fit[i]);
            if let Some(m) = self.mains {
                v += m[i];
            }
            peak[0] = peak[0].max(v.abs());
            folded[i] += quantise(v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_period_of_round_frequencies_is_the_least_whole_number_of_cycles() {
        assert_eq!(samples_per_period(1000.0, 100_000.0, 5000), Some(100));
        assert_eq!(samples_per_period(1100.0, 100_000.0, 5000), Some(1000));
        assert_eq!(samples_per_period(50.0, 100_000.0, 5000), Some(2000));
        assert_eq!(samples_per_period(150.0, 100_000.0, 5000), Some(2000));
        assert_eq!(samples_per_period(50.0, 48_000.0, 5000), Some(960));
        // 1234.5 Hz at 100 kHz repeats after 200 000 samples; 50.3 Hz after 1 000 000.
        assert_eq!(samples_per_period(1234.5, 100_000.0, 5000), None);
        assert_eq!(samples_per_period(50.3, 100_000.0, 5000), None);
        // 1000 (1 + 1e-12) Hz drifts by 1e-10 cycles a period: not periodic to rounding.
        assert_eq!(
            samples_per_period(1000.0 * (1.0 + 1e-12), 100_000.0, 5000),
            None
        );
        let fdm: Vec<f64> = (0..8).map(|i| 1000.0 + 100.0 * i as f64).collect();
        assert_eq!(common_period(&fdm, 100_000.0, 2500), Some(1000));
        assert_eq!(common_period(&fdm, 100_000.0, 999), None);
        assert_eq!(
            common_period(&[50.0, 100.0, 150.0], 100_000.0, 2500),
            Some(2000)
        );
        assert_eq!(common_period(&[1000.0, 1234.5], 100_000.0, 2500), None);
    }
}
