//! The command line of issue 8: `experiment protocol`, `experiment distortion`,
//! `forward --quadrature`, layouts with `[electronics]`, `[[distorter]]` and per-coil
//! `frequency_hz`, and their bad input (one line naming file, line and field; exit code 2).

mod common;

use assert_cmd::Command;
use emtsim::sim::layout_file::{layout_to_toml, load_layout};
use emtsim::sim::presets::preset;
use std::path::{Path, PathBuf};

fn emtsim() -> Command {
    Command::cargo_bin("emtsim").unwrap()
}

fn ok_json(args: &[&str]) -> serde_json::Value {
    let out = emtsim().args(args).assert().success().get_output().clone();
    serde_json::from_slice(&out.stdout).unwrap()
}

fn fails(args: &[&str]) -> String {
    let out = emtsim().args(args).assert().code(2).get_output().clone();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    err
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const SPHERE: &str = "\n[[distorter]]\nkind = \"sphere\"\nx_mm = 0.0\ny_mm = 150.0\nz_mm = 200.0\nradius_mm = 20.0\nconductivity_s_per_m = 3.5e7\nrelative_permeability = 1.0\n";

const FDM: &str = "\n[electronics]\nsample_rate_hz = 50000.0\nwindow_samples = 500\nnoise_density_v_per_sqrt_hz = 4.5e-8\n";

fn fdm_layout_text() -> String {
    let mut text = layout_to_toml(&preset("b").unwrap());
    // Per-coil frequencies 1000 … 1700 Hz after each coil's theta_deg line.
    let mut k = 0;
    text = text
        .lines()
        .map(|l| {
            if l.starts_with("theta_deg") {
                k += 1;
                format!("{l}\nfrequency_hz = {}", 900 + 100 * k)
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    text + FDM
}

#[test]
fn layout_with_distorters_and_electronics_round_trips() {
    let dir = common::tempdir();
    let p = write(dir.path(), "m.toml", &(fdm_layout_text() + SPHERE));
    let l = load_layout(&p).unwrap();
    assert_eq!(l.distorters.len(), 1);
    assert_eq!(l.coil_frequency_hz(7), 1700.0);
    assert!(l.electronics.is_some());
    let again = write(dir.path(), "again.toml", &layout_to_toml(&l));
    assert_eq!(load_layout(&again).unwrap(), l);
}

#[test]
fn protocol_json_on_the_noise_free_dipole() {
    let v = ok_json(&[
        "experiment",
        "protocol",
        "--preset",
        "b",
        "--no-noise",
        "--samples",
        "2",
        "--json",
    ]);
    assert_eq!(v["positions"], 125);
    assert!(v["noise_dbw"].is_null());
    assert!(v["jitter_mm"]["max"].as_f64().unwrap() <= 1e-12);
    assert!(v["distance_error_mm"]["max"].as_f64().unwrap().abs() <= 1e-6);
    assert!(v["distance_error_mm"]["min"].as_f64().unwrap().abs() <= 1e-6);
}

#[test]
fn runs_with_a_chain_report_the_electronics() {
    let dir = common::tempdir();
    let p = write(dir.path(), "fdm.toml", &fdm_layout_text());
    let ps = p.to_str().unwrap();
    let v = ok_json(&["accuracy", "--layout", ps, "--json"]);
    let e = &v["electronics"];
    assert_eq!(e["update_rate_hz"], 100.0);
    let sigma = 4.5e-8 * 25_000f64.sqrt() * (2.0 / 500.0f64).sqrt();
    assert!((e["amplitude_sigma_v"].as_f64().unwrap() / sigma - 1.0).abs() < 1e-12);
    assert!((v["noise_dbw"].as_f64().unwrap() - 20.0 * sigma.log10()).abs() < 1e-9);
    let v = ok_json(&[
        "experiment",
        "protocol",
        "--layout",
        ps,
        "--samples",
        "3",
        "--json",
    ]);
    assert_eq!(v["electronics"]["update_rate_hz"], 100.0);
    // The chain sets the noise: an explicit level is an error.
    let err = fails(&["accuracy", "--layout", ps, "--noise-dbw", "-100"]);
    assert!(
        err.contains("--noise-dbw") && err.contains("[electronics]"),
        "{err}"
    );
}

const B6: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");

/// The sensors of the distortion tests: preset b's one coil, and the two coils of b-6dof.
const SENSORS: [[&str; 2]; 2] = [["--preset", "b"], ["--layout", B6]];

#[test]
fn distortion_experiment_reports_detection_and_the_sweep() {
    // Noise-free: every error comes from the metal, and any distortion shows in the residual or
    // the quadrature, so every pose over 1 mm is flagged; for the 5-DOF and the 6-DOF sensor.
    for sensor in SENSORS {
        let v = ok_json(
            &[
                &["experiment", "distortion"][..],
                &sensor[..],
                &[
                    "--sphere",
                    "0,150,200,20,3.5e7,1",
                    "--sweep-distance",
                    "--no-noise",
                    "--json",
                ],
            ]
            .concat(),
        );
        assert_eq!(v["poses"], 726);
        let with = v["position_mm_with_metal"]["mean"].as_f64().unwrap();
        let without = v["position_mm_without_metal"]["max"].as_f64().unwrap();
        assert!(
            without < 1e-6 && with > 0.1,
            "{sensor:?}: {with} vs {without}"
        );
        let d = &v["detection"];
        assert!(d["poses_over_1mm"].as_u64().unwrap() > 0);
        assert_eq!(d["recall"].as_f64().unwrap(), 1.0, "{sensor:?}: {d}");
        let sweep = v["sweep"].as_array().unwrap();
        assert_eq!(sweep.len(), 12);
        // The error falls with the distance (Hummel): nearest against farthest.
        let e0 = sweep[0]["position_error_mm"].as_f64().unwrap();
        let e1 = sweep[11]["position_error_mm"].as_f64().unwrap();
        assert!(e0 > 10.0 * e1, "{sensor:?}: {e0} vs {e1}");
    }
}

/// With noise and a sphere too far to matter, only the noise raises flags: each test exceeds
/// its threshold with probability 1e-3, so about 1.5 of 726 poses are flagged; more than 8 has
/// a Poisson probability below 1e-4. For the 6-DOF sensor the residual's threshold has the
/// `16 − 6` degrees of freedom of its 16 channels and 6 unknowns.
#[test]
fn distortion_flags_calibrated_to_the_noise() {
    for sensor in SENSORS {
        let v = ok_json(
            &[
                &["experiment", "distortion"][..],
                &sensor[..],
                &["--sphere", "0,0,5000,10,3.5e7,1", "--json"],
            ]
            .concat(),
        );
        let flagged = v["detection"]["flagged"].as_u64().unwrap();
        assert!(flagged <= 8, "{sensor:?}: {}", v["detection"]);
    }
}

/// `experiment distortion` with a 6-DOF layout solves the 6-DOF sensor (it solved one coil with
/// the layout's sensor parameters and printed that as the layout's figures): its errors with
/// and without the metal are those of `accuracy` on the same layout with and without the sphere
/// (the same measurement, noise draws and solves), its JSON has the rotation figures and its CSV
/// the 6-DOF report, one row per pose.
#[test]
fn a_6dof_distortion_run_solves_the_6dof_sensor_not_one_coil() {
    let dir = common::tempdir();
    let csv = dir.path().join("d6.csv");
    let sphere = "0,150,200,20,3.5e7,1";
    let out = emtsim()
        .args([
            "experiment",
            "distortion",
            "--layout",
            B6,
            "--sphere",
            sphere,
            "--json",
            "--csv",
            csv.to_str().unwrap(),
        ])
        .assert()
        .success()
        .get_output()
        .clone();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("not used"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["sensor_coils"], 2);
    let text = std::fs::read_to_string(B6).unwrap();
    let with_sphere = write(dir.path(), "b6m.toml", &format!("{text}{SPHERE}"));
    let accuracy = |path: &str| ok_json(&["accuracy", "--layout", path, "--json"]);
    let (with, without) = (accuracy(with_sphere.to_str().unwrap()), accuracy(B6));
    for (key, run) in [("with_metal", &with), ("without_metal", &without)] {
        for stat in ["mean", "max", "median"] {
            assert_eq!(
                v[format!("position_mm_{key}")][stat],
                run["position_mm"][stat],
                "{key} {stat}"
            );
            assert_eq!(
                v[format!("rotation_deg_{key}")][stat],
                run["rotation_deg"][stat],
                "{key} {stat}"
            );
        }
    }
    assert_eq!(v["failed"], with["failed"]);
    let report = std::fs::read_to_string(&csv).unwrap();
    let mut lines = report.lines();
    assert_eq!(
        lines.next(),
        Some(
            "x_mm,y_mm,z_mm,qw,qx,qy,qz,pos_err_metal_mm,pos_err_clean_mm,rot_err_metal_deg,\
             rot_err_clean_deg,roll_err_metal_deg,roll_err_clean_deg,residual_v,quadrature_v,\
             flagged,converged"
        )
    );
    let flagged = lines
        .inspect(|l| assert_eq!(l.split(',').count(), 17, "{l}"))
        .filter(|l| l.split(',').nth(15) == Some("true"))
        .count();
    assert_eq!(flagged as u64, v["detection"]["flagged"].as_u64().unwrap());
}

#[test]
fn forward_quadrature_adds_q_columns() {
    let dir = common::tempdir();
    let layout = write(
        dir.path(),
        "m.toml",
        &(layout_to_toml(&preset("b").unwrap()) + SPHERE),
    );
    let poses = write(
        dir.path(),
        "p.csv",
        "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,100,200,0,90\n10,-50,300,30,40\n",
    );
    let out = dir.path().join("u.csv");
    emtsim()
        .args(["forward", "--quadrature", "--layout"])
        .arg(&layout)
        .arg("--poses")
        .arg(&poses)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let text = std::fs::read_to_string(&out).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.starts_with("u1_v,") && header.ends_with(",q8_v"),
        "{header}"
    );
    let row: Vec<f64> = text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(row.len(), 16);
    assert!(row[8..].iter().any(|q| q.abs() > 0.0));
}

#[test]
fn bad_metal_input_names_file_line_and_field() {
    let dir = common::tempdir();
    let base = layout_to_toml(&preset("b").unwrap());
    // Non-positive conductivity of a non-magnetic sphere.
    let text = base.clone() + &SPHERE.replace("3.5e7", "0.0");
    let line = text
        .lines()
        .position(|l| l.starts_with("conductivity_s_per_m"))
        .unwrap()
        + 1;
    let p = write(dir.path(), "c.toml", &text);
    let err = fails(&["accuracy", "--layout", p.to_str().unwrap()]);
    assert!(
        err.contains(&format!("c.toml:{line}:"))
            && err.contains("distorter 1: conductivity_s_per_m"),
        "{err}"
    );
    // A sphere overlapping coil 1 (at −60, 50, 0 mm).
    let text = base.clone()
        + &SPHERE
            .replace("y_mm = 150.0", "y_mm = 50.0")
            .replace("z_mm = 200.0", "z_mm = 0.0")
            .replace("x_mm = 0.0\ny_mm", "x_mm = -60.0\ny_mm");
    let p = write(dir.path(), "o.toml", &text);
    let err = fails(&["accuracy", "--layout", p.to_str().unwrap()]);
    assert!(
        err.contains("o.toml:") && err.contains("overlaps coil 1"),
        "{err}"
    );
    // A sphere over a test pose (the paper's pose grid passes through (0, 150, 250) mm).
    let err = fails(&[
        "experiment",
        "distortion",
        "--preset",
        "b",
        "--sphere",
        "0,150,250,10,3.5e7,1",
    ]);
    assert!(err.contains("inside the sphere"), "{err}");
    // Test poses behind a plane.
    let err = fails(&[
        "experiment",
        "distortion",
        "--preset",
        "b",
        "--plane",
        "0,0,300,0,0,-1,conductor",
    ]);
    assert!(err.contains("behind the plane"), "{err}");
    // Frequencies closer than 1/window.
    let text = fdm_layout_text().replacen("frequency_hz = 1100", "frequency_hz = 1050", 1);
    let line = text
        .lines()
        .position(|l| l == "frequency_hz = 1050")
        .unwrap()
        + 1;
    let p = write(dir.path(), "f.toml", &text);
    let err = fails(&["accuracy", "--layout", p.to_str().unwrap()]);
    assert!(
        err.contains(&format!("f.toml:{line}:")) && err.contains("closer than 1/window"),
        "{err}"
    );
    // An ADC range the signal exceeds: clipping is an error.
    let text = fdm_layout_text() + "adc_bits = 16\nadc_range_v = 0.0001\n";
    let p = write(dir.path(), "adc.toml", &text);
    let err = fails(&["accuracy", "--layout", p.to_str().unwrap()]);
    assert!(
        err.contains("adc_range_v") && err.contains("clips"),
        "{err}"
    );
    // A distorter file's error names that file's line.
    let d = write(
        dir.path(),
        "d.toml",
        &SPHERE.replace("radius_mm = 20.0", "radius_mm = -2.0"),
    );
    let line = std::fs::read_to_string(&d)
        .unwrap()
        .lines()
        .position(|l| l.starts_with("radius_mm"))
        .unwrap()
        + 1;
    let err = fails(&[
        "experiment",
        "distortion",
        "--preset",
        "b",
        "--distorter",
        d.to_str().unwrap(),
    ]);
    assert!(
        err.contains(&format!("d.toml:{line}:")) && err.contains("radius_mm"),
        "{err}"
    );
}
