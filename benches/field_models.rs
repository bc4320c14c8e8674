//! Benchmarks of the field models (README "Field models", "Speed"): one coil-point of each model,
//! the 8-channel derivatives, one solve from a near start, and the 726-pose map on one core; and
//! the exact references of the fast paths (the loop's dual numbers, the spiral's segment sum).
//! Run with `cargo bench --no-default-features --bench field_models`.

use criterion::{Criterion, criterion_group, criterion_main};
use emtsim::sim::coil_field::CoilField;
use emtsim::sim::field_model::FieldModel;
use emtsim::sim::forward_model::ChannelDerivatives;
use emtsim::sim::loop_field::LoopFilament;
use emtsim::sim::pose_solver::{SolverOptions, solve};
use emtsim::sim::presets::preset;
use emtsim::sim::spiral::{polyline_field, polyline_field_and_gradient, spiral_vertices};
use emtsim::sim::{AccuracySweep, ForwardModel, Layout, NoiseModel, Pose, TestVolume};
use glam::DVec3;
use std::hint::black_box;

fn layouts() -> Vec<(&'static str, Layout)> {
    let b = preset("b").unwrap();
    vec![
        ("dipole", b.clone()),
        ("loop", b.with_model(FieldModel::Loop)),
        ("solenoid", b.with_model(FieldModel::Solenoid)),
        ("spiral", preset("anser").unwrap()),
    ]
}

fn points() -> Vec<DVec3> {
    TestVolume::paper()
        .poses
        .iter()
        .map(|p| p.position)
        .collect()
}

fn coil_point(c: &mut Criterion) {
    let pts = points();
    let filament = LoopFilament {
        radius_m: 0.015,
        current_a: 136.7,
    };
    c.bench_function("loop_field_one_point", |b| {
        let mut j = 0;
        b.iter(|| {
            j = (j + 1) % pts.len();
            black_box(filament.field(black_box(pts[j])))
        })
    });
    c.bench_function("loop_field_and_gradient_one_point", |b| {
        let mut j = 0;
        b.iter(|| {
            j = (j + 1) % pts.len();
            black_box(filament.field_and_gradient(black_box(pts[j])))
        })
    });
    c.bench_function("loop_field_and_gradient_dual_one_point", |b| {
        let mut j = 0;
        b.iter(|| {
            j = (j + 1) % pts.len();
            black_box(filament.field_and_gradient_dual(black_box(pts[j])))
        })
    });
    // The spiral's exact segment sum (the reference of its quadrature), coil 1 of `anser` in its
    // own frame at the same distances.
    let anser = preset("anser").unwrap();
    let c0 = &anser.coils[0];
    let vertices = spiral_vertices(&c0.geometry);
    let local: Vec<DVec3> = pts.iter().map(|&p| p - c0.position).collect();
    c.bench_function("spiral_exact_sum_one_point", |b| {
        let mut j = 0;
        b.iter(|| {
            j = (j + 1) % local.len();
            black_box(polyline_field(&vertices, 1.0, black_box(local[j])))
        })
    });
    c.bench_function("spiral_exact_sum_and_gradient_one_point", |b| {
        let mut j = 0;
        b.iter(|| {
            j = (j + 1) % local.len();
            black_box(polyline_field_and_gradient(
                &vertices,
                1.0,
                black_box(local[j]),
            ))
        })
    });
    for (name, layout) in layouts() {
        let field = CoilField::new(&layout.coils[0]);
        c.bench_function(&format!("coil_field_{name}_one_point"), |b| {
            let mut j = 0;
            b.iter(|| {
                j = (j + 1) % pts.len();
                black_box(field.field(black_box(pts[j])))
            })
        });
        c.bench_function(&format!("coil_field_and_gradient_{name}_one_point"), |b| {
            let mut j = 0;
            b.iter(|| {
                j = (j + 1) % pts.len();
                black_box(field.field_and_gradient(black_box(pts[j])))
            })
        });
    }
}

fn derivatives_and_solve(c: &mut Criterion) {
    let poses = TestVolume::paper().poses;
    for (name, layout) in layouts() {
        let model = ForwardModel::new(&layout).unwrap();
        let mut u = vec![0.0; model.n_coils()];
        // The voltages of all channels at one pose: the per-coil-point cost of a model is this
        // over the 8 channels.
        c.bench_function(&format!("voltages_8_channels_{name}"), |b| {
            let mut j = 0;
            b.iter(|| {
                j = (j + 1) % poses.len();
                model
                    .voltages_at(poses[j].position, poses[j].axis(), &mut u)
                    .unwrap();
                black_box(&u);
            })
        });
        let mut d = vec![ChannelDerivatives::default(); model.n_coils()];
        c.bench_function(&format!("derivatives_8_channels_{name}"), |b| {
            let mut j = 0;
            b.iter(|| {
                j = (j + 1) % poses.len();
                model
                    .derivatives_at(poses[j].position, poses[j].axis(), &mut d)
                    .unwrap();
                black_box(&d);
            })
        });
        let measured: Vec<Vec<f64>> = poses
            .iter()
            .map(|p| model.voltages_vec(p).unwrap())
            .collect();
        let starts: Vec<Pose> = poses
            .iter()
            .map(|p| {
                Pose::new(
                    p.position + DVec3::new(0.002, -0.002, 0.002),
                    p.phi + 0.02,
                    p.theta - 0.02,
                )
            })
            .collect();
        let options = SolverOptions::for_noise_sigma(1e-5);
        c.bench_function(&format!("solve_near_start_{name}"), |b| {
            let mut j = 0;
            b.iter(|| {
                j = (j + 1) % poses.len();
                black_box(solve(&model, &measured[j], &starts[j], options).unwrap())
            })
        });
    }
}

fn map_726_one_core(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut group = c.benchmark_group("map_726_one_core");
    group.sample_size(10);
    for (name, layout) in layouts() {
        let sweep =
            AccuracySweep::new(&layout, TestVolume::paper(), NoiseModel::Dbw(-100.0), 1).unwrap();
        group.bench_function(name, |b| {
            b.iter(|| pool.install(|| black_box(sweep.run().unwrap())))
        });
    }
    group.finish();
}

criterion_group!(benches, coil_point, derivatives_and_solve, map_726_one_core);
criterion_main!(benches);
