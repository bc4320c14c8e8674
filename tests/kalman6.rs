//! The 6-DOF Kalman experiment (issue 9 item 2): the multiplicative filter on SO(3), its
//! consistency on a synthetic track, and the paper's trajectory with a two-coil sensor.

use assert_cmd::Command;
use emtsim::experiments::constant_velocity_kalman::ProcessNoise;
use emtsim::experiments::error_state_kalman6::{ErrorStateKalman6, Measurement6Cov, Nominal6};
use emtsim::experiments::kalman6_experiment::{Kalman6Config, Kalman6Experiment};
use emtsim::sim::NoiseModel;
use emtsim::sim::layout_file::load_layout;
use emtsim::sim::pose6::{Pose6, quat_exp};
use glam::DVec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::path::Path;

const LAYOUT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");

/// A truth with exactly constant velocity and angular velocity, measured as truth ⊞ N(0, R):
/// the filter's normalised estimation error squared (NEES, 6 pose components) averaged over 200
/// runs of 50 steps must lie in the two-sided 99 % χ² interval of 6·200 degrees of freedom
/// divided by 200 ([5.53, 6.49], normal approximation of χ²: 6 ± 2.576 √(12/200)).
#[test]
fn error_state_filter_is_consistent_on_so3() {
    let dt = 1.0;
    let noise = ProcessNoise {
        position_m_s2: 1e-9,
        angle_rad_s2: 1e-9,
    };
    let r_diag = [1e-6, 4e-6, 9e-6, 1e-4, 4e-4, 2.5e-5];
    let r = Measurement6Cov::from_diagonal(&nalgebra::Vector6::from_column_slice(&r_diag));
    let runs = 200;
    let steps = 50;
    let mut nees_at_end = 0.0;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let draw = |rng: &mut ChaCha8Rng| -> [f64; 6] {
        std::array::from_fn(|i| {
            let z: f64 = StandardNormal.sample(rng);
            z * r_diag[i].sqrt()
        })
    };
    for _ in 0..runs {
        let truth0 = Nominal6 {
            position: DVec3::new(0.01, 0.02, 0.3),
            rotation: quat_exp(DVec3::new(0.3, -1.0, 2.0)),
            velocity: DVec3::new(1e-3, 2e-3, 3e-3),
            angular_velocity: DVec3::new(0.02, -0.03, 0.01),
        };
        let measure = |t: &Nominal6, e: [f64; 6]| {
            Pose6::new(
                t.position + DVec3::new(e[0], e[1], e[2]),
                quat_exp(DVec3::new(e[3], e[4], e[5])) * t.rotation,
            )
        };
        let mut truth = truth0;
        let z0 = measure(&truth, draw(&mut rng));
        // The filter starts at rest with rate stds 10 mm/s and 0.1 rad/s, which cover the true
        // rates (3.7 mm/s, 0.037 rad/s) as a prior of the truth.
        let mut f = ErrorStateKalman6::from_measurement(&z0, &r, [1e-2, 0.1], dt, noise).unwrap();
        for _ in 1..steps {
            truth = truth.predicted(dt);
            f.predict();
            f.update(&measure(&truth, draw(&mut rng)), &r).unwrap();
        }
        let e = truth.minus(f.state());
        let p = f.covariance().fixed_view::<6, 6>(0, 0).into_owned();
        let e6 = e.fixed_rows::<6>(0).into_owned();
        nees_at_end += e6.dot(&p.cholesky().unwrap().solve(&e6));
    }
    let mean = nees_at_end / runs as f64;
    let half = 2.576 * (12.0 / runs as f64).sqrt();
    assert!(
        (mean - 6.0).abs() < half,
        "mean NEES {mean}, expected 6 ± {half}"
    );
}

fn run(seed: u64) -> emtsim::experiments::kalman6_experiment::Kalman6Result {
    let layout = load_layout(Path::new(LAYOUT)).unwrap();
    Kalman6Experiment::new(
        &layout,
        NoiseModel::from_dbw(Some(-100.0)),
        seed,
        Kalman6Config::default(),
    )
    .unwrap()
    .run()
    .unwrap()
}

/// On the paper's trajectory (with roll) at −100 dBW, seeds 0–19: on every seed the filtered
/// RMS position error is below 0.5× the raw one (measured 0.13–0.34×), the rotation RMS below
/// 0.5× (0.29–0.42×) and the roll RMS below 0.7× (0.42–0.60×); the smoother's rotation RMS is
/// below the filter's on every seed, its position RMS on average over the seeds below 0.8× the
/// filter's (measured 0.68×; on single seeds up to 1.01×); no raw solve fails.
#[test]
fn filtered_6dof_errors_are_below_the_raw_ones_on_the_papers_trajectory() {
    let mut ratio_sum = 0.0;
    for seed in 0..20 {
        let r = run(seed);
        assert_eq!(r.failed_solves, 0, "seed {seed}");
        assert_eq!(r.samples.len(), 100);
        let (raw, f, s) = (r.raw, r.filtered, r.smoothed);
        assert!(
            f.position_rms_mm < 0.5 * raw.position_rms_mm,
            "seed {seed}: {f:?} vs {raw:?}"
        );
        assert!(
            f.rotation_rms_deg < 0.5 * raw.rotation_rms_deg,
            "seed {seed}: {f:?} vs {raw:?}"
        );
        assert!(
            f.roll_rms_deg < 0.7 * raw.roll_rms_deg,
            "seed {seed}: {f:?} vs {raw:?}"
        );
        assert!(s.rotation_rms_deg < f.rotation_rms_deg, "seed {seed}");
        ratio_sum += s.position_rms_mm / f.position_rms_mm;
    }
    assert!(
        ratio_sum / 20.0 < 0.8,
        "smoother/filter {}",
        ratio_sum / 20.0
    );
}

/// `emtsim experiment kalman --layout <6-DOF>` runs the 6-DOF experiment: its JSON equals the
/// library's run, and the CSV has one row per sample with quaternion columns.
#[test]
fn cli_runs_the_6dof_kalman_experiment() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("k6.csv");
    let out = Command::cargo_bin("emtsim")
        .unwrap()
        .args([
            "experiment",
            "kalman",
            "--layout",
            LAYOUT,
            "--seed",
            "3",
            "--json",
            "--csv",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let lib = run(3);
    assert_eq!(v["sensor_coils"], 2);
    assert_eq!(v["samples"], 100);
    let got = v["filtered"]["roll_rms_deg"].as_f64().unwrap();
    assert!((got - lib.filtered.roll_rms_deg).abs() <= 1e-12 * got.abs());
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with(
            "t_s,true_x_mm,true_y_mm,true_z_mm,true_qw,true_qx,true_qy,true_qz,raw_x_mm"
        )
    );
    assert_eq!(header.split(',').count(), 39);
    assert_eq!(lines.count(), 100);
}
