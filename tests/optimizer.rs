//! Tests of the generalised pattern search (known test functions, bounds, constraints) and of the
//! layout optimisation (objectives against independent computations, constraints against the
//! paper's layouts, the optimiser's results against the paper's (c), (d), (g), (h)).
//!
//! The full optimisation runs of the check are `#[ignore]`d in `cargo test` (minutes in a
//! debug build) and run by `.ci/run` in a release build:
//! `cargo test --release --no-default-features --test optimizer -- --ignored`.

mod common;

use emtsim::experiments::layout_constraints::{LayoutConstraints, Region};
use emtsim::experiments::layout_objective::{
    ChannelCache, Objective, ObjectiveEvaluator, evaluate_objective,
};
use emtsim::experiments::layout_optimizer::{
    LayoutOptimizer, OptimizerOptions, layout_from_shifts,
};
use emtsim::experiments::pattern_search::{
    FnProblem, PatternSearch, PatternSearchOptions, StopReason,
};
use emtsim::sim::layout_file::{layout_to_toml, parse_layout};
use emtsim::sim::presets::preset;
use emtsim::sim::{AccuracySweep, ForwardModel, NoiseModel, TestVolume};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

fn gps_options(max_evals: usize) -> PatternSearchOptions {
    PatternSearchOptions {
        initial_mesh: 1.0,
        min_mesh: 1e-7,
        max_evals,
        ..Default::default()
    }
}

#[test]
fn shifted_quadratic_4d_reaches_its_minimum() {
    let centre = [1.5, -2.25, 0.75, 3.0];
    let weights = [1.0, 10.0, 0.5, 3.0];
    let f = |x: &[f64]| {
        (0..4)
            .map(|k| weights[k] * (x[k] - centre[k]).powi(2))
            .sum::<f64>()
    };
    let problem = FnProblem::new(vec![-10.0; 4], vec![10.0; 4], f);
    let mut s = PatternSearch::new(problem, &[0.0; 4], gps_options(20_000)).unwrap();
    let end = s.run();
    assert_eq!(s.stop_reason(), Some(StopReason::MeshConverged));
    for (k, (x, c)) in s.best_point().iter().zip(centre).enumerate() {
        // The coordinate poll on a separable quadratic converges to within the final mesh.
        assert!((x - c).abs() < 1e-6, "x[{k}] = {x}");
    }
    assert!(end.value < 1e-11, "f = {}", end.value);
}

/// The opportunistic poll (`poll_batch`): on a separable quadratic in 8 dimensions it reaches the
/// minimum, every evaluation is counted, improving iterations stop after the batch that improved
/// (fewer points than the complete poll's), and the result is the same, to the bit, on 1 and 3
/// threads (the batch size, not the thread count, decides which points are evaluated). A batch
/// as large as the poll is the complete poll. (On this separable problem the complete poll's
/// combined step, which moves every coordinate at once, needs fewer evaluations: 686 against
/// 818. The batches pay where most poll points go unused, as on F2; README.)
#[test]
fn an_opportunistic_poll_stops_at_the_improving_batch_at_any_thread_count() {
    let centre = [1.5, -2.25, 0.75, 3.0, -0.5, 2.0, -1.0, 0.25];
    let poll_points = 2 * centre.len() + 4;
    let run = |poll_batch: usize, threads: usize| {
        let calls = AtomicUsize::new(0);
        let f = |x: &[f64]| {
            calls.fetch_add(1, Ordering::Relaxed);
            (0..8)
                .map(|k| (1.0 + k as f64) * (x[k] - centre[k]).powi(2))
                .sum::<f64>()
        };
        let problem = FnProblem::new(vec![-10.0; 8], vec![10.0; 8], f);
        let options = PatternSearchOptions {
            poll_batch,
            search_points: 4,
            ..gps_options(200_000)
        };
        common::with_threads(threads, || {
            let mut s = PatternSearch::new(problem, &[0.0; 8], options).unwrap();
            let mut short_improving_polls = 0;
            let mut evaluations = s.evaluations();
            while !s.is_finished() {
                let r = s.step();
                let spent = r.evaluations - evaluations;
                evaluations = r.evaluations;
                // The poll points, and the combined step when two coordinates improved.
                assert!(
                    spent <= poll_points + 1,
                    "{spent} evaluations in one iteration"
                );
                if r.improved && spent < poll_points {
                    short_improving_polls += 1;
                }
            }
            assert_eq!(s.stop_reason(), Some(StopReason::MeshConverged));
            assert_eq!(calls.load(Ordering::Relaxed), s.evaluations());
            (
                s.best_point().to_vec(),
                s.best_value().to_bits(),
                s.evaluations(),
                short_improving_polls,
            )
        })
    };
    let complete = run(0, 2);
    assert_eq!(run(poll_points, 2), complete);
    assert_eq!(complete.3, 0, "the complete poll evaluates every point");
    let one = run(3, 1);
    assert_eq!(run(3, 3), one);
    assert!(one.3 > 0, "no improving poll stopped early");
    for (k, (x, c)) in one.0.iter().zip(centre).enumerate() {
        assert!((x - c).abs() < 1e-6, "x[{k}] = {x}");
        assert!((complete.0[k] - c).abs() < 1e-6);
    }
}

