//! The workbench driven through its widgets with egui_kittest (no GPU, no eframe window): presets,
//! coil edits and the live accuracy, undo, adding and removing coils, invalid values, export and
//! persistence. Waits on the worker are bounded loops of `step()` and a short sleep.

#![cfg(feature = "gui")]

mod gui_common;
use gui_common::mouse_drag;

use egui::{Key, Modifiers};
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use emtsim::gui::WorkbenchApp;
use emtsim::gui::document::Document;
use emtsim::sim::presets::preset;
use emtsim::sim::{AccuracySweep, NoiseModel, TestVolume};
use std::time::Duration;

fn harness(app: WorkbenchApp) -> Harness<'static, WorkbenchApp> {
    Harness::builder()
        .with_size([1560.0, 960.0])
        .with_max_steps(10_000)
        .build_ui_state(|ui, app: &mut WorkbenchApp| app.workbench_ui(ui), app)
}

fn new_harness() -> Harness<'static, WorkbenchApp> {
    harness(WorkbenchApp::with_document(Document::default(), None))
}

/// Steps until the accuracy of the current document is shown (at most ~30 s).
fn wait_accuracy(h: &mut Harness<'static, WorkbenchApp>) {
    for _ in 0..1500 {
        h.step();
        let acc = &h.state().accuracy;
        if acc.shown.is_some() && !acc.is_running() {
            h.step();
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the accuracy did not arrive within 30 s");
}

/// Starts the run of `kind` and steps until it has finished (at most ~60 s).
fn run_to_end(
    h: &mut Harness<'static, WorkbenchApp>,
    kind: emtsim::gui::run_events::ExperimentKind,
) {
    use emtsim::gui::commands::AppCommand;
    h.state_mut().push(AppCommand::StartRun(kind));
    for _ in 0..3000 {
        h.step();
        let st = h.state().runs.get(kind);
        if !st.is_running() && st.outcome.is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the {kind:?} run did not finish within 60 s");
}

/// Moves coil `index` by `dx_m` along x, as one edit, and lets the app follow.
fn move_coil_x(h: &mut Harness<'static, WorkbenchApp>, index: usize, dx_m: f64) {
    let mut coil = h.state().doc.layout.coils[index].clone();
    coil.position.x += dx_m;
    h.state_mut()
        .push(emtsim::gui::commands::AppCommand::EditCoil {
            index,
            coil,
            merge: None,
        });
    settle(h);
}

/// The finished Kalman run's result (with the smoothed track), as the tab holds it.
fn finished_kalman(
    h: &Harness<'static, WorkbenchApp>,
) -> Box<emtsim::experiments::kalman_experiment::KalmanResult> {
    h.state()
        .runs
        .kalman
        .outcome
        .as_ref()
        .and_then(|o| o.kalman.clone())
        .expect("the Kalman run has finished")
}

/// Starts the Kalman run and steps until it has finished.
fn run_kalman(h: &mut Harness<'static, WorkbenchApp>) {
    run_to_end(h, emtsim::gui::run_events::ExperimentKind::Kalman);
}

fn settle(h: &mut Harness<'static, WorkbenchApp>) {
    for _ in 0..3 {
        h.step();
    }
}

#[test]
fn preset_picker_loads_a_preset_and_the_summary_changes() {
    let mut h = new_harness();
    wait_accuracy(&mut h);
    let b_mean = h
        .state()
        .accuracy
        .shown
        .as_ref()
        .unwrap()
        .sweep
        .summary
        .position_mm
        .mean;
    h.get_by_label(&format!("{b_mean:.3}"));

    h.get_by_label("Preset").click();
    settle(&mut h);
    h.get_by_label_contains("(h)  ").click();
    settle(&mut h);
    wait_accuracy(&mut h);

    let app = h.state();
    assert_eq!(app.doc.unmodified_preset(), Some("h"));
    let shown = app.accuracy.shown.as_ref().unwrap();
    // The worker computed the core's sweep for the new layout: compare with the core directly.
    let truth = AccuracySweep::new(
        &preset("h").unwrap(),
        TestVolume::paper(),
        NoiseModel::Dbw(-100.0),
        1,
    )
    .unwrap()
    .run()
    .unwrap()
    .summary;
    assert_eq!(shown.sweep.summary, truth);
    assert!(
        (truth.position_mm.mean - b_mean).abs() > 0.1,
        "h ({}) and b ({b_mean}) differ",
        truth.position_mm.mean
    );
    let h_mean = format!("{:.3}", truth.position_mm.mean);
    h.get_by_label(&h_mean);
    assert!(
        h.query_by_label(&format!("{b_mean:.3}")).is_none(),
        "the old mean is gone from the table"
    );
    // The paper's figures for (h) are beside it.
    assert_eq!(
        h.get_all_by_label_contains("paper, Table 3 (h)").count(),
        2,
        "position and orientation rows"
    );
}

#[test]
fn editing_a_drag_value_reruns_the_accuracy_and_undo_restores_it() {
    let mut h = new_harness();
    wait_accuracy(&mut h);
    let received = h.state().accuracy.results_received;
    let x0 = h.state().doc.layout.coils[0].position.x;

    h.get_by_label("coil 1 x (mm)").set_value_accesskit(-100.0);
    settle(&mut h);
    assert!((h.state().doc.layout.coils[0].position.x + 0.100).abs() < 1e-12);
    wait_accuracy(&mut h);
    let app = h.state();
    assert!(app.accuracy.results_received > received);
    let shown = app.accuracy.shown.as_ref().unwrap();
    assert!(
        (shown.request.layout.coils[0].position.x + 0.100).abs() < 1e-12,
        "the result is that of the edited layout"
    );
    assert_eq!(app.doc.unmodified_preset(), None);

    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    settle(&mut h);
    assert_eq!(h.state().doc.layout.coils[0].position.x, x0);
    wait_accuracy(&mut h);
    let shown = h.state().accuracy.shown.as_ref().unwrap();
    assert_eq!(shown.request.layout.coils[0].position.x, x0);
    assert_eq!(h.state().doc.unmodified_preset(), Some("b"));

    // Redo brings the edit back.
    h.key_press_modifiers(Modifiers::COMMAND | Modifiers::SHIFT, Key::Z);
    settle(&mut h);
    assert!((h.state().doc.layout.coils[0].position.x + 0.100).abs() < 1e-12);
}

#[test]
fn a_mouse_drag_on_a_drag_value_is_one_undo_step() {
    let mut h = new_harness();
    wait_accuracy(&mut h);
    let y0 = h.state().doc.layout.coils[1].position.y;
    let rect = h.get_by_label("coil 2 y (mm)").rect();
    let start = rect.center();
    h.drag_at(start);
    h.step();
    for k in 1..=8 {
        h.hover_at(start + egui::vec2(5.0 * k as f32, 0.0));
        h.step();
    }
    h.drop_at(start + egui::vec2(40.0, 0.0));
    settle(&mut h);
    let y1 = h.state().doc.layout.coils[1].position.y;
    assert!(
        y1 > y0 + 0.010,
        "dragging right by 40 px raised y from {y0} to {y1}"
    );
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    settle(&mut h);
    assert_eq!(
        h.state().doc.layout.coils[1].position.y,
        y0,
        "one undo undoes the whole drag"
    );
}

#[test]
fn adding_and_removing_coils() {
    let mut h = new_harness();
    wait_accuracy(&mut h);
    h.get_by_label("+ Add").click();
    settle(&mut h);
    {
        let l = &h.state().doc.layout;
        assert_eq!(l.coils.len(), 9);
        let new = &l.coils[8];
        for c in &l.coils[..8] {
            assert!(c.position.distance(new.position) >= 2.0 * c.min_spacing_m() - 1e-12);
        }
    }
    wait_accuracy(&mut h);
    assert_eq!(
        h.state()
            .accuracy
            .shown
            .as_ref()
            .unwrap()
            .request
            .layout
            .coils
            .len(),
        9
    );

    // Duplicate coil 3: an offset copy right after it.
    h.get_by_label("select coil 3").click();
    settle(&mut h);
    h.get_by_label("Duplicate").click();
    settle(&mut h);
    {
        let l = &h.state().doc.layout;
        assert_eq!(l.coils.len(), 10);
        assert_eq!(
            (l.coils[3].phi, l.coils[3].theta),
            (l.coils[2].phi, l.coils[2].theta)
        );
        assert!(
            l.coils[3].position.distance(l.coils[2].position)
                >= 2.0 * l.coils[2].min_spacing_m() - 1e-12
        );
    }

    // Remove the selected (the duplicate) with the button, then coil 9 with the Delete key.
    h.get_by_label("Remove").click();
    settle(&mut h);
    assert_eq!(h.state().doc.layout.coils.len(), 9);
    h.get_by_label("select coil 9").click();
    settle(&mut h);
    h.key_press(Key::Delete);
    settle(&mut h);
    assert_eq!(h.state().doc.layout.coils.len(), 8);
    wait_accuracy(&mut h);
    // Back to preset b's coils.
    assert_eq!(h.state().doc.unmodified_preset(), Some("b"));
}

#[test]
fn a_bad_value_shows_its_error_in_place_and_keeps_the_last_results() {
    let mut h = new_harness();
    wait_accuracy(&mut h);
    let job = h.state().accuracy.shown_job;
    // Move coil 2 from (−20, 50, 0) onto coil 1 at (−60, 50, 0) mm.
    h.get_by_label("coil 2 x (mm)").set_value_accesskit(-60.0);
    for _ in 0..10 {
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    // In place under the coil table, and in the status bar.
    h.get_by_label("Error: coil 1 and coil 2 are at the same place");
    assert_eq!(
        h.get_all_by_label("(!)").count(),
        2,
        "coils 1 and 2 are marked in their rows"
    );
    let app = h.state();
    assert!(app.accuracy.blocked.is_some());
    assert!(
        app.accuracy.shown.is_some() && app.accuracy.shown_job == job,
        "the last valid result stays"
    );
    assert!(!app.accuracy.is_running(), "nothing was sent to the worker");
    assert!(h.get_all_by_label_contains("stale").count() >= 1);
    // Said once, with its reason, by the panel's banner; not again by the summary.
    h.get_by_label_contains("stale: these results are of the last valid layout");
    assert!(h.query_by_label_contains("stale — these figures").is_none());

    // Fewer than five coils.
    for _ in 0..4 {
        h.get_by_label("select coil 1").click();
        settle(&mut h);
        h.get_by_label("Remove").click();
        settle(&mut h);
    }
    assert_eq!(h.state().doc.layout.coils.len(), 4);
    h.get_by_label("Error: the layout has 4 transmitter coils; at least 5 are needed to solve the 5 pose unknowns");
}

#[test]
fn export_writes_csv_files_with_their_headers() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = new_harness();
    wait_accuracy(&mut h);
    h.state_mut().dialogs.mode = emtsim::gui::file_dialog::DialogMode::TypedPath;

    // File ▸ Export report (CSV) ▸ per-pose errors, through the typed-path dialog.
    h.get_by_label("File").click();
    settle(&mut h);
    h.get_by_label("Export report (CSV)").hover();
    settle(&mut h);
    h.get_by_label("per-pose errors (CSV)").click();
    settle(&mut h);
    let path = dir.path().join("poses.csv");
    let field = h.get_by_label("path");
    field.focus();
    h.key_press_modifiers(Modifiers::COMMAND, Key::A);
    h.get_by_label("path")
        .type_text(&path.display().to_string());
    settle(&mut h);
    h.get_by_label("Save").click();
    settle(&mut h);

    let text = std::fs::read_to_string(&path).expect("the CSV was written");
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        emtsim::sim::csv_io::ACCURACY_HEADER.join(",")
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 726);
    let first_err: f64 = rows[0].split(',').nth(10).unwrap().parse().unwrap();
    let shown = h.state().accuracy.shown.as_ref().unwrap();
    assert_eq!(first_err, shown.sweep.poses[0].errors.position_m * 1e3);

    // The summary CSV, with the paper's Table 3 beside the unmodified preset b.
    let summary = dir.path().join("summary.csv");
    h.state_mut()
        .push(emtsim::gui::commands::AppCommand::ExportTo(
            emtsim::gui::export::ExportKind::SummaryCsv,
            summary.clone(),
        ));
    settle(&mut h);
    let text = std::fs::read_to_string(&summary).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], emtsim::gui::export::SUMMARY_HEADER.join(","));
    assert!(lines[1].starts_with("position,mm,"));
    assert!(
        lines[1].contains(",1.67,3.41,31.11,6.75,"),
        "paper figures of (b): {}",
        lines[1]
    );
    // No temporary files are left beside them.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn the_app_starts_without_a_gpu_adapter_and_says_so() {
    let mut h = new_harness();
    h.get_by_label_contains("No GPU adapter was found");
    wait_accuracy(&mut h);
    assert!(!h.state().gpu_available);
    h.get_by_label_contains("No GPU adapter was found");
}

