//! `emtsim layout check` and `emtsim layout new` end to end.

mod common;

use assert_cmd::Command;
use emtsim::sim::layout_file::{layout_to_toml, load_layout};
use emtsim::sim::presets::preset;
use std::path::Path;

fn emtsim() -> Command {
    Command::cargo_bin("emtsim").unwrap()
}

/// The stderr of `cmd`, which must fail with exit code 2.
fn stderr_of_failure(cmd: &mut Command) -> String {
    let out = cmd.assert().code(2).get_output().clone();
    String::from_utf8(out.stderr).unwrap()
}

/// The stdout of `emtsim ARGS`, which must succeed.
fn stdout_of(args: &[&std::ffi::OsStr]) -> String {
    let out = emtsim().args(args).assert().success().get_output().clone();
    String::from_utf8(out.stdout).unwrap()
}

fn check_json(args: &[&str], path: Option<&Path>) -> serde_json::Value {
    let mut cmd = emtsim();
    cmd.args(["layout", "check", "--json"]).args(args);
    if let Some(p) = path {
        cmd.arg(p);
    }
    let out = cmd.assert().success().get_output().stdout.clone();
    serde_json::from_slice(&out).expect("one JSON object")
}

#[test]
fn check_of_a_preset_shows_its_coils_parameters_and_spacing() {
    let out = emtsim()
        .args(["layout", "check", "--preset", "b"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(out).unwrap();
    assert!(text.starts_with("layout b (preset b): valid\n"), "{text}");
    // The header and one row per coil, e.g. coil 8 at (60, -50, 0) with phi 140, theta 210.
    let row8 = text
        .lines()
        .find(|l| l.trim_start().starts_with("8 "))
        .unwrap();
    for v in ["60.00", "-50.00", "0.00", "140.00", "210.00"] {
        assert!(row8.contains(v), "{row8}");
    }
    assert!(text.contains("L_min = sqrt(R_t^2 + (D_t/2)^2) = 21.213 mm"));
    assert!(text.contains("closest pair: coils 1 and 2, 40.000 mm apart"));
    assert!(text.contains("no pair of coils is closer than L_min"));
    assert!(text.contains("warnings: none"));

    let v = check_json(&["--preset", "b"], None);
    assert_eq!(v["valid"], true);
    assert_eq!(v["name"], "b");
    let b = preset("b").unwrap();
    let coils = v["coils"].as_array().unwrap();
    assert_eq!(coils.len(), 8);
    for (c, coil) in coils.iter().zip(&b.coils) {
        // The JSON's numbers read back bit for bit (serde_json's float_roundtrip).
        assert_eq!(c["y_mm"].as_f64().unwrap(), coil.position.y * 1e3);
        assert_eq!(c["theta_deg"].as_f64().unwrap(), coil.theta.to_degrees());
        let n = coil.axis();
        let axis = c["axis"].as_array().unwrap();
        assert_eq!(axis[2].as_f64().unwrap(), n.z);
    }
    // The sensor's volts per tesla: -2 pi f mu N pi R^2 G (eq. 3).
    let s = &b.sensor;
    let vpt = -2.0
        * std::f64::consts::PI
        * 1000.0
        * s.core_permeability
        * s.turns
        * std::f64::consts::PI
        * s.radius_m
        * s.radius_m
        * s.amplifier_gain;
    let got = v["sensor"]["volts_per_tesla"].as_f64().unwrap();
    assert!((got / vpt - 1.0).abs() < 1e-12, "{got} vs {vpt}");
    assert_eq!(v["sensor"]["paper_defaults"], true);
    assert_eq!(v["transmitter"]["turns"], 207.0);
    assert_eq!(v["regions"]["box"]["satisfied"], true);
    assert_eq!(v["warnings"], serde_json::json!([]));
}

#[test]
fn check_of_a_hand_edited_file_lists_the_close_pair_and_the_warnings() {
    let dir = common::tempdir();
    let mut b = preset("b").unwrap();
    // Coil 2 at 12 mm from coil 1 along y; coil 7 inside the test volume.
    b.coils[1].position = b.coils[0].position + glam::DVec3::new(0.0, 0.012, 0.0);
    b.coils[6].position = glam::DVec3::new(0.1, -0.1, 0.2);
    b.name = "edited".into();
    let path = dir.path().join("edited.toml");
    std::fs::write(&path, layout_to_toml(&b)).unwrap();
    let v = check_json(&["--layout"], Some(&path));
    assert_eq!(v["source"], path.display().to_string());
    let pairs = v["spacing"]["pairs_closer_than_l_min"].as_array().unwrap();
    assert_eq!(pairs.len(), 1);
    assert_eq!(pairs[0]["coils"], serde_json::json!([1, 2]));
    assert!((pairs[0]["distance_mm"].as_f64().unwrap() - 12.0).abs() < 1e-9);
    let d = v["spacing"]["distance_to_test_volume_mm"]
        .as_array()
        .unwrap();
    assert_eq!(d[6], 0.0);
    // Coil 1 at (-60, 50, 0): 50 mm below the volume's bottom (z = 50).
    assert!((d[0].as_f64().unwrap() - 50.0).abs() < 1e-9);
    let checks: Vec<&str> = v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["check"].as_str().unwrap())
        .collect();
    assert_eq!(
        checks,
        ["coil_inside_test_volume", "coils_closer_than_l_min"]
    );
    assert_eq!(v["regions"]["box"]["satisfied"], false);
    // Warnings are not errors.
    let out = emtsim()
        .args(["layout", "check", "--layout"])
        .arg(&path)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(out).unwrap();
    assert!(
        text.contains("warning: coils 1 and 2 are 12.000 mm apart"),
        "{text}"
    );
}

#[test]
fn an_invalid_layout_fails_with_one_line_naming_file_line_and_field() {
    let dir = common::tempdir();
    let text = layout_to_toml(&preset("c").unwrap());
    // The third coil's pitch becomes text.
    let mut seen = 0;
    let edited: Vec<String> = text
        .lines()
        .map(|l| {
            if l.starts_with("theta_deg") {
                seen += 1;
                if seen == 3 {
                    return "theta_deg = \"ninety\"".to_string();
                }
            }
            l.to_string()
        })
        .collect();
    let line = edited.iter().position(|l| l.contains("ninety")).unwrap() + 1;
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, edited.join("\n")).unwrap();
    for json in [false, true] {
        let mut cmd = emtsim();
        cmd.args(["layout", "check", "--layout"]).arg(&path);
        if json {
            cmd.arg("--json");
        }
        let out = cmd.assert().code(2).get_output().clone();
        assert!(out.stdout.is_empty());
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
        assert!(
            err.contains(&format!("{}:{line}: theta_deg:", path.display())),
            "{err}"
        );
    }
}

