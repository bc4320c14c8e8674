//! The workbench (eframe + wgpu + egui_plot). Drives the core from a worker thread and never
//! computes physics itself.
//!
//! - [`app::WorkbenchApp`]: the application (document, worker, widgets); constructible without
//!   eframe for tests.
//! - [`document`]: what is saved (layout, settings); [`state`]: the widget state, preferences,
//!   messages and display settings below the app; [`commands`]: what the UI asks for;
//!   [`history`]: undo / redo; [`worker`]: the computing threads.
//! - Panels: [`layout_panel`], [`view_panel`] (around the 3D view), [`plots`], [`status_bar`],
//!   [`menu_bar`], [`help`].
//! - Long runs: [`run_events`] (what a run reports to the UI, and the worker's
//!   `ExperimentRun`), [`run_adapters`] (the core's experiments behind it), [`run_state`] (what
//!   the UI shows of each run), [`run_options`] (the options set in the tabs).
//! - [`export`]: PNG and CSV; [`file_dialog`]: native dialogs with a typed-path fallback.
//! - [`driver`]: scripted runs of the real window (`emtsim bench --gui`, `emtsim screenshot`).

pub mod accuracy_view;
pub mod app;
pub mod candidate_map;
pub mod commands;
pub mod distorter_panel;
pub mod distortion_map;
pub mod document;
pub mod driver;
pub mod electronics_panel;
pub mod export;
pub mod extra_presets;
pub mod file_dialog;
pub mod frame_budget;
pub mod held_out_live;
pub mod help;
pub mod history;
pub mod kalman6_run;
pub mod layout_panel;
pub mod menu_bar;
pub mod model_error;
pub mod model_error_ui;
pub mod model_picker;
pub mod panel_context;
pub mod plots;
pub mod protocol_run;
pub mod run_adapters;
pub mod run_events;
pub mod run_options;
pub mod run_state;
pub mod scene;
pub mod scene_models;
pub mod screenshot_models;
pub mod screenshot_tour;
pub mod sensor_panel;
pub mod sixdof_map;
pub mod state;
pub mod status_bar;
pub mod stream_control;
pub mod theme;
pub mod view3d;
pub mod view_panel;
pub mod worker;

pub use app::WorkbenchApp;

/// The application name (window title, and eframe's storage folder).
pub const APP_NAME: &str = "emtsim workbench";

/// The native options of every window the project opens. The 3D view builds its wgpu pipelines
/// for exactly these: the wgpu renderer, a 24-bit depth buffer, no multisampling
/// ([`view3d::configure_native_options`]).
pub fn native_options() -> eframe::NativeOptions {
    let mut options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title(APP_NAME)
            .with_inner_size([1560.0, 960.0])
            .with_min_inner_size([1000.0, 640.0])
            .with_app_id("emtsim"),
        renderer: eframe::Renderer::Wgpu,
        persist_window: true,
        // Dithering costs a few operations per pixel in egui's fragment shader, which matters
        // with software rendering (lavapipe) and is invisible on the workbench's flat colours.
        dithering: false,
        ..Default::default()
    };
    view3d::configure_native_options(&mut options);
    options
}

/// Opens the workbench window: preset b (or the layout saved last time), its accuracy started at
/// once on the worker.
pub fn run_app() -> anyhow::Result<()> {
    eframe::run_native(
        APP_NAME,
        native_options(),
        Box::new(|cc| {
            Ok(Box::new(WorkbenchApp::new(
                cc.storage,
                cc.wgpu_render_state.as_ref(),
            )))
        }),
    )
    .map_err(|e| anyhow::anyhow!("the workbench window could not open: {e}"))
}
