//! `solve --init` falls back to the search without a guess when every start from the guess fails
//! (issue 12 goal 4), and the prepared search finds every pose the unprepared one does.

mod common;

use emtsim::sim::global_search::{GlobalSearch, solve_from_guess};
use emtsim::sim::pose_solver::solve_with_retries;
use emtsim::sim::{ForwardModel, Pose, SolverOptions};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A guess `dist_mm` away in a random direction with the axis tilted by `tilt_deg`.
fn guess_off(truth: &Pose, dist_mm: f64, tilt_deg: f64, rng: &mut impl Rng) -> Pose {
    let dir = DVec3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    )
    .normalize();
    let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let tilt = tilt_deg.to_radians();
    Pose::new(
        truth.position + dir * dist_mm * 1e-3,
        truth.phi + tilt * a.cos() / truth.theta.sin().max(0.2),
        truth.theta + tilt * a.sin(),
    )
}

#[test]
fn guesses_10_mm_and_5_degrees_off_find_every_random_pose_noise_free() {
    let options = SolverOptions::for_noise_sigma(0.0);
    let search = GlobalSearch::default();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for seed in 0..4 {
        let model = ForwardModel::new(&common::random_layout(100 + seed, 8)).unwrap();
        let prepared = std::sync::OnceLock::new();
        for _ in 0..150 {
            let truth = common::random_pose(&mut rng);
            let u = model.voltages_vec(&truth).unwrap();
            let guess = guess_off(&truth, 10.0, 5.0, &mut rng);
            let r = solve_from_guess(&model, &u, &guess, options, || {
                prepared.get_or_init(|| search.prepare(&model))
            })
            .unwrap();
            assert!(
                r.converged,
                "layout {seed}: {truth:?} from {guess:?}: {r:?}"
            );
            assert!(
                r.pose.position.distance(truth.position) < 1e-9,
                "layout {seed}: {} m from {truth:?}",
                r.pose.position.distance(truth.position)
            );
        }
    }
}

#[test]
fn solve_from_a_guess_falls_back_to_the_search_when_every_start_fails() {
    // A guess mirrored below the coil plane with the axis reversed: every start of the retries
    // converges to the mirror image (z < 0) or not at all, so all of them fail.
    let options = SolverOptions::for_noise_sigma(0.0);
    let search = GlobalSearch::default();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut fell_back = 0;
    for seed in 0..3 {
        let model = ForwardModel::new(&common::random_layout(200 + seed, 8)).unwrap();
        let prepared = search.prepare(&model);
        for _ in 0..20 {
            let truth = common::random_pose(&mut rng);
            let u = model.voltages_vec(&truth).unwrap();
            let p = truth.position;
            let guess = Pose::new(DVec3::new(-p.x, -p.y, -p.z), truth.phi, truth.theta);
            let plain = solve_with_retries(&model, &u, &guess, options).unwrap();
            let r = solve_from_guess(&model, &u, &guess, options, || &prepared).unwrap();
            if !plain.converged {
                fell_back += 1;
            }
            assert!(r.converged, "layout {seed}: {truth:?}: {r:?}");
            assert!(r.pose.position.distance(truth.position) < 1e-9);
        }
    }
    assert!(
        fell_back > 0,
        "no guess failed, so the fallback was not tested"
    );
}
