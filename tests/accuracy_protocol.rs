//! The standard accuracy protocol (Hummel et al. 2005) on simulated trackers.

use emtsim::experiments::accuracy_protocol::{AccuracyProtocol, ProtocolConfig};
use emtsim::sim::NoiseModel;
use emtsim::sim::presets::preset;

fn run(
    noise: NoiseModel,
    seed: u64,
    samples: usize,
) -> emtsim::experiments::accuracy_protocol::ProtocolResult {
    let layout = preset("b").unwrap();
    let config = ProtocolConfig {
        samples,
        ..ProtocolConfig::standard()
    };
    AccuracyProtocol::with_noise(&layout, noise, seed, config)
        .unwrap()
        .finish()
        .unwrap()
}

#[test]
fn noise_free_dipole_has_no_jitter_and_exact_distances() {
    let r = run(NoiseModel::None, 1, 3);
    assert_eq!(r.positions.len(), 125);
    assert_eq!(r.distance_errors_m.len(), 3 * 4 * 25);
    assert_eq!(r.rotation_errors_rad.len(), 32);
    assert_eq!(r.failed(), 0);
    // 3 samples at 125 positions and at the 33 poses of the 32 rotation steps.
    assert_eq!(r.solves(), 3 * (125 + 33));
    let (_, jitter_max) = r.per_position_mm(|p| p.jitter_m);
    assert!(jitter_max <= 1e-12, "jitter {jitter_max} mm");
    let d = r.distance_error_mm();
    assert!(d.max_abs <= 1e-6, "distance error {d:?} mm");
    let (_, trueness_max) = r.per_position_mm(|p| p.trueness_m);
    assert!(trueness_max <= 1e-6, "trueness {trueness_max} mm");
    let rot = r.rotation_error_deg();
    assert!(rot.max_abs <= 1e-6, "rotation error {rot:?} deg");
}

/// Jitter is linear in σ = √(noise power): +20 dB of power (×100) gives ×10 jitter. Two seeds, so
/// the two runs are independent; each mean jitter is over 125 positions × 100 samples, whose
/// relative standard error is below 0.5 %, so the ratio is within 3 % (about 5 standard errors).
#[test]
fn jitter_grows_as_the_root_of_the_noise_power() {
    let low = run(NoiseModel::Dbw(-110.0), 1, 100);
    let high = run(NoiseModel::Dbw(-90.0), 2, 100);
    let (jl, _) = low.per_position_mm(|p| p.jitter_m);
    let (jh, _) = high.per_position_mm(|p| p.jitter_m);
    assert!(jl > 0.0);
    let ratio = jh / jl;
    assert!((ratio - 10.0).abs() < 0.3, "jitter ratio {ratio} (want 10)");
    // Precision is the same spread with n − 1: exactly √(n/(n − 1)) times the jitter.
    for p in &high.positions {
        let want = p.jitter_m * (100.0f64 / 99.0).sqrt();
        assert!((p.precision_m - want).abs() <= 1e-12 * want);
    }
    // Trueness (systematic) is much smaller than the jitter at low noise: the mean of 100 samples
    // is about jitter/√100 from the truth.
    let (tl, _) = low.per_position_mm(|p| p.trueness_m);
    assert!(tl < 0.3 * jl, "trueness {tl} vs jitter {jl}");
}

#[test]
fn protocol_json_has_the_documented_keys() {
    let r = run(NoiseModel::Dbw(-100.0), 3, 4);
    let v = r.to_json();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    let mut want = vec![
        "layout",
        "noise_dbw",
        "seed",
        "jitter_mm",
        "distance_error_mm",
        "rotation_error_deg",
        "trueness_mm",
        "precision_mm",
        "positions",
        "samples_per_position",
    ];
    want.sort();
    let mut got = keys.clone();
    got.sort();
    assert_eq!(got, want);
    assert_eq!(v["positions"], 125);
    assert_eq!(v["samples_per_position"], 4);
    assert_eq!(v["noise_dbw"], -100.0);
    for k in ["mean", "sd", "min", "max"] {
        assert!(v["distance_error_mm"][k].is_number());
    }
    for k in ["mean", "sd", "max"] {
        assert!(v["rotation_error_deg"][k].is_number());
    }
}
