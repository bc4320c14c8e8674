//! A failed solve never counts as zero error (issue 11, item 3), and the calibration's trials
//! validate only the coil they move (item 4).

mod common;

use emtsim::sim::{ForwardModel, Pose, PoseErrors, PoseResult, SolveReport, SweepResult};
use glam::DVec3;

fn result(truth: Pose, estimate: Pose, converged: bool) -> PoseResult {
    PoseResult {
        truth,
        solve: SolveReport {
            pose: estimate,
            residual_v: 0.0,
            iterations: 3,
            converged,
            starts: 1,
        },
        errors: PoseErrors::between(&truth, &estimate),
    }
}

#[test]
fn a_failed_solve_at_its_start_does_not_count_as_zero_error() {
    let truth = Pose::from_mm_deg(0.0, 0.0, 300.0, 10.0, 20.0);
    let off = Pose::from_mm_deg(3.0, 4.0, 300.0, 10.0, 20.0); // 5 mm off
    // Two converged solves 5 mm off, two failed ones that stayed at their start, the truth.
    let sweep = SweepResult::from_poses(vec![
        result(truth, off, true),
        result(truth, truth, false),
        result(truth, off, true),
        result(truth, truth, false),
    ]);
    let s = sweep.summary;
    assert_eq!(s.failed, 2);
    assert!((s.position_mm.mean - 5.0).abs() < 1e-9, "{s:?}");
    assert!((s.position_mm.max - 5.0).abs() < 1e-9);
    assert!((s.position_mm.median - 5.0).abs() < 1e-9);
    // All failed: no statistic at all rather than 0 mm.
    let none = SweepResult::from_poses(vec![result(truth, truth, false)]).summary;
    assert_eq!(none.failed, 1);
    assert!(none.position_mm.mean.is_nan() && none.position_mm.rms.is_nan());
}

#[test]
fn the_json_summary_shows_no_statistic_when_every_solve_failed() {
    let truth = Pose::from_mm_deg(0.0, 0.0, 300.0, 10.0, 20.0);
    let s = SweepResult::from_poses(vec![result(truth, truth, false)]).summary;
    let j = emtsim::cli::common::summary_json("x", 1, emtsim::sim::NoiseModel::None, 1, &s, 0.0);
    assert_eq!(j["position_mm"]["mean"], serde_json::Value::Null);
    assert_eq!(j["failed"], 1);
}

#[test]
fn the_text_summary_shows_a_dash_not_nan_when_every_solve_failed() {
    let truth = Pose::from_mm_deg(0.0, 0.0, 300.0, 10.0, 20.0);
    let s = SweepResult::from_poses(vec![result(truth, truth, false)]).summary;
    let text = emtsim::cli::common::summary_table(&s);
    assert!(!text.to_lowercase().contains("nan"), "{text}");
    let row = text
        .lines()
        .find(|l| l.starts_with("position error"))
        .unwrap();
    assert_eq!(
        row.split_whitespace().filter(|c| *c == "-").count(),
        5,
        "{row}"
    );
    // A statistic that exists is printed as a number.
    let off = Pose::from_mm_deg(3.0, 4.0, 300.0, 10.0, 20.0);
    let s = SweepResult::from_poses(vec![result(truth, off, true)]).summary;
    let text = emtsim::cli::common::summary_table(&s);
    let row = text
        .lines()
        .find(|l| l.starts_with("position error"))
        .unwrap();
    assert!(row.contains("5.000"), "{row}");
    // The cell the per-layer tables share: a dash, a number, a large number apart.
    use emtsim::cli::common::stat_cell;
    assert_eq!(stat_cell(f64::NAN, 12, 3), format!("{:>12}", "-"));
    assert_eq!(stat_cell(5.0, 12, 3), "       5.000");
    assert_eq!(stat_cell(2.5e11, 10, 3), "  2.500e11");
}

