//! A 6-DOF sensor measured by the layout's true system, as the 5-DOF one: its distorters (the
//! in-phase and quadrature parts of each sensor coil's channels) and its `[electronics]` chain.
//! Before, the 6-DOF `forward`, `accuracy` and the protocol's rotation test ignored the metal and,
//! with a chain, drew white noise of 1 V (the chain's placeholder level of 0 dBW) on every channel.

mod common;

use emtsim::sim::layout_file::parse_layout;
use emtsim::sim::measurement_simulator::{CHAIN_NOISE, MeasurementSimulator};
use emtsim::sim::pose6::Pose6;
use emtsim::sim::pose6_csv::write_poses6;
use emtsim::sim::pose6_solver::voltages6;
use emtsim::sim::{ForwardModel, Layout};
use glam::DVec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

const B6: &str = include_str!("../presets/b-6dof.toml");

const ELECTRONICS: &str = "
[electronics]
sample_rate_hz = 100000.0
window_samples = 5000
noise_density_v_per_sqrt_hz = 4.5e-8
";

const SPHERE: &str = "
[[distorter]]
kind = \"sphere\"
x_mm = 0.0
y_mm = 150.0
z_mm = 200.0
radius_mm = 40.0
conductivity_s_per_m = 3.5e7
relative_permeability = 1.0
";

/// Writes `text` as a layout file in `dir` and returns its path and the parsed layout.
fn layout_file(dir: &Path, name: &str, text: &str) -> (String, Layout) {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let layout = parse_layout(text, &path).unwrap();
    (path.to_str().unwrap().to_string(), layout)
}

