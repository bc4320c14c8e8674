//! The workbench's metal, electronics and protocol features driven through its widgets with
//! egui_kittest (no GPU: the 3D view's flat fallback): distorters in the layout panel and the 3D
//! view, the distortion map mode and its flags, the Electronics section, the Protocol tab. Each
//! result is checked against the core run directly. Waits on the worker are bounded loops.

#![cfg(feature = "gui")]

mod gui_common;
use gui_common::mouse_drag;

use egui::{Key, Modifiers};
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use emtsim::experiments::accuracy_protocol::{AccuracyProtocol, ProtocolConfig};
use emtsim::experiments::distortion_experiment::DistortionSetup;
use emtsim::gui::WorkbenchApp;
use emtsim::gui::commands::AppCommand;
use emtsim::gui::document::{Document, MapMode};
use emtsim::gui::state::DisplaySettings;
use emtsim::sim::distorter::{Distorter, PlaneDistorter, PlaneMaterial, SphereDistorter};
use emtsim::sim::measurement_chain::MeasurementChain;
use glam::DVec3;
use std::time::Duration;

fn harness(app: WorkbenchApp) -> Harness<'static, WorkbenchApp> {
    Harness::builder()
        .with_size([1560.0, 960.0])
        .with_max_steps(10_000)
        .build_ui_state(|ui, app: &mut WorkbenchApp| app.workbench_ui(ui), app)
}

/// Preset b on a small user grid (3 × 3 × 2 poses: quick in a debug build) with `distorters`.
fn small_doc(distorters: Vec<Distorter>) -> Document {
    let mut doc = Document::default();
    doc.settings.paper_grid = false;
    doc.settings.grid_min_mm = [-100.0, -100.0, 150.0];
    doc.settings.grid_max_mm = [100.0, 100.0, 250.0];
    doc.settings.grid_step_mm = [100.0, 100.0, 100.0];
    doc.layout.distorters = distorters;
    doc
}

fn sphere() -> Distorter {
    Distorter::Sphere(SphereDistorter {
        centre: DVec3::new(0.0, 0.2, 0.3),
        radius_m: 0.03,
        conductivity_s_per_m: 3.5e7,
        relative_permeability: 1.0,
    })
}

fn table() -> Distorter {
    Distorter::Plane(PlaneDistorter {
        point: DVec3::new(0.0, 0.0, -0.03),
        normal: DVec3::Z,
        material: PlaneMaterial::Conductor,
    })
}

