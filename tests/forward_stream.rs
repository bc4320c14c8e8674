//! `emtsim forward` streams a plain poses file chunk by chunk (src/sim/csv_stream.rs): the bytes
//! it writes are those of the whole-file path, at any thread count, and a file it cannot stream
//! gets the whole-file path's errors, in the same order, with nothing written.

mod common;

use assert_cmd::Command;
use emtsim::sim::csv_io::write_poses;
use emtsim::sim::pose6::Pose6;
use emtsim::sim::pose6_csv::write_poses6;
use emtsim::sim::pose6_solver::voltages6;
use emtsim::sim::presets::preset;
use emtsim::sim::{ForwardModel, Pose};
use glam::{DQuat, DVec3};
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

#[test]
fn streamed_forward_writes_the_bytes_of_the_whole_file_path_at_any_thread_count() {
    let dir = common::tempdir();
    let poses = dir.path().join("poses.csv");
    let all = random_poses(12_000, 7);
    write_poses(&poses, &all).unwrap();
    assert!(std::fs::metadata(&poses).unwrap().len() > 4 * 256 * 1024);
    let whole = dir.path().join("poses_not_plain.csv");
    common::not_plain_copy(&poses, &whole);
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

const B_6DOF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");

/// Runs `forward` of b-6dof on `poses` into `out` with `RAYON_NUM_THREADS=threads`.
fn forward6(poses: &Path, out: &Path, threads: usize) -> std::process::Output {
    emtsim()
        .env("RAYON_NUM_THREADS", threads.to_string())
        .args([
            "forward",
            "--layout",
            B_6DOF,
            "--noise-dbw",
            "-100",
            "--seed",
            "4",
        ])
        .arg("--poses")
        .arg(poses)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn streamed_6dof_forward_writes_the_bytes_of_the_whole_file_path_at_any_thread_count() {
    let dir = common::tempdir();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let all: Vec<Pose6> = (0..9000).map(|_| common::random_pose6(&mut rng)).collect();
    let poses = dir.path().join("poses6.csv");
    write_poses6(&poses, &all).unwrap();
    assert!(std::fs::metadata(&poses).unwrap().len() > 4 * 256 * 1024);
    let whole = dir.path().join("poses6_not_plain.csv");
    common::not_plain_copy(&poses, &whole);
    let reference = dir.path().join("whole.csv");
    let r = forward6(&whole, &reference, 2);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let expected = std::fs::read(&reference).unwrap();
    for threads in [1, 2, 7] {
        let out = dir.path().join(format!("streamed_{threads}.csv"));
        let r = forward6(&poses, &out, threads);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        assert!(
            std::fs::read(&out).unwrap() == expected,
            "{threads} threads: other bytes than the whole-file path"
        );
    }
    // And the voltages are the model's (noise-free: the row's bits).
    let layout = emtsim::sim::layout_file::load_layout(Path::new(B_6DOF)).unwrap();
    let model = ForwardModel::new(&layout).unwrap();
    let out = dir.path().join("clean.csv");
    let r = emtsim()
        .args(["forward", "--layout", B_6DOF, "--poses"])
        .arg(&poses)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows.len(), all.len() + 1);
    for j in [0, 4321, all.len() - 1] {
        let got: Vec<f64> = rows[j + 1].split(',').map(|f| f.parse().unwrap()).collect();
        let mut u = vec![0.0; got.len()];
        voltages6(&model, &layout.sensor_coils, &all[j], &mut u).unwrap();
        assert_eq!(got, u, "row {j}");
    }
}

#[test]
fn a_6dof_sensor_coil_on_a_transmitter_names_the_poses_real_line_streamed_or_not() {
    let dir = common::tempdir();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(10);
    let mut all: Vec<Pose6> = (0..9000).map(|_| common::random_pose6(&mut rng)).collect();
    // Pose 7000 (line 7002) has its sensor coil 1 (offset −2 mm along its z) at the centre of
    // transmitter 3.
    let centre = preset("b").unwrap().coils[2].position;
    all[7000] = Pose6::new(centre + DVec3::new(0.0, 0.0, 0.002), DQuat::IDENTITY);
    // And pose 8500 with it at transmitter 1's: the first in the file is the error.
    let centre = preset("b").unwrap().coils[0].position;
    all[8500] = Pose6::new(centre + DVec3::new(0.0, 0.0, 0.002), DQuat::IDENTITY);
    let poses = dir.path().join("poses6.csv");
    write_poses6(&poses, &all).unwrap();
    let out = dir.path().join("u.csv");
    std::fs::write(&out, "kept\n").unwrap();
    // The same file read whole, with an empty line after its header: the pose is on line 7003.
    let text = std::fs::read_to_string(&poses).unwrap();
    let spaced = dir.path().join("spaced6.csv");
    std::fs::write(&spaced, text.replacen('\n', "\n\n", 1)).unwrap();
    for (file, line) in [(&poses, 7002), (&spaced, 7003)] {
        let r = forward6(file, &out, 2);
        assert_eq!(r.status.code(), Some(2));
        let err = String::from_utf8_lossy(&r.stderr);
        let name = file.file_name().unwrap().to_string_lossy();
        assert!(
            err.contains(&format!("{name}:{line}: x_mm,y_mm,z_mm:"))
                && err.contains("transmitter 3")
                && err.lines().count() == 1,
            "{err}"
        );
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "kept\n");
    }
}
