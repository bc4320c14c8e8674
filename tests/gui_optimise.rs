//! The workbench's Optimise tab driven through the whole app with egui_kittest (no GPU): the
//! held-out figures shown live and at the end (issue 14), the map of the candidate's accuracy and
//! loading the result as an undoable edit (issue 10, item 10). Waits on the worker are bounded
//! loops of `step()` and a short sleep; no timing is asserted.

#![cfg(feature = "gui")]

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use emtsim::experiments::Objective;
use emtsim::experiments::layout_objective::{held_out, held_out_seeds};
use emtsim::gui::WorkbenchApp;
use emtsim::gui::commands::AppCommand;
use emtsim::gui::document::Document;
use emtsim::gui::held_out_live::HeldOutFigures;
use emtsim::gui::plots::PlotTab;
use emtsim::gui::run_events::ExperimentKind;
use emtsim::gui::run_options::ObjectiveChoice;
use emtsim::sim::presets::preset;
use emtsim::sim::{AccuracySweep, NoiseModel, TestVolume};
use std::time::Duration;

const OPT: ExperimentKind = ExperimentKind::Optimisation;

fn new_harness() -> Harness<'static, WorkbenchApp> {
    Harness::builder()
        .with_size([1560.0, 960.0])
        .with_max_steps(10_000)
        .build_ui_state(
            |ui, app: &mut WorkbenchApp| app.workbench_ui(ui),
            WorkbenchApp::with_document(Document::default(), None),
        )
}

