//! PNG figures, drawn headless with plotters' bitmap backend and the bundled font.
//!
//! Each figure kind has its own file and a plain-data description (`LineChart`, `Histogram`,
//! `LayerMaps`, `Scatter3d`) that is rendered to PNG bytes in memory ([`render_png`]) and written
//! atomically ([`write_png`]), so a figure file is whole or absent. The look (font, sizes,
//! colours) lives in [`figure_style`]. The `*_figures` files turn experiment results into such
//! descriptions for `emtsim report` (and anything else that wants the same pictures).

pub mod accuracy_figures;
pub mod calibration_figures;
pub mod crlb_figures;
pub mod figure_style;
pub mod heatmap;
pub mod histogram;
pub mod kalman_figures;
pub mod layout_figures;
pub mod line_chart;
pub mod model_figures;
pub mod scatter3d;

pub use heatmap::{ColourScale, LayerGrid, LayerMaps};
pub use histogram::{Histogram, HistogramSeries};
pub use line_chart::{LineChart, Series, SeriesStyle};
pub use scatter3d::{Scatter3d, Scatter3dSeries};

use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, DrawingAreaErrorKind, IntoDrawingArea, WHITE};
use std::path::Path;

/// An error while drawing, encoding or writing a figure.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// The bundled font could not be registered (text cannot be drawn).
    #[error("the bundled font (assets/DejaVuSans.ttf) could not be loaded")]
    Font,
    /// The requested image size is unusable.
    #[error("figure size {0}×{1} px: each side must be between 200 and 8000 px")]
    Size(u32, u32),
    /// There is nothing to draw (no series, or no finite value).
    #[error("figure '{0}': no finite data to draw")]
    NoData(String),
    /// plotters failed while drawing.
    #[error("drawing the figure: {0}")]
    Render(String),
    /// PNG encoding failed.
    #[error("encoding PNG: {0}")]
    Encode(String),
    /// The file could not be written.
    #[error(transparent)]
    Write(#[from] crate::sim::SimError),
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for FigureError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        FigureError::Render(e.to_string())
    }
}

/// Result of the figure functions.
pub type Result<T> = std::result::Result<T, FigureError>;

/// The drawing area of a figure being rendered.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Renders a `size` (width, height px) figure by calling `draw` on a white canvas, and returns it
/// encoded as an 8-bit RGB PNG.
pub fn render_png(size: (u32, u32), draw: impl FnOnce(&Area<'_>) -> Result<()>) -> Result<Vec<u8>> {
    let (w, h) = size;
    if !(200..=8000).contains(&w) || !(200..=8000).contains(&h) {
        return Err(FigureError::Size(w, h));
    }
    if !figure_style::ensure_fonts() {
        return Err(FigureError::Font);
    }
    let mut rgb = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    encode_png(&rgb, w, h)
}

/// Encodes an RGB8 buffer as PNG.
fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>> {
    use image::ImageEncoder;
    let mut out = Vec::with_capacity(rgb.len() / 8);
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(rgb, w, h, image::ExtendedColorType::Rgb8)
        .map_err(|e| FigureError::Encode(e.to_string()))?;
    Ok(out)
}

/// Writes PNG bytes to `path` atomically (whole or not at all).
pub fn write_png(path: &Path, png: &[u8]) -> Result<()> {
    crate::sim::atomic_write::write_atomic(path, |w| w.write_all(png))?;
    Ok(())
}

/// The finite range `(min, max)` of `values`, or `None` when none is finite.
pub(crate) fn finite_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// A range padded by `frac` of its span on both sides; a degenerate range is widened to a
/// visible one.
pub(crate) fn padded(range: (f64, f64), frac: f64) -> (f64, f64) {
    let (lo, hi) = range;
    let span = hi - lo;
    if span > 0.0 {
        (lo - frac * span, hi + frac * span)
    } else {
        let d = if lo.abs() > 0.0 { lo.abs() * 0.1 } else { 1.0 };
        (lo - d, hi + d)
    }
}

/// Lower and upper decades around a positive range for a log axis: `(10^floor(log lo),
/// 10^ceil(log hi))`.
pub(crate) fn log_bounds(range: (f64, f64)) -> (f64, f64) {
    let lo = 10f64.powf(range.0.log10().floor());
    let mut hi = 10f64.powf(range.1.log10().ceil());
    if hi <= lo {
        hi = lo * 10.0;
    }
    (lo, hi)
}

/// Any figure of this module, so that a list of figures can be rendered in one go (in parallel).
#[derive(Clone, Debug)]
pub enum Figure {
    /// One line chart.
    Line(LineChart),
    /// Line charts as panels of one figure under a common title.
    Panels {
        /// The figure title.
        title: String,
        /// The panels, row by row.
        charts: Vec<LineChart>,
        /// Panels per row.
        cols: usize,
        /// Image size, px.
        size: (u32, u32),
    },
    /// A histogram.
    Histogram(Histogram),
    /// Per-layer heat maps.
    Maps(LayerMaps),
    /// A 3D scatter.
    Scatter(Scatter3d),
}

impl Figure {
    /// Renders the figure to PNG bytes.
    pub fn render(&self) -> Result<Vec<u8>> {
        match self {
            Figure::Line(c) => c.render(),
            Figure::Panels {
                title,
                charts,
                cols,
                size,
            } => line_chart::panels_png(title, charts, *cols, *size),
            Figure::Histogram(h) => h.render(),
            Figure::Maps(m) => m.render(),
            Figure::Scatter(s) => s.render(),
        }
    }

    /// The image size, px.
    pub fn size(&self) -> (u32, u32) {
        match self {
            Figure::Line(c) => c.size,
            Figure::Panels { size, .. } => *size,
            Figure::Histogram(h) => h.size,
            Figure::Maps(m) => m.size,
            Figure::Scatter(s) => s.size,
        }
    }
}
