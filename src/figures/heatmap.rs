//! Per-layer heat maps: one x–y panel per z layer of a grid, every panel on the same colour scale,
//! with one colour bar (in the quantity's unit) beside them. Used for the per-layer error maps and
//! the CRLB maps of `emtsim report`.

use super::figure_style::{INK, MISSING, TextSizes, colour_map, text, titled};
use super::line_chart::{power_of_ten_label, tick_label};
use super::{FigureError, Result, finite_range, log_bounds, padded, render_png};
use plotters::prelude::*;

/// How values map to colours.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColourScale {
    /// Linear from the smallest to the largest value.
    Linear,
    /// Logarithmic over whole decades around the positive values (non-positive values get the
    /// lowest colour; with no positive value at all the figure is drawn linear).
    Log,
}

/// One z layer: values at the cells of a regular x–y grid.
#[derive(Clone, Debug, PartialEq)]
pub struct LayerGrid {
    /// Panel caption, e.g. `z = 50 mm`.
    pub label: String,
    /// Cell centres along x, mm, increasing and evenly spaced.
    pub x_mm: Vec<f64>,
    /// Cell centres along y, mm, increasing and evenly spaced.
    pub y_mm: Vec<f64>,
    /// `x_mm.len() × y_mm.len()` values, x fastest; NaN marks a cell without a value (grey).
    pub values: Vec<f64>,
}

impl LayerGrid {
    /// The value at cell (ix, iy).
    pub fn at(&self, ix: usize, iy: usize) -> f64 {
        self.values
            .get(iy * self.x_mm.len() + ix)
            .copied()
            .unwrap_or(f64::NAN)
    }

    /// Half the cell width along x and y, mm (10 mm for a single cell).
    fn half_cell(&self) -> (f64, f64) {
        let half = |v: &[f64]| {
            if v.len() > 1 {
                (v[1] - v[0]).abs() / 2.0
            } else {
                10.0
            }
        };
        (half(&self.x_mm), half(&self.y_mm))
    }
}

/// A figure of per-layer heat maps.
#[derive(Clone, Debug)]
pub struct LayerMaps {
    /// The title.
    pub title: String,
    /// The colour bar description with unit, e.g. `position error (mm)`.
    pub colour_label: String,
    /// The layers, drawn row by row.
    pub layers: Vec<LayerGrid>,
    /// Linear or log colours.
    pub scale: ColourScale,
    /// Fixed colour range in data units; `None` fits all layers.
    pub range: Option<(f64, f64)>,
    /// Panels per row.
    pub cols: usize,
    /// Image size, px.
    pub size: (u32, u32),
}

/// Width of the colour bar column, px at 800 px height.
const BAR_COLUMN_PX: f64 = 190.0;

impl LayerMaps {
    /// A figure of `layers`, 3 panels per row, log colours, 1650×1000 px (square panels for
    /// square grids of 6 layers).
    pub fn new(
        title: impl Into<String>,
        colour_label: impl Into<String>,
        layers: Vec<LayerGrid>,
    ) -> Self {
        Self {
            title: title.into(),
            colour_label: colour_label.into(),
            layers,
            scale: ColourScale::Log,
            range: None,
            cols: 3,
            size: (1650, 1000),
        }
    }

    /// The colour range in plotted units (log10 for a log scale).
    pub fn colour_range(&self) -> Result<(f64, f64)> {
        let all = || self.layers.iter().flat_map(|l| l.values.iter().copied());
        match self.scale {
            ColourScale::Linear => {
                let r = self
                    .range
                    .or_else(|| finite_range(all()))
                    .ok_or_else(|| FigureError::NoData(self.title.clone()))?;
                Ok(if r.1 > r.0 { r } else { padded(r, 0.0) })
            }
            ColourScale::Log => {
                let r = match self.range.filter(|r| r.0 > 0.0 && r.1 > r.0) {
                    Some(r) => r,
                    None => {
                        // From the 2nd percentile: a few near-zero cells must not stretch the
                        // scale over decades that hold almost nothing (they get the lowest colour).
                        let mut v: Vec<f64> = all().filter(|&v| v > 0.0 && v.is_finite()).collect();
                        v.sort_by(f64::total_cmp);
                        if v.is_empty() {
                            return Err(FigureError::NoData(self.title.clone()));
                        }
                        (
                            crate::sim::error_metrics::quantile_sorted(&v, 0.02),
                            v[v.len() - 1],
                        )
                    }
                };
                let (lo, hi) = log_bounds((r.0.max(r.1 * 1e-6), r.1));
                Ok((lo.log10(), hi.log10()))
            }
        }
    }

    /// The colour of value `v` for the colour range `range` (plotted units).
    pub fn colour_of(&self, v: f64, range: (f64, f64)) -> RGBColor {
        if !v.is_finite() {
            return MISSING;
        }
        let x = match self.scale {
            ColourScale::Linear => v,
            ColourScale::Log if v > 0.0 => v.log10(),
            ColourScale::Log => range.0,
        };
        colour_map((x - range.0) / (range.1 - range.0))
    }

