//! The 6-DOF section of the report, for a layout with `[[sensor.coil]]` tables: the 6-DOF sensor's
//! accuracy over the paper's 726 test poses (each with the roll equal to its yaw, as
//! `emtsim accuracy`) and its Cramér–Rao bounds (as `emtsim crlb`). The other sections model
//! the sensor as one coil of the layout's `[sensor]` parameters.

use super::{ReportFile, SUMMARY_HEADER, Section, csv_text, f3, stats_row};
use crate::cli::crlb::CRLB6_HEADER;
use crate::experiments::crlb::crlb6_map;
use crate::experiments::sixdof_accuracy::{
    Accuracy6Summary, Pose6Result, accuracy6, poses6_of, write_accuracy6,
};
use crate::figures::accuracy_figures::{errors_histogram, layer_grids, mean_caption};
use crate::figures::histogram::HistogramSeries;
use crate::figures::{Figure, LayerMaps};
use crate::sim::csv_io::write_rows;
use crate::sim::{Layout, NoiseModel, Stats, TestVolume};
use anyhow::Result;

/// The section, or `None` when the layout's sensor is one coil.
/// `noise` measures (with a chain: the chain's), `bound_noise` is the white noise of the bounds
/// (the chain's white-noise amplitude σ, or `noise` itself without a chain).
pub fn section(
    layout: &Layout,
    noise: NoiseModel,
    bound_noise: NoiseModel,
    seed: u64,
    what: &str,
) -> Result<Option<Section>> {
    if layout.sensor_coils.is_empty() {
        return Ok(None);
    }
    let volume = TestVolume::paper();
    let grid = volume.grid.expect("the paper's volume is a grid");
    let poses = poses6_of(&volume);
    let results = accuracy6(layout, &poses, noise, seed)?;
    let s = Accuracy6Summary::of(&results);
    let bounds = crlb6_map(layout, &poses, bound_noise)?;
    let crlb_rows: Vec<Vec<String>> = poses
        .iter()
        .zip(&bounds)
        .map(|(p, b)| {
            let mut r: Vec<String> = p.to_mm_quat().map(|v| v.to_string()).to_vec();
            match b {
                Some(b) => r.extend([
                    (b.position_std_m * 1e3).to_string(),
                    b.rotation_std_rad.to_degrees().to_string(),
                    b.roll_std_rad.to_degrees().to_string(),
                ]),
                None => r.extend([String::new(), String::new(), String::new()]),
            }
            r
        })
        .collect();
    let bound_stats = |f: fn(&crate::experiments::Crlb6Std) -> f64| {
        Stats::of(&bounds.iter().flatten().map(f).collect::<Vec<_>>())
    };
    let (bp, br, bl) = (
        bound_stats(|b| b.position_std_m * 1e3),
        bound_stats(|b| b.rotation_std_rad.to_degrees()),
        bound_stats(|b| b.roll_std_rad.to_degrees()),
    );
    let column = |f: fn(&Pose6Result) -> f64| results.iter().map(f).collect::<Vec<f64>>();
    let position = column(|r| r.errors.position_m * 1e3);
    let rotation = column(|r| r.errors.rotation_rad.to_degrees());
    let roll = column(|r| r.errors.roll_rad.abs().to_degrees());
    let coils = layout.sensor_coils.len();
    let header: Vec<String> = CRLB6_HEADER.map(String::from).to_vec();
    let files = vec![
        ReportFile::writer(
            "sixdof_accuracy.csv",
            "per pose: true 6-DOF pose, estimate, position error (mm), rotation-angle and roll errors (°), converged",
            move |p| write_accuracy6(p, &results),
        ),
        ReportFile::text(
            "sixdof_summary.csv",
            "mean, RMS, max, 95th percentile and median of the 6-DOF errors and of their bounds",
            csv_text(
                &SUMMARY_HEADER,
                [
                    stats_row("position", "mm", &s.position_mm),
                    stats_row("rotation_angle", "deg", &s.rotation_deg),
                    stats_row("abs_roll", "deg", &s.roll_deg),
                    stats_row("crlb_position_std", "mm", &bp),
                    stats_row("crlb_rotation_std", "deg", &br),
                    stats_row("crlb_roll_std", "deg", &bl),
                ],
            ),
        ),
        ReportFile::writer(
            "sixdof_crlb.csv",
            "per test pose: the lower bounds of the RMS position (mm), rotation-angle and roll (°) errors; empty where singular",
            move |p| write_rows(p, &header, crlb_rows.clone()),
        ),
        ReportFile::png(
            "sixdof_position_map.png",
            "the 6-DOF sensor's position error at the 121 positions of each of the 6 layers (mm)",
            Figure::Maps(LayerMaps::new(
                format!("6-DOF sensor ({coils} coils): position error per layer — {what}"),
                "position error (mm)",
                layer_grids(&grid, &position, mean_caption("mm")),
            )),
        ),
        ReportFile::png(
            "sixdof_position_hist.png",
            "histogram of the 6-DOF sensor's position errors with mean, RMS and 95th percentile",
            Figure::Histogram(errors_histogram(
                format!(
                    "6-DOF sensor: position error over {} poses — {what}",
                    poses.len()
                ),
                "position error (mm, log scale)",
                vec![HistogramSeries {
                    name: "position error".into(),
                    values: position,
                }],
                "mm",
            )),
        ),
        ReportFile::png(
            "sixdof_orientation_hist.png",
            "histogram of the rotation-angle and |roll| errors, the rotation's mean, RMS and 95th percentile marked",
            Figure::Histogram(errors_histogram(
                format!(
                    "6-DOF sensor: orientation error over {} poses — {what}",
                    poses.len()
                ),
                "orientation error (°, log scale)",
                vec![
                    HistogramSeries {
                        name: "rotation angle".into(),
                        values: rotation,
                    },
                    HistogramSeries {
                        name: "|roll|".into(),
                        values: roll,
                    },
                ],
                "° (rotation)",
            )),
        ),
    ];
    let f = |st: &Stats| {
        format!(
            "{} / {} / {} / {}",
            f3(st.mean),
            f3(st.rms),
            f3(st.max),
            f3(st.p95)
        )
    };
    Ok(Some(Section {
        title: format!("The 6-DOF sensor ({coils} coils)"),
        note: format!(
            "The layout's [[sensor.coil]] tables: each of the 726 test poses with the roll equal \
             to its yaw (R = Rz(φ) Ry(θ) Rz(φ)), simulated with noise and solved from the true pose \
             by the 6-DOF solver over all {} channels; rotation error: the angle of R_est R_trueᵀ; \
             roll: its component about the sensor's mean coil axis. The bounds are the 6-DOF \
             Cramér–Rao bounds (`emtsim crlb`). The calibration section calibrates from this \
             sensor's coils; the other sections model the sensor as one coil of the [sensor] \
             parameters. {} failed solves (in the statistics).",
            coils * layout.coils.len(),
            s.failed
        ),
        numbers: vec![
            (
                "position error mean / RMS / max / p95 (mm)".into(),
                f(&s.position_mm),
            ),
            (
                "rotation-angle error mean / RMS / max / p95 (°)".into(),
                f(&s.rotation_deg),
            ),
            (
                "|roll| error mean / RMS / max / p95 (°)".into(),
                f(&s.roll_deg),
            ),
            (
                "bound RMS: position (mm) / rotation (°) / roll (°)".into(),
                format!("{} / {} / {}", f3(bp.rms), f3(br.rms), f3(bl.rms)),
            ),
            ("failed solves".into(), s.failed.to_string()),
        ],
        files,
    }))
}
