//! The workbench's field models, model-error map, Anser preset, 6-DOF sensor coils and the
//! Stream toggle, driven through the widgets with egui_kittest (no GPU, no eframe window). Every
//! wait on the worker or the stream thread is a bounded loop of `step()` and a short sleep.

#![cfg(feature = "gui")]

mod common;

use egui::{Key, Modifiers};
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use emtsim::experiments::model_mismatch::ModelMismatch;
use emtsim::gui::WorkbenchApp;
use emtsim::gui::accuracy_view::pose_values;
use emtsim::gui::document::{Document, ErrorMeasure, MapMode};
use emtsim::gui::view3d::CoilShape;
use emtsim::sim::field_model::FieldModel;
use emtsim::sim::presets::preset;
use emtsim::sim::{AccuracySweep, NoiseModel};
use std::io::Read;
use std::net::TcpStream;
use std::time::Duration;

fn harness(app: WorkbenchApp) -> Harness<'static, WorkbenchApp> {
    Harness::builder()
        .with_size([1560.0, 960.0])
        .with_max_steps(10_000)
        .build_ui_state(|ui, app: &mut WorkbenchApp| app.workbench_ui(ui), app)
}

fn harness_on(doc: Document) -> Harness<'static, WorkbenchApp> {
    harness(WorkbenchApp::with_document(doc, None))
}

