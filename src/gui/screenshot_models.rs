//! The scenes of the field models, the Anser preset, the 6-DOF sensor and the stream, appended to
//! the README tour of `emtsim screenshot` ([`super::screenshot_tour`]).

use super::commands::AppCommand;
use super::document::{MapMode, Settings};
use super::export::ExportKind;
use super::plots::PlotTab;
use super::screenshot_tour::TourStep;
use super::state::DisplaySettings;
use super::stream_control::StreamSettings;
use crate::sim::field_model::FieldModel;
use crate::sim::presets::preset;

/// Anser with its test grid and the model-error map; layout b as solenoids; b with a 6-DOF
/// sensor and its Kalman run; the stream running.
pub fn models_tour() -> Vec<TourStep> {
    use TourStep::*;
    let model_error = DisplaySettings {
        map_mode: MapMode::ModelError,
        ..Default::default()
    };
    let mut anser_grid = Settings::default();
    super::extra_presets::set_anser_grid(&mut anser_grid);
    let b = preset("b").expect("preset b exists");
    let mut b6 = b.clone();
    b6.sensor_coils = super::sensor_panel::default_six_dof_coils();
    let layout = |l: crate::sim::Layout| {
        Do(AppCommand::EditLayout {
            layout: Box::new(l),
            merge: None,
        })
    };
    vec![
        Do(AppCommand::ShowTab(PlotTab::Summary)),
        Do(AppCommand::LoadPreset("anser".into())),
        Do(AppCommand::EditSettings {
            settings: Box::new(anser_grid),
            merge: None,
        }),
        Do(AppCommand::SelectCoil(Some(1))),
        Do(AppCommand::OpenTransmitterSection),
        Do(AppCommand::SetDisplay(model_error)),
        Do(AppCommand::ResetView),
        WaitAccuracy,
        Frames(10),
        Shot("anser.png", ExportKind::WindowPng),
        Shot("anser-view3d.png", ExportKind::ViewPng),
        Do(AppCommand::LoadPreset("b".into())),
        Do(AppCommand::EditSettings {
            settings: Box::new(Settings::default()),
            merge: None,
        }),
        layout(b.with_model(FieldModel::Solenoid)),
        Do(AppCommand::OpenTransmitterSection),
        Do(AppCommand::ResetView),
        WaitAccuracy,
        Frames(10),
        Shot("model-error.png", ExportKind::WindowPng),
        Do(AppCommand::SetDisplay(DisplaySettings::default())),
        layout(b6),
        Do(AppCommand::ShowTab(PlotTab::Kalman)),
        Do(AppCommand::OpenTransmitterSection),
        WaitAccuracy,
        // The 6-DOF sensor's own Kalman run (the one before was of the one-coil layout).
        Do(AppCommand::StartRun(
            super::run_events::ExperimentKind::Kalman,
        )),
        WaitRun(super::run_events::ExperimentKind::Kalman, 60.0),
        Frames(10),
        Shot("sixdof.png", ExportKind::WindowPng),
        Do(AppCommand::SetStreamSettings(StreamSettings {
            port: 0,
            ..StreamSettings::default()
        })),
        Do(AppCommand::StartStream),
        Frames(10),
        Shot("stream.png", ExportKind::WindowPng),
        Do(AppCommand::StopStream),
    ]
}
