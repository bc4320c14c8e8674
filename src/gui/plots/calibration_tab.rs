//! The calibration tab: options, Start / Cancel, the convergence (residual and summed coil errors
//! per iteration), the outcome, and loading the calibrated layout.

use super::{PlotsState, panel_plot, plot_title_ui, record_rect, stale_run_note_ui};
use crate::gui::commands::AppCommand;
use crate::gui::export::ExportKind;
use crate::gui::file_dialog::FilePurpose;
use crate::gui::panel_context::PanelContext;
use crate::gui::run_events::ExperimentKind;
use crate::gui::run_options::RunOptions;
use egui::RichText;
use egui_plot::{Legend, Line, PlotPoints};

/// Draws the tab.
pub fn calibration_ui(
    cx: &PanelContext<'_>,
    plots: &mut PlotsState,
    options: &mut RunOptions,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let kind = ExperimentKind::Calibration;
    let st = cx.runs.get(kind);
    let o = &mut options.calibration;
    let layout = &cx.doc.layout;
    let n = layout.coils.len();
    let left_out = if crate::experiments::calibration_experiment::leaves_out_anything(layout) {
        " The layout's metal and electronics are left out: the run isolates the coil pose errors."
    } else {
        ""
    };
    let sensor = if layout.sensor_coils.is_empty() {
        "the sensor"
    } else {
        "each coil of the 6-DOF sensor"
    };
    ui.label(RichText::new(format!(
        "Bien & Rose calibration (paper section 2.2) of this layout: the true layout is it with \
         coil i shifted by row i mod 8 of the paper's Table 2, × scale; voltages measured with \
         {sensor} at known poses; the {n} × 5 coil shifts are estimated so the model matches \
         them.{left_out}"
    )).small());
    ui.add_enabled_ui(!st.is_running(), |ui| {
        egui::Grid::new("calibration-options")
            .num_columns(2)
            .show(ui, |ui| {
                ui.label("shift scale");
                ui.horizontal(|ui| {
                    for s in [1.0, 10.0, 100.0] {
                        ui.radio_value(&mut o.scale, s, format!("×{s:.0}"))
                            .on_hover_text("Multiple of the Table 2 shifts");
                    }
                });
                ui.end_row();
                ui.label("noise");
                ui.horizontal(|ui| {
                    ui.radio_value(&mut o.noise_dbw, None, "none");
                    ui.radio_value(&mut o.noise_dbw, Some(-100.0), "−100 dBW");
                    ui.radio_value(&mut o.noise_dbw, Some(-80.0), "−80 dBW");
                });
                ui.end_row();
                let l = ui.label("samples");
                ui.add(egui::Slider::new(&mut o.samples, 50..=726).text("poses"))
                    .labelled_by(l.id)
                    .on_hover_text("How many of the 726 test poses the calibration uses");
                ui.end_row();
                let l = ui.label("seed");
                ui.add(egui::DragValue::new(&mut o.seed))
                    .labelled_by(l.id)
                    .on_hover_text("Noise seed");
                ui.end_row();
            });
    });
    run_buttons_ui(
        cx,
        kind,
        ui,
        cmds,
        Some("Load calibrated layout"),
        ExportKind::CalibrationCsv,
    );
    let pts = &st.calibration_records;
    if pts.is_empty() {
        return;
    }
    stale_run_note_ui(
        cx,
        kind,
        ui,
        "this calibration is of the layout as it was when the run started (the ghost coils and \
         arrows too); run it again for the layout as it is now",
    );
    let h = ((ui.available_height() - 60.0) / 2.0).clamp(160.0, 360.0);
    let id = "calibration-residual";
    plot_title_ui(
        ui,
        id,
        "Calibration: RMS voltage residual per iteration",
        cmds,
    );
    let residual: Vec<[f64; 2]> = pts
        .iter()
        .filter(|p| p.residual_v > 0.0)
        .map(|p| [p.iteration as f64, p.residual_v.log10()])
        .collect();
    let resp = panel_plot(id, h, plots.grid)
        .x_axis_label("iteration")
        .y_axis_label("log10 residual (V)")
        .allow_scroll(false)
        .show(ui, |p| {
            p.line(Line::new("residual", PlotPoints::new(residual)).width(2.0))
        });
    record_rect(plots, id, resp.response.rect);
    let pos: Vec<[f64; 2]> = pts
        .iter()
        .filter_map(|p| {
            p.coil_position_error_sum_mm
                .filter(|v| *v > 0.0)
                .map(|v| [p.iteration as f64, v.log10()])
        })
        .collect();
    let ori: Vec<[f64; 2]> = pts
        .iter()
        .filter_map(|p| {
            p.coil_orientation_error_sum_deg
                .filter(|v| *v > 0.0)
                .map(|v| [p.iteration as f64, v.log10()])
        })
        .collect();
    if !pos.is_empty() || !ori.is_empty() {
        let id = "calibration-errors";
        plot_title_ui(
            ui,
            id,
            "Calibration: summed coil errors against the truth",
            cmds,
        );
        let resp = panel_plot(id, h, plots.grid)
            .legend(Legend::default())
            .x_axis_label("iteration")
            .y_axis_label("log10 error sum (mm, °)")
            .allow_scroll(false)
            .show(ui, |p| {
                p.line(Line::new("Σ coil position error (mm)", PlotPoints::new(pos)).width(2.0));
                p.line(Line::new("Σ coil orientation error (°)", PlotPoints::new(ori)).width(2.0));
            });
        record_rect(plots, id, resp.response.rect);
    }
    if let Some(last) = pts.last() {
        ui.label(format!(
            "iteration {}: residual {:.3e} V{}{}",
            last.iteration,
            last.residual_v,
            last.coil_position_error_sum_mm
                .map(|v| format!(", Σ position error {v:.4} mm"))
                .unwrap_or_default(),
            last.coil_orientation_error_sum_deg
                .map(|v| format!(", Σ orientation error {v:.4}°"))
                .unwrap_or_default(),
        ));
    }
}

