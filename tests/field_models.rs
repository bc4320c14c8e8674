//! The field models beyond the dipole (README "Field models"): each against an independent
//! computation, the far-field limit, the Jacobians, the round trip and the model-mismatch
//! experiment.

mod common;

use emtsim::experiments::model_mismatch::{ModelMismatch, errors_by_layer};
use emtsim::sim::coil_field::CoilField;
use emtsim::sim::constants::MU0_OVER_4PI;
use emtsim::sim::field_model::FieldModel;
use emtsim::sim::forward_model::ChannelDerivatives;
use emtsim::sim::pose_solver::{SolverOptions, solve};
use emtsim::sim::presets::preset;
use emtsim::sim::spiral::spiral_vertices;
use emtsim::sim::test_volume::{GridSpec, TestVolume};
use emtsim::sim::{ForwardModel, Layout, NoiseModel, Pose};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// An orthonormal pair perpendicular to `n` (Gram–Schmidt, independent of the model's frame).
fn perpendicular_basis(n: DVec3) -> (DVec3, DVec3) {
    let t = if n.x.abs() < 0.6 { DVec3::X } else { DVec3::Y };
    let u = (t - n * n.dot(t)).normalize();
    (u, n.cross(u))
}

/// Biot–Savart of a circle (centre `c`, normal `n`, radius `r`, current `i`) at `x` by the
/// periodic trapezoidal rule over `m` points of the exact circle (exponentially convergent off
/// the wire): `B = μ0 I/4π ∮ dl × (x − l)/|x − l|³`.
fn circle_biot_savart(c: DVec3, n: DVec3, r: f64, i: f64, x: DVec3, m: usize) -> DVec3 {
    let (u, v) = perpendicular_basis(n);
    let mut b = DVec3::ZERO;
    let h = std::f64::consts::TAU / m as f64;
    for k in 0..m {
        let t = k as f64 * h;
        let (s, co) = t.sin_cos();
        let l = c + (u * co + v * s) * r;
        let dl = (v * co - u * s) * (r * h);
        let d = x - l;
        b += dl.cross(d) / d.length().powi(3);
    }
    b * (MU0_OVER_4PI * i)
}

/// Straight segment A→B at x by the textbook angle form `μ0 I/(4π ρ) (cos θ1 − cos θ2) φ̂`.
fn segment_textbook(a: DVec3, b: DVec3, i: f64, x: DVec3) -> DVec3 {
    let l = b - a;
    let e = l.normalize();
    let foot = a + e * (x - a).dot(e);
    let perp = x - foot;
    let rho = perp.length();
    if rho < 1e-15 {
        return DVec3::ZERO;
    }
    let cos1 = (x - a).dot(e) / (x - a).length();
    let cos2 = (x - b).dot(e) / (x - b).length();
    e.cross(perp / rho) * (MU0_OVER_4PI * i / rho * (cos1 - cos2))
}

fn with_model(layout: &Layout, model: FieldModel) -> Layout {
    let mut l = layout.clone();
    for c in &mut l.coils {
        c.model = model;
    }
    l
}

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale
}

/// The field points of a check around coil `c`: random, 1e-8·R from the axis, in the coil's
/// plane, and at 1e4·R.
fn check_points(rng: &mut ChaCha8Rng, c: &emtsim::sim::TransmitterCoil) -> Vec<DVec3> {
    let n = c.axis();
    let (u, v) = perpendicular_basis(n);
    let r = c.radius_m;
    let mut pts = vec![
        c.position + n * (0.7 * r) + u * (1e-8 * r),
        c.position - n * (3.0 * r) + v * (1e-8 * r),
        c.position + u * (0.4 * r),
        c.position + v * (2.5 * r),
        c.position + (u + n * 0.3).normalize() * (1e4 * r),
    ];
    for _ in 0..4 {
        let dir = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize();
        pts.push(c.position + dir * rng.random_range(2.0 * r..30.0 * r));
    }
    pts
}

