//! Benchmarks of the layout optimisation and the Cramér–Rao maps (issue 3): one F1 and one F2
//! evaluation (full and with only one coil's channel recomputed, the optimiser's reuse), one
//! optimiser poll iteration for each objective, and the CRLB over the 726 test poses.
//!
//! `cargo bench --no-default-features --bench optimizer`

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use emtsim::experiments::crlb::crlb_map;
use emtsim::experiments::layout_constraints::Region;
use emtsim::experiments::layout_objective::{Objective, ObjectiveEvaluator};
use emtsim::experiments::layout_optimizer::{
    LayoutOptimizer, OptimizerOptions, layout_from_shifts,
};
use emtsim::sim::presets::preset;
use emtsim::sim::{NoiseModel, TestVolume};
use std::hint::black_box;
use std::time::Duration;

fn objectives(c: &mut Criterion) {
    let b = preset("b").unwrap();
    let mut x = vec![0.0; 40];
    x[12] = 3.0; // coil 3 up by 3 mm
    let moved = layout_from_shifts(&b, &x);
    let mut g = c.benchmark_group("objective");
    g.sample_size(20);
    for (objective, name) in [
        (Objective::MaxVoltage, "f1"),
        (Objective::MinRmse, "f2"),
        (Objective::ExpectedRmse, "expected_rmse"),
    ] {
        let ev = ObjectiveEvaluator::new(objective, 8, 1, NoiseModel::Dbw(-100.0));
        let centre = ev.cache(&b).unwrap();
        g.bench_function(format!("{name}_full"), |bench| {
            bench.iter(|| black_box(ev.value(black_box(&moved)).unwrap()))
        });
        g.bench_function(format!("{name}_moved_coil"), |bench| {
            bench.iter(|| {
                black_box(
                    ev.value_with_moved_coil(black_box(&moved), &centre, 2)
                        .unwrap(),
                )
            })
        });
    }
    g.finish();
}

fn poll_steps(c: &mut Criterion) {
    let b = preset("b").unwrap();
    let mut g = c.benchmark_group("optimizer_step");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for (objective, name) in [
        (Objective::MaxVoltage, "f1_box"),
        (Objective::MinRmse, "f2_box"),
    ] {
        let options = OptimizerOptions::for_objective(objective);
        g.bench_function(name, |bench| {
            bench.iter_batched(
                || LayoutOptimizer::new(&b, objective, Region::Box, options).unwrap(),
                |mut opt| {
                    black_box(opt.step());
                    opt
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

fn crlb(c: &mut Criterion) {
    let b = preset("b").unwrap();
    let poses = TestVolume::paper().poses;
    c.bench_function("crlb_726", |bench| {
        bench.iter(|| black_box(crlb_map(&b, &poses, NoiseModel::Dbw(-100.0)).unwrap()))
    });
}

criterion_group!(benches, objectives, poll_steps, crlb);
criterion_main!(benches);
