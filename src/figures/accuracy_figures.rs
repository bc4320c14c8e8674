//! The figures of an accuracy sweep (paper section 3.2, Figs. 5 and 6): per-layer maps of the
//! position and axis-angle errors, error histograms, and the errors along the pose index.

use super::heatmap::{LayerGrid, LayerMaps};
use super::histogram::{Histogram, HistogramSeries, Marker};
use super::line_chart::{LineChart, Series, SeriesStyle};

use crate::sim::test_volume::GridSpec;
use crate::sim::{PoseResult, Stats};

/// The x–y layers of `grid` with `values` (one per grid point, in grid order: x fastest, then y,
/// then z). Panels are captioned `z = … mm` followed by `caption(values of the layer)`.
pub fn layer_grids(
    grid: &GridSpec,
    values: &[f64],
    caption: impl Fn(&[f64]) -> String,
) -> Vec<LayerGrid> {
    let [nx, ny, nz] = grid.count;
    let axis = |a: usize, n: usize| {
        (0..n)
            .map(|i| grid.min_mm[a] + grid.step_mm[a] * i as f64)
            .collect::<Vec<_>>()
    };
    let (xs, ys) = (axis(0, nx), axis(1, ny));
    (0..nz)
        .map(|iz| {
            let layer: Vec<f64> = (0..nx * ny)
                .map(|k| values.get(iz * nx * ny + k).copied().unwrap_or(f64::NAN))
                .collect();
            let z = grid.min_mm[2] + grid.step_mm[2] * iz as f64;
            let extra = caption(&layer);
            LayerGrid {
                label: if extra.is_empty() {
                    format!("z = {z:.0} mm")
                } else {
                    format!("z = {z:.0} mm · {extra}")
                },
                x_mm: xs.clone(),
                y_mm: ys.clone(),
                values: layer,
            }
        })
        .collect()
}

/// `mean 1.23 unit` of the finite values (for panel captions).
pub fn mean_caption(unit: &'static str) -> impl Fn(&[f64]) -> String {
    move |v: &[f64]| {
        let finite: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        if finite.is_empty() {
            String::new()
        } else {
            format!("mean {}", with_unit(Stats::of(&finite).mean, unit))
        }
    }
}

/// [`short`] followed by the unit: `1.23 mm`, `0.412°` (no space before a degree sign).
pub fn with_unit(v: f64, unit: &str) -> String {
    if unit.starts_with('°') {
        format!("{}{unit}", short(v))
    } else {
        format!("{} {unit}", short(v))
    }
}

/// A number with three significant digits, for captions (`0.0123`, `1.23`, `123`).
pub fn short(v: f64) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 8) as usize;
    if v.abs() >= 1e5 || v.abs() < 1e-4 {
        format!("{v:.2e}")
    } else {
        format!("{v:.digits$}")
    }
}

/// Position errors (mm) and axis-angle errors (degrees) per pose.
fn errors(results: &[PoseResult]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let pos = results.iter().map(|r| r.errors.position_m * 1e3).collect();
    let axis = results
        .iter()
        .map(|r| r.errors.axis_rad.to_degrees())
        .collect();
    let ori = results
        .iter()
        .map(|r| r.errors.orientation_rad.to_degrees())
        .collect();
    (pos, axis, ori)
}

/// Per-layer maps of the position error (mm) over `grid`; `what` names the run (layout, noise).
pub fn position_error_maps(results: &[PoseResult], grid: &GridSpec, what: &str) -> LayerMaps {
    let (pos, _, _) = errors(results);
    LayerMaps::new(
        format!("Sensor position error per layer — {what}"),
        "position error (mm)",
        layer_grids(grid, &pos, mean_caption("mm")),
    )
}

/// Per-layer maps of the axis-angle error (degrees) over `grid`.
pub fn axis_error_maps(results: &[PoseResult], grid: &GridSpec, what: &str) -> LayerMaps {
    let (_, axis, _) = errors(results);
    LayerMaps::new(
        format!("Sensor axis-angle error per layer — {what}"),
        "axis angle error (°)",
        layer_grids(grid, &axis, mean_caption("°")),
    )
}

