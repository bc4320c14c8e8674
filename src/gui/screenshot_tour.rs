//! `emtsim screenshot --out DIR`: walks the real window through the README's scenes (preset b,
//! each plot tab, a calibration, a Kalman run, an optimisation, the CRLB map, an invalid layout,
//! the help window) and saves a PNG of each through the app's own export.

use super::app::WorkbenchApp;
use super::commands::AppCommand;
use super::document::MapMode;
use super::driver::{Script, ScriptStep};
use super::export::ExportKind;
use super::plots::PlotTab;
use super::run_events::ExperimentKind;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// One step of the tour.
#[derive(Clone, Debug)]
pub enum TourStep {
    /// Apply a command.
    Do(AppCommand),
    /// Wait until the accuracy of the current document is shown (at most 30 s).
    WaitAccuracy,
    /// Wait until a run finished (at most the given seconds, then cancel it).
    WaitRun(ExperimentKind, f64),
    /// Draw this many frames.
    Frames(u32),
    /// Save a PNG of `kind` as `file` in the output folder.
    Shot(&'static str, ExportKind),
}

/// The README tour.
pub fn readme_tour() -> Vec<TourStep> {
    use TourStep::*;
    let tab = |t| Do(AppCommand::ShowTab(t));
    let crlb = super::state::DisplaySettings {
        map_mode: MapMode::Crlb,
        ..Default::default()
    };
    vec![
        WaitAccuracy,
        Frames(10),
        Shot("workbench.png", ExportKind::WindowPng),
        Shot("view3d.png", ExportKind::ViewPng),
        tab(PlotTab::Histograms),
        Frames(5),
        Shot("histograms.png", ExportKind::WindowPng),
        tab(PlotTab::Layers),
        Frames(5),
        Shot("layers.png", ExportKind::WindowPng),
        tab(PlotTab::Slice),
        Frames(5),
        Shot("slice.png", ExportKind::WindowPng),
        Shot("plot-slice.png", ExportKind::PlotPng("slice")),
        Do(AppCommand::SetDisplay(crlb)),
        Frames(5),
        Shot("crlb.png", ExportKind::WindowPng),
        Do(AppCommand::SetDisplay(Default::default())),
        tab(PlotTab::Calibration),
        Do(AppCommand::StartRun(ExperimentKind::Calibration)),
        WaitRun(ExperimentKind::Calibration, 120.0),
        Frames(5),
        Shot("calibration.png", ExportKind::WindowPng),
        tab(PlotTab::Kalman),
        Do(AppCommand::StartRun(ExperimentKind::Kalman)),
        WaitRun(ExperimentKind::Kalman, 60.0),
        Frames(5),
        Shot("kalman.png", ExportKind::WindowPng),
        tab(PlotTab::Optimisation),
        Do(AppCommand::StartRun(ExperimentKind::Optimisation)),
        WaitRun(ExperimentKind::Optimisation, 20.0),
        Frames(5),
        Shot("optimisation.png", ExportKind::WindowPng),
        tab(PlotTab::Summary),
        Do(AppCommand::LoadPreset("h".into())),
        WaitAccuracy,
        Frames(5),
        Shot("preset-h.png", ExportKind::WindowPng),
        Do(AppCommand::LoadPreset("b".into())),
        Do(AppCommand::RemoveCoil(7)),
        Do(AppCommand::RemoveCoil(6)),
        Do(AppCommand::RemoveCoil(5)),
        Do(AppCommand::RemoveCoil(4)),
        Frames(5),
        Shot("invalid-layout.png", ExportKind::WindowPng),
        Do(AppCommand::LoadPreset("b".into())),
        Do(AppCommand::ShowHelp(true)),
        Frames(5),
        Shot("help.png", ExportKind::WindowPng),
        Do(AppCommand::ShowHelp(false)),
        Do(AppCommand::LoadLayout {
            layout: Box::new(super::distorter_panel::demo_layout()),
            origin: super::document::LayoutOrigin::New,
        }),
        WaitAccuracy,
        Do(AppCommand::SetDisplay(super::state::DisplaySettings {
            map_mode: MapMode::Distortion,
            ..Default::default()
        })),
        Frames(5),
        Shot("distortion.png", ExportKind::WindowPng),
        tab(PlotTab::Protocol),
        Do(AppCommand::StartRun(ExperimentKind::Protocol)),
        WaitRun(ExperimentKind::Protocol, 120.0),
        Frames(5),
        Shot("protocol.png", ExportKind::WindowPng),
    ]
    .into_iter()
    .chain(super::screenshot_models::models_tour())
    .collect()
}

/// The tour as a [`Script`].
pub struct Tour {
    steps: Vec<TourStep>,
    at: usize,
    out: PathBuf,
    step_started: Instant,
    frames_left: u32,
    /// Files written.
    pub written: Vec<PathBuf>,
    /// Problems met (timeouts, failed writes).
    pub problems: Vec<String>,
}

impl Tour {
    /// The tour writing into `out`.
    pub fn new(steps: Vec<TourStep>, out: PathBuf) -> Self {
        Self {
            steps,
            at: 0,
            out,
            step_started: Instant::now(),
            frames_left: 0,
            written: Vec::new(),
            problems: Vec::new(),
        }
    }