#[derive(Default)]
struct MemoryStorage(std::collections::HashMap<String, String>);

impl eframe::Storage for MemoryStorage {
    fn get_string(&self, key: &str) -> Option<String> {
        self.0.get(key).cloned()
    }
    fn set_string(&mut self, key: &str, value: String) {
        self.0.insert(key.to_string(), value);
    }
    fn remove_string(&mut self, key: &str) {
        self.0.remove(key);
    }
    fn flush(&mut self) {}
}

#[test]
fn the_layout_and_settings_are_restored_at_the_next_start() {
    let mut h = new_harness();
    wait_accuracy(&mut h);
    h.get_by_label("coil 4 z (mm)").set_value_accesskit(12.5);
    h.get_by_label("noise level (dBW)")
        .set_value_accesskit(-90.0);
    settle(&mut h);
    let mut storage = MemoryStorage::default();
    eframe::App::save(h.state_mut(), &mut storage);
    let saved_doc = h.state().doc.clone();
    drop(h);

    let app = WorkbenchApp::new(Some(&storage), None);
    assert_eq!(app.doc.settings, saved_doc.settings);
    assert_eq!(app.doc.settings.noise_dbw, -90.0);
    assert!((app.doc.layout.coils[3].position.z - 0.0125).abs() < 1e-12);
    assert_eq!(app.doc.layout.coils.len(), saved_doc.layout.coils.len());

    // A corrupt saved state falls back to preset b with a message, without a panic.
    let mut bad = MemoryStorage::default();
    eframe::Storage::set_string(&mut bad, emtsim::gui::app::STORAGE_KEY, "{not json".into());
    let app = WorkbenchApp::new(Some(&bad), None);
    assert_eq!(app.doc.unmodified_preset(), Some("b"));
}

