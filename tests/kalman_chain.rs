//! The Kalman experiments (5- and 6-DOF) and the stream measure a layout's `[electronics]`
//! chain (docs/MODEL.md "The measurement chain"): they measured with the white noise of the
//! level given (the CLI's default −100 dBW) whatever the chain, and the 6-DOF experiment with the
//! chain's placeholder level, 1 V.
//!
//! Each check sets a white-noise-only chain whose amplitude σ is 100 µV (−80 dBW) and compares
//! with the AWGN model at that level on the same layout without the chain (the chain's white
//! noise equals the AWGN model's, `tests/measurement_chain.rs`). The runs draw different noise,
//! so the figures agree only statistically: an RMS over 100 samples has a relative standard
//! error of about 7 % (5-DOF position: three coordinates), two such runs' ratio about 10 %; the
//! bounds [0.7, 1.43] are over 3 standard errors wide. At −100 dBW (what the runs used before)
//! the errors are ten times smaller, far outside them.
//!
//! `--rate-hz` samples the paper's 100 s track at the tracker's rate (`chain`: the chain's
//! update rate): the raw errors keep their distribution, the filter averages more samples.

mod common;

use assert_cmd::Command;
use emtsim::experiments::kalman6_experiment::{Kalman6Config, Kalman6Experiment};
use emtsim::igtl::tracker_simulation::TrackerSimulation;
use emtsim::sim::layout_file::{load_layout, save_layout};
use emtsim::sim::measurement_simulator::{CHAIN_NOISE, MeasurementSimulator};
use emtsim::sim::presets::preset;
use emtsim::sim::{Layout, NoiseModel};
use glam::{DQuat, DVec3};

/// The chain's amplitude σ, V (−80 dBW).
const SIGMA_AMP_V: f64 = 1e-4;

/// `base` with 8 coils at 1000…1700 Hz and a white-noise chain of 50 kHz, 500 samples (100 Hz
/// bins): σ_amp = density·√(fs/N) = 10·density, [`SIGMA_AMP_V`].
fn with_chain(l: Layout) -> Layout {
    with_chain_sigma(l, SIGMA_AMP_V)
}

/// [`with_chain`] with the amplitude σ `sigma_amp_v`.
fn with_chain_sigma(l: Layout, sigma_amp_v: f64) -> Layout {
    let l = common::with_white_chain(l, 500, sigma_amp_v / 10.0);
    let sim = MeasurementSimulator::new(&l, CHAIN_NOISE, 1).unwrap();
    assert!((sim.amplitude_sigma_v() / sigma_amp_v - 1.0).abs() < 1e-12);
    l
}

fn without_chain(l: &Layout) -> Layout {
    Layout {
        electronics: None,
        ..l.clone()
    }
}

fn within_statistics(chain: f64, awgn: f64, what: &str) {
    let ratio = chain / awgn;
    assert!(
        (0.7..1.43).contains(&ratio),
        "{what}: chain {chain}, AWGN at -80 dBW {awgn} (ratio {ratio})"
    );
}

fn kalman_json(args: &[&str], layout: &std::path::Path) -> serde_json::Value {
    let mut all: Vec<std::ffi::OsString> = ["experiment", "kalman", "--json", "--layout"]
        .iter()
        .map(Into::into)
        .collect();
    all.push(layout.into());
    all.extend(args.iter().map(Into::into));
    common::emtsim_json(all)
}

