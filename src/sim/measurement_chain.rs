//! The measurement chain of a tracker (docs/MODEL.md "Beyond the paper", optional `[electronics]`):
//! the sensor signal sampled, digitised and demodulated into one in-phase and one quadrature
//! amplitude per transmitter.
//!
//! Signal, time dependence `e^{jωt}`: `s(t_n) = Σ_i Re(Ũ_i e^{jω_i t_n}) + w_n + mains(t_n)`, so
//! `s = Σ_i (U_i cos ω_i t_n − Q_i sin ω_i t_n) + …`, `t_n = n/f_s`, n = 0…N−1:
//! - `w_n` white Gaussian noise of `σ = density · √(f_s/2)` per sample;
//! - mains: `Σ_{h=1}^{3} (A/h) cos(2π h f_m t_n + φ_h)`, the fundamental and its first two
//!   harmonics at half and a third of its amplitude, with phases `φ_h` drawn uniformly per update
//!   (mains is not synchronous with the window);
//! - optional ADC: `adc_bits` over `±adc_range_v`, mid-tread rounding to the step
//!   `2·range/2^bits`; a sample beyond the range is clipping, an error (never silent).
//!
//! Demodulation is the least-squares fit of a cosine and a sine at every coil frequency over the
//! window, `y = (AᵀA)⁻¹ Aᵀ s` with the table `A` (N × 2K, held by blocks: chain_window.rs) and
//! the precomputed normal matrix; for
//! integer cycles and distinct bins `AᵀA = (N/2) I`, so white noise alone gives each amplitude
//! `σ_amp = σ √(2/N)`, the paper's AWGN model at that σ.
//!
//! Without an ADC the chain is linear in the samples, so its result is exactly the clean
//! amplitudes plus Gaussian noise of covariance `σ² (AᵀA)⁻¹` plus the mains' projection
//! `(AᵀA)⁻¹ Aᵀ T_mains w(φ)`: [`MeasurementChain::apply`] then draws the 2K fitted noises through
//! the Cholesky factor of that covariance and projects the mains through a precomputed 2K × 6
//! matrix (about 1 µs a pose instead of sampling the window, about 60 µs at N = 5000 and 8 coils
//! with mains here, benches/metal.rs), the same distribution as sampling
//! the window (checked in tests/measurement_chain.rs against [`MeasurementChain::apply_sampled`]);
//! with an ADC the quantisation is not linear, and the window is sampled — except where the
//! white noise dithers the quantiser (below).
//!
//! **Dithered ADC fast path.** When the white noise per sample is at least one ADC step
//! (`σ ≥ Δ`), the quantisation error `e_n = Q(x_n) − x_n` of `x_n = s_n + w_n` is, given the clean
//! signal, independent from sample to sample, of mean `O(Δ e^{−2π²σ²/Δ²})` and uncorrelated with
//! `w_n` to the same order, and of variance `Δ²/12` (Widrow's quantisation theorem for a Gaussian
//! input; Widrow & Kollár, *Quantization Noise*, 2008, chs. 4 and 11): at `σ = Δ` these terms are below
//! `3·10⁻⁹` of the moments. The window then fits the clean amplitudes plus noise of covariance
//! `(σ² + Δ²/12)(AᵀA)⁻¹` plus the projected mains, so [`MeasurementChain::apply`] draws them as
//! on the linear path (its higher cumulants are those of a sum over the N samples, Gaussian to
//! `O(1/N)`). Clipping is still decided exactly: the fast path is taken only when the clean
//! signal's peak bound `Σ_k √(U_k² + Q_k²)` plus the mains' `Σ_h A/h` plus `8σ` stays within the
//! range (a sample beyond `8σ` has probability `1.2·10⁻¹⁵`); otherwise the window is sampled. With
//! less noise than a step the quantiser is not dithered (its error follows the signal) and every
//! window is sampled (checked in tests/measurement_chain.rs; cost in benches/metal.rs `chain_*`).
//!
//! Multiplexing: every coil at its own `frequency_hz` is frequency division (FDM, one window for
//! all, update rate `f_s/N`); all coils at one frequency is time division (TDM, one window per
//! coil in turn, update rate `f_s/(N K)`); a mixture is an error. FDM frequencies closer than
//! `1/window = f_s/N` cannot be separated: an error. Frequencies with a non-integer number of
//! cycles in the window still separate (the joint fit accounts for the leakage, at some noise
//! cost): a warning.

