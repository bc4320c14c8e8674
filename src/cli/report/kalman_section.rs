//! The Kalman section of the report: the paper's tracking experiment (section 4.3, Fig. 9; SPEC
//! "Kalman experiment") on the report's layout with the report's noise level.

use super::{ReportFile, Section, cell, csv_text, f3};
use crate::experiments::kalman_experiment::{
    KalmanConfig, KalmanExperiment, KalmanResult, Trajectory,
};
use crate::figures::kalman_figures::{self as kf, KalmanTrace};
use crate::sim::{Layout, NoiseModel, Pose};
use anyhow::Result;

/// Header of the Kalman CSV: time, the true/raw/filtered/smoothed poses (mm, degrees), their
/// errors, and whether the raw solve converged. The true angles are the trajectory's continuous
/// ones (not normalised) and every estimate's angles the representation of its axis closest to the
/// truth, so each angle column is a continuous series that plots without jumps.
pub fn kalman_header() -> Vec<String> {
    let mut h = vec!["t_s".to_string()];
    for who in ["true", "raw", "filtered", "smoothed"] {
        for c in ["x_mm", "y_mm", "z_mm", "phi_deg", "theta_deg"] {
            h.push(format!("{who}_{c}"));
        }
    }
    for who in ["raw", "filtered", "smoothed"] {
        h.push(format!("{who}_pos_err_mm"));
        h.push(format!("{who}_axis_err_deg"));
    }
    h.push("raw_converged".into());
    h
}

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

/// The cells of `p` with the angles `angles` (radians).
fn pose_cells(p: Option<(&Pose, (f64, f64))>) -> Vec<String> {
    match p {
        Some((p, (phi, theta))) => Pose::new(p.position, phi, theta)
            .to_mm_deg()
            .iter()
            .map(|&v| cell(v))
            .collect(),
        None => vec![String::new(); 5],
    }
}

/// The Kalman CSV text.
fn kalman_csv(r: &KalmanResult, trace: &KalmanTrace) -> String {
    let header = kalman_header();
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let (phi_t, theta_t) = trace.truth_angles();
    let near = |v: &[Pose]| trace.angles_near_truth(v);
    let (raw, filtered, smoothed) = (
        near(&trace.raw),
        near(&trace.filtered),
        near(&trace.smoothed),
    );
    let rows = r.samples.iter().enumerate().map(|(k, s)| {
        let mut row = vec![cell(s.t_s)];
        row.extend(pose_cells(Some((&trace.truth[k], (phi_t[k], theta_t[k])))));
        row.extend(pose_cells(Some((&s.raw, raw[k]))));
        row.extend(pose_cells(Some((&s.filtered, filtered[k]))));
        row.extend(pose_cells(
            s.smoothed.as_ref().zip(smoothed.get(k).copied()),
        ));
        for e in [
            Some(s.raw_errors),
            Some(s.filtered_errors),
            s.smoothed_errors,
        ] {
            match e {
                Some(e) => {
                    row.push(cell(e.position_m * 1e3));
                    row.push(cell(e.axis_rad.to_degrees()));
                }
                None => row.extend([String::new(), String::new()]),
            }
        }
        row.push(s.raw_converged.to_string());
        row
    });
    csv_text(&header, rows)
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
                kalman_csv(&result, &trace),
            ),
            ReportFile::text(
                "kalman_summary.json",
                "RMS errors of the raw, filtered and smoothed estimates (as `emtsim experiment kalman --json`)",
                format!(
                    "{}\n",
                    serde_json::to_string_pretty(&crate::cli::common::with_model(
                        result.to_json(),
                        layout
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
