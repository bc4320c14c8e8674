//! Histograms of one or more samples on shared bins, optionally on a logarithmic x axis (errors
//! span several decades: a linear axis crushes everything but the tail into one bar), with
//! vertical marker lines for summary statistics (mean, RMS, 95th percentile).

use super::figure_style::{GRID, INK, TextSizes, series_colour, text, y_label_area};
use super::line_chart::{power_of_ten_label, tick_label};
use super::{FigureError, Result, finite_range, log_bounds, render_png};
use plotters::prelude::*;

/// One sample.
#[derive(Clone, Debug, PartialEq)]
pub struct HistogramSeries {
    /// The legend entry.
    pub name: String,
    /// The values (non-finite ones are left out).
    pub values: Vec<f64>,
}

/// A vertical line at a value, with a legend entry (e.g. `mean 1.67 mm`).
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    /// The legend entry.
    pub name: String,
    /// Where, in data units.
    pub value: f64,
}

/// A histogram figure.
#[derive(Clone, Debug)]
pub struct Histogram {
    /// The title.
    pub title: String,
    /// x axis description with unit.
    pub x_label: String,
    /// y axis description (`poses`).
    pub y_label: String,
    /// The samples; several are drawn translucent over each other.
    pub series: Vec<HistogramSeries>,
    /// Number of bins.
    pub bins: usize,
    /// Log-spaced bins on a log axis. Values at or below the lowest edge (zero included) are
    /// counted in the first bin; with no positive value at all the axis is drawn linear.
    pub log_x: bool,
    /// Marker lines.
    pub markers: Vec<Marker>,
    /// Image size, px.
    pub size: (u32, u32),
}

