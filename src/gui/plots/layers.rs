//! The error per z layer of the test volume: mean and 95th percentile (the core's `Stats`) of the
//! selected measure, against the layer height.

use super::SECOND_SERIES_COLOR;
use super::{PlotsState, legend_clear_of_rising_data, panel_plot, plot_title_ui, record_rect};
use crate::gui::accuracy_view::{layer_stats, pose_values, values_caption};
use crate::gui::commands::AppCommand;
use crate::gui::panel_context::PanelContext;
use crate::gui::scene::PATH_COLORS;
use egui_plot::{HLine, Line, LineStyle, MarkerShape, PlotPoints, Points};

/// The zero line of a signed map: the grey of the plot's frame, not a series' colour.
const NO_CHANGE_COLOR: egui::Color32 = egui::Color32::from_gray(150);

/// Draws the per-layer plot and its table.
pub fn layers_ui(
    cx: &PanelContext<'_>,
    plots: &mut PlotsState,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let Some(result) = &cx.accuracy.shown else {
        return;
    };
    let s = cx.ui_state.display;
    let values = pose_values(result, s.measure, s.map_mode);
    let layers = layer_stats(result, &values);
    if layers.is_empty() {
        ui.label("The test volume is not a grid, so it has no layers.");
        return;
    }
    let caption = values_caption(result, s.measure, s.map_mode);
    let signed = s.map_mode.is_signed();
    let id = "layers";
    plot_title_ui(ui, id, &format!("Error per layer: {caption}"), cmds);
    let mean: Vec<[f64; 2]> = layers.iter().map(|(z, st)| [*z, st.mean]).collect();
    let p95: Vec<[f64; 2]> = layers.iter().map(|(z, st)| [*z, st.p95]).collect();
    let h = (ui.available_height() * 0.6).clamp(200.0, 480.0);
    let resp = panel_plot(id, h, plots.grid)
        .legend(legend_clear_of_rising_data())
        .x_axis_label("layer z (mm)")
        .y_axis_label(caption.clone())
        .include_y(0.0)
        .allow_scroll(false)
        .show(ui, |p| {
            // One colour for a series' line and its markers: given none, egui_plot coloured
            // each item on its own, and the legend's swatch of two colours was grey.
            let (mean_color, p95_color) = (PATH_COLORS[2], SECOND_SERIES_COLOR);
            p.line(
                Line::new("mean", PlotPoints::new(mean.clone()))
                    .color(mean_color)
                    .width(2.0),
            );
            p.points(
                Points::new("mean", PlotPoints::new(mean))
                    .color(mean_color)
                    .radius(4.0)
                    .shape(MarkerShape::Circle),
            );
            p.line(
                Line::new("95th percentile", PlotPoints::new(p95.clone()))
                    .color(p95_color)
                    .width(2.0),
            );
            p.points(
                Points::new("95th percentile", PlotPoints::new(p95))
                    .color(p95_color)
                    .radius(4.0)
                    .shape(MarkerShape::Square),
            );
            if signed {
                // A signed map (with metal − without): above the line the metal made the layer
                // worse, below it better.
                p.hline(
                    HLine::new("no change", 0.0)
                        .color(NO_CHANGE_COLOR)
                        .style(LineStyle::dashed_loose())
                        .width(1.0),
                );
            }
        });
    record_rect(plots, id, resp.response.rect);
    ui.add_space(6.0);
    egui::Grid::new("layers-table")
        .striped(true)
        .show(ui, |ui| {
            for h in ["z (mm)", "mean", "rms", "p95", "max"] {
                ui.strong(h);
            }
            ui.end_row();
            for (z, st) in &layers {
                ui.label(format!("{z:.0}"));
                for v in [st.mean, st.rms, st.p95, st.max] {
                    ui.label(format!("{v:.3}"));
                }
                ui.end_row();
            }
        });
}
