//! Every speed change keeps the numbers (issue 12's checks): the CLI's outputs are compared with
//! files recorded by `tests/data/reference/record.sh` with the code before the speed work (commit
//! 5df1eff) — forward voltages to 1e-14 relative, solved poses and seeded summaries to 1e-9 — and
//! each run gives the same bytes at 1, 2 and 7 threads.
//!
//! Numbers are compared by column name (CSV) or key (JSON), so that columns or keys added later
//! (e.g. provenance) do not break the comparison; `elapsed_s` is a timing and is skipped.

use assert_cmd::Command;
use serde_json::Value;
use std::path::{Path, PathBuf};

mod common;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/reference")
        .join(name)
}

fn preset_file(id: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("presets")
        .join(format!("{id}.toml"))
}

/// Runs emtsim with `args` at `threads` threads; returns stdout. `{out}` in an argument is
/// replaced by `out`.
fn emtsim(threads: usize, args: &[&str], out: &Path) -> String {
    let args: Vec<String> = args
        .iter()
        .map(|a| a.replace("{out}", &out.display().to_string()))
        .collect();
    let assert = Command::cargo_bin("emtsim")
        .unwrap()
        .env("RAYON_NUM_THREADS", threads.to_string())
        .args(&args)
        .assert()
        .success();
    String::from_utf8(assert.get_output().stdout.clone()).unwrap()
}

/// A CSV as (header, rows of fields).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// `|a − b| ≤ rel · max(|a|, |b|) + abs`.
fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    a == b || (a - b).abs() <= rel * a.abs().max(b.abs()) + abs
}

/// Compares every column of the reference CSV with the same column of `got`: numbers within
/// `rel` (and an absolute floor `abs` for values that are differences, such as errors near 0),
/// other fields equal. Rows listed in `skip` are not compared (they are checked by the caller).
fn compare_csv(reference: &Path, got: &Path, rel: f64, abs: f64, skip: &[usize]) {
    compare_csv_by(reference, got, |_| Some((rel, abs)), skip);
}

/// [`compare_csv`] with a tolerance `(rel, abs)` per column name; a column given `None` is not
/// compared.
fn compare_csv_by(
    reference: &Path,
    got: &Path,
    tolerance: impl Fn(&str) -> Option<(f64, f64)>,
    skip: &[usize],
) {
    let (rh, rrows) = read_csv(reference);
    let (gh, grows) = read_csv(got);
    assert_eq!(rrows.len(), grows.len(), "{}: row count", got.display());
    for (c, name) in rh.iter().enumerate() {
        let gc = gh
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("{}: no column {name}", got.display()));
        let Some((rel, abs)) = tolerance(name) else {
            continue;
        };
        for (i, (r, g)) in rrows.iter().zip(&grows).enumerate() {
            if skip.contains(&i) {
                continue;
            }
            let (a, b) = (&r[c], &g[gc]);
            match (a.parse::<f64>(), b.parse::<f64>()) {
                (Ok(x), Ok(y)) => assert!(
                    close(x, y, rel, abs),
                    "{} line {} {name}: {y} against the recorded {x}",
                    got.display(),
                    i + 2
                ),
                _ => assert_eq!(a, b, "{} line {} {name}", got.display(), i + 2),
            }
        }
    }
}

/// Compares the numbers and strings of `reference` with those of `got` by key, recursively,
/// skipping `elapsed_s`; keys only in `got` are ignored. Numbers agree to `rel` relative, or to
/// 1e-12 (mm, degrees) absolute for the errors of noise-free runs, which are rounding noise.
fn compare_json(reference: &Value, got: &Value, rel: f64, at: &str) {
    match (reference, got) {
        (Value::Object(r), Value::Object(g)) => {
            for (k, v) in r {
                if k == "elapsed_s" {
                    continue;
                }
                let gv = g.get(k).unwrap_or_else(|| panic!("{at}: no key {k}"));
                compare_json(v, gv, rel, &format!("{at}.{k}"));
            }
        }
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            assert!(
                close(a, b, rel, 1e-12),
                "{at}: {b} against the recorded {a}"
            );
        }
        (a, b) => assert_eq!(a, b, "{at}"),
    }
}

