//! A heat map of the selected measure over one z layer of the test grid.

use super::{PlotGrid, PlotsState, panel_plot, plot_title_ui, record_rect};
use crate::gui::accuracy_view::{color_scale, pose_values, values_caption};
use crate::gui::commands::AppCommand;
use crate::gui::panel_context::PanelContext;
use crate::gui::view3d::Colormap;
use crate::sim::test_volume::GridSpec;
use egui::Color32;
use egui_plot::{PlotImage, PlotPoint, Text};

/// Draws the layer picker and the heat map.
pub fn slice_ui(
    cx: &PanelContext<'_>,
    plots: &mut PlotsState,
    ui: &mut egui::Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let Some(result) = &cx.accuracy.shown else {
        return;
    };
    let Some(grid) = result.request.volume.grid else {
        ui.label("The test volume is not a grid, so it has no slices.");
        return;
    };
    let s = cx.ui_state.display;
    let nz = grid.count[2];
    plots.slice_layer = plots.slice_layer.min(nz.saturating_sub(1));
    ui.horizontal(|ui| {
        let l = ui.label("layer");
        let z_of = |k: usize| grid.min_mm[2] + k as f64 * grid.step_mm[2];
        egui::ComboBox::from_id_salt("slice-layer")
            .selected_text(format!("z = {:.0} mm", z_of(plots.slice_layer)))
            .show_ui(ui, |ui| {
                for k in 0..nz {
                    ui.selectable_value(
                        &mut plots.slice_layer,
                        k,
                        format!("z = {:.0} mm", z_of(k)),
                    );
                }
            })
            .response
            .labelled_by(l.id)
            .on_hover_text("The z layer of the test grid shown in the heat map");
        ui.checkbox(
            &mut plots.slice_common_scale,
            "same colour scale for all layers",
        )
        .on_hover_text(
            "Off: each layer's colours span its own values (0 to its 95th percentile; a signed \
             map, ± the 95th percentile of its magnitudes)",
        );
    });
    let values = pose_values(result, s.measure, s.map_mode);
    let per_layer = grid.count[0] * grid.count[1];
    let k = plots.slice_layer;
    let layer: Vec<f64> = values
        .get(k * per_layer..(k + 1) * per_layer)
        .map(<[f64]>::to_vec)
        .unwrap_or_default();
    let (lo, hi, cmap) = if plots.slice_common_scale {
        color_scale(&values, s.map_mode)
    } else {
        color_scale(&layer, s.map_mode)
    };
    let caption = values_caption(result, s.measure, s.map_mode);
    let id = "slice";
    plot_title_ui(ui, id, &format!("Slice: {caption}"), cmds);
    let mapping = move |v: f64| -> Color32 {
        if v.is_finite() {
            Color32::from(cmap.sample(((v - lo) / (hi - lo)) as f32))
        } else {
            Color32::GRAY
        }
    };
    let (nx, ny) = (grid.count[0], grid.count[1]);
    let texture = SliceTexture::update(
        &mut plots.slice_texture,
        ui.ctx(),
        layer_image(&layer, nx, ny, mapping),
    );
    let cell_mm = [grid.step_mm[0], grid.step_mm[1]];
    let centre = PlotPoint::new(
        grid.min_mm[0] + (nx as f64 - 1.0) * cell_mm[0] / 2.0,
        grid.min_mm[1] + (ny as f64 - 1.0) * cell_mm[1] / 2.0,
    );
    let size = egui::vec2(
        (nx as f64 * cell_mm[0]) as f32,
        (ny as f64 * cell_mm[1]) as f32,
    );
    let labels = per_layer <= 15 * 15;
    let side = ui
        .available_width()
        .min(ui.available_height() - 60.0)
        .max(220.0);
    // No grid lines: egui_plot paints images below its grid, and the map's cells are its grid.
    let resp = panel_plot(id, side, PlotGrid::Off)
        .data_aspect(1.0)
        .x_axis_label("x (mm)")
        .y_axis_label("y (mm)")
        .allow_scroll(false)
        .show(ui, |p| {
            p.image(PlotImage::new(caption.clone(), texture, centre, size).allow_hover(false));
            if labels {
                for (k, &v) in layer.iter().enumerate() {
                    let at = PlotPoint::new(
                        grid.min_mm[0] + (k % nx) as f64 * cell_mm[0],
                        grid.min_mm[1] + (k / nx) as f64 * cell_mm[1],
                    );
                    let text = if v.is_finite() {
                        format!("{v:.1}")
                    } else {
                        "—".into()
                    };
                    let rich = egui::RichText::new(text)
                        .monospace()
                        .color(label_color(mapping(v)));
                    p.text(Text::new(caption.clone(), at, rich).allow_hover(false));
                }
            }
            // The grid point under the pointer: its position and value.
            p.pointer_coordinate()
                .and_then(|c| grid_point_under(&grid, [c.x, c.y]))
                .map(|(k, at)| (at, layer.get(k).copied().unwrap_or(f64::NAN)))
        });
    if let Some(([x, y], v)) = resp.inner {
        resp.response.clone().on_hover_ui_at_pointer(|ui| {
            ui.label(format!("x = {x:.0} mm, y = {y:.0} mm: {v:.3} ({caption})"));
        });
    }
    record_rect(plots, id, resp.response.rect);
    color_bar_ui(ui, cmap, lo, hi, &caption);
}

