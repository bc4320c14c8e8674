//! Bad input: a clear one-line error naming file, line and field; exit code 2; no panic; nothing
//! half written.

mod common;

use assert_cmd::Command;
use emtsim::sim::layout_file::{layout_to_toml, save_layout};
use emtsim::sim::presets::preset;
use std::path::{Path, PathBuf};

/// Runs emtsim, expects exit code 2 and returns the single stderr line.
fn fails(args: &[&str], paths: &[&Path]) -> String {
    let mut cmd = Command::cargo_bin("emtsim").unwrap();
    cmd.args(args);
    for p in paths {
        cmd.arg(p);
    }
    let out = cmd.assert().code(2).get_output().clone();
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

fn layout_text() -> String {
    layout_to_toml(&preset("b").unwrap())
}

#[test]
fn malformed_toml_names_the_line() {
    let dir = common::tempdir();
    let text = layout_text().replacen("x_mm = -60.0", "x_mm = -60.0.0", 1);
    let line = text.lines().position(|l| l.contains("-60.0.0")).unwrap() + 1;
    let p = write(dir.path(), "bad.toml", &text);
    let err = fails(&["accuracy", "--layout"], &[&p]);
    assert!(
        err.contains(&format!("bad.toml:{line}:")) && err.contains("x_mm"),
        "{err}"
    );
}

#[test]
fn unknown_key_is_an_error_naming_it() {
    let dir = common::tempdir();
    let text = layout_text().replacen("y_mm = 50.0", "y_mm = 50.0\ncolour = \"red\"", 1);
    let line = text.lines().position(|l| l.starts_with("colour")).unwrap() + 1;
    let p = write(dir.path(), "unknown.toml", &text);
    let err = fails(&["accuracy", "--layout"], &[&p]);
    assert!(
        err.contains(&format!("unknown.toml:{line}:")) && err.contains("colour"),
        "{err}"
    );
}

#[test]
fn nan_is_rejected_with_its_coil_and_line() {
    let dir = common::tempdir();
    let mut lines: Vec<String> = layout_text().lines().map(String::from).collect();
    // The third coil's z_mm.
    let idx = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.starts_with("z_mm"))
        .nth(2)
        .unwrap()
        .0;
    lines[idx] = "z_mm = nan".into();
    let p = write(dir.path(), "nan.toml", &lines.join("\n"));
    let err = fails(&["accuracy", "--layout"], &[&p]);
    assert!(
        err.contains(&format!("nan.toml:{}:", idx + 1)) && err.contains("coil 3: z_mm"),
        "{err}"
    );
}

#[test]
fn fewer_than_five_coils_is_rejected() {
    let dir = common::tempdir();
    let mut layout = preset("b").unwrap();
    layout.coils.truncate(4);
    let text: String = layout_to_toml(&layout);
    let p = write(dir.path(), "four.toml", &text);
    let err = fails(&["accuracy", "--layout"], &[&p]);
    assert!(
        err.contains("four.toml") && err.contains("at least 5"),
        "{err}"
    );
}

#[test]
fn two_coils_at_one_place_are_rejected() {
    let dir = common::tempdir();
    let mut layout = preset("b").unwrap();
    layout.coils[5].position = layout.coils[1].position;
    let p = dir.path().join("same.toml");
    std::fs::write(&p, layout_to_toml(&layout)).unwrap();
    let err = fails(&["accuracy", "--layout"], &[&p]);
    assert!(
        err.contains("same.toml:") && err.contains("coil 6") && err.contains("coil 2"),
        "{err}"
    );
}

