//! Line charts: several series of (x, y) points on shared axes, a legend when there is more than
//! one series, optionally a logarithmic y axis; and figures of several such charts as panels.
//!
//! A log axis is drawn as a linear axis over log10(y) with the ticks labelled `10ⁿ`: plotters'
//! own log coordinate labels intermediate ticks with long decimals, which reads badly. Points that
//! are not finite (or not positive on a log axis) break a line into pieces instead of being joined.

use super::figure_style::{GRID, INK, TextSizes, series_colour, text, titled, y_label_area};
use super::{Area, FigureError, Result, finite_range, log_bounds, padded, render_png};
use plotters::element::DashedPathElement;
use plotters::prelude::*;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeriesStyle {
    /// A solid line.
    Line,
    /// A dashed line.
    Dashed,
    /// Markers only.
    Points,
    /// A line with markers.
    LineAndPoints,
}

/// One named series.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The legend entry.
    pub name: String,
    /// The points in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Line or markers.
    pub style: SeriesStyle,
    /// Its colour; `None` takes the next colour of [`super::figure_style::SERIES`].
    pub colour: Option<RGBColor>,
}

impl Series {
    /// A solid line series.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            points,
            style: SeriesStyle::Line,
            colour: None,
        }
    }

    /// The same series drawn in `style`.
    pub fn styled(mut self, style: SeriesStyle) -> Self {
        self.style = style;
        self
    }

    /// The same series in `colour`.
    pub fn coloured(mut self, colour: RGBColor) -> Self {
        self.colour = Some(colour);
        self
    }
}

/// Where the legend goes.
pub use plotters::chart::SeriesLabelPosition as LegendPosition;

/// A line chart.
#[derive(Clone, Debug)]
pub struct LineChart {
    /// The title (the panel caption when drawn as one panel of several).
    pub title: String,
    /// x axis description with unit, e.g. `time (s)`.
    pub x_label: String,
    /// y axis description with unit.
    pub y_label: String,
    /// The series.
    pub series: Vec<Series>,
    /// Logarithmic y axis (non-positive values are left out).
    pub log_y: bool,
    /// Logarithmic x axis (non-positive values are left out).
    pub log_x: bool,
    /// Fixed x range; `None` fits the data.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range (in data units, also on a log axis); `None` fits the data.
    pub y_range: Option<(f64, f64)>,
    /// Legend position; `None` puts it in the corner that covers the fewest points.
    pub legend: Option<LegendPosition>,
    /// Vertical guide lines at x values, each with a short label at the top (e.g. layer
    /// boundaries).
    pub guides: Vec<(f64, String)>,
    /// Marker radius, px; `None` scales it with the line width.
    pub marker_px: Option<i32>,
    /// Image size when rendered alone, px.
    pub size: (u32, u32),
}

