//! Benchmarks of the core (issue "The simulation core"): field evaluation, one solve, one
//! 726-pose sweep (per pose and summary only), `solve` without --init, CSV formatting and parsing,
//! table3. Run with `cargo bench --no-default-features --bench core`.

use criterion::{Criterion, criterion_group, criterion_main};
use emtsim::sim::csv_fast_path::{format_rows, parse_numeric};
use emtsim::sim::csv_io::POSES_HEADER;
use emtsim::sim::float_format::push_f64;
use emtsim::sim::global_search::GlobalSearch;
use emtsim::sim::pose_solver::{SolverOptions, solve_with_retries};
use emtsim::sim::presets::{preset, preset_ids};
use emtsim::sim::test_volume::GridSpec;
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
                solve_with_retries(sweep.model(), &measured[j], &sweep.pose(j), sweep.options)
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

/// The streamed sweep (summary only) against `sweep_726` (issue 12 goal 2).
fn sweep_726_summary(c: &mut Criterion) {
    let sweep = AccuracySweep::new(
        &preset("b").unwrap(),
        TestVolume::paper(),
        NoiseModel::Dbw(-100.0),
        1,
    )
    .unwrap();
    c.bench_function("accuracy_sweep_726_layout_b_summary", |b| {
        b.iter(|| black_box(sweep.run_summary_with_progress(|_, _| true).unwrap()))
    });
}

/// `solve` without --init at -100 dBW: one pose, the lattices prepared once (goal 4).
fn search_solve(c: &mut Criterion) {
    let sweep = AccuracySweep::new(
        &preset("b").unwrap(),
        TestVolume::paper(),
        NoiseModel::Dbw(-100.0),
        1,
    )
    .unwrap();
    let measured: Vec<Vec<f64>> = (0..726).map(|j| sweep.measured(j).unwrap()).collect();
    let search = GlobalSearch::default();
    let prepared = search.prepare(sweep.model());
    let mut g = c.benchmark_group("search");
    g.sample_size(20);
    g.bench_function("solve_without_init_layout_b_minus100dbw", |b| {
        let mut j = 0;
        b.iter(|| {
            j = (j + 37) % 726;
            black_box(
                prepared
                    .solve(&measured[j], SolverOptions::default())
                    .unwrap(),
            )
        })
    });
    g.finish();
}

/// CSV formatting and parsing of 10^5 rows (goal 3): the fast paths of `sim::csv_io`.
fn csv(c: &mut Criterion) {
    let model = ForwardModel::new(&preset("b").unwrap()).unwrap();
    let poses = TestVolume::grid_with_sweep(
        "bench",
        GridSpec::from_ranges(
            [-250.0, -250.0, 50.0],
            [245.0, 245.0, 95.0],
            [5.0, 5.0, 5.0],
        )
        .unwrap(),
    )
    .poses;
    let mut volts = vec![0.0; poses.len() * 8];
    for (u, p) in volts.chunks_mut(8).zip(&poses) {
        model.voltages(p, u).unwrap();
    }
    let mut g = c.benchmark_group("csv");
    g.sample_size(20);
    g.bench_function("format_1e5x8_voltages", |b| {
        b.iter(|| {
            black_box(format_rows(volts.len() / 8, |j, buf| {
                for v in &volts[j * 8..(j + 1) * 8] {
                    push_f64(buf, *v);
                    buf.push(b',');
                }
            }))
        })
    });
    let mut text = String::from("x_mm,y_mm,z_mm,phi_deg,theta_deg\n");
    for p in &poses {
        let [a, b, c, d, e] = p.to_mm_deg();
        text += &format!("{a},{b},{c},{d},{e}\n");
    }
    let header: Vec<String> = POSES_HEADER.iter().map(|s| s.to_string()).collect();
    g.bench_function("parse_1e5x5_poses", |b| {
        b.iter(|| black_box(parse_numeric(text.as_bytes(), &header).unwrap()))
    });
    // Poses of full precision (17 significant digits, as random poses are written): the same
    // grid moved by an irrational fraction of a millimetre and a degree.
    let mut full = String::from("x_mm,y_mm,z_mm,phi_deg,theta_deg\n");
    for (j, p) in poses.iter().enumerate() {
        let s = (j as f64 * 0.7).sin() * std::f64::consts::FRAC_1_SQRT_2;
        let [a, b, c, d, e] = p.to_mm_deg().map(|v| v + s);
        full += &format!("{a},{b},{c},{d},{e}\n");
    }
    g.bench_function("parse_1e5x5_full_precision_poses", |b| {
        b.iter(|| black_box(parse_numeric(full.as_bytes(), &header).unwrap()))
    });
    g.finish();
}

criterion_group!(
    benches,
    field_evaluation,
    one_solve,
    sweep_726,
    sweep_726_summary,
    search_solve,
    csv,
    table3
);
criterion_main!(benches);
