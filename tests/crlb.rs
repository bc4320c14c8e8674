//! Tests of the Cramér–Rao bounds: the Fisher matrix against finite differences, invariance
//! under the choice of angle parametrisation, singular cases, and the bound against the
//! Monte-Carlo spread of repeated noisy solves (the check), plus `emtsim crlb`.

mod common;

use emtsim::experiments::crlb::{
    crlb_at, crlb_map, inverse_normal_matrix, monte_carlo_spread, normal_matrix,
};
use emtsim::sim::direction::{axis_derivatives, rotate_on_sphere, tangent_basis};
use emtsim::sim::presets::preset;
use emtsim::sim::{ForwardModel, NoiseModel, Pose, TestVolume};
use nalgebra::{Matrix2, Matrix5};

#[test]
fn normal_matrix_matches_finite_differences() {
    let model = ForwardModel::new(&preset("b").unwrap()).unwrap();
    let pose = Pose::from_mm_deg(80.0, -120.0, 230.0, 35.0, 70.0);
    let a = normal_matrix(&model, &pose).unwrap();
    let n = pose.axis();
    let (e1, e2) = tangent_basis(n);
    // Central differences: 1 µm in position, 1 µrad rotations of the axis in its tangent plane.
    let h_m = 1e-6;
    let h_rad = 1e-6;
    let u = |p: glam::DVec3, axis: glam::DVec3| {
        let mut out = vec![0.0; 8];
        model.voltages_at(p, axis, &mut out).unwrap();
        out
    };
    let mut jac = vec![[0.0f64; 5]; 8];
    for k in 0..5 {
        let (plus, minus) = if k < 3 {
            let mut d = glam::DVec3::ZERO;
            d[k] = h_m;
            (u(pose.position + d, n), u(pose.position - d, n))
        } else {
            let t = if k == 3 { e1 } else { e2 } * h_rad;
            (
                u(pose.position, rotate_on_sphere(n, t)),
                u(pose.position, rotate_on_sphere(n, -t)),
            )
        };
        let h = if k < 3 { h_m } else { h_rad };
        for c in 0..8 {
            jac[c][k] = (plus[c] - minus[c]) / (2.0 * h);
        }
    }
    let fd = Matrix5::from_fn(|i, j| (0..8).map(|c| jac[c][i] * jac[c][j]).sum::<f64>());
    for i in 0..5 {
        for j in 0..5 {
            let scale = (a[(i, i)] * a[(j, j)]).sqrt();
            assert!(
                (a[(i, j)] - fd[(i, j)]).abs() < 1e-6 * scale,
                "({i},{j}): {} vs {}",
                a[(i, j)],
                fd[(i, j)]
            );
        }
    }
}

#[test]
fn bound_does_not_depend_on_the_angle_parametrisation() {
    // Away from θ = 0, π the (φ, θ) Jacobian of the core gives the same position block of the
    // inverse Fisher matrix, and the same axis variance once mapped through ∂n/∂(φ, θ).
    let model = ForwardModel::new(&preset("f").unwrap()).unwrap();
    let sigma = 1e-5;
    for pose in [
        Pose::from_mm_deg(-50.0, 20.0, 300.0, 10.0, 45.0),
        Pose::from_mm_deg(200.0, -200.0, 500.0, -120.0, 110.0),
    ] {
        let mut u = vec![0.0; 8];
        let mut jac = vec![[0.0; 5]; 8];
        model.jacobian(&pose, &mut u, &mut jac).unwrap();
        let a = Matrix5::from_fn(|i, j| (0..8).map(|c| jac[c][i] * jac[c][j]).sum::<f64>());
        let inv = a.try_inverse().unwrap() * (sigma * sigma);
        let position_std = (inv[(0, 0)] + inv[(1, 1)] + inv[(2, 2)]).sqrt();
        let (n_phi, n_theta) = axis_derivatives(pose.phi, pose.theta);
        let g = [n_phi, n_theta];
        let angles = Matrix2::from_fn(|i, j| inv[(3 + i, 3 + j)]);
        // E|δn|² = Σ_ij (g_i · g_j) C_ij.
        let axis_var: f64 = (0..2)
            .flat_map(|i| (0..2).map(move |j| (i, j)))
            .map(|(i, j)| g[i].dot(g[j]) * angles[(i, j)])
            .sum();
        let b = crlb_at(&model, &pose, sigma).unwrap();
        assert!(
            (b.position_std_m / position_std - 1.0).abs() < 1e-8,
            "{} vs {position_std}",
            b.position_std_m
        );
        assert!(
            (b.axis_std_rad / axis_var.sqrt() - 1.0).abs() < 1e-8,
            "{} vs {}",
            b.axis_std_rad,
            axis_var.sqrt()
        );
    }
}