/// The coil table's horizontal scroll bar used to float over the last row and take the clicks
/// on the lower half of its number, so the last coil could not be selected there.
#[test]
fn the_last_coil_row_is_selectable_over_its_whole_height() {
    let mut h = new_harness();
    wait_accuracy(&mut h);
    let rect = h.get_by_label("select coil 8").rect();
    let low = egui::pos2(rect.center().x, rect.bottom() - 2.0);
    h.hover_at(low);
    h.step();
    h.drag_at(low);
    h.step();
    h.drop_at(low);
    settle(&mut h);
    assert_eq!(h.state().ui_state.selected_coil, Some(7));
}

/// Presses the primary button at `from`, moves to `to` in `steps` frames, releases.
/// The app with coil `index` of preset b selected, seen from `view`.
fn app_looking_at(
    index: usize,
    view: emtsim::gui::view3d::PresetView,
) -> Harness<'static, WorkbenchApp> {
    use emtsim::gui::commands::AppCommand;
    let mut h = new_harness();
    wait_accuracy(&mut h);
    h.state_mut().push(AppCommand::SelectCoil(Some(index)));
    h.state_mut().push(AppCommand::SetView(view));
    settle(&mut h);
    h
}

#[test]
fn a_coil_dragged_in_the_3d_view_of_the_app_moves_in_the_layout_and_undo_restores_it() {
    // Coil 1 of preset b points straight up, at the camera of the top view: its body (not the
    // rotation handle) must take the press, without a GPU (the view's flat fallback).
    use emtsim::gui::view3d::PresetView;
    let mut h = app_looking_at(0, PresetView::Top);
    let before = h.state().doc.layout.coils[0].clone();
    let (from, right, ppm) = {
        let app = h.state();
        let p = app
            .view
            .camera
            .projector(app.view.last_rect().expect("the view was drawn"));
        let c = &app.scene().coils[0];
        let top = c.centre_m + c.axis * 0.5 * c.height_m;
        let from = p.project(top).unwrap().0;
        // The handle is off the body on screen.
        let knob = p
            .project(app.view.handle_position_m(app.scene()).unwrap())
            .unwrap()
            .0;
        assert!(
            (knob - from).length() > 15.0,
            "handle {knob:?} on the body {from:?}"
        );
        (from, app.view.camera.right(), p.points_per_metre_at(top))
    };
    mouse_drag(&mut h, from, from + egui::vec2(60.0, 0.0), 6);
    let app = h.state();
    let after = &app.doc.layout.coils[0];
    let moved = after.position - before.position;
    // 60 points to the right on the plane of the grabbed cap: 60 / (points per metre) metres
    // along the camera's right, depth kept (z is the depth in the top view).
    let expected = 60.0 / f64::from(ppm);
    let along = moved.dot(right.as_dvec3());
    assert!(
        (along - expected).abs() < 0.03 * expected,
        "moved {moved:?}, expected {expected} m"
    );
    assert!(moved.z.abs() < 2e-6, "{moved:?}");
    assert_eq!(
        (after.phi, after.theta),
        (before.phi, before.theta),
        "the press tilted the coil"
    );
    assert_eq!(app.ui_state.selected_coil, Some(0));
    // The whole drag is one undo step.
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    settle(&mut h);
    let back = &h.state().doc.layout.coils[0];
    assert_eq!(back.position, before.position);
    assert!(!h.state().history.can_undo());
}

