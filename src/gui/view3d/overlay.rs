//! The 2D overlay painted by egui over the 3D view: axis labels (projected), the scale bar,
//! the view toolbar with its help text.

use glam::Vec3;

use super::camera::{PresetView, Projector};

/// Length of the drawn world axes (m).
pub const AXIS_LENGTH_M: f32 = 0.1;

/// Help shown on the toolbar's "?" (and in the README): the mouse and keyboard controls.
pub const HELP_TEXT: &str = "\
Left-drag empty space: orbit · Right/middle-drag or Shift+left-drag: pan · Wheel: zoom towards the cursor
Double-click empty space: reset the view
Click a coil: select it · Click empty space: deselect
Drag a coil: move it in the view plane (it keeps its distance from the camera)
  hold X, Y or Z while dragging: move along that world axis only
  hold Alt while dragging: move along the world axis closest to the mouse motion
Drag the yellow knob beside the selected coil (on its axis, or off the body when the axis
  points at the camera): tilt the coil
Ctrl+wheel over the view: turn the selected coil about z (Δφ = 5° per notch)
Shift+wheel over the view: tilt the selected coil (Δθ = 5° per notch)
Hover a coil or a grid point: its values";

/// Labels "X", "Y", "Z" at the tips of the world axes drawn from the origin.
pub fn axis_labels_ui(painter: &egui::Painter, projector: &Projector) {
    let font = egui::FontId::proportional(14.0);
    for (name, dir, color) in [
        ("X", Vec3::X, egui::Color32::from_rgb(255, 110, 110)),
        ("Y", Vec3::Y, egui::Color32::from_rgb(110, 230, 110)),
        ("Z", Vec3::Z, egui::Color32::from_rgb(120, 160, 255)),
    ] {
        if let Some((p, depth)) = projector.project(dir * AXIS_LENGTH_M * 1.12)
            && (0.0..=1.0).contains(&depth)
        {
            painter.text(p, egui::Align2::CENTER_CENTER, name, font.clone(), color);
        }
    }
}

/// The longest of 1, 2, 5 × 10ⁿ mm whose on-screen length at `points_per_metre` is at most
/// `max_pt`; `None` when even 1 µm would be longer or the scale is degenerate.
pub fn nice_scale_length_mm(points_per_metre: f32, max_pt: f32) -> Option<f32> {
    if !(points_per_metre.is_finite() && points_per_metre > 0.0) {
        return None;
    }
    let max_mm = max_pt / points_per_metre * 1000.0;
    let exp = max_mm.log10().floor();
    let base = 10f32.powf(exp);
    let best = [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * base)
        .find(|&len| len <= max_mm)?;
    (best >= 1e-3).then_some(best)
}

/// A scale bar in the bottom-left corner of the view: the length of a nice number of mm at
/// the orbit centre's depth (`points_per_metre` there).
pub fn scale_bar_ui(painter: &egui::Painter, rect: egui::Rect, points_per_metre: f32) {
    let Some(len_mm) = nice_scale_length_mm(points_per_metre, (rect.width() * 0.25).min(200.0))
    else {
        return;
    };
    let len_pt = len_mm / 1000.0 * points_per_metre;
    let y = rect.bottom() - 16.0;
    let x0 = rect.left() + 16.0;
    let stroke = egui::Stroke::new(2.0, egui::Color32::from_gray(230));
    painter.line_segment([egui::pos2(x0, y), egui::pos2(x0 + len_pt, y)], stroke);
    for x in [x0, x0 + len_pt] {
        painter.line_segment([egui::pos2(x, y - 5.0), egui::pos2(x, y + 5.0)], stroke);
    }
    let label = if len_mm >= 1.0 {
        format!("{len_mm:.0} mm (at the orbit centre)")
    } else {
        format!("{len_mm} mm (at the orbit centre)")
    };
    painter.text(
        egui::pos2(x0, y - 8.0),
        egui::Align2::LEFT_BOTTOM,
        label,
        egui::FontId::proportional(12.0),
        egui::Color32::from_gray(230),
    );
}

/// What the toolbar asked for this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ToolbarAction {
    /// A preset view was clicked.
    pub preset: Option<PresetView>,
    /// "Reset" was clicked.
    pub reset: bool,
}

/// The toolbar in the top-left corner: preset views, reset, and the help text on hover.
pub fn toolbar_ui(ui: &mut egui::Ui, rect: egui::Rect) -> ToolbarAction {
    let mut action = ToolbarAction::default();
    let bar = egui::Rect::from_min_size(rect.min + egui::vec2(8.0, 8.0), egui::vec2(360.0, 28.0));
    ui.scope_builder(egui::UiBuilder::new().max_rect(bar), |ui| {
        ui.horizontal(|ui| {
            for view in PresetView::ALL {
                let tip = match view {
                    PresetView::Top => "Look down the −z axis (x right, y up)",
                    PresetView::Front => "Look along +y (x right, z up)",
                    PresetView::Side => "Look along −x (y right, z up)",
                    PresetView::Iso => "Oblique view from +x, −y, above",
                };
                if ui.small_button(view.name()).on_hover_text(tip).clicked() {
                    action.preset = Some(view);
                }
            }
            if ui
                .small_button("Reset")
                .on_hover_text("Fit the whole scene (oblique view)")
                .clicked()
            {
                action.reset = true;
            }
            ui.small_button("?").on_hover_text(HELP_TEXT);
        });
    });
    action
}

#[cfg(test)]
mod tests {
    use super::nice_scale_length_mm;

    #[test]
    fn scale_lengths_are_one_two_five() {
        // 1000 pt/m = 1 pt/mm: at most 200 pt → 200 mm.
        assert_eq!(nice_scale_length_mm(1000.0, 200.0), Some(200.0));
        assert_eq!(nice_scale_length_mm(1000.0, 160.0), Some(100.0));
        assert_eq!(nice_scale_length_mm(1000.0, 60.0), Some(50.0));
        // 10 pt/mm, 150 pt → 15 mm → 10 mm.
        assert_eq!(nice_scale_length_mm(10_000.0, 150.0), Some(10.0));
        assert_eq!(nice_scale_length_mm(0.0, 150.0), None);
    }
}
