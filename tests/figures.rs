//! The figure functions: each writes a valid PNG of the stated size that is not blank and shows
//! its series in their colours; bad input gives errors, not panics.
//!
//! Set `EMTSIM_KEEP_FIGURES=DIR` to keep the rendered PNGs for looking at them.

use emtsim::figures::accuracy_figures::{layer_grids, short};
use emtsim::figures::figure_style::{SERIES, colour_map, series_colour};
use emtsim::figures::kalman_figures::{self, KalmanTrace};
use emtsim::figures::line_chart::{power_of_ten_label, tick_label};
use emtsim::figures::{
    ColourScale, Figure, FigureError, Histogram, HistogramSeries, LayerMaps, LineChart, Scatter3d,
    Series, SeriesStyle, write_png,
};
use emtsim::sim::Pose;
use emtsim::sim::test_volume::GridSpec;
use glam::DVec3;
use image::RgbImage;
use std::collections::HashSet;

fn decode(png: &[u8]) -> RgbImage {
    image::load_from_memory_with_format(png, image::ImageFormat::Png)
        .expect("a valid PNG")
        .to_rgb8()
}

fn keep(name: &str, png: &[u8]) {
    if let Ok(dir) = std::env::var("EMTSIM_KEEP_FIGURES") {
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(std::path::Path::new(&dir).join(name), png).unwrap();
    }
}

/// Number of pixels within 12 per channel of `c`.
fn count_near(img: &RgbImage, c: [u8; 3]) -> usize {
    img.pixels()
        .filter(|p| {
            p.0.iter()
                .zip(c)
                .all(|(&a, b)| (a as i32 - b as i32).abs() <= 12)
        })
        .count()
}

fn distinct_colours(img: &RgbImage) -> usize {
    img.pixels().map(|p| p.0).collect::<HashSet<_>>().len()
}

/// Checks size, non-blankness and that every colour in `colours` covers at least `min_px` pixels.
fn check(name: &str, png: &[u8], size: (u32, u32), colours: &[[u8; 3]], min_px: usize) -> RgbImage {
    keep(name, png);
    let img = decode(png);
    assert_eq!(img.dimensions(), size, "{name}: size");
    let distinct = distinct_colours(&img);
    assert!(distinct > 50, "{name}: only {distinct} colours — blank?");
    let white = count_near(&img, [255, 255, 255]);
    assert!(white < img.len() / 3 * 99 / 100, "{name}: almost all white");
    for &c in colours {
        let n = count_near(&img, c);
        assert!(
            n >= min_px,
            "{name}: colour {c:?} covers {n} px, expected ≥ {min_px}"
        );
    }
    img
}

fn rgb(c: plotters::style::RGBColor) -> [u8; 3] {
    [c.0, c.1, c.2]
}

fn sine(n: usize, k: f64, amp: f64) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| (i as f64, amp * (1.5 + (i as f64 * k).sin())))
        .collect()
}

#[test]
fn line_chart_draws_every_series_with_a_legend() {
    let chart = LineChart::new("Two series", "time (s)", "value (mm)")
        .with(Series::line("a", sine(100, 0.1, 1.0)).coloured(series_colour(2)))
        .with(
            Series::line("b", sine(100, 0.2, 2.0))
                .styled(SeriesStyle::Dashed)
                .coloured(series_colour(3)),
        );
    let png = chart.render().unwrap();
    check(
        "line.png",
        &png,
        (1200, 800),
        &[rgb(series_colour(2)), rgb(series_colour(3))],
        300,
    );
}

#[test]
fn log_line_chart_skips_zeros_and_nan_without_failing() {
    let mut pts: Vec<(f64, f64)> = (0..50)
        .map(|i| (i as f64, 10f64.powf(-(i as f64) / 5.0)))
        .collect();
    pts[10].1 = 0.0;
    pts[20].1 = f64::NAN;
    pts[30].1 = -1.0;
    let chart = LineChart::new("Convergence", "iteration", "error (mm)")
        .with(
            Series::line("points", pts)
                .styled(SeriesStyle::LineAndPoints)
                .coloured(series_colour(4)),
        )
        .log_y();
    let png = chart.render().unwrap();
    check(
        "line_log.png",
        &png,
        (1200, 800),
        &[rgb(series_colour(4))],
        300,
    );
}