#[test]
fn new_writes_a_template_that_checks_as_preset_b_and_refuses_to_overwrite() {
    let dir = common::tempdir();
    let path = dir.path().join("new.toml");
    emtsim()
        .args(["layout", "new", "--out"])
        .arg(&path)
        .assert()
        .success();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.lines().filter(|l| l.starts_with('#')).count() >= 10);
    // The file parses back to the paper's defaults and preset b's coils, bit for bit.
    let parsed = load_layout(&path).unwrap();
    let b = preset("b").unwrap();
    assert_eq!(parsed.coils, b.coils);
    assert_eq!(parsed.sensor, b.sensor);
    assert_eq!(parsed.frequency_hz, b.frequency_hz);
    // `layout check` sees the same coils as for the preset.
    let a = check_json(&["--layout"], Some(&path));
    let p = check_json(&["--preset", "b"], None);
    assert_eq!(a["coils"], p["coils"]);
    assert_eq!(a["sensor"], p["sensor"]);
    // Without --out the same text goes to stdout.
    let out = emtsim()
        .args(["layout", "new"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    assert_eq!(String::from_utf8(out).unwrap(), text);

    // An existing file stays as it is without --force.
    std::fs::write(&path, "hand edited\n").unwrap();
    let err = stderr_of_failure(emtsim().args(["layout", "new", "--out"]).arg(&path));
    assert!(err.contains("--force"), "{err}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "hand edited\n");
    emtsim()
        .args(["layout", "new", "--force", "--out"])
        .arg(&path)
        .assert()
        .success();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
    // --force needs --out.
    emtsim().args(["layout", "new", "--force"]).assert().code(2);
    // No temporary file is left beside it.
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 1);
}

#[test]
fn a_layout_file_given_without_its_flag_is_checked_as_with_it() {
    // `emtsim layout check FILE` was refused ("unexpected argument"); it now reads FILE as
    // `--layout FILE` does, and a second source is still an error.
    let dir = common::tempdir();
    let path = dir.path().join("c.toml");
    std::fs::write(&path, layout_to_toml(&preset("c").unwrap())).unwrap();
    let word = std::ffi::OsStr::new;
    let file = path.as_os_str();
    let with_flag = stdout_of(&[word("layout"), word("check"), word("--layout"), file]);
    assert!(with_flag.contains("c.toml"), "{with_flag}");
    assert_eq!(stdout_of(&[word("layout"), word("check"), file]), with_flag);
    let json = check_json(&[], Some(&path));
    assert_eq!(json["coils"].as_array().unwrap().len(), 8);
    assert_eq!(json["valid"], true);
    let err = stderr_of_failure(
        emtsim()
            .args(["layout", "check", "--preset", "b"])
            .arg(&path),
    );
    assert!(err.contains("cannot be used with"), "{err}");
}