#[test]
fn tilting_coil_8_with_its_handle_keeps_its_angles_continuous() {
    // Coil 8 of preset b is at φ = 140°, θ = 210°; the handle gives normalised angles
    // (about −40°, 150° for the same axis), which the app must bring back next to the coil's own.
    use emtsim::gui::view3d::PresetView;
    let mut h = app_looking_at(7, PresetView::Iso);
    let before = h.state().doc.layout.coils[7].clone();
    let knob = {
        let app = h.state();
        let p = app.view.camera.projector(app.view.last_rect().unwrap());
        p.project(app.view.handle_position_m(app.scene()).unwrap())
            .unwrap()
            .0
    };
    mouse_drag(&mut h, knob, knob + egui::vec2(12.0, -8.0), 4);
    let after = &h.state().doc.layout.coils[7];
    let axis_turn = after.axis().angle_between(before.axis()).to_degrees();
    assert!(axis_turn > 0.5, "the axis did not turn ({axis_turn}°)");
    // Continuous: each angle moved by no more than the axis turned (plus the φ stretch near
    // the pole, 1/sin θ = 2 at θ = 210°), not by 180° or 60°.
    let dphi = (after.phi - before.phi).to_degrees().abs();
    let dtheta = (after.theta - before.theta).to_degrees().abs();
    assert!(
        dtheta <= 1.05 * axis_turn,
        "θ jumped by {dtheta}° for a {axis_turn}° turn"
    );
    assert!(
        dphi <= 2.2 * axis_turn,
        "φ jumped by {dphi}° for a {axis_turn}° turn"
    );
    assert!(h.state().history.can_undo());
}