#[test]
fn the_kalman_experiment_is_measured_through_the_layouts_chain() {
    let dir = tempfile::tempdir().unwrap();
    let chain = with_chain(preset("b").unwrap());
    let (chain_path, plain_path) = (dir.path().join("chain.toml"), dir.path().join("plain.toml"));
    save_layout(&chain, &chain_path).unwrap();
    save_layout(&without_chain(&chain), &plain_path).unwrap();
    let c = kalman_json(&[], &chain_path);
    let a80 = kalman_json(&["--noise-dbw", "-80"], &plain_path);
    let a100 = kalman_json(&["--noise-dbw", "-100"], &plain_path);
    let raw = |v: &serde_json::Value| v["raw"]["position_rms_mm"].as_f64().unwrap();
    within_statistics(raw(&c), raw(&a80), "raw position RMS (mm)");
    assert!(raw(&c) > 4.0 * raw(&a100), "{} vs {}", raw(&c), raw(&a100));
    // The filter's R follows the chain's σ: it still filters.
    let filtered = c["filtered"]["position_rms_mm"].as_f64().unwrap();
    assert!(
        filtered < 0.5 * raw(&c),
        "filtered {filtered} vs raw {}",
        raw(&c)
    );
    // The JSON says which noise: the chain's, as `accuracy` does.
    let sigma = c["electronics"]["amplitude_sigma_v"].as_f64().unwrap();
    assert!((sigma / SIGMA_AMP_V - 1.0).abs() < 1e-12, "{c}");
    assert!(
        (c["noise_dbw"].as_f64().unwrap() + 80.0).abs() < 1e-9,
        "{c}"
    );
    // The chain sets the noise: a level beside it is refused, as in `accuracy`.
    let out = Command::cargo_bin("emtsim")
        .unwrap()
        .args(["experiment", "kalman", "--noise-dbw", "-100", "--layout"])
        .arg(&chain_path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("[electronics] sets the noise"));
}

#[test]
fn the_6dof_kalman_experiment_is_measured_through_the_layouts_chain_not_1_v_of_noise() {
    let b6 = load_layout(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/b-6dof.toml"
    )))
    .unwrap();
    let chain = with_chain(b6);
    let run = |l: &Layout, noise| {
        Kalman6Experiment::new(l, noise, 1, Kalman6Config::default())
            .unwrap()
            .run()
            .unwrap()
    };
    let c = run(&chain, CHAIN_NOISE);
    let a = run(&without_chain(&chain), NoiseModel::Dbw(-80.0));
    within_statistics(
        c.raw.position_rms_mm,
        a.raw.position_rms_mm,
        "6-DOF raw position RMS (mm)",
    );
    within_statistics(
        c.raw.rotation_rms_deg,
        a.raw.rotation_rms_deg,
        "6-DOF raw rotation RMS (deg)",
    );
}

#[test]
fn the_stream_is_measured_through_the_layouts_chain() {
    // 200 samples at one pose: the SD of the raw x about its mean.
    let chain = with_chain(preset("b").unwrap());
    let x_sd = |l: &Layout, noise| {
        let mut t = TrackerSimulation::new(l, noise, 3, 0.0, 0.02, None).unwrap();
        let position = DVec3::new(0.03, -0.04, 0.25);
        let rotation = DQuat::from_rotation_x(0.6);
        let xs: Vec<f64> = (0..200)
            .filter_map(|k| t.sample(k, position, rotation).unwrap())
            .map(|s| s.raw.0.x)
            .collect();
        assert_eq!(xs.len(), 200, "no sample is lost");
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
    };
    let c = x_sd(&chain, CHAIN_NOISE);
    let a = x_sd(&without_chain(&chain), NoiseModel::Dbw(-80.0));
    // 200 samples: the SD's relative standard error is 5 %, the ratio's 7 %.
    within_statistics(c, a, "stream x jitter (m)");
    assert!(
        TrackerSimulation::new(&chain, CHAIN_NOISE, 3, 0.0, 0.02, None)
            .unwrap()
            .simulator()
            .chain()
            .is_some()
    );
}

