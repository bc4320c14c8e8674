//! Same seed, same bytes; 1 and 2 threads alike.

mod common;

use assert_cmd::Command;
use emtsim::sim::presets::preset;
use emtsim::sim::{AccuracySweep, NoiseModel, TestVolume};

fn sweep_bits(threads: usize, seed: u64) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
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
