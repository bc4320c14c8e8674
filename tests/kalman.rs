//! Tests of the constant-velocity Kalman filter, the RTS smoother and the paper's Kalman experiment
//! (docs/MODEL.md "Kalman filtering").

use assert_cmd::Command;
use emtsim::experiments::constant_velocity_kalman::{
    ConstantVelocityKalman, FilterStep, Measurement, MeasurementCov, ProcessNoise, State, StateCov,
    process_covariance, transition,
};
use emtsim::experiments::kalman_experiment::{KalmanConfig, KalmanExperiment, KalmanResult};
use emtsim::experiments::rts_smoother::rts_smooth;
use emtsim::sim::NoiseModel;
use emtsim::sim::presets::preset;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Quantile of χ² with `k` degrees of freedom by the Wilson–Hilferty approximation
/// `k (1 − 2/(9k) + z √(2/(9k)))³` (relative error below 1e-3 for k ≥ 100), `z` the standard
/// normal quantile.
fn chi2_quantile(k: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * k);
    k * (1.0 - a + z * a.sqrt()).powi(3)
}

/// Standard normal quantiles of 0.975 and 0.995.
const Z_975: f64 = 1.959_963_985;
const Z_995: f64 = 2.575_829_304;

const DT: f64 = 1.0;
const NOISE: ProcessNoise = ProcessNoise {
    position_m_s2: 2e-3,
    angle_rad_s2: 5e-3,
};

/// A full (correlated) measurement covariance `R = L Lᵀ`.
fn measurement_factor() -> MeasurementCov {
    let mut l = MeasurementCov::zeros();
    let diag = [1e-3, 0.8e-3, 0.5e-3, 0.01, 0.008];
    for i in 0..5 {
        l[(i, i)] = diag[i];
        for j in 0..i {
            l[(i, j)] = 0.3 * diag[i].min(diag[j]);
        }
    }
    l
}

struct Run {
    truth: Vec<State>,
    steps: Vec<FilterStep>,
    nis: Vec<f64>,
}

/// One Monte-Carlo run of the linear constant-velocity system the filter assumes: the initial
/// state drawn from the filter's prior, white acceleration per interval, measurements with
/// covariance R. `drop_phi` leaves φ out of every other update.
fn simulate(seed: u64, steps: usize, drop_phi: bool) -> Run {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    let x0_mean =
        State::from_column_slice(&[0.0, 0.0, 0.35, -3.0, -3.0, 1e-3, 2e-3, 3e-3, 0.017, 0.035]);
    let p0_std = [2e-3, 2e-3, 2e-3, 0.02, 0.02, 5e-3, 5e-3, 5e-3, 0.05, 0.05];
    let p0 = StateCov::from_diagonal(&State::from_iterator(p0_std.iter().map(|s| s * s)));
    let mut x = x0_mean + State::from_iterator(p0_std.iter().map(|s| s * normal()));
    let l = measurement_factor();
    let r = l * l.transpose();
    let f = transition(DT);
    let mut filter = ConstantVelocityKalman::new(x0_mean, p0, DT, NOISE).unwrap();
    let mut run = Run {
        truth: Vec::new(),
        steps: Vec::new(),
        nis: Vec::new(),
    };
    for k in 0..steps {
        if k > 0 {
            // Truth: constant acceleration within the interval, drawn per coordinate.
            let mut w = State::zeros();
            for i in 0..5 {
                let a = normal()
                    * if i < 3 {
                        NOISE.position_m_s2
                    } else {
                        NOISE.angle_rad_s2
                    };
                w[i] = a * DT * DT / 2.0;
                w[i + 5] = a * DT;
            }
            x = f * x + w;
        }
        let v = l * Measurement::from_iterator((0..5).map(|_| normal()));
        let z = x.fixed_rows::<5>(0) + v;
        let (prior_state, prior_cov) = if k > 0 {
            let (s, c) = filter.predict();
            (*s, *c)
        } else {
            (*filter.state(), *filter.covariance())
        };
        let used = [true, true, true, !(drop_phi && k % 2 == 1), true];
        filter.update_components(&z, &r, used).unwrap();
        run.nis.push(filter.last_nis().unwrap());
        run.truth.push(x);
        run.steps.push(FilterStep {
            prior_state,
            prior_cov,
            posterior_state: *filter.state(),
            posterior_cov: *filter.covariance(),
        });
    }
    run
}

