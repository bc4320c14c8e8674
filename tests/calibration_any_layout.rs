//! The calibration experiment on layouts other than the paper's (b): any coil count, a 6-DOF
//! sensor, a layout with metal (docs/MODEL.md "Calibration").

mod common;

use assert_cmd::Command;
use emtsim::experiments::calibration::{coil_errors, table2_shifts};
use emtsim::experiments::calibration_experiment::{
    CalibrationExperimentConfig, run_calibration_experiment, scaled_table2, table2_shifts_for,
};
use emtsim::experiments::sixdof_accuracy::{Accuracy6Summary, accuracy6, poses6_of};
use emtsim::sim::distorter::{Distorter, SphereDistorter};
use emtsim::sim::layout_file::{load_layout, save_layout};
use emtsim::sim::presets::preset;
use emtsim::sim::{Layout, NoiseModel, TestVolume};
use glam::DVec3;

/// Preset c without its last coil (7 coils), each coil moved by Table 2 row i × `scale`,
/// written out coordinate by coordinate (not through `Layout::shifted`).
fn c7() -> Layout {
    let mut l = preset("c").unwrap();
    l.coils.pop();
    l
}

fn shifted_by_hand(l: &Layout, scale: f64) -> Layout {
    let t = table2_shifts();
    let mut out = l.clone();
    for (i, c) in out.coils.iter_mut().enumerate() {
        c.position.x += t[i][0] * scale;
        c.position.y += t[i][1] * scale;
        c.position.z += t[i][2] * scale;
        c.phi += t[i][3] * scale;
        c.theta += t[i][4] * scale;
    }
    out
}

fn copper_sphere() -> Distorter {
    Distorter::Sphere(SphereDistorter {
        centre: DVec3::new(0.0, 0.15, 0.2),
        radius_m: 0.02,
        conductivity_s_per_m: 5.8e7,
        relative_permeability: 1.0,
    })
}

fn noise_free(scale: f64, samples: usize) -> CalibrationExperimentConfig {
    CalibrationExperimentConfig {
        scale,
        noise: NoiseModel::None,
        samples,
        seed: 1,
    }
}

#[test]
fn the_true_shifts_of_any_coil_count_are_table2_rows_in_turn() {
    assert_eq!(table2_shifts_for(8, 10.0), scaled_table2(10.0));
    let t = table2_shifts();
    let s = table2_shifts_for(11, 3.0);
    assert_eq!(s.len(), 11);
    for (i, row) in s.iter().enumerate() {
        assert_eq!(*row, t[i % 8].map(|v| v * 3.0), "coil {i}");
    }
}

#[test]
fn the_calibration_experiment_calibrates_the_layout_it_is_given_not_preset_b() {
    // The bug: the experiment (CLI, workbench, report aside) always calibrated preset b,
    // whatever the layout; the workbench then offered b's calibrated coils as "the calibrated
    // layout" of the user's.
    let nominal = c7();
    let truth = shifted_by_hand(&nominal, 10.0);
    let r = run_calibration_experiment(&nominal, &noise_free(10.0, 200)).unwrap();
    assert!(r.converged);
    assert_eq!(
        r.tracking_rotation_rms_deg, None,
        "one coil has no rotation"
    );
    assert_eq!(r.calibrated.coils.len(), 7);
    assert_eq!(r.calibrated.name, nominal.name);
    for e in coil_errors(&r.calibrated, &truth) {
        assert!(e.position_mm < 1e-6 && e.orientation_deg < 1e-6, "{e:?}");
    }
    // "Before" is the nominal layout against that truth.
    let before = coil_errors(&nominal, &truth);
    let max_before = before.iter().map(|e| e.position_mm).fold(0.0, f64::max);
    assert!(
        (r.max_coil_position_error_mm.before - max_before).abs() < 1e-12,
        "{} vs {max_before}",
        r.max_coil_position_error_mm.before
    );
    assert!(
        max_before > 4.0,
        "Table 2 × 10 moves a coil by over 4 mm: {max_before}"
    );
    // Calibrated back onto the truth, the tracking error is the true layout's.
    let t = r.tracking_position_rms_mm;
    assert!((t.after - t.unshifted).abs() < 1e-6 * t.unshifted, "{t:?}");
    assert!(t.before > t.unshifted, "{t:?}");
}

#[test]
fn a_layouts_metal_is_left_out_of_the_experiment_and_kept_in_its_calibrated_layout() {
    let plain = c7();
    let mut metal = plain.clone();
    metal.distorters.push(copper_sphere());
    metal.validate().unwrap();
    let cfg = CalibrationExperimentConfig {
        noise: NoiseModel::Dbw(-90.0),
        ..noise_free(1.0, 100)
    };
    let with = run_calibration_experiment(&metal, &cfg).unwrap();
    let without = run_calibration_experiment(&plain, &cfg).unwrap();
    // The same numbers, bit for bit: the sphere is not part of the experiment.
    assert_eq!(with.estimated_shifts, without.estimated_shifts);
    assert_eq!(
        with.tracking_position_rms_mm,
        without.tracking_position_rms_mm
    );
    // But the calibrated layout is the user's, sphere included.
    assert_eq!(with.calibrated.distorters, metal.distorters);
    assert_eq!(with.calibrated.coils, without.calibrated.coils);
    assert!(without.calibrated.distorters.is_empty());
}

