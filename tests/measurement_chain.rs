//! The measurement chain (docs/MODEL.md "Beyond the paper"): the demodulator's exactness, its
//! white-noise limit σ√(2/N) (the paper's AWGN model), quantisation and mains, frequency checks,
//! clipping, and per-coil frequencies.

use emtsim::experiments::accuracy_protocol::{AccuracyProtocol, ProtocolConfig};
use emtsim::sim::measurement_chain::{Electronics, MeasurementChain, Multiplexing};
use emtsim::sim::measurement_simulator::{CHAIN_NOISE, Measured, MeasurementSimulator};
use emtsim::sim::presets::preset;
use emtsim::sim::{ForwardModel, Layout, NoiseModel, Pose};

/// 50 kHz, 500 samples (100 Hz bins, 100 updates/s), 8 coils at 1000…1700 Hz (10…17 cycles).
fn fdm_layout(density: f64) -> Layout {
    let mut l = preset("b").unwrap();
    for (i, c) in l.coils.iter_mut().enumerate() {
        c.frequency_hz = Some(1000.0 + 100.0 * i as f64);
    }
    l.electronics = Some(Electronics {
        sample_rate_hz: 50_000.0,
        window_samples: 500,
        noise_density_v_per_sqrt_hz: density,
        adc_bits: None,
        adc_range_v: None,
        mains_hz: None,
        mains_amplitude_v: 0.0,
    });
    l
}

fn pose() -> Pose {
    Pose::from_mm_deg(30.0, -40.0, 200.0, 20.0, 60.0)
}

/// Clean in-phase and quadrature amplitudes of eight coils (V).
fn clean_amplitudes() -> (Vec<f64>, Vec<f64>) {
    let u = (0..8).map(|i| 0.01 * (i as f64 - 3.5)).collect();
    let q = (0..8).map(|i| 0.003 * (i as f64 * 0.7).sin()).collect();
    (u, q)
}

/// One window of `chain` over the clean amplitudes, with noise stream (`seed`, `index`): by
/// `apply_sampled` (`sampled`) or by `apply`.
fn demodulate(
    chain: &MeasurementChain,
    sampled: bool,
    seed: u64,
    index: u64,
) -> (Vec<f64>, Vec<f64>) {
    let (mut u, mut q) = clean_amplitudes();
    let mut rng = NoiseModel::stream(seed, index);
    let mut sc = Default::default();
    if sampled {
        chain
            .apply_sampled(&mut u, &mut q, &mut rng, &mut sc)
            .unwrap();
    } else {
        chain.apply(&mut u, &mut q, &mut rng, &mut sc).unwrap();
    }
    (u, q)
}

#[test]
fn per_coil_frequency_scales_the_voltage_with_omega() {
    let base = preset("b").unwrap();
    let mut l = base.clone();
    l.coils[2].frequency_hz = Some(2500.0);
    let u0 = ForwardModel::new(&base)
        .unwrap()
        .voltages_vec(&pose())
        .unwrap();
    let u1 = ForwardModel::new(&l)
        .unwrap()
        .voltages_vec(&pose())
        .unwrap();
    for i in 0..8 {
        let k = if i == 2 { 2.5 } else { 1.0 };
        assert!((u1[i] - k * u0[i]).abs() <= 1e-15 * u0[i].abs());
    }
}

#[test]
fn noise_free_chain_demodulates_exactly() {
    // Integer cycles, and a window with non-integer cycles (the joint fit still separates them).
    for (n, warns) in [(500usize, false), (537, true)] {
        let mut l = fdm_layout(0.0);
        l.electronics.as_mut().unwrap().window_samples = n;
        let chain = MeasurementChain::new(&l).unwrap().unwrap();
        assert_eq!(!chain.warnings().is_empty(), warns);
        let (u0, q0) = clean_amplitudes();
        // The sampled window demodulated, and the linear path (exact by construction).
        for sampled in [true, false] {
            let (u, q) = demodulate(&chain, sampled, 1, 0);
            for i in 0..8 {
                assert!((u[i] - u0[i]).abs() < 1e-14, "{n}: {} {}", u[i], u0[i]);
                assert!((q[i] - q0[i]).abs() < 1e-14, "{n}: {} {}", q[i], q0[i]);
            }
        }
    }
}