impl Histogram {
    /// A histogram of one sample with 40 bins on a linear axis, 1200×800 px.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        series: HistogramSeries,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: "count".into(),
            series: vec![series],
            bins: 40,
            log_x: false,
            markers: Vec::new(),
            size: super::figure_style::DEFAULT_SIZE,
        }
    }

    /// The bin edges in plotted units (log10 on a log axis).
    pub fn edges(&self) -> Result<Vec<f64>> {
        let all = || {
            self.series
                .iter()
                .flat_map(|s| s.values.iter().copied())
                .filter(|v| v.is_finite())
        };
        let bins = self.bins.max(1);
        let (lo, hi) = if self.log_x {
            let positive = finite_range(all().filter(|&v| v > 0.0))
                .ok_or_else(|| FigureError::NoData(self.title.clone()))?;
            // At most 6 decades below the largest value: a few exact zeros or round-off-sized
            // errors must not stretch the axis.
            let (lo, hi) = log_bounds((positive.0.max(positive.1 * 1e-6), positive.1));
            (lo.log10(), hi.log10())
        } else {
            let (lo, hi) =
                finite_range(all()).ok_or_else(|| FigureError::NoData(self.title.clone()))?;
            let lo = lo.min(0.0);
            (lo, if hi > lo { hi } else { lo + 1.0 })
        };
        Ok((0..=bins)
            .map(|i| lo + (hi - lo) * i as f64 / bins as f64)
            .collect())
    }

    /// Counts of each series in the bins of `edges`.
    pub fn counts(&self, edges: &[f64]) -> Vec<Vec<usize>> {
        let bins = edges.len() - 1;
        let (lo, hi) = (edges[0], edges[bins]);
        self.series
            .iter()
            .map(|s| {
                let mut c = vec![0usize; bins];
                for &v in s.values.iter().filter(|v| v.is_finite()) {
                    let x = if self.log_x {
                        if v > 0.0 { v.log10() } else { lo }
                    } else {
                        v
                    };
                    let k = (((x - lo) / (hi - lo)) * bins as f64).floor();
                    c[(k.max(0.0) as usize).min(bins - 1)] += 1;
                }
                c
            })
            .collect()
    }

    /// Renders the histogram as a PNG of [`Histogram::size`].
    pub fn render(&self) -> Result<Vec<u8>> {
        let values = || self.series.iter().flat_map(|s| s.values.iter().copied());
        if self.log_x && !values().any(|v| v > 0.0 && v.is_finite()) && values().any(f64::is_finite)
        {
            // All values zero: nothing for a log axis; draw them on a linear one.
            return Histogram {
                log_x: false,
                ..self.clone()
            }
            .render();
        }
        let edges = self.edges()?;
        let counts = self.counts(&edges);
        let top = counts.iter().flatten().copied().max().unwrap_or(0).max(1) as f64 * 1.08;
        let sizes = TextSizes::for_height(self.size.1);
        let (x0, x1) = (edges[0], edges[edges.len() - 1]);
        let log_x = self.log_x;
        render_png(self.size, |root| {
            let mut chart = ChartBuilder::on(root)
                .caption(&self.title, text(sizes.title).color(&INK))
                .margin(12)
                .margin_right(28)
                .x_label_area_size((sizes.tick + sizes.axis * 1.9) as u32)
                .y_label_area_size(y_label_area(format!("{top:.0}").len() + 1, sizes))
                .build_cartesian_2d(x0..x1, 0.0..top)?;
            let mut mesh = chart.configure_mesh();
            mesh.x_desc(&self.x_label)
                .y_desc(&self.y_label)
                .label_style(text(sizes.tick).color(&INK))
                .axis_desc_style(text(sizes.axis).color(&INK))
                .axis_style(INK)
                .bold_line_style(GRID)
                .light_line_style(WHITE)
                .y_labels(8)
                .y_label_formatter(&|v: &f64| {
                    if v.fract().abs() < 1e-9 {
                        format!("{v:.0}")
                    } else {
                        String::new()
                    }
                });
            if log_x {
                let decades = (x1 - x0).round() as usize;
                mesh.x_labels(decades.clamp(1, 10) + 1)
                    .x_label_formatter(&power_of_ten_label);
            } else {
                mesh.x_labels(10).x_label_formatter(&tick_label);
            }
            mesh.draw()?;

            let several = self.series.len() > 1;
            for (i, (s, c)) in self.series.iter().zip(&counts).enumerate() {
                let colour = series_colour(i + 2);
                let fill = colour.mix(if several { 0.45 } else { 0.75 }).filled();
                let outline = ShapeStyle::from(&colour).stroke_width(1);
                let bars = c
                    .iter()
                    .enumerate()
                    .filter(|(_, n)| **n > 0)
                    .map(|(k, &n)| (edges[k], edges[k + 1], n as f64));
                let bars: Vec<_> = bars.collect();
                chart
                    .draw_series(
                        bars.iter()
                            .map(|&(a, b, n)| Rectangle::new([(a, 0.0), (b, n)], fill)),
                    )?
                    .label(s.name.clone())
                    .legend(move |(x, y)| Rectangle::new([(x, y - 7), (x + 22, y + 7)], fill));
                chart.draw_series(
                    bars.iter()
                        .map(|&(a, b, n)| Rectangle::new([(a, 0.0), (b, n)], outline)),
                )?;
            }
            for (i, m) in self.markers.iter().enumerate() {
                let x = if log_x {
                    if m.value > 0.0 {
                        m.value.log10()
                    } else {
                        continue;
                    }
                } else {
                    m.value
                };
                if !(x0..=x1).contains(&x) {
                    continue;
                }
                let colour = marker_colour(i);
                let style = ShapeStyle::from(&colour).stroke_width(3);
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(x, 0.0), (x, top)],
                        12,
                        8,
                        style,
                    ))?
                    .label(m.name.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
            }
            if several || !self.markers.is_empty() {
                chart
                    .configure_series_labels()
                    .position(legend_corner(&counts))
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

/// The upper corner with the lower bars under it (the legend goes there).
fn legend_corner(counts: &[Vec<usize>]) -> SeriesLabelPosition {
    let bins = counts.first().map_or(0, Vec::len);
    let third = (bins / 3).max(1);
    let peak = |r: std::ops::Range<usize>| {
        counts
            .iter()
            .flat_map(|c| c[r.clone()].iter())
            .copied()
            .max()
            .unwrap_or(0)
    };
    if peak(0..third.min(bins)) < peak(bins.saturating_sub(third)..bins) {
        SeriesLabelPosition::UpperLeft
    } else {
        SeriesLabelPosition::UpperRight
    }
}

/// Colours of marker lines: black, vermillion, bluish green, reddish purple.
fn marker_colour(i: usize) -> RGBColor {
    [
        series_colour(0),
        series_colour(3),
        series_colour(4),
        series_colour(5),
    ][i % 4]
}
