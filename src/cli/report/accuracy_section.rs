//! The accuracy section of the report: the paper's 726 poses (section 3.2, Table 3, Figs. 5–6).

use super::{ReportFile, Section, f3, summary_csv};
use crate::cli::common::summary_json;
use crate::figures::{Figure, accuracy_figures as acc};
use crate::sim::csv_io::write_accuracy;
use crate::sim::{AccuracySweep, Layout, NoiseModel, TestVolume};
use anyhow::Result;

/// Accuracy over the paper's 726 poses (section 3.2, Table 3, Figs. 5 and 6).
/// Also returns the position error of each pose, mm.
pub fn section(
    layout: &Layout,
    noise: NoiseModel,
    seed: u64,
    what: &str,
) -> Result<(Section, Vec<f64>)> {
    let volume = TestVolume::paper();
    let grid = volume.grid.expect("the paper's volume is a grid");
    let n = volume.len();
    let sweep = AccuracySweep::new(layout, volume, noise, seed)?;
    let result = sweep.run()?;
    let s = result.summary;
    // The report's files are reproducible: the same inputs give the same bytes, so the summary
    // leaves out `elapsed_s` (the wall time, which `emtsim accuracy --json` reports).
    let mut json =
        crate::cli::common::with_model(summary_json(&layout.name, n, noise, seed, &s, 0.0), layout);
    // With a chain: its level and `electronics`, as `emtsim accuracy --json` gives them.
    crate::cli::experiment_protocol::add_chain_json(&mut json, sweep.simulator());
    if let Some(o) = json.as_object_mut() {
        o.remove("elapsed_s");
    }
    let poses = result.poses.clone();
    let [by_pos, by_axis] = acc::errors_by_pose(&result.poses, Some(&grid));
    let files = vec![
        ReportFile::writer(
            "accuracy.csv",
            "per pose: true pose, estimate, position error (mm), |Δφ|+|Δθ| and axis-angle error (°), converged",
            move |p| write_accuracy(p, &poses),
        ),
        ReportFile::text(
            "accuracy_summary.csv",
            "mean, RMS, max, 95th percentile and median of the three error measures",
            summary_csv(&s),
        ),
        ReportFile::text(
            "accuracy_summary.json",
            "the same summary as `emtsim accuracy --json`, without the wall time `elapsed_s`",
            format!(
                "{}\n",
                serde_json::to_string_pretty(&crate::cli::provenance::stamp(&json))?
            ),
        ),
        ReportFile::png(
            "accuracy_position_map.png",
            "position error at the 121 positions of each of the 6 layers (log colour scale, mm)",
            Figure::Maps(acc::position_error_maps(&result.poses, &grid, what)),
        ),
        ReportFile::png(
            "accuracy_axis_map.png",
            "axis-angle error per layer (log colour scale, degrees)",
            Figure::Maps(acc::axis_error_maps(&result.poses, &grid, what)),
        ),
        ReportFile::png(
            "accuracy_position_hist.png",
            "histogram of the position errors with mean, RMS and 95th percentile",
            Figure::Histogram(acc::position_error_histogram(&result.poses, what)),
        ),
        ReportFile::png(
            "accuracy_orientation_hist.png",
            "histogram of the axis-angle errors and of the paper's |Δφ|+|Δθ|",
            Figure::Histogram(acc::orientation_error_histogram(&result.poses, what)),
        ),
        ReportFile::png(
            "accuracy_by_pose.png",
            "position and axis-angle errors along the pose index (z rises layer by layer), as in Figs. 5–6",
            Figure::Panels {
                title: format!("Errors along the 726 test poses — {what}"),
                charts: vec![by_pos, by_axis],
                cols: 1,
                size: (1400, 1000),
            },
        ),
    ];
    let f = f3;
    let errors_mm = result
        .poses
        .iter()
        .map(|p| p.errors.position_m * 1e3)
        .collect();
    Ok((
        Section {
            title: "Accuracy over the 726 test poses".into(),
            note: format!(
                "Each of the paper's 726 poses (x, y −250…250 mm step 50, z 50…550 mm step 100, \
             φ = θ sweeping −180°…180°) is simulated with noise and solved from the true pose \
             (docs/MODEL.md \"Pose solving\"). {} poses, {} failed solves.",
                n, s.failed
            ),
            numbers: vec![
                (
                    "position error mean / RMS / max / p95 (mm)".into(),
                    format!(
                        "{} / {} / {} / {}",
                        f(s.position_mm.mean),
                        f(s.position_mm.rms),
                        f(s.position_mm.max),
                        f(s.position_mm.p95)
                    ),
                ),
                (
                    "axis-angle error mean / RMS / max / p95 (°)".into(),
                    format!(
                        "{} / {} / {} / {}",
                        f(s.axis_deg.mean),
                        f(s.axis_deg.rms),
                        f(s.axis_deg.max),
                        f(s.axis_deg.p95)
                    ),
                ),
                (
                    "|Δφ|+|Δθ| mean / RMS / max / p95 (°)".into(),
                    format!(
                        "{} / {} / {} / {}",
                        f(s.orientation_deg.mean),
                        f(s.orientation_deg.rms),
                        f(s.orientation_deg.max),
                        f(s.orientation_deg.p95)
                    ),
                ),
                ("failed solves".into(), s.failed.to_string()),
            ],
            files,
        },
        errors_mm,
    ))
}