use super::chain_window::{WindowInput, WindowScratch, WindowTables};
use super::error::{Result, SimError};
use super::layout::Layout;
use super::xoshiro_lanes::XoshiroLanes;
use super::ziggurat::Ziggurat;
use nalgebra::DMatrix;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// The keys of `[electronics]` (SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct Electronics {
    /// Sampling rate f_s, Hz.
    pub sample_rate_hz: f64,
    /// Samples per window N.
    pub window_samples: usize,
    /// White-noise density at the ADC input, V/√Hz.
    pub noise_density_v_per_sqrt_hz: f64,
    /// ADC resolution (bits); `None`: no quantisation.
    pub adc_bits: Option<u32>,
    /// ADC full scale ±range, V (needed with `adc_bits`).
    pub adc_range_v: Option<f64>,
    /// Mains frequency, Hz; `None`: no mains interference.
    pub mains_hz: Option<f64>,
    /// Mains amplitude at the fundamental, V.
    pub mains_amplitude_v: f64,
}

impl Electronics {
    /// White noise per sample `σ = density · √(f_s/2)`, V.
    pub fn sample_sigma_v(&self) -> f64 {
        self.noise_density_v_per_sqrt_hz * (0.5 * self.sample_rate_hz).sqrt()
    }

    /// The ADC step `2·range/2^bits`, V, if an ADC is modelled.
    pub fn adc_step_v(&self) -> Option<f64> {
        Some(2.0 * self.adc_range_v? / 2f64.powi(self.adc_bits? as i32))
    }

    /// Checks the keys; field names `electronics: key`.
    pub fn validate(&self) -> Result<()> {
        let field = |k: &str| format!("electronics: {k}");
        let positive = |k: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SimError::invalid(
                    field(k),
                    format!("{v} must be a positive number"),
                ))
            }
        };
        positive("sample_rate_hz", self.sample_rate_hz)?;
        if self.window_samples < 2 {
            return Err(SimError::invalid(
                field("window_samples"),
                format!("{} must be at least 2", self.window_samples),
            ));
        }
        if !(self.noise_density_v_per_sqrt_hz.is_finite()
            && self.noise_density_v_per_sqrt_hz >= 0.0)
        {
            return Err(SimError::invalid(
                field("noise_density_v_per_sqrt_hz"),
                format!("{} must be a number ≥ 0", self.noise_density_v_per_sqrt_hz),
            ));
        }
        match (self.adc_bits, self.adc_range_v) {
            (Some(b), Some(r)) => {
                if !(1..=32).contains(&b) {
                    return Err(SimError::invalid(
                        field("adc_bits"),
                        format!("{b} is outside 1 … 32"),
                    ));
                }
                positive("adc_range_v", r)?;
            }
            (Some(_), None) => {
                return Err(SimError::invalid(
                    field("adc_bits"),
                    "give adc_range_v with adc_bits",
                ));
            }
            (None, Some(_)) => {
                return Err(SimError::invalid(
                    field("adc_range_v"),
                    "give adc_bits with adc_range_v",
                ));
            }
            (None, None) => {}
        }
        if let Some(f) = self.mains_hz {
            positive("mains_hz", f)?;
        }
        if !(self.mains_amplitude_v.is_finite() && self.mains_amplitude_v >= 0.0) {
            return Err(SimError::invalid(
                field("mains_amplitude_v"),
                format!("{} must be a number ≥ 0", self.mains_amplitude_v),
            ));
        }
        Ok(())
    }
}

/// How the coils share the sensor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Multiplexing {
    /// Every coil at its own frequency, one window for all.
    Frequency,
    /// All coils at one frequency, one window per coil.
    Time,
}