fn nees(truth: &State, estimate: &State, cov: &StateCov) -> f64 {
    let e = truth - estimate;
    e.dot(&cov.cholesky().unwrap().solve(&e))
}

const RUNS: usize = 100;
const STEPS: usize = 50;

/// Consistency of the filter (Bar-Shalom et al. 2001, §5.4): over M = 100 Monte-Carlo runs the
/// mean NEES at each step is χ²(10M)/M distributed. Its two-sided 95% bounds
/// [χ²₀.₀₂₅(1000)/100, χ²₀.₉₇₅(1000)/100] ≈ [9.14, 10.89] must hold at 95% of the 50 steps; at
/// most 7 of 50 outside (the binomial chance of more is 0.3%). The grand mean over all steps and
/// runs must lie within 10 ± 0.4 (the per-step means have std √(20/M) ≈ 0.45, and averaging 50
/// correlated steps shrinks that several times). The NIS (5 dof, independent over time for a
/// consistent filter) must have its grand mean within the 99% bounds of χ²(5NM)/(NM).
fn check_consistency(drop_phi: bool) {
    let runs: Vec<Run> = (0..RUNS)
        .map(|s| simulate(1000 + s as u64, STEPS, drop_phi))
        .collect();
    let m = RUNS as f64;
    let (lo, hi) = (
        chi2_quantile(10.0 * m, -Z_975) / m,
        chi2_quantile(10.0 * m, Z_975) / m,
    );
    assert!(
        (lo - 9.14).abs() < 0.01 && (hi - 10.89).abs() < 0.01,
        "bounds {lo} {hi}"
    );
    let mut outside = 0;
    let mut grand = 0.0;
    for k in 0..STEPS {
        let mean: f64 = runs
            .iter()
            .map(|r| {
                nees(
                    &r.truth[k],
                    &r.steps[k].posterior_state,
                    &r.steps[k].posterior_cov,
                )
            })
            .sum::<f64>()
            / m;
        grand += mean / STEPS as f64;
        if !(lo..=hi).contains(&mean) {
            outside += 1;
        }
    }
    assert!(
        outside <= 7,
        "{outside} of {STEPS} steps outside [{lo}, {hi}]"
    );
    assert!((grand - 10.0).abs() < 0.4, "grand mean NEES {grand}");
    let n_nis: usize = runs.iter().map(|r| r.nis.len()).sum();
    let dof_per = if drop_phi { 4.5 } else { 5.0 };
    let nis_mean: f64 = runs.iter().flat_map(|r| r.nis.iter()).sum::<f64>() / n_nis as f64;
    let k = dof_per * n_nis as f64;
    let (nlo, nhi) = (
        chi2_quantile(k, -Z_995) / n_nis as f64,
        chi2_quantile(k, Z_995) / n_nis as f64,
    );
    assert!(
        (nlo..=nhi).contains(&nis_mean),
        "mean NIS {nis_mean} outside [{nlo}, {nhi}]"
    );
}

#[test]
fn filter_is_consistent_nees_within_chi_square_bounds() {
    check_consistency(false);
}

#[test]
fn filter_with_dropped_components_is_consistent() {
    check_consistency(true);
}

