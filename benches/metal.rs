//! Benchmarks of issue 8: the distorted forward model against the undistorted one, a 726-pose
//! accuracy map with two distorters on one core, and the measurement chain at a 5000-sample
//! window, and the window's normals. Run with `cargo bench --no-default-features --bench metal`.

use criterion::{Criterion, criterion_group, criterion_main};
use emtsim::sim::distorted_model::DistortedModel;
use emtsim::sim::distorter::{Distorter, PlaneDistorter, PlaneMaterial, SphereDistorter};
use emtsim::sim::measurement_chain::Electronics;
use emtsim::sim::measurement_simulator::{CHAIN_NOISE, Measured, MeasurementSimulator};
use emtsim::sim::presets::preset;
use emtsim::sim::{AccuracySweep, ForwardModel, Layout, NoiseModel, TestVolume};
use glam::DVec3;
use std::hint::black_box;

fn sphere() -> Distorter {
    Distorter::Sphere(SphereDistorter {
        centre: DVec3::new(0.3, 0.0, 0.3),
        radius_m: 0.02,
        conductivity_s_per_m: 3.5e7,
        relative_permeability: 1.0,
    })
}

fn plane() -> Distorter {
    Distorter::Plane(PlaneDistorter {
        point: DVec3::new(0.0, 0.0, -0.1),
        normal: DVec3::Z,
        material: PlaneMaterial::Conductor,
    })
}

/// A second, smaller sphere on the other side (brass-like conductivity): with [`sphere`] the
/// metal of instruments near the volume, which distorts without defeating the fit (no solve of
/// the paper's 726 poses fails at −100 dBW).
fn second_sphere() -> Distorter {
    Distorter::Sphere(SphereDistorter {
        centre: DVec3::new(-0.2, 0.125, 0.1),
        radius_m: 0.015,
        conductivity_s_per_m: 1.4e6,
        relative_permeability: 1.0,
    })
}

fn layout_with(d: Vec<Distorter>) -> Layout {
    let mut l = preset("b").unwrap();
    l.distorters = d;
    l
}

fn forward(c: &mut Criterion) {
    let poses = TestVolume::paper().poses;
    let plain = ForwardModel::new(&preset("b").unwrap()).unwrap();
    let mut u = vec![0.0; 8];
    let mut q = vec![0.0; 8];
    c.bench_function("forward_undistorted_8ch", |b| {
        let mut j = 0;
        b.iter(|| {
            j = (j + 1) % poses.len();
            plain.voltages(black_box(&poses[j]), &mut u).unwrap();
            black_box(&u);
        })
    });
    for (name, d) in [
        ("forward_sphere_8ch", vec![sphere()]),
        ("forward_plane_8ch", vec![plane()]),
        ("forward_sphere_plane_8ch", vec![sphere(), plane()]),
    ] {
        let model = DistortedModel::new(&layout_with(d)).unwrap();
        c.bench_function(name, |b| {
            let mut j = 0;
            b.iter(|| {
                j = (j + 1) % poses.len();
                let p = &poses[j];
                model
                    .voltages_at(black_box(p.position), p.axis(), &mut u, &mut q)
                    .unwrap();
                black_box((&u, &q));
            })
        });
    }
}

fn map_two_distorters(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for (name, d) in [
        ("map_726_undistorted_1core", vec![]),
        ("map_726_two_spheres_1core", vec![sphere(), second_sphere()]),
        // A perfect conductor 100 mm under the coils: the fit fails at 725 of the 726 poses and
        // each tries all of its retry starts (the worst case, README "Speed").
        ("map_726_two_distorters_1core", vec![sphere(), plane()]),
    ] {
        let sweep = AccuracySweep::new(
            &layout_with(d),
            TestVolume::paper(),
            NoiseModel::Dbw(-100.0),
            1,
        )
        .unwrap();
        c.bench_function(name, |b| {
            b.iter(|| pool.install(|| black_box(sweep.run().unwrap())))
        });
    }
}

