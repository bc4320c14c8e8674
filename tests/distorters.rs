//! Distorters (docs/MODEL.md "Beyond the paper"): the sphere's polarizability against its closed form and
//! limits, the induced dipole and the plane images against direct computations, the boundary
//! conditions on the plane, and the checks of bad input.

mod common;

use emtsim::sim::coil_field::CoilField;
use emtsim::sim::constants::MU0;
use emtsim::sim::dipole::dipole_field;
use emtsim::sim::distorted_model::DistortedModel;
use emtsim::sim::distorter::{Distorter, PlaneDistorter, PlaneMaterial, SphereDistorter};
use emtsim::sim::presets::preset;
use emtsim::sim::sphere_polarizability::{
    conductor_polarizability, conductor_shape_function, ferrite_polarizability, skin_depth_m,
};
use emtsim::sim::spiral::polyline_field;
use emtsim::sim::{ForwardModel, Layout, Pose};
use glam::DVec3;
use num_complex::Complex64;
use rand::SeedableRng;

/// The closed form `1 − 3/z² + 3 cot(z)/z` evaluated naively (complex sin and cos).
fn naive_f(z: Complex64) -> Complex64 {
    1.0 - 3.0 / (z * z) + 3.0 * z.cos() / (z.sin() * z)
}

fn rel(a: Complex64, b: Complex64) -> f64 {
    (a - b).norm() / b.norm()
}

fn log_space(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
        .collect()
}

#[test]
fn sphere_polarizability_matches_the_closed_form_from_ka_001_to_100() {
    for x in log_space(0.01, 100.0, 81) {
        let z = Complex64::new(x, -x);
        let alpha = conductor_polarizability(x, 1.0);
        assert!(alpha.re.is_finite() && alpha.im.is_finite());
        // Where the naive closed form keeps its digits (its terms cancel as 1/|z|⁴ below |z| = 1).
        if (0.3..=200.0).contains(&x) {
            let want = -1.5 * naive_f(z);
            let tol = if x < 1.0 { 1e-11 } else { 1e-12 };
            assert!(rel(alpha, want) < tol, "a/δ = {x}: {alpha} vs {want}");
        }
        // Small spheres: the series α = z²/10 + z⁴/105 + O(z⁶).
        if x <= 0.05 {
            let z2 = z * z;
            let want = z2 / 10.0 + z2 * z2 / 105.0;
            assert!(rel(alpha, want) < 0.05 * x.powi(4) + 1e-15, "a/δ = {x}");
            // The docs/MODEL.md limit α ≈ −j (a/δ)²/5, to its own order (a/δ)².
            let lim = Complex64::new(0.0, -x * x / 5.0);
            assert!(rel(alpha, lim) < 0.2 * x * x + 1e-12, "a/δ = {x}");
        }
        // Large spheres: cot → j exponentially, α = −(3/2)(1 + 3j/z − 3/z²), → −3/2.
        if x >= 20.0 {
            let want = -1.5 * (1.0 + 3.0 * Complex64::new(0.0, 1.0) / z - 3.0 / (z * z));
            assert!(rel(alpha, want) < 1e-12, "a/δ = {x}");
            assert!(
                (alpha - Complex64::new(-1.5, 0.0)).norm() < 3.5 / x,
                "a/δ = {x}"
            );
        }
    }
    // The series and the direct branch meet at |z| = 1 without a step.
    let at = |r: f64| conductor_shape_function(Complex64::from_polar(r, -0.7));
    assert!(rel(at(1.0 - 1e-12), at(1.0 + 1e-12)) < 1e-11);
}

#[test]
fn skin_depths_of_spec() {
    // Aluminium 3.5e7 S/m: 2.7 mm; stainless steel 304 1.4e6 S/m: 13.4 mm (docs/MODEL.md, at 1 kHz).
    assert!((skin_depth_m(1000.0, 3.5e7) * 1e3 - 2.69).abs() < 0.01);
    assert!((skin_depth_m(1000.0, 1.41e6) * 1e3 - 13.4).abs() < 0.05);
    assert_eq!(ferrite_polarizability(1.0), Complex64::new(0.0, 0.0));
    assert!((ferrite_polarizability(1e9).re - 3.0).abs() < 1e-8);
}

fn with_distorters(d: Vec<Distorter>) -> Layout {
    let mut l = preset("b").unwrap();
    l.distorters = d;
    l
}

