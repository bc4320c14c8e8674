//! Figures of the field models: what the dipole model costs per z layer
//! (`emtsim experiment model-mismatch`, report section "Field model").

use super::line_chart::{LineChart, Series, SeriesStyle};
use crate::experiments::model_mismatch::LayerError;

/// Mean and 95th percentile of the position error per layer against z (mm): the error of solving
/// `truth`'s voltages with the model under test, noise-free.
pub fn model_error_by_layer(layers: &[LayerError], what: &str) -> LineChart {
    let pts = |f: fn(&LayerError) -> f64| -> Vec<(f64, f64)> {
        layers.iter().map(|l| (l.z_mm, f(l))).collect()
    };
    LineChart::new(
        format!("Model error by distance — {what}"),
        "z of the layer (mm)",
        "position error (mm)",
    )
    .with(Series::line("mean", pts(|l| l.mean_mm)).styled(SeriesStyle::LineAndPoints))
    .with(Series::line("95th percentile", pts(|l| l.p95_mm)).styled(SeriesStyle::LineAndPoints))
}