/// The RTS smoother on the same simulated data: its RMS position and angle errors are below the
/// filter's, and its NEES (against P_{k|N}) is consistent (grand mean within 10 ± 0.4).
#[test]
fn rts_smoother_beats_the_filter_and_is_consistent() {
    let f = transition(DT);
    let (mut filt_pos, mut smooth_pos, mut filt_ang, mut smooth_ang, mut smooth_nees) =
        (0.0, 0.0, 0.0, 0.0, 0.0);
    for s in 0..RUNS {
        let run = simulate(5000 + s as u64, STEPS, false);
        let smoothed = rts_smooth(&run.steps, &f).unwrap();
        assert_eq!(smoothed.len(), STEPS);
        // The last smoothed estimate is the last filtered one.
        assert_eq!(smoothed[STEPS - 1].0, run.steps[STEPS - 1].posterior_state);
        for (k, (xs, ps)) in smoothed.iter().enumerate() {
            let ef = run.truth[k] - run.steps[k].posterior_state;
            let es = run.truth[k] - xs;
            filt_pos += ef.fixed_rows::<3>(0).norm_squared();
            smooth_pos += es.fixed_rows::<3>(0).norm_squared();
            filt_ang += ef.fixed_rows::<2>(3).norm_squared();
            smooth_ang += es.fixed_rows::<2>(3).norm_squared();
            smooth_nees += nees(&run.truth[k], xs, ps);
        }
    }
    assert!(
        smooth_pos < 0.8 * filt_pos,
        "smoothed {smooth_pos} vs filtered {filt_pos}"
    );
    assert!(
        smooth_ang < 0.8 * filt_ang,
        "smoothed {smooth_ang} vs filtered {filt_ang}"
    );
    let mean = smooth_nees / (RUNS * STEPS) as f64;
    assert!((mean - 10.0).abs() < 0.4, "smoothed NEES {mean}");
}

/// `Q` of the discrete white-noise acceleration model equals the covariance of `G a`,
/// `G = (Δt²/2, Δt)`, and `F` advances position by Δt · rate.
#[test]
fn process_model_closed_form() {
    let dt = 0.5;
    let q = process_covariance(
        dt,
        &ProcessNoise {
            position_m_s2: 2.0,
            angle_rad_s2: 3.0,
        },
    );
    let g = [dt * dt / 2.0, dt];
    for i in 0..5 {
        let s2: f64 = if i < 3 { 4.0 } else { 9.0 };
        assert!((q[(i, i)] - s2 * g[0] * g[0]).abs() < 1e-15);
        assert!((q[(i, i + 5)] - s2 * g[0] * g[1]).abs() < 1e-15);
        assert!((q[(i + 5, i + 5)] - s2 * g[1] * g[1]).abs() < 1e-15);
    }
    let x = State::from_column_slice(&[1.0, 2.0, 3.0, 4.0, 5.0, 0.1, 0.2, 0.3, 0.4, 0.5]);
    let y = transition(dt) * x;
    for i in 0..5 {
        assert!((y[i] - (x[i] + dt * x[i + 5])).abs() < 1e-15);
        assert_eq!(y[i + 5], x[i + 5]);
    }
}

/// The Kalman experiment of docs/MODEL.md on `layout` at −100 dBW with the default configuration.
fn paper_run(layout: &emtsim::sim::Layout, seed: u64) -> KalmanResult {
    KalmanExperiment::new(
        layout,
        NoiseModel::Dbw(-100.0),
        seed,
        KalmanConfig::default(),
    )
    .unwrap()
    .run()
}

