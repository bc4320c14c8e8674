//! The workbench application: owns the document, the worker and the widget state, draws the
//! panels each frame and applies the commands they emit.
//!
//! [`WorkbenchApp::new`] needs no eframe `CreationContext`, so tests build it directly and drive
//! [`WorkbenchApp::workbench_ui`] through egui_kittest; `eframe::App::ui` calls the same function.

use super::accuracy_view::AccuracyState;
use super::commands::{AppCommand, free_spot};
use super::document::{Document, LayoutOrigin, PersistedDocument};
use super::export::{ExportKind, Screenshots};
use super::file_dialog::{FileDialogs, FilePurpose};
use super::history::History;
use super::panel_context::PanelContext;
use super::run_events::ExperimentKind;
use super::run_options::RunOptions;
use super::run_state::Runs;
use super::scene::{PointCache, scene_with};
pub use super::state::{Message, SavedState, UiPrefs, UiState};
use super::view3d::{Scene, View3d};
use super::worker::{Response, Worker};
use crate::sim::layout_file::{load_layout, save_layout};
use crate::sim::presets::preset;
use crate::sim::{Layout, TransmitterCoil};
use std::path::Path;
use std::time::Instant;

/// The eframe storage key of the saved state.
pub const STORAGE_KEY: &str = "emtsim-workbench-v1";

/// The workbench.
pub struct WorkbenchApp {
    /// The layout and settings.
    pub doc: Document,
    /// Undo / redo.
    pub history: History,
    /// The live accuracy.
    pub accuracy: AccuracyState,
    /// Widget state.
    pub ui_state: UiState,
    /// Long runs.
    pub runs: Runs,
    /// Options of the long runs.
    pub run_options: RunOptions,
    /// File choosing.
    pub dialogs: FileDialogs,
    /// PNG exports in flight.
    pub screenshots: Screenshots,
    /// The 3D view.
    pub view: View3d,
    /// Whether a wgpu render state was given (else the 3D view says it cannot draw).
    pub gpu_available: bool,
    /// The virtual tracker of Run ▸ Stream (stopped when the app is dropped).
    pub stream: super::stream_control::StreamControl,
    /// The accuracy of the optimisation's candidate, for the map ([`super::candidate_map`]).
    pub candidate: super::candidate_map::CandidateMap,
    worker: Worker,
    commands: Vec<AppCommand>,
    doc_changed: bool,
    scene: Scene,
    point_cache: PointCache,
}

impl WorkbenchApp {
    /// The app, restored from `storage` when it holds a saved state (else preset b), with the 3D
    /// view on `render_state` when there is one. Starts the first accuracy computation at once.
    pub fn new(
        storage: Option<&dyn eframe::Storage>,
        render_state: Option<&egui_wgpu::RenderState>,
    ) -> Self {
        let saved: Option<SavedState> = storage.and_then(|s| eframe::get_value(s, STORAGE_KEY));
        let (doc, prefs, restore_error) = match saved {
            Some(s) => match s.document.to_document() {
                Ok(doc) => (doc, s.prefs, None),
                Err(e) => (Document::default(), s.prefs, Some(e)),
            },
            None => (Document::default(), UiPrefs::default(), None),
        };
        let mut app = Self::with_document(doc, render_state);
        app.ui_state.plots.tab = prefs.tab;
        app.ui_state.plots.slice_layer = prefs.slice_layer;
        app.dialogs.mode = prefs.dialog_mode;
        app.ui_state.display = prefs.display;
        if let Some(e) = restore_error {
            app.post_error(format!(
                "the saved layout could not be restored ({e}); preset b loaded"
            ));
        }
        app
    }

