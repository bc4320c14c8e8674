//! The CLI end to end.

mod common;

use assert_cmd::Command;
use emtsim::sim::csv_io::{ACCURACY_HEADER, SOLVE_HEADER, read_numeric_csv, write_poses};
use emtsim::sim::layout_file::save_layout;
use emtsim::sim::presets::{paper_table3, preset_ids};
use emtsim::sim::{ForwardModel, Pose};
use rand::SeedableRng;

fn emtsim() -> Command {
    Command::cargo_bin("emtsim").unwrap()
}

fn json(out: &[u8]) -> serde_json::Value {
    serde_json::from_slice(out).expect("one JSON object on stdout")
}

#[test]
fn table3_json_reproduces_the_paper_within_25_percent() {
    for seed in ["1", "2"] {
        let out = emtsim()
            .args(["table3", "--json", "--seed", seed])
            .assert()
            .success()
            .get_output()
            .stdout
            .clone();
        let v = json(&out);
        for id in preset_ids() {
            let s = &v["layouts"][id];
            let ours = s["position_mm"]["mean"].as_f64().unwrap();
            let paper = paper_table3(id).unwrap().0[0];
            assert!(
                (ours / paper - 1.0).abs() < 0.25,
                "seed {seed} layout {id}: {ours} vs paper {paper}"
            );
            assert!(s["orientation_deg"]["rms"].as_f64().unwrap().is_finite());
            assert!(s["axis_deg"]["max"].as_f64().unwrap().is_finite());
            assert_eq!(s["poses"], 726);
            assert_eq!(s["noise_dbw"], -100.0);
        }
    }
}

#[test]
fn accuracy_writes_a_report_and_a_summary() {
    let dir = common::tempdir();
    let csv = dir.path().join("acc.csv");
    let out = emtsim()
        .args(["accuracy", "--preset", "e", "--json", "--csv"])
        .arg(&csv)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let v = json(&out);
    assert_eq!(v["layout"], "e");
    assert_eq!(v["seed"], 1);
    for key in ["mean", "rms", "max", "p95", "median"] {
        assert!(v["position_mm"][key].as_f64().unwrap() >= 0.0);
    }
    let header: Vec<String> = ACCURACY_HEADER.iter().map(|s| s.to_string()).collect();
    // `converged` is true/false, so read it as text.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().next().unwrap(), header.join(","));
    assert_eq!(text.lines().count(), 727);
    // The mean of the CSV's pos_err_mm column is the summary's mean.
    let mean: f64 = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(10).unwrap().parse::<f64>().unwrap())
        .sum::<f64>()
        / 726.0;
    assert!((mean - v["position_mm"]["mean"].as_f64().unwrap()).abs() < 1e-9);
}