fn sphere(c_mm: [f64; 3], r_mm: f64, sigma: f64, mu_r: f64) -> Distorter {
    Distorter::Sphere(SphereDistorter {
        centre: DVec3::from_array(c_mm) * 1e-3,
        radius_m: r_mm * 1e-3,
        conductivity_s_per_m: sigma,
        relative_permeability: mu_r,
    })
}

fn poses(n: usize, seed: u64) -> Vec<Pose> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let mut p = common::random_pose(&mut rng);
            p.position.x *= 0.5;
            p.position.y *= 0.5;
            p
        })
        .collect()
}

fn voltages(model: &DistortedModel, p: &Pose) -> (Vec<f64>, Vec<f64>) {
    let n = model.n_coils();
    let (mut u, mut q) = (vec![0.0; n], vec![0.0; n]);
    model
        .voltages_at(p.position, p.axis(), &mut u, &mut q)
        .unwrap();
    (u, q)
}

#[test]
fn sphere_adds_the_induced_dipole_of_the_closed_form() {
    // Aluminium, 15 mm radius (a/δ ≈ 5.6), beside the volume.
    let layout = with_distorters(vec![sphere([150.0, 0.0, 150.0], 15.0, 3.5e7, 1.0)]);
    let model = DistortedModel::new(&layout).unwrap();
    let clean = ForwardModel::new(&layout).unwrap();
    let c = DVec3::new(0.15, 0.0, 0.15);
    let a = 0.015;
    let alpha = conductor_polarizability(a, skin_depth_m(1000.0, 3.5e7));
    let volume = 4.0 / 3.0 * std::f64::consts::PI * a.powi(3);
    let vpt = layout.sensor.volts_per_tesla(1000.0);
    for p in poses(20, 3) {
        let (u, q) = voltages(&model, &p);
        let u0 = clean.voltages_vec(&p).unwrap();
        for (i, coil) in layout.coils.iter().enumerate() {
            let h0 = dipole_field(coil.position, coil.moment(), c).unwrap() / MU0;
            let m = h0 * volume;
            let b_re = dipole_field(c, m * alpha.re, p.position).unwrap();
            let b_im = dipole_field(c, m * alpha.im, p.position).unwrap();
            let want_u = u0[i] + vpt * b_re.dot(p.axis());
            let want_q = vpt * b_im.dot(p.axis());
            let scale = u0[i].abs().max(1e-6);
            assert!(
                (u[i] - want_u).abs() < 1e-12 * scale,
                "{} vs {want_u}",
                u[i]
            );
            assert!(
                (q[i] - want_q).abs() < 1e-12 * scale,
                "{} vs {want_q}",
                q[i]
            );
        }
    }
}

#[test]
fn a_far_sphere_changes_nothing() {
    let layout = with_distorters(vec![sphere([0.0, 0.0, 1.0e6], 10.0, 3.5e7, 1.0)]);
    let model = DistortedModel::new(&layout).unwrap();
    let clean = ForwardModel::new(&layout).unwrap();
    for p in poses(30, 4) {
        let (u, q) = voltages(&model, &p);
        let u0 = clean.voltages_vec(&p).unwrap();
        let norm = u0.iter().map(|v| v * v).sum::<f64>().sqrt();
        for i in 0..u.len() {
            assert!((u[i] - u0[i]).abs() <= 1e-12 * norm);
            assert!(q[i].abs() <= 1e-12 * norm);
        }
    }
}

#[test]
fn a_ferrite_sphere_acts_with_the_opposite_sign_of_a_conductor() {
    let c = [100.0, 50.0, 200.0];
    let cond = DistortedModel::new(&with_distorters(vec![sphere(c, 10.0, 3.5e7, 1.0)])).unwrap();
    let ferr = DistortedModel::new(&with_distorters(vec![sphere(c, 10.0, 0.0, 1000.0)])).unwrap();
    let clean = ForwardModel::new(&preset("b").unwrap()).unwrap();
    let a_c = conductor_polarizability(0.01, skin_depth_m(1000.0, 3.5e7)).re;
    let a_f = ferrite_polarizability(1000.0).re;
    assert!(a_c < 0.0 && a_f > 0.0);
    for p in poses(20, 5) {
        let u0 = clean.voltages_vec(&p).unwrap();
        let (uc, _) = voltages(&cond, &p);
        let (uf, qf) = voltages(&ferr, &p);
        for i in 0..u0.len() {
            let (dc, df) = (uc[i] - u0[i], uf[i] - u0[i]);
            // Same induced direction, in-phase strength in the ratio of the polarizabilities.
            assert!(
                (dc * a_f - df * a_c).abs() <= 1e-9 * (df * a_c).abs() + 1e-18,
                "{dc} {df}"
            );
            if df.abs() > 1e-12 {
                assert!(dc * df < 0.0);
            }
            assert_eq!(qf[i], 0.0);
        }
    }
}