impl LineChart {
    /// An empty chart with a title and axis descriptions, 1200×800 px.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            log_y: false,
            log_x: false,
            x_range: None,
            y_range: None,
            legend: None,
            guides: Vec::new(),
            marker_px: None,
            size: super::figure_style::DEFAULT_SIZE,
        }
    }

    /// Adds a series.
    pub fn with(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Uses a logarithmic y axis.
    pub fn log_y(mut self) -> Self {
        self.log_y = true;
        self
    }

    /// Sets the legend position.
    pub fn legend_at(mut self, position: LegendPosition) -> Self {
        self.legend = Some(position);
        self
    }

    /// Renders the chart alone as a PNG of [`LineChart::size`].
    pub fn render(&self) -> Result<Vec<u8>> {
        let sizes = TextSizes::for_height(self.size.1);
        render_png(self.size, |root| self.draw_on(root, sizes, sizes.title))
    }

    /// Uses a logarithmic x axis.
    pub fn log_x(mut self) -> Self {
        self.log_x = true;
        self
    }

    /// The y value as plotted (log10 on a log axis); `None` when it cannot be shown.
    fn plotted_y(&self, y: f64) -> Option<f64> {
        plotted(self.log_y, y)
    }

    /// The x value as plotted.
    fn plotted_x(&self, x: f64) -> Option<f64> {
        plotted(self.log_x, x)
    }

    /// The axis ranges in plotted units.
    fn ranges(&self) -> Result<((f64, f64), (f64, f64))> {
        let pts = || self.series.iter().flat_map(|s| s.points.iter());
        let shown =
            || pts().filter(|p| self.plotted_x(p.0).is_some() && self.plotted_y(p.1).is_some());
        let x = self.x_range.or_else(|| finite_range(shown().map(|p| p.0)));
        let y = self.y_range.or_else(|| finite_range(shown().map(|p| p.1)));
        let (Some(x), Some(y)) = (x, y) else {
            return Err(FigureError::NoData(self.title.clone()));
        };
        let x = if self.log_x {
            let (lo, hi) = log_bounds(x);
            (lo.log10(), hi.log10())
        } else if x.1 > x.0 {
            x
        } else {
            padded(x, 0.05)
        };
        let y = if self.log_y {
            let (lo, hi) = log_bounds(y);
            (lo.log10(), hi.log10())
        } else if self.y_range.is_some() {
            y
        } else {
            padded(y, 0.05)
        };
        Ok((x, y))
    }

    /// Draws the chart into `area` with `caption_px` text for its title.
    pub fn draw_on(&self, area: &Area<'_>, sizes: TextSizes, caption_px: f64) -> Result<()> {
        let ((x0, x1), (y0, y1)) = self.ranges()?;
        let log_y = self.log_y;
        let decades = (y1 - y0).round() as usize;
        let label_chars = if log_y {
            5
        } else {
            [y0, y1, (y0 + y1) / 2.0]
                .iter()
                .map(|v| tick_label(v).chars().count() + 1)
                .max()
                .unwrap_or(4)
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&self.title, text(caption_px).color(&INK))
            .margin(12)
            .margin_right(28)
            .x_label_area_size((sizes.tick + sizes.axis * 1.9) as u32)
            .y_label_area_size(y_label_area(label_chars, sizes))
            .build_cartesian_2d(x0..x1, y0..y1)?;
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style(text(sizes.tick).color(&INK))
            .axis_desc_style(text(sizes.axis).color(&INK))
            .axis_style(INK)
            .bold_line_style(GRID)
            .light_line_style(WHITE);
        if self.log_x {
            let decades = (x1 - x0).round() as usize;
            mesh.x_labels(decades.clamp(1, 10) + 1)
                .x_label_formatter(&power_of_ten_label);
        } else {
            mesh.x_labels(8).x_label_formatter(&tick_label);
        }
        if log_y {
            mesh.y_labels(decades.clamp(1, 10) + 1)
                .y_label_formatter(&power_of_ten_label);
        } else {
            mesh.y_labels(8).y_label_formatter(&tick_label);
        }
        mesh.draw()?;

        let guide = ShapeStyle::from(&RGBColor(150, 150, 150)).stroke_width(1);
        for (x, label) in &self.guides {
            let Some(x) = &self.plotted_x(*x) else {
                continue;
            };
            chart.draw_series(DashedLineSeries::new(vec![(*x, y0), (*x, y1)], 6, 6, guide))?;
            let at = (*x + (x1 - x0) * 0.004, y1 - (y1 - y0) * 0.015);
            chart.draw_series(std::iter::once(Text::new(
                label.clone(),
                at,
                text(sizes.tick * 0.9).color(&RGBColor(90, 90, 90)),
            )))?;
        }

        let line_px = ((sizes.tick / 7.0).round() as u32).max(2);
        for (i, s) in self.series.iter().enumerate() {
            let colour = s.colour.unwrap_or_else(|| series_colour(i));
            let style = ShapeStyle::from(&colour).stroke_width(line_px);
            let pieces = self.pieces(s);
            let marker = self.marker_px.unwrap_or(line_px as i32 + 2);
            let first = pieces.first().cloned().unwrap_or_default();
            // The first piece carries the legend entry; an empty series still gets one.
            for (k, piece) in std::iter::once(first)
                .chain(pieces.into_iter().skip(1))
                .enumerate()
            {
                let anno = match s.style {
                    SeriesStyle::Line | SeriesStyle::LineAndPoints => {
                        chart.draw_series(LineSeries::new(piece.clone(), style))?
                    }
                    SeriesStyle::Dashed => chart.draw_series(DashedLineSeries::new(
                        piece.clone(),
                        (line_px * 6) as i32,
                        (line_px * 4) as i32,
                        style,
                    ))?,
                    SeriesStyle::Points => chart.draw_series(
                        piece
                            .iter()
                            .map(|&p| Circle::new(p, marker, style.filled())),
                    )?,
                };
                if k == 0 {
                    let kind = s.style;
                    anno.label(s.name.clone()).legend(move |(x, y)| match kind {
                        SeriesStyle::Points => {
                            Circle::new((x + 12, y), marker, style.filled()).into_dyn()
                        }
                        SeriesStyle::Dashed => {
                            DashedPathElement::new(vec![(x, y), (x + 28, y)], 9, 5, style)
                                .into_dyn()
                        }
                        SeriesStyle::Line | SeriesStyle::LineAndPoints => {
                            PathElement::new(vec![(x, y), (x + 28, y)], style).into_dyn()
                        }
                    });
                }
                if matches!(s.style, SeriesStyle::LineAndPoints) {
                    chart.draw_series(
                        piece
                            .iter()
                            .map(|&p| Circle::new(p, marker, style.filled())),
                    )?;
                }
            }
        }
        if self.series.len() > 1 {
            chart
                .configure_series_labels()
                .position(
                    self.legend
                        .clone()
                        .unwrap_or_else(|| self.emptiest_corner((x0, x1), (y0, y1))),
                )
                .label_font(text(sizes.legend).color(&INK))
                .background_style(WHITE.mix(0.88))
                .border_style(INK)
                .legend_area_size((sizes.legend * 2.0) as u32)
                .margin(12)
                .draw()?;
        }
        Ok(())
    }

    /// The corner of the plot (in plotted units) holding the fewest points; upper corners win
    /// ties.
    fn emptiest_corner(&self, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> LegendPosition {
        let (fx, fy) = (0.4, 0.35);
        let left = |x: f64| x <= x0 + fx * (x1 - x0);
        let right = |x: f64| x >= x1 - fx * (x1 - x0);
        let top = |y: f64| y >= y1 - fy * (y1 - y0);
        let bottom = |y: f64| y <= y0 + fy * (y1 - y0);
        // The points, and for lines 8 more along each segment (a line crossing a corner counts).
        let mut pts: Vec<(f64, f64)> = Vec::new();
        for s in &self.series {
            for piece in self.pieces(s) {
                pts.extend(&piece);
                if s.style != SeriesStyle::Points {
                    for w in piece.windows(2) {
                        pts.extend((1..9).map(|k| {
                            let t = k as f64 / 9.0;
                            (
                                w[0].0 + t * (w[1].0 - w[0].0),
                                w[0].1 + t * (w[1].1 - w[0].1),
                            )
                        }));
                    }
                }
            }
        }
        let count = |fx: &dyn Fn(f64) -> bool, fy: &dyn Fn(f64) -> bool| {
            pts.iter().filter(|p| fx(p.0) && fy(p.1)).count()
        };
        let corners = [
            (count(&right, &top), LegendPosition::UpperRight),
            (count(&left, &top), LegendPosition::UpperLeft),
            (count(&right, &bottom), LegendPosition::LowerRight),
            (count(&left, &bottom), LegendPosition::LowerLeft),
        ];
        corners
            .into_iter()
            .min_by_key(|c| c.0)
            .map(|c| c.1)
            .unwrap_or(LegendPosition::UpperRight)
    }

    /// The runs of plottable points of a series (broken where a point cannot be shown).
    fn pieces(&self, s: &Series) -> Vec<Vec<(f64, f64)>> {
        let mut pieces = vec![Vec::new()];
        for &(x, y) in &s.points {
            match (self.plotted_x(x), self.plotted_y(y)) {
                (Some(px), Some(py)) => pieces.last_mut().expect("non-empty").push((px, py)),
                _ => {
                    if !pieces.last().expect("non-empty").is_empty() {
                        pieces.push(Vec::new());
                    }
                }
            }
        }
        pieces.retain(|p| !p.is_empty());
        pieces
    }
}

/// `v` as plotted on a linear (`log == false`) or log axis; `None` when it cannot be shown.
fn plotted(log: bool, v: f64) -> Option<f64> {
    match (log, v.is_finite()) {
        (_, false) => None,
        (true, true) if v > 0.0 => Some(v.log10()),
        (true, true) => None,
        (false, true) => Some(v),
    }
}

/// Renders `charts` as panels of one figure (`cols` per row) under a common `title`.
pub fn panels_png(
    title: &str,
    charts: &[LineChart],
    cols: usize,
    size: (u32, u32),
) -> Result<Vec<u8>> {
    if charts.is_empty() {
        return Err(FigureError::NoData(title.to_string()));
    }
    let sizes = TextSizes::for_height(size.1.max(800));
    render_png(size, |root| {
        let body = titled(root, title, sizes.title)?;
        let cols = cols.clamp(1, charts.len());
        let rows = charts.len().div_ceil(cols);
        for (chart, area) in charts.iter().zip(body.split_evenly((rows, cols))) {
            chart.draw_on(&area, sizes, sizes.panel)?;
        }
        Ok(())
    })
}

/// A tick label with no more digits than needed (`0.25`, `150`, `1.5e-5`).
pub fn tick_label(v: &f64) -> String {
    let v = *v;
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.1e}");
        return s.replace(".0e", "e");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// The label of log10-tick `v`: the decade as a plain number from 0.001 to 10000 (`0.01`, `100`),
/// as `10ⁿ` beyond, and nothing between whole decades.
pub fn power_of_ten_label(v: &f64) -> String {
    let r = v.round();
    if (v - r).abs() > 1e-6 {
        return String::new();
    }
    match r as i32 {
        n @ -3..=-1 => format!("{:.*}", n.unsigned_abs() as usize, 10f64.powi(n)),
        n @ 0..=4 => format!("{}", 10i64.pow(n as u32)),
        n => format!("10{}", superscript(n)),
    }
}

/// `n` in Unicode superscript digits (`-3` → `⁻³`).
pub fn superscript(n: i32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if n < 0 {
        s.push('⁻');
    }
    for c in n.unsigned_abs().to_string().chars() {
        s.push(DIGITS[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}