/// A prepared chain: tables, normal matrix, mode.
#[derive(Clone, Debug)]
pub struct MeasurementChain {
    electronics: Electronics,
    mode: Multiplexing,
    n_coils: usize,
    /// Number of fitted frequencies (K in FDM, 1 in TDM).
    bins: usize,
    /// The sampled window's tables: the fitted frequencies' and the mains harmonics' cosines and
    /// sines by blocks (chain_window.rs).
    tables: WindowTables,
    /// `(AᵀA)⁻¹` (2·bins × 2·bins, row-major).
    normal_inverse: Vec<f64>,
    /// Whether the mains are modelled (a frequency and an amplitude above zero).
    has_mains: bool,
    /// Lower Cholesky factor of `σ² (AᵀA)⁻¹` (2·bins × 2·bins, row-major): the fitted white
    /// noise of the linear path.
    noise_factor: Vec<f64>,
    /// `(AᵀA)⁻¹ Aᵀ T_mains` (2·bins × 6, row-major), if mains: the fitted mains of the linear path.
    mains_projection: Option<Vec<f64>>,
    /// With an ADC dithered by the white noise (`σ ≥ Δ`): `noise_factor` scaled by
    /// `√(1 + Δ²/(12σ²))`, the factor of `(σ² + Δ²/12)(AᵀA)⁻¹` (module documentation).
    dithered_factor: Option<Vec<f64>>,
    warnings: Vec<String>,
    amplitude_sigma_v: f64,
}

/// How the chain makes a window's amplitudes, which sets what a window costs
/// ([`MeasurementChain::window_path`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WindowPath {
    /// From the clean amplitudes and the fitted noise's covariance, no samples drawn (no ADC,
    /// or one dithered by the white noise whose window cannot clip): about a microsecond.
    Linear,
    /// Every sample drawn and quantised; the fitted frequencies (and the mains) repeat within
    /// half the window, so the signal is made over one period of `period_samples` samples and
    /// the rounded samples are folded onto it (about 8 multiply–adds a sample).
    SampledPeriodic {
        /// Samples of one common period of the fitted frequencies.
        period_samples: usize,
    },
    /// Every sample drawn and quantised, the signal made and projected by blocks over the whole
    /// window (about 38 multiply–adds a sample for 8 coils: some four times the periodic path).
    SampledBlocks,
}

/// Scratch buffers of one evaluation.
#[derive(Clone, Debug, Default)]
pub struct ChainScratch {
    window: WindowScratch,
    /// The generator's words of a window's normals ([`Ziggurat::fill`]).
    words: Vec<u64>,
    coef: Vec<f64>,
    proj: Vec<f64>,
}