#[test]
fn a_pose_on_a_coil_centre_is_rejected_and_no_output_is_written() {
    let dir = common::tempdir();
    let layout = dir.path().join("b.toml");
    save_layout(&preset("b").unwrap(), &layout).unwrap();
    let poses = write(
        dir.path(),
        "poses.csv",
        "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,300,0,0\n-20,50,0,10,10\n",
    );
    let out = dir.path().join("u.csv");
    std::fs::write(&out, "precious").unwrap();
    let err = fails(
        &["forward", "--layout"],
        &[
            &layout,
            Path::new("--poses"),
            &poses,
            Path::new("--out"),
            &out,
        ],
    );
    assert!(
        err.contains("poses.csv:3:") && err.contains("coil 2"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "precious",
        "an existing file was overwritten"
    );
}

#[test]
fn a_csv_with_a_wrong_header_is_rejected() {
    let dir = common::tempdir();
    let poses = write(dir.path(), "p.csv", "x,y,z,phi,theta\n0,0,300,0,0\n");
    let err = fails(&["accuracy", "--preset", "b", "--poses"], &[&poses]);
    assert!(err.contains("p.csv:1:") && err.contains("header"), "{err}");
}

#[test]
fn a_non_number_in_a_csv_names_line_and_column() {
    let dir = common::tempdir();
    let layout = dir.path().join("b.toml");
    save_layout(&preset("b").unwrap(), &layout).unwrap();
    let volts = write(
        dir.path(),
        "u.csv",
        "u1_v,u2_v,u3_v,u4_v,u5_v,u6_v,u7_v,u8_v\n1,2,3,4,5,6,7,8\n1,2,x,4,5,6,7,8\n",
    );
    let out = dir.path().join("s.csv");
    let err = fails(
        &["solve", "--layout"],
        &[
            &layout,
            Path::new("--voltages"),
            &volts,
            Path::new("--out"),
            &out,
        ],
    );
    assert!(err.contains("u.csv:3:") && err.contains("u3_v"), "{err}");
    assert!(!out.exists());
}

#[test]
fn wrong_number_of_voltage_columns_is_rejected() {
    let dir = common::tempdir();
    let layout = dir.path().join("b.toml");
    save_layout(&preset("b").unwrap(), &layout).unwrap();
    let volts = write(dir.path(), "u.csv", "u1_v,u2_v,u3_v\n1,2,3\n");
    let out = dir.path().join("s.csv");
    let err = fails(
        &["solve", "--layout"],
        &[
            &layout,
            Path::new("--voltages"),
            &volts,
            Path::new("--out"),
            &out,
        ],
    );
    assert!(err.contains("u.csv:1:") && err.contains("header"), "{err}");
}

#[test]
fn a_short_row_names_its_line_and_the_columns_it_needs() {
    // The message was the csv crate's ("CSV error: record 1 (line: 2, byte: 33): found record
    // with 4 fields, but the previous record has 5 fields"), naming neither the columns nor the
    // count the file needs.
    let dir = common::tempdir();
    let poses = write(
        dir.path(),
        "p.csv",
        "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,200,0,30\n1,2,300,4\n",
    );
    let out = dir.path().join("u.csv");
    let err = fails(
        &["forward", "--preset", "b", "--poses"],
        &[&poses, Path::new("--out"), &out],
    );
    assert!(
        err.contains("p.csv:3: row: 4 fields, expected 5 (x_mm,y_mm,z_mm,phi_deg,theta_deg)"),
        "{err}"
    );
    assert!(!out.exists(), "an output was left behind");
}

#[test]
fn an_unknown_preset_and_a_missing_file_are_clear() {
    let err = fails(&["accuracy", "--preset", "z"], &[]);
    assert!(err.contains("unknown preset 'z'"), "{err}");
    let err = fails(&["accuracy", "--layout", "/nonexistent/layout.toml"], &[]);
    assert!(err.contains("/nonexistent/layout.toml"), "{err}");
}

#[test]
fn a_negative_seed_is_an_invalid_value_on_one_line() {
    // clap took "-1" for an unknown option and printed usage over several lines.
    let err = fails(&["accuracy", "--preset", "b", "--seed", "-1"], &[]);
    assert!(err.contains("invalid value '-1' for '--seed"), "{err}");
    assert!(err.contains("emtsim accuracy --help"), "{err}");
    let err = fails(&["experiment", "kalman", "--seed", "-3"], &[]);
    assert!(err.contains("'--seed"), "{err}");
    assert!(err.contains("emtsim experiment kalman --help"), "{err}");
}

#[test]
fn usage_errors_are_one_line_with_exit_code_2() {
    for args in [
        &["accuracy", "--preset", "b", "--bogus"][..],
        &["accuracy"][..],
        &["experiment", "kalman", "--measurement-std-mm", "1"][..],
        &[
            "optimize",
            "--preset",
            "b",
            "--objective",
            "bogus",
            "--region",
            "box",
            "--out",
            "x.toml",
        ][..],
        &["no-such-command"][..],
    ] {
        let err = fails(args, &[]);
        assert!(err.starts_with("emtsim: error: "), "{err}");
        assert!(!err.contains("Usage:"), "{err}");
    }
    // Negative values still reach the commands that take them.
    let err = fails(
        &[
            "solve",
            "--layout",
            "x.toml",
            "--voltages",
            "u.csv",
            "--out",
            "o.csv",
            "--residual-tol-v",
            "-1",
        ],
        &[],
    );
    assert!(err.contains("x.toml"), "{err}");
}