#[test]
fn loop_voltages_match_a_direct_biot_savart_quadrature() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for seed in 0..3 {
        let mut layout = with_model(&common::random_layout(seed, 6), FieldModel::Loop);
        for c in &mut layout.coils {
            c.radius_m = rng.random_range(0.005..0.05);
            c.turns = rng.random_range(10.0..300.0f64).round();
        }
        let model = ForwardModel::new(&layout).unwrap();
        let vpt = model.volts_per_tesla();
        let mut grads = vec![DVec3::ZERO; layout.coils.len()];
        for (i, c) in layout.coils.iter().enumerate() {
            for x in check_points(&mut rng, c) {
                model.axis_gradients_at(x, &mut grads).unwrap();
                let b_ref = circle_biot_savart(
                    c.position,
                    c.axis(),
                    c.radius_m,
                    c.turns * c.current_a,
                    x,
                    4096,
                );
                let scale = (b_ref * vpt).length();
                let axis = DVec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                .normalize();
                let mut u = vec![0.0; layout.coils.len()];
                model.voltages_at(x, axis, &mut u).unwrap();
                let err = rel(u[i], vpt * axis.dot(b_ref), scale);
                assert!(err <= 1e-9, "coil {i} at {x}: relative error {err:e}");
                let err_vec = (grads[i] - b_ref * vpt).length() / scale;
                assert!(err_vec <= 1e-9, "coil {i} at {x}: field error {err_vec:e}");
            }
        }
    }
}

#[test]
fn solenoid_voltages_match_an_independent_sum_of_turns() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut layout = with_model(&common::random_layout(3, 5), FieldModel::Solenoid);
    // One coil thin (the paper's 207 turns), one in 3 layers with an inner radius.
    layout.coils[1].turns = 60.0;
    layout.coils[1].geometry.layers = 3;
    layout.coils[1].geometry.inner_radius_m = Some(0.008);
    let model = ForwardModel::new(&layout).unwrap();
    let vpt = model.volts_per_tesla();
    let mut grads = vec![DVec3::ZERO; 5];
    for i in [0usize, 1] {
        let c = &layout.coils[i];
        let n_layers = c.geometry.layers as usize;
        let per_layer = c.turns as usize / n_layers;
        let r_in = c.geometry.inner_radius_m.unwrap_or(c.radius_m);
        let mut pts = check_points(&mut rng, c);
        // Inside the bore, off the axis by 1e-8 R, and at the winding's end.
        pts.push(c.position + c.axis() * 0.004 + perpendicular_basis(c.axis()).0 * 1.5e-10);
        pts.push(c.position + c.axis() * 0.02);
        for x in pts {
            let mut b_ref = DVec3::ZERO;
            for l in 0..n_layers {
                let r = r_in + (l as f64 + 0.5) * (c.radius_m - r_in) / n_layers as f64;
                for k in 0..per_layer {
                    let off = (k as f64 + 0.5) * c.height_m / per_layer as f64 - 0.5 * c.height_m;
                    b_ref += circle_biot_savart(
                        c.position + c.axis() * off,
                        c.axis(),
                        r,
                        c.current_a,
                        x,
                        512,
                    );
                }
            }
            model.axis_gradients_at(x, &mut grads).unwrap();
            let err = (grads[i] - b_ref * vpt).length() / (b_ref * vpt).length();
            assert!(err <= 1e-9, "coil {i} at {x}: relative error {err:e}");
        }
    }
}

#[test]
fn spiral_matches_the_polyline_of_coil_geometry() {
    // The polyline as `emtsim coil-geometry` writes it (CSV, mm), summed by the textbook form.
    let dir = common::tempdir();
    let csv = dir.path().join("anser.csv");
    assert_cmd::Command::cargo_bin("emtsim")
        .unwrap()
        .args(["coil-geometry", "--preset", "anser", "--csv"])
        .arg(&csv)
        .assert()
        .success();
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("coil,filament,x_mm,y_mm,z_mm"));
    let mut polylines: Vec<Vec<DVec3>> = vec![Vec::new(); 8];
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|s| s.parse().unwrap()).collect();
        polylines[v[0] as usize - 1].push(DVec3::new(v[2], v[3], v[4]) * 1e-3);
    }
    let layout = preset("anser").unwrap();
    // 25 turns per layer: 100 segments a layer, the via and the closing segment.
    assert_eq!(polylines[0].len(), 2 * 100 + 3);
    let model = ForwardModel::new(&layout).unwrap();
    let vpt = model.volts_per_tesla();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut grads = vec![DVec3::ZERO; 8];
    for _ in 0..25 {
        let x = DVec3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(0.005..0.3),
        );
        model.axis_gradients_at(x, &mut grads).unwrap();
        for (i, pl) in polylines.iter().enumerate() {
            let current = layout.coils[i].current_a;
            let b_ref: DVec3 = pl
                .windows(2)
                .map(|w| segment_textbook(w[0], w[1], current, x))
                .sum();
            // The CSV rounds to the shortest exact decimal of each f64, so the geometry is the
            // same to the last bit.
            let err = (grads[i] - b_ref * vpt).length() / (b_ref * vpt).length();
            assert!(err <= 1e-9, "coil {i} at {x}: relative error {err:e}");
        }
    }
    // Far away (100 side lengths; farther, the textbook form itself loses digits: its
    // cos θ1 − cos θ2 cancels like (d/L)², and the segments' sum like d/L. The 1e4·R limit is
    // checked against the dipole in `far_field_tends_to_the_dipole_as_r_over_d_squared`).
    let x = DVec3::new(3.0, 5.0, 4.0);
    model.axis_gradients_at(x, &mut grads).unwrap();
    let b_ref: DVec3 = polylines[3]
        .windows(2)
        .map(|w| segment_textbook(w[0], w[1], layout.coils[3].current_a, x))
        .sum();
    let err = (grads[3] - b_ref * vpt).length() / (b_ref * vpt).length();
    assert!(err <= 1e-9, "far: relative error {err:e}");
}

