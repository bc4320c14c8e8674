//! Benchmarks of the 6-DOF sensor and the OpenIGTLink encoder. Run with
//! `cargo bench --no-default-features --bench sixdof`.
//!
//! - `solve6_near_start`: one 6-DOF solve (two coils × 8 transmitters of `presets/b-6dof.toml`,
//!   dipole, −100 dBW) from the truth, over the paper's 726 poses with their roll;
//!   `solve6_near_start_loop` the same with every transmitter under the `loop` model.
//! - `transform_message_encode`: one TRANSFORM message (header, CRC-64, body).

use criterion::{Criterion, criterion_group, criterion_main};
use emtsim::experiments::sixdof_accuracy::poses6_of;
use emtsim::igtl::TransformMessage;
use emtsim::sim::field_model::FieldModel;
use emtsim::sim::layout_file::load_layout;
use emtsim::sim::pose_solver::SolverOptions;
use emtsim::sim::pose6_solver::{solve6, voltages6};
use emtsim::sim::{ForwardModel, NoiseModel, TestVolume};
use glam::{DMat3, DVec3};
use std::hint::black_box;
use std::path::Path;

fn solve6_near_start(c: &mut Criterion) {
    let layout = load_layout(Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/b-6dof.toml"
    )))
    .unwrap();
    let mut loops = layout.clone();
    for coil in &mut loops.coils {
        coil.model = FieldModel::Loop;
    }
    for (name, layout) in [
        ("solve6_near_start", layout),
        ("solve6_near_start_loop", loops),
    ] {
        let model = ForwardModel::new(&layout).unwrap();
        let coils = layout.sensor_coils.clone();
        let poses = poses6_of(&TestVolume::paper());
        let noise = NoiseModel::Dbw(-100.0);
        let measured: Vec<Vec<f64>> = poses
            .iter()
            .enumerate()
            .map(|(j, p)| {
                let mut u = vec![0.0; 16];
                voltages6(&model, &coils, p, &mut u).unwrap();
                noise.apply_indexed(&mut u, 1, j as u64);
                u
            })
            .collect();
        let options = SolverOptions::for_noise_sigma(noise.sigma_v());
        c.bench_function(name, |b| {
            let mut j = 0;
            b.iter(|| {
                j = (j + 1) % poses.len();
                black_box(solve6(&model, &coils, &measured[j], &poses[j], options).unwrap())
            })
        });
    }
}

fn transform_message_encode(c: &mut Criterion) {
    let m = TransformMessage {
        device: "Sensor".into(),
        t_s: 12.345,
        rotation: DMat3::IDENTITY,
        translation_mm: DVec3::new(1.0, 2.0, 350.0),
    };
    c.bench_function("transform_message_encode", |b| {
        b.iter(|| black_box(black_box(&m).encode().unwrap()))
    });
}

criterion_group!(benches, solve6_near_start, transform_message_encode);
criterion_main!(benches);
