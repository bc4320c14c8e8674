//! The accuracy experiment (paper section 3.2, Table 3): for every true pose of a test volume,
//! simulate the measured voltages (plus noise), solve from the true pose with retries (docs/MODEL.md "Pose solving"), and compare.
//!
//! Poses run in one parallel loop with rayon (progress from an atomic counter). Each pose draws
//! its noise from its own stream ([`NoiseModel::stream`]) and results are stored by pose index, so
//! they are identical for a seed whatever the thread count. Without per-pose output,
//! [`AccuracySweep::run_summary_with_progress`] keeps only the three errors of each pose.

use super::channel_buf::ChannelBuf;
use super::error::{Result, SimError};
use super::error_metrics::{ErrorColumns, ErrorSummary, PoseErrors};
use super::forward_model::ForwardModel;
use super::layout::Layout;
use super::measurement_simulator::MeasurementSimulator;
use super::noise::NoiseModel;
use super::pose::Pose;
use super::pose_solver::{SolveReport, SolverOptions, solve_with_retries};
use super::test_volume::TestVolume;
use rayon::prelude::*;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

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
        let mut u = vec![0.0; self.model.n_coils()];
        self.measured_into(j, &mut u)?;
        Ok(u)
    }

    /// [`Self::measured`] into `u` (one value per channel), without allocating where the
    /// measurement allows it ([`MeasurementSimulator::measure_in_phase`]).
    pub fn measured_into(&self, j: usize, u: &mut [f64]) -> Result<()> {
        let pose = &self.volume.poses[j];
        self.simulator
            .measure_in_phase(self.noise, self.seed, pose, j as u64, u)
    }

    /// The result at pose `j`.
    pub fn run_pose(&self, j: usize) -> Result<PoseResult> {
        let truth = self.volume.poses[j];
        let mut measured = ChannelBuf::<f64>::new(self.model.n_coils());
        self.measured_into(j, &mut measured)?;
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
        Ok(SweepResult::from_poses(
            self.run_range(0..self.volume.len())?,
        ))
    }

    /// The whole sweep in one parallel loop; `progress(done, total)` is called on the calling
    /// thread about every 20 ms while it runs (from an atomic counter the workers increment) and
    /// once at the end, and stops the sweep with [`SimError::Cancelled`] when it returns false.
    /// Called from inside a rayon pool, it is called once, at the end.
    pub fn run_with_progress(
        &self,
        progress: impl FnMut(usize, usize) -> bool,
    ) -> Result<SweepResult> {
        let n = self.volume.len();
        let poses = with_progress(n, progress, |done, cancel| {
            (0..n)
                .into_par_iter()
                .map(|j| {
                    if cancel.load(Ordering::Relaxed) {
                        return Err(SimError::Cancelled);
                    }
                    let r = self.run_pose(j);
                    done.fetch_add(1, Ordering::Relaxed);
                    r
                })
                .collect::<Result<Vec<_>>>()
        })?;
        Ok(SweepResult::from_poses(poses))
    }

    /// The summary of the whole sweep without keeping the per-pose results: 24 bytes a pose (the
    /// three errors, for exact medians and percentiles), not the `PoseResult`'s 160. The same
    /// numbers as `run_with_progress(progress)?.summary`, bit for bit (statistics over the
    /// converged solves, the failed ones counted).
    pub fn run_summary_with_progress(
        &self,
        progress: impl FnMut(usize, usize) -> bool,
    ) -> Result<ErrorSummary> {
        let n = self.volume.len();
        let mut columns = ErrorColumns::zeroed(n);
        let failed = AtomicUsize::new(0);
        with_progress(n, progress, |done, cancel| {
            columns.par_rows().enumerate().try_for_each(|(j, row)| {
                if cancel.load(Ordering::Relaxed) {
                    return Err(SimError::Cancelled);
                }
                let r = self.run_pose(j)?;
                if r.solve.converged {
                    row.set(&r.errors);
                } else {
                    row.set_failed();
                    failed.fetch_add(1, Ordering::Relaxed);
                }
                done.fetch_add(1, Ordering::Relaxed);
                Ok(())
            })
        })?;
        Ok(columns.summary(failed.into_inner()))
    }
}

/// Runs `work(done, cancel)` and reports progress on the calling thread (see
/// [`AccuracySweep::run_with_progress`]). `work` increments `done` per pose and stops early when
/// `cancel` is set.
fn with_progress<T: Send>(
    n: usize,
    mut progress: impl FnMut(usize, usize) -> bool,
    work: impl FnOnce(&AtomicUsize, &AtomicBool) -> Result<T> + Send,
) -> Result<T> {
    let done = AtomicUsize::new(0);
    let cancel = AtomicBool::new(false);
    let result = if rayon::current_thread_index().is_some() {
        // Inside a pool: this thread is one of its workers and must take part in the loop.
        work(&done, &cancel)
    } else {
        let finished = AtomicBool::new(false);
        let me = std::thread::current();
        let mut result = None;
        rayon::in_place_scope(|s| {
            s.spawn(|_| {
                result = Some(work(&done, &cancel));
                finished.store(true, Ordering::Release);
                me.unpark();
            });
            while !finished.load(Ordering::Acquire) {
                std::thread::park_timeout(Duration::from_millis(20));
                if !finished.load(Ordering::Acquire)
                    && !cancel.load(Ordering::Relaxed)
                    && !progress(done.load(Ordering::Relaxed), n)
                {
                    cancel.store(true, Ordering::Relaxed);
                }
            }
        });
        result.unwrap_or(Err(SimError::Cancelled))
    };
    if cancel.load(Ordering::Relaxed) {
        return Err(SimError::Cancelled);
    }
    let value = result?;
    if !progress(n, n) {
        return Err(SimError::Cancelled);
    }
    Ok(value)
}