/// Steps until the accuracy of the current document is shown (at most ~60 s).
fn wait_accuracy(h: &mut Harness<'static, WorkbenchApp>) {
    for _ in 0..3000 {
        h.step();
        let acc = &h.state().accuracy;
        if acc.shown.is_some() && !acc.is_running() {
            h.step();
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the accuracy did not arrive within 60 s");
}

fn settle(h: &mut Harness<'static, WorkbenchApp>) {
    for _ in 0..3 {
        h.step();
    }
}

/// Switches the map to the distortion mode and lets the scene follow.
fn show_distortion_map(h: &mut Harness<'static, WorkbenchApp>) {
    h.state_mut().push(AppCommand::SetDisplay(DisplaySettings {
        map_mode: MapMode::Distortion,
        ..Default::default()
    }));
    settle(h);
}

fn undo(h: &mut Harness<'static, WorkbenchApp>) {
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    settle(h);
}

#[test]
fn distorters_are_added_edited_and_removed_each_edit_one_undo_step() {
    let mut h = harness(WorkbenchApp::with_document(small_doc(Vec::new()), None));
    wait_accuracy(&mut h);
    h.get_by_label("+ Sphere").click();
    settle(&mut h);
    h.get_by_label("+ Plane").click();
    settle(&mut h);
    let l = &h.state().doc.layout;
    assert_eq!(l.distorters.len(), 2);
    assert!(matches!(l.distorters[0], Distorter::Sphere(_)));
    assert!(matches!(l.distorters[1], Distorter::Plane(_)));
    l.validate().unwrap();

    // Fields in user units: mm and S/m.
    h.get_by_label("distorter 1 radius (mm)")
        .set_value_accesskit(25.0);
    settle(&mut h);
    h.get_by_label("distorter 1 conductivity (S/m)")
        .set_value_accesskit(5.8e7);
    settle(&mut h);
    h.get_by_label("distorter 2 point z (mm)")
        .set_value_accesskit(-120.0);
    settle(&mut h);
    h.get_by_label("distorter 2 normal x")
        .set_value_accesskit(0.6);
    settle(&mut h);
    let l = h.state().doc.layout.clone();
    let Distorter::Sphere(s) = &l.distorters[0] else {
        panic!()
    };
    assert!((s.radius_m - 0.025).abs() < 1e-12);
    assert_eq!(s.conductivity_s_per_m, 5.8e7);
    let Distorter::Plane(p) = &l.distorters[1] else {
        panic!()
    };
    assert!((p.point.z + 0.120).abs() < 1e-12);
    // The typed component stays, the normal stays of unit length.
    assert!((p.normal.x - 0.6).abs() < 1e-12 && (p.normal.length() - 1.0).abs() < 1e-12);

    // An invalid value is marked by its distorter and field, and blocks the run.
    h.get_by_label("distorter 1 conductivity (S/m)")
        .set_value_accesskit(-5.0);
    settle(&mut h);
    h.get_by_label_contains("Error: distorter 1: conductivity_s_per_m:");
    assert!(h.state().accuracy.blocked.is_some());

    // Each edit is one undo step: back through the four edits.
    undo(&mut h);
    let l = &h.state().doc.layout;
    let Distorter::Sphere(s) = &l.distorters[0] else {
        panic!()
    };
    assert_eq!(s.conductivity_s_per_m, 5.8e7);
    for _ in 0..4 {
        undo(&mut h);
    }
    let l = &h.state().doc.layout;
    let Distorter::Sphere(s) = &l.distorters[0] else {
        panic!()
    };
    assert_eq!((s.radius_m, s.conductivity_s_per_m), (0.020, 3.5e7));
    let Distorter::Plane(p) = &l.distorters[1] else {
        panic!()
    };
    assert_eq!(p.normal, DVec3::Z);

    h.get_by_label("remove distorter 1").click();
    settle(&mut h);
    let l = &h.state().doc.layout;
    assert_eq!(l.distorters.len(), 1);
    assert!(matches!(l.distorters[0], Distorter::Plane(_)));
    undo(&mut h);
    assert_eq!(h.state().doc.layout.distorters.len(), 2);
}

#[test]
fn the_distortion_map_is_the_cores_error_difference_and_flagged_points_are_ringed() {
    let mut h = harness(WorkbenchApp::with_document(
        small_doc(vec![sphere(), table()]),
        None,
    ));
    wait_accuracy(&mut h);
    show_distortion_map(&mut h);
    let app = h.state();
    let shown = app.accuracy.shown.as_ref().unwrap();
    let map = shown.distortion.as_ref().expect("a distortion map");
    let volume = &shown.request.volume;
    assert_eq!(map.len(), volume.len());
    let emtsim::gui::distortion_map::DistortionRecords::OneCoil(poses) = &map.records else {
        panic!("a one-coil sensor's records");
    };
    // Independent truth: the core's experiment, pose by pose.
    let setup = DistortionSetup::new(&shown.request.layout, shown.request.noise, 1).unwrap();
    for j in [0, 7, volume.len() - 1] {
        let direct = setup.run_pose(&volume.poses[j], j as u64).unwrap();
        assert_eq!(poses[j], direct);
        let v = emtsim::gui::accuracy_view::pose_value(
            shown,
            emtsim::gui::document::ErrorMeasure::Position,
            MapMode::Distortion,
            j,
        );
        let expected = (direct.with_metal.position_m - direct.without_metal.position_m) * 1e3;
        assert!((v - expected).abs() < 1e-12, "{v} vs {expected}");
    }
    // A conducting table 30 mm under the coils distorts every pose far beyond the noise.
    let flagged = map.flagged();
    assert!(!flagged.is_empty());
    assert_eq!(app.scene().point_rings, flagged);
    assert!(
        app.scene()
            .legend
            .as_ref()
            .unwrap()
            .title
            .contains("with metal"),
        "{:?}",
        app.scene().legend
    );
    let hover =
        emtsim::gui::scene::point_hover_text(&app.accuracy, app.ui_state.display, flagged[0])
            .unwrap();
    assert!(
        hover.contains("metal: position error") && hover.contains("FLAGGED"),
        "{hover}"
    );
    h.get_by_label_contains("poses flagged; errors > 1 mm:");
}

#[test]
fn a_pose_the_metal_made_more_accurate_is_coloured_below_zero_not_as_zero() {
    // The bug: the distortion map's colour scale ran from 0 to the p95 like the error maps, so a
    // pose whose error the metal lowered (same noise draw) took the colour of an unchanged one.
    // Preset b's paper grid with a copper sphere beside the volume at −100 dBW: about a third of
    // the poses have a negative difference.
    let mut doc = Document::default();
    doc.layout.distorters = vec![Distorter::Sphere(SphereDistorter {
        centre: DVec3::new(0.0, 0.3, 0.25),
        radius_m: 0.04,
        conductivity_s_per_m: 3.5e7,
        relative_permeability: 1.0,
    })];
    let mut h = harness(WorkbenchApp::with_document(doc, None));
    wait_accuracy(&mut h);
    show_distortion_map(&mut h);
    let app = h.state();
    let shown = app.accuracy.shown.as_ref().unwrap();
    let values = emtsim::gui::accuracy_view::pose_values(
        shown,
        emtsim::gui::document::ErrorMeasure::Position,
        MapMode::Distortion,
    );
    let negative: Vec<usize> = (0..values.len()).filter(|&i| values[i] < -0.1).collect();
    assert!(
        negative.len() > 50,
        "{} poses below −0.1 mm",
        negative.len()
    );
    let scene = app.scene();
    let legend = scene.legend.as_ref().unwrap();
    assert_eq!(legend.min, -legend.max);
    assert_eq!(legend.colormap, emtsim::gui::view3d::Colormap::CoolWarm);
    // Each such point is bluer than red, and not the colour of 0.
    let zero = legend.colormap.sample(0.5);
    for &i in &negative {
        let c = scene.points[i].color;
        assert!(
            c.b() > c.r() && c != zero,
            "pose {i} ({} mm): {c:?}",
            values[i]
        );
    }
}

#[test]
fn the_layers_plot_of_the_signed_distortion_map_marks_zero_and_the_error_maps_do_not() {
    // Per-layer means of "with metal − without" can be negative; the plot marked no zero to
    // read them against. The error maps start at zero and need none.
    let mut h = harness(WorkbenchApp::with_document(small_doc(vec![sphere()]), None));
    wait_accuracy(&mut h);
    h.get_by_label("Layers").click();
    settle(&mut h);
    assert_eq!(h.query_all_by_label("no change").count(), 0);
    show_distortion_map(&mut h);
    assert_eq!(h.query_all_by_label("no change").count(), 1);
}

#[test]
fn a_sphere_dragged_in_the_3d_view_moves_and_the_map_follows() {
    use emtsim::gui::view3d::{DistorterShape, PresetView};
    let mut h = harness(WorkbenchApp::with_document(small_doc(vec![sphere()]), None));
    wait_accuracy(&mut h);
    h.state_mut().push(AppCommand::SetView(PresetView::Top));
    settle(&mut h);
    let (from, right, ppm) = {
        let app = h.state();
        let p = app.view.camera.projector(app.view.last_rect().unwrap());
        let DistorterShape::Sphere { centre_m, radius_m } = app.scene().distorters[0].shape else {
            panic!()
        };
        // Grab the top of the sphere (nearest the camera in the top view).
        let top = centre_m + glam::Vec3::Z * radius_m;
        (
            p.project(top).unwrap().0,
            app.view.camera.right(),
            p.points_per_metre_at(top),
        )
    };
    mouse_drag(&mut h, from, from + egui::vec2(60.0, 0.0), 6);
    let Distorter::Sphere(s) = &h.state().doc.layout.distorters[0] else {
        panic!()
    };
    let moved = s.centre - DVec3::new(0.0, 0.2, 0.3);
    let expected = 60.0 / f64::from(ppm);
    let along = moved.dot(right.as_dvec3());
    assert!(
        (along - expected).abs() < 0.03 * expected,
        "moved {moved:?}, expected {expected} m"
    );
    assert!(moved.z.abs() < 2e-6, "{moved:?}");
    // The coils stayed, and the map follows: the shown result is that of the moved sphere.
    assert_eq!(h.state().doc.layout.coils, Document::default().layout.coils);
    wait_accuracy(&mut h);
    let moved_layout = h.state().doc.layout.clone();
    assert_eq!(
        h.state().accuracy.shown.as_ref().unwrap().request.layout,
        moved_layout
    );
    // The whole drag is one undo step.
    undo(&mut h);
    let Distorter::Sphere(s) = &h.state().doc.layout.distorters[0] else {
        panic!()
    };
    assert_eq!(s.centre, DVec3::new(0.0, 0.2, 0.3));
    assert!(!h.state().history.can_undo());
}

#[test]
fn the_electronics_section_switches_the_chain_and_shows_its_rate_and_sigma() {
    let mut h = harness(WorkbenchApp::with_document(small_doc(Vec::new()), None));
    wait_accuracy(&mut h);
    // The Electronics section is open from the start.
    h.get_by_label("measurement chain ([electronics])").click();
    settle(&mut h);
    assert_eq!(
        h.state().doc.layout.electronics,
        Some(emtsim::gui::electronics_panel::default_electronics())
    );
    h.get_by_label("spread (FDM)").click();
    settle(&mut h);
    let chain = MeasurementChain::new(&h.state().doc.layout)
        .unwrap()
        .unwrap();
    // FDM: one 5000-sample window at 100 kHz per update.
    assert_eq!(chain.update_rate_hz(), 20.0);
    h.get_by_label("20.000 Hz");
    // The chain a user switches on has the paper's white noise: σ_amp = 10 µV (−100 dBW).
    assert!((chain.amplitude_sigma_v() / 1e-5 - 1.0).abs() < 1e-9);
    h.get_by_label_contains(&format!(
        "{:.3} µV  (= AWGN at",
        chain.amplitude_sigma_v() * 1e6
    ));

    h.get_by_label("electronics: window (samples)")
        .set_value_accesskit(10_000.0);
    settle(&mut h);
    assert_eq!(
        h.state()
            .doc
            .layout
            .electronics
            .as_ref()
            .unwrap()
            .window_samples,
        10_000
    );
    let longer = MeasurementChain::new(&h.state().doc.layout)
        .unwrap()
        .unwrap();
    h.get_by_label("10.000 Hz");
    // A window twice as long: σ·√(2/N) falls by √2.
    assert!((chain.amplitude_sigma_v() / longer.amplitude_sigma_v() - 2f64.sqrt()).abs() < 1e-9);
    h.get_by_label_contains(&format!("{:.3} µV", longer.amplitude_sigma_v() * 1e6));
    // The accuracy runs with the chain.
    wait_accuracy(&mut h);
    assert!(
        h.state()
            .accuracy
            .shown
            .as_ref()
            .unwrap()
            .request
            .layout
            .electronics
            .is_some()
    );
    undo(&mut h);
    assert_eq!(
        h.state()
            .doc
            .layout
            .electronics
            .as_ref()
            .unwrap()
            .window_samples,
        5000
    );
    h.get_by_label("measurement chain ([electronics])").click();
    settle(&mut h);
    assert!(h.state().doc.layout.electronics.is_none());
}

/// Steps until the protocol run ends (at most ~120 s).
fn wait_protocol(h: &mut Harness<'static, WorkbenchApp>) {
    for _ in 0..6000 {
        h.step();
        if !h.state().runs.protocol.is_running() {
            settle(h);
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the protocol did not end within 120 s");
}

#[test]
fn the_protocol_tab_runs_the_cores_protocol_beside_the_aurora_and_cancels() {
    let mut h = harness(WorkbenchApp::with_document(Document::default(), None));
    h.state_mut().run_options.protocol.samples = 3;
    h.get_by_label("Protocol").click();
    settle(&mut h);
    h.get_by_label("Start accuracy protocol").click();
    settle(&mut h);
    wait_protocol(&mut h);
    let r = h
        .state()
        .runs
        .protocol
        .outcome
        .as_ref()
        .and_then(|o| o.protocol.clone())
        .expect("a protocol result");
    let direct = AccuracyProtocol::with_noise(
        &Document::default().layout,
        emtsim::sim::NoiseModel::Dbw(-100.0),
        1,
        ProtocolConfig {
            samples: 3,
            ..ProtocolConfig::standard()
        },
    )
    .unwrap()
    .finish()
    .unwrap();
    assert_eq!(r.to_json(), direct.to_json());
    let d = direct.distance_error_mm();
    h.get_by_label(&format!("{:.4} ± {:.4}", d.mean, d.sd));
    h.get_by_label("NDI Aurora (Hummel 2005)");
    h.get_by_label("0.96 ± 0.68");
    let rects = &h.state().ui_state.plots.rects;
    assert!(rects.contains_key("protocol-distance-errors"));
    assert!(rects.contains_key("protocol-rotation-errors"));
    // The CSV is the core's writer's, of the run shown.
    let dir = std::env::temp_dir().join(format!("emtsim-gui-protocol-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("protocol.csv");
    h.state_mut().push(AppCommand::ExportTo(
        emtsim::gui::export::ExportKind::ProtocolCsv,
        path.clone(),
    ));
    settle(&mut h);
    let core = dir.join("core.csv");
    emtsim::experiments::protocol_csv::write_protocol_csv(&core, &direct).unwrap();
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        std::fs::read_to_string(&core).unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();

    // Cancel: the run stops between steps and its (older) result is not shown as new.
    h.state_mut().run_options.protocol.samples = 2000;
    h.get_by_label("Start accuracy protocol").click();
    settle(&mut h);
    assert!(h.state().runs.protocol.is_running());
    h.state_mut().push(AppCommand::CancelRun(
        emtsim::gui::run_events::ExperimentKind::Protocol,
    ));
    wait_protocol(&mut h);
    let st = &h.state().runs.protocol;
    assert!(st.outcome.is_none(), "a cancelled run has no result");
    assert!(st.status.contains("cancelled"), "{}", st.status);
}
