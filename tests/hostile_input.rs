//! The cases of issue 11 that a hostile but ordinary user found: each test is named after what
//! broke, and checks the one-line error (file, 1-based line, field in the user's units, exit code
//! 2) or the result that replaced the silent failure.

mod common;

use assert_cmd::Command;
use emtsim::sim::layout_file::{layout_to_toml, save_layout};
use emtsim::sim::pose6_csv::voltage6_header;
use emtsim::sim::presets::preset;
use std::path::{Path, PathBuf};

fn emtsim() -> Command {
    Command::cargo_bin("emtsim").unwrap()
}

/// Runs emtsim with `args`, expects exit code 2 and returns the single stderr line.
fn fails(args: &[&str]) -> String {
    let out = emtsim().args(args).assert().code(2).get_output().clone();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(err.starts_with("emtsim: error: "), "{err}");
    err
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn b_layout(dir: &Path) -> PathBuf {
    let p = dir.join("b.toml");
    save_layout(&preset("b").unwrap(), &p).unwrap();
    p
}

#[test]
fn a_tiny_search_step_is_refused_by_its_limit_instead_of_aborting() {
    let dir = common::tempdir();
    let layout = b_layout(dir.path());
    let volts = write(
        dir.path(),
        "u.csv",
        "u1_v,u2_v,u3_v,u4_v,u5_v,u6_v,u7_v,u8_v\n1,2,3,4,5,6,7,8\n",
    );
    search_limits_are_checked(&layout, &volts, &dir.path().join("s.csv"));
}

#[test]
fn a_tiny_6dof_search_step_is_refused_by_its_limit_as_the_5dof_one() {
    let dir = common::tempdir();
    let layout = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml"));
    let header = voltage6_header(2, 8);
    let volts = write(
        dir.path(),
        "u.csv",
        &format!("{}\n{}\n", header.join(","), vec!["0.001"; 16].join(",")),
    );
    search_limits_are_checked(layout, &volts, &dir.path().join("s.csv"));
}

/// `solve` of `layout` without `--init` refuses a step below its range and a grid over its
/// size limit, each naming itself, and writes nothing.
fn search_limits_are_checked(layout: &Path, volts: &Path, out: &Path) {
    let solve = |extra: &[&str]| {
        let mut args = vec![
            "solve",
            "--layout",
            s(layout),
            "--voltages",
            s(volts),
            "--out",
            s(out),
        ];
        args.extend(extra);
        fails(&args)
    };
    // 0.01 mm was in range of nothing: the step's own range names it.
    let err = solve(&["--search-step-mm", "0.01"]);
    assert!(
        err.contains("--search-step-mm") && err.contains("valid range"),
        "{err}"
    );
    // A valid step over a huge box: the grid-point limit names itself.
    let err = solve(&[
        "--search-step-mm",
        "1",
        "--search-mm",
        "-5000,5000,-5000,5000,0,5000",
    ]);
    assert!(
        err.contains("search grid points is more than the limit of 1000000"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn an_absurd_noise_level_is_refused_not_reported_as_zero_error() {
    for args in [
        &["accuracy", "--preset", "b", "--noise-dbw", "1000"][..],
        &[
            "crlb",
            "--preset",
            "b",
            "--noise-dbw",
            "1000",
            "--csv",
            "/dev/null",
        ][..],
        &["experiment", "kalman", "--noise-dbw", "1000"][..],
    ] {
        let err = fails(args);
        assert!(
            err.contains("--noise-dbw: 1000 dBW is outside the valid range -300 to -20 dBW"),
            "{err}"
        );
    }
    let dir = common::tempdir();
    let layout = b_layout(dir.path());
    let poses = write(
        dir.path(),
        "p.csv",
        "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,300,0,0\n",
    );
    let out = dir.path().join("u.csv");
    let err = fails(&[
        "forward",
        "--layout",
        s(&layout),
        "--poses",
        s(&poses),
        "--out",
        s(&out),
        "--noise-dbw",
        "10000",
    ]);
    assert!(
        err.contains("--noise-dbw") && err.contains("valid range"),
        "{err}"
    );
    assert!(!out.exists(), "a file with inf was written");
}

#[test]
fn a_huge_radius_is_refused_not_turned_into_nan_voltages() {
    let dir = common::tempdir();
    let text =
        layout_to_toml(&preset("b").unwrap()).replacen("radius_mm = 15.0", "radius_mm = 1e300", 1);
    let line = text.lines().position(|l| l.contains("1e300")).unwrap() + 1;
    let p = write(dir.path(), "big.toml", &text);
    let err = fails(&["accuracy", "--layout", s(&p)]);
    assert!(
        err.contains(&format!("big.toml:{line}: transmitter: radius_mm: 1e300 mm is outside the valid range 0.01 to 1000 mm")),
        "{err}"
    );
    let err = fails(&[
        "evaluate-objective",
        "--layout",
        s(&p),
        "--objective",
        "min-rmse",
    ]);
    assert!(err.contains("radius_mm"), "{err}");
}

#[test]
fn a_huge_process_noise_is_refused_not_giving_null_rms() {
    let err = fails(&["experiment", "kalman", "--process-accel-mm-s2", "1e300"]);
    assert!(
        err.contains(
            "--process-accel-mm-s2: 1e300 mm/s² is outside the valid range 0 to 1e6 mm/s²"
        ),
        "{err}"
    );
}

#[test]
fn a_negative_transmitter_radius_is_reported_in_mm_in_its_own_section() {
    let dir = common::tempdir();
    let text =
        layout_to_toml(&preset("b").unwrap()).replacen("radius_mm = 15.0", "radius_mm = -15", 1);
    let line = text.lines().position(|l| l == "radius_mm = -15").unwrap() + 1;
    let p = write(dir.path(), "neg.toml", &text);
    let err = fails(&["accuracy", "--layout", s(&p)]);
    assert!(
        err.contains(&format!(
            "neg.toml:{line}: transmitter: radius_mm: -15 mm is outside"
        )),
        "{err}"
    );
    assert!(!err.contains("0.015"), "{err}");
}

#[test]
fn a_duplicate_table_names_its_line() {
    let dir = common::tempdir();
    let text = layout_to_toml(&preset("b").unwrap());
    let dup = format!("{text}\n[transmitter]\nturns = 3\n");
    let line = dup.lines().filter(|l| *l == "[transmitter]").count();
    assert_eq!(line, 2);
    let want = dup
        .lines()
        .enumerate()
        .filter(|(_, l)| *l == "[transmitter]")
        .nth(1)
        .unwrap()
        .0
        + 1;
    let p = write(dir.path(), "dup.toml", &dup);
    let err = fails(&["accuracy", "--layout", s(&p)]);
    assert!(
        err.contains(&format!("dup.toml:{want}: [transmitter]: ")),
        "{err}"
    );
}

#[test]
fn four_coils_name_a_real_line_not_zero() {
    let dir = common::tempdir();
    let mut layout = preset("b").unwrap();
    layout.coils.truncate(4);
    let text = layout_to_toml(&layout);
    let last_coil = text
        .lines()
        .enumerate()
        .filter(|(_, l)| *l == "[[coil]]")
        .last()
        .unwrap()
        .0
        + 1;
    let p = write(dir.path(), "four.toml", &text);
    let err = fails(&["accuracy", "--layout", s(&p)]);
    assert!(
        err.contains(&format!("four.toml:{last_coil}: coil:")),
        "{err}"
    );
    assert!(!err.contains(":0:"), "{err}");
}

#[test]
fn too_many_coils_are_refused_by_the_coil_limit() {
    let dir = common::tempdir();
    let layout = common::random_layout(3, 300);
    let text = layout_to_toml(&layout);
    let nth = text
        .lines()
        .enumerate()
        .filter(|(_, l)| *l == "[[coil]]")
        .nth(256)
        .unwrap()
        .0
        + 1;
    let p = write(dir.path(), "many.toml", &text);
    let err = fails(&["accuracy", "--layout", s(&p)]);
    assert!(
        err.contains(&format!(
            "many.toml:{nth}: coil: 300 transmitter coils is more than the limit of 256"
        )),
        "{err}"
    );
}

#[test]
fn a_pose_on_a_coil_centre_names_the_file_and_its_1_based_line() {
    let dir = common::tempdir();
    // Coil 1 of layout b is at (-60, 50, 0) mm; the pose is on line 4 (after a header and 2 rows).
    let poses = write(
        dir.path(),
        "p.csv",
        "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,300,0,0\n10,0,300,0,0\n-60,50,0,0,0\n",
    );
    let err = fails(&["accuracy", "--preset", "b", "--poses", s(&poses)]);
    assert!(
        err.contains("p.csv:4: x_mm,y_mm,z_mm: the pose is at the centre of coil 1"),
        "{err}"
    );
}

#[test]
fn a_bad_value_after_empty_lines_names_its_own_line_not_the_first_empty_one() {
    let dir = common::tempdir();
    // The `csv` crate puts the first record after empty lines on the first of them
    // (BurntSushi/rust-csv#208): 'x' on line 6 was reported on line 3.
    for (name, text, line) in [
        (
            "lf.csv",
            "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,300,0,0\n\n\n\nx,50,0,0,0\n",
            6,
        ),
        (
            "crlf.csv",
            "x_mm,y_mm,z_mm,phi_deg,theta_deg\r\n0,0,300,0,0\r\n\r\n\r\nx,50,0,0,0\r\n",
            5,
        ),
        (
            "first.csv",
            "x_mm,y_mm,z_mm,phi_deg,theta_deg\n\nx,50,0,0,0\n",
            3,
        ),
        (
            "none.csv",
            "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,300,0,0\nx,50,0,0,0\n",
            3,
        ),
    ] {
        let poses = write(dir.path(), name, text);
        let err = fails(&["accuracy", "--preset", "b", "--poses", s(&poses)]);
        assert!(
            err.contains(&format!("{name}:{line}: x_mm: 'x' is not a number")),
            "{err}"
        );
    }
    // And a row after them that is well formed but on a coil: its line too.
    let poses = write(
        dir.path(),
        "coil.csv",
        "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,300,0,0\n\n-60,50,0,0,0\n",
    );
    let err = fails(&["accuracy", "--preset", "b", "--poses", s(&poses)]);
    assert!(err.contains("coil.csv:4: x_mm,y_mm,z_mm:"), "{err}");
}

#[test]
fn a_far_away_pose_is_out_of_range_not_on_a_coil() {
    let dir = common::tempdir();
    let poses = write(
        dir.path(),
        "p.csv",
        "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,300,0,0\n1e300,0,300,0,0\n",
    );
    let err = fails(&["accuracy", "--preset", "b", "--poses", s(&poses)]);
    assert!(
        err.contains("p.csv:3: x_mm: 1e300 mm is outside the valid range -10000 to 10000 mm"),
        "{err}"
    );
}

#[test]
fn a_far_away_6dof_pose_or_a_huge_quaternion_is_out_of_range_not_nan_voltages() {
    let dir = common::tempdir();
    let layout = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");
    let out = dir.path().join("u.csv");
    for (row, expected) in [
        (
            "1e300,0,300,1,0,0,0",
            "p.csv:3: x_mm: 1e300 mm is outside the valid range -10000 to 10000 mm",
        ),
        (
            "0,0,300,1e300,0,0,0",
            "p.csv:3: qw: 1e300 is outside the valid range -1000 to 1000",
        ),
    ] {
        let poses = write(
            dir.path(),
            "p.csv",
            &format!("x_mm,y_mm,z_mm,qw,qx,qy,qz\n0,0,300,1,0,0,0\n{row}\n"),
        );
        for command in ["forward", "accuracy"] {
            let mut args = vec![command, "--layout", layout, "--poses", s(&poses)];
            if command == "forward" {
                args.extend(["--out", s(&out)]);
            }
            let err = fails(&args);
            assert!(err.contains(expected), "{command}: {err}");
        }
        assert!(!out.exists());
    }
}

#[test]
fn a_6dof_pose_on_a_transmitter_or_a_zero_quaternion_names_its_line_once() {
    let dir = common::tempdir();
    let layout = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");
    // Transmitter 2 of b is at (−20, 50, 0) mm; the sensor's coil 1 sits 2 mm below its centre.
    // After a blank line the pose is on line 4. `accuracy` said "pose 2 is on coil 2", with no
    // file or line; a zero quaternion read "qw: qw: the quaternion is zero".
    let poses = write(
        dir.path(),
        "p.csv",
        "x_mm,y_mm,z_mm,qw,qx,qy,qz\n0,0,300,1,0,0,0\n\n-20,50,2,1,0,0,0\n",
    );
    let err = fails(&["accuracy", "--layout", layout, "--poses", s(&poses)]);
    assert!(
        err.contains("p.csv:4: x_mm,y_mm,z_mm: a sensor coil is at the centre of transmitter 2"),
        "{err}"
    );
    let zero = write(
        dir.path(),
        "z.csv",
        "x_mm,y_mm,z_mm,qw,qx,qy,qz\n0,0,300,0,0,0,0\n",
    );
    for command in ["accuracy", "forward"] {
        let out = dir.path().join("u.csv");
        let mut args = vec![command, "--layout", layout, "--poses", s(&zero)];
        if command == "forward" {
            args.extend(["--out", s(&out)]);
        }
        let err = fails(&args);
        assert!(
            err.contains("z.csv:2: qw: the quaternion is zero") && !err.contains("qw: qw"),
            "{command}: {err}"
        );
    }
}

#[test]
fn a_6dof_voltage_out_of_range_is_refused_naming_its_column() {
    let dir = common::tempdir();
    let layout = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");
    let header = voltage6_header(2, 8);
    let mut row = vec!["0.001"; 16];
    row[9] = "1e300";
    let volts = write(
        dir.path(),
        "u.csv",
        &format!("{}\n{}\n", header.join(","), row.join(",")),
    );
    let out = dir.path().join("s.csv");
    let err = fails(&[
        "solve",
        "--layout",
        layout,
        "--voltages",
        s(&volts),
        "--out",
        s(&out),
    ]);
    assert!(
        err.contains("u.csv:2: u2_2_v: 1e300 V is outside the valid range -1e6 to 1e6 V"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn an_unsolvable_voltage_row_fails_that_row_not_the_run() {
    let dir = common::tempdir();
    let layout_path = b_layout(dir.path());
    let layout = preset("b").unwrap();
    let model = emtsim::sim::ForwardModel::new(&layout).unwrap();
    let truth = emtsim::sim::Pose::from_mm_deg(20.0, -30.0, 250.0, 30.0, 60.0);
    let u = model.voltages_vec(&truth).unwrap();
    let row = u
        .iter()
        .map(|v| format!("{v}"))
        .collect::<Vec<_>>()
        .join(",");
    let volts = write(
        dir.path(),
        "u.csv",
        &format!("u1_v,u2_v,u3_v,u4_v,u5_v,u6_v,u7_v,u8_v\n{row}\n0,0,0,0,0,0,0,0\n{row}\n"),
    );
    let (err, text) =
        solve_with_unsolvable_rows(s(&layout_path), &volts, &dir.path().join("s.csv"));
    assert!(err.contains("1 of 3 rows could not be solved"), "{err}");
    assert!(err.contains("u.csv:3:"), "{err}");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4, "{text}");
    for k in [1, 3] {
        let f: Vec<&str> = lines[k].split(',').collect();
        let x: f64 = f[0].parse().unwrap();
        assert!((x - 20.0).abs() < 1e-6, "{}", lines[k]);
        assert_eq!(f[7], "true");
        assert_eq!(f[8], "");
    }
    let f: Vec<&str> = lines[2].split(',').collect();
    assert_eq!(
        &f[..8],
        &["", "", "", "", "", "", "0", "false"],
        "{}",
        lines[2]
    );
    assert!(!f[8].is_empty(), "no reason: {}", lines[2]);
    assert!(!text.contains("NaN") && !text.contains("inf"), "{text}");
}

/// `solve` of `layout` on `volts` into `out`, which succeeds though rows cannot be solved: its
/// stderr (the warning) and the solves file.
fn solve_with_unsolvable_rows(layout: &str, volts: &Path, out: &Path) -> (String, String) {
    let run = emtsim()
        .args([
            "solve",
            "--layout",
            layout,
            "--voltages",
            s(volts),
            "--out",
            s(out),
        ])
        .assert()
        .success();
    let err = String::from_utf8_lossy(&run.get_output().stderr).to_string();
    (err, std::fs::read_to_string(out).unwrap())
}

#[test]
fn the_unsolvable_row_warning_names_its_real_line_after_empty_lines_5_and_6_dof() {
    let dir = common::tempdir();
    let b6 = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");
    let model = emtsim::sim::ForwardModel::new(&preset("b").unwrap()).unwrap();
    let truth = emtsim::sim::Pose::from_mm_deg(20.0, -30.0, 250.0, 30.0, 60.0);
    let u5 = model.voltages_vec(&truth).unwrap();
    let layout6 = emtsim::sim::layout_file::load_layout(Path::new(b6)).unwrap();
    let model6 = emtsim::sim::ForwardModel::new(&layout6).unwrap();
    let truth6 =
        emtsim::sim::pose6::Pose6::from_mm_quat([20.0, -30.0, 250.0, 1.0, 0.0, 0.0, 0.0]).unwrap();
    let mut u6 = vec![0.0; 16];
    emtsim::sim::pose6_solver::voltages6(&model6, &layout6.sensor_coils, &truth6, &mut u6).unwrap();
    let join = |u: &[f64]| {
        u.iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    let header6 = voltage6_header(2, 8);
    for (layout, header, row, zeros) in [
        (
            s(&b_layout(dir.path())).to_string(),
            "u1_v,u2_v,u3_v,u4_v,u5_v,u6_v,u7_v,u8_v".to_string(),
            join(&u5),
            ["0"; 8].join(","),
        ),
        (
            b6.to_string(),
            header6.join(","),
            join(&u6),
            vec!["0"; 16].join(","),
        ),
    ] {
        // The all-zero row is on line 5, after an empty line; the file is read whole.
        let volts = write(
            dir.path(),
            "u.csv",
            &format!("{header}\n{row}\n\n{row}\n{zeros}\n"),
        );
        let (err, _) = solve_with_unsolvable_rows(&layout, &volts, &dir.path().join("s.csv"));
        assert!(
            err.contains("1 of 3 rows could not be solved") && err.contains("u.csv:5:"),
            "{layout}: {err}"
        );
    }
}

#[test]
fn a_10_mb_field_and_a_nul_byte_are_not_echoed() {
    let dir = common::tempdir();
    let big = "9".repeat(10_000_000) + "x";
    let poses = write(
        dir.path(),
        "p.csv",
        &format!("x_mm,y_mm,z_mm,phi_deg,theta_deg\n{big},0,300,0,0\n"),
    );
    let err = fails(&["accuracy", "--preset", "b", "--poses", s(&poses)]);
    assert!(
        err.len() < 400,
        "{} bytes: {}",
        err.len(),
        &err[..400.min(err.len())]
    );
    assert!(err.contains("p.csv:2: x_mm:"), "{err}");
    let nul = write(
        dir.path(),
        "nul.csv",
        "x_mm,y_mm,z_mm,phi_deg,theta_deg\n1\u{0}2,0,300,0,0\n",
    );
    let err = fails(&["accuracy", "--preset", "b", "--poses", s(&nul)]);
    assert!(!err.contains('\0'), "{err:?}");
    assert!(err.contains("'1\\02'"), "{err}");
    // The same in a layout: a 10 MB string where a number belongs.
    let text = layout_to_toml(&preset("b").unwrap()).replacen(
        "x_mm = -60.0",
        &format!("x_mm = \"{}\"", "a".repeat(10_000_000)),
        1,
    );
    let p = write(dir.path(), "big.toml", &text);
    let err = fails(&["accuracy", "--layout", s(&p)]);
    assert!(err.len() < 400, "{} bytes", err.len());
    assert!(err.contains("big.toml:"), "{err}");
}

#[test]
fn restart_coils_beyond_the_layout_are_refused() {
    let dir = common::tempdir();
    let out = dir.path().join("o.toml");
    let err = fails(&[
        "optimize",
        "--preset",
        "b",
        "--objective",
        "max-voltage",
        "--region",
        "box",
        "--restart-coils",
        "99",
        "--out",
        s(&out),
    ]);
    assert!(
        err.contains("--restart-coils: 99 is outside 1 to 8"),
        "{err}"
    );
    let err = fails(&[
        "optimize",
        "--preset",
        "b",
        "--objective",
        "max-voltage",
        "--region",
        "box",
        "--max-evals",
        "1000000000000",
        "--out",
        s(&out),
    ]);
    assert!(
        err.contains("is more than the limit of 100000000 evaluations"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn output_paths_are_checked_before_the_work() {
    let dir = common::tempdir();
    // optimize: a missing folder for --out fails at once (a budget of a whole run would show).
    let err = fails(&[
        "optimize",
        "--preset",
        "b",
        "--objective",
        "max-voltage",
        "--region",
        "box",
        "--out",
        s(&dir.path().join("nodir/o.toml")),
    ]);
    assert!(
        err.contains("--out") && err.contains("does not exist"),
        "{err}"
    );
    // calibrate: a bad --history no longer writes --out first.
    let layout = b_layout(dir.path());
    let poses = write(
        dir.path(),
        "p.csv",
        "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,300,0,0\n",
    );
    let volts = write(
        dir.path(),
        "u.csv",
        "u1_v,u2_v,u3_v,u4_v,u5_v,u6_v,u7_v,u8_v\n1,2,3,4,5,6,7,8\n",
    );
    let out = dir.path().join("cal.toml");
    let err = fails(&[
        "calibrate",
        "--layout",
        s(&layout),
        "--poses",
        s(&poses),
        "--voltages",
        s(&volts),
        "--out",
        s(&out),
        "--history",
        "/nonexist/h.csv",
    ]);
    assert!(err.contains("--history /nonexist/h.csv"), "{err}");
    assert!(!out.exists(), "--out was written before --history failed");
    for args in [
        &["accuracy", "--preset", "b", "--csv", "/nonexist/a.csv"][..],
        &["table3", "--csv", "/nonexist/t.csv"][..],
        &["crlb", "--preset", "b", "--csv", "/nonexist/c.csv"][..],
        &["experiment", "kalman", "--csv", "/nonexist/k.csv"][..],
        &["experiment", "calibration", "--history", "/nonexist/h.csv"][..],
    ] {
        let err = fails(args);
        assert!(
            err.contains("/nonexist/") && err.contains("does not exist"),
            "{err}"
        );
    }
}

#[test]
fn a_report_folder_with_foreign_files_is_refused_before_the_work() {
    let dir = common::tempdir();
    let out = dir.path().join("mine");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("thesis.tex"), "precious").unwrap();
    let err = fails(&["report", "--preset", "b", "--out", s(&out)]);
    assert!(err.contains("not an emtsim report"), "{err}");
    assert_eq!(
        std::fs::read_to_string(out.join("thesis.tex")).unwrap(),
        "precious"
    );
}

#[test]
fn closed_stdout_is_an_error_not_silent_loss() {
    let bin = assert_cmd::cargo::cargo_bin("emtsim");
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg("\"$0\" accuracy --preset b >&-")
        .arg(&bin)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("standard output is closed"), "{err}");
}

#[test]
fn a_report_is_reproducible_and_replaces_an_earlier_one_whole() {
    let dir = common::tempdir();
    let out = dir.path().join("r");
    let run = || {
        emtsim()
            .args(["report", "--preset", "b", "--seed", "2", "--out", s(&out)])
            .assert()
            .success();
    };
    let files = |dir: &Path| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read(e.path()).unwrap(),
                )
            })
            .collect();
        v.sort();
        v
    };
    run();
    let first = files(&out);
    // A stale file from another run: the new report replaces the folder as a whole.
    std::fs::write(out.join("stale.png"), "old run").unwrap();
    run();
    let second = files(&out);
    assert!(!out.join("stale.png").exists(), "the folder mixes two runs");
    assert_eq!(
        first.iter().map(|f| &f.0).collect::<Vec<_>>(),
        second.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((name, a), (_, b)) in first.iter().zip(&second) {
        assert!(
            a == b,
            "{name} differs between two runs with the same inputs"
        );
    }
    let summary = String::from_utf8(
        first
            .iter()
            .find(|f| f.0 == "accuracy_summary.json")
            .unwrap()
            .1
            .clone(),
    )
    .unwrap();
    assert!(!summary.contains("elapsed"), "{summary}");
    // Nothing but the report is left beside it.
    let beside: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(beside, vec!["r".to_string()]);
}
