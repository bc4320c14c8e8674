//! What a field model costs: voltages simulated with a *truth* model (e.g. the coils as real
//! solenoid windings), solved with the *model under test* (e.g. the paper's dipole), each solve
//! started at the true pose (README "Field models"). Noise-free, the position error is the model's
//! own error; with noise, the two add.
//!
//! The model under test carries the truth's moment ([`Layout::with_model`]), so only the shape of
//! the field differs. One Levenberg–Marquardt solve per pose from the true pose, to its minimum
//! (no retries: a retry would hunt for a different minimum); a solve that stops on the iteration
//! limit, fails, ends below z = 0 or leaves a residual over a quarter of the signal counts as failed and is left out of the statistics. The poses run in parallel; results do not
//! depend on the thread count (one noise stream per pose).

use crate::sim::accuracy_sweep::{PoseResult, SweepResult};
use crate::sim::error::{Result, SimError};
use crate::sim::error_metrics::{ErrorSummary, PoseErrors};
use crate::sim::field_model::FieldModel;
use crate::sim::forward_model::ForwardModel;
use crate::sim::layout::Layout;
use crate::sim::noise::NoiseModel;
use crate::sim::pose_solver::{SolverOptions, solve};
use crate::sim::test_volume::TestVolume;
use rayon::prelude::*;

/// A configured model-mismatch run.
#[derive(Clone, Debug)]
pub struct ModelMismatch {
    pub(super) truth_model: ForwardModel,
    pub(super) test_model: ForwardModel,
    /// The truth model's name.
    pub truth: FieldModel,
    /// The name of the model under test.
    pub model: FieldModel,
    /// The true poses.
    pub volume: TestVolume,
    /// Noise on the simulated voltages.
    pub noise: NoiseModel,
    /// Seed of the noise streams.
    pub seed: u64,
    pub(super) options: SolverOptions,
}

/// Mean, 95th percentile and maximum position error of one z layer (mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayerError {
    /// The layer's z, mm.
    pub z_mm: f64,
    /// Mean position error, mm.
    pub mean_mm: f64,
    /// 95th percentile, mm.
    pub p95_mm: f64,
    /// Maximum, mm.
    pub max_mm: f64,
}

impl ModelMismatch {
    /// Truth: `layout` with every coil under `truth`; tested: the truth's coils under `model`
    /// (same moments).
    pub fn new(
        layout: &Layout,
        truth: FieldModel,
        model: FieldModel,
        volume: TestVolume,
        noise: NoiseModel,
        seed: u64,
    ) -> Result<Self> {
        let truth_layout = layout.with_model(truth);
        Self::from_truth_layout(&truth_layout, truth, model, volume, noise, seed)
    }

    /// Truth: `layout` as it is, each coil under its own model (mixed layouts too; the
    /// workbench's *model error* map); tested: every coil under `model` (same moments).
    /// [`Self::truth`] is the first coil's model that differs from `model` (else `model`).
    pub fn against_own_models(
        layout: &Layout,
        model: FieldModel,
        volume: TestVolume,
        noise: NoiseModel,
        seed: u64,
    ) -> Result<Self> {
        let truth = layout
            .coils
            .iter()
            .map(|c| c.model)
            .find(|&m| m != model)
            .unwrap_or(model);
        Self::from_truth_layout(layout, truth, model, volume, noise, seed)
    }

    fn from_truth_layout(
        truth_layout: &Layout,
        truth: FieldModel,
        model: FieldModel,
        volume: TestVolume,
        noise: NoiseModel,
        seed: u64,
    ) -> Result<Self> {
        let test_layout = truth_layout.with_model(model);
        let mut options = SolverOptions::for_noise_sigma(noise.sigma_v());
        // The residual at the optimum is the model's error, not noise: judge by the stop alone.
        options.residual_tol_v = f64::INFINITY;
        options.max_iterations = 200;
        Ok(Self {
            truth_model: ForwardModel::new(truth_layout)?,
            test_model: ForwardModel::new(&test_layout)?,
            truth,
            model,
            volume,
            noise,
            seed,
            options,
        })
    }

