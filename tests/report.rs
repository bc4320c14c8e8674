//! `emtsim report` end to end: every listed file, with the expected CSV headers, PNGs of the
//! stated sizes, an index that references every file; clear errors and nothing half written on
//! bad output folders or failures.

mod common;

use assert_cmd::Command;
use emtsim::cli::crlb::CRLB_HEADER;
use emtsim::cli::report::{Report, ReportFile, SUMMARY_HEADER, Section};
use emtsim::sim::SimError;
use emtsim::sim::csv_io::ACCURACY_HEADER;
use emtsim::sim::layout_file::save_layout;
use emtsim::sim::presets::preset;
use std::path::Path;

fn emtsim() -> Command {
    Command::cargo_bin("emtsim").unwrap()
}

/// The files of a report and the (width, height) of each PNG.
const PNGS: [(&str, (u32, u32)); 15] = [
    ("layout_3d.png", (1200, 900)),
    ("accuracy_position_map.png", (1650, 1000)),
    ("accuracy_axis_map.png", (1650, 1000)),
    ("accuracy_position_hist.png", (1200, 800)),
    ("accuracy_orientation_hist.png", (1200, 800)),
    ("accuracy_by_pose.png", (1400, 1000)),
    ("crlb_position_map.png", (1650, 1000)),
    ("crlb_axis_map.png", (1650, 1000)),
    ("crlb_error_vs_bound.png", (1200, 800)),
    ("calibration_convergence.png", (1860, 1100)),
    ("kalman_position.png", (1400, 1200)),
    ("kalman_angles.png", (1400, 1000)),
    ("kalman_errors.png", (1400, 1000)),
    ("kalman_trajectory_3d.png", (1200, 900)),
    ("model_error_by_layer.png", (1200, 800)),
];

const DATA: [&str; 11] = [
    "model_error.csv",
    "layout.toml",
    "accuracy.csv",
    "accuracy_summary.csv",
    "accuracy_summary.json",
    "crlb.csv",
    "calibration_history.csv",
    "calibration_summary.json",
    "kalman.csv",
    "kalman_summary.json",
    "index.md",
];

fn header_of(path: &Path) -> String {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string()
}

fn rows_of(path: &Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().count() - 1
}

fn no_temp_files(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(!name.starts_with(".emtsim-"), "temporary file left: {name}");
    }
}

