//! Analytic Jacobians against central finite differences (property tests).

mod common;

use emtsim::sim::{ForwardModel, Pose};
use glam::DVec3;
use proptest::prelude::*;
use rand::SeedableRng;

fn fd_pose_jacobian(model: &ForwardModel, pose: &Pose) -> Vec<[f64; 5]> {
    let n = model.n_coils();
    let mut jac = vec![[0.0; 5]; n];
    let steps = [1e-6, 1e-6, 1e-6, 1e-6, 1e-6];
    for k in 0..5 {
        let shift = |s: f64| {
            let mut p = *pose;
            match k {
                0 => p.position.x += s,
                1 => p.position.y += s,
                2 => p.position.z += s,
                3 => p.phi += s,
                _ => p.theta += s,
            }
            model.voltages_vec(&p).unwrap()
        };
        let (plus, minus) = (shift(steps[k]), shift(-steps[k]));
        for i in 0..n {
            jac[i][k] = (plus[i] - minus[i]) / (2.0 * steps[k]);
        }
    }
    jac
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn pose_jacobian_matches_finite_differences(layout_seed in 0u64..1000, pose_seed in 0u64..1000, n in 5usize..10) {
        let layout = common::random_layout(layout_seed, n);
        let model = ForwardModel::new(&layout).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(pose_seed);
        let pose = common::random_pose(&mut rng);
        let mut u = vec![0.0; n];
        let mut jac = vec![[0.0; 5]; n];
        model.jacobian(&pose, &mut u, &mut jac).unwrap();
        let fd = fd_pose_jacobian(&model, &pose);
        for i in 0..n {
            let scale = jac[i].iter().chain(&fd[i]).fold(0.0f64, |a, v| a.max(v.abs())).max(1e-12);
            for k in 0..5 {
                prop_assert!((jac[i][k] - fd[i][k]).abs() <= 1e-6 * scale,
                    "channel {i} column {k}: analytic {} vs fd {}", jac[i][k], fd[i][k]);
            }
        }
    }

    #[test]
    fn coil_parameter_gradient_matches_finite_differences(layout_seed in 0u64..1000, pose_seed in 0u64..1000) {
        let layout = common::random_layout(layout_seed, 6);
        let model = ForwardModel::new(&layout).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(pose_seed);
        let pose = common::random_pose(&mut rng);
        let coil = (pose_seed % 6) as usize;
        let (u, grad) = model.coil_parameter_gradient(coil, pose.position, pose.axis()).unwrap();
        prop_assert!((u - model.voltages_vec(&pose).unwrap()[coil]).abs() < 1e-15);
        let h = 1e-6;
        for k in 0..5 {
            let shifted = |s: f64| {
                let mut shifts = vec![[0.0; 5]; 6];
                shifts[coil][k] = s;
                ForwardModel::new(&layout.shifted(&shifts)).unwrap().voltages_vec(&pose).unwrap()[coil]
            };
            let fd = (shifted(h) - shifted(-h)) / (2.0 * h);
            let scale = grad.iter().fold(fd.abs(), |a, v| a.max(v.abs())).max(1e-12);
            prop_assert!((grad[k] - fd).abs() <= 1e-6 * scale, "param {k}: {} vs {fd}", grad[k]);
        }
    }
}

#[test]
fn phi_column_vanishes_on_the_pole() {
    let model = ForwardModel::new(&common::random_layout(3, 8)).unwrap();
    let pose = Pose::new(DVec3::new(0.0, 0.1, 0.3), 0.7, 0.0);
    let mut u = vec![0.0; 8];
    let mut jac = vec![[0.0; 5]; 8];
    model.jacobian(&pose, &mut u, &mut jac).unwrap();
    assert!(jac.iter().all(|row| row[3] == 0.0));
}
