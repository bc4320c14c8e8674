//! A heat map of the selected measure over one z layer of the test grid.

use super::{PlotsState, plot_title_ui, record_rect};
use crate::gui::accuracy_view::{color_range, pose_values, values_caption};
use crate::gui::commands::AppCommand;
use crate::gui::panel_context::PanelContext;
use crate::gui::view3d::Colormap;
use egui::Color32;
use egui_plot::{Heatmap, Plot, PlotPoint};

/// Draws the layer picker and the heat map.
pub fn slice_ui(
    cx: &PanelContext<'_>,
    plots: &mut PlotsState,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let Some(result) = &cx.accuracy.shown else {
        return;
    };
    let Some(grid) = result.request.volume.grid else {
        ui.label("The test volume is not a grid, so it has no slices.");
        return;
    };
    let s = cx.ui_state.display;
    let nz = grid.count[2];
    plots.slice_layer = plots.slice_layer.min(nz.saturating_sub(1));
    ui.horizontal(|ui| {
        let l = ui.label("layer");
        let z_of = |k: usize| grid.min_mm[2] + k as f64 * grid.step_mm[2];
        egui::ComboBox::from_id_salt("slice-layer")
            .selected_text(format!("z = {:.0} mm", z_of(plots.slice_layer)))
            .show_ui(ui, |ui| {
                for k in 0..nz {
                    ui.selectable_value(
                        &mut plots.slice_layer,
                        k,
                        format!("z = {:.0} mm", z_of(k)),
                    );
                }
            })
            .response
            .labelled_by(l.id)
            .on_hover_text("The z layer of the test grid shown in the heat map");
        ui.checkbox(
            &mut plots.slice_common_scale,
            "same colour scale for all layers",
        )
        .on_hover_text("Off: each layer's colours span its own values (0 to its 95th percentile)");
    });
    let values = pose_values(result, s.measure, s.map_mode);
    let per_layer = grid.count[0] * grid.count[1];
    let k = plots.slice_layer;
    let layer: Vec<f64> = values
        .get(k * per_layer..(k + 1) * per_layer)
        .map(<[f64]>::to_vec)
        .unwrap_or_default();
    let (lo, hi) = if plots.slice_common_scale {
        color_range(&values)
    } else {
        color_range(&layer)
    };
    let caption = values_caption(s.measure, s.map_mode);
    let id = "slice";
    plot_title_ui(ui, id, &format!("Slice: {caption}"), cmds);
    let cmap = Colormap::Viridis;
    let mapping = move |v: f64| -> Color32 {
        if v.is_finite() {
            Color32::from(cmap.sample(((v - lo) / (hi - lo)) as f32))
        } else {
            Color32::GRAY
        }
    };
    let labels = per_layer <= 15 * 15;
    let heat = Heatmap::new(layer, grid.count[0])
        .custom_mapping(Box::new(mapping))
        .show_labels(labels)
        .formatter(Box::new(|v| {
            if v.is_finite() {
                format!("{v:.1}")
            } else {
                "—".into()
            }
        }))
        .at(PlotPoint::new(
            grid.min_mm[0] - grid.step_mm[0] / 2.0,
            grid.min_mm[1] - grid.step_mm[1] / 2.0,
        ))
        .tile_size(grid.step_mm[0] as f32, grid.step_mm[1] as f32)
        .name(caption.clone());
    let side = ui
        .available_width()
        .min(ui.available_height() - 60.0)
        .max(220.0);
    let resp = Plot::new(id)
        .show_background(false)
        .height(side)
        .data_aspect(1.0)
        .x_axis_label("x (mm)")
        .y_axis_label("y (mm)")
        .allow_scroll(false)
        .show(ui, |p| p.heatmap(heat));
    record_rect(plots, id, resp.response.rect);
    color_bar_ui(ui, cmap, lo, hi, &caption);
}

/// A horizontal colour bar with its range.
pub fn color_bar_ui(ui: &mut egui::Ui, cmap: Colormap, lo: f64, hi: f64, caption: &str) {
    ui.horizontal(|ui| {
        ui.label(format!("{lo:.2}"));
        let (rect, _) = ui.allocate_exact_size(egui::vec2(200.0, 14.0), egui::Sense::hover());
        let n = 50;
        for i in 0..n {
            let t0 = i as f32 / n as f32;
            let r = egui::Rect::from_min_max(
                egui::pos2(rect.left() + t0 * rect.width(), rect.top()),
                egui::pos2(
                    rect.left() + (i + 1) as f32 / n as f32 * rect.width() + 0.5,
                    rect.bottom(),
                ),
            );
            ui.painter()
                .rect_filled(r, 0.0, Color32::from(cmap.sample(t0 + 0.5 / n as f32)));
        }
        ui.label(format!("≥ {hi:.2}  {caption}"));
    });
}