#[test]
fn panels_figure_has_the_stated_size() {
    let charts: Vec<LineChart> = (0..3)
        .map(|k| {
            LineChart::new(format!("panel {k}"), "t (s)", "v (V)")
                .with(Series::line("s", sine(40, 0.3, 1.0)))
        })
        .collect();
    let fig = Figure::Panels {
        title: "Three panels".into(),
        charts,
        cols: 1,
        size: (1000, 1100),
    };
    assert_eq!(fig.size(), (1000, 1100));
    let png = fig.render().unwrap();
    // The single series of each panel takes the first colour (black).
    check("panels.png", &png, (1000, 1100), &[rgb(SERIES[0])], 300);
}

#[test]
fn histogram_counts_every_value_once_and_renders() {
    let values: Vec<f64> = (1..=500)
        .map(|i| (i as f64 * 0.37).sin().abs() * 10.0 + 0.01)
        .collect();
    let mut h = Histogram::new(
        "Errors",
        "error (mm)",
        HistogramSeries {
            name: "e".into(),
            values: values.clone(),
        },
    );
    h.bins = 25;
    let edges = h.edges().unwrap();
    let counts = h.counts(&edges);
    assert_eq!(counts[0].iter().sum::<usize>(), values.len());
    // Each bin against a brute-force count (the last bin is closed on the right).
    for k in 0..25 {
        let inside = values
            .iter()
            .filter(|&&v| v >= edges[k] && (v < edges[k + 1] || (k == 24 && v <= edges[25])))
            .count();
        assert_eq!(counts[0][k], inside, "bin {k}");
    }
    let png = h.render().unwrap();
    check("hist.png", &png, (1200, 800), &[], 0);
}

#[test]
fn log_histogram_puts_zeros_in_the_first_bin() {
    let mut values: Vec<f64> = (0..200)
        .map(|i| 10f64.powf(i as f64 / 50.0 - 2.0))
        .collect();
    values.extend([0.0, 0.0, f64::NAN]);
    let mut h = Histogram::new(
        "Log",
        "error (mm, log scale)",
        HistogramSeries {
            name: "e".into(),
            values,
        },
    );
    h.log_x = true;
    h.series.push(HistogramSeries {
        name: "f".into(),
        values: vec![0.05, 0.5, 5.0],
    });
    let edges = h.edges().unwrap();
    let counts = h.counts(&edges);
    assert_eq!(
        counts[0].iter().sum::<usize>(),
        202,
        "NaN left out, zeros kept"
    );
    assert!(counts[0][0] >= 2);
    assert_eq!(edges[0], -2.0, "lowest decade 0.01 mm");
    let png = h.render().unwrap();
    check("hist_log.png", &png, (1200, 800), &[], 0);
}

#[test]
fn layer_grids_follow_the_grid_order() {
    let grid = GridSpec::PAPER;
    // Value = a code of the grid point's position, from GridSpec::position (the independent truth).
    let values: Vec<f64> = (0..grid.len())
        .map(|j| {
            let p = grid.position(j) * 1e3;
            p.x * 1e6 + p.y * 1e3 + p.z
        })
        .collect();
    let layers = layer_grids(&grid, &values, |_| String::new());
    assert_eq!(layers.len(), 6);
    for (iz, l) in layers.iter().enumerate() {
        assert_eq!(l.label, format!("z = {} mm", 50 + 100 * iz));
        for (iy, &y) in l.y_mm.iter().enumerate() {
            for (ix, &x) in l.x_mm.iter().enumerate() {
                let z = 50.0 + 100.0 * iz as f64;
                let want = x * 1e6 + y * 1e3 + z;
                assert!(
                    (l.at(ix, iy) - want).abs() < 1e-6,
                    "({ix},{iy},{iz}): {} vs {want}",
                    l.at(ix, iy)
                );
            }
        }
    }
}