/// Least-squares slope of log(rel. difference) against log(d).
fn far_field_slope(field: &CoilField, moment: DVec3, centre: DVec3, r: f64) -> (f64, Vec<f64>) {
    let dir = DVec3::new(0.48, -0.36, 0.8).normalize();
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    let mut diffs = Vec::new();
    let mut d = 3.0 * r;
    while d <= 1e4 * r * 1.0001 {
        let x = centre + dir * d;
        let b = field.field(x).unwrap();
        let bd = emtsim::sim::dipole::dipole_field(centre, moment, x).unwrap();
        let diff = (b - bd).length() / bd.length();
        xs.push(d.ln());
        ys.push(diff.ln());
        diffs.push(diff);
        d *= 10f64.powf(0.25);
    }
    let n = xs.len() as f64;
    let mx = xs.iter().sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
    (sxy / sxx, diffs)
}

#[test]
fn far_field_tends_to_the_dipole_as_r_over_d_squared() {
    let mut coil = preset("b").unwrap().coils[2].clone();
    for model in [FieldModel::Loop, FieldModel::Solenoid] {
        coil.model = model;
        let f = CoilField::new(&coil);
        // Same moment as the paper's dipole.
        assert!((f.moment().length() / coil.moment_magnitude() - 1.0).abs() < 1e-12);
        let (slope, diffs) = far_field_slope(&f, f.moment(), coil.position, coil.radius_m);
        assert!(
            (slope + 2.0).abs() < 0.05,
            "{model}: slope {slope}, {diffs:?}"
        );
    }
    // The spiral against the dipole of its own moment. Its track is not symmetric about its
    // centre, so a quadrupole term (R/d)¹ would show up: it must not be larger than (R/d)².
    let anser = preset("anser").unwrap();
    let c = &anser.coils[1];
    let f = CoilField::new(c);
    let (slope, diffs) = far_field_slope(&f, f.moment(), c.position, 0.5 * c.geometry.side_m);
    assert!(slope < -0.95, "spiral: slope {slope}, {diffs:?}");
}

fn random_pose(rng: &mut ChaCha8Rng) -> Pose {
    Pose::new(
        DVec3::new(
            rng.random_range(-0.15..0.15),
            rng.random_range(-0.15..0.15),
            rng.random_range(0.03..0.3),
        ),
        rng.random_range(-3.1..3.1),
        rng.random_range(0.1..3.0),
    )
}

fn layouts_of_every_model() -> Vec<Layout> {
    let b = preset("b").unwrap();
    let mut thick = with_model(&b, FieldModel::Solenoid);
    for c in &mut thick.coils {
        c.turns = 207.0;
        c.geometry.layers = 3;
        c.geometry.inner_radius_m = Some(0.01);
    }
    vec![
        b.clone(),
        with_model(&b, FieldModel::Loop),
        with_model(&b, FieldModel::Solenoid),
        thick,
        preset("anser").unwrap(),
    ]
}