/// docs/MODEL.md "Kalman filtering" on layout b at −100 dBW with fixed seeds: the raw RMS position error
/// within 30% of the paper's 5.28 mm, the filtered at least 3× smaller, the smoothed below the
/// filtered on average; the axis angle errors reduced likewise.
#[test]
fn kalman_experiment_matches_the_paper() {
    let layout = preset("b").unwrap();
    let (mut filt, mut smooth) = (0.0, 0.0);
    for seed in 1..=5 {
        let r = paper_run(&layout, seed);
        assert_eq!(r.samples.len(), 100);
        assert_eq!(r.failed_solves, 0);
        let raw = r.raw.position_rms_mm;
        assert!(
            (raw - 5.28).abs() <= 0.3 * 5.28,
            "seed {seed}: raw RMS {raw} mm"
        );
        assert!(
            r.filtered.position_rms_mm * 3.0 <= raw,
            "seed {seed}: filtered {} vs raw {raw}",
            r.filtered.position_rms_mm
        );
        assert!(
            r.smoothed.position_rms_mm * 3.0 <= raw,
            "seed {seed}: smoothed {}",
            r.smoothed.position_rms_mm
        );
        assert!(
            r.filtered.axis_rms_deg * 3.0 <= r.raw.axis_rms_deg,
            "seed {seed}: axis {:?} vs {:?}",
            r.filtered,
            r.raw
        );
        filt += r.filtered.position_rms_mm;
        smooth += r.smoothed.position_rms_mm;
        // The samples follow the docs/MODEL.md trajectory at 1 Hz.
        let last = r.samples.last().unwrap();
        assert_eq!(last.t_s, 99.0);
        let p = last.truth.position * 1e3;
        assert!(
            (p.x - 99.0).abs() < 1e-9 && (p.y - 198.0).abs() < 1e-9 && (p.z - 647.0).abs() < 1e-9
        );
    }
    assert!(
        smooth < filt,
        "smoothed {smooth} vs filtered {filt} (sums over 5 seeds)"
    );
}

/// Seeds 64, 94, 134 and 162 (layout b, −100 dBW) ended with the filtered RMS only 1.4–1.5 times
/// below the raw one: at the pole (t = 90 s, θ = 0) the linearised measurement covariance coupled
/// position and θ so strongly that one raw sample's position error went through in full. With the
/// cross-covariance dropped at the pole the filter stays at least 3 times below the raw error.
#[test]
fn the_filter_is_not_thrown_off_at_the_pole() {
    let layout = preset("b").unwrap();
    for seed in [64, 94, 134, 162] {
        let r = paper_run(&layout, seed);
        let (raw, filt) = (r.raw.position_rms_mm, r.filtered.position_rms_mm);
        assert!(
            filt * 3.0 <= raw,
            "seed {seed}: filtered {filt} vs raw {raw}"
        );
        // The error after the pole stays at the level before it.
        let worst_after = r
            .samples
            .iter()
            .filter(|s| s.t_s >= 90.0)
            .map(|s| s.filtered_errors.position_m * 1e3)
            .fold(0.0, f64::max);
        assert!(
            worst_after < 3.0,
            "seed {seed}: {worst_after} mm after the pole"
        );
    }
}

/// The measurement covariance derived from the noise level predicts the raw errors: the mean of
/// Σ_{x,y,z} (e_i / σ_i)² over 5 × 100 raw solves is 3 when each σ_i is right (whatever the
/// correlations); ±20% allows for the sampling spread (std of the mean ≈ 0.12 for Gaussian
/// errors) and the first-order approximation.
#[test]
fn measurement_noise_from_noise_level_predicts_raw_errors() {
    let layout = preset("b").unwrap();
    let mut sum = 0.0;
    let mut n = 0;
    for seed in 11..=15 {
        let r = paper_run(&layout, seed);
        for s in &r.samples {
            let e = s.raw.position - s.truth.position;
            sum += (e.x / s.measurement_std[0]).powi(2)
                + (e.y / s.measurement_std[1]).powi(2)
                + (e.z / s.measurement_std[2]).powi(2);
            n += 1;
        }
    }
    let mean = sum / n as f64;
    assert!(
        (mean - 3.0).abs() < 0.6,
        "mean normalised squared raw error {mean}"
    );
}