/// JSON with every `elapsed_s` removed, for comparing runs with each other exactly.
fn without_timings(mut v: Value) -> Value {
    if let Value::Object(m) = &mut v {
        m.remove("elapsed_s");
        // The provenance names the output paths, which differ by design between the runs.
        m.remove("args");
        for x in m.values_mut() {
            *x = without_timings(x.take());
        }
    }
    v
}

/// Runs `args` (writing `{out}`) at 1, 2 and 7 threads; asserts the same file bytes and the same
/// JSON (timings aside) at each; returns the stdout and the output path of the 2-thread run.
fn at_three_thread_counts(dir: &Path, name: &str, args: &[&str]) -> (String, PathBuf) {
    let mut first: Option<(Vec<u8>, Option<Value>, String, PathBuf)> = None;
    for threads in [2, 1, 7] {
        let out = dir.join(format!("{threads}-{name}"));
        let stdout = emtsim(threads, args, &out);
        let bytes = std::fs::read(&out).unwrap_or_default();
        let json = serde_json::from_str::<Value>(&stdout)
            .ok()
            .map(without_timings);
        match &first {
            None => first = Some((bytes, json, stdout, out)),
            Some((b, j, _, _)) => {
                assert!(*b == bytes, "{name}: {threads} threads wrote other bytes");
                assert_eq!(*j, json, "{name}: {threads} threads printed other JSON");
            }
        }
    }
    let (_, _, stdout, out) = first.unwrap();
    (stdout, out)
}

#[test]
fn forward_voltages_equal_the_recorded_ones_at_any_thread_count() {
    let dir = common::tempdir();
    let cases: [(&str, PathBuf, &[&str]); 5] = [
        ("forward_random1.csv", data("random1.toml"), &[]),
        ("forward_random2.csv", data("random2.toml"), &[]),
        ("forward_random3.csv", data("random3.toml"), &[]),
        ("forward_b.csv", preset_file("b"), &[]),
        (
            "forward_random1_noise.csv",
            data("random1.toml"),
            &["--noise-dbw", "-100", "--seed", "5"],
        ),
    ];
    for (name, layout, extra) in cases {
        let layout = layout.display().to_string();
        let poses = data("poses.csv").display().to_string();
        let mut args = vec![
            "forward", "--layout", &layout, "--poses", &poses, "--out", "{out}",
        ];
        args.extend_from_slice(extra);
        let (_, out) = at_three_thread_counts(dir.path(), name, &args);
        compare_csv(&data(name), &out, 1e-14, 0.0, &[]);
    }
}

/// Indices of the rows of a solve file that did not converge.
fn unconverged_rows(path: &Path) -> Vec<usize> {
    let (h, rows) = read_csv(path);
    let c = h.iter().position(|x| x == "converged").unwrap();
    (0..rows.len()).filter(|&i| rows[i][c] != "true").collect()
}

#[test]
fn solves_from_a_guess_equal_the_recorded_ones_and_failed_rows_only_improve() {
    let dir = common::tempdir();
    for (name, layout, voltages) in [
        (
            "solve_init_random1.csv",
            "random1.toml",
            "forward_random1.csv",
        ),
        (
            "solve_init_random2.csv",
            "random2.toml",
            "forward_random2.csv",
        ),
        (
            "solve_init_random3.csv",
            "random3.toml",
            "forward_random3.csv",
        ),
        (
            "solve_init_random1_noise.csv",
            "random1.toml",
            "forward_random1_noise.csv",
        ),
    ] {
        let (layout, voltages, init) = (
            data(layout).display().to_string(),
            data(voltages).display().to_string(),
            data("init.csv").display().to_string(),
        );
        let args = [
            "solve",
            "--layout",
            &layout,
            "--voltages",
            &voltages,
            "--init",
            &init,
            "--out",
            "{out}",
        ];
        let (_, out) = at_three_thread_counts(dir.path(), name, &args);
        // Rows that failed before may now be found by the fallback search; they must not be worse.
        let failed = unconverged_rows(&data(name));
        compare_csv(&data(name), &out, 1e-9, 0.0, &failed);
        let (h, old) = read_csv(&data(name));
        let (_, new) = read_csv(&out);
        let res = h.iter().position(|x| x == "residual_v").unwrap();
        for &i in &failed {
            let (a, b): (f64, f64) = (old[i][res].parse().unwrap(), new[i][res].parse().unwrap());
            assert!(b <= a, "{name} line {}: residual {b} V, was {a} V", i + 2);
        }
    }
}

