//! The *model error* entry of the 3D view's map-mode selector and its note (see
//! [`super::model_error`] for what the map shows).

use super::panel_context::PanelContext;
use super::state::MapMode;
use egui::{RichText, Ui};

/// The *model error (dipole)* entry of the map-mode picker, beside Monte-Carlo and CRLB.
pub fn map_mode_button_ui(_cx: &PanelContext<'_>, mode: &mut MapMode, ui: &mut Ui) {
    ui.selectable_value(mode, MapMode::ModelError, MapMode::ModelError.label())
        .on_hover_text(
            "What the paper's dipole model costs for this layout: noise-free voltages of the \
             coils' own field models (Transmitter and sensor, field model), solved with the dipole model",
        );
}

/// A line under the toolbar while the model error is shown: its summary, or why there is none.
pub fn map_mode_note_ui(cx: &PanelContext<'_>, ui: &mut Ui) {
    if cx.ui_state.display.map_mode != MapMode::ModelError {
        return;
    }
    let Some(result) = &cx.accuracy.shown else {
        return;
    };
    match &result.model_error {
        None => {
            ui.colored_label(
                ui.visuals().warn_fg_color,
                "Every coil is a dipole, so the dipole model has no error here: choose a field \
                 model (loop, solenoid, spiral) under Transmitter and sensor.",
            );
        }
        Some(m) => {
            let (s, failed) = m.position_summary();
            ui.label(
                RichText::new(format!(
                    "Noise-free, {} truth solved as dipoles{}: position error mean {:.3} mm, p95 {:.3} mm, max {:.3} mm; {} failed",
                    result.request.layout.model_name(),
                    if m.is_six_dof() { " (the 6-DOF sensor)" } else { "" },
                    s.mean,
                    s.p95,
                    s.max,
                    failed
                ))
                .small(),
            );
        }
    }
}