#[test]
fn switching_the_shown_measure_is_not_an_undo_step_and_runs_nothing() {
    use emtsim::gui::commands::AppCommand;
    use emtsim::gui::document::{ErrorMeasure, MapMode};
    use emtsim::gui::state::DisplaySettings;
    let mut h = new_harness();
    wait_accuracy(&mut h);
    let job = h.state().accuracy.shown_job;
    h.state_mut().push(AppCommand::SetDisplay(DisplaySettings {
        measure: ErrorMeasure::AxisAngle,
        map_mode: MapMode::Crlb,
    }));
    settle(&mut h);
    let app = h.state();
    assert_eq!(app.ui_state.display.measure, ErrorMeasure::AxisAngle);
    assert!(
        !app.history.can_undo(),
        "a display switch became an undo step"
    );
    assert_eq!(app.accuracy.shown_job, job);
    assert!(
        !app.accuracy.is_running(),
        "a display switch re-ran the sweep"
    );
    // The map legend follows at once.
    let legend = app.scene().legend.as_ref().unwrap();
    assert!(legend.title.contains("CRLB"), "{}", legend.title);
}

#[test]
fn the_kalman_export_is_the_cores_format_with_the_smoothed_track() {
    use emtsim::experiments::kalman_experiment::KALMAN_CSV_HEADER;
    use emtsim::gui::commands::AppCommand;
    use emtsim::gui::export::ExportKind;
    let dir = tempfile::tempdir().unwrap();
    let mut h = new_harness();
    wait_accuracy(&mut h);
    let path = dir.path().join("kalman.csv");
    // Before the run has finished there is no smoothed track: the export says so, writes nothing.
    h.state_mut()
        .push(AppCommand::ExportTo(ExportKind::KalmanCsv, path.clone()));
    settle(&mut h);
    assert!(!path.exists());
    assert!(h.state().current_message().is_some_and(|m| m.error));
    run_kalman(&mut h);
    let result = finished_kalman(&h);
    h.state_mut()
        .push(AppCommand::ExportTo(ExportKind::KalmanCsv, path.clone()));
    settle(&mut h);
    let text = std::fs::read_to_string(&path).expect("the Kalman CSV was written");
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), KALMAN_CSV_HEADER.join(","));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), result.samples.len());
    // The smoothed x (column 17) of the middle sample is the run's, to the last digit.
    let k = rows.len() / 2;
    assert_eq!(rows[k].len(), 31);
    let smoothed_x_mm: f64 = rows[k][16].parse().unwrap();
    let expected = result.samples[k].smoothed.unwrap().position.x * 1e3;
    assert_eq!(smoothed_x_mm, expected);
}

