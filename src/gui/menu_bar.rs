//! The menu bar: File (open, save, export), Edit (undo, redo, coils), View, Run, Help.

use super::commands::AppCommand;
use super::export::ExportKind;
use super::file_dialog::FilePurpose;
use super::panel_context::PanelContext;
use super::plots::{PlotTab, PlotsState};
use super::run_events::ExperimentKind;
use super::view3d::PresetView;
use egui::{Button, Ui};

/// The CSV exports, in menu order.
pub const CSV_EXPORTS: [ExportKind; 6] = [
    ExportKind::PosesCsv,
    ExportKind::SummaryCsv,
    ExportKind::CalibrationCsv,
    ExportKind::KalmanCsv,
    ExportKind::OptimisationCsv,
    ExportKind::ProtocolCsv,
];

/// Draws the menu bar at the top of the window.
/// `plots` is the plots panel's state (which plots are on screen, for the picture export).
pub fn menu_bar_ui(
    cx: &PanelContext<'_>,
    plots: &PlotsState,
    ui: &mut Ui,
    cmds: &mut Vec<AppCommand>,
) {
    egui::Panel::top("menu-bar")
        .frame(super::theme::panel_frame(ui.style()))
        .show(ui, |ui| {
            egui::MenuBar::new().ui(ui, |ui| {
                ui.menu_button("File", |ui| file_menu_ui(cx, plots, ui, cmds));
                ui.menu_button("Edit", |ui| edit_menu_ui(cx, ui, cmds));
                ui.menu_button("View", |ui| {
                    for (name, v) in [
                        ("Top", PresetView::Top),
                        ("Front", PresetView::Front),
                        ("Side", PresetView::Side),
                        ("Isometric", PresetView::Iso),
                    ] {
                        if ui.button(name).clicked() {
                            cmds.push(AppCommand::SetView(v));
                        }
                    }
                    if ui.button("Reset camera").clicked() {
                        cmds.push(AppCommand::ResetView);
                    }
                    ui.separator();
                    for tab in PlotTab::ALL {
                        if ui.button(format!("Plot: {}", tab.label())).clicked() {
                            cmds.push(AppCommand::ShowTab(tab));
                        }
                    }
                });
                ui.menu_button("Run", |ui| {
                    for kind in ExperimentKind::ALL {
                        let running = cx.runs.get(kind).is_running();
                        let tab = match kind {
                            ExperimentKind::Calibration => PlotTab::Calibration,
                            ExperimentKind::Kalman => PlotTab::Kalman,
                            ExperimentKind::Optimisation => PlotTab::Optimisation,
                            ExperimentKind::Protocol => PlotTab::Protocol,
                        };
                        if running {
                            if ui.button(format!("Cancel {}", kind.title())).clicked() {
                                cmds.push(AppCommand::CancelRun(kind));
                            }
                        } else if ui.button(format!("Start {}", kind.title())).clicked() {
                            cmds.push(AppCommand::ShowTab(tab));
                            cmds.push(AppCommand::StartRun(kind));
                        }
                    }
                    ui.separator();
                    super::stream_control::stream_menu_ui(cx, ui, cmds);
                });
                ui.menu_button("Help", |ui| {
                    if ui
                        .add(Button::new("Shortcuts and panels").shortcut_text("F1"))
                        .clicked()
                    {
                        cmds.push(AppCommand::ShowHelp(true));
                    }
                });
            });
        });
}