/// The covariance of the 16 demodulated deviations from `draws` windows of one path.
fn chain_covariance(chain: &MeasurementChain, sampled: bool, seed: u64, draws: u64) -> Vec<f64> {
    let (u0, q0) = clean_amplitudes();
    let mut sum = [0.0; 16];
    let mut sum2 = vec![0.0; 256];
    for k in 0..draws {
        let (u, q) = demodulate(chain, sampled, seed, k);
        let d: Vec<f64> = (0..8)
            .map(|i| u[i] - u0[i])
            .chain((0..8).map(|i| q[i] - q0[i]))
            .collect();
        for a in 0..16 {
            sum[a] += d[a];
            for b in 0..16 {
                sum2[a * 16 + b] += d[a] * d[b];
            }
        }
    }
    let n = draws as f64;
    (0..256)
        .map(|ab| sum2[ab] / n - sum[ab / 16] * sum[ab % 16] / (n * n))
        .collect()
}

/// Without an ADC, `apply` draws the fitted noise and mains directly (the linear path); it must
/// have the distribution of the sampled window. 3000 windows of each path, in a window with
/// non-integer cycles (correlated amplitudes) with mains: a variance estimate's relative SE is
/// √(2/3000) = 2.6 %, the ratio of two about 3.7 %, so 15 % is 4 SE; a correlation's SE is about
/// 1/√3000 = 1.8 %, the difference of two 2.6 %, so 0.11 is 4 SE.
#[test]
fn the_linear_chain_path_has_the_sampled_windows_distribution() {
    let mut l = fdm_layout(2e-7);
    let e = l.electronics.as_mut().unwrap();
    e.window_samples = 537;
    e.mains_hz = Some(50.0);
    e.mains_amplitude_v = 2e-4;
    let chain = MeasurementChain::new(&l).unwrap().unwrap();
    let sampled = chain_covariance(&chain, true, 11, 3000);
    let linear = chain_covariance(&chain, false, 12, 3000);
    for a in 0..16 {
        let ratio = linear[a * 17] / sampled[a * 17];
        assert!((ratio - 1.0).abs() < 0.15, "variance {a}: ratio {ratio}");
        for b in 0..a {
            let corr = |c: &[f64]| c[a * 16 + b] / (c[a * 17] * c[b * 17]).sqrt();
            let (cs, cl) = (corr(&sampled), corr(&linear));
            assert!((cs - cl).abs() < 0.11, "correlation {a},{b}: {cs} vs {cl}");
        }
    }
}

#[test]
fn white_noise_limit_is_sigma_root_two_over_n() {
    let density = 1e-7;
    let l = fdm_layout(density);
    let sim = MeasurementSimulator::new(&l, CHAIN_NOISE, 3).unwrap();
    let chain = sim.chain().unwrap();
    assert_eq!(chain.multiplexing(), Multiplexing::Frequency);
    assert_eq!(chain.update_rate_hz(), 100.0);
    let sigma_sample = density * (25_000.0f64).sqrt();
    let predicted = sigma_sample * (2.0 / 500.0f64).sqrt();
    assert!((chain.amplitude_sigma_v() - predicted).abs() < 1e-12 * predicted);
    // Empirical: 4000 windows; the SD of an SD estimate is σ/√(2n) = 1.1 %, so 5 % is 4.5 SE.
    let p = pose();
    let mut clean = Measured::zeros(8);
    sim.clean(&p, &mut clean).unwrap();
    let mut m = Measured::zeros(8);
    let draws = 4000;
    let mut sum2 = [0.0f64; 16];
    let mut sum = [0.0f64; 16];
    for k in 0..draws {
        sim.measure(&p, k, &mut m).unwrap();
        for i in 0..8 {
            let (du, dq) = (m.in_phase[i] - clean.in_phase[i], m.quadrature[i]);
            sum[i] += du;
            sum2[i] += du * du;
            sum[8 + i] += dq;
            sum2[8 + i] += dq * dq;
        }
    }
    for c in 0..16 {
        let sd = (sum2[c] / draws as f64).sqrt();
        assert!(
            (sd / predicted - 1.0).abs() < 0.05,
            "channel {c}: sd {sd} vs {predicted}"
        );
        let mean = sum[c] / draws as f64;
        assert!(
            mean.abs() < 4.0 * predicted / (draws as f64).sqrt(),
            "bias {mean}"
        );
    }
}