fn stat_markers(values: &[f64], unit: &str) -> Vec<Marker> {
    let s = Stats::of(values);
    vec![
        Marker {
            name: format!("mean {}", with_unit(s.mean, unit)),
            value: s.mean,
        },
        Marker {
            name: format!("RMS {}", with_unit(s.rms, unit)),
            value: s.rms,
        },
        Marker {
            name: format!("95th percentile {}", with_unit(s.p95, unit)),
            value: s.p95,
        },
    ]
}

/// The histogram of position errors (log-spaced bins) with mean, RMS and 95th percentile marked.
pub fn position_error_histogram(results: &[PoseResult], what: &str) -> Histogram {
    let (pos, _, _) = errors(results);
    errors_histogram(
        format!("Position error over {} poses — {what}", results.len()),
        "position error (mm, log scale)",
        vec![HistogramSeries {
            name: "position error".into(),
            values: pos,
        }],
        "mm",
    )
}

/// A histogram of error `series` over poses (log-spaced bins, overlaid), with the first series'
/// mean, RMS and 95th percentile marked in `unit`.
pub fn errors_histogram(
    title: String,
    x_label: &str,
    mut series: Vec<HistogramSeries>,
    unit: &str,
) -> Histogram {
    let first = series.remove(0);
    let markers = stat_markers(&first.values, unit);
    let mut h = Histogram::new(title, x_label, first);
    h.series.extend(series);
    h.y_label = "poses".into();
    h.log_x = true;
    h.markers = markers;
    h
}

/// The histogram of orientation errors: the axis angle and the paper's |Δφ|+|Δθ| (eq. 8)
/// overlaid, with the axis angle's mean, RMS and 95th percentile marked.
pub fn orientation_error_histogram(results: &[PoseResult], what: &str) -> Histogram {
    let (_, axis, ori) = errors(results);
    errors_histogram(
        format!("Orientation error over {} poses — {what}", results.len()),
        "orientation error (°, log scale)",
        vec![
            HistogramSeries {
                name: "axis angle".into(),
                values: axis,
            },
            HistogramSeries {
                name: "|Δφ|+|Δθ| (eq. 8)".into(),
                values: ori,
            },
        ],
        "° (axis)",
    )
}

/// Position error (mm) and axis-angle error (°) against the pose index, log scale, as two
/// panels: the view of the paper's Figs. 5 and 6 (z grows with the index, layer by layer; `grid`
/// marks the layers).
pub fn errors_by_pose(results: &[PoseResult], grid: Option<&GridSpec>) -> [LineChart; 2] {
    let (pos, axis, _) = errors(results);
    let pts = |v: &[f64]| {
        v.iter()
            .enumerate()
            .map(|(j, &e)| (j as f64, e))
            .collect::<Vec<_>>()
    };
    let n = results.len() as f64;
    let guides: Vec<(f64, String)> = grid
        .map(|g| {
            let per_layer = g.count[0] * g.count[1];
            (0..g.count[2])
                .map(|iz| {
                    (
                        (iz * per_layer) as f64,
                        format!("z = {:.0} mm", g.min_mm[2] + g.step_mm[2] * iz as f64),
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    let chart = |title: &str, y: &str, v: &[f64], colour: usize| {
        let mut c = LineChart::new(title, "pose index", y)
            .with(
                Series::line(title, pts(v))
                    .styled(SeriesStyle::Points)
                    .coloured(super::figure_style::series_colour(colour)),
            )
            .log_y();
        c.x_range = Some((0.0, n));
        c.guides = guides.clone();
        c.marker_px = Some(3);
        c
    };
    [
        chart("Position error", "position error (mm)", &pos, 2),
        chart("Axis-angle error", "axis angle error (°)", &axis, 3),
    ]
}