#[test]
fn singular_cases_have_no_bound() {
    let l = preset("b").unwrap();
    let model = ForwardModel::new(&l).unwrap();
    // On a coil centre the field is singular.
    assert!(crlb_at(&model, &Pose::new(l.coils[0].position, 0.0, 0.0), 1e-5).is_none());
    // A rank-4 normal matrix.
    let v = nalgebra::Vector5::new(1.0, 2.0, 0.5, -1.0, 3.0);
    let w = nalgebra::Vector5::new(0.0, 1.0, 1.0, 2.0, 0.0);
    let rank2 = v * v.transpose() + w * w.transpose();
    assert!(inverse_normal_matrix(&rank2).is_none());
    // A well-conditioned matrix is inverted.
    let m = Matrix5::from_fn(|i, j| if i == j { 2.0 + i as f64 } else { 0.1 });
    let inv = inverse_normal_matrix(&m).unwrap();
    assert!(((m * inv) - Matrix5::identity()).abs().max() < 1e-12);
}

#[test]
fn map_covers_the_paper_volume_and_scales_with_sigma() {
    let l = preset("b").unwrap();
    let poses = TestVolume::paper().poses;
    let at_100 = crlb_map(&l, &poses, NoiseModel::Dbw(-100.0)).unwrap();
    let at_80 = crlb_map(&l, &poses, NoiseModel::Dbw(-80.0)).unwrap();
    let none = crlb_map(&l, &poses, NoiseModel::None).unwrap();
    assert_eq!(at_100.len(), 726);
    for ((a, b), z) in at_100.iter().zip(&at_80).zip(&none) {
        let (a, b, z) = (a.unwrap(), b.unwrap(), z.unwrap());
        // σ grows ×10 from −100 to −80 dBW; the bound is linear in σ.
        assert!((b.position_std_m / a.position_std_m - 10.0).abs() < 1e-9);
        assert!((b.axis_std_rad / a.axis_std_rad - 10.0).abs() < 1e-9);
        assert_eq!((z.position_std_m, z.axis_std_rad), (0.0, 0.0));
    }
}

/// The check: at five poses of layout (b) at −100 dBW, the RMS position and axis errors
/// of 2000 noisy solves (each from the true pose, docs/MODEL.md retries) are within 20% of the bound.
///
/// Statistical scatter: for Gaussian errors with covariance eigenvalues λ_i, the sample mean of
/// |e|² over N draws has relative standard error √(2 Σλ_i²)/Σλ_i/√N ≤ √(2/N) = 3.2% for
/// N = 2000, so the RMS scatters by at most 1.6% (one standard error): the 20% tolerance leaves
/// room only for the solver's nonlinearity (the bound is first order in σ).
#[test]
fn bound_matches_the_monte_carlo_spread_of_noisy_solves() {
    let model = ForwardModel::new(&preset("b").unwrap()).unwrap();
    let noise = NoiseModel::Dbw(-100.0);
    let poses = [
        Pose::from_mm_deg(0.0, 0.0, 150.0, 30.0, 60.0),
        Pose::from_mm_deg(100.0, -150.0, 250.0, 120.0, 100.0),
        Pose::from_mm_deg(-200.0, 200.0, 350.0, -60.0, 150.0),
        Pose::from_mm_deg(250.0, 0.0, 450.0, 0.0, 30.0),
        // θ = 0: the (φ, θ) parametrisation is singular here, the tangent one is not.
        Pose::from_mm_deg(0.0, 100.0, 550.0, 45.0, 0.0),
    ];
    for (k, pose) in poses.iter().enumerate() {
        let bound = crlb_at(&model, pose, noise.sigma_v()).unwrap();
        let mc = monte_carlo_spread(&model, pose, noise, 2000, 11 + k as u64).unwrap();
        let rp = mc.position_rms_m / bound.position_std_m;
        let ra = mc.axis_rms_rad / bound.axis_std_rad;
        println!(
            "pose {:?}: position CRLB {:.4} mm, MC {:.4} mm (ratio {rp:.3}); axis CRLB {:.4}°, MC {:.4}° (ratio {ra:.3}); failed {}",
            pose.to_mm_deg(),
            bound.position_std_m * 1e3,
            mc.position_rms_m * 1e3,
            bound.axis_std_rad.to_degrees(),
            mc.axis_rms_rad.to_degrees(),
            mc.failed
        );
        assert!((rp - 1.0).abs() < 0.2, "pose {k}: position ratio {rp}");
        assert!((ra - 1.0).abs() < 0.2, "pose {k}: axis ratio {ra}");
    }
}

