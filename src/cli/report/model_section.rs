//! The field-model section of the report: what the dipole model costs for this layout, noise-free
//! (`emtsim experiment model-mismatch`): the coils' voltages from their exact windings (solenoid
//! for a dipole layout, else the layout's own model), solved with the dipole model from the true
//! pose, per z layer.

use super::{ReportFile, Section, f3};
use crate::experiments::model_mismatch::{ModelMismatch, errors_by_layer};
use crate::figures::Figure;
use crate::figures::model_figures::model_error_by_layer;
use crate::sim::csv_io::write_accuracy;
use crate::sim::field_model::FieldModel;
use crate::sim::{Layout, NoiseModel, TestVolume};
use anyhow::Result;

/// Runs the model-mismatch experiment and describes the section's files.
pub fn section(layout: &Layout) -> Result<Section> {
    let truth = match layout.coils.first().map(|c| c.model) {
        Some(FieldModel::Dipole) | None => FieldModel::Solenoid,
        Some(m) => m,
    };
    let exp = ModelMismatch::new(
        layout,
        truth,
        FieldModel::Dipole,
        TestVolume::paper(),
        NoiseModel::None,
        1,
    )?;
    let result = exp.run()?;
    let layers = errors_by_layer(&result.poses);
    let poses = result.poses.clone();
    let s = &result.summary.position_mm;
    let mut numbers = vec![
        (
            "dipole error mean / p95 / max (mm)".to_string(),
            format!("{} / {} / {}", f3(s.mean), f3(s.p95), f3(s.max)),
        ),
        (
            "failed solves".to_string(),
            result.summary.failed.to_string(),
        ),
    ];
    for l in &layers {
        numbers.push((
            format!("z = {:.0} mm: mean / p95 / max (mm)", l.z_mm),
            format!("{} / {} / {}", f3(l.mean_mm), f3(l.p95_mm), f3(l.max_mm)),
        ));
    }
    let what = format!(
        "layout {}, {truth} truth, dipole model, no noise",
        layout.name
    );
    Ok(Section {
        title: "Field model".into(),
        note: format!(
            "What the paper's dipole model costs: noise-free voltages of the coils as {truth} \
             windings, solved with the dipole model (same moments) from the true pose \
             (`emtsim experiment model-mismatch --truth {truth} --model dipole`)."
        ),
        numbers,
        files: vec![
            ReportFile::writer(
                "model_error.csv",
                format!(
                    "per pose: the dipole model's error against the {truth} truth (accuracy format)"
                ),
                move |p| write_accuracy(p, &poses),
            ),
            ReportFile::png(
                "model_error_by_layer.png",
                "the dipole model's position error by distance: mean and 95th percentile per z layer",
                Figure::Line(model_error_by_layer(&layers, &what)),
            ),
        ],
    })
}