fn file_menu_ui(
    cx: &PanelContext<'_>,
    plots: &PlotsState,
    ui: &mut Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let ctx = ui.ctx().clone();
    let sc = |s: &str| ctx.format_shortcut(&parse_shortcut(s));
    if ui
        .add(Button::new("Open layout…").shortcut_text(sc("O")))
        .clicked()
    {
        cmds.push(AppCommand::ChooseFile(FilePurpose::OpenLayout));
    }
    if ui
        .button("Open layout from typed path…")
        .on_hover_text("Type the path instead of using the system dialog")
        .clicked()
    {
        cmds.push(AppCommand::ChooseFileTyped(FilePurpose::OpenLayout));
    }
    if ui
        .add(Button::new("Save layout…").shortcut_text(sc("S")))
        .clicked()
    {
        cmds.push(AppCommand::ChooseFile(FilePurpose::SaveLayout));
    }
    if ui
        .button("Save layout to typed path…")
        .on_hover_text("Ctrl+Shift+S")
        .clicked()
    {
        cmds.push(AppCommand::ChooseFileTyped(FilePurpose::SaveLayout));
    }
    ui.separator();
    ui.menu_button("Export picture (PNG)", |ui| {
        for kind in [ExportKind::WindowPng, ExportKind::ViewPng] {
            if ui.button(kind.label()).clicked() {
                cmds.push(AppCommand::ChooseFile(FilePurpose::Export(kind)));
            }
        }
        for id in plots.visible_plot_ids() {
            let kind = ExportKind::PlotPng(id);
            if ui.button(kind.label()).clicked() {
                cmds.push(AppCommand::ChooseFile(FilePurpose::Export(kind)));
            }
        }
    });
    ui.menu_button("Export report (CSV)", |ui| {
        for kind in CSV_EXPORTS {
            let available = match kind {
                ExportKind::PosesCsv | ExportKind::SummaryCsv => cx.accuracy.shown.is_some(),
                ExportKind::CalibrationCsv => !cx.runs.calibration.calibration_records.is_empty(),
                ExportKind::KalmanCsv => cx
                    .runs
                    .kalman
                    .outcome
                    .as_ref()
                    .is_some_and(|o| o.kalman.is_some() || o.kalman6.is_some()),
                ExportKind::OptimisationCsv => !cx.runs.optimisation.optimisation_points.is_empty(),
                ExportKind::ProtocolCsv => cx
                    .runs
                    .protocol
                    .outcome
                    .as_ref()
                    .is_some_and(|o| o.protocol.is_some()),
                _ => true,
            };
            if ui
                .add_enabled(available, Button::new(kind.label()))
                .clicked()
            {
                cmds.push(AppCommand::ChooseFile(FilePurpose::Export(kind)));
            }
        }
    });
    ui.separator();
    if ui.button("Quit").clicked() {
        ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
    }
}

fn edit_menu_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let ctx = ui.ctx().clone();
    let undo = egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::Z);
    let redo = egui::KeyboardShortcut::new(
        egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
        egui::Key::Z,
    );
    if ui
        .add_enabled(
            cx.history.can_undo(),
            Button::new("Undo").shortcut_text(ctx.format_shortcut(&undo)),
        )
        .clicked()
    {
        cmds.push(AppCommand::Undo);
    }
    if ui
        .add_enabled(
            cx.history.can_redo(),
            Button::new("Redo").shortcut_text(ctx.format_shortcut(&redo)),
        )
        .clicked()
    {
        cmds.push(AppCommand::Redo);
    }
    ui.separator();
    if ui.button("Add coil").clicked() {
        cmds.push(AppCommand::AddCoil);
    }
    let sel = cx.ui_state.selected_coil;
    if ui
        .add_enabled(sel.is_some(), Button::new("Duplicate selected coil"))
        .clicked()
        && let Some(s) = sel
    {
        cmds.push(AppCommand::DuplicateCoil(s));
    }
    if ui
        .add_enabled(
            sel.is_some(),
            Button::new("Remove selected coil").shortcut_text("Del"),
        )
        .clicked()
        && let Some(s) = sel
    {
        cmds.push(AppCommand::RemoveCoil(s));
    }
}

fn parse_shortcut(key: &str) -> egui::KeyboardShortcut {
    let k = egui::Key::from_name(key).unwrap_or(egui::Key::O);
    egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, k)
}
