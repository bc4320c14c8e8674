//! The forward model against closed forms and against an independent implementation of docs/MODEL.md.

mod common;

use emtsim::sim::constants::*;
use emtsim::sim::dipole::{dipole_field, dipole_gradient};
use emtsim::sim::presets::preset;
use emtsim::sim::{ForwardModel, Layout, Pose, TestVolume};
use glam::DVec3;
use rand::SeedableRng;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn on_axis_field_is_twice_mu0_m_over_4pi_r3() {
    // On the axis of a dipole: B = μ0/(4π) · 2m / r³, along m.
    let m = DVec3::new(0.0, 0.0, 0.0965939);
    for r in [0.05, 0.2, 0.55] {
        let b = dipole_field(DVec3::ZERO, m, DVec3::new(0.0, 0.0, r)).unwrap();
        let expect = 1e-7 * 2.0 * m.z / (r * r * r);
        assert!(rel(b.z, expect) < 1e-14, "r={r}: {} vs {expect}", b.z);
        assert!(b.x.abs() < 1e-20 && b.y.abs() < 1e-20);
    }
}

#[test]
fn equatorial_field_is_minus_mu0_m_over_4pi_r3() {
    // In the equatorial plane: B = −μ0/(4π) · m / r³.
    let m = DVec3::new(0.0, 0.0, 1.0);
    let centre = DVec3::new(0.01, -0.02, 0.03);
    for (x, y) in [(0.1f64, 0.0f64), (0.0, -0.3), (0.2, 0.2)] {
        let p = centre + DVec3::new(x, y, 0.0);
        let r: f64 = (x * x + y * y).sqrt();
        let b = dipole_field(centre, m, p).unwrap();
        assert!(rel(b.z, -1e-7 / (r * r * r)) < 1e-13);
        assert!(b.x.abs() < 1e-18 && b.y.abs() < 1e-18);
    }
}

#[test]
fn dipole_is_singular_at_its_centre() {
    assert!(dipole_field(DVec3::ONE, DVec3::Z, DVec3::ONE).is_none());
    assert!(dipole_gradient(DVec3::ONE, DVec3::Z, DVec3::ONE).is_none());
}

#[test]
fn field_gradient_matches_finite_differences_and_is_traceless() {
    let m = DVec3::new(0.03, -0.05, 0.07);
    let c = DVec3::new(0.02, 0.01, -0.01);
    let p = DVec3::new(0.11, -0.07, 0.21);
    let g = dipole_gradient(c, m, p).unwrap();
    let h = 1e-6;
    for b in 0..3 {
        let mut e = DVec3::ZERO;
        e[b] = h;
        let fd =
            (dipole_field(c, m, p + e).unwrap() - dipole_field(c, m, p - e).unwrap()) / (2.0 * h);
        let col = g.col(b);
        assert!(
            (col - fd).length() < 1e-7 * col.length().max(1e-12),
            "column {b}: {col} vs {fd}"
        );
    }
    // div B = 0 and curl B = 0: trace zero, matrix symmetric.
    let trace = g.x_axis.x + g.y_axis.y + g.z_axis.z;
    assert!(trace.abs() < 1e-12 * g.x_axis.length());
    assert!((g.x_axis.y - g.y_axis.x).abs() < 1e-15 * g.x_axis.length());
}

#[test]
fn spec_constants_are_reproduced() {
    // docs/MODEL.md: I_t = 10.9 V / |14.8 + j·2π·1000·1.165e-3| Ω = 0.66016 A.
    assert!(rel(transmitter_current_a(), 0.66016) < 1e-5);
    let layout = preset("b").unwrap();
    let coil = &layout.coils[0];
    // docs/MODEL.md: moment magnitude π N_t I_t R_t² = 0.0965939 A·m².
    assert!(rel(coil.moment_magnitude(), 0.0965939) < 1e-6);
    // docs/MODEL.md: −ω μ_core N_s A_s G · μ0/4π = −0.0102688 V per (A·m²/m³).
    let combined = layout.sensor.volts_per_tesla(layout.frequency_hz) * MU0_OVER_4PI;
    assert!(rel(combined, -0.0102688) < 1e-5, "{combined}");
    assert!(rel(SENSOR_AMPLIFIER_GAIN, 144.398) < 1e-5);
}