#[test]
fn rosenbrock_2d_and_4d() {
    // f = Σ 100 (x_{k+1} − x_k²)² + (1 − x_k)², minimum 0 at (1, …, 1).
    let rosenbrock = |x: &[f64]| {
        (0..x.len() - 1)
            .map(|k| 100.0 * (x[k + 1] - x[k] * x[k]).powi(2) + (1.0 - x[k]).powi(2))
            .sum::<f64>()
    };
    for (n, start) in [(2, vec![-1.2, 1.0]), (4, vec![-1.2, 1.0, -1.2, 1.0])] {
        let problem = FnProblem::new(vec![-5.0; n], vec![5.0; n], rosenbrock);
        let options = PatternSearchOptions {
            search_points: 2 * n,
            min_mesh: 1e-9,
            ..gps_options(400_000)
        };
        let mut s = PatternSearch::new(problem, &start, options).unwrap();
        s.run();
        for k in 0..n {
            assert!(
                (s.best_point()[k] - 1.0).abs() < 1e-3,
                "n = {n}: x[{k}] = {} after {} evaluations",
                s.best_point()[k],
                s.evaluations()
            );
        }
        assert!(s.best_value() < 1e-6, "n = {n}: f = {}", s.best_value());
    }
}

#[test]
fn minimum_on_a_bound_is_reached_and_bounds_are_never_crossed() {
    // Unconstrained minimum (3, −2) outside the box [−1, 1]²: the bounded minimum is (1, −1).
    let outside = AtomicUsize::new(0);
    let f = |x: &[f64]| {
        if x.iter().any(|v| !(-1.0..=1.0).contains(v)) {
            outside.fetch_add(1, Ordering::Relaxed);
        }
        (x[0] - 3.0).powi(2) + (x[1] + 2.0).powi(2)
    };
    let problem = FnProblem::new(vec![-1.0; 2], vec![1.0; 2], f);
    let mut s = PatternSearch::new(problem, &[0.1, 0.3], gps_options(10_000)).unwrap();
    s.run();
    assert_eq!(
        outside.load(Ordering::Relaxed),
        0,
        "points outside the bounds were evaluated"
    );
    // Poll steps stop at the bound, so the bound is reached exactly.
    assert_eq!(s.best_point(), &[1.0, -1.0]);
}

#[test]
fn nonlinear_constraint_is_respected_and_its_minimum_found() {
    // min (x−3)² + (y−3)² subject to x² + y² ≤ 2: the minimum is (1, 1), on the circle, where
    // the coordinate poll alone stalls; the diagonal search points slide along it.
    let infeasible_evaluated = AtomicUsize::new(0);
    let feasible = |x: &[f64]| x[0] * x[0] + x[1] * x[1] <= 2.0;
    let f = |x: &[f64]| {
        if !feasible(x) {
            infeasible_evaluated.fetch_add(1, Ordering::Relaxed);
        }
        (x[0] - 3.0).powi(2) + (x[1] - 3.0).powi(2)
    };
    let problem = FnProblem::new(vec![-5.0; 2], vec![5.0; 2], f).with_constraint(feasible);
    let options = PatternSearchOptions {
        search_points: 4,
        min_mesh: 1e-8,
        ..gps_options(50_000)
    };
    let mut s = PatternSearch::new(problem, &[-1.0, 0.5], options).unwrap();
    s.run();
    assert_eq!(
        infeasible_evaluated.load(Ordering::Relaxed),
        0,
        "the extreme barrier evaluated an infeasible point"
    );
    let x = s.best_point();
    assert!(feasible(x));
    assert!(
        (x[0] - 1.0).abs() < 1e-3 && (x[1] - 1.0).abs() < 1e-3,
        "x = {x:?}"
    );
}

#[test]
fn start_outside_bounds_or_infeasible_is_an_error_and_budget_is_kept() {
    let f = |x: &[f64]| x[0] * x[0];
    assert!(
        PatternSearch::new(
            FnProblem::new(vec![0.0], vec![1.0], f),
            &[2.0],
            gps_options(10)
        )
        .is_err()
    );
    let p = FnProblem::new(vec![-1.0], vec![1.0], f).with_constraint(|x: &[f64]| x[0] > 0.5);
    assert!(PatternSearch::new(p, &[0.0], gps_options(10)).is_err());
    // A budget of 7 evaluations on a 3-D problem (6 poll points per iteration) is kept exactly.
    let g = |x: &[f64]| x.iter().map(|v| (v - 0.3).powi(2)).sum::<f64>();
    let mut s = PatternSearch::new(
        FnProblem::new(vec![-1.0; 3], vec![1.0; 3], g),
        &[0.0; 3],
        gps_options(7),
    )
    .unwrap();
    s.run();
    assert_eq!(s.evaluations(), 7);
    assert_eq!(s.stop_reason(), Some(StopReason::EvaluationBudget));
}