impl MeasurementChain {
    /// The chain of `layout.electronics` for the coil frequencies of `layout`; `None` without
    /// `[electronics]`. Errors for mixed multiplexing, frequencies at or above f_s/2, or FDM
    /// frequencies closer than `f_s/N`; [`warnings`](Self::warnings) lists non-integer cycles.
    pub fn new(layout: &Layout) -> Result<Option<Self>> {
        let Some(e) = layout.electronics.clone() else {
            return Ok(None);
        };
        e.validate()?;
        let n = e.window_samples;
        let fs = e.sample_rate_hz;
        let k = layout.coils.len();
        let freqs: Vec<f64> = (0..k).map(|i| layout.coil_frequency_hz(i)).collect();
        for (i, &f) in freqs.iter().enumerate() {
            if f >= 0.5 * fs {
                return Err(SimError::invalid(
                    format!("coil {}: frequency_hz", i + 1),
                    format!(
                        "{f} Hz is at or above half the sample rate ({} Hz)",
                        0.5 * fs
                    ),
                ));
            }
        }
        let all_equal = freqs.iter().all(|&f| f == freqs[0]);
        let mode = if all_equal && k > 1 {
            Multiplexing::Time
        } else {
            Multiplexing::Frequency
        };
        let resolution = fs / n as f64;
        if mode == Multiplexing::Frequency {
            for i in 0..k {
                for j in i + 1..k {
                    if (freqs[i] - freqs[j]).abs() < resolution * (1.0 - 1e-9) {
                        let what = if freqs[i] == freqs[j] {
                            "share a frequency: give every coil its own frequency_hz (frequency multiplexing) or none (time multiplexing)".to_string()
                        } else {
                            format!(
                                "are {} Hz apart, closer than 1/window = {resolution} Hz: the fit cannot separate them",
                                (freqs[i] - freqs[j]).abs()
                            )
                        };
                        return Err(SimError::invalid(
                            format!("coil {}: frequency_hz", j + 1),
                            format!("coils {} and {} {what}", i + 1, j + 1),
                        ));
                    }
                }
            }
        }
        let fitted: Vec<f64> = match mode {
            Multiplexing::Frequency => freqs.clone(),
            Multiplexing::Time => vec![freqs[0]],
        };
        let mut warnings = Vec::new();
        for (i, &f) in fitted.iter().enumerate() {
            let cycles = f * n as f64 / fs;
            if (cycles - cycles.round()).abs() > 1e-6 {
                let who = match mode {
                    Multiplexing::Frequency => format!("coil {}", i + 1),
                    Multiplexing::Time => "the coils".into(),
                };
                warnings.push(format!(
                    "{who}: {f} Hz makes {cycles:.4} cycles in the {n}-sample window, not an integer: \
                     the fit separates the frequencies but its amplitudes are noisier than σ√(2/N)"
                ));
            }
        }
        let bins = fitted.len();
        let m = 2 * bins;
        let mut basis = vec![0.0; n * m];
        for s in 0..n {
            let t = s as f64 / fs;
            for (b, &f) in fitted.iter().enumerate() {
                let (sn, cs) = (2.0 * PI * f * t).sin_cos();
                basis[s * m + 2 * b] = cs;
                basis[s * m + 2 * b + 1] = sn;
            }
        }
        let a = DMatrix::from_row_slice(n, m, &basis);
        let normal = a.transpose() * &a;
        let inverse = normal.clone().cholesky().map(|c| c.inverse()).ok_or_else(|| {
            SimError::invalid(
                "electronics: window_samples",
                "the coil frequencies cannot be fitted over this window (singular normal matrix)",
            )
        })?;
        let normal_inverse: Vec<f64> = (0..m)
            .flat_map(|r| (0..m).map(move |c| (r, c)))
            .map(|(r, c)| inverse[(r, c)])
            .collect();
        let mains = e.mains_hz.filter(|_| e.mains_amplitude_v > 0.0).map(|fm| {
            let mut t6 = vec![0.0; n * 6];
            for s in 0..n {
                let t = s as f64 / fs;
                for h in 0..3 {
                    let (sn, cs) = (2.0 * PI * (h + 1) as f64 * fm * t).sin_cos();
                    t6[s * 6 + 2 * h] = cs;
                    t6[s * 6 + 2 * h + 1] = sn;
                }
            }
            t6
        });
        let mains_hz = e.mains_hz.filter(|_| e.mains_amplitude_v > 0.0);
        let tables = WindowTables::new(&fitted, mains_hz, fs, n);
        let sigma = e.sample_sigma_v();
        let noise_factor = if sigma > 0.0 {
            let cov = &inverse * (sigma * sigma);
            let l = cov.cholesky().map(|c| c.l()).ok_or_else(|| {
                SimError::invalid(
                    "electronics: window_samples",
                    "the fitted noise covariance is not positive definite",
                )
            })?;
            (0..m)
                .flat_map(|r| (0..m).map(move |c| (r, c)))
                .map(|(r, c)| l[(r, c)])
                .collect()
        } else {
            vec![0.0; m * m]
        };
        let mains_projection = mains.as_ref().map(|t6| {
            let t = DMatrix::from_row_slice(n, 6, t6);
            let p = &inverse * (a.transpose() * t);
            (0..m)
                .flat_map(|r| (0..6).map(move |c| (r, c)))
                .map(|(r, c)| p[(r, c)])
                .collect()
        });
        let worst = (0..bins)
            .map(|b| normal_inverse[2 * b * m + 2 * b])
            .fold(0.0f64, f64::max);
        let dithered_factor = e.adc_step_v().filter(|&step| sigma >= step).map(|step| {
            let scale = (1.0 + step * step / (12.0 * sigma * sigma)).sqrt();
            noise_factor.iter().map(|l| l * scale).collect()
        });
        Ok(Some(Self {
            amplitude_sigma_v: sigma * worst.sqrt(),
            electronics: e,
            mode,
            n_coils: k,
            bins,
            tables,
            normal_inverse,
            has_mains: mains_hz.is_some(),
            noise_factor,
            mains_projection,
            dithered_factor,
            warnings,
        }))
    }

