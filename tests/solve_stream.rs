//! `emtsim solve` streams its voltages, and with `--init` its initial poses row for row beside
//! them, block by block (src/sim/csv_stream.rs `stream_rows`): the bytes it writes are
//! those of the whole-file path at any thread count, and files it cannot stream (rows that do
//! not pair up) get the whole-file path's errors with nothing written.

mod common;

use assert_cmd::Command;
use emtsim::sim::Pose;
use emtsim::sim::csv_io::write_poses;
use emtsim::sim::pose6::Pose6;
use emtsim::sim::pose6_csv::write_poses6;
use glam::{DQuat, DVec3};
use rand::SeedableRng;
use std::path::{Path, PathBuf};

fn emtsim(threads: usize) -> Command {
    let mut c = Command::cargo_bin("emtsim").unwrap();
    c.env("RAYON_NUM_THREADS", threads.to_string());
    c
}

/// `n` random poses of preset b's test volume with guesses 5 mm and 3° off: `(truth, guesses)`.
fn poses_and_guesses(n: usize, seed: u64) -> (Vec<Pose>, Vec<Pose>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let truth = common::random_pose(&mut rng);
            let guess = Pose::new(
                truth.position + DVec3::new(0.005, -0.003, 0.002),
                truth.phi + 3f64.to_radians(),
                truth.theta - 2f64.to_radians(),
            );
            (truth, guess)
        })
        .unzip()
}

fn solve(threads: usize, voltages: &Path, init: Option<&Path>, out: &Path) -> std::process::Output {
    let mut c = emtsim(threads);
    c.args(["solve", "--preset", "b", "--voltages"])
        .arg(voltages)
        .arg("--out")
        .arg(out);
    if let Some(init) = init {
        c.arg("--init").arg(init);
    }
    c.output().unwrap()
}

/// `n` random poses and their guesses ([`poses_and_guesses`]) and the voltages of the poses
/// ([`voltages_of`]) in `dir/name`: `(truth, guesses, voltages file)`.
fn measured(dir: &Path, name: &str, n: usize, seed: u64) -> (Vec<Pose>, Vec<Pose>, PathBuf) {
    let (truth, guesses) = poses_and_guesses(n, seed);
    let voltages = dir.join(name);
    voltages_of(&truth, dir, &voltages);
    (truth, guesses, voltages)
}

/// Voltages at −100 dBW of `truth` (preset b) into `path`.
fn voltages_of(truth: &[Pose], dir: &Path, path: &Path) {
    let poses = dir.join("truth.csv");
    write_poses(&poses, truth).unwrap();
    let r = emtsim(2)
        .args([
            "forward",
            "--preset",
            "b",
            "--noise-dbw",
            "-100",
            "--seed",
            "3",
            "--poses",
        ])
        .arg(&poses)
        .arg("--out")
        .arg(path)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}

#[test]
fn streamed_solve_from_guesses_writes_the_bytes_of_the_whole_file_path_at_any_thread_count() {
    let dir = common::tempdir();
    let (truth, guesses, voltages) = measured(dir.path(), "voltages.csv", 9000, 11);
    // More than four of the stream's blocks of voltages.
    assert!(std::fs::metadata(&voltages).unwrap().len() > 4 * 256 * 1024);
    let init = dir.path().join("init.csv");
    write_poses(&init, &guesses).unwrap();
    let whole_init = dir.path().join("init_not_plain.csv");
    common::not_plain_copy(&init, &whole_init);
    let reference = dir.path().join("whole.csv");
    let r = solve(2, &voltages, Some(&whole_init), &reference);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let expected = std::fs::read(&reference).unwrap();
    for threads in [1, 2, 7] {
        let out = dir.path().join(format!("streamed_{threads}.csv"));
        let r = solve(threads, &voltages, Some(&init), &out);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        assert!(
            std::fs::read(&out).unwrap() == expected,
            "{threads} threads: other bytes than the whole-file path"
        );
    }
    // And the answers are the poses: every row converged, the median error that of the noise
    // (preset b's paper grid at −100 dBW: 0.59 mm, README's Table 3).
    let text = String::from_utf8(expected).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), truth.len());
    let mut errors_mm: Vec<f64> = rows
        .iter()
        .zip(&truth)
        .map(|(row, t)| {
            let f: Vec<&str> = row.split(',').collect();
            assert_eq!(f[7], "true", "{row}");
            let p: Vec<f64> = f[..3].iter().map(|v| v.parse().unwrap()).collect();
            (DVec3::new(p[0], p[1], p[2]) * 1e-3).distance(t.position) * 1e3
        })
        .collect();
    errors_mm.sort_by(f64::total_cmp);
    let median = errors_mm[errors_mm.len() / 2];
    assert!(median > 0.05 && median < 1.5, "median error {median} mm");
}

