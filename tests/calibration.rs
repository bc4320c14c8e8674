//! Tests of the transmitter-pose calibration (paper section 2.2, docs/MODEL.md "Calibration").

use assert_cmd::Command;
use emtsim::experiments::calibration::{
    Calibration, CalibrationOptions, coil_errors, table2_shifts,
};
use emtsim::experiments::calibration_experiment::{
    CalibrationExperimentConfig, run_calibration_experiment, sample_indices, scaled_table2,
};
use emtsim::sim::csv_io::{write_poses, write_voltages};
use emtsim::sim::direction::angle_between;
use emtsim::sim::layout_file::{load_layout, save_layout};
use emtsim::sim::presets::preset;
use emtsim::sim::{ForwardModel, Layout, NoiseModel, Pose, TestVolume};

/// Noise-free voltages of `layout` at `poses`.
fn measure(layout: &Layout, poses: &[Pose]) -> Vec<Vec<f64>> {
    let model = ForwardModel::new(layout).unwrap();
    poses
        .iter()
        .map(|p| model.voltages_vec(p).unwrap())
        .collect()
}

/// Calibrates layout b from noise-free data of b + Table 2 × `scale` at the 726 poses and checks
/// every coil against the truth: position within 1e-3 mm, axis within 1e-3°, and the shifts
/// themselves within 1e-3 mm / 1e-3°.
fn recovers_table2(scale: f64) {
    let nominal = preset("b").unwrap();
    let shifts = scaled_table2(scale);
    let truth = nominal.shifted(&shifts);
    let poses = TestVolume::paper().poses;
    let measured = measure(&truth, &poses);
    let cal = Calibration::new(&nominal, &poses, &measured, CalibrationOptions::default())
        .unwrap()
        .with_truth(&truth)
        .run();
    assert!(
        cal.converged(),
        "x{scale}: not converged: {:?}",
        cal.coil_status()
    );
    let calibrated = cal.current_layout();
    for (i, e) in coil_errors(&calibrated, &truth).iter().enumerate() {
        assert!(
            e.position_mm < 1e-3,
            "x{scale} coil {}: position error {} mm",
            i + 1,
            e.position_mm
        );
        assert!(
            e.orientation_deg < 1e-3,
            "x{scale} coil {}: axis error {} deg",
            i + 1,
            e.orientation_deg
        );
    }
    for (i, (est, tru)) in cal.shifts().iter().zip(&shifts).enumerate() {
        for k in 0..3 {
            assert!(
                (est[k] - tru[k]).abs() * 1e3 < 1e-3,
                "x{scale} coil {} shift {k}: {est:?} vs {tru:?}",
                i + 1
            );
        }
        for k in 3..5 {
            assert!(
                (est[k] - tru[k]).abs().to_degrees() < 1e-3,
                "x{scale} coil {} shift {k}: {est:?} vs {tru:?}",
                i + 1
            );
        }
    }
    // The history: record 0 is the nominal layout, one record per iteration after it.
    let h = cal.history();
    assert_eq!(h.len(), cal.iterations() + 1);
    assert_eq!(h[0].iteration, 0);
    let before = coil_errors(&nominal, &truth);
    let sum0: f64 = before.iter().map(|e| e.position_mm).sum();
    assert!((h[0].coil_position_error_sum_mm.unwrap() - sum0).abs() < 1e-12);
    assert!(h.last().unwrap().max_coil_position_error_mm.unwrap() < 1e-3);
    assert!(
        h.last().unwrap().residual_v < 1e-12,
        "residual {}",
        h.last().unwrap().residual_v
    );
}

#[test]
fn recovers_table2_shifts_noise_free_x1() {
    recovers_table2(1.0);
}

#[test]
fn recovers_table2_shifts_noise_free_x10() {
    recovers_table2(10.0);
}

#[test]
fn recovers_table2_shifts_noise_free_x100() {
    recovers_table2(100.0);
}

#[test]
fn table2_is_the_papers_table_in_si_units() {
    let t = table2_shifts();
    assert_eq!(t.len(), 8);
    // Coil 1 and coil 8 of Table 2 (mm and degrees).
    let expect1 = [
        0.1011e-3,
        0.2956e-3,
        -0.2684e-3,
        0.0491f64.to_radians(),
        0.3339f64.to_radians(),
    ];
    let expect8 = [
        -0.2443e-3,
        0.1419e-3,
        0.1636e-3,
        (-0.2074f64).to_radians(),
        (-0.0436f64).to_radians(),
    ];
    for k in 0..5 {
        assert!((t[0][k] - expect1[k]).abs() < 1e-15);
        assert!((t[7][k] - expect8[k]).abs() < 1e-15);
    }
    // The paper draws every shift from ±0.5 mm / ±0.5°.
    for s in &t {
        assert!(s[..3].iter().all(|v| v.abs() <= 0.5e-3));
        assert!(s[3..].iter().all(|v| v.abs() <= 0.5f64.to_radians()));
    }
}