    /// The electronics.
    pub fn electronics(&self) -> &Electronics {
        &self.electronics
    }

    /// Frequency or time multiplexing.
    pub fn multiplexing(&self) -> Multiplexing {
        self.mode
    }

    /// What the chain's frequencies cost (non-integer cycles), one line each.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// How a window is made ([`WindowPath`]): linear without an ADC or with a dithered one,
    /// sampled otherwise, by periods when the fitted frequencies repeat within half the window.
    pub fn window_path(&self) -> WindowPath {
        match (self.electronics.adc_step_v(), &self.dithered_factor) {
            (None, _) | (Some(_), Some(_)) => WindowPath::Linear,
            (Some(_), None) => match self.tables.period() {
                Some(period_samples) => WindowPath::SampledPeriodic { period_samples },
                None => WindowPath::SampledBlocks,
            },
        }
    }

    /// Updates (complete sets of K amplitudes) per second: `f_s/N` (FDM) or `f_s/(N K)` (TDM).
    pub fn update_rate_hz(&self) -> f64 {
        let windows = match self.mode {
            Multiplexing::Frequency => 1,
            Multiplexing::Time => self.n_coils,
        };
        self.electronics.sample_rate_hz / (self.electronics.window_samples * windows) as f64
    }

    /// The white-noise prediction of each amplitude's standard deviation, V:
    /// `σ √((AᵀA)⁻¹_kk)`, the largest over the coils; `σ √(2/N)` for integer cycles.
    pub fn amplitude_sigma_v(&self) -> f64 {
        self.amplitude_sigma_v
    }

    /// A noise scale for the solver's convergence test, V: the white-noise σ_amp with the ADC's
    /// quantisation (`step²/12` per sample) and the mains power (`Σ A_h²/2`) spread like white
    /// noise over the window.
    pub fn solver_sigma_v(&self) -> f64 {
        let n = self.electronics.window_samples as f64;
        let q = self.electronics.adc_step_v().map_or(0.0, |s| s * s / 12.0);
        let a = self.electronics.mains_amplitude_v;
        let mains = if self.has_mains {
            0.5 * a * a * (1.0 + 0.25 + 1.0 / 9.0)
        } else {
            0.0
        };
        (self.amplitude_sigma_v.powi(2) + (q + mains) * 2.0 / n).sqrt()
    }

    /// The chain's measurement of the clean amplitudes `in_phase`, `quadrature`, in place, with
    /// noise drawn from `rng`: the linear path without an ADC or with a dithered one whose window
    /// cannot clip, the sampled window otherwise (see the module documentation). Errors when a
    /// sample clips the ADC.
    pub fn apply(
        &self,
        in_phase: &mut [f64],
        quadrature: &mut [f64],
        rng: &mut impl Rng,
        scratch: &mut ChainScratch,
    ) -> Result<()> {
        let factor = match (self.electronics.adc_step_v(), &self.dithered_factor) {
            (None, _) => &self.noise_factor,
            (Some(_), Some(f)) => f,
            (Some(_), None) => return self.apply_sampled(in_phase, quadrature, rng, scratch),
        };
        self.each_window(in_phase, quadrature, |u, q| {
            if self.electronics.adc_step_v().is_some() && !self.cannot_clip(u, q) {
                return self.window(u, q, rng, scratch);
            }
            self.window_linear(u, q, factor, rng, scratch);
            Ok(())
        })
    }