/// The layer's colours as an image, one texel a grid point: `values[j·nx + i]` (point i along
/// x, j along y) in texel (i, ny − 1 − j), since an image's first row is its top (the largest y).
fn layer_image(
    values: &[f64],
    nx: usize,
    ny: usize,
    colour: impl Fn(f64) -> Color32,
) -> egui::ColorImage {
    let pixels = (0..ny)
        .rev()
        .flat_map(|j| j * nx..(j + 1) * nx)
        .map(|k| colour(values.get(k).copied().unwrap_or(f64::NAN)))
        .collect();
    egui::ColorImage::new([nx, ny], pixels)
}

/// The grid point of the layer whose cell (the square of one step around it) holds the plot
/// point `p_mm` (x, y in mm): its index `j·nx + i` and position (mm); `None` outside the grid.
fn grid_point_under(grid: &GridSpec, p_mm: [f64; 2]) -> Option<(usize, [f64; 2])> {
    let mut ij = [0_usize; 2];
    let mut at = [0.0; 2];
    for a in 0..2 {
        let t = ((p_mm[a] - grid.min_mm[a]) / grid.step_mm[a]).round();
        if !(0.0..grid.count[a] as f64).contains(&t) {
            return None;
        }
        ij[a] = t as usize;
        at[a] = grid.min_mm[a] + t * grid.step_mm[a];
    }
    Some((ij[1] * grid.count[0] + ij[0], at))
}

/// Black or white, whichever reads on a tile of colour `fill` (by its luminance, as egui_plot's
/// heat map labels do).
fn label_color(fill: Color32) -> Color32 {
    let luminance =
        0.2126 * f32::from(fill.r()) + 0.7152 * f32::from(fill.g()) + 0.0722 * f32::from(fill.b());
    if luminance < 140.0 {
        Color32::WHITE
    } else {
        Color32::BLACK
    }
}

/// The slice's colours as a texture, one texel a grid point, drawn magnified without
/// filtering: one quad where egui_plot's heat map, a mesh of two triangles a grid point, cost
/// the software rasteriser 1.9 ms more a frame (measured side by side on the slice tab, README
/// "Screenshots and benchmark"). Uploaded again only when its colours change.
pub struct SliceTexture {
    image: egui::ColorImage,
    handle: egui::TextureHandle,
}

impl SliceTexture {
    /// The id of a texture showing `image`: `cached`'s, updated if its pixels differ.
    pub fn update(
        cached: &mut Option<SliceTexture>,
        ctx: &egui::Context,
        image: egui::ColorImage,
    ) -> egui::TextureId {
        match cached {
            Some(t) => {
                if t.image != image {
                    t.handle.set(image.clone(), egui::TextureOptions::NEAREST);
                    t.image = image;
                }
                t.handle.id()
            }
            None => {
                let handle =
                    ctx.load_texture("slice-map", image.clone(), egui::TextureOptions::NEAREST);
                let id = handle.id();
                *cached = Some(SliceTexture { image, handle });
                id
            }
        }
    }
}

/// A horizontal colour bar with its range.
pub fn color_bar_ui(ui: &mut egui::Ui, cmap: Colormap, lo: f64, hi: f64, caption: &str) {
    ui.horizontal(|ui| {
        ui.label(format!("{lo:.2}"));
        let (rect, _) = ui.allocate_exact_size(egui::vec2(200.0, 14.0), egui::Sense::hover());
        // One mesh of abutting quads: no seams, and no feathered edge per step.
        let n = 50;
        let mut mesh = egui::Mesh::default();
        for i in 0..n {
            let x = |k: usize| rect.left() + k as f32 / n as f32 * rect.width();
            let r = egui::Rect::from_x_y_ranges(x(i)..=x(i + 1), rect.y_range());
            let t = (i as f32 + 0.5) / n as f32;
            mesh.add_colored_rect(r, Color32::from(cmap.sample(t)));
        }
        ui.painter().add(mesh);
        ui.label(format!("≥ {hi:.2}  {caption}"));
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_images_top_left_texel_is_the_grid_point_of_least_x_and_greatest_y() {
        // 3 × 2 points, value = index; colour = the value in the red channel.
        let values: Vec<f64> = (0..6).map(f64::from).collect();
        let img = layer_image(&values, 3, 2, |v| Color32::from_rgb(v as u8, 0, 0));
        assert_eq!(img.size, [3, 2]);
        let red: Vec<u8> = img.pixels.iter().map(|c| c.r()).collect();
        // Top row: j = 1 (indices 3, 4, 5); bottom row: j = 0.
        assert_eq!(red, vec![3, 4, 5, 0, 1, 2]);
    }

    #[test]
    fn the_point_under_the_pointer_is_the_nearest_grid_point_and_none_outside() {
        let g = GridSpec::PAPER;
        // (−250, −250) is point 0; (−240, −190) is nearest to (−250, −200): i = 0, j = 1.
        assert_eq!(
            grid_point_under(&g, [-250.0, -250.0]),
            Some((0, [-250.0, -250.0]))
        );
        assert_eq!(
            grid_point_under(&g, [-240.0, -190.0]),
            Some((11, [-250.0, -200.0]))
        );
        // The last point, and just inside its cell.
        assert_eq!(
            grid_point_under(&g, [274.0, 274.0]),
            Some((120, [250.0, 250.0]))
        );
        // Past the outer half-step, on either side.
        assert_eq!(grid_point_under(&g, [276.0, 0.0]), None);
        assert_eq!(grid_point_under(&g, [0.0, -276.0]), None);
    }
}