#[test]
fn jacobians_match_finite_differences_for_every_model() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for layout in layouts_of_every_model() {
        let model = ForwardModel::new(&layout).unwrap();
        let n = model.n_coils();
        for _ in 0..12 {
            let pose = random_pose(&mut rng);
            let axis = pose.axis();
            let mut d = vec![ChannelDerivatives::default(); n];
            model.derivatives_at(pose.position, axis, &mut d).unwrap();
            let h = 1e-6;
            for k in 0..3 {
                let mut e = DVec3::ZERO;
                e[k] = h;
                let mut up = vec![0.0; n];
                let mut um = vec![0.0; n];
                model.voltages_at(pose.position + e, axis, &mut up).unwrap();
                model.voltages_at(pose.position - e, axis, &mut um).unwrap();
                for i in 0..n {
                    let fd = (up[i] - um[i]) / (2.0 * h);
                    let scale = d[i].d_position.length().max(1e-30);
                    assert!(
                        (fd - d[i].d_position[k]).abs() <= 1e-6 * scale,
                        "{} coil {i} axis {k}: {} vs fd {fd}",
                        layout.model_name(),
                        d[i].d_position[k]
                    );
                }
            }
            // The calibration's coil-parameter gradient against shifted layouts.
            for coil in 0..n {
                let (u0, g) = model
                    .coil_parameter_gradient(coil, pose.position, axis)
                    .unwrap();
                assert!((u0 - d[coil].voltage).abs() <= 1e-12 * u0.abs().max(1e-12));
                for p in 0..5 {
                    let step = 1e-6;
                    let mut s = vec![[0.0; 5]; n];
                    s[coil][p] = step;
                    let plus = ForwardModel::new(&layout.shifted(&s)).unwrap();
                    s[coil][p] = -step;
                    let minus = ForwardModel::new(&layout.shifted(&s)).unwrap();
                    let mut up = vec![0.0; n];
                    let mut um = vec![0.0; n];
                    plus.voltages_at(pose.position, axis, &mut up).unwrap();
                    minus.voltages_at(pose.position, axis, &mut um).unwrap();
                    let fd = (up[coil] - um[coil]) / (2.0 * step);
                    let scale = g.iter().map(|v| v.abs()).fold(0.0, f64::max).max(1e-30);
                    assert!(
                        (fd - g[p]).abs() <= 1e-5 * scale,
                        "{} coil {coil} parameter {p}: {} vs fd {fd}",
                        layout.model_name(),
                        g[p]
                    );
                }
            }
        }
    }
}

#[test]
fn noise_free_round_trip_with_every_model() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for layout in layouts_of_every_model() {
        let model = ForwardModel::new(&layout).unwrap();
        for _ in 0..10 {
            let truth = random_pose(&mut rng);
            let u = model.voltages_vec(&truth).unwrap();
            let start = Pose::new(
                truth.position + DVec3::new(0.004, -0.003, 0.005),
                truth.phi + 0.05,
                truth.theta - 0.04,
            );
            let r = solve(&model, &u, &start, SolverOptions::for_noise_sigma(0.0)).unwrap();
            let err_mm = r.pose.position.distance(truth.position) * 1e3;
            assert!(
                err_mm <= 1e-6,
                "{}: {err_mm} mm from {truth:?}",
                layout.model_name()
            );
        }
    }
}

#[test]
fn global_search_finds_a_loop_pose_without_a_start() {
    let layout = with_model(&preset("b").unwrap(), FieldModel::Loop);
    let model = ForwardModel::new(&layout).unwrap();
    let search = emtsim::sim::global_search::GlobalSearch::default();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for _ in 0..4 {
        let truth = random_pose(&mut rng);
        let u = model.voltages_vec(&truth).unwrap();
        let r = search
            .solve(&model, &u, SolverOptions::for_noise_sigma(0.0))
            .unwrap();
        let err_mm = r.pose.position.distance(truth.position) * 1e3;
        assert!(err_mm <= 1e-6, "{err_mm} mm from {truth:?}");
    }
}

#[test]
fn model_mismatch_vanishes_when_truth_and_model_agree() {
    let volume = TestVolume::grid_with_sweep(
        "close",
        GridSpec::from_ranges(
            [-100.0, -100.0, 10.0],
            [100.0, 100.0, 210.0],
            [50.0, 50.0, 100.0],
        )
        .unwrap(),
    );
    for (layout, m) in [
        (preset("b").unwrap(), FieldModel::Solenoid),
        (preset("anser").unwrap(), FieldModel::Spiral),
    ] {
        let exp = ModelMismatch::new(&layout, m, m, volume.clone(), NoiseModel::None, 1).unwrap();
        let r = exp.run().unwrap();
        assert!(
            r.summary.position_mm.max <= 1e-6,
            "{m}: {}",
            r.summary.position_mm.max
        );
    }
}

