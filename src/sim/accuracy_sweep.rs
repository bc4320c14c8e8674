//! The accuracy experiment (paper section 3.2, Table 3): for every true pose of a test volume,
//! simulate the measured voltages (plus noise), solve from the true pose with retries (docs/MODEL.md "Pose solving"), and compare.
//!
//! Poses run in one parallel loop with rayon (progress from an atomic counter). Each pose draws
//! its noise from its own stream ([`NoiseModel::stream`]) and results are stored by pose index, so
//! they are identical for a seed whatever the thread count. Without per-pose output,
//! [`AccuracySweep::run_summary_with_progress`] keeps only the three errors of each pose, and a
//! sweep over a grid ([`AccuracySweep::over_grid`]) computes each true pose when it solves it
//! instead of holding the list: 24 bytes a pose in all (10⁶ poses in about 30 MB, README "Speed").

use super::channel_buf::ChannelBuf;
use super::error::{Result, SimError};
use super::error_metrics::{ErrorColumns, ErrorSummary, PoseErrors};
use super::forward_model::ForwardModel;
use super::layout::Layout;
use super::measurement_simulator::MeasurementSimulator;
use super::noise::NoiseModel;
use super::pose::Pose;
use super::pose_solver::{SolveReport, SolverOptions, solve_with_retries};
use super::test_volume::{GridSpec, TestVolume};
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

/// Where a sweep's true poses come from.
#[derive(Clone, Debug)]
enum PoseSource {
    /// The poses of a test volume.
    Volume(TestVolume),
    /// The poses of [`TestVolume::grid_with_sweep`] on this grid, each computed when it is solved
    /// ([`TestVolume::sweep_pose`]): the same poses without their list.
    GridSweep(GridSpec),
}

/// A configured accuracy sweep.
#[derive(Clone, Debug)]
pub struct AccuracySweep {
    model: ForwardModel,
    /// The true system: distorters and measurement chain of the layout, if any.
    simulator: MeasurementSimulator,
    /// The true sensor poses.
    poses: PoseSource,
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
        Self::with_poses(layout, PoseSource::Volume(volume), noise, seed)
    }

    /// The sweep of [`Self::new`] over `TestVolume::grid_with_sweep(_, grid)`, with each true pose
    /// computed when it is solved rather than held: the same results, bit for bit, without the
    /// 40 bytes a pose of the list (for the summary-only sweeps of millions of poses).
    pub fn over_grid(
        layout: &Layout,
        grid: GridSpec,
        noise: NoiseModel,
        seed: u64,
    ) -> Result<Self> {
        Self::with_poses(layout, PoseSource::GridSweep(grid), noise, seed)
    }

    fn with_poses(
        layout: &Layout,
        poses: PoseSource,
        noise: NoiseModel,
        seed: u64,
    ) -> Result<Self> {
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
            poses,
            noise,
            seed,
        })
    }

    /// Number of true poses.
    pub fn len(&self) -> usize {
        match &self.poses {
            PoseSource::Volume(v) => v.len(),
            PoseSource::GridSweep(g) => g.len(),
        }
    }

    /// True when the sweep has no pose.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// True pose `j` (`j < len()`).
    pub fn pose(&self, j: usize) -> Pose {
        match &self.poses {
            PoseSource::Volume(v) => v.poses[j],
            PoseSource::GridSweep(g) => TestVolume::sweep_pose(g, j),
        }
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
        let pose = self.pose(j);
        self.simulator
            .measure_in_phase(self.noise, self.seed, &pose, j as u64, u)
    }

    /// The result at pose `j`.
    pub fn run_pose(&self, j: usize) -> Result<PoseResult> {
        let truth = self.pose(j);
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
        Ok(SweepResult::from_poses(self.run_range(0..self.len())?))
    }

    /// The whole sweep in one parallel loop; `progress(done, total)` is called on the calling
    /// thread about every 20 ms while it runs (from an atomic counter the workers increment) and
    /// once at the end, and stops the sweep with [`SimError::Cancelled`] when it returns false.
    /// Called from inside a rayon pool, it is called once, at the end.
    pub fn run_with_progress(
        &self,
        progress: impl FnMut(usize, usize) -> bool,
    ) -> Result<SweepResult> {
        let n = self.len();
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
        let n = self.len();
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