    fn next(&mut self) {
        self.at += 1;
        self.step_started = Instant::now();
        self.frames_left = 0;
    }
}

impl Script for Tour {
    fn before_frame(&mut self, _app: &mut WorkbenchApp, _ctx: &egui::Context) {}

    fn after_frame(&mut self, app: &mut WorkbenchApp, _ctx: &egui::Context) -> ScriptStep {
        // Each frame advances through the steps that need no waiting, up to the first that does.
        for _ in 0..64 {
            let Some(step) = self.steps.get(self.at).cloned() else {
                return ScriptStep::Done;
            };
            let waited = self.step_started.elapsed();
            match step {
                TourStep::Do(cmd) => {
                    app.push(cmd);
                    app.apply_pending();
                    self.next();
                }
                TourStep::WaitAccuracy => {
                    if !app.accuracy.is_running() && app.accuracy.shown.is_some() {
                        self.next();
                    } else if waited > Duration::from_secs(30) {
                        self.problems
                            .push("the accuracy did not arrive within 30 s".into());
                        self.next();
                    } else {
                        return ScriptStep::Continue;
                    }
                }
                TourStep::WaitRun(kind, max_s) => {
                    let st = app.runs.get(kind);
                    if !st.is_running() {
                        self.next();
                    } else {
                        if waited.as_secs_f64() > max_s {
                            app.push(AppCommand::CancelRun(kind));
                        }
                        return ScriptStep::Continue;
                    }
                }
                TourStep::Frames(n) => {
                    if self.frames_left == 0 {
                        self.frames_left = n;
                    }
                    self.frames_left -= 1;
                    if self.frames_left == 0 {
                        self.next();
                    }
                    return ScriptStep::Continue;
                }
                TourStep::Shot(file, kind) => {
                    if self.frames_left == 0 {
                        let path = self.out.join(file);
                        app.push(AppCommand::ExportTo(kind, path.clone()));
                        app.apply_pending();
                        self.written.push(path);
                        self.frames_left = 1;
                        return ScriptStep::Continue;
                    }
                    if !app.screenshots.busy() {
                        if let Some(m) = app.current_message().filter(|m| m.error) {
                            self.problems.push(format!("{file}: {}", m.text));
                        }
                        // The tour's own "wrote … to DIR/…" would stand in the status bar of its
                        // next pictures; what a scene posts after this still shows.
                        app.ui_state.message = None;
                        self.next();
                    } else if waited > Duration::from_secs(10) {
                        self.problems
                            .push(format!("{file}: the screenshot did not arrive"));
                        self.next();
                    }
                    return ScriptStep::Continue;
                }
            }
        }
        ScriptStep::Continue
    }
}
