//! Every `--json` object of every command says which emtsim made it and with which arguments.

mod common;

use assert_cmd::Command;
use clap::CommandFactory;
use emtsim::cli::Cli;
use emtsim::sim::csv_io::{write_poses, write_voltages};
use emtsim::sim::layout_file::save_layout;
use emtsim::sim::presets::preset;
use emtsim::sim::{ForwardModel, Pose};
use serde_json::{Value, json};
use std::path::Path;

/// Every subcommand path that has a `--json` flag, e.g. `experiment kalman`.
fn json_commands() -> Vec<(String, clap::Command)> {
    fn walk(cmd: &clap::Command, prefix: &str, out: &mut Vec<(String, clap::Command)>) {
        for sub in cmd.get_subcommands() {
            let path = format!("{prefix}{}", sub.get_name());
            if sub.get_arguments().any(|a| a.get_id() == "json") {
                out.push((path.clone(), sub.clone()));
            }
            walk(sub, &format!("{path} "), out);
        }
    }
    let mut out = Vec::new();
    walk(&Cli::command(), "", &mut out);
    out
}

/// The arguments of a quick run of each `--json` command (paths under `dir`). `bench` has its own
/// test below.
fn quick_args(path: &str, dir: &Path) -> Option<Vec<String>> {
    let d = |name: &str| dir.join(name).display().to_string();
    let v: Vec<String> = match path {
        "accuracy" => ["--preset", "e", "--noise-dbw", "-90", "--seed", "7"]
            .into_iter()
            .map(String::from)
            .chain([
                "--grid".into(),
                "-100,100,100,-100,100,100,200,300,100".into(),
            ])
            .collect(),
        "table3" => vec!["--seed".into(), "3".into()],
        "calibrate" => vec![
            "--layout".into(),
            d("nominal.toml"),
            "--poses".into(),
            d("p.csv"),
            "--voltages".into(),
            d("u.csv"),
            "--out".into(),
            d("cal.toml"),
            "--max-iterations".into(),
            "4".into(),
        ],
        "experiment calibration" => ["--samples", "20", "--no-noise", "--seed", "2"]
            .map(String::from)
            .to_vec(),
        "experiment kalman" => ["--preset", "c", "--seed", "4", "--noise-dbw", "-100"]
            .map(String::from)
            .to_vec(),
        "optimize" => vec![
            "--preset".into(),
            "b".into(),
            "--objective".into(),
            "max-voltage".into(),
            "--region".into(),
            "box".into(),
            "--max-evals".into(),
            "300".into(),
            "--out".into(),
            d("opt.toml"),
        ],
        "evaluate-objective" => ["--preset", "h", "--objective", "max-voltage"]
            .map(String::from)
            .to_vec(),
        "crlb" => vec![
            "--preset".into(),
            "d".into(),
            "--grid".into(),
            "-100,100,100,0,0,1,300,300,1".into(),
            "--noise-dbw".into(),
            "-95".into(),
            "--csv".into(),
            d("crlb.csv"),
        ],
        "layout check" => ["--preset", "g"].map(String::from).to_vec(),
        "experiment protocol" => [
            "--preset",
            "b",
            "--samples",
            "3",
            "--seed",
            "2",
            "--noise-dbw",
            "-100",
        ]
        .map(String::from)
        .to_vec(),
        "experiment distortion" => vec![
            "--preset".into(),
            "b".into(),
            "--sphere".into(),
            "0,150,200,20,3.5e7,1".into(),
            "--grid".into(),
            "-100,100,100,-100,100,100,200,300,100".into(),
            "--seed".into(),
            "5".into(),
            "--noise-dbw".into(),
            "-100".into(),
        ],
        "experiment model-mismatch" => vec![
            "--preset".into(),
            "b".into(),
            "--truth".into(),
            "loop".into(),
            "--model".into(),
            "dipole".into(),
            "--grid".into(),
            "-100,100,100,-100,100,100,200,300,100".into(),
            "--noise-dbw".into(),
            "-100".into(),
        ],
        "experiment roll" => [
            "--preset",
            "b",
            "--coil-angles",
            "10,90",
            "--pose-stride",
            "200",
            "--draws",
            "3",
            "--seed",
            "6",
            "--noise-dbw",
            "-100",
        ]
        .map(String::from)
        .to_vec(),
        "bench" => return None,
        _ => panic!("the --json command `{path}` has no quick run in tests/cli_provenance.rs"),
    };
    Some(v)
}

/// The inputs of `calibrate`: preset b as nominal, the measurements from b with coil 3 moved.
fn calibration_inputs(dir: &Path) {
    let mut nominal = preset("b").unwrap();
    nominal.name = "nominal".into();
    save_layout(&nominal, &dir.join("nominal.toml")).unwrap();
    let mut truth = nominal.clone();
    truth.coils[2].position.x += 0.002;
    let model = ForwardModel::new(&truth).unwrap();
    let poses: Vec<Pose> = (0..30)
        .map(|i| {
            let t = i as f64;
            Pose::from_mm_deg(
                -150.0 + 10.0 * t,
                80.0 - 5.0 * t,
                150.0 + 7.0 * t,
                12.0 * t,
                5.0 + 5.0 * t,
            )
        })
        .collect();
    let u: Vec<Vec<f64>> = poses
        .iter()
        .map(|p| model.voltages_vec(p).unwrap())
        .collect();
    write_poses(&dir.join("p.csv"), &poses).unwrap();
    write_voltages(&dir.join("u.csv"), &u).unwrap();
}

fn run_json(path: &str, args: &[String]) -> Value {
    let out = Command::cargo_bin("emtsim")
        .unwrap()
        .args(path.split(' '))
        .args(args)
        .arg("--json")
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    serde_json::from_slice(&out).unwrap_or_else(|e| panic!("{path}: not one JSON object: {e}"))
}