/// Steps until `done(app)` (at most `seconds`), calling `each` after every step.
fn step_until(
    h: &mut Harness<'static, WorkbenchApp>,
    seconds: f64,
    mut each: impl FnMut(&WorkbenchApp),
    done: impl Fn(&WorkbenchApp) -> bool,
) {
    let steps = (seconds / 0.02) as usize;
    for _ in 0..steps {
        h.step();
        each(h.state());
        if done(h.state()) {
            h.step();
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the workbench did not get there within {seconds} s");
}

fn accuracy_shown(app: &WorkbenchApp) -> bool {
    app.accuracy.shown.is_some() && !app.accuracy.is_running()
}

fn run_finished(app: &WorkbenchApp) -> bool {
    let st = app.runs.get(OPT);
    !st.is_running() && st.outcome.is_some()
}

#[test]
fn an_f2_run_shows_its_held_out_figures_live_and_at_the_end_and_loading_it_is_one_undo_step() {
    let mut h = new_harness();
    step_until(&mut h, 30.0, |_| {}, accuracy_shown);
    {
        let o = &mut h.state_mut().run_options.optimisation;
        o.set_objective(ObjectiveChoice::MinRmse);
        o.max_evals = 300;
    }
    h.state_mut()
        .push(AppCommand::ShowTab(PlotTab::Optimisation));
    h.state_mut().push(AppCommand::StartRun(OPT));
    let mut live = 0;
    step_until(
        &mut h,
        120.0,
        |app| {
            let st = app.runs.get(OPT);
            if st.is_running() && st.optimisation_points.iter().any(|p| p.held_out.is_some()) {
                live += 1;
            }
        },
        run_finished,
    );
    assert!(
        live > 0,
        "no held-out figure arrived while the run computed"
    );
    let app = h.state();
    let st = app.runs.get(OPT);
    let outcome = st.outcome.as_ref().unwrap();
    let best = outcome.layout.clone().unwrap();
    // Every step carried the figures of its best layout; the last ones are the core's held-out
    // F2 of the result, computed here independently of the workbench.
    assert!(st.optimisation_points.iter().all(|p| p.held_out.is_some()));
    let last = st.optimisation_points.last().unwrap();
    let core = held_out(
        &best,
        Objective::MinRmse,
        NoiseModel::Dbw(-100.0),
        &held_out_seeds(1),
    )
    .unwrap();
    let expected = HeldOutFigures::from_core(Objective::MinRmse, &core);
    assert_eq!(last.held_out, Some(expected));
    assert!(expected.min <= expected.mean && expected.mean <= expected.max);
    // At the end: the figures beside the best value, in the tab's table and line.
    let fig = |name: &str| {
        outcome
            .figures
            .iter()
            .find(|(n, _)| n.starts_with(name))
            .map(|(_, v)| v.clone())
            .unwrap_or_else(|| panic!("no figure '{name}' in {:?}", outcome.figures))
    };
    assert_eq!(
        fig("held-out mean, seeds 2–6"),
        format!("{:.6}", expected.mean)
    );
    assert_eq!(
        fig("held-out min … max"),
        format!("{:.6} … {:.6}", expected.min, expected.max)
    );
    let line = emtsim::gui::plots::best_and_held_out_text(last);
    assert!(line.contains(&format!("held-out mean {:.6}", expected.mean)));
    assert!(
        h.query_by_label(&line).is_some(),
        "the tab does not show '{line}'"
    );
    // Loading the result is an edit of its own: undo gives preset b back.
    let before = h.state().doc.layout.clone();
    assert_eq!(before, preset("b").unwrap());
    h.state_mut().push(AppCommand::LoadRunLayout(OPT));
    h.step();
    assert_eq!(h.state().doc.layout, best);
    assert_ne!(
        best, before,
        "the optimiser found no better layout in 300 evaluations"
    );
    h.state_mut().push(AppCommand::Undo);
    h.step();
    assert_eq!(h.state().doc.layout, before);
    h.state_mut().push(AppCommand::Redo);
    h.step();
    assert_eq!(h.state().doc.layout, best);
}

#[test]
fn the_map_shows_the_candidates_accuracy_computed_on_the_worker_and_back_the_documents() {
    let mut h = new_harness();
    step_until(&mut h, 30.0, |_| {}, accuracy_shown);
    let doc_summary = h.state().accuracy.shown.as_ref().unwrap().sweep.summary;
    {
        let o = &mut h.state_mut().run_options.optimisation;
        o.set_objective(ObjectiveChoice::ExpectedRmse);
        o.max_evals = 400;
    }
    h.state_mut()
        .push(AppCommand::ShowTab(PlotTab::Optimisation));
    h.state_mut().push(AppCommand::ShowCandidateMap(true));
    h.state_mut().push(AppCommand::StartRun(OPT));
    // Until the run ends and the candidate's map is that of its final best layout.
    step_until(
        &mut h,
        120.0,
        |_| {},
        |app| {
            let ghost = app.runs.get(OPT).ghost.as_ref();
            run_finished(app)
                && !app.candidate.is_running()
                && app
                    .candidate
                    .accuracy
                    .shown
                    .as_ref()
                    .is_some_and(|r| Some(&r.request.layout) == ghost)
        },
    );
    let app = h.state();
    // A CRLB objective is the same on every seed: no held-out figures of its own, but its
    // Monte-Carlo counterpart measured on the held-out seeds.
    let st = app.runs.get(OPT);
    assert!(st.optimisation_points.iter().all(|p| p.held_out.is_none()));
    let names: Vec<&str> = st
        .outcome
        .as_ref()
        .unwrap()
        .figures
        .iter()
        .map(|(n, _)| n.as_str())
        .collect();
    assert!(
        !names.iter().any(|n| n.starts_with("held-out mean, seeds")),
        "{names:?}"
    );
    assert!(
        names
            .iter()
            .any(|n| n.starts_with("held-out ") && n.contains(" mean (")),
        "{names:?}"
    );
    let ghost = app.runs.get(OPT).ghost.clone().unwrap();
    assert_ne!(ghost, app.doc.layout, "the optimiser did not move any coil");
    let shown = app.candidate.accuracy.shown.clone().unwrap();
    // The core's sweep of the candidate with the document's volume, noise and seed.
    let truth = AccuracySweep::new(&ghost, TestVolume::paper(), NoiseModel::Dbw(-100.0), 1)
        .unwrap()
        .run()
        .unwrap()
        .summary;
    assert_eq!(shown.sweep.summary, truth);
    assert_ne!(truth, doc_summary);
    // The map (scene and legend) is the candidate's, the plots' accuracy still the document's.
    let cx = app.panel_context();
    assert!(std::ptr::eq(cx.map_accuracy, &app.candidate.accuracy));
    assert_eq!(
        cx.accuracy.shown.as_ref().unwrap().sweep.summary,
        doc_summary
    );
    let legend = app.scene().legend.clone().unwrap();
    assert!(
        legend.title.starts_with("best layout so far"),
        "{}",
        legend.title
    );
    let p95 = truth.position_mm.p95 as f32;
    assert!(
        (legend.max - p95).abs() <= 1e-6 * p95,
        "legend max {} vs the candidate's p95 {p95}",
        legend.max
    );
    // Switched off, the map is the document's again.
    h.state_mut().push(AppCommand::ShowCandidateMap(false));
    h.step();
    let app = h.state();
    assert!(std::ptr::eq(
        app.panel_context().map_accuracy,
        &app.accuracy
    ));
    let legend = app.scene().legend.clone().unwrap();
    assert!(!legend.title.starts_with("best layout so far"));
    let p95 = doc_summary.position_mm.p95 as f32;
    assert!((legend.max - p95).abs() <= 1e-6 * p95);
}

#[test]
fn a_deterministic_objective_shows_no_held_out_figures() {
    // The bug: F1 (no noise in it) was shown with "held-out mean, seeds 2–6" and min … max rows
    // and two held-out lines in the plot, all equal to the best value, as if noise had been drawn.
    let mut h = new_harness();
    step_until(&mut h, 30.0, |_| {}, accuracy_shown);
    {
        let o = &mut h.state_mut().run_options.optimisation;
        o.set_objective(ObjectiveChoice::MaxVoltage);
        o.max_evals = 200;
    }
    h.state_mut()
        .push(AppCommand::ShowTab(PlotTab::Optimisation));
    h.state_mut().push(AppCommand::StartRun(OPT));
    step_until(&mut h, 120.0, |_| {}, run_finished);
    let st = h.state().runs.get(OPT);
    assert!(!st.optimisation_points.is_empty());
    assert!(st.optimisation_points.iter().all(|p| p.held_out.is_none()));
    let outcome = st.outcome.as_ref().unwrap();
    assert!(
        outcome.figures.iter().all(|(n, _)| !n.contains("held-out")),
        "{:?}",
        outcome.figures
    );
    assert!(!outcome.text.contains("held-out"), "{}", outcome.text);
    // The best value the tab shows is the core's F1 of the best layout, evaluated here.
    let best = outcome.layout.clone().unwrap();
    let f1 =
        emtsim::experiments::layout_objective::evaluate_objective(&best, Objective::MaxVoltage, 1)
            .unwrap();
    let last = st.optimisation_points.last().unwrap();
    assert!(
        (last.best_value - f1).abs() <= 1e-12 * f1,
        "{} against {f1}",
        last.best_value
    );
    assert!(h.query_by_label_contains("held-out").is_none());
}
