//! The state of the long runs as the UI shows them: progress, the records that arrived, the
//! outcome. Filled from [`ExperimentEvent`]s in arrival order; events of an older job than the
//! current one are dropped.

use super::run_events::{
    ExperimentEvent, ExperimentKind, KalmanPoint, OptimisationPoint, RunOutcome, StepData,
};
use super::worker::{JobId, RunHandle};
use crate::experiments::calibration::CalibrationRecord;
use crate::sim::Layout;
use crate::sim::pose::Pose;

/// One kind of run.
#[derive(Default)]
pub struct RunState {
    /// The run in progress.
    pub handle: Option<RunHandle>,
    /// The job whose records are shown.
    pub job: Option<JobId>,
    /// Fraction done of the run in progress.
    pub fraction: Option<f32>,
    /// The last status line.
    pub status: String,
    /// Calibration records.
    pub calibration_records: Vec<CalibrationRecord>,
    /// Kalman samples.
    pub kalman_points: Vec<KalmanPoint>,
    /// Optimiser records.
    pub optimisation_points: Vec<OptimisationPoint>,
    /// The layout the run holds now (calibration estimate, optimiser's best so far), for the
    /// 3D view's ghost coils.
    pub ghost: Option<Layout>,
    /// Where the ghost should arrive, when known (the calibration's true layout).
    pub target: Option<Layout>,
    /// The outcome of the last finished run.
    pub outcome: Option<RunOutcome>,
    /// Why the last run failed.
    pub error: Option<String>,
    /// The layout the run started from: its records are of that layout, not of the document's
    /// once it has been edited ([`Self::is_stale_for`]).
    pub layout: Option<Layout>,
}

impl RunState {
    /// True while running.
    pub fn is_running(&self) -> bool {
        self.handle.is_some()
    }

    /// The finished Kalman run's smoothed track (the RTS smoother's `x_{k|N}`, computed once
    /// every sample is in): each sample's time (s), smoothed pose and its position error (mm).
    /// Empty while the run goes on, after a cancel, and for the other kinds.
    pub fn smoothed_track(&self) -> Vec<(f64, Pose, f64)> {
        let Some(o) = self.outcome.as_ref() else {
            return Vec::new();
        };
        if let Some(run) = o.kalman.as_deref() {
            return run
                .samples
                .iter()
                .filter_map(|s| Some((s.t_s, s.smoothed?, s.smoothed_errors?.position_m * 1e3)))
                .collect();
        }
        // A 6-DOF sensor: its position and mean coil axis, as the run's traces.
        let (Some(run), Some(layout)) = (o.kalman6.as_deref(), self.layout.as_ref()) else {
            return Vec::new();
        };
        let Some(axis) =
            crate::sim::sensor_coils::SensorCoilPlacement::mean_axis(&layout.sensor_coils)
        else {
            return Vec::new();
        };
        run.samples
            .iter()
            .filter_map(|s| {
                let pose = super::kalman6_run::mean_axis_pose(&s.smoothed?, axis);
                Some((s.t_s, pose, s.smoothed_errors?.position_m * 1e3))
            })
            .collect()
    }

    /// A new run started from `layout`: clear the old records.
    pub fn started(&mut self, handle: RunHandle, layout: Layout) {
        *self = RunState {
            job: Some(handle.job),
            handle: Some(handle),
            status: "starting…".into(),
            layout: Some(layout),
            ..Default::default()
        };
    }

    /// Whether the run's records are of another layout than `current` (edited or replaced since
    /// the run started). They are current for the layout the run started from and for the run's
    /// own result (the calibrated or optimised layout, the ghost) once it is loaded as the
    /// layout: they tell how that layout was found.
    pub fn is_stale_for(&self, current: &Layout) -> bool {
        let own_result = self.ghost.as_ref() == Some(current)
            || self
                .outcome
                .as_ref()
                .is_some_and(|o| o.layout.as_ref() == Some(current));
        self.layout.as_ref().is_some_and(|l| l != current) && !own_result
    }

    /// Applies an event; false when it belongs to an older job.
    pub fn receive(&mut self, job: JobId, event: ExperimentEvent) -> bool {
        if self.job != Some(job) {
            return false;
        }
        match event {
            ExperimentEvent::Progress(u) => {
                self.fraction = u.fraction;
                self.status = u.text;
                if u.ghost.is_some() {
                    self.ghost = u.ghost;
                }
                if u.target.is_some() {
                    self.target = u.target;
                }
                match u.data {
                    StepData::Calibration(p) => self.calibration_records.push(p),
                    StepData::Kalman(p) => self.kalman_points.push(p),
                    StepData::Optimisation(p) => self.optimisation_points.push(p),
                    StepData::Protocol(_) => {}
                }
            }
            ExperimentEvent::Finished(o) => {
                self.handle = None;
                self.fraction = None;
                self.status = o.text.clone();
                self.outcome = Some(o);
            }
            ExperimentEvent::Failed(e) => {
                self.handle = None;
                self.fraction = None;
                self.status = format!("failed: {e}");
                self.error = Some(e);
            }
            ExperimentEvent::Cancelled(partial) => {
                self.handle = None;
                self.fraction = None;
                self.status = match &partial {
                    Some(o) => format!("cancelled; {}", o.text),
                    None => "cancelled".into(),
                };
                self.outcome = partial;
            }
        }
        true
    }
}

/// The three kinds.
#[derive(Default)]
pub struct Runs {
    /// Calibration.
    pub calibration: RunState,
    /// Kalman.
    pub kalman: RunState,
    /// Optimisation.
    pub optimisation: RunState,
    /// The accuracy protocol.
    pub protocol: RunState,
}

impl Runs {
    /// The state of `kind`.
    pub fn get(&self, kind: ExperimentKind) -> &RunState {
        match kind {
            ExperimentKind::Calibration => &self.calibration,
            ExperimentKind::Kalman => &self.kalman,
            ExperimentKind::Optimisation => &self.optimisation,
            ExperimentKind::Protocol => &self.protocol,
        }
    }

    /// The state of `kind`, mutably.
    pub fn get_mut(&mut self, kind: ExperimentKind) -> &mut RunState {
        match kind {
            ExperimentKind::Calibration => &mut self.calibration,
            ExperimentKind::Kalman => &mut self.kalman,
            ExperimentKind::Optimisation => &mut self.optimisation,
            ExperimentKind::Protocol => &mut self.protocol,
        }
    }
}

impl Drop for Runs {
    /// Runs stop with the app (between steps), so no thread outlives the window for long.
    fn drop(&mut self) {
        for kind in ExperimentKind::ALL {
            if let Some(h) = &self.get(kind).handle {
                h.cancel();
            }
        }
    }
}