#[test]
fn the_smoothed_kalman_track_is_plotted_and_drawn_once_the_run_has_finished() {
    // The bug: the Kalman tab listed the smoothed RMS (and the export held the smoothed track),
    // yet neither its plots nor the 3D view showed the smoothed estimate.
    use emtsim::gui::plots::PlotTab;
    let mut h = new_harness();
    wait_accuracy(&mut h);
    h.state_mut()
        .push(emtsim::gui::commands::AppCommand::ShowTab(PlotTab::Kalman));
    settle(&mut h);
    assert!(h.state().runs.kalman.smoothed_track().is_empty());
    run_kalman(&mut h);
    settle(&mut h);
    let result = finished_kalman(&h);
    let track = h.state().runs.kalman.smoothed_track();
    assert_eq!(track.len(), result.samples.len());
    // The plotted errors give the RMS the core reports, which it computes on its own.
    let rms = (track.iter().map(|(_, _, e)| e * e).sum::<f64>() / track.len() as f64).sqrt();
    assert!(
        (rms - result.smoothed.position_rms_mm).abs() <= 1e-9 * rms,
        "{rms} against {}",
        result.smoothed.position_rms_mm
    );
    // Both plots carry a smoothed series in their legends (the errors plot's named with the
    // core's RMS), and the 3D view its path.
    assert_eq!(h.query_all_by_label("smoothed").count(), 1);
    h.get_by_label(&format!(
        "smoothed (RMS {:.2} mm)",
        result.smoothed.position_rms_mm
    ));
    h.get_by_label(&format!("raw (RMS {:.2} mm)", result.raw.position_rms_mm));
    let scene = h.state().scene();
    let path = scene
        .paths
        .iter()
        .find(|p| p.label == "smoothed")
        .expect("a smoothed path in the 3D view");
    assert_eq!(path.points_m.len(), track.len());
    let last = track.last().unwrap().1.position.as_vec3();
    assert_eq!(*path.points_m.last().unwrap(), last);
}

#[test]
fn the_kalman_tab_runs_the_filter_with_the_process_noise_it_is_given() {
    // The tab had no process noise: the workbench ran only the default filter, which the CLI's
    // `--process-accel-mm-s2` / `--process-accel-deg-s2` tune. The run with a looser filter
    // must be the core's run with that filter, to the bit.
    use emtsim::experiments::kalman_experiment::KalmanExperiment;
    let mut h = new_harness();
    wait_accuracy(&mut h);
    {
        let o = &mut h.state_mut().run_options.kalman;
        o.process_accel_mm_s2 = 5.0;
        o.process_accel_deg_s2 = Some(2.0);
    }
    run_kalman(&mut h);
    let gui = finished_kalman(&h);
    let config = h.state().run_options.kalman.config().unwrap();
    assert_eq!(config.process_accel_std.position_m_s2, 5e-3);
    assert_eq!(config.process_accel_std.angle_rad_s2, 2f64.to_radians());
    let core_run = |config| {
        let mut e =
            KalmanExperiment::new(&preset("b").unwrap(), NoiseModel::Dbw(-100.0), 1, config)
                .unwrap();
        while e.step().is_some() {}
        e.finish()
    };
    let core = core_run(config);
    assert_eq!(gui.config, core.config);
    assert_eq!(gui.filtered.position_rms_mm, core.filtered.position_rms_mm);
    // A looser filter follows the raw solves more: its filtered RMS lies between the default
    // filter's and the raw solves'.
    let default = core_run(Default::default());
    assert!(
        gui.filtered.position_rms_mm > default.filtered.position_rms_mm
            && gui.filtered.position_rms_mm < gui.raw.position_rms_mm,
        "filtered {} mm, default filter {} mm, raw {} mm",
        gui.filtered.position_rms_mm,
        default.filtered.position_rms_mm,
        gui.raw.position_rms_mm
    );
    // A value outside the valid range is refused with the field named.
    h.state_mut().run_options.kalman.process_accel_mm_s2 = -1.0;
    let e = h.state().run_options.kalman.config().unwrap_err();
    assert!(e.starts_with("process noise (position):"), "{e}");
}

#[test]
fn the_colour_legend_covers_no_corner_of_the_volume_at_the_start() {
    // Item 12 of issue 10: at the default camera the legend sits beside the volume, not over its
    // corner. The legend appears with the first accuracy, after the camera's first fit.
    let mut h = new_harness();
    wait_accuracy(&mut h);
    settle(&mut h);
    let app = h.state();
    let rect = app.view.last_rect().expect("the view was drawn");
    let legend = app.view.last_legend_rect().expect("the legend was drawn");
    let p = app.view.camera.projector(rect);
    let (lo, hi) = app.scene().volume_box_m.expect("the volume's box");
    for corner in emtsim::gui::view3d::box_corners(lo, hi) {
        let (pos, _) = p
            .project(corner)
            .expect("the corner is in front of the camera");
        assert!(
            rect.contains(pos) && !legend.expand(4.0).contains(pos),
            "corner {corner:?} at {pos:?}: view {rect:?}, legend {legend:?}"
        );
    }
}

