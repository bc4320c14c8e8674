//! The central panel: a toolbar (error measure, map mode, camera presets, PNG export) above the 3D
//! view. The view's events become [`AppCommand`]s; a coil drag is one undo step.

use super::commands::AppCommand;
use super::document::{ErrorMeasure, MapMode};
use super::export::ExportKind;
use super::file_dialog::FilePurpose;
use super::panel_context::PanelContext;
use super::state::DisplaySettings;
use super::view3d::{Scene, View3d, ViewEvent};
use crate::sim::direction::closest_equivalent;
use egui::{RichText, Ui};

/// The merge key of a drag of coil `index` in the 3D view.
pub fn view_drag_key(index: usize) -> egui::Id {
    egui::Id::unique(("view3d-coil-drag", index))
}

/// The merge key of a drag of distorter `index` in the 3D view.
pub fn view_distorter_drag_key(index: usize) -> egui::Id {
    egui::Id::unique(("view3d-distorter-drag", index))
}

/// Draws the toolbar and the view of `scene` from the read-only context `cx`; the view's
/// events become commands. Without a GPU adapter the view draws its flat fallback (no lighting,
/// no depth) and still moves, tilts and selects coils.
pub fn view_panel_ui(
    cx: &PanelContext<'_>,
    view: &mut View3d,
    scene: &Scene,
    ui: &mut Ui,
    cmds: &mut Vec<AppCommand>,
) {
    toolbar_ui(cx, ui, cmds);
    ui.separator();
    if !cx.gpu_available {
        no_gpu_ui(ui);
    }
    let (accuracy, display) = (cx.map_accuracy, cx.ui_state.display);
    let hover = |i: usize| super::scene::point_hover_text(accuracy, display, i);
    for e in view.ui_with_hover(ui, scene, &hover) {
        cmds.extend(view_event_commands(&cx.doc.layout, e));
    }
}

/// The commands of one event of the 3D view on `layout`. A move or tilt is an [`AppCommand::EditCoil`]
/// merged into one undo step per drag; a tilt's axis angles become the representation closest
/// to the coil's own (`sim::direction::closest_equivalent`), so the table's φ and θ move
/// continuously instead of jumping to the normalised pair.
pub fn view_event_commands(layout: &crate::sim::Layout, e: ViewEvent) -> Vec<AppCommand> {
    let edit = |index: usize, coil: crate::sim::TransmitterCoil| {
        vec![
            AppCommand::BeginViewDrag(view_drag_key(index)),
            AppCommand::EditCoil {
                index,
                coil,
                merge: Some(view_drag_key(index)),
            },
            AppCommand::SelectCoil(Some(index)),
        ]
    };
    match e {
        ViewEvent::SelectCoil(s) => vec![AppCommand::SelectCoil(s)],
        ViewEvent::MoveCoil { index, centre_m } => match layout.coils.get(index) {
            Some(c) => {
                let mut c = c.clone();
                c.position = centre_m;
                edit(index, c)
            }
            None => Vec::new(),
        },
        ViewEvent::RotateCoil {
            index,
            phi_rad,
            theta_rad,
        } => match layout.coils.get(index) {
            Some(c) => {
                let mut c = c.clone();
                (c.phi, c.theta) = closest_equivalent(phi_rad, theta_rad, c.phi, c.theta);
                edit(index, c)
            }
            None => Vec::new(),
        },
        ViewEvent::DragFinished { .. } | ViewEvent::DistorterDragFinished { .. } => {
            vec![AppCommand::EndEdit]
        }
        ViewEvent::MoveDistorter { index, centre_m } => {
            match super::distorter_panel::moved_distorter(layout, index, centre_m) {
                Some(l) => {
                    let key = view_distorter_drag_key(index);
                    vec![
                        AppCommand::BeginViewDrag(key),
                        AppCommand::EditLayout {
                            layout: Box::new(l),
                            merge: Some(key),
                        },
                    ]
                }
                None => Vec::new(),
            }
        }
    }
}

fn no_gpu_ui(ui: &mut Ui) {
    ui.label(
        RichText::new(
            "No GPU adapter was found: the 3D view is drawn flat, without lighting or depth \
             (wgpu needs Vulkan, OpenGL ES or Metal; on Linux install the lavapipe software \
             driver, e.g. `apt-get install mesa-vulkan-drivers`). Everything else works.",
        )
        .small()
        .color(ui.visuals().warn_fg_color),
    );
}

