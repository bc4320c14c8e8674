//! Noise-free round trips: simulate voltages, solve, recover the pose.

mod common;

use emtsim::sim::direction::{normalize_angles, wrap_angle};
use emtsim::sim::global_search::GlobalSearch;
use emtsim::sim::pose_solver::{SolverOptions, solve_with_retries};
use emtsim::sim::presets::{preset, preset_ids};
use emtsim::sim::{AccuracySweep, ForwardModel, NoiseModel, Pose, TestVolume};
use glam::DVec3;
use rand::{Rng, SeedableRng};

/// Position error (mm) and the larger of the wrapped φ/θ differences and the axis angle (deg),
/// after normalising both poses. At the poles φ is undefined and only θ and the axis count.
fn errors_mm_deg(truth: &Pose, est: &Pose) -> (f64, f64) {
    let (pt, tt) = normalize_angles(truth.phi, truth.theta);
    let (pe, te) = normalize_angles(est.phi, est.theta);
    let axis = emtsim::sim::direction::angle_between(truth.axis(), est.axis()).to_degrees();
    let dtheta = wrap_angle(te - tt).abs().to_degrees();
    let dphi = if tt.sin().abs() > 1e-6 {
        wrap_angle(pe - pt).abs().to_degrees()
    } else {
        0.0
    };
    (
        truth.position.distance(est.position) * 1e3,
        axis.max(dtheta).max(dphi),
    )
}

#[test]
fn every_preset_recovers_its_726_poses_noise_free() {
    for id in preset_ids() {
        let sweep = AccuracySweep::new(
            &preset(id).unwrap(),
            TestVolume::paper(),
            NoiseModel::None,
            0,
        )
        .unwrap();
        let result = sweep.run().unwrap();
        let mut worst = (0.0f64, 0.0f64);
        for (j, p) in result.poses.iter().enumerate() {
            let truth = &sweep.pose(j);
            let (e_mm, e_deg) = errors_mm_deg(truth, &p.solve.pose);
            worst = (worst.0.max(e_mm), worst.1.max(e_deg));
            assert!(
                p.solve.converged,
                "preset {id}: not converged at {:?}",
                truth.to_mm_deg()
            );
        }
        assert!(
            worst.0 < 1e-6 && worst.1 < 1e-6,
            "preset {id}: worst {worst:?} (mm, deg)"
        );
    }
}

#[test]
fn random_layouts_round_trip_from_a_perturbed_start() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for seed in 0..30 {
        let layout = common::random_layout(100 + seed, 8);
        let model = ForwardModel::new(&layout).unwrap();
        let truth = common::random_pose(&mut rng);
        let u = model.voltages_vec(&truth).unwrap();
        // Start 5 mm and 3° away: the solver must not rely on starting at the truth.
        let start = Pose::new(
            truth.position + DVec3::new(0.005, -0.003, 0.004),
            truth.phi + 0.05,
            truth.theta - 0.05,
        );
        let r =
            solve_with_retries(&model, &u, &start, SolverOptions::for_noise_sigma(0.0)).unwrap();
        let (e_mm, e_deg) = errors_mm_deg(&truth, &r.pose);
        assert!(
            r.converged && e_mm < 1e-6 && e_deg < 1e-6,
            "seed {seed}: {e_mm} mm, {e_deg} deg, {r:?}"
        );
    }
}

#[test]
fn global_search_finds_poses_without_an_initial_guess() {
    let layout = preset("b").unwrap();
    let model = ForwardModel::new(&layout).unwrap();
    let volume = TestVolume::paper();
    let search = GlobalSearch::default();
    // Every 37th test pose: all six layers, many orientations.
    for j in (0..volume.len()).step_by(37) {
        let truth = volume.poses[j];
        let u = model.voltages_vec(&truth).unwrap();
        let r = search
            .solve(&model, &u, SolverOptions::for_noise_sigma(0.0))
            .unwrap();
        let (e_mm, e_deg) = errors_mm_deg(&truth, &r.pose);
        assert!(
            r.converged && e_mm < 1e-6 && e_deg < 1e-6,
            "pose {j}: {e_mm} mm {e_deg} deg"
        );
    }
}

/// Poses the first global search got wrong with the CLI's default options (residual threshold
/// 100 µV): it stopped at the first candidate under the threshold, a wrong minimum (a, e), or
/// never held a start in the small basin of a pose beside a coil (g, 37 mm from coil 2).
#[test]
fn global_search_does_not_stop_at_a_wrong_minimum_under_the_residual_threshold() {
    let cases = [
        ("a", [117.26045, 89.53392, 467.45470, 66.43959, 8.00687]),
        ("a", [93.47748, 69.43603, 526.55568, 113.48157, 168.69666]),
        ("e", [223.91035, 81.71877, 127.01891, 46.10476, 36.26803]),
        ("e", [-88.38768, -18.95212, 445.26943, -168.48233, 30.72228]),
        ("g", [125.23374, 114.39857, 56.57630, 119.10258, 137.32343]),
        (
            "g",
            [-238.03179, 196.22466, 459.56639, -26.16889, 164.14517],
        ),
        ("g", [146.75519, -18.20692, 85.20993, -53.70339, 96.44013]),
    ];
    for (id, t) in cases {
        let model = ForwardModel::new(&preset(id).unwrap()).unwrap();
        let truth = Pose::from_mm_deg(t[0], t[1], t[2], t[3], t[4]);
        assert_search_finds(&model, &truth, &format!("preset {id} at {t:?}"));
    }
}