#[test]
fn kalman_experiment_steps_one_sample_at_a_time_and_repeats() {
    let layout = preset("b").unwrap();
    let mut exp =
        KalmanExperiment::new(&layout, NoiseModel::Dbw(-100.0), 9, KalmanConfig::default())
            .unwrap();
    let mut count = 0;
    while let Some(s) = exp.step() {
        assert_eq!(s.t_s, count as f64);
        assert!(s.smoothed.is_none());
        count += 1;
    }
    assert_eq!(count, 100);
    assert!(exp.is_finished() && exp.error().is_none());
    let a = exp.finish();
    let b = KalmanExperiment::new(&layout, NoiseModel::Dbw(-100.0), 9, KalmanConfig::default())
        .unwrap()
        .run();
    assert_eq!(a.filtered, b.filtered);
    assert_eq!(a.smoothed, b.smoothed);
    assert!(a.samples.iter().all(|s| s.smoothed.is_some()));
    assert!(
        KalmanExperiment::new(
            &layout,
            NoiseModel::None,
            1,
            KalmanConfig {
                dt_s: 0.0,
                ..KalmanConfig::default()
            }
        )
        .is_err()
    );
}

#[test]
fn cli_experiment_kalman_json_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("kalman.csv");
    let output = Command::cargo_bin("emtsim")
        .unwrap()
        .args([
            "experiment",
            "kalman",
            "--preset",
            "b",
            "--noise-dbw",
            "-100",
            "--seed",
            "2",
            "--json",
            "--csv",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(json["samples"], 100);
    for part in ["raw", "filtered", "smoothed"] {
        for key in ["position_rms_mm", "axis_rms_deg", "orientation_rms_deg"] {
            assert!(json[part][key].as_f64().unwrap() >= 0.0, "{part}.{key}");
        }
    }
    assert!(
        json["filtered"]["position_rms_mm"].as_f64().unwrap() * 3.0
            <= json["raw"]["position_rms_mm"].as_f64().unwrap()
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("t_s,true_x_mm,") && header.ends_with(",raw_converged"),
        "{header}"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 100);
    assert_eq!(rows[0].split(',').count(), header.split(',').count());

    let output = Command::cargo_bin("emtsim")
        .unwrap()
        .args([
            "experiment",
            "kalman",
            "--layout",
            "/nonexistent/layout.toml",
        ])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("/nonexistent/layout.toml"), "{stderr}");
}

/// The Kalman experiment measures the layout's metal (it measured with the plain model, so a
/// layout's distorters changed nothing): noise-free, each raw solve is the minimum of the
/// undistorted fit to the distorted voltages, so its error is the distortion experiment's error
/// with the metal at that pose (solved from the truth there, from the previous estimate here; to
/// 1e-6 mm), and a sphere 5 m away changes nothing. The same for the 6-DOF experiment.
#[test]
fn the_kalman_experiments_measure_the_layouts_metal() {
    use emtsim::experiments::distortion_experiment::DistortionSetup;
    use emtsim::experiments::distortion_experiment6::DistortionSetup6;
    use emtsim::experiments::kalman6_experiment::{Kalman6Config, Kalman6Experiment};
    use emtsim::sim::distorter::{Distorter, SphereDistorter};
    use glam::DVec3;
    let sphere = |centre_mm: [f64; 3]| {
        Distorter::Sphere(SphereDistorter {
            centre: DVec3::from_array(centre_mm) * 1e-3,
            radius_m: 0.02,
            conductivity_s_per_m: 3.5e7,
            relative_permeability: 1.0,
        })
    };
    let mut near = preset("b").unwrap();
    near.distorters = vec![sphere([50.0, 160.0, 500.0])];
    let mut far = preset("b").unwrap();
    far.distorters = vec![sphere([0.0, 0.0, 5000.0])];
    let run = |layout: &emtsim::sim::Layout| {
        let mut e =
            KalmanExperiment::new(layout, NoiseModel::None, 1, KalmanConfig::default()).unwrap();
        while e.step().is_some() {}
        assert_eq!(e.error(), None);
        e.finish()
    };
    let (with, away, plain) = (run(&near), run(&far), run(&preset("b").unwrap()));
    let setup = DistortionSetup::new(&near, NoiseModel::None, 1).unwrap();
    let mut largest: f64 = 0.0;
    for (k, s) in with.samples.iter().enumerate() {
        let d = setup.run_pose(&s.truth, k as u64).unwrap();
        assert!(
            (s.raw_errors.position_m - d.with_metal.position_m).abs() < 1e-9,
            "sample {k}: {} against {} m",
            s.raw_errors.position_m,
            d.with_metal.position_m
        );
        largest = largest.max(s.raw_errors.position_m);
    }
    assert!(largest > 1e-4, "the metal moves the solves: {largest} m");
    for (a, b) in away.samples.iter().zip(&plain.samples) {
        assert!((a.raw_errors.position_m - b.raw_errors.position_m).abs() < 1e-9);
    }
    // The 6-DOF experiment, its sensor's coils each measured with the metal.
    let mut near6 = near.clone();
    near6.sensor_coils = emtsim::sim::layout_file::load_layout(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/b-6dof.toml"
    )))
    .unwrap()
    .sensor_coils;
    let r6 = Kalman6Experiment::new(&near6, NoiseModel::None, 1, Kalman6Config::default())
        .unwrap()
        .run()
        .unwrap();
    let setup6 = DistortionSetup6::new(&near6, NoiseModel::None, 1).unwrap();
    for (k, s) in r6.samples.iter().enumerate() {
        let d = setup6.run_pose(&s.truth, k as u64).unwrap();
        assert!(
            (s.raw_errors.position_m - d.with_metal.position_m).abs() < 1e-9,
            "6-DOF sample {k}: {} against {} m",
            s.raw_errors.position_m,
            d.with_metal.position_m
        );
    }
    assert!(r6.raw.position_rms_mm > 0.1, "{}", r6.raw.position_rms_mm);
}

