//! The long runs the workbench starts (calibration, Kalman filtering, layout optimisation), as the
//! worker sees them: something that advances one step per call.
//!
//! Each run wraps a core type from `crate::experiments` (the GUI computes nothing itself) and turns
//! its per-step record into a [`StepUpdate`] for the plots.

use crate::experiments::calibration::CalibrationRecord;
use crate::experiments::kalman_experiment::KalmanResult;
use crate::sim::{Layout, Pose};

/// Which long run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ExperimentKind {
    /// Calibration of the transmitter pose errors (paper section 2.2).
    Calibration,
    /// Kalman filtering of a tracked path (section 4.3).
    Kalman,
    /// Layout optimisation by pattern search (section 3.3).
    Optimisation,
    /// The standard accuracy protocol (Hummel et al. 2005).
    Protocol,
}

impl ExperimentKind {
    /// All kinds.
    pub const ALL: [ExperimentKind; 4] = [
        ExperimentKind::Calibration,
        ExperimentKind::Kalman,
        ExperimentKind::Optimisation,
        ExperimentKind::Protocol,
    ];

    /// The name in buttons and titles.
    pub fn title(self) -> &'static str {
        match self {
            ExperimentKind::Calibration => "calibration",
            ExperimentKind::Kalman => "Kalman filter",
            ExperimentKind::Optimisation => "optimisation",
            ExperimentKind::Protocol => "accuracy protocol",
        }
    }

    /// A short name.
    pub fn label(self) -> &'static str {
        match self {
            ExperimentKind::Calibration => "calibration",
            ExperimentKind::Kalman => "Kalman",
            ExperimentKind::Optimisation => "optimisation",
            ExperimentKind::Protocol => "protocol",
        }
    }
}

/// One sample of the Kalman run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KalmanPoint {
    /// Time, s.
    pub t_s: f64,
    /// The true pose.
    pub truth: Pose,
    /// The raw (solved) pose.
    pub raw: Pose,
    /// The filtered pose.
    pub filtered: Pose,
    /// Position error of the raw pose (the core's `PoseErrors`), mm.
    pub raw_error_mm: f64,
    /// Position error of the filtered pose, mm.
    pub filtered_error_mm: f64,
    /// A 6-DOF sensor's errors of the raw and the filtered pose (position, rotation angle,
    /// signed roll); `None` for one coil.
    pub errors6: Option<[crate::sim::pose6::Pose6Errors; 2]>,
    /// A 6-DOF sensor's true rotation `world_from_sensor` (the roll included, which `truth`,
    /// the mean coil axis's direction, leaves out); `None` for one coil.
    pub truth_rotation: Option<glam::DQuat>,
}

/// One iteration of the optimiser.
#[derive(Clone, Debug, PartialEq)]
pub struct OptimisationPoint {
    /// Iteration.
    pub iteration: usize,
    /// Objective evaluations so far.
    pub evaluations: usize,
    /// The best objective value so far (display units of the objective).
    pub best_value: f64,
    /// Mesh size of the pattern search.
    pub mesh: f64,
    /// The best layout's objective under the 5 held-out seeds (computed on the worker when the
    /// best layout changed), display units; `None` for an objective that is the same on every
    /// seed (F1, the CRLB forms).
    pub held_out: Option<super::held_out_live::HeldOutFigures>,
}

/// What one step produced.
#[derive(Clone, Debug, PartialEq)]
pub enum StepData {
    /// A calibration iteration.
    Calibration(CalibrationRecord),
    /// A Kalman sample.
    Kalman(KalmanPoint),
    /// An optimiser iteration.
    Optimisation(OptimisationPoint),
    /// A protocol step (a grid position or a rotation orientation measured): steps done.
    Protocol(usize),
}

/// Progress after one step.
#[derive(Clone, Debug, PartialEq)]
pub struct StepUpdate {
    /// Fraction done (0..=1) when known.
    pub fraction: Option<f32>,
    /// One line for the status bar.
    pub text: String,
    /// The step's record.
    pub data: StepData,
    /// The layout the run holds now, shown as ghost coils in the 3D view: the calibration's
    /// current estimate, the optimiser's best layout so far.
    pub ghost: Option<Layout>,
    /// The layout the ghost should reach, where the run knows it (the calibration's true
    /// layout): the 3D view draws each coil's remaining error as an arrow towards it.
    pub target: Option<Layout>,
}

/// The end of a run.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    /// One line summarising it.
    pub text: String,
    /// A layout the user can load (calibrated or optimised).
    pub layout: Option<Layout>,
    /// Named figures of the result, formatted in display units (e.g. RMS before/after).
    pub figures: Vec<(String, String)>,
    /// The finished Kalman run (with the smoothed track), for the core's CSV writer.
    pub kalman: Option<Box<KalmanResult>>,
    /// The finished Kalman run of a 6-DOF sensor (with the smoothed track), for the core's
    /// 6-DOF CSV writer.
    pub kalman6: Option<Box<crate::experiments::kalman6_experiment::Kalman6Result>>,
    /// The finished accuracy protocol, for its tab's figures and plots.
    pub protocol: Option<Box<crate::experiments::accuracy_protocol::ProtocolResult>>,
}

/// Events of a run, in order: progress after each step, then exactly one of finished, failed or
/// cancelled.
// A few events a second cross the channel; boxing the large variants would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum ExperimentEvent {
    /// A step was taken.
    Progress(StepUpdate),
    /// The run finished.
    Finished(RunOutcome),
    /// The run failed.
    Failed(String),
    /// The run stopped because it was cancelled, with what it had found so far (the optimiser's
    /// best layout).
    Cancelled(Option<RunOutcome>),
}

/// A run the worker can drive one step at a time.
pub trait ExperimentRun: Send {
    /// Takes one step.
    fn step(&mut self) -> Result<StepUpdate, String>;
    /// True when no step is left.
    fn is_finished(&self) -> bool;
    /// The outcome, once finished.
    fn finish(&mut self) -> Result<RunOutcome, String>;
    /// What a cancelled run leaves (by default nothing).
    fn cancelled(&mut self) -> Option<RunOutcome> {
        None
    }
}