fn protocol_jitter(layout: &Layout, noise: NoiseModel, seed: u64) -> f64 {
    let config = ProtocolConfig {
        samples: 40,
        ..ProtocolConfig::standard()
    };
    let sim = MeasurementSimulator::new(layout, noise, seed).unwrap();
    let r = AccuracyProtocol::new(layout, sim, config)
        .unwrap()
        .finish()
        .unwrap();
    assert_eq!(r.failed(), 0);
    r.per_position_mm(|p| p.jitter_m).0
}

/// The chain's white noise gives the jitter of the AWGN model at σ = σ_sample √(2/N): two
/// independent runs (different seeds) of 125 positions × 40 samples; the mean jitter's relative
/// standard error is below 1 %, so they agree within 4 %.
#[test]
fn white_noise_chain_jitter_equals_the_awgn_model() {
    let l = fdm_layout(4.5e-8);
    let sim = MeasurementSimulator::new(&l, CHAIN_NOISE, 1).unwrap();
    let sigma = sim.amplitude_sigma_v();
    let chain = protocol_jitter(&l, CHAIN_NOISE, 1);
    let mut plain = l.clone();
    plain.electronics = None;
    let awgn = protocol_jitter(&plain, NoiseModel::Dbw(20.0 * sigma.log10()), 2);
    assert!(
        (chain / awgn - 1.0).abs() < 0.04,
        "chain {chain} mm, AWGN {awgn} mm"
    );

    // Quantisation: an 18-bit ADC over ±4 V (step 30.5 µV, about 4 σ_sample = 7.1 µV) adds
    // step²/12 of noise per sample, about 1.5 × the white noise's power.
    let mut q = l.clone();
    let e = q.electronics.as_mut().unwrap();
    e.adc_bits = Some(18);
    e.adc_range_v = Some(4.0);
    let quantised = protocol_jitter(&q, CHAIN_NOISE, 1);
    assert!(quantised > 1.2 * chain, "quantised {quantised} vs {chain}");

    // Mains at 50 Hz (half a cycle in the 10 ms window, so it leaks into every bin).
    let mut m = l.clone();
    let e = m.electronics.as_mut().unwrap();
    e.mains_hz = Some(50.0);
    e.mains_amplitude_v = 1e-3;
    let mains = protocol_jitter(&m, CHAIN_NOISE, 1);
    assert!(mains > 1.5 * chain, "mains {mains} vs {chain}");
}

#[test]
fn frequency_plans_that_do_not_separate_are_errors_or_warnings() {
    // Closer than 1/window (100 Hz): an error naming both coils.
    let mut l = fdm_layout(1e-8);
    l.coils[5].frequency_hz = Some(1450.0);
    l.coils[4].frequency_hz = Some(1400.0);
    let e = MeasurementChain::new(&l).unwrap_err().to_string();
    assert!(
        e.contains("coils 5 and 6") && e.contains("closer than 1/window"),
        "{e}"
    );
    // Two coils sharing a frequency among distinct ones: an error.
    let mut l = fdm_layout(1e-8);
    l.coils[7].frequency_hz = Some(1000.0);
    let e = MeasurementChain::new(&l).unwrap_err().to_string();
    assert!(e.contains("share a frequency"), "{e}");
    // At or above Nyquist: an error.
    let mut l = fdm_layout(1e-8);
    l.coils[0].frequency_hz = Some(30_000.0);
    assert!(MeasurementChain::new(&l).is_err());
    // Non-integer cycles: a warning, not an error.
    let mut l = fdm_layout(1e-8);
    l.coils[0].frequency_hz = Some(850.5);
    let chain = MeasurementChain::new(&l).unwrap().unwrap();
    assert_eq!(chain.warnings().len(), 1, "{:?}", chain.warnings());
    assert!(chain.amplitude_sigma_v() >= 1e-8 * 25_000f64.sqrt() * (2.0 / 500.0f64).sqrt());
    // All coils at one frequency: time multiplexing, eight windows per update.
    let mut l = fdm_layout(1e-8);
    l.coils.iter_mut().for_each(|c| c.frequency_hz = None);
    let chain = MeasurementChain::new(&l).unwrap().unwrap();
    assert_eq!(chain.multiplexing(), Multiplexing::Time);
    assert_eq!(chain.update_rate_hz(), 100.0 / 8.0);
}

