//! Histograms of the position and orientation errors of the shown sweep. Binning is presentation;
//! the errors come from the core.

use super::{PlotsState, panel_plot, plot_title_ui, record_rect};
use crate::gui::accuracy_view::pose_values;
use crate::gui::commands::AppCommand;
use crate::gui::document::{ErrorMeasure, MapMode};
use crate::gui::panel_context::PanelContext;
use crate::sim::error_metrics::quantile_sorted;
use egui_plot::{Bar, BarChart, Line, PlotPoint, PlotPoints, Text, VLine};

/// Equal-width bins from 0 to `upper`; values above `upper` are counted in `overflow`.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    /// Bin width.
    pub width: f64,
    /// Count per bin.
    pub counts: Vec<usize>,
    /// Values above the last bin.
    pub overflow: usize,
    /// The upper edge of the last bin.
    pub upper: f64,
}

/// Bins the finite values in `bins` bins from 0 to their 99th percentile (so a few outliers do not
/// squash the plot); larger values are counted as overflow.
pub fn histogram(values: &[f64], bins: usize) -> Histogram {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let bins = bins.max(1);
    let q = if v.is_empty() {
        1.0
    } else {
        quantile_sorted(&v, 0.99)
    };
    let upper = if q > 0.0 {
        q
    } else {
        v.last().copied().filter(|m| *m > 0.0).unwrap_or(1.0)
    };
    let width = upper / bins as f64;
    let mut counts = vec![0usize; bins];
    let mut overflow = 0;
    for x in v {
        if x > upper {
            overflow += 1;
        } else {
            counts[((x / width) as usize).min(bins - 1)] += 1;
        }
    }
    Histogram {
        width,
        counts,
        overflow,
        upper,
    }
}

/// How the histograms show the errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum HistogramScale {
    /// Equal-width bins from 0 to the 99th percentile.
    #[default]
    Linear,
    /// Bins of equal width in log₁₀ of the error, over all finite positive errors: a heavy tail
    /// (a few poses with errors 100× the median) stays readable.
    Log,
    /// The empirical cumulative distribution over log₁₀ of the error.
    Cdf,
}

impl HistogramScale {
    /// All, in the order of the selector.
    pub const ALL: [HistogramScale; 3] = [
        HistogramScale::Linear,
        HistogramScale::Log,
        HistogramScale::Cdf,
    ];

    /// The selector's label.
    pub fn label(self) -> &'static str {
        match self {
            HistogramScale::Linear => "bins",
            HistogramScale::Log => "log bins",
            HistogramScale::Cdf => "CDF",
        }
    }
}

/// Bins of equal width in log₁₀ of the finite positive values (zeros and negatives are
/// counted in `overflow`, which here means "not shown").
#[derive(Clone, Debug, PartialEq)]
pub struct LogHistogram {
    /// log₁₀ of the lower edge of the first bin.
    pub lo_log10: f64,
    /// Bin width in log₁₀ units.
    pub width_log10: f64,
    /// Count per bin.
    pub counts: Vec<usize>,
    /// Values that are not finite and positive.
    pub not_shown: usize,
}

/// Bins the finite positive values in `bins` bins of equal width in log₁₀, from the smallest
/// to the largest value.
pub fn log_histogram(values: &[f64], bins: usize) -> LogHistogram {
    let bins = bins.max(1);
    let logs: Vec<f64> = values
        .iter()
        .filter(|v| v.is_finite() && **v > 0.0)
        .map(|v| v.log10())
        .collect();
    let not_shown = values.len() - logs.len();
    let lo = logs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = logs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let width = if hi > lo {
        (hi - lo) / bins as f64
    } else {
        1.0 / bins as f64
    };
    let mut counts = vec![0usize; bins];
    for l in logs {
        counts[(((l - lo) / width) as usize).min(bins - 1)] += 1;
    }
    LogHistogram {
        lo_log10: lo,
        width_log10: width,
        counts,
        not_shown,
    }
}

/// The empirical CDF of the finite positive values as points `(log₁₀ v, F(v))`, F rising from
/// 1/n to 1 (one step per value, in order).
pub fn cdf_points(values: &[f64]) -> Vec<[f64; 2]> {
    let mut v: Vec<f64> = values
        .iter()
        .copied()
        .filter(|x| x.is_finite() && *x > 0.0)
        .collect();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    v.iter()
        .enumerate()
        .map(|(i, x)| [x.log10(), (i + 1) as f64 / n])
        .collect()
}

/// The 50th, 95th and 99th percentiles of the finite values (the core's quantile rule, as in the
/// summary table), or `None` without finite values.
pub fn percentiles(values: &[f64]) -> Option<[f64; 3]> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some([0.5, 0.95, 0.99].map(|q| quantile_sorted(&v, q)))
}