fn emtsim(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_emtsim"))
        .args(args)
        .output()
        .expect("runs emtsim")
}

#[test]
fn cli_crlb_writes_the_paper_poses_and_grids() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("crlb.csv");
    let o = emtsim(&[
        "crlb",
        "--preset",
        "b",
        "--noise-dbw",
        "-90",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("x_mm,y_mm,z_mm,phi_deg,theta_deg,position_std_mm,axis_std_deg")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 726);
    // Row 300 against the library at σ = 10^(−90/20) V.
    let model = ForwardModel::new(&preset("b").unwrap()).unwrap();
    let pose = TestVolume::paper().poses[300];
    let b = crlb_at(&model, &pose, 10f64.powf(-4.5)).unwrap();
    let r = &rows[300];
    assert!((r[5] / (b.position_std_m * 1e3) - 1.0).abs() < 1e-12);
    assert!((r[6] / b.axis_std_rad.to_degrees() - 1.0).abs() < 1e-12);
    assert!((r[2] - pose.position.z * 1e3).abs() < 1e-9);

    let o = emtsim(&[
        "crlb",
        "--preset",
        "f",
        "--grid",
        "-50,50,50,0,0,1,100,300,100",
        "--phi-deg",
        "0",
        "--theta-deg",
        "90",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 9);
    assert_eq!(
        (rows[0][0], rows[0][2], rows[0][3], rows[0][4]),
        ("-50", "100", "0", "90")
    );
    assert_eq!((rows[8][0], rows[8][2]), ("50", "300"));

    let o = emtsim(&[
        "crlb",
        "--preset",
        "b",
        "--grid",
        "0,-10,1,0,0,1,0,0,1",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--grid"));
}

fn layout_6dof() -> emtsim::sim::Layout {
    emtsim::sim::layout_file::load_layout(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/b-6dof.toml"
    )))
    .unwrap()
}

/// The 6-DOF bound (`crlb6_map`) against the spread of 2000 noisy 6-DOF solves from the truth at
/// three poses of b-6dof at −100 dBW: the RMS position, rotation-angle and roll errors within
/// 10 % of their bounds. Statistical scatter: the sample mean of |e|² over N = 2000 draws has a
/// relative standard error of at most √(2/N) = 3.2 % (one component, the roll) and less for the
/// 3-D figures, so the RMS scatters by at most 1.6 %: the tolerance leaves room only for the
/// solver's nonlinearity, as the 5-DOF check above.
#[test]
fn the_6dof_bound_matches_the_spread_of_noisy_6dof_solves() {
    use emtsim::experiments::crlb::crlb6_map;
    use emtsim::sim::pose6::{Pose6, Pose6Errors};
    use emtsim::sim::pose6_solver::{solve6, voltages6};
    use emtsim::sim::sensor_coils::SensorCoilPlacement;
    use emtsim::sim::{Layout, SolverOptions};
    use rayon::prelude::*;
    let layout = layout_6dof();
    let coils = &layout.sensor_coils;
    let model = ForwardModel::new(&Layout {
        sensor_coils: Vec::new(),
        ..layout.clone()
    })
    .unwrap();
    let mean_axis = SensorCoilPlacement::mean_axis(coils).unwrap();
    let noise = NoiseModel::Dbw(-100.0);
    let deg = f64::to_radians;
    let poses = [
        Pose6::from_zyz(
            glam::DVec3::new(0.0, 0.0, 0.2),
            deg(30.0),
            deg(60.0),
            deg(10.0),
        ),
        Pose6::from_zyz(
            glam::DVec3::new(0.1, -0.15, 0.3),
            deg(120.0),
            deg(100.0),
            deg(-70.0),
        ),
        Pose6::from_zyz(
            glam::DVec3::new(-0.15, 0.1, 0.4),
            deg(-60.0),
            deg(20.0),
            deg(150.0),
        ),
    ];
    let bounds = crlb6_map(&layout, &poses, noise).unwrap();
    let options = SolverOptions::for_noise_sigma(noise.sigma_v());
    let draws = 2000;
    for (k, (pose, bound)) in poses.iter().zip(&bounds).enumerate() {
        let bound = bound.unwrap();
        let mut clean = vec![0.0; model.n_coils() * coils.len()];
        voltages6(&model, coils, pose, &mut clean).unwrap();
        let squares: Vec<[f64; 3]> = (0..draws)
            .into_par_iter()
            .map(|d| {
                let mut u = clean.clone();
                noise.apply_indexed(&mut u, 31 + k as u64, d as u64);
                let r = solve6(&model, coils, &u, pose, options).unwrap();
                assert!(r.converged, "pose {k}, draw {d}");
                let e = Pose6Errors::between(pose, &r.pose, mean_axis);
                [e.position_m, e.rotation_rad, e.roll_rad].map(|v| v * v)
            })
            .collect();
        let rms = |i: usize| (squares.iter().map(|s| s[i]).sum::<f64>() / draws as f64).sqrt();
        let ratios = [
            rms(0) / bound.position_std_m,
            rms(1) / bound.rotation_std_rad,
            rms(2) / bound.roll_std_rad,
        ];
        println!(
            "pose {k}: bounds {:.4} mm, {:.4}°, roll {:.4}°; MC/bound {ratios:.3?}",
            bound.position_std_m * 1e3,
            bound.rotation_std_rad.to_degrees(),
            bound.roll_std_rad.to_degrees()
        );
        for (r, name) in ratios.iter().zip(["position", "rotation", "roll"]) {
            assert!((r - 1.0).abs() < 0.1, "pose {k}: {name} ratio {r}");
        }
    }
}

/// A pose that puts a sensor coil on a transmitter's centre has no 6-DOF bound (an empty entry,
/// not an error or inf); the bound scales linearly with σ and is 0 without noise.
#[test]
fn the_6dof_bound_is_none_on_a_transmitter_and_linear_in_sigma() {
    use emtsim::experiments::crlb::crlb6_map;
    use emtsim::sim::pose6::Pose6;
    let layout = layout_6dof();
    let rotation = glam::DQuat::from_rotation_y(0.4);
    let on_coil = Pose6::new(
        layout.coils[2].position - rotation * layout.sensor_coils[1].offset_m,
        rotation,
    );
    let near = Pose6::new(glam::DVec3::new(0.05, 0.02, 0.25), rotation);
    let at_100 = crlb6_map(&layout, &[on_coil, near], NoiseModel::Dbw(-100.0)).unwrap();
    assert_eq!(at_100[0], None);
    let a = at_100[1].unwrap();
    let b = crlb6_map(&layout, &[near], NoiseModel::Dbw(-80.0)).unwrap()[0].unwrap();
    for (x, y) in [
        (a.position_std_m, b.position_std_m),
        (a.rotation_std_rad, b.rotation_std_rad),
        (a.roll_std_rad, b.roll_std_rad),
    ] {
        assert!(x > 0.0 && (y / x - 10.0).abs() < 1e-9, "{x} {y}");
    }
    let z = crlb6_map(&layout, &[near], NoiseModel::None).unwrap()[0].unwrap();
    assert_eq!(
        (z.position_std_m, z.rotation_std_rad, z.roll_std_rad),
        (0.0, 0.0, 0.0)
    );
}

/// `emtsim crlb` with a 6-DOF layout writes the 6-DOF bounds: the header of the 6-DOF file, each
/// row's quaternion that of `Rz(φ) Ry(θ) Rz(roll)` and its bounds those of `crlb6_map` (the
/// shortest round-trip text reads back exactly), the JSON summary their statistics; `--roll-deg`
/// with a 5-DOF layout is a one-line error.
#[test]
fn cli_crlb_of_a_6dof_layout_writes_the_6dof_bounds() {
    use emtsim::experiments::crlb::crlb6_map;
    use emtsim::sim::pose6::Pose6;
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("crlb6.csv");
    let b6 = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");
    let o = emtsim(&[
        "crlb",
        "--layout",
        b6,
        "--grid",
        "-100,100,100,0,50,50,150,250,100",
        "--phi-deg",
        "30",
        "--theta-deg",
        "60",
        "--roll-deg",
        "-20",
        "--noise-dbw",
        "-90",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("not used"), "{err}");
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("x_mm,y_mm,z_mm,qw,qx,qy,qz,position_std_mm,rotation_std_deg,roll_std_deg")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 3 * 2 * 2);
    assert_eq!(json["poses"], 12);
    assert_eq!(json["sensor_coils"], 2);
    let layout = layout_6dof();
    let deg = f64::to_radians;
    let poses: Vec<Pose6> = rows
        .iter()
        .map(|r| {
            let p = glam::DVec3::new(r[0], r[1], r[2]) * 1e-3;
            Pose6::from_zyz(p, deg(30.0), deg(60.0), deg(-20.0))
        })
        .collect();
    let bounds = crlb6_map(&layout, &poses, NoiseModel::Dbw(-90.0)).unwrap();
    for ((r, p), b) in rows.iter().zip(&poses).zip(&bounds) {
        let b = b.unwrap();
        assert_eq!(r[..7], p.to_mm_quat()[..]);
        assert_eq!(
            r[7..],
            [
                b.position_std_m * 1e3,
                b.rotation_std_rad.to_degrees(),
                b.roll_std_rad.to_degrees()
            ]
        );
    }
    let max = rows.iter().map(|r| r[9]).fold(0.0, f64::max);
    assert_eq!(json["roll_std_deg"]["max"].as_f64(), Some(max));
    let o = emtsim(&[
        "crlb",
        "--preset",
        "b",
        "--phi-deg",
        "0",
        "--theta-deg",
        "0",
        "--roll-deg",
        "5",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("--roll-deg") && err.contains("5-DOF"), "{err}");
    // The refused run left the 6-DOF file as it was.
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), text);
}