#[test]
fn no_noise_gives_exact_poses() {
    let out = emtsim()
        .args(["accuracy", "--preset", "b", "--no-noise", "--json"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let v = json(&out);
    assert!(v["noise_dbw"].is_null());
    assert!(v["position_mm"]["max"].as_f64().unwrap() < 1e-6);
    assert_eq!(v["failed"], 0);
}

#[test]
fn forward_then_solve_round_trips_with_and_without_init() {
    let dir = common::tempdir();
    let layout_path = dir.path().join("layout.toml");
    let layout = common::random_layout(77, 8);
    save_layout(&layout, &layout_path).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let poses: Vec<Pose> = (0..12).map(|_| common::random_pose(&mut rng)).collect();
    let poses_path = dir.path().join("poses.csv");
    write_poses(&poses_path, &poses).unwrap();
    let volts = dir.path().join("u.csv");
    emtsim()
        .args(["forward", "--layout"])
        .arg(&layout_path)
        .arg("--poses")
        .arg(&poses_path)
        .arg("--out")
        .arg(&volts)
        .assert()
        .success();

    // The voltages agree with the model to the last bit (the poses as the file holds them).
    let model =
        ForwardModel::new(&emtsim::sim::layout_file::load_layout(&layout_path).unwrap()).unwrap();
    let poses = emtsim::sim::csv_io::read_poses(&poses_path).unwrap();
    let header: Vec<String> = (1..=8).map(|i| format!("u{i}_v")).collect();
    let rows = read_numeric_csv(&volts, &header).unwrap();
    for (row, p) in rows.iter().zip(&poses) {
        assert_eq!(row, &model.voltages_vec(p).unwrap());
    }

    for init in [true, false] {
        let out = dir.path().join(format!("solve-{init}.csv"));
        let mut cmd = emtsim();
        cmd.args(["solve", "--layout"])
            .arg(&layout_path)
            .arg("--voltages")
            .arg(&volts)
            .arg("--out")
            .arg(&out);
        if init {
            cmd.arg("--init").arg(&poses_path);
        }
        cmd.assert().success();
        let text = std::fs::read_to_string(&out).unwrap();
        assert_eq!(text.lines().next().unwrap(), SOLVE_HEADER.join(","));
        for (line, p) in text.lines().skip(1).zip(&poses) {
            let f: Vec<&str> = line.split(',').collect();
            let v: Vec<f64> = f[..5].iter().map(|s| s.parse().unwrap()).collect();
            let est = Pose::from_mm_deg(v[0], v[1], v[2], v[3], v[4]);
            assert!(
                est.position.distance(p.position) < 1e-9,
                "init={init}: {line}"
            );
            assert!(emtsim::sim::direction::angle_between(est.axis(), p.axis()) < 1e-8);
            assert_eq!(f[7], "true");
        }
    }
}

#[test]
fn forward_adds_seeded_noise_of_the_stated_level() {
    let dir = common::tempdir();
    let layout_path = dir.path().join("b.toml");
    save_layout(&emtsim::sim::presets::preset("b").unwrap(), &layout_path).unwrap();
    let poses: Vec<Pose> = (0..500)
        .map(|i| Pose::from_mm_deg(i as f64 * 0.1, 0.0, 300.0, 10.0, 20.0))
        .collect();
    let poses_path = dir.path().join("p.csv");
    write_poses(&poses_path, &poses).unwrap();
    let clean = dir.path().join("clean.csv");
    let noisy = dir.path().join("noisy.csv");
    emtsim()
        .args(["forward", "--layout"])
        .arg(&layout_path)
        .arg("--poses")
        .arg(&poses_path)
        .arg("--out")
        .arg(&clean)
        .assert()
        .success();
    emtsim()
        .args(["forward", "--noise-dbw", "-80", "--seed", "4", "--layout"])
        .arg(&layout_path)
        .arg("--poses")
        .arg(&poses_path)
        .arg("--out")
        .arg(&noisy)
        .assert()
        .success();
    let header: Vec<String> = (1..=8).map(|i| format!("u{i}_v")).collect();
    let a = read_numeric_csv(&clean, &header).unwrap();
    let b = read_numeric_csv(&noisy, &header).unwrap();
    let d: Vec<f64> = a
        .iter()
        .zip(&b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| q - p).collect::<Vec<_>>())
        .collect();
    let sd = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
    // 4000 draws: the σ estimate has a standard error of 1.1 %; allow 5 %.
    assert!((sd / 1e-4 - 1.0).abs() < 0.05, "sd {sd}");
}

#[test]
fn no_subcommand_prints_help_without_the_gui() {
    if cfg!(feature = "gui") {
        return; // with the workbench built in, no subcommand opens a window
    }
    let out = emtsim().assert().success().get_output().stdout.clone();
    assert!(String::from_utf8_lossy(&out).contains("table3"));
}

#[test]
fn a_user_grid_sets_the_number_of_poses() {
    let out = emtsim()
        .args([
            "accuracy",
            "--preset",
            "h",
            "--json",
            "--grid",
            "-100,100,50,-100,100,100,100,300,100",
        ])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    // 5 × 3 × 3 points.
    assert_eq!(json(&out)["poses"], 45);
    emtsim()
        .args(["accuracy", "--preset", "h", "--grid", "0,1,0,0,1,1,0,1,1"])
        .assert()
        .code(2);
}

#[test]
fn solve_search_mm_accepts_comma_separated_bounds() {
    // Regression: `num_args = 6` with a value delimiter rejected "-300,300,…" as one value.
    let dir = common::tempdir();
    let layout_path = dir.path().join("b.toml");
    save_layout(&emtsim::sim::presets::preset("b").unwrap(), &layout_path).unwrap();
    let truth = [Pose::from_mm_deg(40.0, -30.0, 200.0, 20.0, 70.0)];
    let poses_path = dir.path().join("p.csv");
    write_poses(&poses_path, &truth).unwrap();
    let volts = dir.path().join("u.csv");
    emtsim()
        .args(["forward", "--layout"])
        .arg(&layout_path)
        .arg("--poses")
        .arg(&poses_path)
        .arg("--out")
        .arg(&volts)
        .assert()
        .success();
    let out = dir.path().join("s.csv");
    emtsim()
        .args([
            "solve",
            "--search-mm",
            "-100,100,-100,100,100,300",
            "--search-step-mm",
            "20",
            "--layout",
        ])
        .arg(&layout_path)
        .arg("--voltages")
        .arg(&volts)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let text = std::fs::read_to_string(&out).unwrap();
    let v: Vec<f64> = text
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .take(3)
        .map(|s| s.parse().unwrap())
        .collect();
    assert!(
        (v[0] - 40.0).abs() < 1e-6 && (v[1] + 30.0).abs() < 1e-6 && (v[2] - 200.0).abs() < 1e-6,
        "{text}"
    );
    emtsim()
        .args(["solve", "--search-mm", "1,2,3", "--layout"])
        .arg(&layout_path)
        .arg("--voltages")
        .arg(&volts)
        .arg("--out")
        .arg(&out)
        .assert()
        .code(2);
}
