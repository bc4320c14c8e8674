//! The colour legend drawn over the 3D view: title, a vertical gradient of the colour map, and
//! the values at its ends and middle.

use super::colormap::Colormap;

/// What the grid points' colours mean: `colormap` maps `min` (bottom) … `max` (top).
#[derive(Clone, Debug, PartialEq)]
pub struct ColorLegend {
    /// Title with its unit, e.g. "position error (mm)".
    pub title: String,
    /// Value at the bottom of the scale (colour at t = 0).
    pub min: f32,
    /// Value at the top of the scale (colour at t = 1).
    pub max: f32,
    /// The map the app coloured the points with.
    pub colormap: Colormap,
}

/// A value with about three significant digits, without an exponent for the ranges the
/// workbench shows (errors of 1e-4 … 1e4).
pub fn format_value(v: f32) -> String {
    if !v.is_finite() {
        return "–".to_owned();
    }
    let a = v.abs();
    if a == 0.0 {
        "0".to_owned()
    } else if !(1e-4..1e5).contains(&a) {
        format!("{v:.2e}")
    } else {
        let decimals = (2 - a.log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.decimals$}")
    }
}

/// The legend's parts laid out in a view: its frame, title and value labels, and the bar.
struct LegendLayout {
    frame: egui::Rect,
    title: std::sync::Arc<egui::Galley>,
    labels: [String; 3],
    bar: egui::Vec2,
}

/// Lays `legend` out in the top-right corner of `view_rect`, 12 points in from its edges.
fn layout(painter: &egui::Painter, view_rect: egui::Rect, legend: &ColorLegend) -> LegendLayout {
    let font = egui::FontId::proportional(12.0);
    let text_color = egui::Color32::from_gray(230);
    let bar = egui::vec2(16.0, (view_rect.height() * 0.35).clamp(60.0, 220.0));
    let margin = 12.0;
    let labels = [legend.max, 0.5 * (legend.min + legend.max), legend.min].map(format_value);
    let label_w = labels
        .iter()
        .map(|s| {
            painter
                .layout_no_wrap(s.clone(), font.clone(), text_color)
                .size()
                .x
        })
        .fold(0.0, f32::max);
    let title = painter.layout_no_wrap(legend.title.clone(), font, text_color);
    let width = (bar.x + 6.0 + label_w).max(title.size().x) + 2.0 * 8.0;
    let height = title.size().y + 6.0 + bar.y + 2.0 * 8.0;
    let frame = egui::Rect::from_min_size(
        egui::pos2(view_rect.right() - margin - width, view_rect.top() + margin),
        egui::vec2(width, height),
    );
    LegendLayout {
        frame,
        title,
        labels,
        bar,
    }
}

/// The rectangle [`legend_ui`] will cover in `view_rect` (drawing nothing), so that the camera
/// can be fitted beside it before it is drawn.
pub fn legend_rect(
    painter: &egui::Painter,
    view_rect: egui::Rect,
    legend: &ColorLegend,
) -> egui::Rect {
    layout(painter, view_rect, legend).frame
}

/// Draws `legend` in the top-right corner of `view_rect` and returns the rectangle it covers.
pub fn legend_ui(ui: &egui::Ui, view_rect: egui::Rect, legend: &ColorLegend) -> egui::Rect {
    let painter = ui.painter_at(view_rect);
    let font = egui::FontId::proportional(12.0);
    let text_color = egui::Color32::from_gray(230);
    let LegendLayout {
        frame,
        title,
        labels,
        bar,
    } = layout(&painter, view_rect, legend);
    painter.rect_filled(frame, 4.0, egui::Color32::from_black_alpha(150));
    let title_pos = frame.min + egui::vec2(8.0, 8.0);
    painter.galley(title_pos, title.clone(), text_color);
    let bar_rect = egui::Rect::from_min_size(
        egui::pos2(frame.left() + 8.0, title_pos.y + title.size().y + 6.0),
        bar,
    );
    // Gradient: a strip of quads with vertex colours, top = max.
    let steps = 32;
    let mut mesh = egui::Mesh::default();
    for k in 0..=steps {
        let t = k as f32 / steps as f32;
        let y = bar_rect.bottom() - t * bar_rect.height();
        let c: egui::Color32 = legend.colormap.sample(t).into();
        mesh.colored_vertex(egui::pos2(bar_rect.left(), y), c);
        mesh.colored_vertex(egui::pos2(bar_rect.right(), y), c);
        if k > 0 {
            let i = 2 * k as u32;
            mesh.add_triangle(i - 2, i - 1, i);
            mesh.add_triangle(i - 1, i + 1, i);
        }
    }
    painter.add(egui::Shape::mesh(mesh));
    painter.rect_stroke(
        bar_rect,
        0.0,
        egui::Stroke::new(1.0, egui::Color32::from_gray(200)),
        egui::StrokeKind::Outside,
    );
    for (label, y) in labels
        .iter()
        .zip([bar_rect.top(), bar_rect.center().y, bar_rect.bottom()])
    {
        painter.text(
            egui::pos2(bar_rect.right() + 6.0, y),
            egui::Align2::LEFT_CENTER,
            label,
            font.clone(),
            text_color,
        );
    }
    frame
}

#[cfg(test)]
mod tests {
    use super::format_value;

    #[test]
    fn values_keep_three_significant_digits() {
        assert_eq!(format_value(0.0), "0");
        assert_eq!(format_value(1.234_567), "1.23");
        assert_eq!(format_value(12.345), "12.3");
        assert_eq!(format_value(123.45), "123");
        assert_eq!(format_value(0.012_345), "0.0123");
        assert_eq!(format_value(-0.5), "-0.500");
        assert_eq!(format_value(f32::NAN), "–");
        assert_eq!(format_value(2.5e6), "2.50e6");
    }
}
