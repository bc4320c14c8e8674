//! The summary table of the current layout, like the paper's Table 3, with the paper's figures
//! beside it when the layout is an unmodified preset under the paper's conditions.

use crate::gui::accuracy_view::{finite_stats, pose_values};
use crate::gui::document::{ErrorMeasure, MapMode};
use crate::gui::panel_context::PanelContext;
use crate::sim::Stats;
use crate::sim::presets::paper_table3;
use egui::RichText;

/// Formats a statistic for the table.
pub fn fmt_stat(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3}")
    } else {
        "—".into()
    }
}

/// Draws the summary.
pub fn summary_ui(cx: &PanelContext<'_>, ui: &mut egui::Ui) {
    let Some(result) = &cx.accuracy.shown else {
        return;
    };
    let req = &result.request;
    let sum = &result.sweep.summary;
    // A layout that still carries a preset's name but no longer equals it says so.
    let modified = crate::sim::presets::preset(&req.layout.name).is_ok_and(|p| p != req.layout);
    ui.heading(format!(
        "Accuracy of layout {}{}",
        req.layout.name,
        if modified { " (modified)" } else { "" }
    ));
    ui.label(
        RichText::new(format!(
            "{} poses ({}), {}, seed {}; computed in {:.0} ms",
            req.volume.len(),
            req.volume.name,
            match req.noise.dbw() {
                Some(db) => format!("noise {db} dBW (σ = {:.2} µV)", req.noise.sigma_v() * 1e6),
                None => "no noise".into(),
            },
            req.seed,
            result.elapsed_s * 1e3
        ))
        .weak(),
    );
    let stale = cx.accuracy.looks_stale_at(std::time::Instant::now());
    // An invalid layout or a failed computation has the panel's banner above (with its reason).
    if stale && cx.accuracy.blocked.is_none() && cx.accuracy.failure.is_none() {
        ui.colored_label(
            ui.visuals().warn_fg_color,
            "stale — these figures are not those of the layout as it is now",
        );
    }
    ui.add_space(6.0);
    if let Some(six) = &result.sixdof {
        summary6_ui(result, six, ui);
        return;
    }
    let paper = cx
        .doc
        .paper_conditions()
        .filter(|_| !stale)
        .and_then(|id| paper_table3(id).map(|p| (id, p)));
    egui::Grid::new("summary-table")
        .striped(true)
        .spacing([12.0, 4.0])
        .show(ui, |ui| {
            for h in ["", "mean", "RMS", "max", "p95", "median"] {
                ui.strong(h);
            }
            ui.end_row();
            let row = stats_row;
            row(ui, "position error (mm)", &sum.position_mm);
            if let Some((id, (pos, _))) = paper {
                paper_row(ui, &format!("  paper, Table 3 ({id})"), pos);
            }
            row(ui, "|Δφ|+|Δθ| (°)", &sum.orientation_deg);
            if let Some((id, (_, ori))) = paper {
                paper_row(ui, &format!("  paper, Table 3 ({id})"), ori);
            }
            row(ui, "axis angle error (°)", &sum.axis_deg);
            if result.crlb.is_some() {
                let pos = finite_stats(&pose_values(result, ErrorMeasure::Position, MapMode::Crlb));
                let axis =
                    finite_stats(&pose_values(result, ErrorMeasure::AxisAngle, MapMode::Crlb));
                row(ui, "CRLB position std (mm)", &pos);
                row(ui, "CRLB axis std (°)", &axis);
            }
        });
    ui.add_space(4.0);
    ui.label(format!(
        "failed solves: {} of {}",
        sum.failed,
        result.sweep.poses.len()
    ))
    .on_hover_text(super::FAILED_SOLVES_HELP);
    if cx.doc.unmodified_preset().is_some() && paper.is_none() && !stale {
        ui.label(RichText::new("The paper's figures are shown for the paper's conditions only: its grid and −100 dBW.").small().weak());
    }
    ui.add_space(8.0);
    ui.label(
        RichText::new(
            "Position error |x_est − x_true| (eq. 7); |Δφ|+|Δθ| after normalising both poses (eq. 8); \
             axis angle: the angle between the true and estimated sensor axes. Each solve starts at the \
             true pose (docs/MODEL.md, Pose solving), so these are the errors due to noise.",
        )
        .small()
        .weak(),
    );
}

/// A statistics row of the table.
fn stats_row(ui: &mut egui::Ui, name: &str, s: &Stats) {
    ui.label(name);
    for v in [s.mean, s.rms, s.max, s.p95, s.median] {
        ui.label(fmt_stat(v));
    }
    ui.end_row();
}

/// The summary of a 6-DOF sensor: its position, rotation-angle and roll errors and their bounds
/// (the core's 6-DOF sweep, [`crate::gui::sixdof_map`]).
fn summary6_ui(
    result: &crate::gui::worker::AccuracyResult,
    six: &crate::gui::sixdof_map::SixDofMap,
    ui: &mut egui::Ui,
) {
    let sum = &six.summary;
    egui::Grid::new("summary-table")
        .striped(true)
        .spacing([12.0, 4.0])
        .show(ui, |ui| {
            for h in ["", "mean", "RMS", "max", "p95", "median"] {
                ui.strong(h);
            }
            ui.end_row();
            stats_row(ui, "position error (mm)", &sum.position_mm);
            stats_row(ui, "rotation angle error (°)", &sum.rotation_deg);
            stats_row(ui, "|roll| error (°)", &sum.roll_deg);
            if six.crlb.is_some() {
                for m in ErrorMeasure::ALL_6DOF {
                    let s = finite_stats(&pose_values(result, m, MapMode::Crlb));
                    stats_row(
                        ui,
                        &crate::gui::accuracy_view::values_caption(result, m, MapMode::Crlb),
                        &s,
                    );
                }
            }
        });
    ui.add_space(4.0);
    ui.label(format!(
        "failed solves: {} of {} (included in the statistics)",
        sum.failed,
        six.poses.len()
    ))
    .on_hover_text(super::FAILED_SOLVES_HELP);
    ui.add_space(8.0);
    ui.label(
        RichText::new(
            "A 6-DOF sensor of the layout's [[sensor.coil]] tables, each grid point's orientation \
             Rz(φ) Ry(θ) Rz(φ) (the roll equal to the yaw). Position error |x_est − x_true|; \
             rotation angle of R_est R_true^T; roll: its component about the sensor's mean coil \
             axis. Each solve fits all coils' channels at once from the true pose (docs/MODEL.md), \
             so these are the errors due to noise.",
        )
        .small()
        .weak(),
    );
}

fn paper_row(ui: &mut egui::Ui, name: &str, v: [f64; 4]) {
    ui.label(RichText::new(name).italics().weak());
    for x in v {
        ui.label(RichText::new(format!("{x:.2}")).italics().weak());
    }
    ui.label("");
    ui.end_row();
}
