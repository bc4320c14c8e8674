//! The central panel: a toolbar (error measure, map mode, camera presets, PNG export) above the 3D
//! view. The view's events become [`AppCommand`]s; a coil drag is one undo step.

use super::app::WorkbenchApp;
use super::commands::AppCommand;
use super::document::{ErrorMeasure, MapMode};
use super::export::ExportKind;
use super::file_dialog::FilePurpose;
use super::view3d::ViewEvent;
use egui::{RichText, Ui};

/// The merge key of a drag of coil `index` in the 3D view.
pub fn view_drag_key(index: usize) -> egui::Id {
    egui::Id::unique(("view3d-coil-drag", index))
}

/// Draws the toolbar and the view.
pub fn view_panel_ui(app: &mut WorkbenchApp, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    toolbar_ui(app, ui, cmds);
    ui.separator();
    if !app.gpu_available {
        no_gpu_ui(ui);
        return;
    }
    let scene = app.take_scene();
    let events = app.view.ui(ui, &scene);
    app.put_scene(scene);
    for e in events {
        match e {
            ViewEvent::SelectCoil(s) => cmds.push(AppCommand::SelectCoil(s)),
            ViewEvent::MoveCoil { index, centre_m } => {
                if let Some(c) = app.doc.layout.coils.get(index) {
                    let mut c = c.clone();
                    c.position = centre_m;
                    cmds.push(AppCommand::BeginViewDrag(view_drag_key(index)));
                    cmds.push(AppCommand::EditCoil {
                        index,
                        coil: c,
                        merge: Some(view_drag_key(index)),
                    });
                    cmds.push(AppCommand::SelectCoil(Some(index)));
                }
            }
            ViewEvent::RotateCoil {
                index,
                phi_rad,
                theta_rad,
            } => {
                if let Some(c) = app.doc.layout.coils.get(index) {
                    let mut c = c.clone();
                    c.phi = phi_rad;
                    c.theta = theta_rad;
                    cmds.push(AppCommand::BeginViewDrag(view_drag_key(index)));
                    cmds.push(AppCommand::EditCoil {
                        index,
                        coil: c,
                        merge: Some(view_drag_key(index)),
                    });
                    cmds.push(AppCommand::SelectCoil(Some(index)));
                }
            }
            ViewEvent::DragFinished { .. } => cmds.push(AppCommand::EndEdit),
        }
    }
}

fn no_gpu_ui(ui: &mut Ui) {
    ui.centered_and_justified(|ui| {
        ui.label(
            RichText::new(
                "No GPU adapter was found, so the 3D view cannot draw.\n\
                 (wgpu needs Vulkan, OpenGL ES or Metal; on Linux without a GPU install the \
                 lavapipe software driver, e.g. `apt-get install mesa-vulkan-drivers`.)\n\n\
                 Everything else — editing, live accuracy, plots, export — works.",
            )
            .size(15.0),
        );
    });
}

fn toolbar_ui(app: &WorkbenchApp, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let s = &app.doc.settings;
    ui.horizontal_wrapped(|ui| {
        let label = ui.label("Show");
        let mut measure = s.measure;
        egui::ComboBox::from_id_salt("measure-picker")
            .selected_text(measure.label())
            .show_ui(ui, |ui| {
                for m in ErrorMeasure::ALL {
                    ui.selectable_value(&mut measure, m, m.label());
                }
            })
            .response
            .labelled_by(label.id)
            .on_hover_text("The error measure of the map, the histograms and the slice");
        let mut mode = s.map_mode;
        let crlb_ok = app
            .accuracy
            .shown
            .as_ref()
            .is_some_and(|r| r.crlb.is_some());
        ui.selectable_value(&mut mode, MapMode::MonteCarlo, MapMode::MonteCarlo.label())
            .on_hover_text("Error of one noisy solve per pose (the paper's Table 3 experiment)");
        ui.add_enabled_ui(crlb_ok || mode == MapMode::Crlb, |ui| {
            ui.selectable_value(&mut mode, MapMode::Crlb, MapMode::Crlb.label())
                .on_hover_text(
                    "Cramér–Rao lower bound of the standard deviation at each pose (needs noise)",
                );
        });
        if measure != s.measure || mode != s.map_mode {
            let mut n = s.clone();
            n.measure = measure;
            n.map_mode = mode;
            cmds.push(AppCommand::EditSettings {
                settings: Box::new(n),
                merge: None,
            });
        }
        ui.separator();
        if ui
            .small_button("PNG")
            .on_hover_text("Export the 3D view as PNG")
            .clicked()
        {
            cmds.push(AppCommand::ChooseFile(FilePurpose::Export(
                ExportKind::ViewPng,
            )));
        }
    });
    if s.map_mode == MapMode::Crlb && !s.noise_enabled {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            "The CRLB needs noise: switch noise on in the layout panel.",
        );
    }
    if s.map_mode == MapMode::Crlb && s.measure == ErrorMeasure::PhiThetaSum {
        ui.label(
            RichText::new("The CRLB bounds the axis angle; |Δφ|+|Δθ| shows the axis bound.")
                .small()
                .weak(),
        );
    }
}