fn chain(c: &mut Criterion) {
    let mut l = preset("b").unwrap();
    for (i, coil) in l.coils.iter_mut().enumerate() {
        coil.frequency_hz = Some(1000.0 + 100.0 * i as f64);
    }
    let base = Electronics {
        sample_rate_hz: 100_000.0,
        window_samples: 5000,
        noise_density_v_per_sqrt_hz: 4.5e-8,
        adc_bits: None,
        adc_range_v: None,
        mains_hz: None,
        mains_amplitude_v: 0.0,
    };
    let pose = emtsim::sim::Pose::from_mm_deg(0.0, 0.0, 200.0, 10.0, 60.0);
    for (name, e) in [
        // Without an ADC the chain takes its linear path (measurement_chain.rs).
        ("chain_5000_white", base.clone()),
        (
            "chain_5000_white_mains",
            Electronics {
                mains_hz: Some(50.0),
                mains_amplitude_v: 1e-4,
                ..base.clone()
            },
        ),
        // A 24-bit ADC over ±2 V (the sigma-delta converters of trackers): one step is 0.24 µV,
        // far below the 10 µV of white noise per sample, so the quantiser is dithered and the
        // fast path draws the fit directly.
        (
            "chain_5000_adc24_dithered_mains",
            Electronics {
                adc_bits: Some(24),
                adc_range_v: Some(2.0),
                mains_hz: Some(50.0),
                mains_amplitude_v: 1e-4,
                ..base.clone()
            },
        ),
        // 16 bits over ±2 V: a step is 61 µV, six times the noise: not dithered, every window is
        // sampled.
        (
            "chain_5000_adc16_mains",
            Electronics {
                adc_bits: Some(16),
                adc_range_v: Some(2.0),
                mains_hz: Some(50.0),
                mains_amplitude_v: 1e-4,
                ..base.clone()
            },
        ),
    ] {
        l.electronics = Some(e);
        let sim = MeasurementSimulator::new(&l, CHAIN_NOISE, 1).unwrap();
        let mut m = Measured::zeros(8);
        c.bench_function(name, |b| {
            let mut k = 0u64;
            b.iter(|| {
                k += 1;
                sim.measure(black_box(&pose), k, &mut m).unwrap();
                black_box(&m);
            })
        });
    }
    // The same 16-bit window with the coils in neighbouring bins of the window (1000, 1020, …,
    // 1140 Hz: 50, 51, … 57 cycles), which repeat together only after the whole window: the
    // block path (src/sim/chain_window.rs), not the periodic one.
    for (i, coil) in l.coils.iter_mut().enumerate() {
        coil.frequency_hz = Some(1000.0 + 20.0 * i as f64);
    }
    l.electronics = Some(Electronics {
        adc_bits: Some(16),
        adc_range_v: Some(2.0),
        mains_hz: Some(50.0),
        mains_amplitude_v: 1e-4,
        ..base.clone()
    });
    let sim = MeasurementSimulator::new(&l, CHAIN_NOISE, 1).unwrap();
    let mut m = Measured::zeros(8);
    c.bench_function("chain_5000_adc16_mains_adjacent_bins", |b| {
        let mut k = 0u64;
        b.iter(|| {
            k += 1;
            sim.measure(black_box(&pose), k, &mut m).unwrap();
            black_box(&m);
        })
    });
}

/// The chain's 5000 normals a window: the hand-written ziggurat over one bulk fill
/// (src/sim/ziggurat.rs) beside `rand_distr::StandardNormal` drawn one at a time, from the same
/// generator.
fn normals(c: &mut Criterion) {
    use emtsim::sim::ziggurat::Ziggurat;
    use rand_distr::{Distribution, StandardNormal};
    let mut g = c.benchmark_group("normals_5000");
    let mut out = vec![0.0; 5000];
    let mut words = Vec::new();
    let mut rng = NoiseModel::stream(1, 2);
    g.bench_function("ziggurat_bulk", |b| {
        b.iter(|| {
            Ziggurat::tables().fill(&mut rng, &mut words, &mut out);
            black_box(&out);
        })
    });
    g.bench_function("rand_distr", |b| {
        b.iter(|| {
            for z in out.iter_mut() {
                *z = StandardNormal.sample(&mut rng);
            }
            black_box(&out);
        })
    });
    g.bench_function("ziggurat_xoshiro_lanes", |b| {
        use emtsim::sim::xoshiro_lanes::XoshiroLanes;
        words.resize(out.len(), 0);
        b.iter(|| {
            XoshiroLanes::from_rng(&mut rng).fill(&mut words);
            Ziggurat::tables().fill_from_words(&mut rng, &words, &mut out);
            black_box(&out);
        })
    });
    g.finish();
}

/// The 5000 words of a window's normals: from the pose's ChaCha8 stream in one bulk fill, from
/// rand's `SmallRng` (xoshiro256++ one word at a time) seeded from it, and from eight xoshiro256++
/// lanes seeded from it (src/sim/xoshiro_lanes.rs, what the chain uses).
fn window_words(c: &mut Criterion) {
    use emtsim::sim::xoshiro_lanes::XoshiroLanes;
    use rand::{Rng, SeedableRng, rngs::SmallRng};
    let mut g = c.benchmark_group("window_words_5000");
    let mut words = vec![0u64; 5000];
    let mut rng = NoiseModel::stream(1, 2);
    g.bench_function("chacha8", |b| {
        b.iter(|| {
            rng.fill(&mut words[..]);
            black_box(&words);
        })
    });
    g.bench_function("small_rng", |b| {
        b.iter(|| {
            let mut small = SmallRng::from_rng(&mut rng);
            small.fill(&mut words[..]);
            black_box(&words);
        })
    });
    g.bench_function("xoshiro_lanes", |b| {
        b.iter(|| {
            XoshiroLanes::from_rng(&mut rng).fill(&mut words);
            black_box(&words);
        })
    });
    g.finish();
}

criterion_group!(
    benches,
    forward,
    map_two_distorters,
    chain,
    normals,
    window_words
);
criterion_main!(benches);