fn toolbar_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let s = &cx.doc.settings;
    let shown = cx.ui_state.display;
    ui.horizontal_wrapped(|ui| {
        let label = ui.label("Show");
        // A 6-DOF sensor's maps offer its measures; the choice stands for its counterpart on a
        // one-coil map (`accuracy_view::shown_measure`).
        let six_dof = cx
            .accuracy
            .shown
            .as_ref()
            .is_some_and(|r| super::accuracy_view::six_dof_values(r, shown.map_mode));
        let mut measure = shown.measure.for_sensor(six_dof);
        let picked = measure;
        egui::ComboBox::from_id_salt("measure-picker")
            .selected_text(measure.label())
            .show_ui(ui, |ui| {
                for m in ErrorMeasure::all_for(six_dof) {
                    ui.selectable_value(&mut measure, m, m.label());
                }
            })
            .response
            .labelled_by(label.id)
            .on_hover_text("The error measure of the map, the histograms and the slice");
        let mut mode = shown.map_mode;
        let crlb_ok = cx.accuracy.shown.as_ref().is_some_and(|r| r.crlb.is_some());
        let metal_ok = cx
            .accuracy
            .shown
            .as_ref()
            .is_some_and(|r| r.distortion.is_some());
        // One picker, not a row of buttons: four modes side by side overflow the toolbar of a
        // narrow view (the labels wrapped inside their buttons).
        let map_label = ui.label("map");
        egui::ComboBox::from_id_salt("map-mode-picker")
            .selected_text(mode.label())
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut mode, MapMode::MonteCarlo, MapMode::MonteCarlo.label())
                    .on_hover_text(
                        "Error of one noisy solve per pose (the paper's Table 3 experiment)",
                    );
                ui.add_enabled_ui(crlb_ok || mode == MapMode::Crlb, |ui| {
                    ui.selectable_value(&mut mode, MapMode::Crlb, MapMode::Crlb.label())
                        .on_hover_text(
                            "Cramér–Rao lower bound of the standard deviation at each pose \
                             (needs noise)",
                        );
                });
                ui.add_enabled_ui(metal_ok || mode == MapMode::Distortion, |ui| {
                    ui.selectable_value(
                        &mut mode,
                        MapMode::Distortion,
                        MapMode::Distortion.label(),
                    )
                    .on_hover_text(
                        "Error with the layout's distorters minus the error without (same noise \
                         draw); rings mark the poses the tracker flags (needs a distorter)",
                    );
                });
                super::model_error_ui::map_mode_button_ui(cx, &mut mode, ui);
            })
            .response
            .labelled_by(map_label.id)
            .on_hover_text("What the map shows at each pose");
        // The stored choice changes only when the user picks another measure (not because the
        // shown one stands for it on this sensor).
        if measure != picked || mode != shown.map_mode {
            cmds.push(AppCommand::SetDisplay(DisplaySettings {
                measure: if measure != picked {
                    measure
                } else {
                    shown.measure
                },
                map_mode: mode,
            }));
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
    if shown.map_mode == MapMode::Crlb && !s.noise_enabled {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            "The CRLB needs noise: switch noise on in the layout panel.",
        );
    }
    if shown.map_mode == MapMode::Distortion {
        match cx
            .accuracy
            .shown
            .as_ref()
            .and_then(|r| r.distortion.as_ref())
        {
            Some(m) => {
                ui.label(
                    RichText::new(format!(
                        "{} (rings: flagged)",
                        super::distortion_map::detection_line(m)
                    ))
                    .small(),
                );
            }
            None => {
                ui.colored_label(
                    ui.visuals().warn_fg_color,
                    "The distortion map needs a distorter: add one in the layout panel.",
                );
            }
        }
    }
    super::model_error_ui::map_mode_note_ui(cx, ui);
    let six_dof = cx.accuracy.shown.as_ref().is_some_and(|r| r.is_six_dof());
    if shown.map_mode == MapMode::Crlb
        && shown.measure.for_sensor(six_dof) == ErrorMeasure::PhiThetaSum
    {
        ui.label(
            RichText::new("The CRLB bounds the axis angle; |Δφ|+|Δθ| shows the axis bound.")
                .small()
                .weak(),
        );
    }
}
