//! The optimisation tab: objective, region and budget, Start / Cancel, the best objective value per
//! iteration, and loading the optimised layout.

use super::calibration_tab::run_buttons_ui;
use super::{PlotsState, plot_title_ui, record_rect};
use crate::gui::commands::AppCommand;
use crate::gui::export::ExportKind;
use crate::gui::panel_context::PanelContext;
use crate::gui::run_events::ExperimentKind;
use crate::gui::run_options::{ObjectiveChoice, RegionChoice, RunOptions};
use egui::RichText;
use egui_plot::{Line, Plot, PlotPoints, Points};

/// Draws the tab.
pub fn optimisation_ui(
    cx: &PanelContext<'_>,
    plots: &mut PlotsState,
    options: &mut RunOptions,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let kind = ExperimentKind::Optimisation;
    let st = cx.runs.get(kind);
    let o = &mut options.optimisation;
    ui.label(RichText::new(
        "Pattern search over the 8 × 5 coil shifts (paper section 3.3), starting from the current layout, under the \
         constraints of eq. 11 (coil spacing), coils outside the test volume, and for the box region z below 70 mm.",
    ).small());
    ui.add_enabled_ui(!st.is_running(), |ui| {
        egui::Grid::new("optimisation-options").num_columns(2).show(ui, |ui| {
            ui.label("objective");
            ui.horizontal(|ui| {
                ui.radio_value(&mut o.objective, ObjectiveChoice::MaxVoltage, "F1: max voltage")
                    .on_hover_text("F1 = 1 / mean |U| over the 2178 poses (eq. 9)");
                ui.radio_value(&mut o.objective, ObjectiveChoice::MinRmse, "F2: min RMSE")
                    .on_hover_text("F2 = position RMSE over the test poses, noise drawn once from the seed (eq. 12)");
            });
            ui.end_row();
            ui.label("region");
            ui.horizontal(|ui| {
                ui.radio_value(&mut o.region, RegionChoice::Box, "box (z < 70 mm)");
                ui.radio_value(&mut o.region, RegionChoice::Volume, "around the volume");
            });
            ui.end_row();
            let l = ui.label("max evaluations");
            ui.add(egui::DragValue::new(&mut o.max_evals).range(10..=1_000_000).speed(10.0))
                .labelled_by(l.id)
                .on_hover_text("Budget of objective evaluations");
            ui.end_row();
            let l = ui.label("seed");
            ui.add(egui::DragValue::new(&mut o.seed)).labelled_by(l.id).on_hover_text("Seed of the F2 noise");
            ui.end_row();
        });
    });
    run_buttons_ui(
        cx,
        kind,
        ui,
        cmds,
        Some("Load result as layout"),
        ExportKind::OptimisationCsv,
    );
    let pts = &st.optimisation_points;
    if pts.is_empty() {
        return;
    }
    let id = "optimisation";
    plot_title_ui(ui, id, "Optimisation: best objective per iteration", cmds);
    let best: Vec<[f64; 2]> = pts
        .iter()
        .map(|p| [p.iteration as f64, p.best_value])
        .collect();
    let h = (ui.available_height() - 60.0).clamp(200.0, 420.0);
    let resp = Plot::new(id)
        .show_background(false)
        .height(h)
        .x_axis_label("iteration")
        .y_axis_label(match o.objective {
            ObjectiveChoice::MaxVoltage => "best F1 = 1/mean|U| (1/V)",
            ObjectiveChoice::MinRmse => "best F2 = position RMSE (mm)",
        })
        .allow_scroll(false)
        .show(ui, |p| {
            p.line(Line::new("best", PlotPoints::new(best.clone())).width(2.0));
            p.points(Points::new("best", PlotPoints::new(best)).radius(2.5));
        });
    record_rect(plots, id, resp.response.rect);
    if let Some(last) = pts.last() {
        ui.label(format!(
            "iteration {}, {} evaluations, best {:.6}, mesh {:.3e}",
            last.iteration, last.evaluations, last.best_value, last.mesh
        ));
    }
}
