//! Rendering snapshots of the whole workbench on a real wgpu device (lavapipe in `.ci/run`):
//! preset (b) loaded at start, its accuracy computed on the worker and shown in the 3D view,
//! the plots and the status bar. Needs the `snapshots` feature and a Vulkan driver:
//! `cargo test --features snapshots --test app_snapshot` (set `UPDATE_SNAPSHOTS=1` to re-record
//! `tests/snapshots/app_start.png` and `app_slice.png` after a deliberate change).
//!
//! The sweep's wall time, which the app prints, is set to a fixed value before the image is
//! taken; the tolerance below (pixels that differ by more than the threshold) is for the
//! rasteriser's rounding, not for content.

#![cfg(feature = "snapshots")]

use egui_kittest::{Harness, SnapshotOptions};
use emtsim::gui::WorkbenchApp;
use emtsim::gui::document::Document;
use emtsim::gui::plots::PlotTab;
use emtsim::gui::view3d::snapshot_renderer::DepthMsaaRenderer;
use std::time::Duration;

/// The workbench with preset (b)'s accuracy shown and `tab` in the plots panel, rendered.
fn workbench_at(tab: PlotTab) -> Harness<'static, WorkbenchApp> {
    let mut renderer = DepthMsaaRenderer::new(emtsim::gui::view3d::MULTISAMPLING as u32);
    // As eframe does for the window (the panels do not fill themselves, see `gui::theme`).
    renderer.clear_color = emtsim::gui::theme::clear_color();
    eprintln!("adapter: {}", renderer.adapter_summary());
    let mut app = WorkbenchApp::with_document(Document::default(), Some(&renderer.render_state));
    app.ui_state.plots.tab = tab;
    let mut h = Harness::builder()
        .with_size([1560.0, 960.0])
        .with_max_steps(10_000)
        .renderer(renderer)
        .build_ui_state(|ui, app: &mut WorkbenchApp| app.workbench_ui(ui), app);
    let mut ready = false;
    for _ in 0..1500 {
        h.step();
        let acc = &h.state().accuracy;
        if acc.shown.is_some() && !acc.is_running() {
            ready = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(ready, "the accuracy did not arrive within 30 s");
    // The sweep's wall time is printed twice; fix it so the image does not depend on the machine.
    if let Some(shown) = h.state_mut().accuracy.shown.as_mut() {
        std::sync::Arc::make_mut(shown).elapsed_s = 0.005;
    }
    for _ in 0..5 {
        h.step();
    }
    assert!(h.state().gpu_available);
    h
}

/// Renders `h`, saves the image under the target's temporary folder and compares it with
/// `tests/snapshots/NAME.png`.
fn compare(mut h: Harness<'static, WorkbenchApp>, name: &str) {
    let image = h.render().expect("render");
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}.png"));
    image.save(&out).expect("save");
    eprintln!("wrote {}", out.display());
    h.snapshot_options(
        name,
        &SnapshotOptions::new().threshold(1.0).max_failed_pixels(400),
    );
}

#[test]
fn app_start() {
    compare(workbench_at(PlotTab::Summary), "app_start");
}

/// The slice tab: the map of one layer as one texture (a texel a grid point, the top row the
/// largest y), its value labels and colour bar.
#[test]
fn app_slice_tab() {
    compare(workbench_at(PlotTab::Slice), "app_slice");
}