/// A number given as its log₁₀, written for an axis.
fn from_log10(l: f64) -> String {
    let v = 10f64.powf(l);
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 1.0 {
        format!("{v:.1}")
    } else if v >= 0.01 {
        format!("{v:.2}")
    } else {
        format!("{v:.1e}")
    }
}

/// Draws the two histograms.
pub fn histograms_ui(
    cx: &PanelContext<'_>,
    plots: &mut PlotsState,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let Some(result) = &cx.accuracy.shown else {
        return;
    };
    // Beside the position, the orientation measure shown (a 6-DOF sensor's rotation by default).
    let orientation = match cx.ui_state.display.measure {
        ErrorMeasure::Position => ErrorMeasure::AxisAngle,
        m => m,
    }
    .for_sensor(result.is_six_dof());
    ui.horizontal(|ui| {
        ui.label("show as");
        for s in HistogramScale::ALL {
            ui.selectable_value(&mut plots.histogram_scale, s, s.label())
                .on_hover_text(match s {
                    HistogramScale::Linear => "Equal bins from 0 to the 99th percentile",
                    HistogramScale::Log => {
                        "Equal bins in the logarithm of the error: heavy tails stay readable"
                    }
                    HistogramScale::Cdf => "Fraction of poses with an error below x (log x)",
                });
        }
    });
    let scale = plots.histogram_scale;
    let h = ((ui.available_height() - 90.0) / 2.0).clamp(160.0, 420.0);
    for (id, measure, color) in [
        (
            "histogram-position",
            ErrorMeasure::Position,
            egui::Color32::from_rgb(90, 160, 230),
        ),
        (
            "histogram-orientation",
            orientation,
            egui::Color32::from_rgb(230, 150, 70),
        ),
    ] {
        let values = pose_values(result, measure, MapMode::MonteCarlo);
        let marks = percentiles(&values);
        let title = match scale {
            HistogramScale::Cdf => format!("CDF: {}", measure.label()),
            _ => format!("Histogram: {}", measure.label()),
        };
        plot_title_ui(ui, id, &title, cmds);
        let unit = measure.unit();
        let logx = scale != HistogramScale::Linear;
        let mark_x = |v: f64| if logx { v.max(1e-12).log10() } else { v };
        let mut plot = panel_plot(id, h, plots.grid)
            .x_axis_label(if logx {
                format!("{} (log scale)", measure.label())
            } else {
                measure.label().to_owned()
            })
            .y_axis_label(if scale == HistogramScale::Cdf {
                "fraction of poses"
            } else {
                "poses"
            })
            .include_y(0.0)
            .allow_scroll(false);
        if logx {
            // Decades on a log axis (1–2–5 steps of log10 would label 1.6, 2.5, 4.0 …).
            plot = plot
                .x_axis_formatter(|m, _| from_log10(m.value))
                .x_grid_spacer(egui_plot::log_grid_spacer(10));
        } else {
            plot = plot.include_x(0.0);
        }
        let note;
        let resp = match scale {
            HistogramScale::Linear => {
                let hist = histogram(&values, 40);
                note = format!(
                    "{} poses; bins of {:.3} {unit} up to the 99th percentile {:.3} {unit}; {} above",
                    values.len(),
                    hist.width,
                    hist.upper,
                    hist.overflow
                );
                let bars: Vec<Bar> = hist
                    .counts
                    .iter()
                    .enumerate()
                    .map(|(i, &c)| {
                        bar(Bar::new((i as f64 + 0.5) * hist.width, c as f64), color)
                            .width(hist.width * 0.95)
                    })
                    .collect();
                let top = hist.counts.iter().copied().max().unwrap_or(0) as f64;
                plot.show(ui, |p| {
                    p.bar_chart(BarChart::new(measure.label(), bars).color(color));
                    marks_ui(p, marks, mark_x, unit, top);
                })
            }
            HistogramScale::Log => {
                let hist = log_histogram(&values, 40);
                note = format!(
                    "{} poses in 40 bins of equal width in log₁₀ (×{:.3} per bin){}",
                    values.len() - hist.not_shown,
                    10f64.powf(hist.width_log10),
                    if hist.not_shown > 0 {
                        format!("; {} zero or undefined not shown", hist.not_shown)
                    } else {
                        String::new()
                    }
                );
                let bars: Vec<Bar> = hist
                    .counts
                    .iter()
                    .enumerate()
                    .map(|(i, &c)| {
                        bar(
                            Bar::new(
                                hist.lo_log10 + (i as f64 + 0.5) * hist.width_log10,
                                c as f64,
                            ),
                            color,
                        )
                        .width(hist.width_log10 * 0.95)
                    })
                    .collect();
                let top = hist.counts.iter().copied().max().unwrap_or(0) as f64;
                plot.show(ui, |p| {
                    p.bar_chart(BarChart::new(measure.label(), bars).color(color));
                    marks_ui(p, marks, mark_x, unit, top);
                })
            }
            HistogramScale::Cdf => {
                let pts = cdf_points(&values);
                note = format!(
                    "{} poses; the step at x is the share of poses below x",
                    pts.len()
                );
                plot.include_y(1.0).show(ui, |p| {
                    p.line(Line::new(measure.label(), PlotPoints::from(pts)).color(color));
                    marks_ui(p, marks, mark_x, unit, 1.0);
                })
            }
        };
        record_rect(plots, id, resp.response.rect);
        let quantiles = marks.map_or(String::new(), |[p50, p95, p99]| {
            format!("p50 {p50:.3} {unit}, p95 {p95:.3} {unit}, p99 {p99:.3} {unit}. ")
        });
        ui.label(
            egui::RichText::new(format!("{quantiles}{note}"))
                .small()
                .weak(),
        );
    }
}

