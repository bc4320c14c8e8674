//! A 3D view of point sets and trajectories (the paper's Fig. 9(a): ground truth, raw and filtered
//! sensor positions). z is drawn upwards; plotters' 3D axes have no axis titles, so the three axis
//! names are written as text at the ends of the axes.

use super::figure_style::{GRID, INK, TextSizes, series_colour, text};
use super::line_chart::SeriesStyle;
use super::{FigureError, Result, finite_range, padded, render_png};
use plotters::prelude::*;

/// One named set of 3D points, mm.
#[derive(Clone, Debug, PartialEq)]
pub struct Scatter3dSeries {
    /// The legend entry.
    pub name: String,
    /// Points (x, y, z), mm; a non-finite point breaks a line into separate segments.
    pub points: Vec<[f64; 3]>,
    /// Markers, a line, or both.
    pub style: SeriesStyle,
    /// Its colour; `None` takes the series' index in [`super::figure_style::SERIES`].
    pub colour: Option<RGBColor>,
    /// Line width, px; `None` scales it with the text size.
    pub line_px: Option<u32>,
}

/// A 3D scatter figure.
#[derive(Clone, Debug)]
pub struct Scatter3d {
    /// The title.
    pub title: String,
    /// The series.
    pub series: Vec<Scatter3dSeries>,
    /// Text labels at points (x, y, z mm), e.g. coil numbers.
    pub labels: Vec<(String, [f64; 3])>,
    /// Image size, px.
    pub size: (u32, u32),
}

impl Scatter3d {
    /// An empty 1200×900 px figure.
    pub fn new(title: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            series: Vec::new(),
            labels: Vec::new(),
            size: (1200, 900),
        }
    }

    /// Adds a series.
    pub fn with(
        mut self,
        name: impl Into<String>,
        points: Vec<[f64; 3]>,
        style: SeriesStyle,
    ) -> Self {
        self.series.push(Scatter3dSeries {
            name: name.into(),
            points,
            style,
            colour: None,
            line_px: None,
        });
        self
    }

    /// Sets the colour of the last series added.
    pub fn coloured(mut self, colour: RGBColor) -> Self {
        if let Some(s) = self.series.last_mut() {
            s.colour = Some(colour);
        }
        self
    }

    /// Draws the last series added with a thin (1 px) line, so that a line under it shows.
    pub fn thin(mut self) -> Self {
        if let Some(s) = self.series.last_mut() {
            s.line_px = Some(1);
        }
        self
    }

    /// Renders the figure as a PNG of [`Scatter3d::size`].
    pub fn render(&self) -> Result<Vec<u8>> {
        let finite = |p: &&[f64; 3]| p.iter().all(|c| c.is_finite());
        let axis = |a: usize| {
            finite_range(
                self.series
                    .iter()
                    .flat_map(|s| s.points.iter().filter(finite).map(move |p| p[a])),
            )
            .map(|r| padded(r, 0.05))
            .ok_or_else(|| FigureError::NoData(self.title.clone()))
        };
        let (xr, yr, zr) = (axis(0)?, axis(1)?, axis(2)?);
        let sizes = TextSizes::for_height(self.size.1);
        render_png(self.size, |root| {
            let mut chart = ChartBuilder::on(root)
                .caption(&self.title, text(sizes.title).color(&INK))
                .margin(30)
                // plotters' 3D y axis points up: (x, z, y).
                .build_cartesian_3d(xr.0..xr.1, zr.0..zr.1, yr.0..yr.1)?;
            chart.with_projection(|mut pb| {
                pb.yaw = -0.75;
                pb.pitch = 0.35;
                pb.scale = 0.82;
                pb.into_matrix()
            });
            chart
                .configure_axes()
                .label_style(text(sizes.tick).color(&INK))
                .tick_size(8)
                .x_labels(5)
                .y_labels(5)
                .z_labels(5)
                .x_formatter(&|v| format!("{v:.0}"))
                .y_formatter(&|v| format!("{v:.0}"))
                .z_formatter(&|v| format!("{v:.0}"))
                .light_grid_style(GRID.mix(0.6))
                .max_light_lines(2)
                .axis_panel_style(RGBColor(246, 246, 246).mix(0.6))
                .bold_grid_style(GRID)
                .draw()?;
            let label = text(sizes.axis).color(&INK);
            let (xm, ym, zm) = (
                (xr.0 + xr.1) / 2.0,
                (yr.0 + yr.1) / 2.0,
                (zr.0 + zr.1) / 2.0,
            );
            // With this view (yaw −0.75) plotters puts the x ticks on the edge y = max, the y ticks
            // on the edge x = min and the z ticks on the vertical edge at (x max, y max).
            chart.draw_series([
                Text::new(
                    "x (mm)",
                    (xm, zr.0, yr.1 + (yr.1 - yr.0) * 0.22),
                    label.clone(),
                ),
                Text::new(
                    "y (mm)",
                    (xr.0 - (xr.1 - xr.0) * 0.3, zr.0, ym),
                    label.clone(),
                ),
                Text::new(
                    "z (mm)",
                    (xr.1, zr.1 + (zr.1 - zr.0) * 0.1, yr.1),
                    label.clone(),
                ),
            ])?;
            let _ = zm;
            let line_px = ((sizes.tick / 7.0).round() as u32).max(2);
            for (i, s) in self.series.iter().enumerate() {
                let colour = s.colour.unwrap_or_else(|| series_colour(i));
                let style = ShapeStyle::from(&colour).stroke_width(s.line_px.unwrap_or(line_px));
                // Runs of finite points; a non-finite point breaks a line (segments in one series).
                let mut pieces: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new()];
                for p in &s.points {
                    if p.iter().all(|c| c.is_finite()) {
                        pieces
                            .last_mut()
                            .expect("non-empty")
                            .push((p[0], p[2], p[1]));
                    } else if !pieces.last().expect("non-empty").is_empty() {
                        pieces.push(Vec::new());
                    }
                }
                let pts: Vec<(f64, f64, f64)> = pieces.concat();
                let marker = line_px as i32 + 2;
                let anno = match s.style {
                    SeriesStyle::Points => chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, marker, style.filled())))?,
                    _ => {
                        for piece in pieces.iter().skip(1) {
                            chart.draw_series(LineSeries::new(piece.clone(), style))?;
                        }
                        chart.draw_series(LineSeries::new(pieces[0].clone(), style))?
                    }
                };
                let kind = s.style;
                anno.label(s.name.clone()).legend(move |(x, y)| match kind {
                    SeriesStyle::Points => {
                        Circle::new((x + 12, y), marker, style.filled()).into_dyn()
                    }
                    _ => PathElement::new(vec![(x, y), (x + 25, y)], style).into_dyn(),
                });
                if s.style == SeriesStyle::LineAndPoints {
                    chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, marker, style.filled())))?;
                }
            }
            let small = text(sizes.tick).color(&INK);
            chart.draw_series(
                self.labels
                    .iter()
                    .filter(|(_, p)| p.iter().all(|c| c.is_finite()))
                    .map(|(t, p)| Text::new(t.clone(), (p[0], p[2], p[1]), small.clone())),
            )?;
            if self.series.len() > 1 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .label_font(text(sizes.legend).color(&INK))
                    .background_style(WHITE.mix(0.88))
                    .border_style(INK)
                    .legend_area_size((sizes.legend * 2.0) as u32)
                    .margin(12)
                    .draw()?;
            }
            Ok(())
        })
    }
}