    /// The app on `doc`, without saved state.
    pub fn with_document(doc: Document, render_state: Option<&egui_wgpu::RenderState>) -> Self {
        let mut app = Self {
            doc,
            history: History::default(),
            accuracy: AccuracyState::default(),
            ui_state: UiState::default(),
            runs: Runs::default(),
            run_options: RunOptions::default(),
            dialogs: FileDialogs::default(),
            screenshots: Screenshots::default(),
            view: {
                let mut view = View3d::new(render_state);
                // The window is cleared to the view's colour (see `theme`).
                view.options.background = None;
                view
            },
            gpu_available: render_state.is_some(),
            stream: Default::default(),
            candidate: Default::default(),
            worker: Worker::new(),
            commands: Vec::new(),
            doc_changed: true,
            scene: Scene::default(),
            point_cache: PointCache::default(),
        };
        app.submit_if_changed();
        app
    }

    /// The saved form of the state.
    pub fn saved_state(&self) -> SavedState {
        SavedState {
            document: PersistedDocument::from_document(&self.doc),
            prefs: UiPrefs {
                tab: self.ui_state.plots.tab,
                slice_layer: self.ui_state.plots.slice_layer,
                dialog_mode: self.dialogs.mode,
                display: self.ui_state.display,
            },
        }
    }

    /// Queues a command (applied at the end of the frame, or by [`Self::apply_pending`]).
    pub fn push(&mut self, cmd: AppCommand) {
        self.commands.push(cmd);
    }

    /// Posts a status-bar message.
    pub fn post(&mut self, text: impl Into<String>) {
        self.ui_state.message = Some(Message {
            text: text.into(),
            error: false,
            at: Instant::now(),
        });
    }

    /// Posts an error to the status bar.
    pub fn post_error(&mut self, text: impl Into<String>) {
        self.ui_state.message = Some(Message {
            text: text.into(),
            error: true,
            at: Instant::now(),
        });
    }

    /// The message to show now, if it is recent.
    pub fn current_message(&self) -> Option<&Message> {
        self.ui_state.current_message()
    }

    /// One frame of the workbench inside `ui` (the whole window).
    pub fn workbench_ui(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.worker.set_context(&ctx);
        if self.ui_state.frames == 0 {
            // Ask for the keyboard focus: without a window manager (e.g. under Xvfb) a new
            // window does not get it, and the shortcuts would not reach it.
            ctx.send_viewport_cmd(egui::ViewportCommand::Focus);
            super::theme::apply(&ctx);
        }
        self.ui_state.frames += 1;
        self.receive_responses();
        self.update_candidate(Some(&ctx));
        self.receive_files();
        self.shortcuts(&ctx);
        // Commands from the shortcuts and the dialogs, then the scene of what is now the state.
        self.apply_pending();
        self.refresh_scene();

        let mut cmds = std::mem::take(&mut self.commands);
        // The panels draw from a read-only context and their own widget state (the plots' and
        // the runs' options, the 3D view), and push commands; nothing here changes the state.
        let mut plots = std::mem::take(&mut self.ui_state.plots);
        let mut options = std::mem::take(&mut self.run_options);
        {
            let cx = PanelContext {
                doc: &self.doc,
                history: &self.history,
                accuracy: &self.accuracy,
                map_accuracy: super::candidate_map::map_accuracy(
                    &self.accuracy,
                    &self.candidate,
                    &self.runs,
                    &self.ui_state,
                ),
                runs: &self.runs,
                ui_state: &self.ui_state,
                gpu_available: self.gpu_available,
                stream: &self.stream,
            };
            super::menu_bar::menu_bar_ui(&cx, &plots, ui, &mut cmds);
            super::status_bar::status_bar_ui(&cx, ui, &mut cmds);
            egui::Panel::left("layout-panel")
                .frame(super::theme::panel_frame(ui.style()))
                .resizable(true)
                .default_size(520.0)
                .min_size(380.0)
                .show(ui, |ui| {
                    super::layout_panel::layout_panel_ui(&cx, ui, &mut cmds)
                });
            egui::Panel::right("plots-panel")
                .frame(super::theme::panel_frame(ui.style()))
                .resizable(true)
                .default_size(500.0)
                .min_size(340.0)
                .show(ui, |ui| {
                    super::plots::plots_panel_ui(&cx, &mut plots, &mut options, ui, &mut cmds)
                });
            let (view, scene) = (&mut self.view, &self.scene);
            egui::CentralPanel::default()
                .frame(super::theme::central_frame(ui.style()))
                .show(ui, |ui| {
                    super::view_panel::view_panel_ui(&cx, view, scene, ui, &mut cmds)
                });
            super::help::help_window_ui(&cx, &ctx, &mut cmds);
        }
        self.ui_state.plots = plots;
        self.run_options = options;
        // The section was drawn open this frame; from now on the user opens and closes it.
        self.ui_state.open_transmitter_section = false;
        if let Some((purpose, path)) = self.dialogs.typed_ui(&ctx) {
            cmds.push(AppCommand::FileChosen(purpose, path));
        }
        self.commands.extend(cmds);
        // One place applies the frame's commands; the scene follows at once, so that what is
        // read after the frame (the next frame's view, tests, exports) is never one frame behind.
        self.apply_pending();
        self.refresh_scene();
        self.close_finished_edits(&ctx);
        for done in self.screenshots.frame(&ctx) {
            match done.result {
                Ok(()) => self.post(format!(
                    "wrote {} to {}",
                    done.job.kind.label(),
                    done.job.path.display()
                )),
                Err(e) => {
                    self.post_error(format!("could not write {}: {e}", done.job.path.display()))
                }
            }
        }
        if let Some(e) = self.stream.take_failure() {
            self.post_error(format!("the stream stopped: {e}"));
        }
        if self.stream.is_running() {
            // The status bar's client count and messages.
            ctx.request_repaint_after(std::time::Duration::from_millis(250));
        }
        if self.accuracy.is_running()
            || self.runs_running()
            || self.candidate.is_running()
            || self.dialogs.native_open()
        {
            // Keep polling the worker and the dialog thread even without input.
            ctx.request_repaint_after(std::time::Duration::from_millis(50));
        }
    }

