//! The noise model: σ from dBW, and the sample statistics of the generator.

use emtsim::sim::NoiseModel;

#[test]
fn minus_100_dbw_is_ten_microvolts() {
    assert!((NoiseModel::Dbw(-100.0).sigma_v() - 1e-5).abs() < 1e-20);
    assert!((NoiseModel::Dbw(-80.0).sigma_v() - 1e-4).abs() < 1e-19);
    assert_eq!(NoiseModel::None.sigma_v(), 0.0);
}

#[test]
fn noise_has_the_stated_mean_and_sigma() {
    // 200 000 draws (25 000 poses × 8 channels). Standard errors: mean σ/√n = 0.0022σ,
    // σ estimate σ/√(2n) = 0.0016σ; tolerances are 5 standard errors.
    let noise = NoiseModel::Dbw(-100.0);
    let mut samples = Vec::new();
    for j in 0..25_000u64 {
        let mut u = [0.0; 8];
        noise.apply_indexed(&mut u, 42, j);
        samples.extend_from_slice(&u);
    }
    let n = samples.len() as f64;
    let mean = samples.iter().sum::<f64>() / n;
    let sd = (samples.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!(mean.abs() < 5.0 * 1e-5 / n.sqrt(), "mean {mean}");
    assert!((sd / 1e-5 - 1.0).abs() < 5.0 / (2.0 * n).sqrt(), "sd {sd}");
    // Channels are independent: correlation of neighbouring channels near 0 (5 SE).
    let pairs = samples.chunks(8).map(|c| c[0] * c[1]).sum::<f64>() / (n / 8.0);
    assert!((pairs / 1e-10).abs() < 5.0 / (n / 8.0).sqrt());
}

#[test]
fn streams_are_repeatable_and_distinct() {
    let noise = NoiseModel::Dbw(-90.0);
    let draw = |seed, j| {
        let mut u = [0.0; 8];
        noise.apply_indexed(&mut u, seed, j);
        u
    };
    assert_eq!(draw(3, 5), draw(3, 5));
    assert_ne!(draw(3, 5), draw(3, 6));
    assert_ne!(draw(3, 5), draw(4, 5));
}