#[test]
fn streamed_solve_without_a_guess_writes_the_bytes_of_the_whole_file_path() {
    let dir = common::tempdir();
    let (_, _, voltages) = measured(dir.path(), "voltages.csv", 24, 12);
    let whole = dir.path().join("voltages_not_plain.csv");
    common::not_plain_copy(&voltages, &whole);
    let reference = dir.path().join("whole.csv");
    assert!(solve(2, &whole, None, &reference).status.success());
    let out = dir.path().join("streamed.csv");
    assert!(solve(2, &voltages, None, &out).status.success());
    assert!(std::fs::read(&out).unwrap() == std::fs::read(&reference).unwrap());
}

#[test]
fn initial_poses_a_row_short_or_long_are_the_whole_file_paths_error_and_nothing_is_written() {
    let dir = common::tempdir();
    let (_, guesses, voltages) = measured(dir.path(), "voltages.csv", 40, 13);
    for (name, rows) in [
        ("short", &guesses[..39]),
        ("long", &[&guesses[..], &guesses[..1]].concat()[..]),
    ] {
        let init = dir.path().join(format!("init_{name}.csv"));
        write_poses(&init, rows).unwrap();
        let out = dir.path().join(format!("out_{name}.csv"));
        let r = solve(2, &voltages, Some(&init), &out);
        assert_eq!(r.status.code(), Some(2), "{name}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            err.contains(&format!("{} poses, but", rows.len())) && err.contains("has 40 rows"),
            "{name}: {err}"
        );
        assert!(!out.exists(), "{name}: an output was written");
    }
}

#[test]
fn rows_that_cannot_be_solved_are_written_with_their_reason_and_warned_of_as_the_whole_file_path_does()
 {
    let dir = common::tempdir();
    let (_, guesses, voltages) = measured(dir.path(), "clean.csv", 9000, 14);
    // Rows 5000 and 7000 (in later blocks than the first) all zero: no pose gives them.
    let text = std::fs::read_to_string(&voltages).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for row in [7000, 5000] {
        lines[row + 1] = ["0"; 8].join(",");
    }
    let voltages = dir.path().join("voltages.csv");
    std::fs::write(&voltages, lines.join("\n") + "\n").unwrap();
    let whole = dir.path().join("voltages_not_plain.csv");
    common::not_plain_copy(&voltages, &whole);
    let init = dir.path().join("init.csv");
    write_poses(&init, &guesses).unwrap();
    let reference = dir.path().join("whole.csv");
    let r = solve(2, &whole, Some(&init), &reference);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let expected_warning =
        String::from_utf8_lossy(&r.stderr).replace("voltages_not_plain", "voltages");
    assert!(
        expected_warning.contains("2 of 9000 rows could not be solved")
            && expected_warning.contains("voltages.csv:5002:"),
        "{expected_warning}"
    );
    for threads in [1, 7] {
        let out = dir.path().join(format!("streamed_{threads}.csv"));
        let r = solve(threads, &voltages, Some(&init), &out);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        assert_eq!(String::from_utf8_lossy(&r.stderr), expected_warning);
        assert!(
            std::fs::read(&out).unwrap() == std::fs::read(&reference).unwrap(),
            "{threads} threads: other bytes than the whole-file path"
        );
    }
}

/// `n` random 6-DOF poses of the test volume and guesses 4 mm and about 2° off.
fn poses6_and_guesses(n: usize, seed: u64) -> (Vec<Pose6>, Vec<Pose6>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let truth = common::random_pose6(&mut rng);
            let tilt = DQuat::from_rotation_x(0.03) * DQuat::from_rotation_z(0.02);
            let guess = Pose6::new(
                truth.position + DVec3::new(0.004, 0.0, -0.002),
                truth.rotation * tilt,
            );
            (truth, guess)
        })
        .unzip()
}

const B_6DOF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");

/// The voltages of the 6-DOF `truth` (preset b-6dof, at `noise_dbw`) into `dir/voltages6.csv`.
fn voltages6_of(truth: &[Pose6], dir: &Path, noise_dbw: &str) -> PathBuf {
    let poses = dir.join("truth6.csv");
    write_poses6(&poses, truth).unwrap();
    let voltages = dir.join("voltages6.csv");
    let r = emtsim(2)
        .args([
            "forward",
            "--layout",
            B_6DOF,
            "--noise-dbw",
            noise_dbw,
            "--poses",
        ])
        .arg(&poses)
        .arg("--out")
        .arg(&voltages)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    voltages
}

/// `emtsim solve` of b-6dof: its output (success asserted) and its stderr.
fn solve6(threads: usize, voltages: &Path, init: Option<&Path>, out: &Path) -> (Vec<u8>, String) {
    let mut c = emtsim(threads);
    c.args(["solve", "--layout", B_6DOF, "--voltages"])
        .arg(voltages)
        .arg("--out")
        .arg(out);
    if let Some(init) = init {
        c.arg("--init").arg(init);
    }
    let r = c.output().unwrap();
    let err = String::from_utf8_lossy(&r.stderr).to_string();
    assert!(r.status.success(), "{err}");
    (std::fs::read(out).unwrap(), err)
}