#[test]
fn the_paper_track_at_a_rate_keeps_its_100_s() {
    use emtsim::experiments::kalman_experiment::{PAPER_DURATION_S, Trajectory};
    assert_eq!(Trajectory::paper_every(1.0), Some(Trajectory::paper()));
    assert_eq!(Trajectory::paper().samples as f64, PAPER_DURATION_S);
    assert_eq!(Trajectory::paper_every(0.08).unwrap().samples, 1250);
    assert_eq!(Trajectory::paper_every(1e9).unwrap().samples, 2);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert_eq!(Trajectory::paper_every(bad), None, "{bad}");
    }
}

#[test]
fn the_kalman_experiment_at_the_chains_update_rate_filters_more_samples() {
    // σ_amp = 10 µV (−100 dBW), where the raw errors are a few mm and the linearised filter
    // holds (at 100 µV, tens of mm, it gains far less from more samples).
    let dir = tempfile::tempdir().unwrap();
    let chain = with_chain_sigma(preset("b").unwrap(), 1e-5);
    let path = dir.path().join("chain.toml");
    save_layout(&chain, &path).unwrap();
    let rate = MeasurementSimulator::new(&chain, CHAIN_NOISE, 1)
        .unwrap()
        .chain()
        .unwrap()
        .update_rate_hz();
    assert_eq!(rate, 100.0, "50 kHz / 500 samples");
    // `chain` is the chain's update rate: the same run as the number itself.
    let mut by_name = kalman_json(&["--rate-hz", "chain"], &path);
    let mut by_number = kalman_json(&["--rate-hz", "100"], &path);
    assert_eq!(by_name["args"]["rate_hz"], "chain");
    by_name["args"] = serde_json::Value::Null;
    by_number["args"] = serde_json::Value::Null;
    assert_eq!(by_name, by_number);
    assert_eq!(by_name["samples"], 10_000);
    assert_eq!(by_name["rate_hz"], 100.0);
    // Against the paper's 1 Hz: each raw sample is one window as before (its RMS within the
    // statistics), and the filter, averaging 100 times as many, ends far below.
    let paper = kalman_json(&[], &path);
    let rms = |v: &serde_json::Value, what: &str| v[what]["position_rms_mm"].as_f64().unwrap();
    within_statistics(
        rms(&by_name, "raw"),
        rms(&paper, "raw"),
        "raw RMS at 100 Hz / 1 Hz",
    );
    assert!(
        rms(&by_name, "filtered") < 0.5 * rms(&paper, "filtered"),
        "filtered {} at 100 Hz vs {} at 1 Hz",
        rms(&by_name, "filtered"),
        rms(&paper, "filtered")
    );
    // The 6-DOF experiment along the same track at 10 Hz: 1000 samples, the filtered rotation
    // below the 1 Hz one.
    let b6 = load_layout(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/b-6dof.toml"
    )))
    .unwrap();
    use emtsim::experiments::kalman6_experiment::Trajectory6;
    let run6 = |dt_s: f64| {
        Kalman6Experiment::with_trajectory(
            &b6,
            NoiseModel::Dbw(-100.0),
            1,
            Kalman6Config {
                dt_s,
                ..Kalman6Config::default()
            },
            Trajectory6::paper_every(dt_s).unwrap(),
        )
        .unwrap()
        .run()
        .unwrap()
    };
    let (slow, fast) = (run6(1.0), run6(0.1));
    assert_eq!((slow.samples.len(), fast.samples.len()), (100, 1000));
    assert_eq!(
        slow.to_json(),
        Kalman6Experiment::new(&b6, NoiseModel::Dbw(-100.0), 1, Kalman6Config::default())
            .unwrap()
            .run()
            .unwrap()
            .to_json()
    );
    within_statistics(
        fast.raw.position_rms_mm,
        slow.raw.position_rms_mm,
        "6-DOF raw RMS at 10 Hz / 1 Hz",
    );
    assert!(
        fast.filtered.rotation_rms_deg < 0.6 * slow.filtered.rotation_rms_deg,
        "{} vs {}",
        fast.filtered.rotation_rms_deg,
        slow.filtered.rotation_rms_deg
    );
}
