//! Same seed, same bytes; 1 and 2 threads alike.

mod common;

use assert_cmd::Command;
use emtsim::sim::presets::preset;
use emtsim::sim::test_volume::GridSpec;
use emtsim::sim::{AccuracySweep, NoiseModel, TestVolume};

fn sweep_bits(threads: usize, seed: u64) -> Vec<u64> {
    common::with_threads(threads, || {
        let sweep = AccuracySweep::new(
            &preset("b").unwrap(),
            TestVolume::paper(),
            NoiseModel::Dbw(-100.0),
            seed,
        )
        .unwrap();
        let r = sweep.run().unwrap();
        r.poses
            .iter()
            .flat_map(|p| {
                let [x, y, z, phi, theta] = p.solve.pose.to_mm_deg();
                [x, y, z, phi, theta, p.solve.residual_v].map(f64::to_bits)
            })
            .collect()
    })
}

/// `AccuracySweep::over_grid` computes each true pose when it solves it instead of holding the
/// list: the per-pose results and the summary-only sweep must equal those of the listed volume
/// bit for bit (and the summary-only sweep the full one's summary).
#[test]
fn a_grid_sweep_without_its_pose_list_gives_the_same_results() {
    let grid = GridSpec::from_ranges(
        [-200.0, -150.0, 60.0],
        [200.0, 150.0, 460.0],
        [80.0, 75.0, 100.0],
    )
    .unwrap();
    let layout = preset("b").unwrap();
    let noise = NoiseModel::Dbw(-110.0);
    let listed =
        AccuracySweep::new(&layout, TestVolume::grid_with_sweep("g", grid), noise, 3).unwrap();
    let lazy = AccuracySweep::over_grid(&layout, grid, noise, 3).unwrap();
    assert_eq!(lazy.len(), grid.len());
    let a = listed.run().unwrap();
    let b = lazy.run().unwrap();
    assert_eq!(a.poses, b.poses);
    assert_eq!(a.summary, b.summary);
    let summary_only = lazy.run_summary_with_progress(|_, _| true).unwrap();
    assert_eq!(summary_only, a.summary);
}

#[test]
fn one_and_two_threads_give_identical_results() {
    assert_eq!(sweep_bits(1, 5), sweep_bits(2, 5));
}

#[test]
fn different_seeds_give_different_noise() {
    assert_ne!(sweep_bits(2, 5), sweep_bits(2, 6));
}

#[test]
fn same_seed_gives_the_same_bytes_from_the_cli() {
    let dir = common::tempdir();
    let run = |name: &str, threads: &str| {
        let out = dir.path().join(name);
        Command::cargo_bin("emtsim")
            .unwrap()
            .env("RAYON_NUM_THREADS", threads)
            .args(["accuracy", "--preset", "c", "--seed", "9", "--csv"])
            .arg(&out)
            .assert()
            .success();
        std::fs::read(out).unwrap()
    };
    let a = run("a.csv", "1");
    let b = run("b.csv", "2");
    assert!(!a.is_empty());
    assert_eq!(a, b);
}
