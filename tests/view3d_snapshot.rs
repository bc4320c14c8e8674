//! Rendering snapshot of the 3D view on a real wgpu device (lavapipe in `.ci/run`): preset (b)
//! with a demo error map, a selected coil and two paths, from the oblique preset view.
//! Needs the `snapshots` feature and a Vulkan driver:
//! `cargo test --features snapshots --test view3d_snapshot` (set `UPDATE_SNAPSHOTS=1` to
//! re-record `tests/snapshots/view3d_demo.png` after a deliberate change).

#![cfg(feature = "snapshots")]

use egui_kittest::{Harness, SnapshotOptions};
use emtsim::gui::view3d::snapshot_renderer::DepthMsaaRenderer;
use emtsim::gui::view3d::{PresetView, Scene, View3d, demo::demo_scene};
use emtsim::sim::{TestVolume, presets};

fn scene() -> Scene {
    let layout = presets::preset("b").unwrap();
    let volume = TestVolume::paper();
    // A smooth stand-in error map: grows with the distance from the field generator.
    let values: Vec<f64> = volume
        .poses
        .iter()
        .map(|p| (p.position.length() * 4.0).powi(2))
        .collect();
    demo_scene(&layout, &volume.poses, &values, "demo value (mm)", Some(2))
}

fn render(view: PresetView, name: &str) {
    let renderer = DepthMsaaRenderer::new(4);
    eprintln!("adapter: {}", renderer.adapter_summary());
    let mut view3d = View3d::new_with_target(Some(&renderer.render_state), renderer.target);
    assert!(view3d.has_gpu());
    let scene = scene();
    view3d.reset_view(&scene);
    view3d.set_view(view);
    let mut harness = Harness::builder()
        .with_size(egui::vec2(960.0, 640.0))
        .renderer(renderer)
        .build_ui_state(
            |ui, (v, s): &mut (View3d, Scene)| {
                let _ = v.ui(ui, s);
            },
            (view3d, scene),
        );
    harness.run();
    // Also keep a copy outside the snapshot directory for looking at.
    let image = harness.render().expect("render");
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}.png"));
    image.save(&out).expect("save");
    eprintln!("wrote {}", out.display());
    harness.snapshot_options(
        name,
        &SnapshotOptions::new().threshold(1.0).max_failed_pixels(200),
    );
}

#[test]
fn view3d_demo_iso() {
    render(PresetView::Iso, "view3d_demo_iso");
}

#[test]
fn view3d_demo_top() {
    render(PresetView::Top, "view3d_demo_top");
}