#[test]
fn heat_map_shows_both_ends_of_the_colour_scale_and_a_missing_cell() {
    let grid = GridSpec::from_ranges(
        [-100.0, -100.0, 50.0],
        [100.0, 100.0, 150.0],
        [50.0, 50.0, 100.0],
    )
    .unwrap();
    let mut values: Vec<f64> = (0..grid.len()).map(|j| j as f64).collect();
    values[7] = f64::NAN;
    let mut maps = LayerMaps::new(
        "Map",
        "value (mm)",
        layer_grids(&grid, &values, |_| String::new()),
    );
    maps.scale = ColourScale::Linear;
    maps.size = (1200, 800);
    let png = maps.render().unwrap();
    let lo = rgb(colour_map(0.0));
    let hi = rgb(colour_map(1.0));
    check(
        "heatmap.png",
        &png,
        (1200, 800),
        &[lo, hi, [190, 190, 190]],
        400,
    );
}

#[test]
fn log_heat_map_renders_the_paper_grid() {
    let grid = GridSpec::PAPER;
    let values: Vec<f64> = (0..grid.len()).map(|j| 0.01 * (1.0 + j as f64)).collect();
    let maps = LayerMaps::new(
        "Paper grid",
        "error (mm)",
        layer_grids(&grid, &values, |_| "mean".into()),
    );
    let png = maps.render().unwrap();
    check(
        "heatmap_log.png",
        &png,
        maps.size,
        &[rgb(colour_map(1.0))],
        100,
    );
}

#[test]
fn scatter3d_renders_its_series() {
    let helix = |r: f64| {
        (0..100)
            .map(|i| {
                [
                    r * (i as f64 * 0.1).cos(),
                    r * (i as f64 * 0.1).sin(),
                    i as f64,
                ]
            })
            .collect()
    };
    let s = Scatter3d::new("Helix")
        .with("a", helix(50.0), SeriesStyle::Line)
        .with("b", helix(40.0), SeriesStyle::Points);
    let png = s.render().unwrap();
    check(
        "scatter3d.png",
        &png,
        (1200, 900),
        &[rgb(series_colour(1))],
        200,
    );
}

fn synthetic_trace() -> KalmanTrace {
    let n = 60;
    let t_s: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let truth: Vec<Pose> = t_s
        .iter()
        .map(|&t| Pose::from_mm_deg(t, 2.0 * t, 350.0 + 3.0 * t, -180.0 + t, -180.0 + 2.0 * t))
        .collect();
    let wobble = |k: f64| {
        truth
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let d = k * ((i * 7 % 11) as f64 - 5.0);
                // The raw estimates come back normalised, as a solver returns them.
                Pose::new(
                    p.position + DVec3::splat(d * 1e-3),
                    p.phi + d.to_radians() * 0.2,
                    p.theta,
                )
                .normalized()
            })
            .collect::<Vec<_>>()
    };
    KalmanTrace {
        raw: wobble(1.0),
        filtered: wobble(0.2),
        smoothed: wobble(0.1),
        t_s,
        truth,
    }
}

#[test]
fn kalman_figures_render_every_estimate() {
    let trace = synthetic_trace();
    let colours = [
        rgb(series_colour(0)),
        rgb(series_colour(kalman_figures::RAW_SERIES)),
        rgb(series_colour(kalman_figures::FILTERED_SERIES)),
        rgb(series_colour(kalman_figures::SMOOTHED_SERIES)),
    ];
    for (name, fig) in [
        (
            "kalman_position.png",
            kalman_figures::position_traces(&trace, "test"),
        ),
        (
            "kalman_angles.png",
            kalman_figures::angle_traces(&trace, "test"),
        ),
    ] {
        let png = fig.render().unwrap();
        check(name, &png, fig.size(), &colours, 150);
    }
    let fig = kalman_figures::error_traces(&trace, "test");
    let png = fig.render().unwrap();
    check("kalman_errors.png", &png, fig.size(), &colours[1..], 150);
    let fig = kalman_figures::trajectory_3d(&trace, "test");
    let png = fig.render().unwrap();
    check("kalman_3d.png", &png, fig.size(), &colours[..3], 100);
}