#[test]
fn min_spacing_is_eq_11() {
    let b = preset("b").unwrap();
    let c = LayoutConstraints::for_region(Region::Box, &b);
    // √(15² + 15²) mm.
    assert!((c.min_spacing_m * 1e3 - 450f64.sqrt()).abs() < 1e-12);
}

#[test]
fn paper_layouts_satisfy_their_regions_constraints() {
    for (id, region) in [
        ("b", Region::Box),
        ("c", Region::Box),
        ("d", Region::Box),
        ("f", Region::Volume),
        ("g", Region::Volume),
        ("h", Region::Volume),
    ] {
        let l = preset(id).unwrap();
        let v = LayoutConstraints::for_region(region, &l).violations(&l);
        assert!(v.is_empty(), "preset {id} in region {region}: {v:?}");
        assert!(LayoutConstraints::for_region(region, &l).satisfied(&l));
    }
    // The around-volume layouts do not fit the field-generator box (z > 70 mm).
    for id in ["e", "f", "g", "h"] {
        let l = preset(id).unwrap();
        let v = LayoutConstraints::for_region(Region::Box, &l).violations(&l);
        assert!(v.iter().any(|s| s.contains("z =")), "preset {id}: {v:?}");
    }
}

#[test]
fn violations_name_the_coils() {
    let mut l = preset("b").unwrap();
    let c = LayoutConstraints::for_region(Region::Box, &l);
    // Coil 2 10 mm from coil 1; coil 5 inside the test volume (and above the box).
    l.coils[1].position = l.coils[0].position + glam::DVec3::new(0.010, 0.0, 0.0);
    l.coils[4].position = glam::DVec3::new(0.0, 0.0, 0.3);
    let v = c.violations(&l);
    assert!(!c.satisfied(&l));
    assert!(
        v.iter()
            .any(|s| s.starts_with("coils 1 and 2: centres 10.000 mm apart")),
        "{v:?}"
    );
    assert!(
        v.iter()
            .any(|s| s.starts_with("coil 5: centre 0.000 mm from the test volume")),
        "{v:?}"
    );
    assert!(
        v.iter().any(|s| s.starts_with("coil 5: z = 300.000 mm")),
        "{v:?}"
    );
}

#[test]
fn f1_is_one_over_the_mean_voltage_of_the_forward_model() {
    for id in ["b", "g"] {
        let l = preset(id).unwrap();
        let model = ForwardModel::new(&l).unwrap();
        let volume = TestVolume::optimisation_set();
        assert_eq!(volume.len(), 2178);
        let mut sum = 0.0;
        for p in &volume.poses {
            sum += model
                .voltages_vec(p)
                .unwrap()
                .iter()
                .map(|u| u.abs())
                .sum::<f64>();
        }
        let expected = (volume.len() * l.coils.len()) as f64 / sum;
        let f1 = evaluate_objective(&l, Objective::MaxVoltage, 1).unwrap();
        assert!(
            (f1 / expected - 1.0).abs() < 1e-12,
            "{id}: {f1} vs {expected}"
        );
    }
}

#[test]
fn f2_is_the_rms_position_error_of_the_accuracy_sweep() {
    for (id, seed) in [("b", 1), ("h", 7)] {
        let l = preset(id).unwrap();
        let sweep =
            AccuracySweep::new(&l, TestVolume::paper(), NoiseModel::Dbw(-100.0), seed).unwrap();
        let rms_mm = sweep.run().unwrap().summary.position_mm.rms;
        let f2 = evaluate_objective(&l, Objective::MinRmse, seed).unwrap();
        assert!(
            (f2 * 1e3 / rms_mm - 1.0).abs() < 1e-12,
            "{id}: {} mm vs {rms_mm} mm",
            f2 * 1e3
        );
    }
}

#[test]
fn cached_voltages_equal_the_forward_model_and_moved_coil_values_equal_full_ones() {
    let b = preset("b").unwrap();
    let ev = ObjectiveEvaluator::new(Objective::MinRmse, 8, 3, NoiseModel::Dbw(-100.0));
    let ChannelCache::Voltages(v) = ev.cache(&b).unwrap() else {
        panic!("F2 caches voltages")
    };
    let model = ForwardModel::new(&b).unwrap();
    for (j, p) in ev.poses().iter().enumerate() {
        // Same arithmetic as the core: bit-identical.
        assert_eq!(
            &v[j * 8..(j + 1) * 8],
            model.voltages_vec(p).unwrap().as_slice(),
            "pose {j}"
        );
    }
    // Move coil 3 (index 2) by (7 mm, −4 mm, 2 mm, 10°, −5°).
    let mut x = vec![0.0; 40];
    x[10..15].copy_from_slice(&[7.0, -4.0, 2.0, 10.0, -5.0]);
    let moved = layout_from_shifts(&b, &x);
    for objective in Objective::ALL {
        let ev = ObjectiveEvaluator::new(objective, 8, 3, NoiseModel::Dbw(-100.0));
        let centre = ev.cache(&b).unwrap();
        let fast = ev.value_with_moved_coil(&moved, &centre, 2).unwrap();
        let full = ev.value(&moved).unwrap();
        assert!(
            (fast / full - 1.0).abs() < 1e-13,
            "{objective}: {fast} vs {full}"
        );
        assert!(
            fast != ev.value(&b).unwrap(),
            "{objective}: moving a coil must change the value"
        );
    }
}

