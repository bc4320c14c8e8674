//! Additive white Gaussian noise on the channel voltages (docs/MODEL.md "Noise").
//!
//! A level of L dBW is a power of 10^(L/10) W into 1 Ω, so σ = √(10^(L/10)) V; −100 dBW gives
//! σ = 10 µV. Every pose draws from its own stream (ChaCha8, stream = pose index) so a sweep gives
//! identical results for a given seed whatever the number of threads.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The noise added to each channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NoiseModel {
    /// Noise-free voltages.
    None,
    /// White Gaussian noise at a power level in dBW (into 1 Ω).
    Dbw(f64),
}

impl NoiseModel {
    /// `Some(dBW)` or `None` for no noise (the JSON `noise_dbw` field).
    pub fn from_dbw(level: Option<f64>) -> Self {
        level.map_or(NoiseModel::None, NoiseModel::Dbw)
    }

    /// The level in dBW, or `None` for no noise.
    pub fn dbw(&self) -> Option<f64> {
        match self {
            NoiseModel::None => None,
            NoiseModel::Dbw(l) => Some(*l),
        }
    }

    /// Standard deviation σ = 10^(L/20) V per channel (0 for no noise).
    pub fn sigma_v(&self) -> f64 {
        match self {
            NoiseModel::None => 0.0,
            NoiseModel::Dbw(l) => 10f64.powf(l / 20.0),
        }
    }

    /// The random stream of pose `index` for `seed`.
    pub fn stream(seed: u64, index: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index);
        rng
    }

    /// Adds noise to `voltages` in place, drawing from `rng`.
    pub fn apply(&self, voltages: &mut [f64], rng: &mut impl rand::Rng) {
        let sigma = self.sigma_v();
        if sigma == 0.0 {
            return;
        }
        for u in voltages {
            let z: f64 = StandardNormal.sample(rng);
            *u += sigma * z;
        }
    }

    /// Adds the noise of pose `index` under `seed` to `voltages`.
    pub fn apply_indexed(&self, voltages: &mut [f64], seed: u64, index: u64) {
        if self.sigma_v() > 0.0 {
            self.apply(voltages, &mut Self::stream(seed, index));
        }
    }
}