#[test]
fn a_moved_coil_model_equals_a_full_model_and_checks_that_coil() {
    let mut layout = common::random_layout(11, 12);
    let full = ForwardModel::new(&layout).unwrap();
    layout.coils[4].position += DVec3::new(0.01, -0.02, 0.005);
    layout.coils[4].theta += 0.3;
    let moved = ForwardModel::for_moved_coil(&layout, 4).unwrap();
    let fresh = ForwardModel::new(&layout).unwrap();
    let pose = Pose::from_mm_deg(10.0, 20.0, 250.0, 30.0, 40.0);
    assert_eq!(
        moved.voltages_vec(&pose).unwrap(),
        fresh.voltages_vec(&pose).unwrap()
    );
    assert_ne!(
        full.voltages_vec(&pose).unwrap(),
        fresh.voltages_vec(&pose).unwrap()
    );
    // Onto another coil: refused, naming both.
    layout.coils[4].position = layout.coils[9].position;
    let err = ForwardModel::for_moved_coil(&layout, 4)
        .unwrap_err()
        .to_string();
    assert!(err.contains("coil 5 and coil 10"), "{err}");
    // Out of its range: refused in the user's units.
    layout.coils[4].position = DVec3::new(20.0, 0.0, 0.0);
    let err = ForwardModel::for_moved_coil(&layout, 4)
        .unwrap_err()
        .to_string();
    assert!(err.contains("coil 5: x_mm: 20000 mm is outside"), "{err}");
}

#[test]
fn no_file_ever_holds_nan_or_inf() {
    let dir = common::tempdir();
    let path = dir.path().join("x.csv");
    std::fs::write(&path, "old").unwrap();
    let header = vec!["a".to_string(), "b".to_string()];
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let rows = vec![
            vec!["1".to_string(), "2".to_string()],
            vec!["3".into(), format!("{bad}")],
        ];
        let err = emtsim::sim::csv_io::write_rows(&path, &header, rows)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("line 3, column b") && err.contains("not a finite number"),
            "{err}"
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
    }
    let poses = [Pose::from_mm_deg(f64::NAN, 0.0, 300.0, 0.0, 0.0)];
    assert!(emtsim::sim::csv_io::write_poses(&path, &poses).is_err());
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
}

#[test]
fn f2_counts_a_failed_solve_as_at_least_a_metre_not_as_its_small_error() {
    use emtsim::experiments::layout_objective::{FAILED_SOLVE_PENALTY_M, Objective};
    use emtsim::sim::{AccuracySweep, NoiseModel, TestVolume};
    // Layout b with a weak amplifier: at -100 dBW some solves from the truth fail.
    let mut layout = emtsim::sim::presets::preset("b").unwrap();
    layout.sensor.amplifier_gain = 1e-3;
    let seed = 7;
    let f2 = emtsim::experiments::evaluate_objective(&layout, Objective::MinRmse, seed).unwrap();
    // The same solves through the accuracy sweep (F2 is its RMS), with the penalty by hand.
    let sweep = AccuracySweep::new(&layout, TestVolume::paper(), NoiseModel::Dbw(-100.0), seed)
        .unwrap()
        .run()
        .unwrap();
    let failed = sweep.poses.iter().filter(|p| !p.solve.converged).count();
    assert!(failed > 0, "the case needs failed solves");
    let sum: f64 = sweep
        .poses
        .iter()
        .map(|p| {
            let e2 = p.errors.position_m.powi(2);
            if p.solve.converged {
                e2
            } else {
                e2.max(FAILED_SOLVE_PENALTY_M.powi(2))
            }
        })
        .sum();
    let expected = (sum / sweep.poses.len() as f64).sqrt();
    assert!(
        (f2 - expected).abs() <= 1e-12 * expected,
        "F2 {f2} m, expected {expected} m"
    );
    assert!(f2 >= FAILED_SOLVE_PENALTY_M * (failed as f64 / 726.0).sqrt());
}