/// The default global search with the CLI's default options finds `truth` from its noise-free
/// voltages, converged, within 1e-6 mm and 1e-6°.
fn assert_search_finds(model: &ForwardModel, truth: &Pose, what: &str) {
    let u = model.voltages_vec(truth).unwrap();
    let r = GlobalSearch::default()
        .solve(model, &u, SolverOptions::default())
        .unwrap();
    let (e_mm, e_deg) = errors_mm_deg(truth, &r.pose);
    assert!(
        r.converged && e_mm < 1e-6 && e_deg < 1e-6,
        "{what}: {e_mm} mm {e_deg} deg, {r:?}"
    );
}

/// The near field: poses of preset g 22–60 mm from a coil centre (inside the test volume), where
/// a 30 mm grid alone is too coarse.
#[test]
fn global_search_finds_poses_beside_a_coil() {
    let layout = preset("g").unwrap();
    let model = ForwardModel::new(&layout).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut found = 0;
    while found < 24 {
        let coil = layout.coils[rng.random_range(0..layout.coils.len())].position;
        let dir = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let Some(dir) = dir.try_normalize() else {
            continue;
        };
        let p = coil + dir * rng.random_range(0.022..0.06);
        let in_volume = p.x.abs() <= 0.25 && p.y.abs() <= 0.25 && (0.05..=0.55).contains(&p.z);
        let clear = layout.coils.iter().all(|c| c.position.distance(p) >= 0.022);
        if !in_volume || !clear {
            continue;
        }
        let truth = Pose::new(
            p,
            rng.random_range(-3.1..3.1),
            rng.random_range(0.0..std::f64::consts::PI),
        );
        let u = model.voltages_vec(&truth).unwrap();
        let r = GlobalSearch::default()
            .solve(&model, &u, SolverOptions::for_noise_sigma(0.0))
            .unwrap();
        let (e_mm, e_deg) = errors_mm_deg(&truth, &r.pose);
        assert!(
            r.converged && e_mm < 1e-6 && e_deg < 1e-6,
            "{:?}: {e_mm} mm {e_deg} deg",
            truth.to_mm_deg()
        );
        found += 1;
    }
}

#[test]
fn solver_reports_failure_for_voltages_no_pose_explains() {
    let model = ForwardModel::new(&preset("b").unwrap()).unwrap();
    let u = vec![1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0];
    let start = Pose::from_mm_deg(0.0, 0.0, 300.0, 0.0, 0.0);
    let r = solve_with_retries(&model, &u, &start, SolverOptions::for_noise_sigma(1e-5)).unwrap();
    assert!(!r.converged);
    assert!(r.residual_v > 1.0);
}

/// Two of preset g's 726 paper poses, 21–35 mm from coils 4 and 8 (z = 50 mm over coils at
/// z = 28.8 mm), that the single-density search missed: one ended unconverged at the coil, the
/// other converged (residual 3 µV, under the 100 µV threshold) 1.2 mm from the truth. The second,
/// finer pass over the coils' lattices finds both.
#[test]
fn global_search_finds_preset_g_paper_poses_next_to_a_coil() {
    let model = ForwardModel::new(&preset("g").unwrap()).unwrap();
    let volume = TestVolume::paper();
    for j in [36, 80] {
        assert_search_finds(&model, &volume.poses[j], &format!("paper pose {j}"));
    }
}

/// Preset e's paper pose 279 (−50, −100, 250 mm), noise-free: after the search began to screen its
/// candidates by a short solve, none of the 10 it kept converged (the best ended 100 mm away,
/// residual 0.73 mV). Only a start the screening had passed over reaches the truth, and the search
/// now refines those when nothing it kept converged.
#[test]
fn the_search_refines_the_screened_out_candidates_when_none_kept_converges() {
    let model = ForwardModel::new(&preset("e").unwrap()).unwrap();
    assert_search_finds(&model, &TestVolume::paper().poses[279], "paper pose 279");
}

/// Preset g's paper pose 685 lies 21 mm from coil 7, whose channel reads 177 V beside channels of
/// 0.01–0.08 V. From the point where the search's polish used to stop (3.8 nm and 5.6e-8 rad
/// from the truth, residual 1.3e-10 V), the geodesic acceleration was rounding noise of the big
/// channel, every accelerated step was rejected and the damping grew until the solve stopped.
/// With the plain step as fallback it reaches the truth to well under a nanometre.
#[test]
fn the_solver_does_not_stall_beside_a_dominant_near_field_channel() {
    let model = ForwardModel::new(&preset("g").unwrap()).unwrap();
    let truth = TestVolume::paper().poses[685];
    let u = model.voltages_vec(&truth).unwrap();
    let stalled = Pose::new(
        DVec3::new(
            -0.10000000371422489,
            0.09999999982183057,
            0.5500000007424901,
        ),
        2.7867570383528815,
        2.7867571368090753,
    );
    let r =
        emtsim::sim::pose_solver::PoseSolver::new(&model, &u, &stalled, SolverOptions::default())
            .unwrap()
            .run();
    let (e_mm, e_deg) = errors_mm_deg(&truth, &r.pose);
    assert!(
        r.converged && e_mm < 1e-7 && e_deg < 1e-7,
        "{e_mm} mm {e_deg} deg, {r:?}"
    );
}
