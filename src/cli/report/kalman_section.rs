//! The Kalman section of the report: the paper's tracking experiment (section 4.3, Fig. 9; docs/MODEL.md
//! "Kalman experiment") on the report's layout with the report's noise level.

use super::{ReportFile, Section, csv_text, f3};
use crate::experiments::kalman_experiment::{
    KALMAN_CSV_HEADER, KalmanConfig, KalmanExperiment, KalmanResult, Trajectory, kalman_csv_rows,
};
use crate::figures::kalman_figures::{self as kf, KalmanTrace};
use crate::sim::{Layout, NoiseModel};
use anyhow::Result;

/// The trace the figures draw; the truth from the paper's trajectory (continuous angles), which
/// is the one [`KalmanExperiment::new`] runs.
fn trace_of(r: &KalmanResult) -> KalmanTrace {
    let s = &r.samples;
    let trajectory = Trajectory::paper();
    KalmanTrace {
        t_s: s.iter().map(|x| x.t_s).collect(),
        truth: s.iter().map(|x| trajectory.pose(x.t_s)).collect(),
        raw: s.iter().map(|x| x.raw).collect(),
        filtered: s.iter().map(|x| x.filtered).collect(),
        smoothed: if s.iter().all(|x| x.smoothed.is_some()) {
            s.iter().filter_map(|x| x.smoothed).collect()
        } else {
            Vec::new()
        },
    }
}

/// The Kalman CSV text: the core's format ([`KALMAN_CSV_HEADER`], [`kalman_csv_rows`]), the same
/// as `experiment kalman --csv` and the workbench's export.
fn kalman_csv(r: &KalmanResult) -> String {
    csv_text(&KALMAN_CSV_HEADER, kalman_csv_rows(r))
}

/// Runs the tracking experiment and describes the section's files.
pub fn section(layout: &Layout, noise: NoiseModel, seed: u64, what: &str) -> Result<Section> {
    let result = KalmanExperiment::new(layout, noise, seed, KalmanConfig::default())?.run();
    let trace = trace_of(&result);
    let line = |name: &str, e: &crate::experiments::kalman_experiment::RmsErrors| {
        (
            format!("{name}: RMS position / axis angle / |Δφ|+|Δθ|"),
            format!(
                "{} mm / {}° / {}°",
                f3(e.position_rms_mm),
                f3(e.axis_rms_deg),
                f3(e.orientation_rms_deg)
            ),
        )
    };
    let mut numbers = vec![
        line("raw solves", &result.raw),
        line("filtered", &result.filtered),
    ];
    if !trace.smoothed.is_empty() {
        numbers.push(line("smoothed (RTS)", &result.smoothed));
    }
    numbers.push((
        "raw solves that failed".into(),
        result.failed_solves.to_string(),
    ));
    Ok(Section {
        title: "Kalman filtering of a tracked trajectory".into(),
        note: format!(
            "{} samples at 1 Hz from (0, 0, 350) mm at (1, 2, 3) mm/s, angles from (−180°, −180°) at \
             (1, 2) °/s; each raw solve starts at the previous estimate; constant-velocity Kalman \
             filter and Rauch–Tung–Striebel smoother (paper section 4.3: 5.28 mm / 5.51° raw, \
             0.82 mm / 0.69° filtered on layout b).",
            result.samples.len()
        ),
        numbers,
        files: vec![
            ReportFile::text(
                "kalman.csv",
                "per sample: true, raw, filtered and smoothed pose, their position and axis-angle errors",
                kalman_csv(&result),
            ),
            ReportFile::text(
                "kalman_summary.json",
                "RMS errors of the raw, filtered and smoothed estimates (as `emtsim experiment kalman --json`)",
                format!(
                    "{}\n",
                    serde_json::to_string_pretty(&crate::cli::provenance::stamp(
                        &crate::cli::common::with_model(result.to_json(), layout)
                    ))?
                ),
            ),
            ReportFile::png(
                "kalman_position.png",
                "x, y, z against time: truth, raw solves, filter, smoother",
                kf::position_traces(&trace, what),
            ),
            ReportFile::png(
                "kalman_angles.png",
                "φ and θ against time (unwrapped along the truth)",
                kf::angle_traces(&trace, what),
            ),
            ReportFile::png(
                "kalman_errors.png",
                "position and axis-angle errors against time before and after filtering (Fig. 9 b, c)",
                kf::error_traces(&trace, what),
            ),
            ReportFile::png(
                "kalman_trajectory_3d.png",
                "true, raw and filtered positions in 3D (Fig. 9 a)",
                kf::trajectory_3d(&trace, what),
            ),
        ],
    })
}