/// The calibration's Jacobian block of each coil against central finite differences of its
/// residuals (built from the nominal layout shifted by ±h in one parameter), and the block-diagonal
/// structure: moving coil k leaves the other channels' residuals unchanged.
#[test]
fn jacobian_matches_finite_differences() {
    let nominal = preset("b").unwrap().shifted(&scaled_table2(10.0));
    let poses: Vec<Pose> = sample_indices(726, 40)
        .into_iter()
        .map(|j| TestVolume::paper().poses[j])
        .collect();
    let measured = measure(&preset("b").unwrap(), &poses);
    let options = CalibrationOptions::default();
    let residuals_of = |layout: &Layout, coil: usize| {
        Calibration::new(layout, &poses, &measured, options)
            .unwrap()
            .residuals_and_jacobian(coil)
            .unwrap()
            .0
    };
    let cal = Calibration::new(&nominal, &poses, &measured, options).unwrap();
    let steps = [1e-6, 1e-6, 1e-6, 1e-6, 1e-6]; // m and rad
    for coil in 0..8 {
        let (_, jac) = cal.residuals_and_jacobian(coil).unwrap();
        for k in 0..5 {
            let mut plus = vec![[0.0; 5]; 8];
            let mut minus = vec![[0.0; 5]; 8];
            plus[coil][k] = steps[k];
            minus[coil][k] = -steps[k];
            let rp = residuals_of(&nominal.shifted(&plus), coil);
            let rm = residuals_of(&nominal.shifted(&minus), coil);
            let scale = jac.iter().map(|r| r[k].abs()).fold(0.0, f64::max);
            for j in 0..poses.len() {
                let fd = (rp[j] - rm[j]) / (2.0 * steps[k]);
                assert!(
                    (fd - jac[j][k]).abs() <= 1e-6 * scale,
                    "coil {} param {k} pose {j}: analytic {} fd {fd}",
                    coil + 1,
                    jac[j][k]
                );
            }
            // Another coil's channel does not see this coil's parameter.
            let other = (coil + 1) % 8;
            let r0 = residuals_of(&nominal, other);
            let r1 = residuals_of(&nominal.shifted(&plus), other);
            assert_eq!(r0, r1, "channel {} depends on coil {}", other + 1, coil + 1);
        }
    }
}

/// With −80 dBW noise the remaining coil errors shrink as the number of poses grows (the paper's
/// Figure 8 sweep, here at ×1 to keep the test fast).
#[test]
fn noisy_errors_shrink_with_more_samples() {
    let errors: Vec<(f64, f64)> = [50, 200, 726]
        .iter()
        .map(|&samples| {
            let cfg = CalibrationExperimentConfig {
                scale: 1.0,
                noise: NoiseModel::Dbw(-80.0),
                samples,
                seed: 7,
            };
            let r = run_calibration_experiment(&preset("b").unwrap(), &cfg).unwrap();
            assert!(r.converged);
            (
                r.max_coil_position_error_mm.after,
                r.max_coil_orientation_error_deg.after,
            )
        })
        .collect();
    for w in errors.windows(2) {
        assert!(w[1].0 < w[0].0, "position errors do not shrink: {errors:?}");
        assert!(
            w[1].1 < w[0].1,
            "orientation errors do not shrink: {errors:?}"
        );
    }
    // From 50 to 726 poses the error falls at least by √(726/50) ≈ 3.8, the rate of averaging.
    assert!(errors[2].0 < errors[0].0 / 3.8, "{errors:?}");
}

