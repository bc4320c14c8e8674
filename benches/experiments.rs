//! Timings of the experiments: one calibration iteration (726 poses, 8 coils), one Kalman
//! experiment (100 samples: solves, filter, smoother) and one predict + update of the hand-written
//! 10-state filter.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use emtsim::experiments::calibration::{Calibration, CalibrationOptions};
use emtsim::experiments::calibration_experiment::scaled_table2;
use emtsim::experiments::constant_velocity_kalman::{
    ConstantVelocityKalman, Measurement, MeasurementCov, ProcessNoise, State, StateCov,
};
use emtsim::experiments::kalman_experiment::{KalmanConfig, KalmanExperiment};
use emtsim::sim::presets::preset;
use emtsim::sim::{ForwardModel, NoiseModel, TestVolume};
use std::hint::black_box;

fn calibration_iteration(c: &mut Criterion) {
    let nominal = preset("b").unwrap();
    let truth = nominal.shifted(&scaled_table2(10.0));
    let poses = TestVolume::paper().poses;
    let model = ForwardModel::new(&truth).unwrap();
    let measured: Vec<Vec<f64>> = poses
        .iter()
        .map(|p| model.voltages_vec(p).unwrap())
        .collect();
    let cal = Calibration::new(&nominal, &poses, &measured, CalibrationOptions::default()).unwrap();
    c.bench_function("calibration_iteration_726_poses", |b| {
        b.iter_batched(
            || cal.clone(),
            |mut cal| {
                cal.step();
                cal
            },
            BatchSize::SmallInput,
        )
    });
}

fn kalman_run(c: &mut Criterion) {
    let layout = preset("b").unwrap();
    c.bench_function("kalman_run_100_samples", |b| {
        b.iter(|| {
            KalmanExperiment::new(
                &layout,
                NoiseModel::Dbw(-100.0),
                black_box(1),
                KalmanConfig::default(),
            )
            .unwrap()
            .run()
        })
    });
}

fn kalman_predict_update(c: &mut Criterion) {
    let noise = ProcessNoise {
        position_m_s2: 1e-5,
        angle_rad_s2: 1e-4,
    };
    let p0 = StateCov::identity() * 1e-4;
    let r = MeasurementCov::identity() * 1e-6;
    let z = Measurement::new(0.01, 0.02, 0.35, 0.1, 0.2);
    let filter = ConstantVelocityKalman::new(State::zeros(), p0, 1.0, noise).unwrap();
    c.bench_function("kalman_predict_update", |b| {
        b.iter_batched(
            || filter.clone(),
            |mut f| {
                f.predict();
                f.update(black_box(&z), &r).unwrap();
                f
            },
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(
    benches,
    calibration_iteration,
    kalman_run,
    kalman_predict_update
);
criterion_main!(benches);
