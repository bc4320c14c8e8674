//! 6-DOF sensors: the analytic Jacobian against finite differences, noise-free round trips from a
//! near start and without one, the Cramér–Rao bound of the roll against its closed-form
//! approximation, and bad sensors.

use emtsim::sim::ForwardModel;
use emtsim::sim::global_search::GlobalSearch;
use emtsim::sim::layout_file::load_layout;
use emtsim::sim::pose6::{Pose6, Pose6Errors, quat_exp};
use emtsim::sim::pose6_solver::{
    Pose6Solver, crlb6_at, initial_pose_from_coils, jacobian6, voltages6,
};
use emtsim::sim::pose_solver::SolverOptions;
use emtsim::sim::sensor_coils::SensorCoilPlacement;
use emtsim::sim::{Layout, presets::preset};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

fn layout_6dof() -> Layout {
    load_layout(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml"))).unwrap()
}

fn random_pose(rng: &mut impl Rng) -> Pose6 {
    Pose6::from_zyz(
        DVec3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(0.08..0.45),
        ),
        rng.random_range(-3.1..3.1),
        rng.random_range(0.05..3.09),
        rng.random_range(-3.1..3.1),
    )
}

#[test]
fn jacobian6_matches_central_finite_differences() {
    let layout = layout_6dof();
    let model = ForwardModel::new(&layout).unwrap();
    let coils = &layout.sensor_coils;
    let m = model.n_coils() * coils.len();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..20 {
        let pose = random_pose(&mut rng);
        let mut u = vec![0.0; m];
        let mut rows = vec![[0.0; 6]; m];
        jacobian6(&model, coils, &pose, &mut u, &mut rows).unwrap();
        let mut plain = vec![0.0; m];
        voltages6(&model, coils, &pose, &mut plain).unwrap();
        for k in 0..m {
            assert!((u[k] - plain[k]).abs() <= 1e-15 * (1.0 + plain[k].abs()));
        }
        let (hp, hr) = (1e-6, 1e-6);
        for j in 0..6 {
            let perturb = |s: f64| {
                let mut d = [0.0; 6];
                d[j] = s;
                Pose6::new(
                    pose.position + DVec3::new(d[0], d[1], d[2]),
                    quat_exp(DVec3::new(d[3], d[4], d[5])) * pose.rotation,
                )
            };
            let h = if j < 3 { hp } else { hr };
            let (mut up, mut um) = (vec![0.0; m], vec![0.0; m]);
            voltages6(&model, coils, &perturb(h), &mut up).unwrap();
            voltages6(&model, coils, &perturb(-h), &mut um).unwrap();
            let scale = rows.iter().map(|r| r[j].abs()).fold(0.0, f64::max);
            for k in 0..m {
                let fd = (up[k] - um[k]) / (2.0 * h);
                assert!(
                    (fd - rows[k][j]).abs() <= 1e-6 * scale,
                    "column {j} row {k}: analytic {} fd {fd}",
                    rows[k][j]
                );
            }
        }
    }
}

fn errors_deg_mm(truth: &Pose6, est: &Pose6, layout: &Layout) -> (f64, f64) {
    let axis = SensorCoilPlacement::mean_axis(&layout.sensor_coils).unwrap();
    let e = Pose6Errors::between(truth, est, axis);
    (e.position_m * 1e3, e.rotation_rad.to_degrees())
}

#[test]
fn round_trip_noise_free_from_a_near_start_is_exact() {
    let layout = layout_6dof();
    let model = ForwardModel::new(&layout).unwrap();
    let coils = &layout.sensor_coils;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let opts = SolverOptions::for_noise_sigma(0.0);
    for _ in 0..100 {
        let truth = random_pose(&mut rng);
        let mut u = vec![0.0; model.n_coils() * coils.len()];
        voltages6(&model, coils, &truth, &mut u).unwrap();
        // 5 mm and 3° away.
        let start = Pose6::new(
            truth.position + DVec3::new(0.003, -0.004, 0.0),
            quat_exp(DVec3::new(0.03, 0.02, -0.03)) * truth.rotation,
        );
        let r = Pose6Solver::new(&model, coils, &u, &start, opts).unwrap().run();
        assert!(r.converged, "{truth:?}");
        let (p, a) = errors_deg_mm(&truth, &r.pose, &layout);
        assert!(p <= 1e-6 && a <= 1e-6, "{truth:?}: {p} mm, {a}°");
        assert!(r.pose.rotation.w >= 0.0);
    }
}

#[test]
fn round_trip_noise_free_without_a_start_is_exact() {
    let layout = layout_6dof();
    let model = ForwardModel::new(&layout).unwrap();
    let coils = &layout.sensor_coils;
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let opts = SolverOptions::for_noise_sigma(0.0);
    let search = GlobalSearch::default();
    for _ in 0..10 {
        let truth = random_pose(&mut rng);
        let mut u = vec![0.0; model.n_coils() * coils.len()];
        voltages6(&model, coils, &truth, &mut u).unwrap();
        let start = initial_pose_from_coils(&model, coils, &u, &search, opts).unwrap();
        let r = Pose6Solver::new(&model, coils, &u, &start, opts).unwrap().run();
        let (p, a) = errors_deg_mm(&truth, &r.pose, &layout);
        assert!(p <= 1e-6 && a <= 1e-6, "{truth:?}: {p} mm, {a}°");
    }
}

#[test]
fn crlb_of_the_roll_follows_the_coil_angle() {
    // SPEC: σ_roll ≈ σ_axis/(√2 sin(α/2)) for two coils at angle α. The ratio σ_roll·sin(α/2)
    // must stay nearly constant from 5° to 20° (the small-angle regime of that formula).
    let base = preset("b").unwrap();
    let truth = Pose6::from_zyz(DVec3::new(0.02, -0.03, 0.25), 0.3, 0.8, 0.5);
    let mut ratios = Vec::new();
    for alpha_deg in [5.0f64, 10.0, 20.0] {
        let mut layout = base.clone();
        let h = alpha_deg / 2.0;
        layout.sensor_coils = vec![
            SensorCoilPlacement::from_mm_deg(0.0, h, [0.0; 3]),
            SensorCoilPlacement::from_mm_deg(180.0, h, [0.0; 3]),
        ];
        let model = ForwardModel::new(&layout).unwrap();
        let c = crlb6_at(&model, &layout.sensor_coils, &truth, 1e-5).unwrap().unwrap();
        ratios.push(c.roll_rad * (alpha_deg / 2.0).to_radians().sin());
    }
    for r in &ratios {
        assert!((r / ratios[0] - 1.0).abs() < 0.15, "{ratios:?}");
    }
}

#[test]
fn coincident_coil_axes_are_a_clear_error_in_a_layout_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml"))
        .unwrap()
        .replace("axis_phi_deg = 180.0", "axis_phi_deg = 0.0");
    std::fs::write(&path, text).unwrap();
    let e = load_layout(&path).unwrap_err().to_string();
    assert!(e.contains("bad.toml:") && e.contains("sensor coil 2") && e.contains("roll"), "{e}");
}
