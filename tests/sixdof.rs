//! 6-DOF sensors: the analytic Jacobian against finite differences, noise-free round trips from a
//! near start and without one, the Cramér–Rao bound of the roll against its closed-form
//! approximation, and bad sensors.

mod common;

use emtsim::experiments::roll_experiment::roll_experiment;
use emtsim::experiments::sixdof_accuracy::poses6_of;
use emtsim::sim::ForwardModel;
use emtsim::sim::global_search::GlobalSearch;
use emtsim::sim::layout_file::load_layout;
use emtsim::sim::pose_solver::SolverOptions;
use emtsim::sim::pose6::{Pose6, Pose6Errors, quat_exp};
use emtsim::sim::pose6_solver::{Pose6Solver, initial_pose_from_coils, jacobian6, voltages6};
use emtsim::sim::sensor_coils::SensorCoilPlacement;
use emtsim::sim::{Layout, NoiseModel, TestVolume, presets::preset};
use glam::DVec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

fn layout_6dof() -> Layout {
    load_layout(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/b-6dof.toml"
    )))
    .unwrap()
}

#[test]
fn jacobian6_matches_central_finite_differences() {
    let layout = layout_6dof();
    let model = ForwardModel::new(&layout).unwrap();
    let coils = &layout.sensor_coils;
    let m = model.n_coils() * coils.len();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..20 {
        let pose = common::random_pose6(&mut rng);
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
        let truth = common::random_pose6(&mut rng);
        let mut u = vec![0.0; model.n_coils() * coils.len()];
        voltages6(&model, coils, &truth, &mut u).unwrap();
        // 5 mm and 3° away.
        let start = Pose6::new(
            truth.position + DVec3::new(0.003, -0.004, 0.0),
            quat_exp(DVec3::new(0.03, 0.02, -0.03)) * truth.rotation,
        );
        let r = Pose6Solver::new(&model, coils, &u, &start, opts)
            .unwrap()
            .run();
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
    let search = GlobalSearch::default().prepare(&model);
    for _ in 0..10 {
        let truth = common::random_pose6(&mut rng);
        let mut u = vec![0.0; model.n_coils() * coils.len()];
        voltages6(&model, coils, &truth, &mut u).unwrap();
        let start = initial_pose_from_coils(&model, coils, &u, &search, opts).unwrap();
        let r = Pose6Solver::new(&model, coils, &u, &start, opts)
            .unwrap()
            .run();
        let (p, a) = errors_deg_mm(&truth, &r.pose, &layout);
        assert!(p <= 1e-6 && a <= 1e-6, "{truth:?}: {p} mm, {a}°");
    }
}

#[test]
fn monte_carlo_roll_error_is_within_10_percent_of_the_crlb() {
    // 24 of the paper's poses (every 30th, with the roll of `accuracy`), 100 noisy draws each at
    // −100 dBW: the RMS roll error over 2400 solves has a relative standard error of about
    // 1/√(2·2400) ≈ 1.5 % for equal variances (more with the spread of the poses' variances).
    let base = preset("b").unwrap();
    let poses: Vec<Pose6> = poses6_of(&TestVolume::paper())
        .into_iter()
        .step_by(30)
        .collect();
    let angles = [5.0, 10.0, 20.0, 45.0, 90.0];
    let rows = roll_experiment(&base, &angles, &poses, 100, NoiseModel::Dbw(-100.0), 3).unwrap();
    for r in &rows {
        let ratio = r.roll_rms_deg / r.roll_crlb_deg;
        eprintln!("{r:?} ratio {ratio}");
        assert!(
            (ratio - 1.0).abs() <= 0.10,
            "{r:?}: Monte-Carlo/CRLB = {ratio}"
        );
        assert_eq!(r.failed, 0);
    }
    // The roll noise falls as the coils open up (docs/MODEL.md: ∝ 1/sin(α/2)).
    for w in rows.windows(2) {
        assert!(w[1].roll_crlb_deg < w[0].roll_crlb_deg);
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
    assert!(
        e.contains("bad.toml:") && e.contains("sensor coil 2") && e.contains("roll"),
        "{e}"
    );
}

#[test]
fn forward_then_solve_without_init_through_the_cli_round_trips_6dof_poses() {
    let dir = tempfile::tempdir().unwrap();
    let layout = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");
    let poses = dir.path().join("poses.csv");
    let u = dir.path().join("u.csv");
    let est = dir.path().join("est.csv");
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let truth: Vec<Pose6> = (0..4).map(|_| common::random_pose6(&mut rng)).collect();
    emtsim::sim::pose6_csv::write_poses6(&poses, &truth).unwrap();
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_emtsim"))
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let p = |x: &std::path::PathBuf| x.to_str().unwrap().to_string();
    run(&[
        "forward",
        "--layout",
        layout,
        "--poses",
        &p(&poses),
        "--out",
        &p(&u),
    ]);
    let header = std::fs::read_to_string(&u).unwrap();
    assert!(header.starts_with("u1_1_v,u1_2_v,"), "{}", &header[..40]);
    assert!(header.lines().next().unwrap().ends_with(",u2_8_v"));
    run(&[
        "solve",
        "--layout",
        layout,
        "--voltages",
        &p(&u),
        "--out",
        &p(&est),
    ]);
    let text = std::fs::read_to_string(&est).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("x_mm,y_mm,z_mm,qw,qx,qy,qz,residual_v,iterations,converged,reason")
    );
    let layout = layout_6dof();
    for (line, t) in lines.zip(&truth) {
        let v: Vec<f64> = line
            .split(',')
            .take(7)
            .map(|s| s.parse().unwrap())
            .collect();
        let e = Pose6::from_mm_quat(v.try_into().unwrap()).unwrap();
        let (pe, ae) = errors_deg_mm(t, &e, &layout);
        assert!(pe <= 1e-6 && ae <= 1e-6, "{pe} mm {ae}°");
    }
}

#[test]
fn a_6dof_guess_in_a_wrong_basin_falls_back_on_the_coils_search() {
    use emtsim::sim::pose6_solver::{solve6, solve6_from_guess};
    let layout = layout_6dof();
    let model = ForwardModel::new(&layout).unwrap();
    let coils = &layout.sensor_coils;
    let opts = SolverOptions::for_noise_sigma(0.0);
    let prepared = GlobalSearch::default().prepare(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut unconverged, mut searched) = (0, 0);
    for _ in 0..40 {
        let truth = common::random_pose6(&mut rng);
        let mut u = vec![0.0; model.n_coils() * coils.len()];
        voltages6(&model, coils, &truth, &mut u).unwrap();
        // The guess turned half a turn about the sensor's x axis (its coils reversed) and 180 mm
        // off: a wrong basin for the solve from it.
        let guess = Pose6::new(
            truth.position + DVec3::new(0.15, -0.1, 0.0),
            truth.rotation * glam::DQuat::from_rotation_x(std::f64::consts::PI),
        );
        let plain = solve6(&model, coils, &u, &guess, opts).unwrap();
        let mut used = false;
        let r = solve6_from_guess(&model, coils, &u, &guess, opts, || {
            used = true;
            &prepared
        })
        .unwrap();
        // The fallback runs exactly when the solve from the guess did not converge.
        assert_eq!(used, !plain.converged);
        unconverged += usize::from(!plain.converged);
        if plain.converged {
            assert_eq!(r, plain);
        } else {
            searched += 1;
            assert!(r.converged, "{truth:?}");
            let (p, a) = errors_deg_mm(&truth, &r.pose, &layout);
            assert!(p <= 1e-6 && a <= 1e-6, "{truth:?}: {p} mm, {a}°");
        }
    }
    assert!(
        unconverged >= 3,
        "only {unconverged} guesses failed: the test shows nothing"
    );
    assert_eq!(searched, unconverged);
}

#[test]
fn report_says_which_sections_solve_the_6dof_sensor() {
    let b6 = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");
    let dir = common::tempdir();
    for (source, layout, noted) in [("--layout", b6, true), ("--preset", "b", false)] {
        let folder = dir.path().join(if noted { "r6" } else { "r5" });
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_emtsim"))
            .args(["report", "--out"])
            .arg(&folder)
            .args([source, layout])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "report: {err}");
        let note = "emtsim: note: report solves the layout's 2-coil 6-DOF sensor in its section \
                    \"The 6-DOF sensor\" and calibrates from its coils; its other sections treat \
                    the sensor as one coil (5-DOF) with the layout's sensor parameters";
        assert_eq!(err.contains(note), noted, "report {layout}: {err}");
        // The 6-DOF section's files, whose figures are those of `accuracy` on the layout.
        assert_eq!(
            folder.join("sixdof_accuracy.csv").exists(),
            noted,
            "report {layout}"
        );
        if noted {
            let summary = std::fs::read_to_string(folder.join("sixdof_summary.csv")).unwrap();
            let json: serde_json::Value = serde_json::from_slice(
                &std::process::Command::new(env!("CARGO_BIN_EXE_emtsim"))
                    .args(["accuracy", "--json", "--layout", b6])
                    .output()
                    .unwrap()
                    .stdout,
            )
            .unwrap();
            let position = summary.lines().nth(1).unwrap();
            let mean: f64 = position.split(',').nth(2).unwrap().parse().unwrap();
            // The same f64 in both files (the JSON read back bit for bit).
            let json_mean = json["position_mm"]["mean"].as_f64().unwrap();
            assert_eq!(mean, json_mean, "{summary}");
            // The calibration section is the 6-DOF sensor's experiment (it calibrated one
            // coil): its noise-free ×1 run is `run_calibration_experiment` on the layout.
            use emtsim::experiments::calibration_experiment::{
                CalibrationExperimentConfig, run_calibration_experiment,
            };
            let cal: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(folder.join("calibration_summary.json")).unwrap(),
            )
            .unwrap();
            let run = &cal["runs"][0];
            assert_eq!(run["scale"], 1.0);
            assert!(run["noise_dbw"].is_null());
            let direct = run_calibration_experiment(
                &load_layout(Path::new(b6)).unwrap(),
                &CalibrationExperimentConfig {
                    scale: 1.0,
                    noise: NoiseModel::None,
                    samples: 726,
                    seed: 1,
                },
            )
            .unwrap();
            assert_eq!(
                run["tracking_position_rms_mm"]["unshifted"].as_f64(),
                Some(direct.tracking_position_rms_mm.unshifted)
            );
            assert_eq!(
                run["tracking_rotation_rms_deg"]["after"].as_f64(),
                direct.tracking_rotation_rms_deg.map(|t| t.after)
            );
        }
        // The note is on stderr only: stdout keeps its one line.
        assert!(String::from_utf8_lossy(&out.stdout).starts_with("wrote "));
    }
}

