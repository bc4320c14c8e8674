//! `emtsim forward` streams a plain poses file chunk by chunk (src/sim/csv_stream.rs): the bytes
//! it writes are those of the whole-file path, at any thread count, and a file it cannot stream
//! gets the whole-file path's errors, in the same order, with nothing written.

mod common;

use assert_cmd::Command;
use emtsim::sim::csv_io::write_poses;
use emtsim::sim::presets::preset;
use emtsim::sim::{ForwardModel, Pose};
use rand::{Rng, SeedableRng};
use std::path::Path;

fn emtsim() -> Command {
    Command::cargo_bin("emtsim").unwrap()
}

/// `n` random poses of the paper's test volume size, away from the coils: enough rows for many
/// chunks of the stream (about 90 bytes a row, 256 KiB a chunk).
fn random_poses(n: usize, seed: u64) -> Vec<Pose> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            Pose::from_mm_deg(
                rng.random_range(-150.0..150.0),
                rng.random_range(-150.0..150.0),
                rng.random_range(60.0..400.0),
                rng.random_range(-180.0..180.0),
                rng.random_range(0.0..180.0),
            )
        })
        .collect()
}

/// Runs `forward --preset b` on `poses` into `out` with `RAYON_NUM_THREADS=threads`.
fn forward(poses: &Path, out: &Path, threads: usize, extra: &[&str]) -> std::process::Output {
    emtsim()
        .env("RAYON_NUM_THREADS", threads.to_string())
        .args(["forward", "--preset", "b", "--poses"])
        .arg(poses)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// A copy of a poses file that the fast path refuses (a space after a comma in its last row,
/// which the `csv` crate's path trims): it is read whole by that path, with the same values.
fn not_plain_copy(poses: &Path, to: &Path) {
    let text = std::fs::read_to_string(poses).unwrap();
    let at = text.trim_end().rfind(',').unwrap();
    std::fs::write(to, format!("{}, {}", &text[..at], &text[at + 1..])).unwrap();
}

#[test]
fn streamed_forward_writes_the_bytes_of_the_whole_file_path_at_any_thread_count() {
    let dir = common::tempdir();
    let poses = dir.path().join("poses.csv");
    let all = random_poses(12_000, 7);
    write_poses(&poses, &all).unwrap();
    assert!(std::fs::metadata(&poses).unwrap().len() > 4 * 256 * 1024);
    let whole = dir.path().join("poses_not_plain.csv");
    not_plain_copy(&poses, &whole);
    for extra in [
        &["--noise-dbw", "-100", "--seed", "4"][..],
        &["--quadrature"][..],
    ] {
        let reference = dir.path().join("whole.csv");
        let r = forward(&whole, &reference, 2, extra);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let expected = std::fs::read(&reference).unwrap();
        for threads in [1, 2, 7] {
            let out = dir.path().join(format!("streamed_{threads}.csv"));
            let r = forward(&poses, &out, threads, extra);
            assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
            assert!(
                std::fs::read(&out).unwrap() == expected,
                "{extra:?}, {threads} threads: other bytes than the whole-file path"
            );
        }
    }
    // And the noise-free voltages are the forward model's, first and last row.
    let out = dir.path().join("clean.csv");
    assert!(forward(&poses, &out, 2, &[]).status.success());
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows.len(), all.len() + 1);
    let model = ForwardModel::new(&preset("b").unwrap()).unwrap();
    for j in [0, all.len() - 1] {
        let got: Vec<f64> = rows[j + 1].split(',').map(|f| f.parse().unwrap()).collect();
        assert_eq!(got, model.voltages_vec(&all[j]).unwrap(), "row {j}");
    }
}

#[test]
fn streamed_forward_reports_a_bad_value_before_an_earlier_pose_on_a_coil() {
    let dir = common::tempdir();
    let mut all = random_poses(12_000, 8);
    let coil = preset("b").unwrap().coils[2].position;
    // Pose 100 (line 102) at the centre of coil 3, where its dipole field is singular.
    all[100] = Pose::new(coil, 0.3, 1.1);
    let poses = dir.path().join("poses.csv");
    write_poses(&poses, &all).unwrap();
    let out = dir.path().join("u.csv");
    std::fs::write(&out, "kept\n").unwrap();
    let r = forward(&poses, &out, 2, &[]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("poses.csv:102: x_mm,y_mm,z_mm:")
            && err.contains("coil 3")
            && err.lines().count() == 1,
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "kept\n");
    // A bad number far later in the file (in another chunk) is reported first, as the whole
    // file is checked before any pose is measured.
    let text = std::fs::read_to_string(&poses).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let row = 11_000;
    let fields: Vec<&str> = lines[row + 1].split(',').collect();
    lines[row + 1] = format!("{},{},{},x,{}", fields[0], fields[1], fields[2], fields[4]);
    std::fs::write(&poses, lines.join("\n") + "\n").unwrap();
    let r = forward(&poses, &out, 2, &[]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains(&format!("poses.csv:{}: phi_deg", row + 2)),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "kept\n");
    // No temporary file is left beside the output.
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}
