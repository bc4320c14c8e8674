//! The optimisation tab: objective (every objective of the core, the combined ones with their
//! weights), region and budget, Start / Cancel, the best objective value per iteration beside its
//! held-out mean over 5 fresh seeds (computed on the worker, live), the map of the candidate's
//! accuracy, and loading the optimised layout.

use super::calibration_tab::run_buttons_ui;
use super::{PlotsState, panel_plot, plot_title_ui, record_rect, stale_run_note_ui};
use crate::experiments::OptimizerOptions;
use crate::gui::commands::AppCommand;
use crate::gui::export::ExportKind;
use crate::gui::panel_context::PanelContext;
use crate::gui::run_events::{ExperimentKind, OptimisationPoint};
use crate::gui::run_options::{ObjectiveChoice, RegionChoice, RunOptions};
use egui::RichText;
use egui_plot::{Legend, Line, PlotPoints, Points};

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
    let layout = &cx.doc.layout;
    let left_out = if crate::experiments::calibration_experiment::leaves_out_anything(layout) {
        " Its objectives are the paper's, of the coils with white noise: the layout's metal and \
         electronics are left out."
    } else {
        ""
    };
    ui.label(RichText::new(format!(
        "Pattern search over the {} × 5 coil shifts (paper section 3.3), starting from the current layout, under the \
         constraints of eq. 11 (coil spacing), coils outside the test volume, and for the box region z below 70 mm.{left_out}",
        layout.coils.len()
    )).small());
    ui.add_enabled_ui(!st.is_running(), |ui| {
        egui::Grid::new("optimisation-options").num_columns(2).show(ui, |ui| {
            let l = ui.label("objective");
            let mut choice = o.objective;
            egui::ComboBox::from_id_salt("objective-picker")
                .selected_text(choice.label())
                .show_ui(ui, |ui| {
                    for c in ObjectiveChoice::ALL {
                        ui.selectable_value(&mut choice, c, c.label())
                            .on_hover_text(c.objective(o.weights).description());
                    }
                })
                .response
                .labelled_by(l.id)
                .on_hover_text(objective_help(choice));
            o.set_objective(choice);
            ui.end_row();
            if o.objective.is_weighted() {
                let l = ui.label("weights");
                ui.horizontal(|ui| {
                    ui.add(
                        egui::DragValue::new(&mut o.weights.position)
                            .range(0.0..=100.0)
                            .speed(0.05)
                            .prefix("position ")
                            .suffix(" /mm"),
                    )
                    .labelled_by(l.id)
                    .on_hover_text("Weight per mm of RMS position error");
                    ui.add(
                        egui::DragValue::new(&mut o.weights.axis)
                            .range(0.0..=100.0)
                            .speed(0.05)
                            .prefix("axis ")
                            .suffix(" /°"),
                    )
                    .on_hover_text("Weight per degree of RMS axis angle error");
                });
                ui.end_row();
            }
            ui.label("region");
            ui.horizontal(|ui| {
                ui.radio_value(&mut o.region, RegionChoice::Box, "box (z < 70 mm)");
                ui.radio_value(&mut o.region, RegionChoice::Volume, "around the volume");
            });
            ui.end_row();
            let l = ui.label("max evaluations");
            let default_evals = OptimizerOptions::for_objective(o.objective()).max_evals;
            ui.add(egui::DragValue::new(&mut o.max_evals).range(10..=1_000_000).speed(10.0))
                .labelled_by(l.id)
                .on_hover_text(format!(
                    "Budget of objective evaluations (the default of {}: {default_evals})",
                    o.objective.label()
                ));
            ui.end_row();
            let l = ui.label("seed");
            ui.add(egui::DragValue::new(&mut o.seed)).labelled_by(l.id).on_hover_text(
                "Seed of the Monte-Carlo objectives' noise; the held-out figures use the 5 seeds after it",
            );
            ui.end_row();
        });
    });
    if o.objective.is_weighted() && o.weights.position == 0.0 && o.weights.axis == 0.0 {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            "At least one weight must be positive.",
        );
    }
    run_buttons_ui(
        cx,
        kind,
        ui,
        cmds,
        Some("Load result as layout"),
        ExportKind::OptimisationCsv,
    );
    let mut candidate = cx.ui_state.candidate_map;
    if ui
        .checkbox(&mut candidate, "map shows the candidate's accuracy")
        .on_hover_text(
            "While the tab is open or the run computes, the 3D view's grid points show the accuracy \
             of the best layout so far (the ghost coils), computed on the worker with the document's \
             noise and seed, instead of the current layout's",
        )
        .changed()
    {
        cmds.push(AppCommand::ShowCandidateMap(candidate));
    }
    let pts = &st.optimisation_points;
    if pts.is_empty() {
        return;
    }
    stale_run_note_ui(
        cx,
        kind,
        ui,
        "this search started from the layout as it was before the latest edits; its result can \
         still be loaded, or run it again from the layout as it is now",
    );
    if let Some(last) = pts.last() {
        ui.label(RichText::new(best_and_held_out_text(last)).strong());
        ui.label(
            RichText::new(format!(
                "iteration {}, {} evaluations, mesh {:.3e}",
                last.iteration, last.evaluations, last.mesh
            ))
            .small(),
        );
    }
    let id = "optimisation";
    plot_title_ui(ui, id, "Optimisation: best objective per iteration", cmds);
    let best: Vec<[f64; 2]> = pts
        .iter()
        .map(|p| [p.iteration as f64, p.best_value])
        .collect();
    let held = |f: fn(&crate::gui::held_out_live::HeldOutFigures) -> f64| -> Vec<[f64; 2]> {
        pts.iter()
            .filter_map(|p| p.held_out.as_ref().map(|h| [p.iteration as f64, f(h)]))
            .collect()
    };
    let (mean, lo, hi) = (held(|h| h.mean), held(|h| h.min), held(|h| h.max));
    let objective = o.objective();
    let h = (ui.available_height() - 60.0).clamp(200.0, 420.0);
    let resp = panel_plot(id, h, plots.grid)
        .legend(Legend::default())
        .x_axis_label("iteration")
        .y_axis_label(format!(
            "{} ({})",
            objective.name(),
            objective.display_unit()
        ))
        .allow_scroll(false)
        .show(ui, |p| {
            // The line and its markers in one colour (the legend's swatch was grey).
            let best_color = crate::gui::scene::PATH_COLORS[2];
            p.line(
                Line::new("best", PlotPoints::new(best.clone()))
                    .color(best_color)
                    .width(2.0),
            );
            p.points(
                Points::new("best", PlotPoints::new(best))
                    .color(best_color)
                    .radius(2.5),
            );
            if !mean.is_empty() {
                let c = super::SECOND_SERIES_COLOR;
                p.line(
                    Line::new("held-out mean (5 fresh seeds)", PlotPoints::new(mean))
                        .color(c)
                        .width(1.5),
                );
                p.line(
                    Line::new("held-out min / max", PlotPoints::new(lo))
                        .color(c.gamma_multiply(0.5))
                        .width(1.0),
                );
                p.line(
                    Line::new("held-out min / max", PlotPoints::new(hi))
                        .color(c.gamma_multiply(0.5))
                        .width(1.0),
                );
            }
        });
    record_rect(plots, id, resp.response.rect);
}

