//! The accuracy experiment (paper section 3.2, Table 3): for every true pose of a test volume,
//! simulate the measured voltages (plus noise), solve from the true pose with retries (docs/MODEL.md "Pose solving"), and compare.
//!
//! Poses run in parallel with rayon. Each pose draws its noise from its own stream
//! ([`NoiseModel::stream`]), so results are identical for a seed whatever the thread count.

use super::error::{Result, SimError};
use super::error_metrics::{ErrorSummary, PoseErrors};
use super::forward_model::ForwardModel;
use super::layout::Layout;
use super::measurement_simulator::{Measured, MeasurementSimulator};
use super::noise::NoiseModel;
use super::pose::Pose;
use super::pose_solver::{SolveReport, SolverOptions, solve_with_retries};
use super::test_volume::TestVolume;
use rayon::prelude::*;
use std::ops::Range;

/// The result at one true pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseResult {
    /// The true pose, normalised.
    pub truth: Pose,
    /// The solve.
    pub solve: SolveReport,
    /// Its errors.
    pub errors: PoseErrors,
}

/// All results of a sweep and their summary.
#[derive(Clone, Debug)]
pub struct SweepResult {
    /// Per pose, in the order of the test volume.
    pub poses: Vec<PoseResult>,
    /// Summary statistics (mm, degrees).
    pub summary: ErrorSummary,
}

impl SweepResult {
    /// Summarises per-pose results: the statistics are over the converged solves, and the failed
    /// ones are counted beside them (a failed solve's estimate is not a measurement; counting it
    /// would report its start, often the truth, as 0 mm error).
    pub fn from_poses(poses: Vec<PoseResult>) -> Self {
        let errors: Vec<PoseErrors> = poses
            .iter()
            .filter(|p| p.solve.converged)
            .map(|p| p.errors)
            .collect();
        let failed = poses.iter().filter(|p| !p.solve.converged).count();
        Self {
            summary: ErrorSummary::of(&errors, failed),
            poses,
        }
    }
}

/// A configured accuracy sweep.
#[derive(Clone, Debug)]
pub struct AccuracySweep {
    model: ForwardModel,
    /// The true system: distorters and measurement chain of the layout, if any.
    simulator: MeasurementSimulator,
    /// The true sensor poses.
    pub volume: TestVolume,
    /// The noise added to the simulated measurement.
    pub noise: NoiseModel,
    /// The seed of the noise streams.
    pub seed: u64,
    /// Solver tolerances (by default derived from the noise level).
    pub options: SolverOptions,
}

impl AccuracySweep {
    /// A sweep of `layout` over `volume`. Errors: an invalid layout, a noise level outside
    /// [`super::valid_range::NOISE_DBW`].
    pub fn new(layout: &Layout, volume: TestVolume, noise: NoiseModel, seed: u64) -> Result<Self> {
        // With a measurement chain the noise comes from the chain (the sentinel level of
        // `measurement_simulator::CHAIN_NOISE`), not from a user's dBW.
        if let Some(db) = noise.dbw()
            && layout.electronics.is_none()
        {
            super::valid_range::NOISE_DBW.check_field("noise_dbw", db)?;
        }
        let simulator = MeasurementSimulator::new(layout, noise, seed)?;
        Ok(Self {
            model: ForwardModel::new(layout)?,
            options: SolverOptions::for_noise_sigma(simulator.solver_sigma_v()),
            simulator,
            volume,
            noise,
            seed,
        })
    }

    /// The forward model of the layout.
    pub fn model(&self) -> &ForwardModel {
        &self.model
    }

    /// The simulated measurement: distorters and measurement chain of the layout, if any.
    pub fn simulator(&self) -> &MeasurementSimulator {
        &self.simulator
    }

    /// The simulated measurement at pose `j`: the true system's in-phase voltages (with the
    /// layout's distorters) plus that pose's noise (the AWGN, or the layout's chain).
    pub fn measured(&self, j: usize) -> Result<Vec<f64>> {
        let pose = &self.volume.poses[j];
        let mut m = Measured::zeros(self.model.n_coils());
        self.simulator
            .measure_with(self.noise, self.seed, pose, j as u64, &mut m)?;
        Ok(m.in_phase)
    }

    /// The result at pose `j`.
    pub fn run_pose(&self, j: usize) -> Result<PoseResult> {
        let truth = self.volume.poses[j];
        let measured = self.measured(j)?;
        let solve = solve_with_retries(&self.model, &measured, &truth, self.options)?;
        Ok(PoseResult {
            truth: truth.normalized(),
            errors: PoseErrors::between(&truth, &solve.pose),
            solve,
        })
    }

    /// The results of the poses in `range`, in parallel.
    pub fn run_range(&self, range: Range<usize>) -> Result<Vec<PoseResult>> {
        range.into_par_iter().map(|j| self.run_pose(j)).collect()
    }

    /// The whole sweep.
    pub fn run(&self) -> Result<SweepResult> {
        self.run_with_progress(|_, _| true)
    }

    /// The whole sweep in chunks; `progress(done, total)` is called after each chunk and stops the
    /// sweep with [`SimError::Cancelled`] when it returns false.
    pub fn run_with_progress(
        &self,
        mut progress: impl FnMut(usize, usize) -> bool,
    ) -> Result<SweepResult> {
        let n = self.volume.len();
        let chunk = 128;
        let mut poses = Vec::with_capacity(n);
        let mut start = 0;
        while start < n {
            let end = (start + chunk).min(n);
            poses.extend(self.run_range(start..end)?);
            start = end;
            if !progress(start, n) {
                return Err(SimError::Cancelled);
            }
        }
        Ok(SweepResult::from_poses(poses))
    }
}
