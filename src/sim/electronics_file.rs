//! The `[electronics]` table of the layout TOML format (README "Measurement chain"):
//!
//! ```toml
//! [electronics]
//! sample_rate_hz = 100000.0
//! window_samples = 5000               # update rate = sample_rate_hz / window_samples (FDM)
//! noise_density_v_per_sqrt_hz = 4.5e-8
//! adc_bits = 16                       # optional, with adc_range_v
//! adc_range_v = 1.0
//! mains_hz = 50.0                     # optional, with mains_amplitude_v
//! mains_amplitude_v = 1e-4
//! ```

use super::measurement_chain::Electronics;
use serde::{Deserialize, Serialize};

/// The serde form of [`Electronics`].
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ElectronicsDoc {
    sample_rate_hz: f64,
    window_samples: usize,
    noise_density_v_per_sqrt_hz: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    adc_bits: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    adc_range_v: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    mains_hz: Option<f64>,
    #[serde(default, skip_serializing_if = "is_zero")]
    mains_amplitude_v: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl From<&ElectronicsDoc> for Electronics {
    fn from(d: &ElectronicsDoc) -> Self {
        Electronics {
            sample_rate_hz: d.sample_rate_hz,
            window_samples: d.window_samples,
            noise_density_v_per_sqrt_hz: d.noise_density_v_per_sqrt_hz,
            adc_bits: d.adc_bits,
            adc_range_v: d.adc_range_v,
            mains_hz: d.mains_hz,
            mains_amplitude_v: d.mains_amplitude_v,
        }
    }
}

impl From<&Electronics> for ElectronicsDoc {
    fn from(e: &Electronics) -> Self {
        ElectronicsDoc {
            sample_rate_hz: e.sample_rate_hz,
            window_samples: e.window_samples,
            noise_density_v_per_sqrt_hz: e.noise_density_v_per_sqrt_hz,
            adc_bits: e.adc_bits,
            adc_range_v: e.adc_range_v,
            mains_hz: e.mains_hz,
            mains_amplitude_v: e.mains_amplitude_v,
        }
    }
}