/// "best 0.408 · held-out 0.501 (0.456 … 0.522) on seeds 2–6": the best value beside the same
/// objective of the best layout under the held-out seeds.
pub fn best_and_held_out_text(p: &OptimisationPoint) -> String {
    match &p.held_out {
        Some(h) => format!(
            "best {:.6} · held-out mean {:.6} (min {:.6}, max {:.6}) on {}",
            p.best_value,
            h.mean,
            h.min,
            h.max,
            h.seeds_text()
        ),
        None => format!("best {:.6}", p.best_value),
    }
}

fn objective_help(c: ObjectiveChoice) -> &'static str {
    match c {
        ObjectiveChoice::MaxVoltage => "F1 = 1 / mean |U| over the 2178 poses (eq. 9), 1/V",
        ObjectiveChoice::MinRmse => {
            "F2 = position RMSE over the 726 test poses, noise drawn once from the seed (eq. 12), mm"
        }
        ObjectiveChoice::MinAxisRmse => {
            "RMS axis angle error of the same noisy solves as F2, degrees"
        }
        ObjectiveChoice::MinCombined => {
            "weights · (F2 in mm, axis RMSE in degrees) from the same noisy solves"
        }
        ObjectiveChoice::ExpectedRmse => {
            "RMS over the 726 poses of the Cramér–Rao position standard deviation: deterministic, \
             no solves; what F2 estimates while errors stay small and no solve fails, mm"
        }
        ObjectiveChoice::ExpectedAxis => {
            "RMS of the Cramér–Rao axis standard deviation, degrees (deterministic)"
        }
        ObjectiveChoice::Combined => {
            "weights · (CRLB RMS position in mm, CRLB RMS axis in degrees), deterministic"
        }
    }
}
