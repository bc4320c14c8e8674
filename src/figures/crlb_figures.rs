//! The figures of the accuracy bounds: per-layer maps of the Cramér–Rao lower bound on the
//! position and axis standard deviations, and the measured errors against the bound.

use super::accuracy_figures::{layer_grids, mean_caption, short};
use super::figure_style::series_colour;
use super::heatmap::LayerMaps;
use super::line_chart::{LineChart, Series, SeriesStyle};
use crate::sim::test_volume::GridSpec;

/// Per-layer maps of the position standard deviation bound (mm) and the axis standard deviation
/// bound (degrees). `bounds[j]` belongs to grid point j; `None` (singular Fisher information) is
/// drawn grey.
pub fn crlb_maps(grid: &GridSpec, bounds: &[Option<(f64, f64)>], what: &str) -> [LayerMaps; 2] {
    let pos: Vec<f64> = bounds.iter().map(|b| b.map_or(f64::NAN, |b| b.0)).collect();
    let axis: Vec<f64> = bounds.iter().map(|b| b.map_or(f64::NAN, |b| b.1)).collect();
    [
        LayerMaps::new(
            format!("CRLB of the position per layer — {what}"),
            "position std bound (mm)",
            layer_grids(grid, &pos, mean_caption("mm")),
        ),
        LayerMaps::new(
            format!("CRLB of the sensor axis per layer — {what}"),
            "axis std bound (°)",
            layer_grids(grid, &axis, mean_caption("°")),
        ),
    ]
}

/// The measured position error of each pose against its CRLB position std (both mm, log–log),
/// with the line error = bound: for an efficient estimator the points scatter around it.
pub fn error_against_bound(errors_mm: &[f64], bounds_mm: &[Option<f64>], what: &str) -> LineChart {
    let pts: Vec<(f64, f64)> = errors_mm
        .iter()
        .zip(bounds_mm)
        .filter_map(|(&e, b)| b.filter(|&b| b > 0.0 && e > 0.0).map(|b| (b, e)))
        .collect();
    let (lo, hi) = super::finite_range(pts.iter().map(|p| p.0)).unwrap_or((0.1, 10.0));
    let line = vec![(lo, lo), (hi, hi)];
    let ratio: Vec<f64> = pts.iter().map(|p| p.1 / p.0).collect();
    let rms_ratio = (ratio.iter().map(|r| r * r).sum::<f64>() / ratio.len().max(1) as f64).sqrt();
    let mut c = LineChart::new(
        format!("Position error against its Cramér–Rao bound — {what}"),
        "position std bound (mm)",
        "position error (mm)",
    )
    .log_x()
    .log_y()
    .with(
        Series::line(format!("poses (RMS error/bound {})", short(rms_ratio)), pts)
            .styled(SeriesStyle::Points)
            .coloured(series_colour(2)),
    )
    .with(
        Series::line("error = bound", line)
            .styled(SeriesStyle::Dashed)
            .coloured(series_colour(0)),
    );
    c.marker_px = Some(3);
    c
}
