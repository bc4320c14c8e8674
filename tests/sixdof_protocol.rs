//! Issue 9 item 2: the Table 3 summary and the protocol's rotation test for 6-DOF sensors.

use assert_cmd::Command;
use emtsim::experiments::accuracy_protocol::ProtocolConfig;
use emtsim::experiments::protocol_rotation6::{rotation_test6, rotation6_poses};
use emtsim::sim::layout_file::load_layout;
use emtsim::sim::pose6_solver::crlb6_at;
use emtsim::sim::sensor_coils::SensorCoilPlacement;
use emtsim::sim::{ForwardModel, Layout, NoiseModel};
use std::path::Path;

const LAYOUT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");

fn json_of(args: &[&str]) -> serde_json::Value {
    let out = Command::cargo_bin("emtsim")
        .unwrap()
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// `table3 --sixdof`'s column b is the 6-DOF accuracy sweep of presets/b-6dof.toml (the same
/// transmitters and sensor), computed by the other command: equal to 1e-12.
#[test]
fn sixdof_table3_column_b_equals_the_6dof_accuracy_of_b() {
    let t = json_of(&["table3", "--sixdof", "--json", "--seed", "2"]);
    let a = json_of(&["accuracy", "--layout", LAYOUT, "--seed", "2", "--json"]);
    for measure in ["position_mm", "rotation_deg", "roll_deg"] {
        for stat in ["mean", "rms", "max", "p95"] {
            let x = t["layouts"]["b"][measure][stat].as_f64().unwrap();
            let y = a[measure][stat].as_f64().unwrap();
            assert!(
                (x - y).abs() <= 1e-12 * y.abs(),
                "{measure} {stat}: {x} vs {y}"
            );
        }
    }
    assert_eq!(t["layouts"].as_object().unwrap().len(), 8);
}

fn layout() -> Layout {
    load_layout(Path::new(LAYOUT)).unwrap()
}

/// Noise-free, every measured step equals the commanded 11.25° (to 1e-9°).
#[test]
fn rotation_test6_noise_free_is_exact() {
    let config = ProtocolConfig {
        samples: 2,
        ..ProtocolConfig::standard()
    };
    let r = rotation_test6(&layout(), NoiseModel::from_dbw(None), 1, 0, &config).unwrap();
    assert_eq!(r.about_z_errors_rad.len(), 32);
    assert_eq!(r.roll_errors_rad.len(), 32);
    for e in r.about_z_errors_rad.iter().chain(&r.roll_errors_rad) {
        assert!(e.to_degrees().abs() < 1e-9, "{e}");
    }
    assert_eq!(r.failed, 0);
}

/// With noise, the step error is, to first order, the difference of two means' rotation errors
/// about the turn axis: its SD is `√((σ_k² + σ_{k+1}²)/N)` with σ_k the Cramér–Rao std of that
/// component ([`crlb6_at`]: world z for the turn about z, the mean axis for the roll). The
/// step errors of 8 seeds (8 × 32 steps), pooled as the mean of their variances, must give an
/// SD within 20 % of the RMS of that prediction (single seeds scatter from 0.66 to 1.29 of it;
/// pooled over 8 about ±8 %).
#[test]
fn rotation_test6_spread_matches_the_crlb() {
    let layout = layout();
    let config = ProtocolConfig {
        samples: 200,
        ..ProtocolConfig::standard()
    };
    let noise = NoiseModel::from_dbw(Some(-100.0));
    let runs: Vec<_> = (1..=8)
        .map(|seed| rotation_test6(&layout, noise, seed, 0, &config).unwrap())
        .collect();
    let model = ForwardModel::new(&Layout {
        sensor_coils: Vec::new(),
        ..layout.clone()
    })
    .unwrap();
    let coils = &layout.sensor_coils;
    let axis = SensorCoilPlacement::mean_axis(coils).unwrap();
    let [about_z, roll] = rotation6_poses(&config, axis);
    for (poses, name) in [(&about_z, "about z"), (&roll, "roll")] {
        let sigma: Vec<f64> = poses
            .iter()
            .map(|p| {
                let c = crlb6_at(&model, coils, p, noise.sigma_v())
                    .unwrap()
                    .unwrap();
                if name == "roll" {
                    c.roll_rad
                } else {
                    c.rotation_rad[2]
                }
            })
            .collect();
        let predicted = (sigma
            .windows(2)
            .map(|w| (w[0] * w[0] + w[1] * w[1]) / config.samples as f64)
            .sum::<f64>()
            / (sigma.len() - 1) as f64)
            .sqrt();
        let var = runs
            .iter()
            .map(|r| {
                let errors = if name == "roll" {
                    &r.roll_errors_rad
                } else {
                    &r.about_z_errors_rad
                };
                let n = errors.len() as f64;
                let mean = errors.iter().sum::<f64>() / n;
                errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1.0)
            })
            .sum::<f64>()
            / runs.len() as f64;
        let sd = var.sqrt();
        assert!(
            (sd / predicted - 1.0).abs() < 0.2,
            "{name}: measured sd {sd}, predicted {predicted}"
        );
    }
}

/// `experiment protocol` with a 6-DOF layout reports the 6-DOF rotation test in its JSON.
#[test]
fn protocol_cli_reports_the_6dof_rotation_test() {
    let v = json_of(&[
        "experiment",
        "protocol",
        "--layout",
        LAYOUT,
        "--samples",
        "5",
        "--json",
    ]);
    assert!(v["rotation6"]["roll_error_deg"]["sd"].as_f64().unwrap() > 0.0);
    assert_eq!(v["rotation6"]["failed"], 0);
}