#[test]
fn crlb_with_a_chain_is_the_bound_of_the_chains_white_noise() {
    // The bug: `crlb` on a layout with [electronics] gave the bound at the default −100 dBW,
    // whatever the chain (the workbench's CRLB map used the chain's σ). A white-noise chain of
    // σ_amp = 100 µV (50 kHz, 500 samples, 1e-5 V/√Hz: σ_amp = density·√(fs/N)) bounds as the
    // AWGN at −80 dBW on the same coils.
    use emtsim::sim::layout_file::save_layout;
    let dir = tempfile::tempdir().unwrap();
    let chain = common::with_white_chain(emtsim::sim::presets::preset("b").unwrap(), 500, 1e-5);
    let plain = emtsim::sim::Layout {
        electronics: None,
        ..chain.clone()
    };
    let (chain_path, plain_path) = (dir.path().join("chain.toml"), dir.path().join("plain.toml"));
    save_layout(&chain, &chain_path).unwrap();
    save_layout(&plain, &plain_path).unwrap();
    let run = |layout: &std::path::Path, extra: &[&str]| -> serde_json::Value {
        let mut args: Vec<std::ffi::OsString> =
            ["crlb", "--json", "--csv"].iter().map(Into::into).collect();
        args.extend([
            dir.path().join("c.csv").into(),
            "--layout".into(),
            layout.into(),
        ]);
        args.extend(extra.iter().map(Into::into));
        common::emtsim_json(args)
    };
    let c = run(&chain_path, &[]);
    let a = run(&plain_path, &["--noise-dbw", "-80"]);
    let mean = |v: &serde_json::Value| v["position_std_mm"]["mean"].as_f64().unwrap();
    assert!(
        (mean(&c) / mean(&a) - 1.0).abs() < 1e-12,
        "{} vs {}",
        mean(&c),
        mean(&a)
    );
    assert!((c["noise_dbw"].as_f64().unwrap() + 80.0).abs() < 1e-9);
    assert!((c["electronics"]["amplitude_sigma_v"].as_f64().unwrap() / 1e-4 - 1.0).abs() < 1e-12);
}