#[test]
fn report_for_preset_b_writes_every_file() {
    let dir = common::tempdir();
    let out = dir.path().join("report b");
    let stdout = emtsim()
        .args(["report", "--preset", "b", "--seed", "3", "--out"])
        .arg(&out)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    assert!(String::from_utf8_lossy(&stdout).contains("index.html"));

    for (name, size) in PNGS {
        let img = image::open(out.join(name))
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .to_rgb8();
        assert_eq!(img.dimensions(), size, "{name}");
        let colours: std::collections::HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
        assert!(colours.len() > 50, "{name}: {} colours", colours.len());
    }
    for name in DATA {
        assert!(out.join(name).is_file(), "{name} missing");
    }
    no_temp_files(&out);

    // The layout file reloads to the preset.
    let reloaded = emtsim::sim::layout_file::load_layout(&out.join("layout.toml")).unwrap();
    let b = preset("b").unwrap();
    assert_eq!(reloaded.coils.len(), b.coils.len());
    for (r, c) in reloaded.coils.iter().zip(&b.coils) {
        // Round trip through mm and degrees: equal to the last bits.
        assert!(r.position.distance(c.position) < 1e-12, "{r:?} vs {c:?}");
        assert!(
            (r.phi - c.phi).abs() < 1e-12 && (r.theta - c.theta).abs() < 1e-12,
            "{r:?} vs {c:?}"
        );
    }

    // CSV headers and sizes.
    assert_eq!(
        header_of(&out.join("accuracy.csv")),
        ACCURACY_HEADER.join(",")
    );
    assert_eq!(rows_of(&out.join("accuracy.csv")), 726);
    assert_eq!(
        header_of(&out.join("accuracy_summary.csv")),
        SUMMARY_HEADER.join(",")
    );
    assert_eq!(
        header_of(&out.join("crlb.csv")),
        "x_mm,y_mm,z_mm,phi_deg,theta_deg,position_std_mm,axis_std_deg"
    );
    assert_eq!(header_of(&out.join("crlb.csv")), CRLB_HEADER.join(","));
    assert_eq!(rows_of(&out.join("crlb.csv")), 726);
    assert_eq!(
        header_of(&out.join("calibration_history.csv")),
        "scale,noise_dbw,iteration,residual_v,coil_position_error_sum_mm,coil_orientation_error_sum_deg,\
         max_coil_position_error_mm,max_coil_orientation_error_deg"
    );
    // The core's Kalman format, the same as `experiment kalman --csv` and the workbench's.
    assert_eq!(
        header_of(&out.join("kalman.csv")),
        emtsim::experiments::kalman_experiment::KALMAN_CSV_HEADER.join(",")
    );
    assert_eq!(rows_of(&out.join("kalman.csv")), 100);

    // The summary is the one `emtsim accuracy --json` prints for the same run.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("accuracy_summary.json")).unwrap())
            .unwrap();
    let direct = emtsim()
        .args(["accuracy", "--preset", "b", "--seed", "3", "--json"])
        .assert()
        .success();
    let direct: serde_json::Value = serde_json::from_slice(&direct.get_output().stdout).unwrap();
    for key in ["position_mm", "orientation_deg", "axis_deg"] {
        assert_eq!(summary[key], direct[key], "{key}");
    }
    // Calibration: nine runs, the noise-free ones back to the true coils (issue 3's 1e-3 mm / °).
    let cal: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("calibration_summary.json")).unwrap(),
    )
    .unwrap();
    let runs = cal["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 9);
    for r in runs.iter().filter(|r| r["noise_dbw"].is_null()) {
        assert!(
            r["max_coil_position_error_mm"]["after"].as_f64().unwrap() < 1e-3,
            "{r}"
        );
        assert!(
            r["max_coil_orientation_error_deg"]["after"]
                .as_f64()
                .unwrap()
                < 1e-3,
            "{r}"
        );
    }

    // The same protocol as `emtsim experiment calibration` (preset b) and `experiment kalman`.
    let direct = emtsim()
        .args([
            "experiment",
            "calibration",
            "--scale",
            "10",
            "--noise-dbw",
            "-80",
            "--seed",
            "3",
            "--json",
        ])
        .assert()
        .success();
    let direct: serde_json::Value = serde_json::from_slice(&direct.get_output().stdout).unwrap();
    let ours = runs
        .iter()
        .find(|r| r["scale"] == 10.0 && r["noise_dbw"] == -80.0)
        .unwrap();
    for key in [
        "iterations",
        "max_coil_position_error_mm",
        "max_coil_orientation_error_deg",
        "tracking_position_rms_mm",
    ] {
        assert_eq!(ours[key], direct[key], "calibration {key}");
    }
    let kalman: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("kalman_summary.json")).unwrap())
            .unwrap();
    let direct = emtsim()
        .args([
            "experiment",
            "kalman",
            "--preset",
            "b",
            "--seed",
            "3",
            "--json",
        ])
        .assert()
        .success();
    let direct: serde_json::Value = serde_json::from_slice(&direct.get_output().stdout).unwrap();
    // The same object but for how it was made: `command` and `args` say report here.
    let made_by = |mut v: serde_json::Value| {
        let o = v.as_object_mut().unwrap();
        assert!(o.remove("command").is_some() && o.remove("args").is_some());
        v
    };
    assert_eq!(kalman["command"], "report");
    assert_eq!(direct["command"], "experiment kalman");
    assert_eq!(made_by(kalman), made_by(direct), "kalman summary");

    // The index pages reference every file; the HTML embeds every PNG.
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let md = std::fs::read_to_string(out.join("index.md")).unwrap();
    for (name, _) in PNGS {
        assert!(
            html.contains(&format!("<img src=\"{name}\"")),
            "index.html lacks {name}"
        );
        assert!(md.contains(&format!("]({name})")), "index.md lacks {name}");
    }
    for name in DATA.iter().filter(|n| **n != "index.md") {
        assert!(
            html.contains(&format!("href=\"{name}\"")),
            "index.html lacks {name}"
        );
        assert!(md.contains(&format!("]({name})")), "index.md lacks {name}");
    }
    // Every file in the folder is listed (nothing unexplained).
    for e in std::fs::read_dir(&out).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(
            name.starts_with("index.") || html.contains(&name),
            "{name} not in the index"
        );
    }
}

fn fails(args: &[&str], out: &Path) -> String {
    let o = emtsim()
        .args(args)
        .arg("--out")
        .arg(out)
        .assert()
        .code(2)
        .get_output()
        .clone();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    err
}