#[test]
fn mean_voltage_of_layout_b_is_about_59_mv() {
    // docs/MODEL.md: "the mean |U| over the 726 test poses of layout (b) is about 59 mV".
    let model = ForwardModel::new(&preset("b").unwrap()).unwrap();
    let vol = TestVolume::paper();
    let mut u = vec![0.0; 8];
    let mut sum = 0.0;
    for p in &vol.poses {
        model.voltages(p, &mut u).unwrap();
        sum += u.iter().map(|v| v.abs()).sum::<f64>();
    }
    let mean_mv = sum / (8.0 * vol.len() as f64) * 1e3;
    assert!((mean_mv - 59.0).abs() < 1.0, "mean |U| = {mean_mv} mV");
}

/// the model's (docs/MODEL.md) forward model written out independently: no shared code with `ForwardModel`, plain
/// component arithmetic, constants from their definitions.
fn independent_voltage(layout: &Layout, coil: usize, pose: &Pose) -> f64 {
    let c = &layout.coils[coil];
    let pi = std::f64::consts::PI;
    let mu0 = 4.0 * pi * 1e-7;
    let n_t = [
        c.theta.sin() * c.phi.cos(),
        c.theta.sin() * c.phi.sin(),
        c.theta.cos(),
    ];
    let mag = pi * c.turns * c.current_a * c.radius_m.powi(2);
    let m = n_t.map(|v| v * mag);
    let d = [
        pose.position.x - c.position.x,
        pose.position.y - c.position.y,
        pose.position.z - c.position.z,
    ];
    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let md = m[0] * d[0] + m[1] * d[1] + m[2] * d[2];
    let b: Vec<f64> = (0..3)
        .map(|k| mu0 / (4.0 * pi) * (3.0 * d[k] * md / r.powi(5) - m[k] / r.powi(3)))
        .collect();
    let n_s = [
        pose.theta.sin() * pose.phi.cos(),
        pose.theta.sin() * pose.phi.sin(),
        pose.theta.cos(),
    ];
    let s = &layout.sensor;
    let omega = 2.0 * pi * layout.frequency_hz;
    let area = pi * s.radius_m * s.radius_m;
    -omega
        * s.core_permeability
        * s.turns
        * area
        * s.amplifier_gain
        * (b[0] * n_s[0] + b[1] * n_s[1] + b[2] * n_s[2])
}

#[test]
fn forward_model_agrees_with_an_independent_implementation() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for seed in 0..20 {
        let layout = common::random_layout(seed, 5 + (seed as usize % 6));
        let model = ForwardModel::new(&layout).unwrap();
        for _ in 0..20 {
            let pose = common::random_pose(&mut rng);
            let u = model.voltages_vec(&pose).unwrap();
            for (i, ui) in u.iter().enumerate() {
                let want = independent_voltage(&layout, i, &pose);
                assert!(rel(*ui, want) < 1e-12, "coil {i}: {ui} vs {want}");
            }
        }
    }
}

#[test]
fn voltage_changes_sign_with_the_sensor_axis() {
    let model = ForwardModel::new(&preset("f").unwrap()).unwrap();
    let p = Pose::from_mm_deg(10.0, 20.0, 300.0, 30.0, 40.0);
    let q = Pose::from_mm_deg(10.0, 20.0, 300.0, 30.0 + 180.0, 180.0 - 40.0); // −n
    let (a, b) = (
        model.voltages_vec(&p).unwrap(),
        model.voltages_vec(&q).unwrap(),
    );
    for (x, y) in a.iter().zip(&b) {
        assert!((x + y).abs() < 1e-14 * x.abs().max(1e-9));
    }
}
