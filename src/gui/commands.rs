//! Everything the UI can ask for, as data. Widgets only draw and push [`AppCommand`]s; the app
//! applies them in one place ([`super::app::WorkbenchApp::apply`]), which also records undo steps.

use super::document::{LayoutOrigin, Settings};
use super::export::ExportKind;
use super::file_dialog::FilePurpose;
use super::history::MergeKey;
use super::plots::PlotTab;
use super::run_events::ExperimentKind;
use super::state::DisplaySettings;
use super::view3d::PresetView;
use crate::sim::{Layout, TransmitterCoil};
use glam::DVec3;
use std::path::PathBuf;

/// A request from the UI.
#[derive(Clone, Debug)]
pub enum AppCommand {
    /// Replace coil `index` (an edit in the table or a drag in the 3D view). Edits with the same
    /// open merge key are one undo step.
    EditCoil {
        /// Coil (0-based).
        index: usize,
        /// The new coil.
        coil: TransmitterCoil,
        /// Merge key of a continuous edit.
        merge: Option<MergeKey>,
    },
    /// Replace the whole layout (transmitter, sensor and frequency edits).
    EditLayout {
        /// The new layout.
        layout: Box<Layout>,
        /// Merge key of a continuous edit.
        merge: Option<MergeKey>,
    },
    /// Add a coil at a free place.
    AddCoil,
    /// Duplicate coil `index`, offset to a free place.
    DuplicateCoil(usize),
    /// Remove coil `index`.
    RemoveCoil(usize),
    /// Replace the settings (noise, seed, test volume).
    EditSettings {
        /// The new settings.
        settings: Box<Settings>,
        /// Merge key of a continuous edit.
        merge: Option<MergeKey>,
    },
    /// Load preset `a`…`h`.
    LoadPreset(String),
    /// Load a layout (from a file or an experiment).
    LoadLayout {
        /// The layout.
        layout: Box<Layout>,
        /// Where it came from.
        origin: LayoutOrigin,
    },
    /// A coil drag in the 3D view with this merge key is in progress (one undo step until
    /// [`AppCommand::EndEdit`]).
    BeginViewDrag(MergeKey),
    /// End the continuous edit (a 3D drag finished): the next edit is a new undo step.
    EndEdit,
    /// Undo the last edit.
    Undo,
    /// Redo the last undone edit.
    Redo,
    /// Select a coil (or none).
    SelectCoil(Option<usize>),
    /// Show a plot tab.
    ShowTab(PlotTab),
    /// Show another error measure or map mode (a view setting: no undo step, no new run).
    SetDisplay(DisplaySettings),
    /// Ask for a file (native dialog or typed path).
    ChooseFile(FilePurpose),
    /// Open the typed-path dialog directly.
    ChooseFileTyped(FilePurpose),
    /// A file was chosen.
    FileChosen(FilePurpose, PathBuf),
    /// Export straight to a path (no dialog; used by scripts and tests).
    ExportTo(ExportKind, PathBuf),
    /// Start a long run with the options set in its tab.
    StartRun(ExperimentKind),
    /// Cancel a long run.
    CancelRun(ExperimentKind),
    /// Cancel the running accuracy sweep.
    CancelAccuracy,
    /// Load the layout a finished run produced.
    LoadRunLayout(ExperimentKind),
    /// Show the optimisation candidate's accuracy on the map (or the document's again).
    ShowCandidateMap(bool),
    /// Show or hide the help window.
    ShowHelp(bool),
    /// Set a preset camera view.
    SetView(PresetView),
    /// Fit the camera to the scene.
    ResetView,
    /// Open the *Transmitter and sensor* section of the layout panel (field models, 6-DOF coils).
    OpenTransmitterSection,
    /// Start the virtual tracker (Run ▸ Stream) with the stream settings.
    StartStream,
    /// Stop the virtual tracker.
    StopStream,
    /// Set the stream's port, rate and device name (a view setting: no undo step).
    SetStreamSettings(super::stream_control::StreamSettings),
}

/// Where to put a new coil near `near`: the first of a ring of candidate places 40 mm apart (the
/// pitch of the paper's planar layouts) that keeps at least `2·L_min` (eq. 11) to every coil.
pub fn free_spot(layout: &Layout, near: DVec3, min_gap_m: f64) -> DVec3 {
    let step = 0.040_f64.max(min_gap_m);
    let free = |p: DVec3| {
        layout
            .coils
            .iter()
            .all(|c| c.position.distance(p) >= min_gap_m)
    };
    for ring in 1..=20 {
        let r = step * ring as f64;
        let n = 8 * ring;
        for k in 0..n {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            let p = near + DVec3::new(r * a.cos(), r * a.sin(), 0.0);
            if free(p) {
                return p;
            }
        }
    }
    near + DVec3::new(step * 21.0, 0.0, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::presets::preset;

    #[test]
    fn free_spot_keeps_the_gap_to_every_coil() {
        let layout = preset("b").unwrap();
        let c = &layout.coils[3];
        let gap = 2.0 * c.min_spacing_m();
        let p = free_spot(&layout, c.position, gap);
        for other in &layout.coils {
            assert!(
                other.position.distance(p) >= gap - 1e-12,
                "{p:?} too close to {:?}",
                other.position
            );
        }
        assert!(p.distance(c.position) < 0.2);
    }
}
