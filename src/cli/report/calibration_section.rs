//! The calibration section of the report: the paper's calibration experiment (sections 2.2, 4.2,
//! Fig. 7; docs/MODEL.md "Calibration") applied to the report's layout.
//!
//! Each run is `emtsim experiment calibration` on the report's layout
//! ([`run_calibration_experiment`], all 726 test poses): the true layout is the report's layout
//! plus the Table 2 shifts × 1, × 10 and × 100 (coil i gets row i mod 8 of the table); the
//! "measured" voltages are the true layout's at the 726 test poses, noise-free, at −100 dBW and
//! at −80 dBW (a 6-DOF sensor's from each of its coils); the calibration starts at the nominal
//! layout. The tracking RMS (−100 dBW, seed + 1) before, after and with the true layout as model
//! judges each result.

use super::{ReportFile, Section, cell, csv_text, f3};
use crate::experiments::calibration_experiment::{
    CalibrationExperimentConfig, run_calibration_experiment,
};
use crate::figures::calibration_figures::{CalibrationPoint, CalibrationRun, convergence};
use crate::sim::{Layout, NoiseModel, SimError, TestVolume};
use anyhow::{Context, Result};
use rayon::prelude::*;
use serde_json::{Value, json};

/// The shift factors of the paper's Fig. 7.
pub const SCALES: [f64; 3] = [1.0, 10.0, 100.0];
/// The noise levels of the paper's Fig. 7 (dBW; `None`: noise-free).
pub const NOISE_LEVELS: [Option<f64>; 3] = [None, Some(-100.0), Some(-80.0)];

/// Header of the calibration history CSV: the run's shift scale and noise level, then the
/// core's columns ([`crate::experiments::calibration::HISTORY_HEADER`]).
pub fn history_header() -> Vec<&'static str> {
    let mut h = vec!["scale", "noise_dbw"];
    h.extend(crate::experiments::calibration::HISTORY_HEADER);
    h
}

/// One finished run.
struct Run {
    scale: f64,
    noise: NoiseModel,
    history: Vec<crate::experiments::calibration::CalibrationRecord>,
    iterations: usize,
    converged: bool,
    max_before: (f64, f64),
    max_after: (f64, f64),
    tracking: (f64, f64, f64),
    /// A 6-DOF sensor's tracking rotation RMS, degrees.
    tracking_rotation: Option<(f64, f64, f64)>,
}

fn run_one(nominal: &Layout, scale: f64, noise: NoiseModel, seed: u64) -> Result<Run, SimError> {
    let config = CalibrationExperimentConfig {
        scale,
        noise,
        samples: TestVolume::paper().len(),
        seed,
    };
    let r = run_calibration_experiment(nominal, &config)?;
    let t = r.tracking_position_rms_mm;
    Ok(Run {
        scale,
        noise,
        iterations: r.iterations,
        converged: r.converged,
        max_before: (
            r.max_coil_position_error_mm.before,
            r.max_coil_orientation_error_deg.before,
        ),
        max_after: (
            r.max_coil_position_error_mm.after,
            r.max_coil_orientation_error_deg.after,
        ),
        tracking: (t.before, t.after, t.unshifted),
        tracking_rotation: r
            .tracking_rotation_rms_deg
            .map(|t| (t.before, t.after, t.unshifted)),
        history: r.history,
    })
}

fn run_json(r: &Run) -> Value {
    let num = crate::cli::common::json_num;
    let mut v = json!({
        "scale": num(r.scale),
        "noise_dbw": r.noise.dbw(),
        "samples": 726,
        "iterations": r.iterations,
        "converged": r.converged,
        "max_coil_position_error_mm": {"before": num(r.max_before.0), "after": num(r.max_after.0)},
        "max_coil_orientation_error_deg": {"before": num(r.max_before.1), "after": num(r.max_after.1)},
        "tracking_position_rms_mm": {
            "before": num(r.tracking.0), "after": num(r.tracking.1), "unshifted": num(r.tracking.2),
        },
    });
    // As `experiment calibration --json` gives it for a 6-DOF sensor.
    if let Some((before, after, unshifted)) = r.tracking_rotation {
        v["tracking_rotation_rms_deg"] =
            json!({"before": num(before), "after": num(after), "unshifted": num(unshifted)});
    }
    v
}