#[test]
fn streamed_6dof_solves_write_the_bytes_of_the_whole_file_path() {
    let dir = common::tempdir();
    let (truth, guesses) = poses6_and_guesses(4000, 15);
    let voltages = voltages6_of(&truth, dir.path(), "-100");
    assert!(std::fs::metadata(&voltages).unwrap().len() > 4 * 256 * 1024);
    let init = dir.path().join("init6.csv");
    write_poses6(&init, &guesses).unwrap();
    let whole_init = dir.path().join("init6_not_plain.csv");
    common::not_plain_copy(&init, &whole_init);
    let (expected, _) = solve6(
        2,
        &voltages,
        Some(&whole_init),
        &dir.path().join("whole.csv"),
    );
    for threads in [1, 2, 7] {
        let out = dir.path().join(format!("streamed_{threads}.csv"));
        assert!(
            solve6(threads, &voltages, Some(&init), &out).0 == expected,
            "{threads} threads: other bytes than the whole-file path"
        );
    }
    // Without --init, on the first rows: the same bytes as the whole-file path.
    let text = std::fs::read_to_string(&voltages).unwrap();
    let few = dir.path().join("few6.csv");
    std::fs::write(
        &few,
        text.lines().take(13).collect::<Vec<_>>().join("\n") + "\n",
    )
    .unwrap();
    let few_whole = dir.path().join("few6_not_plain.csv");
    common::not_plain_copy(&few, &few_whole);
    assert!(
        solve6(2, &few, None, &dir.path().join("a.csv")).0
            == solve6(2, &few_whole, None, &dir.path().join("b.csv")).0
    );
    // And the answers are the poses: converged, the median position error the noise's.
    let text = String::from_utf8(expected).unwrap();
    let mut errors_mm: Vec<f64> = text
        .lines()
        .skip(1)
        .zip(&truth)
        .map(|(row, t)| {
            let f: Vec<f64> = row.split(',').take(3).map(|v| v.parse().unwrap()).collect();
            assert!(row.ends_with(",true,"), "{row}");
            (DVec3::new(f[0], f[1], f[2]) * 1e-3).distance(t.position) * 1e3
        })
        .collect();
    assert_eq!(errors_mm.len(), truth.len());
    errors_mm.sort_by(f64::total_cmp);
    let median = errors_mm[errors_mm.len() / 2];
    assert!(median > 0.01 && median < 2.0, "median error {median} mm");
}

#[test]
fn a_6dof_row_that_cannot_be_solved_is_written_with_its_reason_and_the_others_are_solved() {
    let dir = common::tempdir();
    let (truth, _) = poses6_and_guesses(9, 16);
    let clean = voltages6_of(&truth, dir.path(), "-300");
    // Row 4 (line 6) all zero: no pose gives it, and no coil's search finds a start.
    let text = std::fs::read_to_string(&clean).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let width = lines[0].split(',').count();
    lines[5] = vec!["0"; width].join(",");
    let voltages = dir.path().join("u6.csv");
    std::fs::write(&voltages, lines.join("\n") + "\n").unwrap();
    let whole = dir.path().join("u6_not_plain.csv");
    common::not_plain_copy(&voltages, &whole);
    let (streamed, warning) = solve6(2, &voltages, None, &dir.path().join("a.csv"));
    let (expected, whole_warning) = solve6(2, &whole, None, &dir.path().join("b.csv"));
    assert!(streamed == expected, "other bytes than the whole-file path");
    assert_eq!(warning, whole_warning.replace("u6_not_plain", "u6"));
    assert!(
        warning.contains("1 of 9 rows could not be solved") && warning.contains("u6.csv:6:"),
        "{warning}"
    );
    let text = String::from_utf8(streamed).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0].last(), Some(&"reason"));
    assert_eq!(rows.len(), 10, "{text}");
    for (k, t) in truth.iter().enumerate() {
        let f = &rows[k + 1];
        assert_eq!(f.len(), 11, "{:?}", f);
        if k == 4 {
            assert_eq!(&f[..10], &["", "", "", "", "", "", "", "", "0", "false"]);
            assert!(!f[10].is_empty(), "no reason: {f:?}");
        } else {
            let x: Vec<f64> = f[..3].iter().map(|v| v.parse().unwrap()).collect();
            let error_m = (DVec3::new(x[0], x[1], x[2]) * 1e-3).distance(t.position);
            assert!(error_m < 1e-9, "row {k}: {error_m} m off");
            assert_eq!((f[9], f[10]), ("true", ""));
        }
    }
}
