//! Helpers shared by the workbench's integration tests (feature `gui`).

use egui::Modifiers;
use egui_kittest::Harness;
use emtsim::gui::WorkbenchApp;

/// A primary-button drag from `from` to `to` in `steps` pointer moves, one frame each, then the
/// release and two frames for the app to apply it.
pub fn mouse_drag(
    h: &mut Harness<'static, WorkbenchApp>,
    from: egui::Pos2,
    to: egui::Pos2,
    steps: usize,
) {
    let press = |h: &mut Harness<'static, WorkbenchApp>, pos, pressed| {
        h.event(egui::Event::PointerButton {
            pos,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: Modifiers::NONE,
        })
    };
    h.hover_at(from);
    h.step();
    press(h, from, true);
    h.step();
    for k in 1..=steps {
        h.hover_at(from + (to - from) * (k as f32 / steps as f32));
        h.step();
    }
    press(h, to, false);
    h.step();
    h.step();
}