fn emtsim(args: &[&str]) -> std::process::Output {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_emtsim"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn read_rows(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// 100 random 6-DOF poses whose sensor coils are at least 10 mm outside the sphere of [`SPHERE`].
fn poses_clear_of_the_sphere(layout: &Layout) -> Vec<Pose6> {
    let centre = DVec3::new(0.0, 0.15, 0.2);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    std::iter::repeat_with(|| common::random_pose6(&mut rng))
        .filter(|p| {
            layout
                .sensor_coils
                .iter()
                .all(|c| p.coil_in_world(c).0.distance(centre) > 0.05)
        })
        .take(100)
        .collect()
}

#[test]
fn a_6dof_layout_with_electronics_is_measured_through_its_chain_not_1_v_of_noise() {
    let dir = common::tempdir();
    let (path, layout) = layout_file(dir.path(), "b6e.toml", &format!("{B6}{ELECTRONICS}"));
    let poses = poses_clear_of_the_sphere(&layout);
    let poses_path = dir.path().join("p6.csv");
    write_poses6(&poses_path, &poses).unwrap();
    let out = dir.path().join("u.csv");
    emtsim(&[
        "forward",
        "--layout",
        &path,
        "--poses",
        poses_path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let (header, rows) = read_rows(&out);
    assert_eq!(header.len(), 16);
    // The chain's white-noise prediction σ √(2/N) per amplitude.
    let sigma = MeasurementSimulator::new(&layout, CHAIN_NOISE, 1)
        .unwrap()
        .amplitude_sigma_v();
    let model = ForwardModel::new(&layout).unwrap();
    let mut clean = vec![0.0; 16];
    let mut d = Vec::new();
    for (pose, row) in poses.iter().zip(&rows) {
        voltages6(&model, &layout.sensor_coils, pose, &mut clean).unwrap();
        d.extend(row.iter().zip(&clean).map(|(u, c)| u - c));
    }
    // 1600 differences: the sample SD scatters by 1/√(2·1600) = 1.8 % (one standard error), the
    // mean by σ/40.
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!(
        (sd / sigma - 1.0).abs() < 0.08,
        "SD {sd} V against σ {sigma} V"
    );
    assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "mean {mean} V");
    // `accuracy` through the chain: its JSON names the chain's σ, and the errors are those of
    // about −134 dBW (before: 1 V of noise, errors of 1e21 mm).
    let out = emtsim(&["accuracy", "--layout", &path, "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        json["electronics"]["amplitude_sigma_v"].as_f64(),
        Some(sigma)
    );
    assert_eq!(json["noise_dbw"].as_f64(), Some(20.0 * sigma.log10()));
    assert_eq!(json["failed"], 0);
    let mean_mm = json["position_mm"]["mean"].as_f64().unwrap();
    assert!(mean_mm < 0.1, "{mean_mm} mm");
    // The protocol's 6-DOF rotation test measures through the chain too.
    let out = emtsim(&[
        "experiment",
        "protocol",
        "--layout",
        &path,
        "--samples",
        "5",
        "--json",
    ]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let r = &json["rotation6"];
    assert_eq!(r["failed"], 0);
    for k in ["about_z_error_deg", "roll_error_deg"] {
        let max = r[k]["max"].as_f64().unwrap();
        assert!(max < 0.01, "{k}: {max}°");
    }
}

/// Each sensor coil's in-phase and quadrature columns of the 6-DOF `forward --quadrature` with a
/// sphere equal those of the 5-DOF `forward --quadrature` of the same file without its
/// `[[sensor.coil]]` tables at that coil's world position and axis, to 1e-10 relative (the axis
/// goes through its angles; the 5-DOF path is checked against the sphere's closed form in
/// tests/distorters.rs); the metal changes the in-phase part and gives a quadrature one; streamed or read whole, the same
/// bytes. The 6-DOF `accuracy` with the metal is worse than without.
#[test]
fn a_6dof_layout_with_a_distorter_is_measured_with_the_metal() {
    let dir = common::tempdir();
    let (path6, layout) = layout_file(dir.path(), "b6m.toml", &format!("{B6}{SPHERE}"));
    // The 5-DOF file: the same text without the sensor coil tables.
    let five = remove_sensor_coils(&format!("{B6}{SPHERE}"));
    let (path5, _) = layout_file(dir.path(), "b5m.toml", &five);
    let poses = poses_clear_of_the_sphere(&layout);
    let poses6_path = dir.path().join("p6.csv");
    write_poses6(&poses6_path, &poses).unwrap();
    // The coils' world poses as 5-DOF poses, coil 1's rows then coil 2's.
    let poses5: Vec<emtsim::sim::Pose> = layout
        .sensor_coils
        .iter()
        .flat_map(|c| {
            poses.iter().map(move |p| {
                let (x, a) = p.coil_in_world(c);
                let (phi, theta) = (a.y.atan2(a.x), a.z.clamp(-1.0, 1.0).acos());
                emtsim::sim::Pose::new(x, phi, theta)
            })
        })
        .collect();
    let poses5_path = dir.path().join("p5.csv");
    emtsim::sim::csv_io::write_poses(&poses5_path, &poses5).unwrap();
    let (u6, u5) = (dir.path().join("u6.csv"), dir.path().join("u5.csv"));
    for (l, p, u) in [(&path6, &poses6_path, &u6), (&path5, &poses5_path, &u5)] {
        emtsim(&[
            "forward",
            "--layout",
            l,
            "--poses",
            p.to_str().unwrap(),
            "--out",
            u.to_str().unwrap(),
            "--quadrature",
        ]);
    }
    // The whole-file path (a poses file that is not plain) writes the streamed bytes.
    let (not_plain, u6_whole) = (dir.path().join("p6_whole.csv"), dir.path().join("u6w.csv"));
    common::not_plain_copy(&poses6_path, &not_plain);
    emtsim(&[
        "forward",
        "--layout",
        &path6,
        "--poses",
        not_plain.to_str().unwrap(),
        "--out",
        u6_whole.to_str().unwrap(),
        "--quadrature",
    ]);
    assert_eq!(
        std::fs::read(&u6_whole).unwrap(),
        std::fs::read(&u6).unwrap()
    );
    let (header6, rows6) = read_rows(&u6);
    assert_eq!(header6[16], "q1_1_v");
    assert_eq!(header6[31], "q2_8_v");
    let (_, rows5) = read_rows(&u5);
    let model = ForwardModel::new(&layout).unwrap();
    let mut clean = vec![0.0; 16];
    let mut largest_effect: f64 = 0.0;
    for (j, (pose, r6)) in poses.iter().zip(&rows6).enumerate() {
        voltages6(&model, &layout.sensor_coils, pose, &mut clean).unwrap();
        for c in 0..2 {
            let r5 = &rows5[c * poses.len() + j];
            for i in 0..8 {
                for (v6, v5) in [(r6[c * 8 + i], r5[i]), (r6[16 + c * 8 + i], r5[8 + i])] {
                    assert!(
                        (v6 - v5).abs() <= 1e-10 * v5.abs().max(1e-9),
                        "pose {j}, coil {c}, channel {i}: {v6} against {v5}"
                    );
                }
                largest_effect = largest_effect.max((r6[c * 8 + i] - clean[c * 8 + i]).abs());
            }
        }
    }
    let quadrature = rows6
        .iter()
        .flat_map(|r| &r[16..])
        .fold(0.0f64, |m, q| m.max(q.abs()));
    assert!(
        largest_effect > 1e-6 && quadrature > 1e-7,
        "{largest_effect} {quadrature}"
    );
    let mean_error = |path: &str| {
        let out = emtsim(&["accuracy", "--layout", path, "--json"]);
        let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        json["position_mm"]["mean"].as_f64().unwrap()
    };
    let b6 = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");
    let (with, without) = (mean_error(&path6), mean_error(b6));
    assert!(
        with > 2.0 * without,
        "{with} mm with the metal, {without} mm without"
    );
}

/// `text` without its `[[sensor.coil]]` tables, each of which runs to the next blank line.
fn remove_sensor_coils(text: &str) -> String {
    let mut out = String::new();
    let mut skipping = false;
    for line in text.lines() {
        if line.starts_with("[[sensor.coil]]") {
            skipping = true;
        } else if skipping && line.trim().is_empty() {
            skipping = false;
            continue;
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}