fn check_result(opt: &LayoutOptimizer, objective: Objective, region: Region, seed: u64) {
    let best = opt.best_layout();
    // The result survives the round trip through a layout file and satisfies every constraint.
    let reloaded = parse_layout(&layout_to_toml(&best), Path::new("opt.toml")).unwrap();
    let v = LayoutConstraints::for_region(region, &reloaded).violations(&reloaded);
    assert!(v.is_empty(), "{objective} {region}: {v:?}");
    let again = evaluate_objective(&reloaded, objective, seed).unwrap();
    // F1 is a smooth sum; F2 is defined to the solver's tolerance only (the last-bit change of
    // the file round trip can change a solve's iteration count, ~1e-11 m per pose).
    let tolerance = if objective.is_monte_carlo() {
        1e-6
    } else {
        1e-9
    };
    assert!(
        (again / opt.best_value() - 1.0).abs() < tolerance,
        "{objective}: {again} vs {}",
        opt.best_value()
    );
    // The history starts at the start value and never gets worse.
    let h = opt.history();
    assert_eq!(h[0].best_value, opt.start_value());
    assert!(
        h.windows(2)
            .all(|w| w[1].best_value <= w[0].best_value && w[1].evaluations >= w[0].evaluations)
    );
    assert_eq!(h.last().unwrap().best_value, opt.best_value());
    assert!(opt.evaluations() <= opt.options().max_evals);
}

#[test]
fn short_runs_improve_and_keep_the_constraints() {
    for (objective, region, id, max_evals) in [
        (Objective::MaxVoltage, Region::Box, "b", 3000),
        (Objective::MaxVoltage, Region::Volume, "f", 3000),
        (Objective::MinRmse, Region::Box, "b", 250),
    ] {
        let options = OptimizerOptions {
            max_evals,
            ..OptimizerOptions::for_objective(objective)
        };
        let mut opt =
            LayoutOptimizer::new(&preset(id).unwrap(), objective, region, options).unwrap();
        let mut steps = 0;
        while !opt.is_finished() {
            let r = *opt.step();
            steps += 1;
            assert_eq!(r.iteration, steps);
        }
        assert!(
            opt.best_value() < 0.9 * opt.start_value(),
            "{objective} {region}: {} → {}",
            opt.start_value(),
            opt.best_value()
        );
        check_result(&opt, objective, region, options.seed);
    }
}

#[test]
fn a_start_that_violates_the_region_is_refused_with_the_reasons() {
    let err = LayoutOptimizer::new(
        &preset("g").unwrap(),
        Objective::MaxVoltage,
        Region::Box,
        OptimizerOptions::default(),
    )
    .err()
    .expect("g does not fit the box")
    .to_string();
    assert!(
        err.contains("coil 1: z = 571.200 mm is outside the box region's bounds"),
        "{err}"
    );
}

/// The check for one objective and region: the optimised layout from `start` must be at
/// least as good as the paper's `paper` under the same objective code and constraints.
fn beats_paper(objective: Objective, region: Region, start: &str, paper: &str) {
    beats_paper_within(objective, region, start, paper, None);
}

/// [`beats_paper`] with at most `max_evals` evaluations (the default budget when `None`).
fn beats_paper_within(
    objective: Objective,
    region: Region,
    start: &str,
    paper: &str,
    max_evals: Option<usize>,
) {
    let mut options = OptimizerOptions::for_objective(objective);
    if let Some(n) = max_evals {
        options.max_evals = n;
    }
    let t = std::time::Instant::now();
    let mut opt =
        LayoutOptimizer::new(&preset(start).unwrap(), objective, region, options).unwrap();
    opt.run_with_progress(|_| true).unwrap();
    let paper_layout = preset(paper).unwrap();
    assert!(LayoutConstraints::for_region(region, &paper_layout).satisfied(&paper_layout));
    let paper_value = evaluate_objective(&paper_layout, objective, options.seed).unwrap();
    println!(
        "{objective} {region}: start {start} {:.6}, paper {paper} {:.6}, ours {:.6} ({} evaluations, {:.1} s)",
        objective.display_value(opt.start_value()),
        objective.display_value(paper_value),
        objective.display_value(opt.best_value()),
        opt.evaluations(),
        t.elapsed().as_secs_f64()
    );
    assert!(
        opt.best_value() <= paper_value,
        "{objective} {region}: ours {} vs paper {paper} {paper_value}",
        opt.best_value()
    );
    check_result(&opt, objective, region, options.seed);
}

// Fast versions of the paper's comparisons (issue 10, item 15): the same check on a reduced
// budget, run by `cargo test`. F1 from f against g (over 40 000 evaluations, restarts) and F2 from
// f against h need the full budget and stay ignored.