fn plane(point_mm: [f64; 3], normal: [f64; 3], material: PlaneMaterial) -> PlaneDistorter {
    PlaneDistorter {
        point: DVec3::from_array(point_mm) * 1e-3,
        normal: DVec3::from_array(normal).normalize(),
        material,
    }
}

/// The mirror point and image moment by hand: `x' = x − 2((x − p)·n)n`,
/// conductor `m' = m − 2(m·n)n`, ferromagnetic `m' = −m + 2(m·n)n`.
fn mirror_source(pl: &PlaneDistorter, x: DVec3, m: DVec3) -> (DVec3, DVec3) {
    let n = pl.normal;
    let xi = x - 2.0 * (x - pl.point).dot(n) * n;
    let mt = m - m.dot(n) * n;
    let mn = m.dot(n) * n;
    let mi = match pl.material {
        PlaneMaterial::Conductor => mt - mn,
        PlaneMaterial::Ferromagnetic => -mt + mn,
    };
    (xi, mi)
}

#[test]
fn plane_images_equal_the_mirror_sources_field() {
    for material in [PlaneMaterial::Conductor, PlaneMaterial::Ferromagnetic] {
        for pl in [
            plane([0.0, 0.0, -40.0], [0.0, 0.0, 1.0], material),
            plane([0.0, -300.0, 0.0], [0.1, 1.0, 0.2], material),
        ] {
            let layout = with_distorters(vec![Distorter::Plane(pl.clone())]);
            let model = DistortedModel::new(&layout).unwrap();
            let vpt = layout.sensor.volts_per_tesla(1000.0);
            for p in poses(20, 6) {
                let (u, q) = voltages(&model, &p);
                for (i, coil) in layout.coils.iter().enumerate() {
                    let (xi, mi) = mirror_source(&pl, coil.position, coil.moment());
                    let b = dipole_field(coil.position, coil.moment(), p.position).unwrap()
                        + dipole_field(xi, mi, p.position).unwrap();
                    let want = vpt * b.dot(p.axis());
                    assert!(
                        (u[i] - want).abs() < 1e-12 * want.abs().max(1e-4),
                        "{} {want}",
                        u[i]
                    );
                    assert_eq!(q[i], 0.0);
                }
            }
        }
    }
}

/// On the surface of a perfect conductor the normal field vanishes; on an ideal ferromagnet the
/// tangential one. Measured as the voltage of a sensor on the surface with its axis along the
/// normal (or the tangents), against the direct field's voltage magnitude.
#[test]
fn boundary_conditions_on_the_plane_surface() {
    let n = DVec3::new(0.2, 0.1, 1.0).normalize();
    let t1 = n.any_orthonormal_vector();
    let t2 = n.cross(t1);
    // The paper's dipoles (b) and the Anser spirals, whose images are mirrored tracks.
    for (name, material) in [
        ("b", PlaneMaterial::Conductor),
        ("b", PlaneMaterial::Ferromagnetic),
        ("anser", PlaneMaterial::Conductor),
        ("anser", PlaneMaterial::Ferromagnetic),
    ] {
        let pl = plane([0.0, 0.0, -30.0], n.to_array(), material);
        let mut layout = preset(name).unwrap();
        layout.distorters = vec![Distorter::Plane(pl.clone())];
        let model = DistortedModel::new(&layout).unwrap();
        let direct = ForwardModel::new(&preset(name).unwrap()).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..30 {
            let p = common::random_pose(&mut rng);
            // The projection onto the plane, a hair in front (the sensor must be in front).
            let x = p.position - pl.signed_distance(p.position) * n + 1e-15 * n;
            let mut g = vec![DVec3::ZERO; 8];
            direct.axis_gradients_at(x, &mut g).unwrap();
            let axes: Vec<DVec3> = match material {
                PlaneMaterial::Conductor => vec![n],
                PlaneMaterial::Ferromagnetic => vec![t1, t2],
            };
            for axis in axes {
                let (mut u, mut q) = (vec![0.0; 8], vec![0.0; 8]);
                model.voltages_at(x, axis, &mut u, &mut q).unwrap();
                for i in 0..8 {
                    assert!(
                        u[i].abs() <= 1e-12 * g[i].length(),
                        "{material:?}: {} vs direct {}",
                        u[i],
                        g[i].length()
                    );
                }
            }
        }
    }
}

