//! The figures of the Kalman experiment (paper section 4.3, Fig. 9): the true, raw, filtered and
//! smoothed pose components against time, their errors against time, and the 3D trajectories.
//!
//! Input is plain data ([`KalmanTrace`]) so that any filter run can be drawn. The true angles are
//! drawn as one continuous series and each estimate as the representation of its axis closest to
//! the true one (docs/MODEL.md "Conventions"), so neither a 360° wrap nor the (φ + 180°, −θ) flip of a
//! normalised 5-DOF pose draws as a jump.

use super::Figure;
use super::figure_style::series_colour;
use super::line_chart::{LineChart, Series, SeriesStyle};
use super::scatter3d::Scatter3d;
use crate::sim::direction::closest_equivalent;
use crate::sim::{Pose, PoseErrors, Stats};

/// One run of the filter: per sample the time and the four poses.
#[derive(Clone, Debug, Default)]
pub struct KalmanTrace {
    /// Sample times, s.
    pub t_s: Vec<f64>,
    /// The true poses.
    pub truth: Vec<Pose>,
    /// The raw (unfiltered) solves.
    pub raw: Vec<Pose>,
    /// The filter's estimates.
    pub filtered: Vec<Pose>,
    /// The smoother's estimates (empty when there is none).
    pub smoothed: Vec<Pose>,
}

/// The colour of the raw solves in [`SERIES`](super::figure_style::SERIES): vermillion. The workbench's Kalman plots and 3D
/// paths take the same hues (`gui::scene::PATH_COLORS`; the filter's in the palette's lighter
/// blue, which reads on its dark background).
pub const RAW_SERIES: usize = 3;
/// The colour of the filter's estimates in [`SERIES`](super::figure_style::SERIES): blue.
pub const FILTERED_SERIES: usize = 2;
/// The filter's blue on a dark background (the workbench's): the palette's sky blue, since its
/// blue is too dark there.
pub const FILTERED_ON_DARK_SERIES: usize = 6;
/// The colour of the smoother's estimates in [`SERIES`](super::figure_style::SERIES): bluish green.
pub const SMOOTHED_SERIES: usize = 4;

/// Names and colours of the estimates, in drawing order.
const ESTIMATES: [(&str, usize); 3] = [
    ("raw", RAW_SERIES),
    ("filtered", FILTERED_SERIES),
    ("smoothed", SMOOTHED_SERIES),
];

impl KalmanTrace {
    fn estimates(&self) -> Vec<(&'static str, usize, &[Pose])> {
        let all = [&self.raw, &self.filtered, &self.smoothed];
        ESTIMATES
            .iter()
            .zip(all)
            .filter(|(_, v)| !v.is_empty())
            .map(|(&(n, c), v)| (n, c, v.as_slice()))
            .collect()
    }

    /// The true angles as one continuous series (radians): each sample the representation of
    /// its axis closest to the previous sample's, so neither a 360° wrap nor the (φ + 180°, −θ)
    /// flip of a normalised pose near the pole shows as a jump.
    pub fn truth_angles(&self) -> (Vec<f64>, Vec<f64>) {
        let mut phi = Vec::with_capacity(self.truth.len());
        let mut theta = Vec::with_capacity(self.truth.len());
        for (k, p) in self.truth.iter().enumerate() {
            let (a, b) = if k == 0 {
                (p.phi, p.theta)
            } else {
                closest_equivalent(p.phi, p.theta, phi[k - 1], theta[k - 1])
            };
            phi.push(a);
            theta.push(b);
        }
        (phi, theta)
    }

    /// `est` with each axis written as the representation closest to the true one (radians).
    pub fn angles_near_truth(&self, est: &[Pose]) -> Vec<(f64, f64)> {
        let (phi_t, theta_t) = self.truth_angles();
        est.iter()
            .zip(phi_t.iter().zip(&theta_t))
            .map(|(p, (&rp, &rt))| closest_equivalent(p.phi, p.theta, rp, rt))
            .collect()
    }

    /// Position errors (mm) and axis-angle errors (°) of `est` per sample.
    pub fn errors(&self, est: &[Pose]) -> (Vec<f64>, Vec<f64>) {
        self.truth
            .iter()
            .zip(est)
            .map(|(t, e)| {
                let err = PoseErrors::between(t, e);
                (err.position_m * 1e3, err.axis_rad.to_degrees())
            })
            .unzip()
    }
}

fn style_of(name: &str) -> SeriesStyle {
    match name {
        "raw" => SeriesStyle::Points,
        "smoothed" => SeriesStyle::Dashed,
        _ => SeriesStyle::Line,
    }
}