    /// Renders the figure as a PNG of [`LayerMaps::size`].
    pub fn render(&self) -> Result<Vec<u8>> {
        if self.layers.is_empty() {
            return Err(FigureError::NoData(self.title.clone()));
        }
        let any = |f: fn(f64) -> bool| self.layers.iter().flat_map(|l| &l.values).any(|&v| f(v));
        if self.scale == ColourScale::Log
            && !any(|v| v > 0.0 && v.is_finite())
            && any(f64::is_finite)
        {
            // All values zero (e.g. noise-free errors): a log scale has nothing to show.
            return LayerMaps {
                scale: ColourScale::Linear,
                range: None,
                ..self.clone()
            }
            .render();
        }
        let range = self.colour_range()?;
        let sizes = TextSizes::for_height(self.size.1.min(self.size.0 * 2 / 3).max(800));
        render_png(self.size, |root| {
            let body = titled(root, &self.title, sizes.title)?;
            let bar_px = (BAR_COLUMN_PX * sizes.tick / 18.0) as u32;
            let (w, _) = body.dim_in_pixel();
            let (panels, bar) = body.split_horizontally(w.saturating_sub(bar_px));
            let cols = self.cols.clamp(1, self.layers.len());
            let rows = self.layers.len().div_ceil(cols);
            for (layer, area) in self.layers.iter().zip(panels.split_evenly((rows, cols))) {
                self.draw_panel(&area, layer, range, sizes)?;
            }
            self.draw_colour_bar(&bar, range, sizes)
        })
    }

    fn draw_panel(
        &self,
        area: &super::Area<'_>,
        layer: &LayerGrid,
        range: (f64, f64),
        sizes: TextSizes,
    ) -> Result<()> {
        let (hx, hy) = layer.half_cell();
        let xr = finite_range(layer.x_mm.iter().copied())
            .ok_or_else(|| FigureError::NoData(layer.label.clone()))?;
        let yr = finite_range(layer.y_mm.iter().copied())
            .ok_or_else(|| FigureError::NoData(layer.label.clone()))?;
        let mut chart = ChartBuilder::on(area)
            .caption(&layer.label, text(sizes.panel).color(&INK))
            .margin(8)
            .margin_right(16)
            .x_label_area_size((sizes.tick + sizes.axis * 1.8) as u32)
            .y_label_area_size((sizes.tick * 3.2 + sizes.axis * 1.6) as u32)
            .build_cartesian_2d((xr.0 - hx)..(xr.1 + hx), (yr.0 - hy)..(yr.1 + hy))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (mm)")
            .y_desc("y (mm)")
            .x_labels(5)
            .y_labels(5)
            .x_label_formatter(&tick_label)
            .y_label_formatter(&tick_label)
            .label_style(text(sizes.tick).color(&INK))
            .axis_desc_style(text(sizes.axis).color(&INK))
            .axis_style(INK)
            .draw()?;
        let cells =
            (0..layer.y_mm.len()).flat_map(|iy| (0..layer.x_mm.len()).map(move |ix| (ix, iy)));
        chart.draw_series(cells.map(|(ix, iy)| {
            let (x, y) = (layer.x_mm[ix], layer.y_mm[iy]);
            Rectangle::new(
                [(x - hx, y - hy), (x + hx, y + hy)],
                self.colour_of(layer.at(ix, iy), range).filled(),
            )
        }))?;
        Ok(())
    }

    fn draw_colour_bar(
        &self,
        area: &super::Area<'_>,
        range: (f64, f64),
        sizes: TextSizes,
    ) -> Result<()> {
        let (_, h) = area.dim_in_pixel();
        let mut chart = ChartBuilder::on(area)
            .margin_top((sizes.panel * 2.0) as u32)
            .margin_bottom((h as f64 * 0.08) as u32)
            .margin_left(10)
            .margin_right(8)
            .set_label_area_size(
                LabelAreaPosition::Right,
                (sizes.tick * 3.6 + sizes.axis * 1.6) as u32,
            )
            .build_cartesian_2d(0.0..1.0, range.0..range.1)?;
        let log = self.scale == ColourScale::Log;
        let decades = (range.1 - range.0).round() as usize;
        let mut mesh = chart.configure_mesh();
        mesh.disable_mesh()
            .disable_x_axis()
            .y_desc(&self.colour_label)
            .label_style(text(sizes.tick).color(&INK))
            .axis_desc_style(text(sizes.axis).color(&INK))
            .axis_style(INK);
        if log {
            mesh.y_labels(decades.clamp(1, 10) + 1)
                .y_label_formatter(&power_of_ten_label);
        } else {
            mesh.y_labels(8).y_label_formatter(&tick_label);
        }
        mesh.draw()?;
        let steps = 256;
        let span = range.1 - range.0;
        chart.draw_series((0..steps).map(|k| {
            let a = range.0 + span * k as f64 / steps as f64;
            let b = range.0 + span * (k + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                colour_map((k as f64 + 0.5) / steps as f64).filled(),
            )
        }))?;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(0.0, range.0), (1.0, range.1)],
            ShapeStyle::from(&INK),
        )))?;
        Ok(())
    }
}