/// The filtered position RMS of one run of the paper's track at `rate_hz` (b, −100 dBW).
fn filtered_rms_at_rate_mm(layout: &emtsim::sim::Layout, seed: u64, rate_hz: f64) -> f64 {
    use emtsim::experiments::kalman_experiment::Trajectory;
    let dt_s = 1.0 / rate_hz;
    KalmanExperiment::with_trajectory(
        layout,
        NoiseModel::Dbw(-100.0),
        seed,
        KalmanConfig {
            dt_s,
            ..KalmanConfig::default()
        },
        Trajectory::paper_every(dt_s).unwrap(),
    )
    .unwrap()
    .run()
    .filtered
    .position_rms_mm
}

/// A filter limited by its measurement noise gains as `Δt^{3/8}` from a higher rate (the
/// Kalman–Bucy filter of a double integrator: steady-state position variance `√2 q^{1/4} r^{3/4}`
/// with `r = σ²Δt`), so from 1 to 100 Hz its error falls to 100^{−3/8} = 0.18. The (φ, θ) chart's
/// second-order bias, which reached the position through the correlations of R, did not average
/// away and held it at 0.28 (b, −100 dBW, seeds 0–7: 0.205 mm at 100 Hz against 0.67 mm at 1 Hz);
/// taken off (`pose_measurement::chart_bias`), 0.16. The bound 0.22 allows for the spread of
/// eight seeds.
#[test]
fn the_5dof_filter_at_a_trackers_rate_is_not_held_back_by_the_chart_bias() {
    let layout = preset("b").unwrap();
    let (mut slow, mut fast) = (0.0, 0.0);
    for seed in 0..8 {
        slow += filtered_rms_at_rate_mm(&layout, seed, 1.0);
        fast += filtered_rms_at_rate_mm(&layout, seed, 100.0);
    }
    let ratio = fast / slow;
    assert!(
        ratio <= 0.22,
        "filtered RMS at 100 Hz / 1 Hz = {ratio} (mean {} / {} mm)",
        fast / 8.0,
        slow / 8.0
    );
}

