//! The state types of the workbench that sit below the app: the widget state, the preferences
//! kept between runs, status messages and what is displayed. Panels read them; only the app
//! changes them, by applying commands.

use super::document::PersistedDocument;
use super::file_dialog::DialogMode;
use super::plots::{PlotTab, PlotsState};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Which error the map, the plots and the table show.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ErrorMeasure {
    /// `|x_est − x_true|` (eq. 7), mm.
    #[default]
    Position,
    /// Angle between the true and the estimated sensor axis, degrees.
    AxisAngle,
    /// `|Δφ| + |Δθ|` after normalising both poses (eq. 8), degrees.
    PhiThetaSum,
    /// A 6-DOF sensor's rotation angle error, of `R_est R_trueᵀ`, degrees.
    Rotation,
    /// A 6-DOF sensor's |roll error| about its mean coil axis, degrees.
    Roll,
}

impl ErrorMeasure {
    /// The measures of a 5-DOF sensor, in the order of the selector.
    pub const ALL: [ErrorMeasure; 3] = [
        ErrorMeasure::Position,
        ErrorMeasure::AxisAngle,
        ErrorMeasure::PhiThetaSum,
    ];

    /// The measures of a 6-DOF sensor, in the order of the selector.
    pub const ALL_6DOF: [ErrorMeasure; 3] = [
        ErrorMeasure::Position,
        ErrorMeasure::Rotation,
        ErrorMeasure::Roll,
    ];

    /// The measures of the selector for a 6-DOF sensor or not.
    pub fn all_for(six_dof: bool) -> [ErrorMeasure; 3] {
        if six_dof { Self::ALL_6DOF } else { Self::ALL }
    }

    /// The measure shown for this choice where the values are a 6-DOF sensor's (`six_dof`) or a
    /// 5-DOF one's: the choice kept between layouts, each orientation measure standing for its
    /// counterpart of the other sensor (the axis angle for the rotation angle, eq. 8 for the
    /// roll), so that switching the sensor never leaves the map without values.
    pub fn for_sensor(self, six_dof: bool) -> Self {
        match (self, six_dof) {
            (ErrorMeasure::AxisAngle, true) => ErrorMeasure::Rotation,
            (ErrorMeasure::PhiThetaSum, true) => ErrorMeasure::Roll,
            (ErrorMeasure::Rotation, false) => ErrorMeasure::AxisAngle,
            (ErrorMeasure::Roll, false) => ErrorMeasure::PhiThetaSum,
            (m, _) => m,
        }
    }

    /// The label of the selector.
    pub fn label(self) -> &'static str {
        match self {
            ErrorMeasure::Position => "position error (mm)",
            ErrorMeasure::AxisAngle => "axis angle error (°)",
            ErrorMeasure::PhiThetaSum => "|Δφ|+|Δθ| (°)",
            ErrorMeasure::Rotation => "rotation angle error (°)",
            ErrorMeasure::Roll => "|roll| error (°)",
        }
    }

    /// The unit shown beside values.
    pub fn unit(self) -> &'static str {
        match self {
            ErrorMeasure::Position => "mm",
            _ => "°",
        }
    }

    /// True for the orientation measures.
    pub fn is_orientation(self) -> bool {
        self != ErrorMeasure::Position
    }
}

/// What the grid points of the 3D view and the slice map show.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum MapMode {
    /// The error of the noisy solves (Monte-Carlo, one noise draw per pose).
    #[default]
    MonteCarlo,
    /// The Cramér–Rao lower bound of the standard deviation at each pose (instant).
    Crlb,
    /// The error with the layout's distorters minus the error without (same noise draw), with
    /// the distortion flag ringed (`gui::distortion_map`).
    Distortion,
    /// What the dipole model costs: noise-free voltages of the layout's own field models solved
    /// with the dipole model (the core's model-mismatch experiment), per pose.
    ModelError,
}

impl MapMode {
    /// The label of the selector.
    pub fn label(self) -> &'static str {
        match self {
            MapMode::MonteCarlo => "Monte-Carlo error",
            MapMode::Crlb => "CRLB (std. dev.)",
            MapMode::Distortion => "distortion (metal)",
            MapMode::ModelError => "model error (dipole)",
        }
    }

    /// Whether the mode's values are signed (the distortion map's error with metal minus
    /// without is negative where the metal happened to pull a noisy solve towards the truth):
    /// such a map is coloured on a scale symmetric about 0.
    pub fn is_signed(self) -> bool {
        matches!(self, MapMode::Distortion)
    }
}

/// What the map, the histograms and the slice show: a view setting, not part of the document
/// (changing it is not an undo step and does not re-run the accuracy).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(default)]
pub struct DisplaySettings {
    /// The error measure shown.
    pub measure: ErrorMeasure,
    /// Monte-Carlo error or CRLB on the map.
    pub map_mode: MapMode,
}

/// Widget preferences kept between runs.
#[derive(Clone, Debug, Serialize, Deserialize, Default)]
#[serde(default)]
pub struct UiPrefs {
    /// The plot tab shown.
    pub tab: PlotTab,
    /// z layer of the slice map.
    pub slice_layer: usize,
    /// Native dialog or typed paths.
    pub dialog_mode: DialogMode,
    /// What is shown (measure, map mode).
    pub display: DisplaySettings,
}

/// What eframe stores.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SavedState {
    /// The document.
    pub document: PersistedDocument,
    /// Widget preferences.
    pub prefs: UiPrefs,
}

/// A line for the status bar.
#[derive(Clone, Debug)]
pub struct Message {
    /// The text.
    pub text: String,
    /// True for errors.
    pub error: bool,
    /// When it was posted.
    pub at: Instant,
}

/// Per-frame widget state (not saved, except through [`UiPrefs`]).
#[derive(Default)]
pub struct UiState {
    /// The coil selected in the table and the view.
    pub selected_coil: Option<usize>,
    /// The help window is open.
    pub show_help: bool,
    /// The plots panel state (tab, slice layer, plot rectangles).
    pub plots: PlotsState,
    /// The last status message.
    pub message: Option<Message>,
    /// Frames drawn.
    pub frames: u64,
    /// The merge key of a coil drag in the 3D view, until the drag ends.
    pub view_drag: Option<super::history::MergeKey>,
    /// What is shown (measure, map mode).
    pub display: DisplaySettings,
    /// Open the *Transmitter and sensor* section at the next frame (then cleared).
    pub open_transmitter_section: bool,
    /// The map shows the optimisation candidate's accuracy while the Optimise tab is open or the
    /// run computes (`candidate_map`); not saved.
    pub candidate_map: bool,
}

/// How long a message stays in the status bar, seconds (errors stay until the next message).
pub const MESSAGE_SECONDS: f64 = 8.0;

impl UiState {
    /// The message to show now, if it is recent (errors stay).
    pub fn current_message(&self) -> Option<&Message> {
        self.message
            .as_ref()
            .filter(|m| m.error || m.at.elapsed().as_secs_f64() < MESSAGE_SECONDS)
    }
}