/// x, y, z against time: truth, raw, filtered, smoothed (three panels).
pub fn position_traces(trace: &KalmanTrace, what: &str) -> Figure {
    let charts = ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(a, axis)| {
            let comp = |p: &Pose| p.position.to_array()[a] * 1e3;
            let pts = |v: &[Pose]| {
                trace
                    .t_s
                    .iter()
                    .zip(v)
                    .map(|(&t, p)| (t, comp(p)))
                    .collect::<Vec<_>>()
            };
            let mut c = LineChart::new(
                format!("{axis} against time"),
                "time (s)",
                format!("{axis} (mm)"),
            )
            .with(Series::line("truth", pts(&trace.truth)).coloured(series_colour(0)));
            for (name, colour, est) in trace.estimates() {
                c = c.with(
                    Series::line(name, pts(est))
                        .styled(style_of(name))
                        .coloured(series_colour(colour)),
                );
            }
            c.marker_px = Some(4);
            c
        })
        .collect();
    Figure::Panels {
        title: format!("Sensor position while tracking — {what}"),
        charts,
        cols: 1,
        size: (1400, 1200),
    }
}

/// φ and θ against time (degrees, unwrapped along the truth): two panels.
pub fn angle_traces(trace: &KalmanTrace, what: &str) -> Figure {
    let (phi_t, theta_t) = trace.truth_angles();
    let near_truth = |v: &[Pose]| -> Vec<(f64, f64)> {
        v.iter()
            .zip(phi_t.iter().zip(&theta_t))
            .map(|(p, (&rp, &rt))| closest_equivalent(p.phi, p.theta, rp, rt))
            .collect()
    };
    let charts = ["φ (yaw)", "θ (pitch)"]
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let pick = |a: &(f64, f64)| if k == 0 { a.0 } else { a.1 }.to_degrees();
            let pts = |v: &[(f64, f64)]| {
                trace
                    .t_s
                    .iter()
                    .zip(v)
                    .map(|(&t, a)| (t, pick(a)))
                    .collect::<Vec<_>>()
            };
            let truth: Vec<(f64, f64)> =
                phi_t.iter().copied().zip(theta_t.iter().copied()).collect();
            let mut c = LineChart::new(
                format!("{name} against time"),
                "time (s)",
                format!("{} (°)", &name[..name.find(' ').unwrap_or(name.len())]),
            )
            .with(Series::line("truth", pts(&truth)).coloured(series_colour(0)));
            for (est_name, colour, est) in trace.estimates() {
                c = c.with(
                    Series::line(est_name, pts(&near_truth(est)))
                        .styled(style_of(est_name))
                        .coloured(series_colour(colour)),
                );
            }
            c.marker_px = Some(4);
            c
        })
        .collect();
    Figure::Panels {
        title: format!("Sensor orientation while tracking — {what}"),
        charts,
        cols: 1,
        size: (1400, 1000),
    }
}

/// Position and axis-angle errors against time for the raw, filtered and smoothed estimates, RMS
/// in the legend (the paper's Fig. 9(b), (c)).
pub fn error_traces(trace: &KalmanTrace, what: &str) -> Figure {
    let mut pos = LineChart::new("Position error", "time (s)", "position error (mm)");
    let mut axis = LineChart::new("Axis-angle error", "time (s)", "axis angle error (°)");
    for (name, colour, est) in trace.estimates() {
        let (p, a) = trace.errors(est);
        let rms = |v: &[f64]| Stats::of(v).rms;
        let pts = |v: &[f64]| {
            trace
                .t_s
                .iter()
                .copied()
                .zip(v.iter().copied())
                .collect::<Vec<_>>()
        };
        let style = if name == "raw" {
            SeriesStyle::LineAndPoints
        } else {
            style_of(name)
        };
        pos = pos.with(
            Series::line(
                format!(
                    "{name} (RMS {} mm)",
                    super::accuracy_figures::short(rms(&p))
                ),
                pts(&p),
            )
            .styled(style)
            .coloured(series_colour(colour)),
        );
        axis = axis.with(
            Series::line(
                format!("{name} (RMS {}°)", super::accuracy_figures::short(rms(&a))),
                pts(&a),
            )
            .styled(style)
            .coloured(series_colour(colour)),
        );
    }
    for c in [&mut pos, &mut axis] {
        c.marker_px = Some(3);
        c.y_range = super::finite_range(c.series.iter().flat_map(|s| s.points.iter().map(|p| p.1)))
            .map(|(_, hi)| (0.0, hi * 1.05));
    }
    Figure::Panels {
        title: format!("Tracking errors before and after filtering — {what}"),
        charts: vec![pos, axis],
        cols: 1,
        size: (1400, 1000),
    }
}

/// The true, raw and filtered positions in 3D (the paper's Fig. 9(a)).
pub fn trajectory_3d(trace: &KalmanTrace, what: &str) -> Figure {
    let mm = |v: &[Pose]| {
        v.iter()
            .map(|p| (p.position * 1e3).to_array())
            .collect::<Vec<_>>()
    };
    // Raw markers first, the true line last so that it stays visible on top of the filter's.
    let mut s = Scatter3d::new(format!("Sensor positions in 3D — {what}"))
        .with("raw", mm(&trace.raw), SeriesStyle::Points)
        .coloured(series_colour(RAW_SERIES));
    if !trace.filtered.is_empty() {
        s = s
            .with("filtered", mm(&trace.filtered), SeriesStyle::Line)
            .coloured(series_colour(FILTERED_SERIES));
    }
    s = s
        .with("truth", mm(&trace.truth), SeriesStyle::Line)
        .coloured(series_colour(0))
        .thin();
    Figure::Scatter(s)
}
