//! The model-mismatch experiment with a 6-DOF sensor (a layout with `[[sensor.coil]]` tables): as
//! [`super::model_mismatch`], voltages of every sensor coil simulated with the *truth* model at
//! its world position and axis, solved with the *model under test* by one 6-DOF
//! Levenberg–Marquardt solve from the true pose, to its minimum (no retries; the same failure
//! rule: the iteration limit, below z = 0, or a residual over a quarter of the signal). Each
//! point's orientation has the roll equal to its yaw ([`poses6_of`]).

use super::model_mismatch::{LayerError, ModelMismatch, errors_by_layer_of};
use super::sixdof_accuracy::{Accuracy6Summary, Pose6Result, poses6_of};
use crate::sim::error::{Result, SimError};
use crate::sim::field_model::FieldModel;
use crate::sim::layout::Layout;
use crate::sim::noise::NoiseModel;
use crate::sim::pose6::{Pose6, Pose6Errors};
use crate::sim::pose6_solver::{Pose6Solver, voltages6};
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::test_volume::TestVolume;
use glam::DVec3;
use rayon::prelude::*;

/// A configured 6-DOF model-mismatch run.
#[derive(Clone, Debug)]
pub struct ModelMismatch6 {
    base: ModelMismatch,
    coils: Vec<SensorCoilPlacement>,
    mean_axis: DVec3,
    /// The true poses.
    pub poses: Vec<Pose6>,
}

impl ModelMismatch6 {
    /// Truth: `layout` with every coil under `truth`; tested: the truth's coils under `model`
    /// (same moments); the sensor: the layout's `[[sensor.coil]]` tables.
    pub fn new(
        layout: &Layout,
        truth: FieldModel,
        model: FieldModel,
        volume: TestVolume,
        noise: NoiseModel,
        seed: u64,
    ) -> Result<Self> {
        Self::with_base(
            layout,
            |volume| ModelMismatch::new(layout, truth, model, volume, noise, seed),
            volume,
        )
    }

    /// Truth: `layout` as it is, each coil under its own model (the workbench's *model error*
    /// map, [`ModelMismatch::against_own_models`]); tested: every coil under `model`.
    pub fn against_own_models(
        layout: &Layout,
        model: FieldModel,
        volume: TestVolume,
        noise: NoiseModel,
        seed: u64,
    ) -> Result<Self> {
        Self::with_base(
            layout,
            |volume| ModelMismatch::against_own_models(layout, model, volume, noise, seed),
            volume,
        )
    }

    /// The run of `layout`'s 6-DOF sensor over the models of `base(volume)`.
    fn with_base(
        layout: &Layout,
        base: impl FnOnce(TestVolume) -> Result<ModelMismatch>,
        volume: TestVolume,
    ) -> Result<Self> {
        let coils = layout.sensor_coils.clone();
        let mean_axis =
            SensorCoilPlacement::sensor_mean_axis(&coils, "the 6-DOF model-mismatch experiment")?;
        let poses = poses6_of(&volume);
        Ok(Self {
            base: base(volume)?,
            coils,
            mean_axis,
            poses,
        })
    }

    /// The truth model's name.
    pub fn truth(&self) -> FieldModel {
        self.base.truth
    }

    /// The test volume (its positions; the orientations are [`Self::poses`]).
    pub fn volume(&self) -> &TestVolume {
        &self.base.volume
    }

    /// The result at pose `j`.
    pub fn run_pose(&self, j: usize) -> Result<Pose6Result> {
        let b = &self.base;
        let truth = self.poses[j];
        let mut u = vec![0.0; b.truth_model.n_coils() * self.coils.len()];
        let located = |e: SimError| match e {
            SimError::PoseOnCoil { coil, .. } => SimError::PoseOnCoil { pose: j, coil },
            other => other,
        };
        voltages6(&b.truth_model, &self.coils, &truth, &mut u).map_err(located)?;
        b.noise.apply_indexed(&mut u, b.seed, j as u64);
        let mut solve = Pose6Solver::new(&b.test_model, &self.coils, &u, &truth, b.options)
            .map_err(located)?
            .run();
        // As the 5-DOF run: a solve that ran away explains little of the signal.
        let norm = u.iter().map(|v| v * v).sum::<f64>().sqrt();
        solve.converged &= solve.pose.position.z >= 0.0 && solve.residual_v <= 0.25 * norm;
        Ok(Pose6Result {
            truth,
            errors: Pose6Errors::between(&truth, &solve.pose, self.mean_axis),
            solve,
        })
    }

    /// Every pose, in parallel chunks; `progress(done, total)` after each, cancelling on false.
    pub fn run_with_progress(
        &self,
        mut progress: impl FnMut(usize, usize) -> bool,
    ) -> Result<Vec<Pose6Result>> {
        let n = self.poses.len();
        let mut out = Vec::with_capacity(n);
        for start in (0..n).step_by(256) {
            let end = (start + 256).min(n);
            let chunk: Vec<Pose6Result> = (start..end)
                .into_par_iter()
                .map(|j| self.run_pose(j))
                .collect::<Result<_>>()?;
            out.extend(chunk);
            if !progress(end, n) {
                return Err(SimError::Cancelled);
            }
        }
        Ok(out)
    }
}

/// The statistics of the converged solves only (a failed one near a coil can run off by metres),
/// `failed` counting the others, as the 5-DOF run's summary.
pub fn converged_summary(results: &[Pose6Result]) -> Accuracy6Summary {
    let converged: Vec<Pose6Result> = results
        .iter()
        .filter(|r| r.solve.converged)
        .copied()
        .collect();
    Accuracy6Summary {
        failed: results.len() - converged.len(),
        ..Accuracy6Summary::of(&converged)
    }
}

/// Position error per z layer of the converged solves, as
/// [`super::model_mismatch::errors_by_layer`].
pub fn errors_by_layer6(results: &[Pose6Result]) -> Vec<LayerError> {
    errors_by_layer_of(
        results
            .iter()
            .filter(|r| r.solve.converged)
            .map(|r| (r.truth.position.z, r.errors.position_m)),
    )
}
