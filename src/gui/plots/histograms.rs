//! Histograms of the position and orientation errors of the shown sweep. Binning is presentation;
//! the errors come from the core.

use super::{PlotsState, plot_title_ui, record_rect};
use crate::gui::accuracy_view::pose_values;
use crate::gui::app::WorkbenchApp;
use crate::gui::commands::AppCommand;
use crate::gui::document::{ErrorMeasure, MapMode};
use crate::sim::error_metrics::quantile_sorted;
use egui_plot::{Bar, BarChart, Plot};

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

/// Draws the two histograms.
pub fn histograms_ui(
    app: &WorkbenchApp,
    plots: &mut PlotsState,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let Some(result) = &app.accuracy.shown else {
        return;
    };
    let orientation = match app.doc.settings.measure {
        ErrorMeasure::Position => ErrorMeasure::AxisAngle,
        m => m,
    };
    let h = ((ui.available_height() - 70.0) / 2.0).clamp(160.0, 420.0);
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
        let hist = histogram(&values, 40);
        plot_title_ui(ui, id, &format!("Histogram: {}", measure.label()), cmds);
        let bars: Vec<Bar> = hist
            .counts
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                Bar::new((i as f64 + 0.5) * hist.width, c as f64).width(hist.width * 0.95)
            })
            .collect();
        let unit = measure.unit();
        let resp = Plot::new(id)
            .show_background(false)
            .height(h)
            .x_axis_label(measure.label())
            .y_axis_label("poses")
            .include_y(0.0)
            .include_x(0.0)
            .allow_scroll(false)
            .show(ui, |p| {
                p.bar_chart(BarChart::new(measure.label(), bars).color(color));
            });
        record_rect(plots, id, resp.response.rect);
        ui.label(
            egui::RichText::new(format!(
                "{} poses; bins of {:.3} {unit} up to the 99th percentile {:.3} {unit}; {} above",
                values.len(),
                hist.width,
                hist.upper,
                hist.overflow
            ))
            .small()
            .weak(),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
