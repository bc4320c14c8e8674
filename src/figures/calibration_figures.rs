//! The figures of the calibration experiment (paper section 4.2, Fig. 7): the summed coil
//! position and orientation errors against the iteration, one column per noise level and one
//! series per size of the shifts, on log axes.

use super::Figure;
use super::figure_style::series_colour;
use super::line_chart::{LineChart, Series, SeriesStyle};

/// One iteration of a calibration run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationPoint {
    /// Iteration (0 = the nominal layout, before the first step).
    pub iteration: usize,
    /// Root-mean-square voltage residual, V.
    pub residual_v: f64,
    /// Sum over the coils of the position error against the true layout, mm.
    pub position_error_mm: f64,
    /// Sum over the coils of the orientation (axis angle) error against the true layout, degrees.
    pub orientation_error_deg: f64,
}

/// One calibration run: the shift scale, the noise level and the history.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationRun {
    /// The factor on the Table 2 shifts (1, 10, 100).
    pub scale: f64,
    /// Noise on the measured voltages, dBW (`None`: noise-free).
    pub noise_dbw: Option<f64>,
    /// The history, iteration 0 first.
    pub history: Vec<CalibrationPoint>,
}

fn noise_name(noise: Option<f64>) -> String {
    match noise {
        Some(db) => format!("{db} dBW").replace('-', "−"),
        None => "no noise".into(),
    }
}

/// Fig. 7 for `runs`: a column per noise level (in the order met), the position sums above, the
/// orientation sums below, a series per scale.
pub fn convergence(runs: &[CalibrationRun], what: &str) -> Figure {
    let mut levels: Vec<Option<f64>> = Vec::new();
    for r in runs {
        if !levels.contains(&r.noise_dbw) {
            levels.push(r.noise_dbw);
        }
    }
    let mut scales: Vec<f64> = runs.iter().map(|r| r.scale).collect();
    scales.sort_by(f64::total_cmp);
    scales.dedup();
    let letters = ['a', 'b', 'c', 'd', 'e', 'f', 'g', 'h', 'i', 'j', 'k', 'l'];
    let panel = |row: usize, col: usize, level: Option<f64>| {
        let (title, y) = if row == 0 {
            ("coil position error", "Σ position error (mm)")
        } else {
            ("coil orientation error", "Σ orientation error (°)")
        };
        let letter = letters[(row * levels.len() + col) % letters.len()];
        let mut c = LineChart::new(
            format!("({letter}) {title}, {}", noise_name(level)),
            "iteration",
            y,
        )
        .log_y();
        for r in runs.iter().filter(|r| r.noise_dbw == level) {
            let k = scales.iter().position(|&s| s == r.scale).unwrap_or(0);
            let pts = r
                .history
                .iter()
                .map(|h| {
                    (
                        h.iteration as f64,
                        if row == 0 {
                            h.position_error_mm
                        } else {
                            h.orientation_error_deg
                        },
                    )
                })
                .collect();
            c = c.with(
                Series::line(format!("shifts ×{}", r.scale), pts)
                    .styled(SeriesStyle::LineAndPoints)
                    .coloured(series_colour(k + 1)),
            );
        }
        c.marker_px = Some(4);
        c
    };
    let charts: Vec<LineChart> = (0..2)
        .flat_map(|row| {
            levels
                .iter()
                .enumerate()
                .map(move |(col, &l)| (row, col, l))
        })
        .map(|(r, c, l)| panel(r, c, l))
        .collect();
    let cols = levels.len().max(1);
    Figure::Panels {
        title: format!(
            "Calibration of the coil poses: summed errors against the iteration — {what}"
        ),
        charts,
        cols,
        size: ((620 * cols as u32).clamp(900, 2000), 1100),
    }
}