/// The calibrated coil errors under noise agree with the noise: each coil's position error is
/// within 5 standard deviations of the least-squares covariance σ² (JᵀJ)⁻¹ (independent truth:
/// the first-order statistics of a least-squares estimate).
#[test]
fn noisy_coil_errors_match_least_squares_covariance() {
    let nominal = preset("b").unwrap();
    let truth = nominal.shifted(&scaled_table2(1.0));
    let poses = TestVolume::paper().poses;
    let noise = NoiseModel::Dbw(-90.0);
    let mut measured = measure(&truth, &poses);
    for (j, u) in measured.iter_mut().enumerate() {
        noise.apply_indexed(u, 3, j as u64);
    }
    let cal = Calibration::new(&nominal, &poses, &measured, CalibrationOptions::default())
        .unwrap()
        .with_truth(&truth)
        .run();
    assert!(cal.converged());
    let calibrated = cal.current_layout();
    let sigma = noise.sigma_v();
    let mut ratios = Vec::new();
    for coil in 0..8 {
        let (_, jac) = cal.residuals_and_jacobian(coil).unwrap();
        let mut jtj = nalgebra::Matrix5::<f64>::zeros();
        for row in &jac {
            let r = nalgebra::Vector5::from_column_slice(row);
            jtj += r * r.transpose();
        }
        let cov = jtj.try_inverse().unwrap() * (sigma * sigma);
        let std_position = (cov[(0, 0)] + cov[(1, 1)] + cov[(2, 2)]).sqrt();
        let err = calibrated.coils[coil]
            .position
            .distance(truth.coils[coil].position);
        assert!(
            err < 5.0 * std_position,
            "coil {}: error {err} m, predicted std {std_position} m",
            coil + 1
        );
        ratios.push(err / std_position);
        let axis_err = angle_between(calibrated.coils[coil].axis(), truth.coils[coil].axis());
        assert!(axis_err > 0.0, "a noisy calibration is not exact");
    }
    // The errors are of the predicted size, not far below it either (the noise is real).
    let mean_ratio = ratios.iter().sum::<f64>() / 8.0;
    assert!(
        mean_ratio > 0.2 && mean_ratio < 3.0,
        "error / predicted std: {ratios:?}"
    );
}

/// After a noise-free calibration the tracking error is back at the level of the true layout as
/// model, and without calibration it is far above.
#[test]
fn tracking_after_calibration_returns_to_the_unshifted_level() {
    let cfg = CalibrationExperimentConfig {
        scale: 10.0,
        noise: NoiseModel::None,
        samples: 726,
        seed: 1,
    };
    let r = run_calibration_experiment(&preset("b").unwrap(), &cfg).unwrap();
    let t = r.tracking_position_rms_mm;
    assert!((t.after - t.unshifted).abs() < 1e-3 * t.unshifted, "{t:?}");
    assert!(t.before > 2.0 * t.unshifted, "{t:?}");
    assert!(
        r.max_coil_position_error_mm.after < 1e-3 && r.max_coil_orientation_error_deg.after < 1e-3
    );
    let json = r.to_json();
    for key in ["scale", "noise_dbw", "samples", "iterations"] {
        assert!(json.get(key).is_some(), "missing {key}");
    }
    assert_eq!(json["noise_dbw"], serde_json::Value::Null);
    assert_eq!(
        json["tracking_position_rms_mm"]["after"].as_f64().unwrap(),
        t.after
    );
}

