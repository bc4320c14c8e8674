//! A 3D picture of a layout (the paper's Fig. 4): the transmitter coil centres, their axes, and
//! the box of the test volume.

use super::Figure;
use super::figure_style::series_colour;
use super::line_chart::SeriesStyle;
use super::scatter3d::Scatter3d;
use crate::sim::Layout;
use crate::sim::test_volume::GridSpec;
use plotters::style::RGBColor;

/// Length of the drawn coil axes, mm.
pub const AXIS_LENGTH_MM: f64 = 80.0;

/// The coils of `layout` (centres, axes `AXIS_LENGTH_MM` long) and the box of `grid`.
pub fn layout_3d(layout: &Layout, grid: &GridSpec) -> Figure {
    const GAP: [f64; 3] = [f64::NAN; 3];
    let centres: Vec<[f64; 3]> = layout
        .coils
        .iter()
        .map(|c| (c.position * 1e3).to_array())
        .collect();
    let axes: Vec<[f64; 3]> = layout
        .coils
        .iter()
        .flat_map(|c| {
            let p = c.position * 1e3;
            [
                p.to_array(),
                (p + c.axis() * AXIS_LENGTH_MM).to_array(),
                GAP,
            ]
        })
        .collect();
    let (lo, hi) = (grid.min_mm, grid.max_mm());
    let corner = |i: usize| {
        [
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ]
    };
    // The 12 edges: corners that differ in one bit.
    let edges: Vec<[f64; 3]> = (0..8usize)
        .flat_map(|i| {
            [1usize, 2, 4]
                .into_iter()
                .filter(move |b| i & b == 0)
                .map(move |b| (i, i | b))
        })
        .flat_map(|(a, b)| [corner(a), corner(b), GAP])
        .collect();
    let title = format!(
        "Layout {} — {} coils, axes {AXIS_LENGTH_MM:.0} mm long, and the test volume",
        layout.name,
        layout.coils.len()
    );
    let mut figure = Scatter3d::new(title)
        .with("test volume", edges, SeriesStyle::Line)
        .coloured(RGBColor(150, 150, 150))
        .thin()
        .with("coil axis", axes, SeriesStyle::Line)
        .coloured(series_colour(0))
        .with("coil centre", centres.clone(), SeriesStyle::Points)
        .coloured(series_colour(3));
    // Coil numbers (1-based, as users see them) just above the centres.
    figure.labels = centres
        .iter()
        .enumerate()
        .map(|(i, c)| (format!("{}", i + 1), [c[0] + 8.0, c[1], c[2] + 12.0]))
        .collect();
    Figure::Scatter(figure)
}
