//! One stepping interface for the core's iterative experiments (calibration, Kalman filtering,
//! layout optimisation), in the manner of argmin's `Executor` and `State`: the experiment holds
//! its state, [`Stepper::step`] advances it by one iteration and returns that iteration's record,
//! [`Stepper::progress`] says how far it is, and a [`Cancel`] flag stops a run between steps.
//!
//! The command line ([`run_steps`] with a progress bar) and the workbench (a worker thread that
//! sends each record to the plots) drive every experiment through this one interface. The
//! experiments keep their own `step` methods (whose records are borrowed); the trait gives them
//! one shape: an owned record, or the error that stopped the run.

use crate::experiments::calibration::{Calibration, CalibrationRecord};
use crate::experiments::calibration_experiment::CalibrationExperiment;
use crate::experiments::kalman_experiment::{KalmanExperiment, KalmanSample};
use crate::experiments::layout_optimizer::{LayoutOptimizer, OptimizerRecord};
use crate::sim::SimError;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// How far a run is: `done` of at most `total` units (iterations, samples or evaluations).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Progress {
    /// Units done.
    pub done: usize,
    /// The most units the run can take (it may finish earlier, e.g. on convergence).
    pub total: usize,
}

impl Progress {
    /// `done / total` in [0, 1] (1 for an empty run).
    pub fn fraction(&self) -> f64 {
        if self.total == 0 {
            1.0
        } else {
            (self.done as f64 / self.total as f64).min(1.0)
        }
    }
}

/// An experiment that advances one iteration per call.
pub trait Stepper {
    /// What one iteration produces (a residual, a filtered sample, a best value so far).
    type Record;

    /// Advances by one iteration and returns its record; an error when the run cannot go on
    /// (then it is finished). Calling it on a finished run is an error too.
    fn step(&mut self) -> Result<Self::Record, SimError>;

    /// True when no further step will be taken (converged, budget spent, or stopped by an error).
    fn is_finished(&self) -> bool;

    /// How far the run is.
    fn progress(&self) -> Progress;
}

/// A cancel flag shared between the thread that runs an experiment and the one that may stop it.
/// Cheap to clone; all clones see the same flag.
#[derive(Clone, Debug, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// A flag not yet raised.
    pub fn new() -> Self {
        Self::default()
    }

    /// Raises the flag: the run stops before its next step.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether the flag is raised.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// Steps `run` until it is finished, calling `on_step` with every record and the progress after
/// it. Checks `cancel` before each step: a raised flag stops the run with
/// [`SimError::Cancelled`] (the state reached so far stays in `run`).
pub fn run_steps<S: Stepper>(
    run: &mut S,
    cancel: &Cancel,
    mut on_step: impl FnMut(&S::Record, Progress),
) -> Result<(), SimError> {
    while !run.is_finished() {
        if cancel.is_cancelled() {
            return Err(SimError::Cancelled);
        }
        let record = run.step()?;
        on_step(&record, run.progress());
    }
    Ok(())
}

fn finished_error(what: &str) -> SimError {
    SimError::invalid(what, "the run has finished; no further step")
}

impl Stepper for Calibration {
    type Record = CalibrationRecord;

    fn step(&mut self) -> Result<CalibrationRecord, SimError> {
        if Calibration::is_finished(self) {
            return Err(finished_error("calibration"));
        }
        Ok(*Calibration::step(self))
    }

    fn is_finished(&self) -> bool {
        Calibration::is_finished(self)
    }

    fn progress(&self) -> Progress {
        Progress {
            done: self.iterations(),
            total: self.options().max_iterations,
        }
    }
}

impl Stepper for CalibrationExperiment {
    type Record = CalibrationRecord;

    fn step(&mut self) -> Result<CalibrationRecord, SimError> {
        if CalibrationExperiment::is_finished(self) {
            return Err(finished_error("calibration"));
        }
        Ok(*CalibrationExperiment::step(self))
    }

    fn is_finished(&self) -> bool {
        CalibrationExperiment::is_finished(self)
    }