#[test]
fn sample_indices_are_distinct_and_spread() {
    for n in [5, 50, 100, 363, 725, 726] {
        let idx = sample_indices(726, n);
        assert_eq!(idx.len(), n);
        assert!(idx.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(idx[0], 0);
        assert!(*idx.last().unwrap() >= 726 - 726 / n - 1);
    }
    assert_eq!(sample_indices(726, 726), (0..726).collect::<Vec<_>>());
}

#[test]
fn mismatched_inputs_are_errors() {
    let nominal = preset("b").unwrap();
    let poses = TestVolume::paper().poses;
    let measured = measure(&nominal, &poses);
    let e = Calibration::new(
        &nominal,
        &poses[..10],
        &measured[..9],
        CalibrationOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("10 poses but 9 rows"), "{e}");
    let short: Vec<Vec<f64>> = measured[..10].iter().map(|u| u[..7].to_vec()).collect();
    let e = Calibration::new(
        &nominal,
        &poses[..10],
        &short,
        CalibrationOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("8 coils"), "{e}");
    assert!(
        Calibration::new(
            &nominal,
            &poses[..4],
            &measured[..4],
            CalibrationOptions::default()
        )
        .is_err()
    );
}

fn emtsim() -> Command {
    Command::cargo_bin("emtsim").unwrap()
}

/// `emtsim calibrate` end to end: simulated measurements of b + Table 2 × 10, calibrated layout
/// file within 1e-3 mm / 1e-3° of the truth, history written.
#[test]
fn cli_calibrate_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let nominal = preset("b").unwrap();
    let truth = nominal.shifted(&scaled_table2(10.0));
    let poses: Vec<Pose> = sample_indices(726, 200)
        .into_iter()
        .map(|j| TestVolume::paper().poses[j])
        .collect();
    let (nominal_path, truth_path) = (
        dir.path().join("nominal.toml"),
        dir.path().join("true.toml"),
    );
    save_layout(&nominal, &nominal_path).unwrap();
    save_layout(&truth, &truth_path).unwrap();
    let (poses_path, u_path) = (dir.path().join("poses.csv"), dir.path().join("u.csv"));
    write_poses(&poses_path, &poses).unwrap();
    write_voltages(&u_path, &measure(&truth, &poses)).unwrap();
    let (out, hist) = (
        dir.path().join("calibrated.toml"),
        dir.path().join("history.csv"),
    );
    let output = emtsim()
        .args(["calibrate", "--layout"])
        .arg(&nominal_path)
        .arg("--poses")
        .arg(&poses_path)
        .arg("--voltages")
        .arg(&u_path)
        .arg("--out")
        .arg(&out)
        .arg("--history")
        .arg(&hist)
        .arg("--truth")
        .arg(&truth_path)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(json["converged"], true);
    assert_eq!(json["poses"], 200);
    assert!(
        json["max_coil_position_error_mm"]["after"]
            .as_f64()
            .unwrap()
            < 1e-3
    );
    let calibrated = load_layout(&out).unwrap();
    for e in coil_errors(&calibrated, &truth) {
        // The TOML file stores mm and degrees in Rust's round-trip form, so nothing is lost.
        assert!(e.position_mm < 1e-3 && e.orientation_deg < 1e-3, "{e:?}");
    }
    // Each coil's `daxis_deg` is the angle its axis turned, which the true shift sets (coil 1 of
    // b starts at the pole θ = 0°, where its φ shift alone would say nothing).
    for (i, shift) in json["shifts"].as_array().unwrap().iter().enumerate() {
        let turned = shift["daxis_deg"].as_f64().unwrap();
        let true_turn = nominal.coils[i]
            .axis()
            .angle_between(truth.coils[i].axis())
            .to_degrees();
        assert!(
            (turned - true_turn).abs() < 1e-3,
            "coil {}: {turned}° against {true_turn}°",
            i + 1
        );
    }
    let history = std::fs::read_to_string(&hist).unwrap();
    let mut lines = history.lines();
    assert_eq!(
        lines.next().unwrap(),
        "iteration,residual_v,coil_position_error_sum_mm,coil_orientation_error_sum_deg,max_coil_position_error_mm,max_coil_orientation_error_deg"
    );
    assert_eq!(
        lines.count(),
        json["iterations"].as_u64().unwrap() as usize + 1
    );
}

/// A voltages file with the wrong number of rows: exit code 2, one line naming the file, and no
/// output file.
#[test]
fn cli_calibrate_rejects_wrong_row_count() {
    let dir = tempfile::tempdir().unwrap();
    let nominal = preset("b").unwrap();
    let poses: Vec<Pose> = TestVolume::paper().poses[..20].to_vec();
    let nominal_path = dir.path().join("nominal.toml");
    save_layout(&nominal, &nominal_path).unwrap();
    let (poses_path, u_path) = (dir.path().join("poses.csv"), dir.path().join("u.csv"));
    write_poses(&poses_path, &poses).unwrap();
    write_voltages(&u_path, &measure(&nominal, &poses[..19])).unwrap();
    let out = dir.path().join("calibrated.toml");
    let output = emtsim()
        .args(["calibrate", "--layout"])
        .arg(&nominal_path)
        .arg("--poses")
        .arg(&poses_path)
        .arg("--voltages")
        .arg(&u_path)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("u.csv") && stderr.contains("19 rows") && stderr.contains("20 poses"),
        "{stderr}"
    );
    assert!(!out.exists());
}