/// The measurement covariance keeps both tangent directions of the axis at a pole: its position
/// block is the Cramér–Rao position variance there (`crlb_at`, from the normal matrix of the
/// tangent parametrisation), the same in every chart of that axis. Linearised in (φ, θ), whose φ
/// column vanishes at a pole, it came out as if the axis were known across the meridian (b at
/// (0, 0, 350) mm, θ = 0: σ_x 0.9 mm against σ_y 4.4 mm). Away from the pole it is the chart's
/// own first-order covariance `σ² (J_χᵀ J_χ)⁻¹`, `J_χ` from `ForwardModel::jacobian`.
#[test]
fn the_measurement_covariance_at_a_pole_keeps_both_tangent_directions() {
    use emtsim::experiments::crlb::crlb_at;
    use emtsim::experiments::kalman_experiment::measurement_cov_from_sigma;
    use emtsim::sim::{ForwardModel, Pose};
    use glam::DVec3;
    let layout = preset("b").unwrap();
    let model = ForwardModel::new(&layout).unwrap();
    let sigma = NoiseModel::Dbw(-100.0).sigma_v();
    let x = DVec3::new(0.0, 0.02, 0.35);
    let bound = crlb_at(&model, &Pose::new(x, 0.0, 0.0), sigma)
        .unwrap()
        .position_std_m;
    let traces: Vec<f64> = [
        (0.0, 0.0),
        (0.7, 0.0),
        (-2.0, 0.0),
        (1.0, 2.0 * std::f64::consts::PI),
    ]
    .iter()
    .map(|&(phi, theta)| {
        let r = measurement_cov_from_sigma(&model, sigma, &Pose::new(x, phi, theta));
        assert!(
            r[(3, 3)].sqrt() > 1e3,
            "φ undefined at a pole: {}",
            r[(3, 3)]
        );
        r[(0, 0)] + r[(1, 1)] + r[(2, 2)]
    })
    .collect();
    for t in &traces {
        // The prior of 1 m² against an information of ~1e6 m⁻²: 1e-4 relative is ample.
        assert!(
            (t.sqrt() / bound - 1.0).abs() < 1e-4,
            "position std {} mm against the bound {} mm",
            t.sqrt() * 1e3,
            bound * 1e3
        );
        assert!((t / traces[0] - 1.0).abs() < 1e-9);
    }
    // Away from a pole: the chart's own linearisation.
    let z = Pose::new(x, 0.4, 0.6);
    let mut u = vec![0.0; model.n_coils()];
    let mut jac = vec![[0.0; 5]; model.n_coils()];
    model.jacobian(&z, &mut u, &mut jac).unwrap();
    let mut info = MeasurementCov::zeros();
    for row in &jac {
        let j = Measurement::from_column_slice(row);
        info += j * j.transpose() / (sigma * sigma);
    }
    let direct = info.try_inverse().unwrap();
    let r = measurement_cov_from_sigma(&model, sigma, &z);
    for i in 0..5 {
        for j in 0..5 {
            let scale = (direct[(i, i)] * direct[(j, j)]).sqrt();
            assert!(
                (r[(i, j)] - direct[(i, j)]).abs() < 1e-4 * scale,
                "R[{i}][{j}] = {} against {}",
                r[(i, j)],
                direct[(i, j)]
            );
        }
    }
}

/// The JSON of a 5-DOF run counts its failed raw solves, as the text and the 6-DOF JSON do (it
/// left them out): b at −50 dBW, seed 1, where raw errors are half a metre and solves fail.
#[test]
fn the_kalman_json_counts_the_failed_raw_solves() {
    let r = KalmanExperiment::new(
        &preset("b").unwrap(),
        NoiseModel::Dbw(-50.0),
        1,
        KalmanConfig::default(),
    )
    .unwrap()
    .run();
    let failed = r.samples.iter().filter(|s| !s.raw_converged).count();
    assert!(failed >= 5, "{failed} failed solves");
    assert_eq!(r.failed_solves, failed);
    assert_eq!(r.to_json()["failed_solves"], failed);
}