    /// The result at pose `j`.
    pub fn run_pose(&self, j: usize) -> Result<PoseResult> {
        let truth = self.volume.poses[j];
        let mut u = vec![0.0; self.truth_model.n_coils()];
        let located = |e: SimError| match e {
            SimError::PoseOnCoil { coil, .. } => SimError::PoseOnCoil { pose: j, coil },
            other => other,
        };
        self.truth_model.voltages(&truth, &mut u).map_err(located)?;
        self.noise.apply_indexed(&mut u, self.seed, j as u64);
        let mut solve = solve(&self.test_model, &u, &truth, self.options).map_err(located)?;
        // A solve that ran away (towards infinity, where every voltage vanishes, the gradient
        // test passes too) explains little of the signal: failed when the residual is more than
        // a quarter of the measured vector (a model's error leaves a few per cent).
        let norm = u.iter().map(|v| v * v).sum::<f64>().sqrt();
        solve.converged &= solve.pose.position.z >= 0.0 && solve.residual_v <= 0.25 * norm;
        Ok(PoseResult {
            truth: truth.normalized(),
            errors: PoseErrors::between(&truth, &solve.pose),
            solve,
        })
    }

    /// Every pose, in parallel; `progress(done, total)` after each chunk, cancelling on false.
    pub fn run_with_progress(
        &self,
        mut progress: impl FnMut(usize, usize) -> bool,
    ) -> Result<SweepResult> {
        let n = self.volume.len();
        let mut poses = Vec::with_capacity(n);
        let mut start = 0;
        while start < n {
            let end = (start + 256).min(n);
            let chunk: Result<Vec<PoseResult>> = (start..end)
                .into_par_iter()
                .map(|j| self.run_pose(j))
                .collect();
            poses.extend(chunk?);
            start = end;
            if !progress(start, n) {
                return Err(SimError::Cancelled);
            }
        }
        // The statistics cover the converged solves: a failed one near a coil can run off by
        // metres and would swamp them; `failed` counts the rest.
        let errors: Vec<PoseErrors> = poses
            .iter()
            .filter(|p| p.solve.converged)
            .map(|p| p.errors)
            .collect();
        let failed = poses.len() - errors.len();
        Ok(SweepResult {
            summary: ErrorSummary::of(&errors, failed),
            poses,
        })
    }

    /// Every pose.
    pub fn run(&self) -> Result<SweepResult> {
        self.run_with_progress(|_, _| true)
    }
}

/// Position error per z layer of the converged solves (layers in increasing z; a layer is the
/// poses whose z agrees to 1 µm), mean, p95 and max in mm.
pub fn errors_by_layer(results: &[PoseResult]) -> Vec<LayerError> {
    errors_by_layer_of(
        results
            .iter()
            .filter(|r| r.solve.converged)
            .map(|r| (r.truth.position.z, r.errors.position_m)),
    )
}

/// [`errors_by_layer`] of `(z, position error)` pairs, metres.
pub(super) fn errors_by_layer_of(results: impl Iterator<Item = (f64, f64)>) -> Vec<LayerError> {
    let mut layers: Vec<(f64, Vec<f64>)> = Vec::new();
    for (z, e) in results {
        match layers.iter_mut().find(|(lz, _)| (lz - z).abs() < 1e-6) {
            Some((_, v)) => v.push(e * 1e3),
            None => layers.push((z, vec![e * 1e3])),
        }
    }
    layers.sort_by(|a, b| a.0.total_cmp(&b.0));
    layers
        .into_iter()
        .map(|(z, mut v)| {
            v.sort_by(f64::total_cmp);
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            LayerError {
                z_mm: z * 1e3,
                mean_mm: mean,
                p95_mm: crate::sim::error_metrics::quantile_sorted(&v, 0.95),
                max_mm: *v.last().unwrap_or(&f64::NAN),
            }
        })
        .collect()
}
