//! The accuracy-bounds section of the report: the Cramér–Rao lower bounds at the 726 test poses
//! (beyond the paper; `emtsim crlb`), as per-layer maps, and the measured errors of the accuracy
//! section against them.

use super::{ReportFile, Section, f3};
use crate::cli::crlb::CRLB_HEADER;
use crate::experiments::crlb::crlb_map;
use crate::figures::Figure;
use crate::figures::crlb_figures::{crlb_maps, error_against_bound};
use crate::sim::csv_io::write_rows;
use crate::sim::{Layout, NoiseModel, Stats, TestVolume};
use anyhow::Result;

/// Computes the bounds and describes the section's files. `errors_mm` are the accuracy section's
/// position errors at the same poses (for the comparison figure).
pub fn section(
    layout: &Layout,
    noise: NoiseModel,
    errors_mm: &[f64],
    what: &str,
) -> Result<Section> {
    let volume = TestVolume::paper();
    let grid = volume.grid.expect("the paper's volume is a grid");
    let bounds = crlb_map(layout, &volume.poses, noise)?;
    let mm_deg: Vec<Option<(f64, f64)>> = bounds
        .iter()
        .map(|b| b.map(|b| (b.position_std_m * 1e3, b.axis_std_rad.to_degrees())))
        .collect();
    let rows: Vec<Vec<String>> = volume
        .poses
        .iter()
        .zip(&mm_deg)
        .map(|(p, b)| {
            let mut r: Vec<String> = p.to_mm_deg().map(|v| v.to_string()).to_vec();
            match b {
                Some((pos, axis)) => r.extend([pos.to_string(), axis.to_string()]),
                None => r.extend([String::new(), String::new()]),
            }
            r
        })
        .collect();
    let header: Vec<String> = CRLB_HEADER.map(String::from).to_vec();
    let mut files = vec![ReportFile::writer(
        "crlb.csv",
        "per test pose: the lower bounds of the RMS position error (mm) and axis-angle error (°); empty where singular",
        move |p| write_rows(p, &header, rows.clone()),
    )];
    let pos: Vec<f64> = mm_deg.iter().flatten().map(|b| b.0).collect();
    let axis: Vec<f64> = mm_deg.iter().flatten().map(|b| b.1).collect();
    let singular = bounds.len() - pos.len();
    let (ps, axs) = (Stats::of(&pos), Stats::of(&axis));
    let mut numbers = vec![
        (
            "position std bound mean / median / max (mm)".into(),
            format!("{} / {} / {}", f3(ps.mean), f3(ps.median), f3(ps.max)),
        ),
        (
            "axis std bound mean / median / max (°)".into(),
            format!("{} / {} / {}", f3(axs.mean), f3(axs.median), f3(axs.max)),
        ),
        (
            "poses with a singular Fisher matrix".into(),
            singular.to_string(),
        ),
    ];
    let note = if noise.sigma_v() > 0.0 {
        let [pos_map, axis_map] = crlb_maps(&grid, &mm_deg, what);
        files.push(ReportFile::png(
            "crlb_position_map.png",
            "lower bound of the RMS position error per layer (log colour scale, mm)",
            Figure::Maps(pos_map),
        ));
        files.push(ReportFile::png(
            "crlb_axis_map.png",
            "lower bound of the RMS axis-angle error per layer (log colour scale, degrees)",
            Figure::Maps(axis_map),
        ));
        let bound_mm: Vec<Option<f64>> = mm_deg.iter().map(|b| b.map(|b| b.0)).collect();
        files.push(ReportFile::png(
            "crlb_error_vs_bound.png",
            "measured position error of each test pose against its bound (log–log)",
            Figure::Line(error_against_bound(errors_mm, &bound_mm, what)),
        ));
        // RMS error over RMS bound: 1 for an efficient estimator (one noise draw per pose).
        let paired: Vec<(f64, f64)> = errors_mm
            .iter()
            .zip(&bound_mm)
            .filter_map(|(&e, b)| b.map(|b| (e, b)))
            .collect();
        let rms = |v: &mut dyn Iterator<Item = f64>| {
            let v: Vec<f64> = v.collect();
            Stats::of(&v).rms
        };
        let ratio = rms(&mut paired.iter().map(|p| p.0)) / rms(&mut paired.iter().map(|p| p.1));
        numbers.push((
            "RMS measured position error / RMS bound (1 = efficient)".into(),
            f3(ratio),
        ));
        "The Cramér–Rao lower bound at each of the 726 test poses: Fisher information JᵀJ/σ² \
                from the Jacobian of the channel voltages; position std = √(trace of the position \
                block of its inverse) bounds the RMS 3-D position error, axis std the RMS axis-angle \
                error. The measured errors come from the accuracy section (one noise draw per pose)."
            .to_string()
    } else {
        "Noise-free: every bound is zero (the CSV lists them); no maps are drawn.".to_string()
    };
    Ok(Section {
        title: "Accuracy bounds (Cramér–Rao)".into(),
        note,
        numbers,
        files,
    })
}