/// Steps until the accuracy of the current document is shown (at most ~60 s); returns how many
/// frames were drawn while the worker computed.
fn wait_accuracy(h: &mut Harness<'static, WorkbenchApp>) -> usize {
    for frames_while_computing in 0..3000 {
        h.step();
        let acc = &h.state().accuracy;
        if acc.shown.is_some() && !acc.is_running() {
            h.step();
            return frames_while_computing;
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

/// Starts the Kalman run and steps until its outcome arrives (at most ~60 s).
fn run_kalman_to_end(h: &mut Harness<'static, WorkbenchApp>) {
    use emtsim::gui::commands::AppCommand;
    use emtsim::gui::run_events::ExperimentKind;
    h.state_mut()
        .push(AppCommand::StartRun(ExperimentKind::Kalman));
    for _ in 0..3000 {
        h.step();
        let st = h.state().runs.get(ExperimentKind::Kalman);
        if !st.is_running() && st.outcome.is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the Kalman run did not finish within 60 s");
}

/// A document on `layout` with a small user grid (3 × 3 × 2 poses), to keep the debug build quick.
fn small_doc(layout: emtsim::sim::Layout) -> Document {
    let mut doc = Document {
        layout,
        origin: emtsim::gui::document::LayoutOrigin::New,
        ..Document::default()
    };
    let s = &mut doc.settings;
    s.paper_grid = false;
    s.grid_min_mm = [-100.0, -100.0, 150.0];
    s.grid_max_mm = [100.0, 100.0, 250.0];
    s.grid_step_mm = [100.0, 100.0, 100.0];
    doc
}

fn open_transmitter_section(h: &mut Harness<'static, WorkbenchApp>) {
    h.get_by_label("Transmitter and sensor").click();
    settle(h);
}

#[test]
fn the_field_model_picker_sets_every_coil_validates_with_the_core_and_undoes() {
    let mut h = harness_on(small_doc(preset("b").unwrap()));
    wait_accuracy(&mut h);
    open_transmitter_section(&mut h);

    h.get_by_label("field model (every coil)").click();
    settle(&mut h);
    h.get_by_label("solenoid").click();
    settle(&mut h);
    let layout = h.state().doc.layout.clone();
    assert!(layout.coils.iter().all(|c| c.model == FieldModel::Solenoid));
    assert!(h.state().history.can_undo());
    wait_accuracy(&mut h);
    // The worker computed the core's sweep of the solenoid layout.
    let app = h.state();
    let shown = app.accuracy.shown.as_ref().unwrap();
    assert_eq!(shown.request.layout, layout);
    let volume = app.doc.settings.test_volume().unwrap();
    let truth = AccuracySweep::new(&layout, volume, NoiseModel::Dbw(-100.0), 1)
        .unwrap()
        .run()
        .unwrap();
    assert_eq!(
        shown.sweep.summary.position_mm.mean,
        truth.summary.position_mm.mean
    );

    // Layers that do not divide the 207 turns: the core's error, the layout is not computed.
    h.get_by_label("every coil layers").set_value_accesskit(2.0);
    settle(&mut h);
    assert!(
        h.state()
            .doc
            .layout
            .coils
            .iter()
            .all(|c| c.geometry.layers == 2)
    );
    // Shown in the Transmitter section and under the coil table.
    assert!(
        h.query_all_by_label_contains("coil 1: layers: 2 layers do not divide the 207 turns")
            .count()
            >= 1
    );
    assert!(h.state().accuracy.blocked.is_some());
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    settle(&mut h);
    assert!(
        h.state()
            .doc
            .layout
            .coils
            .iter()
            .all(|c| c.geometry.layers == 1)
    );
    assert!(h.query_by_label_contains("layers do not divide").is_none());

    // The selected coil's own model overrides the transmitter's.
    h.get_by_label("select coil 3").click();
    settle(&mut h);
    h.get_by_label("field model (coil 3)").click();
    settle(&mut h);
    h.get_by_label("spiral").click();
    settle(&mut h);
    let l = &h.state().doc.layout;
    assert_eq!(l.coils[2].model, FieldModel::Spiral);
    assert!(
        l.coils
            .iter()
            .enumerate()
            .all(|(i, c)| i == 2 || c.model == FieldModel::Solenoid)
    );
    assert_eq!(l.model_name(), "mixed");
    h.get_by_label("coil 3 side (mm)").set_value_accesskit(30.0);
    settle(&mut h);
    assert!(
        h.query_all_by_label_contains("coil 3: spiral_turns")
            .count()
            >= 1
    );
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    settle(&mut h);
    assert_eq!(h.state().doc.layout.coils[2].model, FieldModel::Solenoid);
}

#[test]
fn the_paper_map_with_a_spiral_model_keeps_the_window_drawing() {
    // 726 poses of the paper's grid with every coil a spiral: the worker computes, the UI draws.
    let mut h = harness_on(Document::default());
    wait_accuracy(&mut h);
    let mut doc_layout = h.state().doc.layout.with_model(FieldModel::Spiral);
    for c in &mut doc_layout.coils {
        c.geometry.side_m = 0.040;
        c.geometry.spiral_turns = 10;
    }
    h.state_mut()
        .push(emtsim::gui::commands::AppCommand::EditLayout {
            layout: Box::new(doc_layout.clone()),
            merge: None,
        });
    h.step();
    let frames = wait_accuracy(&mut h);
    assert!(frames >= 1, "no frame was drawn while the worker computed");
    let shown = h.state().accuracy.shown.as_ref().unwrap();
    assert_eq!(shown.request.layout, doc_layout);
    assert_eq!(shown.sweep.poses.len(), 726);
    let Some(emtsim::gui::model_error::ModelErrorRecords::OneCoil(map)) = &shown.model_error else {
        panic!("a spiral has a model error");
    };
    assert_eq!(map.poses.len(), 726);
}

#[test]
fn the_model_error_map_is_the_cores_mismatch_of_the_layouts_own_model() {
    let layout = preset("b").unwrap().with_model(FieldModel::Loop);
    let mut h = harness_on(small_doc(layout.clone()));
    wait_accuracy(&mut h);
    let job = h.state().accuracy.shown_job;
    h.get_by_value("Monte-Carlo error").click(); // opens the map-mode picker
    h.run();
    h.get_by_label("model error (dipole)").click();
    settle(&mut h);
    let app = h.state();
    assert_eq!(app.ui_state.display.map_mode, MapMode::ModelError);
    assert!(!app.history.can_undo(), "a map mode is not an undo step");
    assert_eq!(app.accuracy.shown_job, job, "switching ran nothing");
    let legend = app.scene().legend.as_ref().unwrap();
    assert!(
        legend.title.contains("dipole model error"),
        "{}",
        legend.title
    );
    // Independently: the core's experiment, truth = loop, model = dipole, noise-free.
    let result = app.accuracy.shown.as_ref().unwrap();
    let volume = app.doc.settings.test_volume().unwrap();
    let core = ModelMismatch::new(
        &layout,
        FieldModel::Loop,
        FieldModel::Dipole,
        volume,
        NoiseModel::None,
        1,
    )
    .unwrap()
    .run()
    .unwrap();
    let shown = pose_values(result, ErrorMeasure::Position, MapMode::ModelError);
    assert_eq!(shown.len(), core.poses.len());
    for (v, p) in shown.iter().zip(&core.poses) {
        if p.solve.converged {
            assert!((v - p.errors.position_m * 1e3).abs() < 1e-9, "{v} vs {p:?}");
        } else {
            assert!(v.is_nan());
        }
    }
    assert!(
        core.summary.position_mm.mean > 0.1,
        "a loop is not a dipole"
    );
    h.get_by_label_contains("Noise-free, loop truth solved as dipoles");

    // Back to dipoles: no model error, and the view says why.
    h.state_mut()
        .push(emtsim::gui::commands::AppCommand::EditLayout {
            layout: Box::new(preset("b").unwrap()),
            merge: None,
        });
    wait_accuracy(&mut h);
    assert!(
        h.state()
            .accuracy
            .shown
            .as_ref()
            .unwrap()
            .model_error
            .is_none()
    );
    h.get_by_label_contains("Every coil is a dipole");
}

#[test]
fn anser_is_in_the_preset_picker_and_its_test_grid_is_offered() {
    let mut h = harness_on(Document::default());
    wait_accuracy(&mut h);
    h.get_by_label("Preset").click();
    settle(&mut h);
    h.get_by_label_contains("(anser)  ").click();
    settle(&mut h);
    assert_eq!(h.state().doc.unmodified_preset(), Some("anser"));
    assert!(
        h.state()
            .doc
            .layout
            .coils
            .iter()
            .all(|c| c.model == FieldModel::Spiral)
    );
    h.get_by_label("Anser grid (245 poses)").click();
    settle(&mut h);
    let g = h.state().doc.settings.grid().unwrap();
    assert_eq!(g.count, [7, 7, 5]);
    assert_eq!(g.step_mm, [31.75, 31.75, 50.0]);
    wait_accuracy(&mut h);
    let app = h.state();
    assert_eq!(app.accuracy.shown.as_ref().unwrap().sweep.poses.len(), 245);
    // The 3D view: eight flat squares of 70 mm with their printed tracks.
    let scene = app.scene();
    assert_eq!(scene.coil_shapes.len(), 8);
    assert!(
        scene
            .coil_shapes
            .iter()
            .all(|s| matches!(s, CoilShape::Square { .. }))
    );
    assert!(
        scene
            .coils
            .iter()
            .all(|c| (c.radius_m - 0.035).abs() < 1e-6)
    );
    let tracks = scene
        .paths
        .iter()
        .filter(|p| p.points_m.len() == 203)
        .count();
    assert_eq!(tracks, 8);
}

#[test]
fn six_dof_sensor_coils_are_listed_edited_and_coincident_axes_are_marked() {
    let mut h = harness_on(small_doc(preset("b").unwrap()));
    wait_accuracy(&mut h);
    open_transmitter_section(&mut h);
    h.get_by_label("Make 6-DOF").click();
    settle(&mut h);
    assert_eq!(h.state().doc.layout.sensor_coils.len(), 2);
    // The view draws the sensor's frame (before a Kalman run: at the volume's centre).
    assert!(
        h.state()
            .scene()
            .paths
            .iter()
            .any(|p| p.label == "6-DOF sensor frame (x, y, z)")
    );
    // Coil 2 onto coil 1's axis (φ 0°, θ 5°): the roll cannot be measured.
    h.get_by_label("sensor coil 2 axis φ (°)")
        .set_value_accesskit(0.0);
    settle(&mut h);
    let c = &h.state().doc.layout.sensor_coils;
    assert!((c[0].axis - c[1].axis).length() < 1e-9);
    h.get_by_label("(!) roll unobservable: coincident coil axes");
    assert!(h.state().accuracy.blocked.is_some());
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    settle(&mut h);
    assert!(
        h.query_by_label("(!) roll unobservable: coincident coil axes")
            .is_none()
    );
    // An offset in mm.
    h.get_by_label("sensor coil 1 offset x (mm)")
        .set_value_accesskit(1.5);
    settle(&mut h);
    let o = h.state().doc.layout.sensor_coils[0].offset_m;
    assert!((o.x - 0.0015).abs() < 1e-12, "{o}");
    h.get_by_label("+ coil").click();
    settle(&mut h);
    assert_eq!(h.state().doc.layout.sensor_coils.len(), 3);
    h.get_by_label("5-DOF").click();
    settle(&mut h);
    assert!(h.state().doc.layout.sensor_coils.is_empty());
}

/// With a 6-DOF sensor the live Monte-Carlo and CRLB maps and the summary are the core's 6-DOF
/// sweep and bounds (they were one coil's): the worker's records equal `accuracy6` and
/// `crlb6_map` on the document's layout, grid, noise and seed; the axis-angle choice shows the
/// rotation angle and eq. 8's the roll, the picker lists the 6-DOF measures, the summary table
/// shows the 6-DOF means; a map with no values of its own (no model error: every coil a dipole)
/// keeps the 5-DOF measures. Back to one coil,
/// the map is the 5-DOF sweep's again.
#[test]
fn a_6dof_sensor_gets_the_6dof_map_and_summary_and_one_coil_gets_its_own_back() {
    use emtsim::experiments::crlb::crlb6_map;
    use emtsim::experiments::sixdof_accuracy::{accuracy6, poses6_of};
    use emtsim::gui::accuracy_view::shown_measure;
    let mut h = harness_on(small_doc(preset("b").unwrap()));
    wait_accuracy(&mut h);
    open_transmitter_section(&mut h);
    h.get_by_label("Make 6-DOF").click();
    settle(&mut h);
    wait_accuracy(&mut h);
    let app = h.state();
    let shown = app.accuracy.shown.clone().unwrap();
    assert_eq!(shown.request.layout.sensor_coils.len(), 2);
    let six = shown.sixdof.as_ref().expect("a 6-DOF result");
    let req = &shown.request;
    let poses6 = poses6_of(&req.volume);
    let truth = accuracy6(&req.layout, &poses6, req.noise, req.seed).unwrap();
    assert_eq!(six.poses, truth);
    let bounds = crlb6_map(&req.layout, &poses6, req.noise).unwrap();
    assert_eq!(
        pose_values(&shown, ErrorMeasure::AxisAngle, MapMode::MonteCarlo),
        truth
            .iter()
            .map(|r| r.errors.rotation_rad.to_degrees())
            .collect::<Vec<_>>()
    );
    assert_eq!(
        pose_values(&shown, ErrorMeasure::PhiThetaSum, MapMode::MonteCarlo),
        truth
            .iter()
            .map(|r| r.errors.roll_rad.abs().to_degrees())
            .collect::<Vec<_>>()
    );
    assert_eq!(
        pose_values(&shown, ErrorMeasure::Position, MapMode::Crlb),
        bounds
            .iter()
            .map(|b| b.unwrap().position_std_m * 1e3)
            .collect::<Vec<_>>()
    );
    assert_eq!(
        pose_values(&shown, ErrorMeasure::Roll, MapMode::Crlb),
        bounds
            .iter()
            .map(|b| b.unwrap().roll_std_rad.to_degrees())
            .collect::<Vec<_>>()
    );
    assert_eq!(
        shown_measure(&shown, ErrorMeasure::AxisAngle, MapMode::ModelError),
        ErrorMeasure::AxisAngle
    );
    let summary = emtsim::experiments::sixdof_accuracy::Accuracy6Summary::of(&truth);
    h.get_by_label(&format!("{:.3}", summary.rotation_deg.mean));
    // The summary's rows are the 6-DOF measures.
    h.get_by_label("rotation angle error (°)");
    h.get_by_label("|roll| error (°)");
    h.get_by_label("5-DOF").click();
    settle(&mut h);
    wait_accuracy(&mut h);
    let shown = h.state().accuracy.shown.clone().unwrap();
    assert!(shown.sixdof.is_none());
    assert_eq!(
        pose_values(&shown, ErrorMeasure::Rotation, MapMode::MonteCarlo),
        shown
            .sweep
            .poses
            .iter()
            .map(|p| p.errors.axis_rad.to_degrees())
            .collect::<Vec<_>>()
    );
}

/// The Kalman run of a 6-DOF layout is the core's 6-DOF experiment (it ran the one-coil filter):
/// started from the app, its result equals `Kalman6Experiment` on the document's layout with the
/// tab's noise, seed and process noise; its figures name the rotation and roll; the smoothed
/// track is drawn, and the CSV export writes the core's 6-DOF file; the summary export too.
#[test]
fn the_kalman_run_and_exports_of_a_6dof_layout_are_the_6dof_ones() {
    use emtsim::experiments::kalman6_experiment::{
        Kalman6Config, Kalman6Experiment, kalman6_csv_header,
    };
    use emtsim::gui::commands::AppCommand;
    use emtsim::gui::export::ExportKind;
    use emtsim::gui::run_events::ExperimentKind;
    let mut layout = preset("b").unwrap();
    layout.sensor_coils = emtsim::gui::sensor_panel::default_six_dof_coils();
    let mut h = harness_on(small_doc(layout.clone()));
    wait_accuracy(&mut h);
    run_kalman_to_end(&mut h);
    let app = h.state();
    let st = app.runs.get(ExperimentKind::Kalman);
    let outcome = st.outcome.as_ref().expect("the run finished");
    let got = outcome.kalman6.as_deref().expect("a 6-DOF result");
    assert!(outcome.kalman.is_none());
    let o = &app.run_options.kalman;
    // The tab's process noise left alone: the 6-DOF filter's own default (0.1 °/s², not the
    // one-coil filter's 0.01 °/s², with which the filtered rotation was worse than the raw).
    assert_eq!(o.process_accel_deg_s2, None);
    let config = Kalman6Config::default();
    assert_eq!(o.config6().unwrap(), config);
    let direct = Kalman6Experiment::new(
        &app.doc.layout,
        NoiseModel::Dbw(o.noise_dbw),
        o.seed,
        config,
    )
    .unwrap()
    .run()
    .unwrap();
    assert_eq!(got.to_json(), direct.to_json());
    assert!(
        outcome
            .figures
            .iter()
            .any(|(n, _)| n == "smoothed roll RMS (°)")
    );
    assert_eq!(st.smoothed_track().len(), direct.samples.len());
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("k6.csv");
    h.state_mut()
        .push(AppCommand::ExportTo(ExportKind::KalmanCsv, csv.clone()));
    settle(&mut h);
    let text = std::fs::read_to_string(&csv).expect("the 6-DOF Kalman CSV");
    assert_eq!(text.lines().next().unwrap(), kalman6_csv_header().join(","));
    assert_eq!(text.lines().count(), direct.samples.len() + 1);
    let summary = dir.path().join("summary.csv");
    h.state_mut().push(AppCommand::ExportTo(
        ExportKind::SummaryCsv,
        summary.clone(),
    ));
    settle(&mut h);
    let text = std::fs::read_to_string(&summary).unwrap();
    assert!(
        text.lines()
            .nth(2)
            .unwrap()
            .starts_with("rotation_angle,deg,"),
        "{text}"
    );
    // The error plot shows the 6-DOF errors over time: each sample's raw and filtered errors
    // are the core's, and with "roll" picked the plot is the roll error with the run's RMS in
    // its legend (it showed the position error only).
    let points = &h.state().runs.get(ExperimentKind::Kalman).kalman_points;
    assert_eq!(points.len(), direct.samples.len());
    for (p, s) in points.iter().zip(&direct.samples) {
        assert_eq!(p.errors6, Some([s.raw_errors, s.filtered_errors]));
        assert_eq!(p.truth_rotation, Some(s.truth.rotation));
    }
    // The 3D view's sensor frames along the path are the true 6-DOF poses, roll included (they
    // were the shortest rotation onto the mean coil axis, without the roll): the first frame's
    // x axis is R·x of the first sample.
    let scene = h.state().scene();
    let x_axis = scene
        .paths
        .iter()
        .find(|l| l.label == "6-DOF sensor frame (x, y, z)")
        .expect("the first frame, labelled");
    let d = (x_axis.points_m[1] - x_axis.points_m[0]).normalize();
    let want = (direct.samples[0].truth.rotation * glam::DVec3::X).as_vec3();
    assert!((d - want).length() < 1e-5, "{d:?} vs {want:?}");
    assert!((x_axis.points_m[0] - direct.samples[0].truth.position.as_vec3()).length() < 1e-6);
    h.state_mut()
        .push(AppCommand::ShowTab(emtsim::gui::plots::PlotTab::Kalman));
    settle(&mut h);
    h.get_by_label("roll").click();
    settle(&mut h);
    h.get_by_label_contains("Kalman: roll error (°) over time");
    h.get_by_label_contains(&format!(
        "smoothed (RMS {:.2} °)",
        direct.smoothed.roll_rms_deg
    ));
    h.get_by_label("rotation").click();
    settle(&mut h);
    h.get_by_label_contains(&format!("raw (RMS {:.2} °)", direct.raw.rotation_rms_deg));
}

/// Reads one OpenIGTLink header (58 bytes) from `addr`.
fn read_header(addr: std::net::SocketAddr) -> (TcpStream, [u8; 58]) {
    let mut client = TcpStream::connect(addr).expect("the stream listens");
    client
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    let mut header = [0u8; 58];
    client.read_exact(&mut header).expect("a message arrives");
    (client, header)
}

#[test]
fn the_stream_toggle_serves_transforms_shows_its_clients_and_stops() {
    let mut h = harness_on(Document::default());
    wait_accuracy(&mut h);
    h.get_by_label("Run").click();
    settle(&mut h);
    h.get_by_label("stream port").set_value_accesskit(0.0);
    settle(&mut h);
    h.get_by_label("Stream (OpenIGTLink)").click();
    settle(&mut h);
    let status = h.state().stream.status().expect("the stream runs");
    assert_ne!(status.addr.port(), 0);
    let (_client, header) = read_header(status.addr);
    // Version 1, type TRANSFORM, device Sensor, body 48 bytes (SPEC's header, read here alone).
    assert_eq!(u16::from_be_bytes([header[0], header[1]]), 1);
    assert_eq!(&header[2..14], b"TRANSFORM\0\0\0");
    assert_eq!(&header[14..20], b"Sensor");
    assert!(header[20..34].iter().all(|&b| b == 0));
    assert_eq!(u64::from_be_bytes(header[42..50].try_into().unwrap()), 48);
    // The status bar shows the port, the client and the rate.
    let port = status.addr.port();
    let mut shown = false;
    for _ in 0..500 {
        h.step();
        if h.query_by_label(&format!(
            "streaming Sensor on port {port} · 1 client · 40 Hz"
        ))
        .is_some()
        {
            shown = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(shown, "the status bar never showed the client");
    h.get_by_label("Stop").click();
    settle(&mut h);
    assert!(!h.state().stream.is_running());
    assert!(
        TcpStream::connect(status.addr).is_err(),
        "the port is closed"
    );

    // Closing the app stops a running stream too.
    h.state_mut()
        .push(emtsim::gui::commands::AppCommand::StartStream);
    settle(&mut h);
    let addr = h.state().stream.status().expect("runs again").addr;
    drop(h);
    assert!(
        TcpStream::connect(addr).is_err(),
        "the app's exit closed the port"
    );
}

#[test]
fn the_kalman_tab_runs_at_the_chains_update_rate_through_the_chain() {
    // The Kalman tab of a layout with a measurement chain: the noise is the chain's (the tab's
    // dBW level unused, as the CLI refuses one), and "chain's rate" samples the track at the
    // chain's update rate. The run is the core's experiment at that rate.
    use emtsim::experiments::kalman_experiment::{KalmanExperiment, Trajectory};
    use emtsim::gui::commands::AppCommand;
    use emtsim::gui::run_events::ExperimentKind;
    use emtsim::sim::measurement_simulator::CHAIN_NOISE;
    // 50 kHz over 2500 samples: 20 updates a second.
    let layout = common::with_white_chain(preset("b").unwrap(), 2500, 1e-6);
    let mut h = harness_on(small_doc(layout.clone()));
    wait_accuracy(&mut h);
    h.state_mut()
        .push(AppCommand::ShowTab(emtsim::gui::plots::PlotTab::Kalman));
    settle(&mut h);
    h.get_by_label("the layout's measurement chain");
    h.get_by_label("chain's rate").click();
    settle(&mut h);
    assert_eq!(h.state().run_options.kalman.rate_hz, 20.0);
    h.get_by_label("2000 samples");
    run_kalman_to_end(&mut h);
    let app = h.state();
    let got = app
        .runs
        .get(ExperimentKind::Kalman)
        .outcome
        .as_ref()
        .unwrap();
    let got = got.kalman.as_deref().expect("a one-coil result");
    let config = app.run_options.kalman.config().unwrap();
    assert_eq!(config.dt_s, 0.05);
    let direct = KalmanExperiment::with_trajectory(
        &app.doc.layout,
        CHAIN_NOISE,
        app.run_options.kalman.seed,
        config,
        Trajectory::paper_every(0.05).unwrap(),
    )
    .unwrap()
    .run();
    assert_eq!(got.samples.len(), 2000);
    assert_eq!(got.to_json(), direct.to_json());
}