#[test]
fn f1_box_from_b_beats_paper_c_within_2000_evaluations() {
    beats_paper_within(Objective::MaxVoltage, Region::Box, "b", "c", Some(2000));
}

#[test]
fn f2_box_from_b_beats_paper_d_within_400_evaluations() {
    beats_paper_within(Objective::MinRmse, Region::Box, "b", "d", Some(400));
}

#[test]
#[ignore = "a full optimisation: .ci/run runs it in release (--release -- --ignored)"]
fn f1_box_from_b_beats_paper_c() {
    beats_paper(Objective::MaxVoltage, Region::Box, "b", "c");
}

#[test]
#[ignore = "a full optimisation: .ci/run runs it in release (--release -- --ignored)"]
fn f1_volume_from_f_beats_paper_g() {
    beats_paper(Objective::MaxVoltage, Region::Volume, "f", "g");
}

#[test]
#[ignore = "a full optimisation: .ci/run runs it in release (--release -- --ignored)"]
fn f2_box_from_b_beats_paper_d() {
    beats_paper(Objective::MinRmse, Region::Box, "b", "d");
}

/// Issue 12 item 5: with its default rules F2 converges from preset b in the box (the search
/// ends with the mesh below its tolerance, not on the 20 000-evaluation budget), at most 0.408 mm
/// at seed 1 (measured: 10 168 evaluations, 0.4051 mm).
#[test]
#[ignore = "a full optimisation: .ci/run runs it in release (--release -- --ignored)"]
fn f2_converges_from_b_within_its_budget_at_0_408_mm_or_better() {
    let objective = Objective::MinRmse;
    let options = OptimizerOptions::for_objective(objective);
    let mut opt =
        LayoutOptimizer::new(&preset("b").unwrap(), objective, Region::Box, options).unwrap();
    opt.run_with_progress(|_| true).unwrap();
    println!(
        "F2 from b: {:.4} mm after {} evaluations ({:?})",
        opt.best_value() * 1e3,
        opt.evaluations(),
        opt.stop_reason()
    );
    assert_eq!(opt.stop_reason(), Some(StopReason::MeshConverged));
    assert!(opt.evaluations() < options.max_evals);
    assert_eq!(opt.first_search_converged_at(), Some(opt.evaluations()));
    assert!(opt.best_value() <= 0.408e-3, "{} m", opt.best_value());
    check_result(&opt, objective, Region::Box, options.seed);
}

#[test]
#[ignore = "a full optimisation: .ci/run runs it in release (--release -- --ignored)"]
fn f2_volume_from_f_beats_paper_h() {
    beats_paper(Objective::MinRmse, Region::Volume, "f", "h");
}

fn emtsim(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_emtsim"))
        .args(args)
        .output()
        .expect("runs emtsim")
}

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn cli_evaluate_objective_reports_f2_in_mm_as_accuracy_does() {
    let v = json(&emtsim(&[
        "evaluate-objective",
        "--preset",
        "d",
        "--objective",
        "min-rmse",
        "--seed",
        "4",
        "--json",
    ]));
    assert_eq!(v["objective"], "min-rmse");
    let sweep = AccuracySweep::new(
        &preset("d").unwrap(),
        TestVolume::paper(),
        NoiseModel::Dbw(-100.0),
        4,
    )
    .unwrap();
    let rms_mm = sweep.run().unwrap().summary.position_mm.rms;
    assert!((v["value"].as_f64().unwrap() / rms_mm - 1.0).abs() < 1e-12);
    let text = emtsim(&[
        "evaluate-objective",
        "--preset",
        "g",
        "--objective",
        "max-voltage",
    ]);
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("region volume: all constraints satisfied"),
        "{text}"
    );
    assert!(
        text.contains("region box: 4 constraint(s) violated"),
        "{text}"
    );
}

#[test]
fn cli_optimize_writes_a_loadable_layout_and_its_history() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("opt.toml");
    let hist = dir.path().join("h.csv");
    let args = [
        "optimize",
        "--preset",
        "b",
        "--objective",
        "max-voltage",
        "--region",
        "box",
        "--max-evals",
        "600",
        "--json",
    ];
    let mut all: Vec<&str> = args.to_vec();
    all.extend([
        "--out",
        out.to_str().unwrap(),
        "--history",
        hist.to_str().unwrap(),
    ]);
    let v = json(&emtsim(&all));
    assert_eq!(
        (v["objective"].as_str(), v["region"].as_str()),
        (Some("max-voltage"), Some("box"))
    );
    assert_eq!(v["constraints_satisfied"], true);
    assert!(v["evaluations"].as_u64().unwrap() <= 600);
    let best = v["best_value"].as_f64().unwrap();
    assert!(best < v["start_value"].as_f64().unwrap());
    assert!(v["elapsed_s"].as_f64().unwrap() >= 0.0);
    // The layout file is what the rest of the tool loads, and it has the reported value.
    let e = json(&emtsim(&[
        "evaluate-objective",
        "--layout",
        out.to_str().unwrap(),
        "--objective",
        "max-voltage",
        "--json",
    ]));
    assert!((e["value"].as_f64().unwrap() / best - 1.0).abs() < 1e-9);
    let h = std::fs::read_to_string(&hist).unwrap();
    let mut lines = h.lines();
    assert_eq!(
        lines.next(),
        Some(
            "iteration,evaluations,best_value,mesh_size,improved,held_out_mean,held_out_min,held_out_max"
        )
    );
    // F1 is deterministic: its held-out figures (last row only) equal the best value.
    let held = v["held_out"]["mean"].as_f64().unwrap();
    assert_eq!(held, best);
    assert!(h.lines().nth(1).unwrap().ends_with(",,,"));
    let last = h.lines().last().unwrap();
    assert_eq!(
        last.split(',').nth(2).unwrap().parse::<f64>().unwrap(),
        best
    );
}