#[test]
fn dipole_error_on_preset_b_against_solenoid_windings() {
    // The figures: 0.55–1.0 mm mean per layer from z = 50 to 550 mm. Tolerance: every
    // layer mean within 0.4–1.3 mm.
    let layout = preset("b").unwrap();
    let exp = ModelMismatch::new(
        &layout,
        FieldModel::Solenoid,
        FieldModel::Dipole,
        TestVolume::paper(),
        NoiseModel::None,
        1,
    )
    .unwrap();
    let r = exp.run().unwrap();
    let layers = errors_by_layer(&r.poses);
    assert_eq!(layers.len(), 6);
    for l in &layers {
        assert!(
            (0.4..=1.3).contains(&l.mean_mm),
            "layer z = {} mm: mean {} mm",
            l.z_mm,
            l.mean_mm
        );
    }
    // An independent solve of a few poses: Gauss–Newton with finite-difference Jacobians on
    // the dipole formula, the truth summed turn by turn with the quadrature of this file.
    for j in [40usize, 300, 650] {
        let truth = exp.volume.poses[j];
        let u: Vec<f64> = layout
            .coils
            .iter()
            .map(|c| {
                let mut b = DVec3::ZERO;
                for k in 0..207 {
                    let off = (k as f64 + 0.5) * c.height_m / 207.0 - 0.5 * c.height_m;
                    b += circle_biot_savart(
                        c.position + c.axis() * off,
                        c.axis(),
                        c.radius_m,
                        c.current_a,
                        truth.position,
                        256,
                    );
                }
                layout.sensor.volts_per_tesla(layout.frequency_hz) * truth.axis().dot(b)
            })
            .collect();
        let est = independent_dipole_solve(&layout, &u, truth);
        let mine = r.poses[j].solve.pose.position;
        assert!(
            (est.position.distance(mine)) * 1e3 < 1e-3,
            "pose {j}: independent {:?} vs {:?}",
            est.position,
            mine
        );
    }
}