/// The value an option given as `text` must have in `"args"`: a number where it parses as one,
/// an array for an option that takes a list (`--grid`, `--samples`), else the text.
fn expected(cmd: &clap::Command, key: &str, text: &str) -> Value {
    let list = cmd
        .get_arguments()
        .find(|a| a.get_id() == key)
        .is_some_and(|a| matches!(a.get_action(), clap::ArgAction::Append));
    if list {
        return Value::Array(text.split(',').map(scalar).collect());
    }
    scalar(text)
}

fn scalar(text: &str) -> Value {
    match text.parse::<f64>() {
        Ok(x) => json!(x),
        Err(_) => json!(text),
    }
}

fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => x.as_f64() == y.as_f64(),
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(p, q))
        }
        _ => a == b,
    }
}

/// Checks the provenance keys of `v`, the output of `path` run with `args`.
fn check_provenance(path: &str, cmd: &clap::Command, args: &[String], v: &Value) {
    assert_eq!(v["emtsim_version"], env!("CARGO_PKG_VERSION"), "{path}");
    assert_eq!(v["command"], path);
    let recorded = v["args"]
        .as_object()
        .unwrap_or_else(|| panic!("{path}: no args"));
    // Every option given is recorded with its value …
    let mut i = 0;
    while i < args.len() {
        let key = args[i].trim_start_matches("--").replace('-', "_");
        let given = args.get(i + 1).filter(|a| !a.starts_with("--"));
        match given {
            Some(text) => {
                assert!(
                    same(&recorded[&key], &expected(cmd, &key, text)),
                    "{path}: args.{key} = {} for {text}",
                    recorded[&key]
                );
                i += 2;
            }
            None => {
                assert_eq!(recorded[&key], true, "{path}: flag {key}");
                i += 1;
            }
        }
    }
    // … and so is every option with a default, given or not.
    for arg in cmd.get_arguments() {
        let id = arg.get_id().as_str();
        if !arg.get_default_values().is_empty() && id != "json" {
            assert!(recorded.contains_key(id), "{path}: default of {id} missing");
        }
    }
    assert!(!recorded.contains_key("json"));
    // The shared groups add what they resolved.
    let ids: Vec<&str> = cmd.get_arguments().map(|a| a.get_id().as_str()).collect();
    if ids.contains(&"preset") {
        let name = v["layout"]
            .as_str()
            .unwrap_or_else(|| panic!("{path}: no layout name"));
        let given = args
            .iter()
            .position(|a| a == "--preset")
            .map(|k| args[k + 1].clone());
        let expected = given.unwrap_or_else(|| {
            if args.iter().any(|a| a == "--layout") {
                "nominal".into()
            } else {
                "b".into()
            }
        });
        assert_eq!(name, expected, "{path}");
    }
    if ids.contains(&"no_noise") {
        let noise = &v["noise_dbw"];
        if args.iter().any(|a| a == "--no-noise") {
            assert!(noise.is_null(), "{path}: {noise}");
        } else {
            let k = args
                .iter()
                .position(|a| a == "--noise-dbw")
                .expect("tests give a level");
            assert_eq!(noise.as_f64(), args[k + 1].parse::<f64>().ok(), "{path}");
        }
    }
}

#[test]
fn every_json_object_carries_the_version_and_the_arguments_that_made_it() {
    let dir = common::tempdir();
    calibration_inputs(dir.path());
    let commands = json_commands();
    assert!(
        commands.len() >= 10,
        "{:?}",
        commands.iter().map(|c| &c.0).collect::<Vec<_>>()
    );
    for (path, cmd) in &commands {
        let Some(args) = quick_args(path, dir.path()) else {
            continue;
        };
        let v = run_json(path, &args);
        check_provenance(path, cmd, &args, &v);
    }
}

#[test]
fn defaults_are_recorded_as_in_effect() {
    // accuracy without --seed, --noise-dbw: the recorded seed is the default 1, the noise -100 dBW.
    let v = run_json(
        "accuracy",
        &[
            "--preset".into(),
            "b".into(),
            "--grid".into(),
            "0,0,1,0,0,1,300,300,1".into(),
        ],
    );
    assert_eq!(v["args"]["seed"], 1);
    assert_eq!(v["args"]["no_noise"], false);
    assert!(
        v["args"].get("noise_dbw").is_none(),
        "not given and no default"
    );
    assert_eq!(v["noise_dbw"], -100.0);
    assert_eq!(v["args"]["preset"], "b");
    // The layout file is recorded as given, the name as loaded.
    let dir = common::tempdir();
    let file = dir.path().join("mine.toml");
    let mut h = preset("h").unwrap();
    h.name = "mine-h".into();
    save_layout(&h, &file).unwrap();
    let v = run_json(
        "evaluate-objective",
        &[
            "--layout".into(),
            file.display().to_string(),
            "--objective".into(),
            "max-voltage".into(),
        ],
    );
    assert_eq!(v["args"]["layout"], file.display().to_string());
    assert_eq!(v["layout"], "mine-h");
    assert_eq!(v["args"]["objective"], "max-voltage");
}

#[test]
fn bench_json_carries_them_too() {
    let cmd = json_commands()
        .into_iter()
        .find(|(p, _)| p == "bench")
        .unwrap()
        .1;
    let v = run_json("bench", &[]);
    check_provenance("bench", &cmd, &[], &v);
    assert!(v["solve_median_us"].as_f64().unwrap() > 0.0);
    assert!(v["f2_evaluation_ms"].as_f64().unwrap() > 0.0);
    assert!(
        v.get("f2_search").is_none(),
        "the F2 search runs only with --optimize"
    );
}
