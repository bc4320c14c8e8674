//! What the panels read: a read-only view of the workbench's state for one frame. Panels draw
//! from it (and from their own state, passed beside it) and push [`super::commands::AppCommand`]s;
//! only [`super::app::WorkbenchApp::apply`] changes the state. The panels therefore do not know
//! the app, and `app` is the only module that imports them.

use super::accuracy_view::AccuracyState;
use super::document::Document;
use super::history::History;
use super::run_state::Runs;
use super::state::{Message, UiState};

/// The state a panel may read this frame.
#[derive(Clone, Copy)]
pub struct PanelContext<'a> {
    /// The layout and settings.
    pub doc: &'a Document,
    /// Undo / redo (whether there is something to undo).
    pub history: &'a History,
    /// The live accuracy.
    pub accuracy: &'a AccuracyState,
    /// The accuracy the 3D view's map shows: the optimisation candidate's while it is shown
    /// ([`super::candidate_map`]), else `accuracy`.
    pub map_accuracy: &'a AccuracyState,
    /// The long runs.
    pub runs: &'a Runs,
    /// Selection, display settings, messages (the plots' own state is passed to them apart).
    pub ui_state: &'a UiState,
    /// Whether the 3D view draws with a GPU.
    pub gpu_available: bool,
    /// The virtual tracker (Run ▸ Stream).
    pub stream: &'a super::stream_control::StreamControl,
}

impl PanelContext<'_> {
    /// The status message to show now, if it is recent (errors stay).
    pub fn current_message(&self) -> Option<&Message> {
        self.ui_state.current_message()
    }
}