    /// Whether no sample of a window with these clean amplitudes can reach the ADC range: the
    /// signal's peak bound `Σ √(U² + Q²)`, the mains' `Σ A/h` and `8σ` of white noise within it.
    fn cannot_clip(&self, in_phase: &[f64], quadrature: &[f64]) -> bool {
        let e = &self.electronics;
        let Some(range) = e.adc_range_v else {
            return true;
        };
        let signal: f64 = in_phase
            .iter()
            .zip(quadrature)
            .map(|(u, q)| u.hypot(*q))
            .sum();
        let mains = if self.has_mains {
            e.mains_amplitude_v * (1.0 + 0.5 + 1.0 / 3.0)
        } else {
            0.0
        };
        signal + mains + 8.0 * e.sample_sigma_v() <= range
    }

    /// [`Self::apply`] by sampling every window and demodulating it, whatever the chain (the path
    /// with an ADC; public so that tests and benchmarks can compare it with the linear path).
    pub fn apply_sampled(
        &self,
        in_phase: &mut [f64],
        quadrature: &mut [f64],
        rng: &mut impl Rng,
        scratch: &mut ChainScratch,
    ) -> Result<()> {
        self.each_window(in_phase, quadrature, |u, q| self.window(u, q, rng, scratch))
    }

    /// Calls `f` on the amplitudes of each window: all of them (FDM) or one coil at a time (TDM).
    fn each_window(
        &self,
        in_phase: &mut [f64],
        quadrature: &mut [f64],
        mut f: impl FnMut(&mut [f64], &mut [f64]) -> Result<()>,
    ) -> Result<()> {
        match self.mode {
            Multiplexing::Frequency => f(in_phase, quadrature),
            Multiplexing::Time => {
                for i in 0..self.n_coils {
                    f(&mut in_phase[i..i + 1], &mut quadrature[i..i + 1])?;
                }
                Ok(())
            }
        }
    }

    /// The mains weights of one window: per harmonic h, `(A/h) cos φ_h` and `−(A/h) sin φ_h` with
    /// `φ_h` uniform, so that the mains signal is `T_mains · w`.
    fn mains_weights(&self, rng: &mut impl Rng) -> [f64; 6] {
        let a = self.electronics.mains_amplitude_v;
        let mut w = [0.0; 6];
        for h in 0..3 {
            let phase: f64 = rng.random_range(0.0..2.0 * PI);
            let (sp, cp) = phase.sin_cos();
            let amp = a / (h + 1) as f64;
            w[2 * h] = amp * cp;
            w[2 * h + 1] = -amp * sp;
        }
        w
    }

    /// One window by the linear path: the fitted coefficients are the clean ones plus
    /// `L z` (z standard normal, `L` = `factor`: `L Lᵀ = σ² (AᵀA)⁻¹`, or with the dithered
    /// quantiser's `Δ²/12` added to σ²) plus the projected mains.
    fn window_linear(
        &self,
        in_phase: &mut [f64],
        quadrature: &mut [f64],
        factor: &[f64],
        rng: &mut impl Rng,
        sc: &mut ChainScratch,
    ) {
        let m = 2 * self.bins;
        sc.proj.clear();
        sc.proj
            .extend((0..m).map(|_| -> f64 { StandardNormal.sample(&mut *rng) }));
        sc.coef.clear();
        for (u, q) in in_phase.iter().zip(quadrature.iter()) {
            sc.coef.push(*u);
            sc.coef.push(-*q);
        }
        for (r, c) in sc.coef.iter_mut().enumerate() {
            let row = &factor[r * m..r * m + r + 1];
            *c += row.iter().zip(&sc.proj).map(|(l, z)| l * z).sum::<f64>();
        }
        if let Some(p) = &self.mains_projection {
            let w = self.mains_weights(rng);
            for (r, c) in sc.coef.iter_mut().enumerate() {
                *c += p[r * 6..r * 6 + 6]
                    .iter()
                    .zip(&w)
                    .map(|(a, b)| a * b)
                    .sum::<f64>();
            }
        }
        for (b, (u, q)) in in_phase.iter_mut().zip(quadrature.iter_mut()).enumerate() {
            *u = sc.coef[2 * b];
            *q = -sc.coef[2 * b + 1];
        }
    }