#[test]
fn cli_optimize_refuses_a_start_outside_the_region() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("opt.toml");
    let o = emtsim(&[
        "optimize",
        "--preset",
        "h",
        "--objective",
        "min-rmse",
        "--region",
        "box",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("violates the box region's constraints")
            && err.contains("coil 2: z = 520.000 mm"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!out.exists());
}

/// The search's options out of range: a one-line error naming the option and its range, exit 2,
/// nothing written.
#[test]
fn cli_optimize_refuses_search_options_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("opt.toml");
    for (flag, value, says) in [
        ("--mesh-expansion", "0.5", "1 to 16"),
        ("--min-rel-decrease", "0.7", "0 to 0.5"),
        ("--min-rel-decrease", "NaN", "0 to 0.5"),
        ("--poll-batch", "200000", "100000"),
    ] {
        let o = emtsim(&[
            "optimize",
            "--preset",
            "b",
            "--objective",
            "min-rmse",
            "--region",
            "box",
            flag,
            value,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(flag) && err.contains(says),
            "{flag} {value}: {err}"
        );
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(!out.exists());
    }
}

#[test]
fn expected_objectives_are_the_rms_of_the_crlb_map() {
    use emtsim::experiments::crlb::crlb_map;
    use emtsim::experiments::layout_objective::{ObjectiveWeights, evaluate_objective_with_noise};
    for (id, dbw) in [("b", -100.0), ("g", -90.0)] {
        let l = preset(id).unwrap();
        let noise = NoiseModel::Dbw(dbw);
        let map = crlb_map(&l, &TestVolume::paper().poses, noise).unwrap();
        let n = map.len() as f64;
        let pos = (map
            .iter()
            .map(|b| b.unwrap().position_std_m.powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        let axis = (map
            .iter()
            .map(|b| b.unwrap().axis_std_rad.powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        let e = |o| evaluate_objective_with_noise(&l, o, 9, noise).unwrap();
        assert!(
            (e(Objective::ExpectedRmse) / pos - 1.0).abs() < 1e-12,
            "{id}"
        );
        assert!(
            (e(Objective::ExpectedAxis) / axis - 1.0).abs() < 1e-12,
            "{id}"
        );
        let w = ObjectiveWeights {
            position: 2.0,
            axis: 0.25,
        };
        let combined = 2.0 * pos * 1e3 + 0.25 * axis.to_degrees();
        assert!(
            (e(Objective::Combined(w)) / combined - 1.0).abs() < 1e-12,
            "{id}"
        );
        // Deterministic: no seed enters.
        assert_eq!(
            evaluate_objective_with_noise(&l, Objective::ExpectedRmse, 1, noise).unwrap(),
            evaluate_objective_with_noise(&l, Objective::ExpectedRmse, 2, noise).unwrap()
        );
        // The bound scales with σ: 20 dB less noise, a tenth of the value.
        let quiet = evaluate_objective_with_noise(
            &l,
            Objective::ExpectedRmse,
            1,
            NoiseModel::Dbw(dbw - 20.0),
        )
        .unwrap();
        assert!((quiet * 10.0 / pos - 1.0).abs() < 1e-9, "{id}");
    }
    // Without noise there is no bound to optimise.
    let b = preset("b").unwrap();
    assert!(
        evaluate_objective_with_noise(&b, Objective::ExpectedRmse, 1, NoiseModel::None).is_err()
    );
}

#[test]
fn axis_rmse_and_min_combined_are_the_accuracy_sweeps_figures() {
    use emtsim::experiments::layout_objective::ObjectiveWeights;
    let l = preset("d").unwrap();
    let report = AccuracySweep::new(&l, TestVolume::paper(), NoiseModel::Dbw(-100.0), 5)
        .unwrap()
        .run()
        .unwrap();
    let axis_rms_deg = report.summary.axis_deg.rms;
    let pos_rms_mm = report.summary.position_mm.rms;
    let axis = evaluate_objective(&l, Objective::MinAxisRmse, 5).unwrap();
    assert!(
        (axis.to_degrees() / axis_rms_deg - 1.0).abs() < 1e-9,
        "{axis_rms_deg}"
    );
    let w = ObjectiveWeights {
        position: 1.0,
        axis: 3.0,
    };
    let c = evaluate_objective(&l, Objective::MinCombined(w), 5).unwrap();
    assert!((c / (pos_rms_mm + 3.0 * axis_rms_deg) - 1.0).abs() < 1e-9);
}

#[test]
fn weights_parse_and_reject_bad_input() {
    use emtsim::experiments::layout_objective::ObjectiveWeights;
    let w: ObjectiveWeights = "position=1,axis=0.5".parse().unwrap();
    assert_eq!((w.position, w.axis), (1.0, 0.5));
    let w: ObjectiveWeights = "axis=2".parse().unwrap();
    assert_eq!((w.position, w.axis), (0.0, 2.0));
    for bad in [
        "position=-1",
        "roll=1",
        "position",
        "position=x",
        "position=0,axis=0",
    ] {
        assert!(bad.parse::<ObjectiveWeights>().is_err(), "{bad}");
    }
    for o in Objective::ALL {
        assert_eq!(o.name().parse::<Objective>().unwrap(), o);
    }
}

/// The expectation E[F2²] = expected-rmse² of an efficient estimator, checked against F2 over 20
/// seeds (RMS over the seeds) on every preset: within 10 %. Measured: a 0.949 (its per-pose errors
/// up to 200 mm are outside the bound's linear regime, but the RMS over 726 poses still agrees).
#[test]
fn expected_rmse_predicts_the_seed_averaged_f2_on_every_preset() {
    for id in ["a", "b", "c", "d", "e", "f", "g", "h"] {
        let l = preset(id).unwrap();
        let expected = evaluate_objective(&l, Objective::ExpectedRmse, 0).unwrap();
        let f2: Vec<f64> = (1..=20)
            .map(|s| evaluate_objective(&l, Objective::MinRmse, s).unwrap())
            .collect();
        let rms = (f2.iter().map(|v| v * v).sum::<f64>() / 20.0).sqrt();
        let ratio = rms / expected;
        println!(
            "{id}: expected-rmse {:.4} mm, F2 over 20 seeds (RMS) {:.4} mm, ratio {ratio:.3}",
            expected * 1e3,
            rms * 1e3
        );
        assert!((ratio - 1.0).abs() < 0.1, "{id}: ratio {ratio}");
    }
}

#[test]
fn held_out_figures_are_the_objective_on_fresh_seeds() {
    use emtsim::experiments::layout_objective::held_out_seeds;
    assert_eq!(held_out_seeds(1), vec![2, 3, 4, 5, 6]);
    for objective in [
        Objective::MinRmse,
        Objective::ExpectedRmse,
        Objective::MaxVoltage,
    ] {
        let options = OptimizerOptions {
            max_evals: 120,
            seed: 4,
            ..OptimizerOptions::for_objective(objective)
        };
        let mut opt =
            LayoutOptimizer::new(&preset("b").unwrap(), objective, Region::Box, options).unwrap();
        opt.run_with_progress(|_| true).unwrap();
        let h = opt.held_out().unwrap();
        assert_eq!(h.seeds, vec![5, 6, 7, 8, 9]);
        let best = opt.best_layout();
        for (s, v) in h.seeds.iter().zip(&h.values) {
            if objective.is_deterministic() {
                assert_eq!(*v, opt.best_value(), "{objective}");
            } else {
                let again = evaluate_objective(&best, objective, *s).unwrap();
                assert!((v / again - 1.0).abs() < 1e-12, "{objective} seed {s}");
                assert_ne!(
                    *v,
                    opt.best_value(),
                    "{objective}: a fresh seed is other noise"
                );
            }
        }
        assert!(h.min() <= h.mean() && h.mean() <= h.max());
    }
}

#[test]
fn objectives_and_runs_are_byte_identical_at_one_and_two_threads() {
    let run = |threads: usize| {
        common::with_threads(threads, || {
            let b = preset("b").unwrap();
            let values: Vec<u64> = Objective::ALL
                .iter()
                .map(|&o| evaluate_objective(&b, o, 3).unwrap().to_bits())
                .collect();
            let options = OptimizerOptions {
                max_evals: 400,
                ..OptimizerOptions::for_objective(Objective::ExpectedRmse)
            };
            let mut opt =
                LayoutOptimizer::new(&b, Objective::ExpectedRmse, Region::Box, options).unwrap();
            opt.run_with_progress(|_| true).unwrap();
            (values, opt.best_value().to_bits(), opt.best_shifts())
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn restarts_stop_when_they_stop_paying() {
    use emtsim::experiments::layout_optimizer::RESTART_MIN_GAIN;
    let b = preset("b").unwrap();
    let base = OptimizerOptions {
        max_evals: 60_000,
        restarts: 40,
        ..OptimizerOptions::for_objective(Objective::MaxVoltage)
    };
    let run = |patience| {
        let mut o = LayoutOptimizer::new(
            &b,
            Objective::MaxVoltage,
            Region::Box,
            OptimizerOptions {
                restart_patience: patience,
                ..base
            },
        )
        .unwrap();
        o.run_with_progress(|_| true).unwrap();
        o
    };
    let patient = run(2);
    let unlimited = run(0);
    assert!(patient.restarts_stopped_early());
    assert!(patient.restarts_done() < unlimited.restarts_done());
    // The same seeded trajectory up to where the patient run stopped.
    let h = patient.history();
    assert_eq!(h, &unlimited.history()[..h.len()]);
    // Its last two restarts each gained less than the stated share, and the ones before did not
    // both fail to (or it would have stopped earlier).
    let starts: Vec<usize> = h
        .iter()
        .enumerate()
        .filter(|(_, r)| r.restart)
        .map(|(i, _)| i)
        .collect();
    let gain = |k: usize| {
        let before = h[starts[k] - 1].best_value;
        let after = starts
            .get(k + 1)
            .map_or(h.last().unwrap().best_value, |&i| h[i].best_value);
        1.0 - after / before
    };
    let n = starts.len();
    assert!(n >= 2);
    assert!(gain(n - 1) < RESTART_MIN_GAIN && gain(n - 2) < RESTART_MIN_GAIN);
    if n >= 3 {
        assert!(gain(n - 3) >= RESTART_MIN_GAIN);
    }
}

/// Issue 14's check on a reduced budget (800 evaluations each, from preset b in the box, seed 1,
/// the same search for both: complete poll, sufficient decrease 1e-6, so that only the objective
/// differs): the expected-rmse optimum scores on the 5 held-out seeds at most what the min-rmse
/// optimum scores there, and its own value predicts its held-out F2 within 10 %. (At the full
/// budgets and defaults, `emtsim optimize`: 0.411 mm against 0.469 mm; see README.)
#[test]
fn expected_rmse_optimum_generalises_at_least_as_well_as_the_f2_optimum() {
    use emtsim::experiments::layout_objective::{held_out, held_out_seeds};
    use emtsim::experiments::layout_optimizer::EXPECTED_MIN_REL_DECREASE;
    let b = preset("b").unwrap();
    let run = |objective| {
        let options = OptimizerOptions {
            max_evals: 800,
            poll_batch: 0,
            min_rel_decrease: EXPECTED_MIN_REL_DECREASE,
            ..OptimizerOptions::for_objective(objective)
        };
        let mut o = LayoutOptimizer::new(&b, objective, Region::Box, options).unwrap();
        o.run_with_progress(|_| true).unwrap();
        o
    };
    let expected = run(Objective::ExpectedRmse);
    let f2 = run(Objective::MinRmse);
    let seeds = held_out_seeds(1);
    let noise = NoiseModel::Dbw(-100.0);
    let e_held = held_out(&expected.best_layout(), Objective::MinRmse, noise, &seeds).unwrap();
    let f_held = f2.held_out().unwrap();
    println!(
        "expected-rmse optimum: {:.4} mm, held-out F2 {:.4} mm; min-rmse optimum: {:.4} mm, held-out {:.4} mm",
        expected.best_value() * 1e3,
        e_held.mean() * 1e3,
        f2.best_value() * 1e3,
        f_held.mean() * 1e3
    );
    assert!(e_held.mean() <= f_held.mean());
    assert!((e_held.mean() / expected.best_value() - 1.0).abs() < 0.1);
    // The F2 optimum fitted its seed: its own value is optimistic against its held-out mean.
    assert!(f2.best_value() < f_held.mean());
}

/// Issue 14 item 4: `expected-rmse` converges — its first search ends with the mesh below
/// `--min-mesh` (1e-3 mm and degrees), not on the budget — within the default budget (100 000
/// evaluations) from every preset a–h, in the box (a–e) or the volume region (f–h, which do not
/// fit the box), without restarts. Measured on a debug build from b: 53 057 evaluations.
#[test]
#[ignore = "eight full searches: .ci/run runs it in release (--release -- --ignored)"]
fn expected_rmse_converges_from_every_preset() {
    use emtsim::experiments::pattern_search::StopReason;
    for id in emtsim::sim::presets::preset_ids() {
        let start = preset(id).unwrap();
        let region = if LayoutConstraints::for_region(Region::Box, &start).satisfied(&start) {
            Region::Box
        } else {
            Region::Volume
        };
        let options = OptimizerOptions {
            restarts: 0,
            ..OptimizerOptions::for_objective(Objective::ExpectedRmse)
        };
        let mut o = LayoutOptimizer::new(&start, Objective::ExpectedRmse, region, options).unwrap();
        o.run_with_progress(|_| true).unwrap();
        println!(
            "{id} {region}: {:.4} -> {:.4} mm, {} evaluations, mesh {:.2e}, {:?}",
            o.start_value() * 1e3,
            o.best_value() * 1e3,
            o.evaluations(),
            o.mesh_size(),
            o.stop_reason()
        );
        assert_eq!(o.stop_reason(), Some(StopReason::MeshConverged), "{id}");
        assert!(
            o.mesh_size() < options.min_mesh,
            "{id}: mesh {}",
            o.mesh_size()
        );
        assert!(o.evaluations() <= options.max_evals, "{id}");
        assert_eq!(o.first_search_converged_at(), Some(o.evaluations()), "{id}");
        assert!(o.best_value() <= o.start_value(), "{id}");
    }
}