/// Where the signal is below the noise (preset b at −60 dBW, σ = 1 mV, the poses at z = 550 mm),
/// the least-squares fit can lie at infinity, where the model's voltages vanish and the residual
/// is the noise's own norm, within the 6σ threshold: the solver walked out to 1e11 m and reported
/// it converged, and `accuracy` counted such solves (mean position error 2.2e11 mm, max
/// 1.6e14 mm). A solve that ends beyond `MAX_RANGE_M` of every coil is no measurement and is
/// reported as failed, so the statistics are of the solves that are measurements.
#[test]
fn a_solve_that_walks_off_to_infinity_below_the_noise_is_not_converged() {
    use emtsim::sim::pose_solver::{MAX_RANGE_M, PoseSolver, StepOutcome, retry_starts};
    use emtsim::sim::presets::preset;
    use emtsim::sim::{AccuracySweep, NoiseModel, TestVolume};
    let sweep = AccuracySweep::new(
        &preset("b").unwrap(),
        TestVolume::paper(),
        NoiseModel::Dbw(-60.0),
        1,
    )
    .unwrap();
    let result = sweep.run().unwrap();
    let model = sweep.model();
    let nearest = |x: DVec3| {
        (0..model.n_coils())
            .map(|i| (x - model.coil_centre(i)).length())
            .fold(f64::INFINITY, f64::min)
    };
    for (j, p) in result.poses.iter().enumerate() {
        let d = nearest(p.solve.pose.position);
        assert!(
            d <= MAX_RANGE_M || !p.solve.converged,
            "pose {j}: converged {d:e} m from the nearest coil"
        );
    }
    // The case is real: from one of the retry starts around the true pose, a solve walks out
    // there and stops on its tolerances with a residual within the threshold (converged by
    // the residual, but not called converged).
    let options = sweep.options;
    let walked_off = (0..sweep.len())
        .filter(|&j| {
            let measured = sweep.measured(j).unwrap();
            retry_starts(&sweep.pose(j)).iter().any(|start| {
                let Ok(mut s) = PoseSolver::new(model, &measured, start, options) else {
                    return false;
                };
                while let StepOutcome::Running = s.step() {}
                let rms = (s.cost() / measured.len() as f64).sqrt();
                let beyond = nearest(s.current().0) > MAX_RANGE_M;
                if beyond {
                    assert!(
                        !s.report().converged,
                        "pose {j}: converged beyond the range"
                    );
                }
                beyond && s.at_minimum() && rms <= options.residual_tol_v
            })
        })
        .count();
    assert!(walked_off >= 1, "no solve walked off");
    // Every statistic is of measurements: the worst error is below the range itself.
    let s = result.summary;
    assert!(s.position_mm.max < MAX_RANGE_M * 1e3, "{s:?}");
    eprintln!("{walked_off} solves walked off; {s:?}");
}

/// The search without a guess ranks its ends within the coils' range before the others: at
/// −60 dBW on preset b's paper poses at z = 550 mm it answered one of the 121 (pose 616) with a
/// pose 1e9 m away (its lowest residual). Now no answer lies beyond `MAX_RANGE_M` (and a
/// polished end out there would not be called converged).
#[test]
fn the_search_answers_within_the_coils_range_below_the_noise() {
    use emtsim::sim::global_search::GlobalSearch;
    use emtsim::sim::pose_solver::{MAX_RANGE_M, SolverOptions};
    use emtsim::sim::presets::preset;
    use emtsim::sim::{AccuracySweep, NoiseModel, TestVolume};
    let noise = NoiseModel::Dbw(-60.0);
    let sweep = AccuracySweep::new(&preset("b").unwrap(), TestVolume::paper(), noise, 1).unwrap();
    let model = sweep.model();
    let search = GlobalSearch::default().prepare(model);
    let options = SolverOptions::for_noise_sigma(noise.sigma_v());
    let mut solved = 0;
    for j in (0..sweep.len()).filter(|&j| sweep.pose(j).position.z > 0.5) {
        let r = search.solve(&sweep.measured(j).unwrap(), options).unwrap();
        let d = (0..model.n_coils())
            .map(|i| (r.pose.position - model.coil_centre(i)).length())
            .fold(f64::INFINITY, f64::min);
        assert!(
            d <= MAX_RANGE_M,
            "pose {j}: answered {d:e} m from the nearest coil"
        );
        solved += 1;
    }
    assert_eq!(solved, 121);
}