/// `emtsim experiment calibration --json`, single run and sweep.
#[test]
fn cli_experiment_calibration_json() {
    let output = emtsim()
        .args(["experiment", "calibration", "--scale", "10", "--json"])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(json["scale"], 10.0);
    assert_eq!(json["samples"], 726);
    assert!(json["noise_dbw"].is_null());
    assert!(
        json["max_coil_position_error_mm"]["after"]
            .as_f64()
            .unwrap()
            < 1e-3
    );
    assert!(
        json["max_coil_orientation_error_deg"]["after"]
            .as_f64()
            .unwrap()
            < 1e-3
    );
    let t = &json["tracking_position_rms_mm"];
    assert!(t["before"].as_f64().unwrap() > t["after"].as_f64().unwrap());

    let output = emtsim()
        .args([
            "experiment",
            "calibration",
            "--noise-dbw",
            "-100",
            "--samples",
            "50,726",
            "--seed",
            "3",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let by = json["by_samples"].as_array().unwrap();
    assert_eq!(by.len(), 2);
    assert_eq!(by[0]["samples"], 50);
    assert_eq!(by[1]["samples"], 726);
    assert_eq!(by[1]["noise_dbw"], -100.0);
    assert_eq!(json["samples"], 726);
    assert!(
        by[1]["max_coil_position_error_mm"]["after"]
            .as_f64()
            .unwrap()
            < by[0]["max_coil_position_error_mm"]["after"]
                .as_f64()
                .unwrap()
    );

    let output = emtsim()
        .args(["experiment", "calibration", "--samples", "3"])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
}

/// `calibrate` with a 6-DOF layout (it calibrated from the one-coil files, with a note): from the
/// 6-DOF poses and voltages of b-6dof + Table 2 × 10 at 100 test poses (noise-free), every
/// transmitter coil of the calibrated layout is on the truth to 1e-3 mm and 1e-3°; each sensor
/// coil at each pose is one measurement, so 100 poses of the two-coil sensor give 200.
#[test]
fn cli_calibrate_from_a_6dof_sensor_recovers_the_coils() {
    use emtsim::experiments::sixdof_accuracy::poses6_of;
    use emtsim::sim::pose6_csv::{voltage6_header, write_poses6};
    use emtsim::sim::pose6_solver::voltages6;
    let dir = tempfile::tempdir().unwrap();
    let b6 = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml"));
    let nominal = load_layout(b6).unwrap();
    let truth = nominal.shifted(&scaled_table2(10.0));
    assert_eq!(truth.sensor_coils, nominal.sensor_coils);
    let all = poses6_of(&TestVolume::paper());
    let poses: Vec<_> = sample_indices(726, 100)
        .into_iter()
        .map(|j| all[j])
        .collect();
    let model = ForwardModel::new(&truth).unwrap();
    let m = 8 * nominal.sensor_coils.len();
    let mut values = Vec::with_capacity(poses.len() * m);
    for p in &poses {
        let mut u = vec![0.0; m];
        voltages6(&model, &truth.sensor_coils, p, &mut u).unwrap();
        values.extend(u);
    }
    let (poses_path, u_path, truth_path) = (
        dir.path().join("p6.csv"),
        dir.path().join("u6.csv"),
        dir.path().join("true.toml"),
    );
    write_poses6(&poses_path, &poses).unwrap();
    emtsim::sim::csv_io::write_numeric_flat(&u_path, &voltage6_header(2, 8), &values).unwrap();
    save_layout(&truth, &truth_path).unwrap();
    let out = dir.path().join("calibrated.toml");
    let output = emtsim()
        .args(["calibrate", "--layout"])
        .arg(b6)
        .arg("--poses")
        .arg(&poses_path)
        .arg("--voltages")
        .arg(&u_path)
        .arg("--out")
        .arg(&out)
        .arg("--truth")
        .arg(&truth_path)
        .arg("--json")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{err}");
    assert!(!err.contains("not used"), "{err}");
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(json["converged"], true);
    assert_eq!(json["poses"], 100);
    assert_eq!(json["sensor_coils"], 2);
    let calibrated = load_layout(&out).unwrap();
    // The sensor is kept (its axes through degrees in the file: to rounding).
    assert_eq!(calibrated.sensor_coils.len(), 2);
    for (a, b) in calibrated.sensor_coils.iter().zip(&nominal.sensor_coils) {
        assert!((a.axis - b.axis).length() < 1e-12 && (a.offset_m - b.offset_m).length() < 1e-15);
    }
    for e in coil_errors(&calibrated, &truth) {
        assert!(e.position_mm < 1e-3 && e.orientation_deg < 1e-3, "{e:?}");
    }
    let before = json["max_coil_position_error_mm"]["before"]
        .as_f64()
        .unwrap();
    assert!(before > 1.0, "the shifts are real: {before} mm");
}