/// The search's answers are those recorded, to 1e-5 mm and 1e-5° and the residual to 1e-9
/// relative (1e-13 V absolute: a noise-free residual is rounding noise); its iteration count is
/// its work, not its answer, and is not compared.
///
/// Not to 1e-9 like the solves from a guess: since the search screens its candidates by a short
/// solve (issue 12, item 4), the end that is polished can come from another candidate in the
/// same basin. The polish stops within the solver's tolerances of the minimum (a relative cost
/// gain below 1e-12), which under noise leaves up to about 1e-6 mm along the directions the
/// channels barely determine (random1 at −100 dBW, row 6: 5.8e-7 mm in x).
#[test]
fn solves_without_a_guess_equal_the_recorded_ones() {
    let dir = common::tempdir();
    for (name, layout, voltages) in [
        (
            "solve_search_random1_noise.csv",
            data("random1.toml"),
            "forward40_random1_noise.csv",
        ),
        ("solve_search_g.csv", preset_file("g"), "forward40_g.csv"),
    ] {
        let (layout, voltages) = (
            layout.display().to_string(),
            data(voltages).display().to_string(),
        );
        let args = [
            "solve",
            "--layout",
            &layout,
            "--voltages",
            &voltages,
            "--out",
            "{out}",
        ];
        let (_, out) = at_three_thread_counts(dir.path(), name, &args);
        let tolerance = |column: &str| match column {
            "x_mm" | "y_mm" | "z_mm" | "phi_deg" | "theta_deg" => Some((0.0, 1e-5)),
            "residual_v" => Some((1e-9, 1e-13)),
            "iterations" => None,
            _ => Some((0.0, 0.0)),
        };
        compare_csv_by(&data(name), &out, tolerance, &[]);
    }
}

#[test]
fn accuracy_reports_and_summaries_equal_the_recorded_ones() {
    let dir = common::tempdir();
    let b = ["accuracy", "--preset", "b", "--seed", "3"];
    let g = ["accuracy", "--preset", "g", "--no-noise"];
    let r2 = data("random2.toml").display().to_string();
    let random = [
        "accuracy",
        "--layout",
        &r2,
        "--seed",
        "4",
        "--grid=-200,200,100,-200,200,100,100,400,100",
    ];
    for (name, base) in [
        ("accuracy_b_seed3", &b[..]),
        ("accuracy_g_nonoise", &g[..]),
        ("accuracy_random2_seed4", &random[..]),
    ] {
        let reference: Value =
            serde_json::from_str(&std::fs::read_to_string(data(&format!("{name}.json"))).unwrap())
                .unwrap();
        // With --csv (every pose kept) and without (the streamed summary): the same summary.
        let mut args = base.to_vec();
        args.extend(["--json", "--csv", "{out}"]);
        let (stdout, out) = at_three_thread_counts(dir.path(), &format!("{name}.csv"), &args);
        compare_csv(&data(&format!("{name}.csv")), &out, 1e-9, 1e-12, &[]);
        compare_json(
            &reference,
            &serde_json::from_str(&stdout).unwrap(),
            1e-9,
            name,
        );
        let mut args = base.to_vec();
        args.push("--json");
        let (stdout, _) = at_three_thread_counts(dir.path(), &format!("{name}.none"), &args);
        compare_json(
            &reference,
            &serde_json::from_str(&stdout).unwrap(),
            1e-9,
            name,
        );
    }
}

#[test]
fn table3_summaries_equal_the_recorded_ones() {
    let dir = common::tempdir();
    for seed in ["1", "2"] {
        let reference: Value = serde_json::from_str(
            &std::fs::read_to_string(data(&format!("table3_seed{seed}.json"))).unwrap(),
        )
        .unwrap();
        let args = ["table3", "--json", "--seed", seed];
        let (stdout, _) = at_three_thread_counts(dir.path(), &format!("t3-{seed}"), &args);
        compare_json(
            &reference,
            &serde_json::from_str(&stdout).unwrap(),
            1e-9,
            "table3",
        );
    }
}