/// Gauss–Newton on (x, y, z, φ, θ) with central-difference Jacobians of the dipole formula.
fn independent_dipole_solve(layout: &Layout, u: &[f64], start: Pose) -> Pose {
    let vpt = layout.sensor.volts_per_tesla(layout.frequency_hz);
    let model = |p: &[f64; 5]| -> Vec<f64> {
        let x = DVec3::new(p[0], p[1], p[2]);
        let n = Pose::new(x, p[3], p[4]).axis();
        layout
            .coils
            .iter()
            .map(|c| {
                let b = emtsim::sim::dipole::dipole_field(c.position, c.moment(), x).unwrap();
                vpt * n.dot(b)
            })
            .collect()
    };
    let mut p = [
        start.position.x,
        start.position.y,
        start.position.z,
        start.phi,
        start.theta,
    ];
    for _ in 0..60 {
        let f0 = model(&p);
        let r: Vec<f64> = f0.iter().zip(u).map(|(a, b)| a - b).collect();
        let mut jac = nalgebra::DMatrix::<f64>::zeros(u.len(), 5);
        for k in 0..5 {
            let h = 1e-7;
            let mut pp = p;
            let mut pm = p;
            pp[k] += h;
            pm[k] -= h;
            let (fp, fm) = (model(&pp), model(&pm));
            for i in 0..u.len() {
                jac[(i, k)] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        let rv = nalgebra::DVector::from_vec(r);
        let step = (jac.transpose() * &jac)
            .lu()
            .solve(&(jac.transpose() * rv))
            .unwrap();
        for k in 0..5 {
            p[k] -= step[k];
        }
        if step.norm() < 1e-13 {
            break;
        }
    }
    Pose::new(DVec3::new(p[0], p[1], p[2]), p[3], p[4])
}

#[test]
fn spiral_vertices_close_and_wind_inwards() {
    let g = emtsim::sim::field_model::CoilGeometry::default();
    let v = spiral_vertices(&g);
    assert_eq!(v.first(), v.last());
    // The outer square is centred: its first three corners are ±side/2.
    let s = 0.5 * g.side_m;
    assert!((v[0].x + s).abs() < 1e-15 && (v[0].y + s).abs() < 1e-15);
    assert!((v[2].x - s).abs() < 1e-15 && (v[2].y - s).abs() < 1e-15);
    // The innermost side on the top layer is side − (2T − 1)·pitch.
    let last = 4 * g.spiral_turns as usize;
    let inner = (v[last] - v[last - 1]).length();
    let expect = g.side_m - (2.0 * g.spiral_turns as f64 - 1.0) * g.spiral_pitch_m();
    assert!((inner - expect).abs() < 1e-12, "{inner} vs {expect}");
}

/// Runs emtsim, expects exit code 2 and returns the single stderr line.
fn fails(args: &[&str]) -> String {
    let out = assert_cmd::Command::cargo_bin("emtsim")
        .unwrap()
        .args(args)
        .assert()
        .code(2)
        .get_output()
        .clone();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    err
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

#[test]
fn bad_field_model_input_names_file_line_and_field() {
    let dir = common::tempdir();
    let b = emtsim::sim::layout_file::layout_to_toml(&preset("b").unwrap());
    let cases = [
        // An unknown model.
        (
            b.replacen(
                "frequency_hz = 1000.0",
                "frequency_hz = 1000.0\nmodel = \"helix\"",
                1,
            ),
            "model = \"helix\"",
            "model",
        ),
        // Layers that do not divide the turns (207 = 9 · 23).
        (
            b.replacen(
                "frequency_hz = 1000.0",
                "frequency_hz = 1000.0\nmodel = \"solenoid\"\nlayers = 2",
                1,
            ),
            "layers = 2",
            "layers",
        ),
    ];
    let anser = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("presets/anser.toml"),
    )
    .unwrap();
    let too_many = anser.replacen("spiral_turns = 25", "spiral_turns = 47", 1);
    for (k, (text, needle, field)) in cases
        .iter()
        .cloned()
        .chain([(
            too_many,
            "spiral_turns = 47".to_string().leak() as &str,
            "spiral_turns",
        )])
        .enumerate()
    {
        let p = dir.path().join(format!("bad{k}.toml"));
        std::fs::write(&p, &text).unwrap();
        let out = dir.path().join(format!("out{k}.csv"));
        let err = fails(&[
            "coil-geometry",
            "--layout",
            p.to_str().unwrap(),
            "--csv",
            out.to_str().unwrap(),
        ]);
        let line = line_of(&text, needle);
        assert!(
            err.contains(&format!("bad{k}.toml:{line}:")) && err.contains(field),
            "{err}"
        );
        assert!(!out.exists(), "{out:?} written");
    }
}

#[test]
fn pose_on_a_loop_filament_is_an_error_naming_the_pose() {
    let dir = common::tempdir();
    let layout = with_model(&preset("b").unwrap(), FieldModel::Loop);
    let lp = dir.path().join("loop.toml");
    emtsim::sim::layout_file::save_layout(&layout, &lp).unwrap();
    // Coil 1 (axis +z at (−60, 50, 0) mm, radius 15 mm): a point on its wire.
    let poses = dir.path().join("poses.csv");
    std::fs::write(
        &poses,
        "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,200,0,0\n-45,50,0,0,0\n",
    )
    .unwrap();
    let out = dir.path().join("u.csv");
    let err = fails(&[
        "forward",
        "--layout",
        lp.to_str().unwrap(),
        "--poses",
        poses.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        err.contains("poses.csv:3:") && err.contains("coil 1"),
        "{err}"
    );
    assert!(!out.exists());
    // In the core: an error, never inf or NaN.
    let model = ForwardModel::new(&layout).unwrap();
    let mut u = vec![0.0; 8];
    assert!(
        model
            .voltages_at(DVec3::new(-0.045, 0.05, 0.0), DVec3::Z, &mut u)
            .is_err()
    );
}

#[test]
fn field_model_keys_survive_save_and_load() {
    let dir = common::tempdir();
    let mut layout = preset("anser").unwrap();
    layout.coils[2].model = FieldModel::Solenoid;
    layout.coils[2].turns = 60.0;
    layout.coils[2].geometry.layers = 3;
    layout.coils[2].geometry.inner_radius_m = Some(0.02);
    layout.coils[4].model = FieldModel::Loop;
    layout.coils[5].geometry.side_m = 0.06;
    let p = dir.path().join("mixed.toml");
    emtsim::sim::layout_file::save_layout(&layout, &p).unwrap();
    let back = emtsim::sim::layout_file::load_layout(&p).unwrap();
    for (a, b) in layout.coils.iter().zip(&back.coils) {
        assert_eq!(a.model, b.model);
        assert_eq!(a.turns, b.turns);
        if a.model != FieldModel::Dipole {
            let (fa, fb) = (CoilField::new(a), CoilField::new(b));
            let x = DVec3::new(0.03, 0.02, 0.1);
            let (ba, bb) = (fa.field(x).unwrap(), fb.field(x).unwrap());
            assert!((ba - bb).length() <= 1e-12 * ba.length(), "{ba} vs {bb}");
        }
    }
    assert_eq!(back.model_name(), "mixed");
}

/// The Frobenius norm of a 3 × 3 matrix.
fn frobenius(m: glam::DMat3) -> f64 {
    (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt()
}

#[test]
fn spiral_quadrature_matches_the_exact_segment_sum() {
    use emtsim::sim::segment_family::PolylineQuadrature;
    use emtsim::sim::spiral::{polyline_field, polyline_field_and_gradient};
    // Anser's track, rotated, and a coarser and a finer one; field points (coil frame) at random
    // above and below the board, close to it, in its layers' planes, beside it and far away.
    let mut geometries = vec![emtsim::sim::field_model::CoilGeometry::default()];
    let mut g = geometries[0].clone();
    g.spiral_angle_rad = 0.7;
    geometries.push(g.clone());
    g.spiral_turns = 10;
    g.side_m = 0.04;
    geometries.push(g.clone());
    g.spiral_turns = 40;
    g.side_m = 0.1;
    g.gap_m = 0.4e-3;
    geometries.push(g);
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut worst_b, mut worst_g) = (0.0f64, 0.0f64);
    for g in &geometries {
        let v = spiral_vertices(g);
        let track = PolylineQuadrature::new(v.clone());
        let t = g.spiral_turns as usize;
        // Two families of T − 1 turns of 4 sides, the rest (about ten segments) exact.
        let (families, in_families, exact) = track.structure();
        assert_eq!((families, in_families), (2, 8 * (t - 1)), "{g:?}");
        // Both square spirals' families are rectilinear, also turned in the board's plane.
        assert_eq!(track.rectilinear_families(), 2, "{g:?}");
        assert_eq!(in_families + exact, v.len() - 1);
        let s = g.side_m;
        let half = 0.5 * g.board_m;
        let mut pts = Vec::new();
        for _ in 0..60 {
            let xy = |rng: &mut ChaCha8Rng, r: f64| {
                DVec3::new(rng.random_range(-r..r), rng.random_range(-r..r), 0.0)
            };
            let z = match rng.random_range(0..6) {
                0 => rng.random_range(0.002..0.6),
                1 => -rng.random_range(0.002..0.6),
                2 => half + rng.random_range(1e-4..3e-3),
                3 => [half, -half, 0.0][rng.random_range(0..3)],
                4 => rng.random_range(-0.02..0.02),
                _ => rng.random_range(0.03..0.1),
            };
            pts.push(xy(&mut rng, 0.8 * s) + DVec3::Z * z);
            pts.push(xy(&mut rng, 6.0 * s) + DVec3::Z * z);
        }
        pts.push(DVec3::new(3.0, -7.0, 5.0));
        pts.push(DVec3::new(0.1, 0.2, 10.0));
        pts.push(DVec3::new(4.0, 0.0, 0.0));
        for p in pts {
            let Some(exact) = polyline_field(&v, 1.0, p) else {
                assert!(track.sum(p).is_none(), "{p}");
                continue;
            };
            let (_, g_exact) = polyline_field_and_gradient(&v, 1.0, p).unwrap();
            let b = track.sum(p).unwrap() * MU0_OVER_4PI;
            let (b2, gq) = track.sum_and_gradient(p).unwrap();
            // The gradient along a sensor axis, as a solve uses it: (∂B/∂x)ᵀ n.
            let n = DVec3::new(p.y - 0.3, 0.2 - p.z, p.x + 0.1).normalize();
            let (b3, gn) = track.sum_and_axis_gradient(p, n).unwrap();
            let egn = (gn * MU0_OVER_4PI - g_exact.transpose() * n).length() / frobenius(g_exact);
            let eb3 = (b3 * MU0_OVER_4PI - exact).length() / exact.length();
            let eb = (b - exact).length() / exact.length();
            let eb2 = (b2 * MU0_OVER_4PI - exact).length() / exact.length();
            let eg = frobenius(gq * MU0_OVER_4PI - g_exact) / frobenius(g_exact);
            // Metres away the exact sum itself keeps only about 12 digits (the four sides'
            // fields, ~d/side times the track's, cancel), so the bound there is its rounding.
            let tol = if p.length() < 1.0 { 1e-12 } else { 1e-11 };
            assert!(eb <= tol && eb2 <= tol, "{p}: field {eb:e} {eb2:e}");
            assert!(eg <= tol, "{p}: gradient {eg:e}");
            assert!(eb3 <= tol && egn <= tol, "{p}: along n {eb3:e} {egn:e}");
            if p.length() < 1.0 {
                worst_b = worst_b.max(eb);
                worst_g = worst_g.max(eg);
            }
        }
    }
    println!("worst relative error within 1 m: field {worst_b:e}, gradient {worst_g:e}");
    assert!(worst_b > 0.0);
}

#[test]
fn loop_gradient_matches_dual_numbers_and_central_differences() {
    use emtsim::sim::loop_field::LoopFilament;
    let l = LoopFilament {
        radius_m: 0.015,
        current_a: 3.0,
    };
    let a = l.radius_m;
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    // Random points, 1e-8·a and 1e-12·a off the axis, on it, in the plane, near the wire
    // (1e-3·a), and out to 1e4·a.
    let mut pts = vec![
        DVec3::new(1e-8 * a, 0.0, 0.3 * a),
        DVec3::new(0.0, 1e-8 * a, -2.0 * a),
        DVec3::new(7e-13 * a, 7e-13 * a, 0.01 * a),
        DVec3::new(0.0, 0.0, 0.5 * a),
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(0.4 * a, 0.3 * a, 0.0),
        DVec3::new(3.0 * a, 0.0, 0.0),
        DVec3::new(a * (1.0 + 1e-3), 0.0, 0.0),
        DVec3::new(0.0, a, 1e-3 * a),
        DVec3::new(6e3 * a, 2e3 * a, 7e3 * a),
        DVec3::new(1e4 * a, 0.0, 0.0),
        DVec3::new(0.0, 1e-5 * a, 1e4 * a),
    ];
    for _ in 0..200 {
        let d = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        pts.push(d * a * rng.random_range(0.01..20.0));
    }
    let (mut worst_dual, mut worst_fd) = (0.0f64, 0.0f64);
    for p in pts {
        let (b, g) = l.field_and_gradient(p).unwrap();
        let (bd, gd) = l.field_and_gradient_dual(p).unwrap();
        let bf = l.field(p).unwrap();
        // The gradient's scale: it vanishes at the centre.
        let gn = frobenius(gd).max(bd.length() / a);
        let eb = (b - bd).length().max((b - bf).length()) / bd.length();
        let eg = frobenius(g - gd) / gn;
        assert!(eb <= 1e-14, "{p}: field {eb:e}");
        assert!(eg <= 1e-12, "{p}: gradient {eg:e} {g} {gd}");
        worst_dual = worst_dual.max(eg);
        // Central differences of the field (step 1e-5 of the distance to the wire or the
        // centre, whichever is smaller): O(h²) ≈ 1e-10 plus rounding ≈ 1e-11.
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let dist = ((rho - a).powi(2) + p.z * p.z)
            .sqrt()
            .min(p.length().max(a));
        let h = 1e-5 * dist;
        let mut gf = glam::DMat3::ZERO;
        for k in 0..3 {
            let mut e = DVec3::ZERO;
            e[k] = h;
            let col = (l.field(p + e).unwrap() - l.field(p - e).unwrap()) / (2.0 * h);
            *gf.col_mut(k) = col;
        }
        let ef = frobenius(g - gf) / gn;
        assert!(ef <= 1e-7, "{p}: central differences {ef:e}");
        worst_fd = worst_fd.max(ef);
    }
    println!("loop gradient: worst vs dual numbers {worst_dual:e}, vs differences {worst_fd:e}");
}

/// The solver's curvature surrogate (`ForwardModel::curvature_surrogate`) is each coil as the
/// dipole its exact field tends to: far from the layout its scaled fields approach the exact
/// ones, and the difference shrinks with distance (from 2 m to 20 m by at least 5×; as (R/d)²
/// for the symmetric loops and solenoids). A surrogate with the moment `π N_t I_t R_t²` instead of
/// the model's own (a spiral's vector area, a thick solenoid's turns) stays off by the ratio of
/// the two moments at any distance. All-dipole models have no surrogate.
#[test]
fn the_curvature_surrogate_is_the_far_field_of_each_coil() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for layout in layouts_of_every_model() {
        let model = ForwardModel::new(&layout).unwrap();
        let exact_model = layout.coils[0].model != FieldModel::Dipole;
        let Some(surrogate) = model.curvature_surrogate() else {
            assert!(!exact_model, "{}: no surrogate", layout.name);
            continue;
        };
        assert!(exact_model, "{}: a surrogate of dipoles", layout.name);
        let n = model.n_coils();
        let worst = |d: f64, dir: DVec3| {
            let (mut e, mut s) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
            model.axis_gradients_at(dir * d, &mut e).unwrap();
            surrogate.axis_gradients_at(dir * d, &mut s).unwrap();
            e.iter()
                .zip(&s)
                .map(|(e, s)| (*e - *s).length() / e.length())
                .fold(0.0f64, f64::max)
        };
        for _ in 0..5 {
            let dir = DVec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(0.2..1.0),
            )
            .normalize();
            let (near, far) = (worst(2.0, dir), worst(20.0, dir));
            assert!(
                near <= 1e-2 && far <= near / 5.0,
                "{} as {:?}: relative difference {near:e} at 2 m, {far:e} at 20 m",
                layout.name,
                layout.coils[0].model
            );
        }
    }
}