/// One bar filled in the series' colour, without an outline: egui_plot's default (an outline
/// over a 20 % fill) is a filled and a stroked rectangle, about twice the triangles for the
/// software rasteriser (`emtsim bench --gui --tab histograms`, README "Speed").
fn bar(b: Bar, color: egui::Color32) -> Bar {
    b.fill(color.gamma_multiply(0.6)).stroke(egui::Stroke::NONE)
}

/// The p50, p95 and p99 marks as vertical lines, each named at `top_y` (the height of the data)
/// beside it: solid, as a dashed line is a shape per dash, and named so that they are not taken
/// for grid lines.
fn marks_ui(
    p: &mut egui_plot::PlotUi<'_>,
    marks: Option<[f64; 3]>,
    x: impl Fn(f64) -> f64,
    unit: &str,
    top_y: f64,
) {
    let Some(marks) = marks else {
        return;
    };
    // The p99 line is at the right edge of the bins: its name goes on its left.
    for (name, v, gray, side) in [
        ("p50", marks[0], 230, egui::Align::Min),
        ("p95", marks[1], 190, egui::Align::Min),
        ("p99", marks[2], 150, egui::Align::Max),
    ] {
        let color = egui::Color32::from_gray(gray);
        let label = format!("{name} = {v:.3} {unit}");
        p.vline(VLine::new(label.clone(), x(v)).color(color).width(1.5));
        p.text(
            Text::new(
                label,
                PlotPoint::new(x(v), top_y),
                egui::RichText::new(match side {
                    egui::Align::Max => format!("{name} "),
                    _ => format!(" {name}"),
                })
                .small()
                .color(color),
            )
            .anchor(egui::Align2([side, egui::Align::Min])),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_bins_count_every_positive_value_once_in_equal_log_steps() {
        // 1, 10, 100, 1000 with 3 bins over log10 from 0 to 3: one bin per decade, the largest
        // value in the last bin.
        let h = log_histogram(&[1.0, 10.0, 100.0, 1000.0, 0.0, f64::NAN], 3);
        assert_eq!(h.lo_log10, 0.0);
        assert!((h.width_log10 - 1.0).abs() < 1e-12);
        assert_eq!(h.counts, vec![1, 1, 2]);
        assert_eq!(h.not_shown, 2);
    }

    #[test]
    fn cdf_and_percentiles_of_one_to_a_hundred() {
        let values: Vec<f64> = (1..=100).map(f64::from).collect();
        let cdf = cdf_points(&values);
        assert_eq!(cdf.len(), 100);
        // F(50) = 0.5, F(100) = 1, rising.
        assert!((cdf[49][0] - 50f64.log10()).abs() < 1e-12 && (cdf[49][1] - 0.5).abs() < 1e-12);
        assert_eq!(cdf[99][1], 1.0);
        assert!(
            cdf.windows(2)
                .all(|w| w[1][0] > w[0][0] && w[1][1] > w[0][1])
        );
        // The core's quantiles (linear interpolation): p50 = 50.5, p95 = 95.05, p99 = 99.01.
        let [p50, p95, p99] = percentiles(&values).unwrap();
        assert!((p50 - 50.5).abs() < 1e-9, "{p50}");
        assert!((p95 - 95.05).abs() < 1e-9, "{p95}");
        assert!((p99 - 99.01).abs() < 1e-9, "{p99}");
        assert!(percentiles(&[f64::NAN]).is_none());
    }

    #[test]
    fn every_finite_value_is_counted_once() {
        let values: Vec<f64> = (0..1000)
            .map(|i| i as f64 * 0.01)
            .chain([f64::NAN, 1e6])
            .collect();
        let h = histogram(&values, 20);
        assert_eq!(h.counts.iter().sum::<usize>() + h.overflow, 1001);
        assert!(h.overflow >= 1);
        // Uniform data: the bins below the cut hold about the same count.
        let mean = h.counts.iter().sum::<usize>() as f64 / 20.0;
        assert!(
            h.counts.iter().all(|&c| (c as f64 - mean).abs() <= 2.0),
            "{:?}",
            h.counts
        );
    }
}