    fn progress(&self) -> Progress {
        Stepper::progress(self.calibration())
    }
}

impl Stepper for KalmanExperiment {
    type Record = KalmanSample;

    fn step(&mut self) -> Result<KalmanSample, SimError> {
        if KalmanExperiment::is_finished(self) {
            return Err(match self.error() {
                Some(e) => SimError::invalid("Kalman run", e.to_string()),
                None => finished_error("Kalman run"),
            });
        }
        match KalmanExperiment::step(self) {
            Some(s) => Ok(*s),
            None => Err(SimError::invalid(
                "Kalman run",
                self.error().unwrap_or("the run stopped").to_string(),
            )),
        }
    }

    fn is_finished(&self) -> bool {
        KalmanExperiment::is_finished(self)
    }

    fn progress(&self) -> Progress {
        Progress {
            done: self.samples().len(),
            total: self.trajectory().samples,
        }
    }
}

impl Stepper for LayoutOptimizer {
    type Record = OptimizerRecord;

    fn step(&mut self) -> Result<OptimizerRecord, SimError> {
        if LayoutOptimizer::is_finished(self) {
            return Err(finished_error("optimisation"));
        }
        Ok(*LayoutOptimizer::step(self))
    }

    fn is_finished(&self) -> bool {
        LayoutOptimizer::is_finished(self)
    }

    fn progress(&self) -> Progress {
        Progress {
            done: self.evaluations(),
            total: self.options().max_evals,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::kalman_experiment::KalmanConfig;
    use crate::sim::{NoiseModel, presets::preset};

    /// A countdown: the trait's contract checked on a run whose records are known.
    struct Countdown(usize, usize);

    impl Stepper for Countdown {
        type Record = usize;
        fn step(&mut self) -> Result<usize, SimError> {
            if self.0 == 0 {
                return Err(finished_error("countdown"));
            }
            self.0 -= 1;
            Ok(self.0)
        }
        fn is_finished(&self) -> bool {
            self.0 == 0
        }
        fn progress(&self) -> Progress {
            Progress {
                done: self.1 - self.0,
                total: self.1,
            }
        }
    }

    #[test]
    fn run_steps_visits_every_record_in_order_and_stops_on_cancel() {
        let mut seen = Vec::new();
        let mut c = Countdown(4, 4);
        run_steps(&mut c, &Cancel::new(), |r, p| seen.push((*r, p.done))).unwrap();
        assert_eq!(seen, vec![(3, 1), (2, 2), (1, 3), (0, 4)]);
        assert!(c.step().is_err(), "a finished run takes no step");

        let cancel = Cancel::new();
        let mut c = Countdown(10, 10);
        let flag = cancel.clone();
        let err = run_steps(&mut c, &cancel, |_, p| {
            if p.done == 3 {
                flag.cancel();
            }
        })
        .unwrap_err();
        assert!(matches!(err, SimError::Cancelled));
        assert_eq!(
            c.progress().done,
            3,
            "stopped between steps, after the third"
        );
        assert!((c.progress().fraction() - 0.3).abs() < 1e-12);
    }

    #[test]
    fn the_kalman_experiment_through_the_trait_gives_its_own_samples() {
        // The trait's records are the experiment's samples, one per step, and its progress
        // counts them against the trajectory.
        let layout = preset("b").unwrap();
        let config = KalmanConfig::default();
        let mut a = KalmanExperiment::new(&layout, NoiseModel::Dbw(-100.0), 3, config).unwrap();
        let mut b = a.clone();
        let mut records = Vec::new();
        run_steps(&mut a, &Cancel::new(), |s, _| records.push(*s)).unwrap();
        while KalmanExperiment::step(&mut b).is_some() {}
        assert_eq!(records.len(), b.samples().len());
        assert_eq!(Stepper::progress(&a).done, a.trajectory().samples);
        for (r, s) in records.iter().zip(b.samples()) {
            assert_eq!(r.filtered, s.filtered);
        }
    }
}
