//! The workbench's colours and panel frames, chosen so that software rendering stays interactive.
//!
//! With lavapipe/llvmpipe (no GPU), every full-window layer that egui's fragment shader draws
//! costs about 35 ms per frame at 1560 × 960 on 2 cores (measured with `view3d_demo --blank 1`
//! against `--blank 2`: an unfilled and a filled central panel, 10 ms against 45 ms a frame), while
//! clearing the window is almost free. So the window is cleared to the panel colour
//! ([`clear_color`]), no panel fills its own rectangle ([`panel_frame`]), the 3D view draws no
//! background of its own, and the plots draw no background rectangle: each pixel of the window is
//! shaded about once. Widgets have square corners: a rounded, feathered button is some eighty
//! thin triangles where a square one is about ten, and the rasteriser's cost per triangle is what
//! the layout panel's seventy-odd drag values add up to (`emtsim bench --gui`, release build,
//! Xvfb + llvmpipe: frame median 37 ms with egui's rounded widgets, 28 ms with square ones; 94 ms
//! before the fills were removed). The panel colour is the 3D view's background, the dark blue-grey its coil,
//! point and line colours are chosen for.

use egui::{Color32, Frame, Style};

/// The colour of every panel and of the 3D view's background.
pub const PANEL_FILL: Color32 = super::view3d::BACKGROUND;

/// Sets the workbench's visuals on `ctx`: egui's dark theme whatever the system's (the 3D view
/// and its colour maps are made for a dark background), with [`PANEL_FILL`] as the panel colour
/// (windows, menus and tooltips keep their own fills, they are small) and square widget corners.
pub fn apply(ctx: &egui::Context) {
    ctx.set_theme(egui::Theme::Dark);
    ctx.style_mut_of(egui::Theme::Dark, |style| {
        style.visuals.panel_fill = PANEL_FILL;
        let w = &mut style.visuals.widgets;
        for v in [
            &mut w.noninteractive,
            &mut w.inactive,
            &mut w.hovered,
            &mut w.active,
            &mut w.open,
        ] {
            v.corner_radius = egui::CornerRadius::ZERO;
        }
    });
}

/// The colour eframe clears the window to before egui draws (gamma-space RGBA in 0…1, as
/// `eframe::App::clear_color` wants it).
pub fn clear_color() -> [f32; 4] {
    PANEL_FILL.to_normalized_gamma_f32()
}

/// The frame of a side, top or bottom panel without its fill (the window is already cleared to
/// that colour).
pub fn panel_frame(style: &Style) -> Frame {
    Frame::side_top_panel(style).fill(Color32::TRANSPARENT)
}

/// The frame of the central panel without its fill.
pub fn central_frame(style: &Style) -> Frame {
    Frame::central_panel(style).fill(Color32::TRANSPARENT)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clear_colour_is_the_panel_colour_in_gamma_space() {
        let [r, g, b, a] = clear_color();
        let back = Color32::from_rgba_unmultiplied(
            (r * 255.0).round() as u8,
            (g * 255.0).round() as u8,
            (b * 255.0).round() as u8,
            (a * 255.0).round() as u8,
        );
        assert_eq!(back, PANEL_FILL);
    }

    #[test]
    fn panel_frames_keep_their_margins_and_drop_the_fill() {
        let style = Style::default();
        let f = panel_frame(&style);
        assert_eq!(f.fill, Color32::TRANSPARENT);
        assert_eq!(f.inner_margin, Frame::side_top_panel(&style).inner_margin);
        let c = central_frame(&style);
        assert_eq!(c.fill, Color32::TRANSPARENT);
        assert_eq!(c.inner_margin, Frame::central_panel(&style).inner_margin);
    }
}