/// `experiment model-mismatch` with a 6-DOF layout solves the 6-DOF sensor (it solved one coil):
/// with the truth's own model (dipole against dipole) every noise-free solve ends on the true
/// pose; with solenoids as the truth each estimate is a minimum of the dipole fit to the truth's
/// voltages — no step of 1 µm or 1 µrad (about any world axis) lowers the squared residual — and
/// the JSON has the 6-DOF figures.
#[test]
fn a_6dof_model_mismatch_solves_the_6dof_sensor_to_the_fits_minimum() {
    use emtsim::experiments::model_mismatch6::ModelMismatch6;
    use emtsim::sim::field_model::FieldModel;
    let layout = layout_6dof();
    let volume = TestVolume::paper();
    let same = ModelMismatch6::new(
        &layout,
        FieldModel::Dipole,
        FieldModel::Dipole,
        volume.clone(),
        NoiseModel::None,
        1,
    )
    .unwrap()
    .run_with_progress(|_, _| true)
    .unwrap();
    for r in &same {
        assert!(r.solve.converged);
        assert!(
            r.errors.position_m < 1e-9 && r.errors.rotation_rad < 1e-9,
            "{r:?}"
        );
    }
    let exp = ModelMismatch6::new(
        &layout,
        FieldModel::Solenoid,
        FieldModel::Dipole,
        volume,
        NoiseModel::None,
        1,
    )
    .unwrap();
    let truth_model = ForwardModel::new(&layout.with_model(FieldModel::Solenoid)).unwrap();
    // The model under test carries the truth's moments (`Layout::with_model` from the truth).
    let dipole = ForwardModel::new(
        &layout
            .with_model(FieldModel::Solenoid)
            .with_model(FieldModel::Dipole),
    )
    .unwrap();
    let coils = &layout.sensor_coils;
    let m = 8 * coils.len();
    let cost = |measured: &[f64], p: &Pose6| {
        let mut u = vec![0.0; m];
        voltages6(&dipole, coils, p, &mut u).unwrap();
        u.iter()
            .zip(measured)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
    };
    let mut moved = 0.0f64;
    for j in (0..exp.poses.len()).step_by(37) {
        let r = exp.run_pose(j).unwrap();
        assert!(r.solve.converged, "pose {j}");
        let mut measured = vec![0.0; m];
        voltages6(&truth_model, coils, &exp.poses[j], &mut measured).unwrap();
        let at = cost(&measured, &r.solve.pose);
        for k in 0..6 {
            for sign in [-1.0, 1.0] {
                let mut d = [0.0; 6];
                d[k] = sign * 1e-6;
                let p = Pose6::new(
                    r.solve.pose.position + DVec3::new(d[0], d[1], d[2]),
                    quat_exp(DVec3::new(d[3], d[4], d[5])) * r.solve.pose.rotation,
                );
                let c = cost(&measured, &p);
                assert!(
                    c >= at * (1.0 - 1e-9),
                    "pose {j}, step {k} {sign}: {c} < {at}"
                );
            }
        }
        moved = moved.max(r.errors.position_m);
    }
    // The dipole's error is real: the fit moves the pose (about a millimetre at worst here).
    assert!(moved > 1e-4, "{moved}");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_emtsim"))
        .args([
            "experiment",
            "model-mismatch",
            "--truth",
            "solenoid",
            "--json",
            "--layout",
        ])
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !err.contains("not used"), "{err}");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["sensor_coils"], 2);
    let results = exp.run_with_progress(|_, _| true).unwrap();
    let s = emtsim::experiments::model_mismatch6::converged_summary(&results);
    assert_eq!(
        json["position_mm"]["mean"].as_f64(),
        Some(s.position_mm.mean)
    );
    assert_eq!(json["roll_deg"]["max"].as_f64(), Some(s.roll_deg.max));
}