#[test]
fn kalman_traces_of_an_earlier_layout_are_marked_and_faint() {
    // The bug: after a coil edit (or another preset) the 3D view drew the last Kalman run's
    // traces as if they were of the coils now shown, and the tab gave no sign.
    use emtsim::gui::scene::{PATH_COLORS, STALE_PATH_OPACITY};
    let mut h = new_harness();
    wait_accuracy(&mut h);
    run_kalman(&mut h);
    settle(&mut h);
    let labels = |h: &Harness<'static, WorkbenchApp>| -> Vec<(String, egui::Rgba)> {
        h.state()
            .scene()
            .paths
            .iter()
            .filter(|p| !p.label.is_empty())
            .map(|p| (p.label.clone(), p.color))
            .collect()
    };
    let fresh = labels(&h);
    assert_eq!(fresh.len(), 4, "{fresh:?}");
    assert_eq!(fresh[0].0, "true path");
    assert_eq!(fresh[3].0, "smoothed");
    assert_eq!(fresh[0].1, egui::Rgba::from(PATH_COLORS[0]));
    // Move coil 3 by 10 mm: the traces are now of an earlier layout.
    move_coil_x(&mut h, 2, 0.01);
    let stale = labels(&h);
    assert_eq!(stale[0].0, "true path (earlier layout)");
    assert_eq!(stale[3].0, "smoothed (earlier layout)");
    assert_eq!(
        stale[0].1,
        egui::Rgba::from(PATH_COLORS[0].gamma_multiply(STALE_PATH_OPACITY))
    );
    h.get_by_label("Kalman").click();
    settle(&mut h);
    h.get_by_label_contains("stale — these traces are of the layout");
    // Undo brings back the layout of the run: its traces are current again.
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    settle(&mut h);
    assert_eq!(labels(&h), fresh);
    assert!(
        h.query_by_label_contains("stale — these traces").is_none(),
        "the note stayed after undo"
    );
}

#[test]
fn the_help_lists_every_plot_tab() {
    // The help's list of tabs had fallen behind the panel (no Protocol tab).
    use emtsim::gui::plots::PlotTab;
    let mut h = new_harness();
    h.key_press(Key::F1);
    settle(&mut h);
    for tab in PlotTab::ALL {
        h.get_by_label_contains(&format!("{} ({})", tab.label(), tab.description()));
    }
}

#[test]
fn calibration_ghosts_of_an_earlier_layout_are_marked_faint_and_not_drawn_once_loaded() {
    // The bug: after a coil edit the calibration's ghost coils and error arrows stayed as if
    // they were of the coils shown (as the Kalman traces did), and once the calibrated layout
    // was loaded its ghost was drawn over its own coils.
    use emtsim::gui::commands::AppCommand;
    use emtsim::gui::plots::PlotTab;
    use emtsim::gui::run_events::ExperimentKind;
    use emtsim::gui::scene::{ERROR_ARROW_COLOR, GHOST_COLOR, STALE_PATH_OPACITY};
    let kind = ExperimentKind::Calibration;
    let mut h = new_harness();
    wait_accuracy(&mut h);
    {
        let o = &mut h.state_mut().run_options.calibration;
        o.samples = 50;
        o.scale = 10.0;
        // With noise the estimate ends off the truth, by enough for its arrows to be drawn.
        o.noise_dbw = Some(-80.0);
    }
    h.state_mut()
        .push(AppCommand::ShowTab(PlotTab::Calibration));
    run_to_end(&mut h, kind);
    settle(&mut h);
    let overlays = |h: &Harness<'static, WorkbenchApp>| {
        let scene = h.state().scene();
        let ghosts: Vec<egui::Rgba> = scene.ghost_coils.iter().map(|c| c.color).collect();
        let arrows: Vec<(String, egui::Rgba)> = scene
            .paths
            .iter()
            .filter(|p| p.label.starts_with("coil position error"))
            .map(|p| (p.label.clone(), p.color))
            .collect();
        (ghosts, arrows)
    };
    let (ghosts, arrows) = overlays(&h);
    let n = h.state().doc.layout.coils.len();
    assert_eq!(ghosts, vec![egui::Rgba::from(GHOST_COLOR); n]);
    assert_eq!(
        arrows,
        vec![(
            "coil position error ×20".to_string(),
            egui::Rgba::from(ERROR_ARROW_COLOR)
        )]
    );
    assert!(
        h.query_by_label_contains("stale — this calibration")
            .is_none()
    );
    // Move coil 3 by 10 mm: the calibration is of an earlier layout.
    move_coil_x(&mut h, 2, 0.01);
    let faint = |c: egui::Color32| egui::Rgba::from(c.gamma_multiply(STALE_PATH_OPACITY));
    let (ghosts, arrows) = overlays(&h);
    assert_eq!(ghosts, vec![faint(GHOST_COLOR); n]);
    assert_eq!(
        arrows,
        vec![(
            "coil position error ×20 (earlier layout)".to_string(),
            faint(ERROR_ARROW_COLOR)
        )]
    );
    h.get_by_label_contains("stale — this calibration is of the layout");
    // Undo: current again.
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    settle(&mut h);
    assert_eq!(overlays(&h).0, vec![egui::Rgba::from(GHOST_COLOR); n]);
    // Loading the calibrated layout: its records tell how it was found (not stale), and its
    // ghost is the layout shown, not drawn over its own coils.
    let calibrated = h
        .state()
        .runs
        .get(kind)
        .outcome
        .as_ref()
        .unwrap()
        .layout
        .clone();
    h.state_mut().push(AppCommand::LoadRunLayout(kind));
    settle(&mut h);
    assert_eq!(Some(&h.state().doc.layout), calibrated.as_ref());
    let (ghosts, arrows) = overlays(&h);
    assert!(
        ghosts.is_empty(),
        "{} ghosts over the loaded layout",
        ghosts.len()
    );
    assert!(
        arrows.iter().all(|(l, _)| !l.contains("earlier layout")),
        "{arrows:?}"
    );
    assert!(
        h.query_by_label_contains("stale — this calibration")
            .is_none()
    );
}