#[test]
fn a_6dof_calibration_experiment_calibrates_from_both_sensor_coils() {
    let nominal = load_layout(std::path::Path::new("presets/b-6dof.toml")).unwrap();
    assert_eq!(nominal.sensor_coils.len(), 2);
    let truth = shifted_by_hand(&nominal, 10.0);
    let r = run_calibration_experiment(&nominal, &noise_free(10.0, 60)).unwrap();
    assert!(r.converged);
    assert_eq!(r.calibrated.sensor_coils, nominal.sensor_coils);
    for e in coil_errors(&r.calibrated, &truth) {
        assert!(e.position_mm < 1e-6 && e.orientation_deg < 1e-6, "{e:?}");
    }
    // The tracking sweeps are the 6-DOF sensor's: the true layout's figure is what the 6-DOF
    // accuracy sweep (`emtsim accuracy` on a 6-DOF layout) gives on the true layout with the
    // tracking noise and seed.
    let sweep = accuracy6(
        &truth,
        &poses6_of(&TestVolume::paper()),
        NoiseModel::Dbw(-100.0),
        2,
    )
    .unwrap();
    let summary = Accuracy6Summary::of(&sweep);
    let unshifted = summary.position_mm.rms;
    let t = r.tracking_position_rms_mm;
    assert!(
        (t.unshifted - unshifted).abs() < 1e-12 * unshifted,
        "{t:?} vs {unshifted}"
    );
    assert!((t.after - t.unshifted).abs() < 1e-6 * t.unshifted, "{t:?}");
    assert!(t.before > 2.0 * t.unshifted, "{t:?}");
    // And their rotation RMS: the same sweep's, calibrated back to the true layout's level.
    let rot = r
        .tracking_rotation_rms_deg
        .expect("a 6-DOF sensor's rotation RMS");
    let unshifted = summary.rotation_deg.rms;
    assert!(
        (rot.unshifted - unshifted).abs() < 1e-12 * unshifted,
        "{rot:?} vs {unshifted}"
    );
    assert!(
        (rot.after - rot.unshifted).abs() < 1e-6 * rot.unshifted,
        "{rot:?}"
    );
    assert!(rot.before > 2.0 * rot.unshifted, "{rot:?}");
}

fn emtsim() -> Command {
    Command::cargo_bin("emtsim").unwrap()
}

#[test]
fn cli_experiment_calibration_takes_a_preset_or_a_layout_file() {
    let json = common::emtsim_json([
        "experiment",
        "calibration",
        "--preset",
        "a",
        "--samples",
        "50",
        "--scale",
        "10",
        "--json",
    ]);
    assert_eq!(json["layout"], "a");
    let a = preset("a").unwrap();
    let direct = run_calibration_experiment(&a, &noise_free(10.0, 50)).unwrap();
    assert_eq!(
        json["max_coil_position_error_mm"]["before"].as_f64(),
        Some(direct.max_coil_position_error_mm.before)
    );
    assert_eq!(
        json["tracking_position_rms_mm"]["after"].as_f64(),
        Some(direct.tracking_position_rms_mm.after)
    );
    // A file with a sphere: calibrated, and told that the metal is left out.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c7-metal.toml");
    let mut metal = c7();
    metal.distorters.push(copper_sphere());
    save_layout(&metal, &path).unwrap();
    let out = emtsim()
        .args(["experiment", "calibration", "--samples", "50", "--layout"])
        .arg(&path)
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("distorters and [electronics] are left out"),
        "{stderr}"
    );
    assert!(stdout.contains("c7-metal.toml"), "{stdout}");
    assert!(stdout.contains("max over the 7 coils"), "{stdout}");
    // Both sources at once: one clear error.
    let out = emtsim()
        .args(["experiment", "calibration", "--preset", "a", "--layout"])
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn the_experiments_that_model_the_coils_alone_say_so_for_a_layout_with_metal() {
    // The bug: `experiment roll`, `experiment model-mismatch` and `evaluate-objective` (and
    // `optimize`) solved a layout with a sphere (or a chain) as if it had none, without a word.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c7-metal.toml");
    let mut metal = c7();
    metal.distorters.push(copper_sphere());
    save_layout(&metal, &path).unwrap();
    let runs: [&[&str]; 4] = [
        &[
            "experiment",
            "roll",
            "--pose-stride",
            "100",
            "--draws",
            "2",
            "--coil-angles",
            "90",
        ],
        &[
            "experiment",
            "model-mismatch",
            "--truth",
            "solenoid",
            "--model",
            "dipole",
            "--grid",
            "-50,50,100,-50,50,100,250,250,100",
        ],
        &["experiment", "calibration", "--samples", "20"],
        &["evaluate-objective", "--objective", "min-rmse"],
    ];
    for args in runs {
        for (layout, noted) in [(Some(&path), true), (None, false)] {
            let mut cmd = emtsim();
            cmd.args(args);
            match layout {
                Some(p) => cmd.arg("--layout").arg(p),
                None => cmd.args(["--preset", "c"]),
            };
            let out = cmd.output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success(), "{args:?}: {err}");
            assert_eq!(
                err.contains("models the coils alone")
                    && err.contains("distorters and [electronics] are left out"),
                noted,
                "{args:?} {layout:?}: {err}"
            );
        }
    }
}

#[test]
fn crlb_says_that_its_bound_leaves_the_metal_out() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c7-metal.toml");
    let mut metal = c7();
    metal.distorters.push(copper_sphere());
    save_layout(&metal, &path).unwrap();
    for (layout, noted) in [(&path, true), (&dir.path().join("none"), false)] {
        let mut cmd = emtsim();
        cmd.args(["crlb", "--csv"]).arg(dir.path().join("c.csv"));
        if noted {
            cmd.arg("--layout").arg(layout);
        } else {
            cmd.args(["--preset", "c"]);
        }
        let out = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        assert_eq!(
            err.contains("the layout's distorters are left out"),
            noted,
            "{err}"
        );
    }
}