fn noise_name(noise: NoiseModel) -> String {
    super::short_noise(noise)
}

/// Runs the nine calibrations (in parallel) and describes the section's files.
pub fn section(layout: &Layout, seed: u64, what: &str) -> Result<Section> {
    let jobs: Vec<(f64, NoiseModel)> = NOISE_LEVELS
        .iter()
        .flat_map(|&db| SCALES.iter().map(move |&s| (s, NoiseModel::from_dbw(db))))
        .collect();
    let runs: Vec<Run> = jobs
        .par_iter()
        .map(|&(scale, noise)| {
            run_one(layout, scale, noise, seed)
                .with_context(|| format!("calibration, shifts ×{scale}, {}", noise_name(noise)))
        })
        .collect::<Result<_>>()?;

    let rows = runs.iter().flat_map(|r| {
        r.history.iter().map(move |h| {
            let mut row = vec![cell(r.scale), r.noise.dbw().map_or(String::new(), cell)];
            row.extend(crate::experiments::calibration::history_csv_row(h));
            row
        })
    });
    let history_csv = csv_text(&history_header(), rows);
    let fig_runs: Vec<CalibrationRun> = runs
        .iter()
        .map(|r| CalibrationRun {
            scale: r.scale,
            noise_dbw: r.noise.dbw(),
            history: r
                .history
                .iter()
                .map(|h| CalibrationPoint {
                    iteration: h.iteration,
                    residual_v: h.residual_v,
                    position_error_mm: h.coil_position_error_sum_mm.unwrap_or(f64::NAN),
                    orientation_error_deg: h.coil_orientation_error_sum_deg.unwrap_or(f64::NAN),
                })
                .collect(),
        })
        .collect();
    let summary = json!({ "runs": runs.iter().map(run_json).collect::<Vec<_>>() });
    let numbers = runs
        .iter()
        .map(|r| {
            (
                format!("shifts ×{}, {}: max coil error after (mm / °), iterations", r.scale, noise_name(r.noise)),
                format!(
                    "{} / {} (before {} / {}), {} iterations; tracking RMS {} mm (nominal {}, true layout {})",
                    sci(r.max_after.0),
                    sci(r.max_after.1),
                    f3(r.max_before.0),
                    f3(r.max_before.1),
                    r.iterations,
                    f3(r.tracking.1),
                    f3(r.tracking.0),
                    f3(r.tracking.2)
                ),
            )
        })
        .collect();
    Ok(Section {
        title: "Calibration of the coil poses".into(),
        note: format!(
            "The paper's calibration experiment on this layout (`emtsim experiment calibration`): \
             the true coils are the nominal ones shifted by Table 2 × 1, × 10 and × 100 (coil i by \
             row i mod 8); the voltages measured {} at the 726 test poses (noise-free, −100 dBW, \
             −80 dBW) are fitted by the {} × 5 coil shifts, starting at the nominal layout. The \
             layout's metal and electronics are left out. Errors are summed over the coils against \
             the true layout (Fig. 7). Tracking RMS: all 726 poses at −100 dBW solved with each \
             model{}.",
            if layout.sensor_coils.is_empty() {
                "with the sensor"
            } else {
                "with each coil of the 6-DOF sensor"
            },
            layout.coils.len(),
            if layout.sensor_coils.is_empty() {
                ""
            } else {
                " (6-DOF solves)"
            }
        ),
        numbers,
        files: vec![
            ReportFile::text(
                "calibration_history.csv",
                "per run (scale, noise) and iteration: residual, summed and largest coil errors",
                history_csv,
            ),
            ReportFile::text(
                "calibration_summary.json",
                "per run: iterations, largest coil errors before/after, tracking RMS before/after/true layout",
                format!(
                    "{}\n",
                    serde_json::to_string_pretty(&crate::cli::provenance::stamp_made_by(&summary))?
                ),
            ),
            ReportFile::png(
                "calibration_convergence.png",
                "summed coil position (top) and orientation (bottom) errors against the iteration, log scale (Fig. 7)",
                convergence(&fig_runs, what),
            ),
        ],
    })
}

/// A small number in scientific notation (`3.2e-9`), others with 3 decimals.
fn sci(v: f64) -> String {
    if v.is_finite() && v != 0.0 && v.abs() < 1e-2 {
        format!("{v:.1e}")
    } else {
        f3(v)
    }
}