    /// Rebuilds the scene of the 3D view (the grid points only when their inputs changed).
    fn refresh_scene(&mut self) {
        let mut cache = std::mem::take(&mut self.point_cache);
        cache.refresh(&self.panel_context());
        self.scene = scene_with(&self.panel_context(), &cache);
        self.point_cache = cache;
        if !std::ptr::eq(self.panel_context().map_accuracy, &self.accuracy)
            && let Some(legend) = &mut self.scene.legend
        {
            legend.title = super::candidate_map::candidate_legend_title(&legend.title);
        }
    }

    /// Takes the candidate map's results and asks for the candidate's accuracy when the best
    /// layout changed ([`super::candidate_map`]).
    pub fn update_candidate(&mut self, ctx: Option<&egui::Context>) {
        let candidate = super::candidate_map::candidate_layout(&self.runs, &self.ui_state);
        self.candidate.update(candidate, &self.doc.settings, ctx);
    }

    /// The read-only view of the state that panels and the scene are built from.
    pub fn panel_context(&self) -> PanelContext<'_> {
        PanelContext {
            doc: &self.doc,
            history: &self.history,
            accuracy: &self.accuracy,
            map_accuracy: super::candidate_map::map_accuracy(
                &self.accuracy,
                &self.candidate,
                &self.runs,
                &self.ui_state,
            ),
            runs: &self.runs,
            ui_state: &self.ui_state,
            gpu_available: self.gpu_available,
            stream: &self.stream,
        }
    }

    /// The scene last built.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    fn runs_running(&self) -> bool {
        ExperimentKind::ALL
            .iter()
            .any(|&k| self.runs.get(k).is_running())
    }

    /// Applies the queued commands, then sends an accuracy request when the document changed.
    pub fn apply_pending(&mut self) {
        for cmd in std::mem::take(&mut self.commands) {
            self.apply(cmd);
        }
        self.submit_if_changed();
    }

    /// Ends an undo step whose widget is no longer dragged or focused.
    fn close_finished_edits(&mut self, ctx: &egui::Context) {
        if let Some(key) = self.history.open_key() {
            let active = ctx.dragged_id() == Some(key)
                || ctx.memory(|m| m.has_focus(key))
                || ctx.is_being_dragged(key);
            if !active && self.ui_state.view_drag != Some(key) {
                self.history.close();
            }
        }
    }

    fn edit_document(
        &mut self,
        merge: Option<super::history::MergeKey>,
        edit: impl FnOnce(&mut Document),
    ) {
        let before = self.doc.clone();
        edit(&mut self.doc);
        if self.doc != before {
            self.history.record(&before, merge);
            self.doc_changed = true;
        }
    }

    /// Applies one command.
    pub fn apply(&mut self, cmd: AppCommand) {
        match cmd {
            AppCommand::EditCoil { index, coil, merge } => {
                if index < self.doc.layout.coils.len() {
                    self.edit_document(merge, |d| d.layout.coils[index] = coil);
                }
            }
            AppCommand::EditLayout { layout, merge } => {
                self.edit_document(merge, |d| d.layout = *layout)
            }
            AppCommand::AddCoil => {
                let (near, template) = match self.doc.layout.coils.last() {
                    Some(c) => (c.position, c.clone()),
                    None => (
                        glam::DVec3::ZERO,
                        TransmitterCoil::with_defaults(glam::DVec3::ZERO, 0.0, 0.0),
                    ),
                };
                let gap = 2.0 * template.min_spacing_m();
                let pos = free_spot(&self.doc.layout, near, gap);
                let coil = TransmitterCoil {
                    position: pos,
                    phi: 0.0,
                    theta: 0.0,
                    ..template
                };
                self.edit_document(None, |d| d.layout.coils.push(coil));
                self.ui_state.selected_coil = Some(self.doc.layout.coils.len() - 1);
            }
            AppCommand::DuplicateCoil(index) => {
                if let Some(c) = self.doc.layout.coils.get(index).cloned() {
                    let pos = free_spot(&self.doc.layout, c.position, 2.0 * c.min_spacing_m());
                    let coil = TransmitterCoil { position: pos, ..c };
                    self.edit_document(None, |d| d.layout.coils.insert(index + 1, coil));
                    self.ui_state.selected_coil = Some(index + 1);
                }
            }
            AppCommand::RemoveCoil(index) => {
                if index < self.doc.layout.coils.len() {
                    self.edit_document(None, |d| {
                        d.layout.coils.remove(index);
                    });
                    self.ui_state.selected_coil = match self.ui_state.selected_coil {
                        Some(s) if s == index => None,
                        Some(s) if s > index => Some(s - 1),
                        other => other,
                    };
                }
            }
            AppCommand::EditSettings { settings, merge } => {
                self.edit_document(merge, |d| d.settings = *settings)
            }
            AppCommand::LoadPreset(id) => match preset(&id) {
                Ok(layout) => {
                    self.edit_document(None, |d| {
                        d.layout = layout;
                        d.origin = LayoutOrigin::Preset(id.to_ascii_lowercase());
                    });
                    self.ui_state.selected_coil = None;
                    self.post(format!("loaded preset {id}"));
                }
                Err(e) => self.post_error(e.to_string()),
            },
            AppCommand::LoadLayout { layout, origin } => {
                self.edit_document(None, |d| {
                    d.layout = *layout;
                    d.origin = origin;
                });
                self.ui_state.selected_coil = None;
            }
            AppCommand::Undo => match self.history.undo(&self.doc) {
                Some(prev) => {
                    self.doc = prev;
                    self.doc_changed = true;
                    self.clamp_selection();
                    self.post("undone");
                }
                None => self.post("nothing to undo"),
            },
            AppCommand::Redo => match self.history.redo(&self.doc) {
                Some(next) => {
                    self.doc = next;
                    self.doc_changed = true;
                    self.clamp_selection();
                    self.post("redone");
                }
                None => self.post("nothing to redo"),
            },
            AppCommand::SelectCoil(sel) => {
                self.ui_state.selected_coil = sel.filter(|&i| i < self.doc.layout.coils.len());
            }
            AppCommand::ShowTab(tab) => self.ui_state.plots.tab = tab,
            AppCommand::SetDisplay(display) => self.ui_state.display = display,
            AppCommand::ChooseFile(purpose) => self.dialogs.request(purpose),
            AppCommand::ChooseFileTyped(purpose) => self.dialogs.open_typed(purpose, None),
            AppCommand::FileChosen(purpose, path) => self.file_chosen(purpose, &path),
            AppCommand::ExportTo(kind, path) => self.export_to(kind, &path),
            AppCommand::StartRun(kind) => self.start_run(kind),
            AppCommand::CancelRun(kind) => {
                if let Some(h) = &self.runs.get(kind).handle {
                    h.cancel();
                    self.post(format!("cancelling the {} run…", kind.label()));
                }
            }
            AppCommand::CancelAccuracy => {
                if let Some(job) = self.accuracy.requested {
                    self.worker.cancel_accuracy(job);
                    self.accuracy.progress = None;
                    self.accuracy.shown_job = self.accuracy.shown_job.max(job);
                    self.accuracy.failure = Some("cancelled".into());
                }
            }
            AppCommand::LoadRunLayout(kind) => {
                if let Some(layout) = self
                    .runs
                    .get(kind)
                    .outcome
                    .as_ref()
                    .and_then(|o| o.layout.clone())
                {
                    let origin = LayoutOrigin::Experiment(format!("{} result", kind.label()));
                    self.apply(AppCommand::LoadLayout {
                        layout: Box::new(layout),
                        origin,
                    });
                    self.post(format!("loaded the {} result as the layout", kind.label()));
                }
            }
            AppCommand::BeginViewDrag(key) => self.ui_state.view_drag = Some(key),
            AppCommand::EndEdit => {
                self.ui_state.view_drag = None;
                self.history.close();
            }
            AppCommand::ShowCandidateMap(on) => self.ui_state.candidate_map = on,
            AppCommand::ShowHelp(show) => self.ui_state.show_help = show,
            AppCommand::SetView(v) => self.view.set_view(v),
            AppCommand::ResetView => {
                let scene = super::scene::build_scene(&self.panel_context());
                self.view.reset_view(&scene);
            }
            AppCommand::StartStream => match self.stream.start(&self.doc) {
                Ok(addr) => self.post(format!("streaming OpenIGTLink on {addr}")),
                Err(e) => self.post_error(format!("stream: {e}")),
            },
            AppCommand::StopStream => match self.stream.stop() {
                Some(Ok(s)) => self.post(format!(
                    "stream stopped: {} messages to {} clients",
                    s.messages, s.stats.accepted
                )),
                Some(Err(e)) => self.post_error(format!("the stream stopped: {e}")),
                None => {}
            },
            AppCommand::SetStreamSettings(s) => self.stream.settings = s,
            AppCommand::OpenTransmitterSection => self.ui_state.open_transmitter_section = true,
        }
    }

    fn clamp_selection(&mut self) {
        if self
            .ui_state
            .selected_coil
            .is_some_and(|s| s >= self.doc.layout.coils.len())
        {
            self.ui_state.selected_coil = None;
        }
    }

    /// The reason the current layout cannot run, if any.
    pub fn layout_problem(&self) -> Option<String> {
        self.doc.layout.validate().err().map(|e| e.to_string())
    }

    /// Sends the document to the worker when it changed and is valid.
    fn submit_if_changed(&mut self) {
        if !self.doc_changed {
            return;
        }
        self.doc_changed = false;
        let blocked = self
            .doc
            .layout
            .validate()
            .map_err(|e| e.to_string())
            .and_then(|_| self.doc.settings.validate())
            .and_then(|_| self.doc.settings.test_volume());
        match blocked {
            Ok(volume) => {
                let s = &self.doc.settings;
                let job = self.worker.request_accuracy(
                    self.doc.layout.clone(),
                    volume,
                    s.noise(),
                    s.seed,
                );
                self.accuracy.requested(job);
            }
            Err(e) => self.accuracy.blocked = Some(e),
        }
    }

    fn receive_responses(&mut self) {
        for r in self.worker.poll() {
            match r {
                Response::AccuracyProgress { job, done, total } => {
                    if Some(job) == self.accuracy.requested {
                        self.accuracy.progress = Some((done, total));
                    }
                }
                Response::Accuracy { job, outcome } => {
                    self.accuracy.receive(job, outcome);
                }
                Response::Experiment { job, kind, event } => {
                    use super::run_events::ExperimentEvent as E;
                    let ended = match &event {
                        E::Progress(_) => None,
                        E::Finished(_) => Some(Ok(format!("the {} run finished", kind.label()))),
                        E::Cancelled(_) => {
                            Some(Ok(format!("the {} run was cancelled", kind.label())))
                        }
                        E::Failed(e) => Some(Err(format!("the {} run failed: {e}", kind.label()))),
                    };
                    if self.runs.get_mut(kind).receive(job, event) {
                        match ended {
                            Some(Ok(text)) => self.post(text),
                            Some(Err(text)) => self.post_error(text),
                            None => {}
                        }
                    }
                }
            }
        }
    }

    fn receive_files(&mut self) {
        if let Some((purpose, path)) = self.dialogs.poll_native() {
            self.push(AppCommand::FileChosen(purpose, path));
        }
    }

    fn shortcuts(&mut self, ctx: &egui::Context) {
        use egui::{Key, Modifiers};
        let typing = ctx.egui_wants_keyboard_input();
        let mut cmds = Vec::new();
        ctx.input_mut(|i| {
            if !typing {
                if i.consume_key(Modifiers::COMMAND | Modifiers::SHIFT, Key::Z)
                    || i.consume_key(Modifiers::COMMAND, Key::Y)
                {
                    cmds.push(AppCommand::Redo);
                }
                if i.consume_key(Modifiers::COMMAND, Key::Z) {
                    cmds.push(AppCommand::Undo);
                }
                if i.consume_key(Modifiers::NONE, Key::Delete)
                    && let Some(s) = self.ui_state.selected_coil
                {
                    cmds.push(AppCommand::RemoveCoil(s));
                }
                if i.consume_key(Modifiers::NONE, Key::F1) {
                    cmds.push(AppCommand::ShowHelp(!self.ui_state.show_help));
                }
            }
            if i.consume_key(Modifiers::COMMAND | Modifiers::SHIFT, Key::S) {
                cmds.push(AppCommand::ChooseFileTyped(FilePurpose::SaveLayout));
            }
            if i.consume_key(Modifiers::COMMAND, Key::S) {
                cmds.push(AppCommand::ChooseFile(FilePurpose::SaveLayout));
            }
            if i.consume_key(Modifiers::COMMAND, Key::O) {
                cmds.push(AppCommand::ChooseFile(FilePurpose::OpenLayout));
            }
            if i.consume_key(Modifiers::COMMAND, Key::E) {
                cmds.push(AppCommand::ChooseFile(FilePurpose::Export(
                    ExportKind::PosesCsv,
                )));
            }
        });
        self.commands.extend(cmds);
    }

    fn file_chosen(&mut self, purpose: FilePurpose, path: &Path) {
        match purpose {
            FilePurpose::OpenLayout => match load_layout(path) {
                Ok(layout) => {
                    self.apply(AppCommand::LoadLayout {
                        layout: Box::new(layout),
                        origin: LayoutOrigin::File(path.to_path_buf()),
                    });
                    self.post(format!("opened {}", path.display()));
                }
                Err(e) => self.post_error(e.to_string()),
            },
            FilePurpose::SaveLayout => match save_layout(&self.doc.layout, path) {
                Ok(()) => {
                    self.doc.origin = LayoutOrigin::File(path.to_path_buf());
                    self.post(format!("saved the layout to {}", path.display()));
                }
                Err(e) => self.post_error(e.to_string()),
            },
            FilePurpose::Export(kind) => self.export_to(kind, path),
        }
    }

    /// Writes an export to `path` (PNG exports are captured a few frames later).
    pub fn export_to(&mut self, kind: ExportKind, path: &Path) {
        use super::export::*;
        let result: Result<(), String> = match &kind {
            ExportKind::WindowPng | ExportKind::ViewPng | ExportKind::PlotPng(_) => {
                let rect = match &kind {
                    ExportKind::ViewPng => self.view.last_rect(),
                    ExportKind::PlotPng(id) => self.ui_state.plots.rects.get(id).copied(),
                    _ => None,
                };
                if !matches!(kind, ExportKind::WindowPng) && rect.is_none() {
                    Err("that part of the window is not on screen; show its tab first".into())
                } else {
                    self.screenshots.queue(
                        PngJob {
                            path: path.to_path_buf(),
                            rect,
                            kind: kind.clone(),
                        },
                        2,
                    );
                    return;
                }
            }
            ExportKind::PosesCsv | ExportKind::SummaryCsv => match &self.accuracy.shown {
                None => Err("no accuracy result yet".into()),
                Some(r) => {
                    if matches!(kind, ExportKind::PosesCsv) {
                        write_poses(path, r).map_err(|e| e.to_string())
                    } else if let Some(six) = &r.sixdof {
                        super::export::write_summary6(path, &six.summary).map_err(|e| e.to_string())
                    } else {
                        let paper = self
                            .doc
                            .paper_conditions()
                            .and_then(crate::sim::presets::paper_table3);
                        write_summary(path, &r.sweep.summary, paper).map_err(|e| e.to_string())
                    }
                }
            },
            ExportKind::CalibrationCsv => {
                // The core's format (the CLI's `calibrate --history`).
                crate::experiments::calibration::write_history_csv(
                    path,
                    &self.runs.calibration.calibration_records,
                )
                .map_err(|e| e.to_string())
            }
            ExportKind::KalmanCsv => {
                // The core's format (the CLI's `experiment kalman --csv`), smoothed track
                // included: written from the finished run.
                let outcome = self.runs.kalman.outcome.as_ref();
                match (
                    outcome.and_then(|o| o.kalman.as_deref()),
                    outcome.and_then(|o| o.kalman6.as_deref()),
                ) {
                    (_, Some(r)) => {
                        crate::experiments::kalman6_experiment::write_kalman6_csv(path, r)
                            .map_err(|e| e.to_string())
                    }
                    (Some(r), None) => {
                        crate::experiments::kalman_experiment::write_kalman_csv(path, r)
                            .map_err(|e| e.to_string())
                    }
                    (None, None) => Err(
                        "the Kalman run has not finished (the smoothed track is computed at \
                                 its end)"
                            .into(),
                    ),
                }
            }
            ExportKind::ProtocolCsv => {
                // The core's format, from the finished run.
                match self
                    .runs
                    .protocol
                    .outcome
                    .as_ref()
                    .and_then(|o| o.protocol.as_deref())
                {
                    Some(r) => crate::experiments::protocol_csv::write_protocol_csv(path, r)
                        .map_err(|e| e.to_string()),
                    None => Err("the protocol run has not finished".into()),
                }
            }
            ExportKind::OptimisationCsv => {
                write_optimisation(path, &self.runs.optimisation.optimisation_points)
                    .map_err(|e| e.to_string())
            }
        };
        match result {
            Ok(()) => self.post(format!("wrote {} to {}", kind.label(), path.display())),
            Err(e) => self.post_error(format!("export {}: {e}", kind.label())),
        }
    }

    fn start_run(&mut self, kind: ExperimentKind) {
        if self.runs.get(kind).is_running() {
            return;
        }
        let layout: Layout = self.doc.layout.clone();
        match super::run_options::build_run(kind, &self.run_options, &layout, &self.doc.settings) {
            Ok(run) => {
                let handle = self.worker.start(kind, run);
                self.runs.get_mut(kind).started(handle, layout);
                self.post(format!("started the {} run", kind.label()));
            }
            Err(e) => self.post_error(format!("{}: {e}", kind.label())),
        }
    }
}

impl eframe::App for WorkbenchApp {
    fn clear_color(&self, _visuals: &egui::Visuals) -> [f32; 4] {
        super::theme::clear_color()
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.workbench_ui(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, STORAGE_KEY, &self.saved_state());
    }
}