#[test]
fn the_calibration_tab_calibrates_the_layout_being_edited_not_preset_b() {
    // The bug: the tab always ran the paper's experiment on preset b, so with preset c (plus a
    // copper sphere) loaded, "Load calibrated layout" replaced it by b's coils.
    use emtsim::gui::commands::AppCommand;
    use emtsim::gui::run_events::ExperimentKind;
    use emtsim::sim::distorter::{Distorter, SphereDistorter};
    let kind = ExperimentKind::Calibration;
    let mut doc = Document::from_preset("c").unwrap();
    doc.layout
        .distorters
        .push(Distorter::Sphere(SphereDistorter {
            centre: glam::DVec3::new(0.0, 0.15, 0.2),
            radius_m: 0.02,
            conductivity_s_per_m: 5.8e7,
            relative_permeability: 1.0,
        }));
    let mut h = harness(WorkbenchApp::with_document(doc.clone(), None));
    wait_accuracy(&mut h);
    {
        let o = &mut h.state_mut().run_options.calibration;
        o.samples = 50;
        o.scale = 10.0;
        o.noise_dbw = None;
    }
    h.state_mut().push(AppCommand::ShowTab(
        emtsim::gui::plots::PlotTab::Calibration,
    ));
    run_to_end(&mut h, kind);
    settle(&mut h);
    let calibrated = h
        .state()
        .runs
        .get(kind)
        .outcome
        .as_ref()
        .and_then(|o| o.layout.clone())
        .expect("a calibrated layout");
    // Preset c's coils, each moved by its Table 2 row × 10 (noise-free: to 1e-6 mm), and c's
    // sphere kept.
    let t = emtsim::experiments::calibration::table2_shifts();
    for (i, (est, nominal)) in calibrated.coils.iter().zip(&doc.layout.coils).enumerate() {
        let want = nominal.position + glam::DVec3::new(t[i][0], t[i][1], t[i][2]) * 10.0;
        assert!(
            (est.position - want).length() < 1e-9,
            "coil {}: {:?} vs {want:?}",
            i + 1,
            est.position
        );
    }
    assert_eq!(calibrated.distorters, doc.layout.distorters);
    h.get_by_label_contains("calibration (paper section 2.2) of this layout");
    h.get_by_label_contains("metal and electronics are left out");
    // The optimiser's objectives leave the sphere out too, and its tab says so.
    h.state_mut().push(AppCommand::ShowTab(
        emtsim::gui::plots::PlotTab::Optimisation,
    ));
    settle(&mut h);
    h.get_by_label_contains("the layout's metal and electronics are left out");
}

#[test]
fn an_edited_presets_description_says_it_was_edited() {
    // The bug: after removing coils from preset b the panel still said "eight coils in the
    // z = 0 plane …" under a table of seven.
    let mut h = new_harness();
    wait_accuracy(&mut h);
    let description = preset("b").unwrap().description;
    h.get_by_label(&description);
    h.get_by_label("select coil 3").click();
    settle(&mut h);
    h.get_by_label("Remove").click();
    settle(&mut h);
    assert_eq!(h.state().doc.layout.coils.len(), 7);
    h.get_by_label(&format!("edited from {description}"));
    // Undo: the preset as it is, described as it is.
    h.key_press_modifiers(Modifiers::COMMAND, Key::Z);
    settle(&mut h);
    assert_eq!(h.state().doc.layout, preset("b").unwrap());
    h.get_by_label(&description);
}
