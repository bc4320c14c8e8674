//! Helpers shared by the integration tests.
#![allow(dead_code)]

use emtsim::sim::pose6::Pose6;
use emtsim::sim::{Layout, Pose, TransmitterCoil};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random layout of `n` coils in a 400 mm square at z ∈ [−20, 20] mm with random axes.
pub fn random_layout(seed: u64, n: usize) -> Layout {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let coils = (0..n)
        .map(|_| {
            TransmitterCoil::with_defaults(
                DVec3::new(
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.02..0.02),
                ),
                rng.random_range(-3.2..3.2),
                rng.random_range(0.0..std::f64::consts::PI),
            )
        })
        .collect();
    Layout {
        coils,
        ..Layout::from_rows_mm_deg("random", "", &[])
    }
}

/// A random pose above the plane, 50–450 mm high.
pub fn random_pose(rng: &mut impl Rng) -> Pose {
    Pose::new(
        DVec3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(0.05..0.45),
        ),
        rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        rng.random_range(0.05..3.09),
    )
}

/// A random 6-DOF pose above the plane, 80–450 mm high, with a random roll.
pub fn random_pose6(rng: &mut impl Rng) -> Pose6 {
    Pose6::from_zyz(
        DVec3::new(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(0.08..0.45),
        ),
        rng.random_range(-3.1..3.1),
        rng.random_range(0.05..3.09),
        rng.random_range(-3.1..3.1),
    )
}

/// A copy of a CSV that the streamed readers' fast path refuses (a space after a comma in its
/// last row, which the `csv` crate's path trims): read whole by that path, with the same values.
pub fn not_plain_copy(from: &std::path::Path, to: &std::path::Path) {
    let text = std::fs::read_to_string(from).unwrap();
    let at = text.trim_end().rfind(',').unwrap();
    std::fs::write(to, format!("{}, {}", &text[..at], &text[at + 1..])).unwrap();
}

/// A temporary directory for a test's files.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// Runs `f` on a rayon pool of `threads` threads (the tests that check that results do not
/// depend on the thread count).
pub fn with_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a rayon pool")
        .install(f)
}

/// `base` with its coils at 1000, 1100, … Hz (frequency multiplexing) and a white-noise-only
/// measurement chain of 50 kHz over `window_samples` samples with `density` V/√Hz: each
/// amplitude's σ is `density·√(f_s/N)` (docs/MODEL.md "The measurement chain").
pub fn with_white_chain(mut base: Layout, window_samples: usize, density: f64) -> Layout {
    for (i, c) in base.coils.iter_mut().enumerate() {
        c.frequency_hz = Some(1000.0 + 100.0 * i as f64);
    }
    base.electronics = Some(emtsim::sim::measurement_chain::Electronics {
        sample_rate_hz: 50_000.0,
        window_samples,
        noise_density_v_per_sqrt_hz: density,
        adc_bits: None,
        adc_range_v: None,
        mains_hz: None,
        mains_amplitude_v: 0.0,
    });
    base
}

/// Runs the emtsim binary with `args`, asserts that it succeeded (its stderr in the message) and
/// parses its stdout as one JSON object.
pub fn emtsim_json<S: AsRef<std::ffi::OsStr>>(
    args: impl IntoIterator<Item = S>,
) -> serde_json::Value {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_emtsim"))
        .args(args)
        .output()
        .expect("emtsim runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}