#[test]
fn adc_clipping_is_an_error() {
    let mut l = fdm_layout(1e-8);
    let e = l.electronics.as_mut().unwrap();
    e.adc_bits = Some(16);
    e.adc_range_v = Some(1e-4);
    let sim = MeasurementSimulator::new(&l, CHAIN_NOISE, 1).unwrap();
    let mut m = Measured::zeros(8);
    let err = sim.measure(&pose(), 0, &mut m).unwrap_err().to_string();
    assert!(
        err.contains("adc_range_v") && err.contains("clips"),
        "{err}"
    );
}

/// A layout whose 12-bit ADC over ±`range_v` sees white noise of `sigma_in_steps` steps per sample.
fn adc_layout(sigma_in_steps: f64, range_v: f64) -> Layout {
    let step = 2.0 * range_v / 4096.0;
    // σ = density · √(f_s/2), f_s = 50 kHz.
    let mut l = fdm_layout(sigma_in_steps * step / 25_000f64.sqrt());
    let e = l.electronics.as_mut().unwrap();
    e.adc_bits = Some(12);
    e.adc_range_v = Some(range_v);
    l
}

/// With the noise at one ADC step the quantiser is dithered: `apply` draws the window's fit
/// directly with the noise `σ² + Δ²/12` (measurement_chain.rs, "Dithered ADC fast path"); it
/// must have the sampled window's distribution. 3000 windows of each path: each variance ratio
/// has a relative SE of about 3.7 %, their mean over the 16 amplitudes (uncorrelated for integer
/// cycles) about 0.9 %, so 3.5 % is 4 SE — while leaving out the quantisation's Δ²/12 would move
/// the mean ratio by 8.3 %. The fast path's variances are also checked against the formula.
#[test]
fn the_dithered_adc_fast_path_has_the_sampled_windows_distribution() {
    let l = adc_layout(1.0, 1.0);
    let chain = MeasurementChain::new(&l).unwrap().unwrap();
    let sampled = chain_covariance(&chain, true, 21, 3000);
    let fast = chain_covariance(&chain, false, 22, 3000);
    let mean_ratio = (0..16).map(|a| fast[a * 17] / sampled[a * 17]).sum::<f64>() / 16.0;
    assert!(
        (mean_ratio - 1.0).abs() < 0.035,
        "mean variance ratio {mean_ratio}"
    );
    // For integer cycles (AᵀA)⁻¹ = (2/N) I: each amplitude's variance is (σ² + Δ²/12)·2/N.
    let step = 2.0 / 4096.0;
    let predicted = (step * step + step * step / 12.0) * 2.0 / 500.0;
    let mean_sampled = (0..16).map(|a| sampled[a * 17]).sum::<f64>() / 16.0;
    let r = mean_sampled / predicted;
    assert!(
        (r - 1.0).abs() < 0.035,
        "sampled variance / (σ² + Δ²/12)·2/N = {r}"
    );
}

/// The fast path is only for a dithered quantiser whose window cannot clip: with less noise than
/// a step, or a signal whose peak bound comes near the range, `apply` samples the window —
/// the same numbers as `apply_sampled` from the same stream.
#[test]
fn an_undithered_or_near_range_adc_window_is_sampled() {
    for (sigma_steps, range_v) in [(0.2, 1.0), (1.0, 0.15)] {
        let chain = MeasurementChain::new(&adc_layout(sigma_steps, range_v))
            .unwrap()
            .unwrap();
        assert_eq!(
            demodulate(&chain, false, 5, 3),
            demodulate(&chain, true, 5, 3),
            "σ = {sigma_steps} steps, range {range_v} V"
        );
    }
}
