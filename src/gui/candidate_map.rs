//! The map of the optimisation's candidate (issue 10, item 10): while an optimisation runs (or its
//! tab is open) and the user asks for it, the 3D view's grid points show the accuracy of the best
//! layout so far — the layout the ghost coils show — instead of the document's.
//!
//! The candidate's accuracy is computed by a worker of its own ([`Worker`], started on first use),
//! with the document's test volume, noise and seed, so that the two maps compare like with like
//! and the live accuracy of the document is never coalesced away by a candidate request. A new
//! request goes out whenever the best layout changed; the worker keeps only the newest pending
//! one; a change of the document's settings asks again. The UI thread computes nothing.

use super::accuracy_view::AccuracyState;
use super::document::Settings;
use super::plots::PlotTab;
use super::run_events::ExperimentKind;
use super::run_state::Runs;
use super::state::UiState;
use super::worker::{Response, Worker};
use crate::sim::Layout;

/// The candidate's accuracy and the worker that computes it.
#[derive(Default)]
pub struct CandidateMap {
    worker: Option<Worker>,
    /// The candidate's accuracy, as the live accuracy's state (newest result shown, older ones
    /// dropped).
    pub accuracy: AccuracyState,
    /// The layout and settings of the newest request.
    requested: Option<(Layout, Settings)>,
}

/// The layout whose accuracy the map should show instead of the document's: the optimiser's best
/// so far, when the user asked for it ([`UiState::candidate_map`]) and the ghost coils are shown
/// (the run computes or the Optimise tab is open).
pub fn candidate_layout<'a>(runs: &'a Runs, ui_state: &UiState) -> Option<&'a Layout> {
    let st = runs.get(ExperimentKind::Optimisation);
    if !ui_state.candidate_map || !(st.is_running() || ui_state.plots.tab == PlotTab::Optimisation)
    {
        return None;
    }
    st.ghost.as_ref()
}

impl CandidateMap {
    /// Takes the results that arrived, and asks for the accuracy of `candidate` when it is not
    /// the layout last asked for. Never blocks.
    pub fn update(
        &mut self,
        candidate: Option<&Layout>,
        settings: &Settings,
        ctx: Option<&egui::Context>,
    ) {
        if let Some(w) = &self.worker {
            for r in w.poll() {
                match r {
                    Response::AccuracyProgress { job, done, total } => {
                        if Some(job) == self.accuracy.requested {
                            self.accuracy.progress = Some((done, total));
                        }
                    }
                    Response::Accuracy { job, outcome } => {
                        self.accuracy.receive(job, outcome);
                    }
                    Response::Experiment { .. } => {}
                }
            }
        }
        let Some(layout) = candidate else { return };
        if self
            .requested
            .as_ref()
            .is_some_and(|(l, s)| l == layout && s == settings)
        {
            return;
        }
        self.requested = Some((layout.clone(), settings.clone()));
        let blocked = layout
            .validate()
            .map_err(|e| e.to_string())
            .and_then(|_| settings.validate())
            .and_then(|_| settings.test_volume());
        match blocked {
            Ok(volume) => {
                let w = self.worker.get_or_insert_with(Worker::new);
                if let Some(ctx) = ctx {
                    w.set_context(ctx);
                }
                let job =
                    w.request_accuracy(layout.clone(), volume, settings.noise(), settings.seed);
                self.accuracy.requested(job);
            }
            Err(e) => self.accuracy.blocked = Some(e),
        }
    }

    /// The state to show on the map when `candidate` is set and a result of the candidate has
    /// arrived.
    pub fn shown(&self, candidate: Option<&Layout>) -> Option<&AccuracyState> {
        candidate?;
        self.accuracy.shown.as_ref().map(|_| &self.accuracy)
    }

    /// True while a request for the candidate is being computed.
    pub fn is_running(&self) -> bool {
        self.accuracy.is_running()
    }
}

/// The legend title of the candidate's map: "best so far: " before the measure's caption.
pub fn candidate_legend_title(caption: &str) -> String {
    format!("best layout so far: {caption}")
}

/// The accuracy the map shows: the candidate's when [`candidate_layout`] is set and its result
/// has arrived, else the document's `live` one.
pub fn map_accuracy<'a>(
    live: &'a AccuracyState,
    candidate: &'a CandidateMap,
    runs: &Runs,
    ui_state: &UiState,
) -> &'a AccuracyState {
    candidate
        .shown(candidate_layout(runs, ui_state))
        .unwrap_or(live)
}