/// A spiral's image in a plane is its track mirrored point by point, the current reversed for a
/// conductor and kept for a ferromagnet: the distorted voltage minus the direct one against
/// Biot–Savart of the mirrored polyline, mirrored here by hand from the coil's filaments (what
/// `coil-geometry` writes), for the Anser field generator over a table and beside a tilted wall.
#[test]
fn spiral_coils_image_their_mirrored_track_in_a_plane() {
    let anser = preset("anser").unwrap();
    let direct = ForwardModel::new(&anser).unwrap();
    for material in [PlaneMaterial::Conductor, PlaneMaterial::Ferromagnetic] {
        let sign = match material {
            PlaneMaterial::Conductor => -1.0,
            PlaneMaterial::Ferromagnetic => 1.0,
        };
        for pl in [
            plane([0.0, 0.0, -40.0], [0.0, 0.0, 1.0], material),
            plane([0.0, -250.0, 0.0], [0.1, 1.0, 0.2], material),
        ] {
            let mut layout = anser.clone();
            layout.distorters = vec![Distorter::Plane(pl.clone())];
            let model = DistortedModel::new(&layout).unwrap();
            let n = pl.normal;
            for p in poses(10, 8) {
                let (u, q) = voltages(&model, &p);
                let u0 = direct.voltages_vec(&p).unwrap();
                for (i, coil) in anser.coils.iter().enumerate() {
                    let track = &CoilField::new(coil).filaments(360)[0];
                    let mirrored: Vec<DVec3> = track
                        .iter()
                        .map(|&v| v - 2.0 * (v - pl.point).dot(n) * n)
                        .collect();
                    let b = polyline_field(&mirrored, sign * coil.current_a, p.position).unwrap();
                    let vpt = anser.sensor.volts_per_tesla(anser.coil_frequency_hz(i));
                    let want = u0[i] + vpt * b.dot(p.axis());
                    assert!(
                        (u[i] - want).abs() <= 1e-9 * u0[i].abs().max(want.abs()),
                        "{material:?} coil {}: {} vs {want}",
                        i + 1,
                        u[i]
                    );
                    assert_eq!(q[i], 0.0);
                }
            }
        }
    }
}

#[test]
fn bad_distorters_are_rejected() {
    let check = |d: Distorter, want: &str| {
        let err = with_distorters(vec![d]).validate().unwrap_err().to_string();
        assert!(err.contains(want), "{err}");
    };
    // Coil 1 of preset b is at (−60, 50, 0) mm.
    check(
        sphere([-60.0, 60.0, 10.0], 5.0, 3.5e7, 1.0),
        "overlaps coil 1",
    );
    check(
        sphere([0.0, 0.0, 200.0], 5.0, 0.0, 1.0),
        "conductivity_s_per_m",
    );
    check(
        sphere([0.0, 0.0, 200.0], 5.0, -1.0, 1.0),
        "conductivity_s_per_m",
    );
    check(
        sphere([0.0, 0.0, 200.0], 5.0, 1e6, 100.0),
        "both conducts and is magnetic",
    );
    check(sphere([0.0, 0.0, 200.0], -5.0, 1e6, 1.0), "radius_mm");
    check(
        Distorter::Plane(plane(
            [0.0, 0.0, 10.0],
            [0.0, 0.0, 1.0],
            PlaneMaterial::Conductor,
        )),
        "behind the plane",
    );
    // A sensor inside a sphere or behind a plane: an error naming the distorter, not a number.
    let model = DistortedModel::new(&with_distorters(vec![
        sphere([0.0, 0.0, 200.0], 20.0, 3.5e7, 1.0),
        Distorter::Plane(plane(
            [0.0, 0.0, 400.0],
            [0.0, 0.0, -1.0],
            PlaneMaterial::Conductor,
        )),
    ]))
    .unwrap();
    let (mut u, mut q) = (vec![0.0; 8], vec![0.0; 8]);
    let e = model
        .voltages_at(DVec3::new(0.0, 0.01, 0.2), DVec3::Z, &mut u, &mut q)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("distorter 1") && e.contains("inside the sphere"),
        "{e}"
    );
    let e = model
        .voltages_at(DVec3::new(0.0, 0.0, 0.45), DVec3::Z, &mut u, &mut q)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("distorter 2") && e.contains("behind the plane"),
        "{e}"
    );
}