#[test]
fn bad_output_folders_give_one_line_errors() {
    let dir = common::tempdir();
    let file = dir.path().join("a file");
    std::fs::write(&file, "keep me").unwrap();
    let err = fails(&["report", "--preset", "b"], &file);
    assert!(err.contains("not a folder"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
    let err = fails(&["report", "--preset", "b"], &file.join("sub"));
    assert!(err.contains("is not a folder"), "{err}");
}

#[test]
fn a_bad_layout_leaves_no_output_folder() {
    let dir = common::tempdir();
    let layout = dir.path().join("bad.toml");
    std::fs::write(&layout, "name = \"x\"\n[[coil]]\nx_mm = 1\n").unwrap();
    let out = dir.path().join("out");
    let err = emtsim()
        .args(["report", "--layout"])
        .arg(&layout)
        .arg("--out")
        .arg(&out)
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&err.get_output().stderr).to_string();
    assert!(err.contains("bad.toml"), "{err}");
    assert!(!out.exists(), "the output folder was created");
}

#[test]
fn a_failing_file_stops_the_report_before_the_index() {
    let dir = common::tempdir();
    let mut report = Report {
        title: "t".into(),
        intro: "i".into(),
        sections: vec![Section {
            title: "s".into(),
            note: "n".into(),
            numbers: vec![],
            files: vec![
                ReportFile::text("a.csv", "first", "x\n1\n".into()),
                ReportFile::writer("b.csv", "fails", |p| {
                    Err(SimError::Io {
                        path: p.to_path_buf(),
                        source: std::io::Error::other("disk full"),
                    })
                }),
                ReportFile::text("c.csv", "after", "y\n2\n".into()),
            ],
        }],
    };
    report.render().unwrap();
    let err = report.write(dir.path()).unwrap_err().to_string();
    assert!(err.contains("disk full"), "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.path().join("a.csv")).unwrap(),
        "x\n1\n"
    );
    for absent in ["b.csv", "c.csv", "index.html", "index.md"] {
        assert!(!dir.path().join(absent).exists(), "{absent} written");
    }
    no_temp_files(dir.path());
}

#[test]
fn report_for_a_six_coil_layout_without_noise() {
    // Not 8 coils (Table 2 rows are reused cyclically) and noise-free (log scales fall back).
    let dir = common::tempdir();
    let mut layout = preset("f").unwrap();
    layout.coils.truncate(6);
    layout.name = "six".into();
    let path = dir.path().join("six.toml");
    save_layout(&layout, &path).unwrap();
    let out = dir.path().join("r");
    emtsim()
        .args(["report", "--no-noise", "--layout"])
        .arg(&path)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let cal: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("calibration_summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(cal["runs"].as_array().unwrap().len(), 9);
    for (name, size) in PNGS.iter().filter(|(n, _)| !n.starts_with("crlb_")) {
        let img = image::open(out.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!((img.width(), img.height()), *size, "{name}");
    }
    // Noise-free: the bounds are zero and not mapped.
    assert!(out.join("crlb.csv").is_file());
    assert!(!out.join("crlb_position_map.png").exists());
}

#[test]
fn a_report_on_a_layout_with_a_chain_measures_and_bounds_with_the_chain() {
    // The bug: the report's intro said −100 dBW, its accuracy JSON 0 dBW (the chain's
    // placeholder) and its bounds were at −100 dBW, while the chain (σ_amp = 100 µV, the AWGN
    // of −80 dBW) measured the errors they are compared with.
    let dir = common::tempdir();
    let l = common::with_white_chain(preset("b").unwrap(), 500, 1e-5);
    let path = dir.path().join("chain.toml");
    save_layout(&l, &path).unwrap();
    let out = dir.path().join("r");
    emtsim()
        .args(["report", "--out"])
        .arg(&out)
        .arg("--layout")
        .arg(&path)
        .assert()
        .success();
    // The bounds: those of `crlb` on the layout (the chain's white noise).
    let crlb = dir.path().join("crlb.csv");
    emtsim()
        .args(["crlb", "--csv"])
        .arg(&crlb)
        .arg("--layout")
        .arg(&path)
        .assert()
        .success();
    assert_eq!(
        std::fs::read_to_string(out.join("crlb.csv")).unwrap(),
        std::fs::read_to_string(&crlb).unwrap()
    );
    // The accuracy summary: that of `accuracy --json` on the layout, level and chain included.
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("accuracy_summary.json")).unwrap())
            .unwrap();
    let direct: serde_json::Value = serde_json::from_slice(
        &emtsim()
            .args(["accuracy", "--json", "--layout"])
            .arg(&path)
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    for key in ["noise_dbw", "electronics", "position_mm", "axis_deg"] {
        assert_eq!(report[key], direct[key], "{key}");
    }
    assert!((report["noise_dbw"].as_f64().unwrap() + 80.0).abs() < 1e-9);
    let index = std::fs::read_to_string(out.join("index.md")).unwrap();
    assert!(index.contains("noise measurement chain"), "{index}");
}