    /// One window of the `bins` amplitudes in `in_phase`, `quadrature`.
    fn window(
        &self,
        in_phase: &mut [f64],
        quadrature: &mut [f64],
        rng: &mut impl Rng,
        sc: &mut ChainScratch,
    ) -> Result<()> {
        let e = &self.electronics;
        let n = e.window_samples;
        let m = 2 * self.bins;
        sc.coef.clear();
        for (u, q) in in_phase.iter().zip(quadrature.iter()) {
            sc.coef.push(*u);
            sc.coef.push(-*q);
        }
        // The white noise, one z a sample in sample order: the ziggurat (ziggurat.rs) over the
        // words of eight xoshiro256++ lanes seeded from the stream (xoshiro_lanes.rs), its slow
        // paths' words from the stream; then the mains weights from the stream. The samples are
        // then made, quantised and projected (chain_window.rs).
        let normals = &mut sc.window.normals;
        // Every variate and word is overwritten (and the padding set by the window).
        normals.resize(n, 0.0);
        sc.words.resize(n, 0);
        XoshiroLanes::from_rng(rng).fill(&mut sc.words);
        Ziggurat::tables().fill_from_words(rng, &sc.words, normals);
        let w = self.has_mains.then(|| self.mains_weights(rng));
        sc.proj.clear();
        sc.proj.resize(m, 0.0);
        let step = e.adc_step_v();
        let input = WindowInput {
            coef: &sc.coef,
            mains: w.as_ref(),
            sigma: e.sample_sigma_v(),
            step,
        };
        let peak = self.tables.window(input, &mut sc.window, &mut sc.proj);
        if let (Some(_), Some(range)) = (step, e.adc_range_v)
            && peak > range
        {
            return Err(SimError::invalid(
                "electronics: adc_range_v",
                format!(
                    "the sensor signal reaches {peak:.6e} V, beyond the ADC range ±{range} V: it clips"
                ),
            ));
        }
        for (b, (u, q)) in in_phase.iter_mut().zip(quadrature.iter_mut()).enumerate() {
            let row_c = &self.normal_inverse[2 * b * m..(2 * b + 1) * m];
            let row_s = &self.normal_inverse[(2 * b + 1) * m..(2 * b + 2) * m];
            *u = row_c.iter().zip(&sc.proj).map(|(a, p)| a * p).sum();
            *q = -row_s.iter().zip(&sc.proj).map(|(a, p)| a * p).sum::<f64>();
        }
        Ok(())
    }
}

/// `x.round()` (to the nearest integer, halves away from zero) without a call to libm's `round`,
/// which baseline x86-64 has no instruction for: adding and subtracting 2⁵² rounds `|x| < 2⁵²`
/// to the nearest integer with halves to even, exactly; a half rounded down to even is then moved
/// up. Larger `|x|` are integers already. Selects rather than branches (speed): the loop over a
/// block's samples (chain_window.rs) stays vectorised.
#[inline]
pub(super) fn round_half_away(x: f64) -> f64 {
    const TWO52: f64 = 4_503_599_627_370_496.0;
    let a = x.abs();
    let r = (a + TWO52) - TWO52;
    let r = if r - a == -0.5 { r + 1.0 } else { r };
    let r = if a >= TWO52 { a } else { r };
    r.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::round_half_away;

    #[test]
    fn round_half_away_equals_round() {
        let mut v = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
        ];
        v.extend([
            4503599627370495.5,
            -4503599627370495.5,
            4503599627370497.0,
            1e300,
            -7.5e15,
        ]);
        let mut x = 0.123_f64;
        for _ in 0..10_000 {
            x = (x * 3.7 + 0.61).fract();
            v.push((x - 0.5) * 1e4);
            v.push((x * 2e4).round() + 0.5);
        }
        for &x in &v {
            assert_eq!(round_half_away(x).to_bits(), x.round().to_bits(), "{x}");
        }
    }
}
