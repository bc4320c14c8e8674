//! The Protocol tab: the standard accuracy protocol (Hummel et al. 2005) on the current layout
//! (distorters and chain included) with the document's noise and seed — Start / Cancel and
//! progress, its figures beside the published NDI Aurora figures, and two plots: the distance
//! error of every neighbour pair of the grid and the error of every rotation step. The run is
//! the core's [`crate::experiments::accuracy_protocol::AccuracyProtocol`] on the worker.

use super::{PlotsState, panel_plot, plot_title_ui, record_rect};
use crate::experiments::accuracy_protocol::aurora;
use crate::gui::commands::AppCommand;
use crate::gui::export::ExportKind;
use crate::gui::file_dialog::FilePurpose;
use crate::gui::panel_context::PanelContext;
use crate::gui::protocol_run::{comparable, figure_rows};
use crate::gui::run_events::ExperimentKind;
use crate::gui::run_options::RunOptions;
use crate::gui::scene::PATH_COLORS;
use egui::RichText;
use egui_plot::{HLine, Legend, Line, PlotPoints, Points};

/// Draws the tab.
pub fn protocol_ui(
    cx: &PanelContext<'_>,
    plots: &mut PlotsState,
    options: &mut RunOptions,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let kind = ExperimentKind::Protocol;
    let st = cx.runs.get(kind);
    ui.label(
        RichText::new(
            "The standard assessment of electromagnetic trackers (Hummel et al. 2005) on the \
             current layout, with its distorters and electronics and the noise and seed of the \
             layout panel: a 5 × 5 × 5 grid 50 mm apart (x, y −100…100 mm, z 100…300 mm, sensor \
             along +x), each position measured N times (jitter, precision, trueness; the distance \
             error of every neighbour pair), and 32 rotation steps of 11.25° about z at the grid \
             centre.",
        )
        .small(),
    );
    ui.add_enabled_ui(!st.is_running(), |ui| {
        ui.horizontal(|ui| {
            let l = ui.label("samples per position");
            let mut n = options.protocol.samples as f64;
            if ui
                .add(
                    egui::DragValue::new(&mut n)
                        .speed(1.0)
                        .range(2.0..=10_000.0),
                )
                .labelled_by(l.id)
                .on_hover_text(
                    "Solves per grid position and per rotation step (the CLI's --samples)",
                )
                .changed()
            {
                options.protocol.samples = n.round() as usize;
            }
        });
    });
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
        let done = st.outcome.as_ref().is_some_and(|o| o.protocol.is_some());
        let csv = ExportKind::ProtocolCsv;
        if ui
            .add_enabled(done, egui::Button::new("CSV…"))
            .on_hover_text(csv.label())
            .clicked()
        {
            cmds.push(AppCommand::ChooseFile(FilePurpose::Export(csv)));
        }
    });
    if !st.status.is_empty() {
        let text = RichText::new(&st.status).small();
        if st.error.is_some() {
            ui.colored_label(ui.visuals().error_fg_color, text);
        } else {
            ui.label(text);
        }
    }
    let Some(r) = st.outcome.as_ref().and_then(|o| o.protocol.as_deref()) else {
        return;
    };
    ui.add_space(4.0);
    let noise = match r.noise_dbw {
        Some(l) => format!("noise {l:.2} dBW"),
        None => "noise-free".into(),
    };
    let chain = r.electronics.as_ref().map_or(String::new(), |e| {
        format!(
            ", chain: update rate {:.3} Hz, amplitude σ {:.3} µV",
            e["update_rate_hz"].as_f64().unwrap_or(f64::NAN),
            e["amplitude_sigma_v"].as_f64().unwrap_or(f64::NAN) * 1e6
        )
    });
    ui.label(
        RichText::new(format!(
            "layout {}, {noise}{chain}, seed {}, {} positions × {} samples",
            r.layout,
            r.seed,
            r.positions.len(),
            r.config.samples
        ))
        .small()
        .weak(),
    );
    let same = comparable(cx.doc);
    egui::Grid::new("protocol-figures")
        .striped(true)
        .num_columns(3)
        .show(ui, |ui| {
            ui.strong("");
            ui.strong("emtsim");
            ui.strong("NDI Aurora (Hummel 2005)");
            ui.end_row();
            for (name, ours, theirs) in figure_rows(r) {
                let label = ui.label(&name);
                if name == crate::gui::protocol_run::FAILED_SOLVES_ROW {
                    label.on_hover_text(super::FAILED_SOLVES_HELP);
                }
                ui.label(ours);
                let t = RichText::new(theirs);
                ui.label(if same { t } else { t.weak() });
                ui.end_row();
            }
            // A 6-DOF sensor's rotation test, which the Aurora's figures do not cover.
            for (name, ours) in st.outcome.iter().flat_map(|o| &o.figures) {
                ui.label(name);
                ui.label(ours);
                ui.label("");
                ui.end_row();
            }
        });
    if !same {
        ui.label(
            RichText::new(
                "The Aurora's figures are for reference: they are meant to be compared on an \
                 unmodified preset at −100 dBW without a chain.",
            )
            .small()
            .weak(),
        );
    }
    let h = ((ui.available_height() - 60.0) / 2.0).clamp(150.0, 300.0);
    let id = "protocol-distance-errors";
    plot_title_ui(
        ui,
        id,
        "Protocol: distance error per neighbour pair (mm)",
        cmds,
    );
    let d: Vec<[f64; 2]> = r
        .distance_errors_m
        .iter()
        .enumerate()
        .map(|(k, e)| [k as f64 + 1.0, e * 1e3])
        .collect();
    let resp = panel_plot(id, h, plots.grid)
        .legend(Legend::default())
        .x_axis_label("neighbour pair (x, then y, then z steps)")
        .y_axis_label("distance error (mm)")
        .include_y(0.0)
        .allow_scroll(false)
        .show(ui, |p| {
            p.points(
                Points::new("emtsim", PlotPoints::new(d))
                    .color(PATH_COLORS[2])
                    .radius(2.0),
            );
            p.hline(
                HLine::new("Aurora mean", aurora::DISTANCE_ERROR_MEAN_MM)
                    .color(PATH_COLORS[1])
                    .width(1.0),
            );
        });
    record_rect(plots, id, resp.response.rect);
    let id = "protocol-rotation-errors";
    plot_title_ui(ui, id, "Protocol: rotation error per 11.25° step (°)", cmds);
    let rot: Vec<[f64; 2]> = r
        .rotation_errors_rad
        .iter()
        .enumerate()
        .map(|(k, e)| [k as f64 + 1.0, e.to_degrees()])
        .collect();
    let resp = panel_plot(id, h, plots.grid)
        .x_axis_label("step k (φ from (k−1)·11.25° to k·11.25°)")
        .y_axis_label("step error (°)")
        .include_y(0.0)
        .allow_scroll(false)
        .show(ui, |p| {
            p.line(
                Line::new("rotation error", PlotPoints::new(rot))
                    .color(PATH_COLORS[2])
                    .width(1.5),
            );
        });
    record_rect(plots, id, resp.response.rect);
}
