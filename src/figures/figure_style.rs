//! The look shared by every figure: the embedded font, text sizes, series colours, the colour map
//! of heat maps, and the conventions (a title on top, axis labels with units, a legend when a chart
//! has more than one series).
//!
//! There is no system font lookup (plotters' `ab_glyph` backend): [`ensure_fonts`] registers the
//! DejaVu Sans bundled in `assets/` under the family name [`FONT_FAMILY`] before anything is drawn.

use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::{FontStyle, RGBColor, TextStyle};
use std::sync::OnceLock;

/// The family name under which the bundled font is registered.
pub const FONT_FAMILY: &str = "sans-serif";

/// DejaVu Sans (Bitstream Vera licence, see `assets/`), compiled into the binary.
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Registers the bundled font for every style plotters may ask for. Idempotent and thread-safe;
/// returns false if the font data could not be parsed (then text cannot be drawn).
pub fn ensure_fonts() -> bool {
    static DONE: OnceLock<bool> = OnceLock::new();
    *DONE.get_or_init(|| {
        [
            FontStyle::Normal,
            FontStyle::Bold,
            FontStyle::Italic,
            FontStyle::Oblique,
        ]
        .into_iter()
        .all(|style| plotters::style::register_font(FONT_FAMILY, style, DEJAVU_SANS).is_ok())
    })
}

/// Pixel sizes of the text of one figure, scaled with its height (the reference is 800 px high,
/// where axis tick labels are 18 px and the title 30 px).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextSizes {
    /// Figure title.
    pub title: f64,
    /// Panel caption (one chart of several).
    pub panel: f64,
    /// Axis descriptions ("x (mm)").
    pub axis: f64,
    /// Tick labels.
    pub tick: f64,
    /// Legend entries.
    pub legend: f64,
}

impl TextSizes {
    /// The sizes for a figure `height_px` high; never below 16 px for any text.
    pub fn for_height(height_px: u32) -> Self {
        let k = (height_px as f64 / 800.0).max(0.75);
        let px = |base: f64| (base * k).max(16.0);
        Self {
            title: px(30.0),
            panel: px(22.0),
            axis: px(21.0),
            tick: px(18.0),
            legend: px(18.0),
        }
    }
}

/// A text style of the bundled font at `size_px`.
pub fn text(size_px: f64) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, size_px))
}

/// Dark grey of text, axes and frames.
pub const INK: RGBColor = RGBColor(30, 30, 30);
/// Light grey of the grid.
pub const GRID: RGBColor = RGBColor(225, 225, 225);
/// Mid grey of cells without a value (failed or missing).
pub const MISSING: RGBColor = RGBColor(190, 190, 190);

/// Series colours: Okabe–Ito, distinguishable with the common colour-vision deficiencies, black
/// first for a reference ("truth") series.
pub const SERIES: [RGBColor; 8] = [
    RGBColor(0, 0, 0),
    RGBColor(230, 159, 0),
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(240, 228, 66),
];

/// The colour of series `i` (cycling through [`SERIES`]).
pub fn series_colour(i: usize) -> RGBColor {
    SERIES[i % SERIES.len()]
}

/// The heat-map colour of `t` in [0, 1] (viridis; values outside are clamped).
pub fn colour_map(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    ViridisRGB::get_color_normalized(t, 0.0, 1.0)
}

/// The default figure size, px (the size the text sizes are tuned for).
pub const DEFAULT_SIZE: (u32, u32) = (1200, 800);

/// Draws `title` centred in a band at the top of `area` and returns the area below it.
///
/// plotters' own `titled` places `ab_glyph` text about a quarter of its size too high (the glyph
/// baseline sits half a size below the anchor, but the layout estimate assumes less), which cuts
/// the tops of the letters at the image edge; this band leaves room for the whole line.
pub fn titled<'a>(
    area: &super::Area<'a>,
    title: &str,
    size_px: f64,
) -> std::result::Result<super::Area<'a>, super::FigureError> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let band = (size_px * 1.7).round() as u32;
    let (w, _) = area.dim_in_pixel();
    let style = text(size_px)
        .color(&INK)
        .pos(Pos::new(HPos::Center, VPos::Top));
    area.draw_text(
        title,
        &style,
        ((w / 2) as i32, (size_px * 0.55).round() as i32),
    )?;
    let (_, below) = area.split_vertically(band);
    Ok(below)
}

/// Width in px of a y label area holding tick labels of up to `chars` characters and an axis
/// description.
pub fn y_label_area(chars: usize, sizes: TextSizes) -> u32 {
    (chars.max(1) as f64 * sizes.tick * 0.62 + sizes.axis * 2.0 + 8.0).round() as u32
}