#[test]
fn angle_traces_unwrap_the_estimates_along_the_truth() {
    // Raw angles normalised into (−180°, 180°] would jump by 360° (and flip θ) without unwrapping:
    // the drawn series must stay within a few degrees of the truth.
    let trace = synthetic_trace();
    let Figure::Panels { charts, .. } = kalman_figures::angle_traces(&trace, "t") else {
        panic!("panels")
    };
    for c in &charts {
        let truth = &c.series[0].points;
        for s in &c.series[1..] {
            for (a, b) in truth.iter().zip(&s.points) {
                assert!(
                    (a.1 - b.1).abs() < 3.0,
                    "{}: {} vs truth {}",
                    s.name,
                    b.1,
                    a.1
                );
            }
        }
    }
}

#[test]
fn errors_instead_of_panics() {
    let empty = LineChart::new("Empty", "x", "y");
    assert!(matches!(empty.render(), Err(FigureError::NoData(_))));
    let only_nan = LineChart::new("NaN", "x", "y").with(Series::line("s", vec![(0.0, f64::NAN)]));
    assert!(matches!(only_nan.render(), Err(FigureError::NoData(_))));
    let negative_log = LineChart::new("Log", "x", "y")
        .with(Series::line("s", vec![(0.0, -1.0), (1.0, 0.0)]))
        .log_y();
    assert!(matches!(negative_log.render(), Err(FigureError::NoData(_))));
    let mut tiny = LineChart::new("Tiny", "x", "y").with(Series::line("s", sine(5, 1.0, 1.0)));
    tiny.size = (10, 10);
    assert!(matches!(tiny.render(), Err(FigureError::Size(10, 10))));
    let maps = LayerMaps::new("None", "v", vec![]);
    assert!(matches!(maps.render(), Err(FigureError::NoData(_))));
    let h = Histogram::new(
        "Nothing",
        "x",
        HistogramSeries {
            name: "e".into(),
            values: vec![f64::NAN],
        },
    );
    assert!(matches!(h.render(), Err(FigureError::NoData(_))));
}

#[test]
fn write_png_into_a_missing_folder_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let png = LineChart::new("t", "x", "y")
        .with(Series::line("s", sine(5, 1.0, 1.0)))
        .render()
        .unwrap();
    let bad = dir.path().join("no/such/folder/f.png");
    let err = write_png(&bad, &png).unwrap_err().to_string();
    assert!(err.contains("no/such/folder"), "{err}");
    let good = dir.path().join("f.png");
    write_png(&good, &png).unwrap();
    assert_eq!(std::fs::read(&good).unwrap(), png);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "no temporary file left: {leftovers:?}");
}

#[test]
fn labels_are_short_and_exact() {
    assert_eq!(tick_label(&0.25), "0.25");
    assert_eq!(tick_label(&150.0), "150");
    assert_eq!(tick_label(&-0.0), "0");
    assert_eq!(tick_label(&1.5e-5), "1.5e-5");
    assert_eq!(power_of_ten_label(&-2.0), "0.01");
    assert_eq!(power_of_ten_label(&3.0), "1000");
    assert_eq!(power_of_ten_label(&-5.0), "10⁻⁵");
    assert_eq!(power_of_ten_label(&0.5), "");
    assert_eq!(short(1.2345), "1.23");
    assert_eq!(short(0.012345), "0.0123");
    assert_eq!(short(123.45), "123");
}