/// Start / Cancel, progress, the outcome's figures, and the result buttons of a run tab.
pub fn run_buttons_ui(
    cx: &PanelContext<'_>,
    kind: ExperimentKind,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
    load_label: Option<&str>,
    csv: ExportKind,
) {
    let st = cx.runs.get(kind);
    ui.horizontal(|ui| {
        if st.is_running() {
            if ui
                .button("Cancel")
                .on_hover_text("Stop after the current step")
                .clicked()
            {
                cmds.push(AppCommand::CancelRun(kind));
            }
            let bar = match st.fraction {
                Some(f) => egui::ProgressBar::new(f).show_percentage(),
                None => egui::ProgressBar::new(0.0).animate(true),
            };
            ui.add(bar.desired_width(160.0));
        } else if ui.button(format!("Start {}", kind.title())).clicked() {
            cmds.push(AppCommand::StartRun(kind));
        }
        let has_layout = st.outcome.as_ref().is_some_and(|o| o.layout.is_some());
        if let Some(load_label) = load_label
            && ui
                .add_enabled(
                    has_layout && !st.is_running(),
                    egui::Button::new(load_label),
                )
                .clicked()
        {
            cmds.push(AppCommand::LoadRunLayout(kind));
        }
        let has_data = !st.calibration_records.is_empty()
            || !st.kalman_points.is_empty()
            || !st.optimisation_points.is_empty();
        if ui
            .add_enabled(has_data, egui::Button::new("CSV…"))
            .on_hover_text(csv.label())
            .clicked()
        {
            cmds.push(AppCommand::ChooseFile(FilePurpose::Export(csv)));
        }
    });
    if !st.status.is_empty() {
        let text = RichText::new(&st.status).small();
        if st.error.is_some() {
            ui.colored_label(ui.visuals().error_fg_color, text)
        } else {
            ui.label(text)
        };
    }
    if let Some(o) = &st.outcome
        && !o.figures.is_empty()
    {
        egui::Grid::new(("run-figures", kind.label()))
            .striped(true)
            .show(ui, |ui| {
                for (name, v) in &o.figures {
                    ui.label(name);
                    ui.label(v);
                    ui.end_row();
                }
            });
    }
}
