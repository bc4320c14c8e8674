//! Benchmarks of the core (issue "The simulation core"): field evaluation, one solve, one
//! 726-pose sweep, table3. Run with `cargo bench --no-default-features --bench core`.

use criterion::{Criterion, criterion_group, criterion_main};
use emtsim::sim::pose_solver::solve_with_retries;
use emtsim::sim::presets::{preset, preset_ids};
use emtsim::sim::{AccuracySweep, ForwardModel, NoiseModel, TestVolume};
use std::hint::black_box;

fn field_evaluation(c: &mut Criterion) {
    let model = ForwardModel::new(&preset("b").unwrap()).unwrap();
    let poses = TestVolume::paper().poses;
    let mut u = vec![0.0; 8];
    c.bench_function("voltages_8_channels", |b| {
        let mut j = 0;
        b.iter(|| {
            j = (j + 1) % poses.len();
            model.voltages(black_box(&poses[j]), &mut u).unwrap();
            black_box(&u);
        })
    });
}

fn one_solve(c: &mut Criterion) {
    let sweep = AccuracySweep::new(
        &preset("b").unwrap(),
        TestVolume::paper(),
        NoiseModel::Dbw(-100.0),
        1,
    )
    .unwrap();
    let measured: Vec<Vec<f64>> = (0..726).map(|j| sweep.measured(j).unwrap()).collect();
    c.bench_function("solve_layout_b_minus100dbw", |b| {
        let mut j = 0;
        b.iter(|| {
            j = (j + 1) % 726;
            black_box(
                solve_with_retries(
                    sweep.model(),
                    &measured[j],
                    &sweep.volume.poses[j],
                    sweep.options,
                )
                .unwrap(),
            )
        })
    });
}

fn sweep_726(c: &mut Criterion) {
    let sweep = AccuracySweep::new(
        &preset("b").unwrap(),
        TestVolume::paper(),
        NoiseModel::Dbw(-100.0),
        1,
    )
    .unwrap();
    c.bench_function("accuracy_sweep_726_layout_b", |b| {
        b.iter(|| black_box(sweep.run().unwrap()))
    });
}

fn table3(c: &mut Criterion) {
    c.bench_function("table3_5808_solves", |b| {
        b.iter(|| {
            for id in preset_ids() {
                let s = AccuracySweep::new(
                    &preset(id).unwrap(),
                    TestVolume::paper(),
                    NoiseModel::Dbw(-100.0),
                    1,
                )
                .unwrap();
                black_box(s.run().unwrap());
            }
        })
    });
}

criterion_group!(benches, field_evaluation, one_solve, sweep_726, table3);
criterion_main!(benches);
