//! Calibration of the transmitter coils' pose errors (paper section 2.2, Bien & Rose 2012; docs/MODEL.md
//! "Calibration experiment").
//!
//! Given the nominal layout, sensor poses known from a reference system and the voltages measured
//! there, find the shifts `(ΔX_i, ΔY_i, ΔZ_i, ΔΦ_i, ΔΘ_i)` of every coil (eqs. 5, 6) that make the
//! model's voltages match the measured ones:
//!
//! `min Σ_j Σ_i (U_i(r_i + Δr_i, Φ_i + ΔΦ_i, Θ_i + ΔΘ_i; pose_j) − U_ij)²`.
//!
//! # Structure of the problem
//! Channel i depends only on coil i's five parameters (the sensor pose is known), so the 40×40
//! Gauss–Newton matrix of the 8×5 shifts is block diagonal with 5×5 blocks: the problem is eight
//! independent 5-parameter least-squares problems. [`Calibration::step`] performs ONE
//! Levenberg–Marquardt iteration for every coil that has not stopped yet (each coil keeps its own
//! damping, which is what the block-diagonal 40×40 LM with a per-block damping amounts to).
//!
//! # Numerics
//! - Jacobian: the analytic [`ForwardModel::coil_parameter_gradient`] (V/m and V/rad).
//! - Columns are scaled by the largest norm they have had so far (Moré 1978, as in MINPACK), which
//!   makes the step independent of the units (metres against radians).
//! - The damped step solves `min ‖J D⁻¹ y + r‖² + λ‖y‖²`, `δ = D⁻¹ y`, by a Householder QR of the
//!   stacked `[J D⁻¹; √λ I]` (n+5 rows × 5), so the normal equations are never squared.
//! - Damping follows Nielsen (1999): on an accepted step λ ← λ·max(⅓, 1 − (2ρ − 1)³), on a
//!   rejected one λ ← λν, ν ← 2ν; one iteration retries with more damping until a step is accepted
//!   (at most [`CalibrationOptions::max_retries`] times).
//! - Two phases per coil: a robust phase with the residuals of channel i at pose j weighted by
//!   `1 / max(|U_ij|, median_j |U_ij|)`, then the plain least squares from where it stopped
//!   ([`CalibrationOptions::robust_start`]). For noise-free data both have the truth as minimiser;
//!   the robust phase keeps the few near-field poses (voltages 100× the median when a coil is
//!   shifted 47 mm towards the sensor layer, Table 2 × 100) from dragging the coil into a wrong
//!   valley. Without it coil 2 of Table 2 × 100 is lost. Steps are also capped at 5 mm / 5° per
//!   iteration (a trust region). The history's residual is always the plain RMS residual, so it
//!   may rise briefly during the robust phase.
//! - Where a coil's Θ is 0 or π (coils 1 and 7 of layout b) the Φ column vanishes; the column
//!   scale then falls back to the Θ column's, the damping keeps ΔΦ at 0, and the next step (off the
//!   pole) restores the rank.
//!
//! Written by hand rather than with the `levenberg-marquardt` crate: the crate runs a solve to
//! the end in one call (the workbench needs one iteration per call, with the coil errors after
//! each), it would treat the 40 unknowns as one dense problem instead of eight independent 5×5
//! blocks with their own damping, and it has no place for the robust first phase. The cost of
//! one iteration (726 poses × 8 coils) is measured in `benches/experiments.rs`
//! (`calibration_iteration_726_poses`, ≈ 1.4 ms on 2 cores).
//!
//! # Orientation error
//! The orientation error of a coil is the angle between its true and its estimated axis (degrees).
//! It has no (Φ, Θ) trap: near Θ = 0 any Φ describes nearly the same axis, so differences of Φ
//! say nothing there.

use crate::sim::direction::{angle_between, angles_from_axis, closest_equivalent};
use crate::sim::pose6::Pose6;
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{ForwardModel, Layout, Pose, SimError};
use glam::DVec3;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// Tolerances of the calibration's Levenberg–Marquardt iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationOptions {
    /// Most iterations ([`Calibration::step`] calls that do work).
    pub max_iterations: usize,
    /// A coil has converged when an accepted step moves its centre less than this (m) and its
    /// angles less than `step_tol_rad`.
    pub step_tol_m: f64,
    /// Angle part of the step criterion, radians.
    pub step_tol_rad: f64,
    /// A coil has converged when an accepted step lowers its cost by less than this fraction.
    pub cost_tol: f64,
    /// A coil has converged when the cosine between its residual vector and every (scaled)
    /// Jacobian column is at most this (MINPACK's gradient test).
    pub gradient_tol: f64,
    /// Initial damping λ, relative to the scaled `JᵀJ` (whose diagonal is at most 1).
    pub initial_lambda: f64,
    /// Rejected trial steps retried with more damping within one iteration.
    pub max_retries: usize,
    /// Longest move of a coil centre in one iteration, m (a trust region: far from the solution
    /// the linearisation of the near-field poses is poor, and long steps lose the coil).
    pub max_step_m: f64,
    /// Largest change of a coil angle pair in one iteration, `√(ΔΦ² + ΔΘ²)`, radians.
    pub max_step_rad: f64,
    /// Start each coil with a robust phase that weighs channel i at pose j by
    /// `1 / max(|U_ij|, median_j |U_ij|)` (relative errors for the strong near-field poses),
    /// then finish with the plain least squares (the maximum-likelihood fit for white noise).
    /// Both have the same minimiser for noise-free data; the robust phase keeps the few poses
    /// close to a coil, whose voltages are 100× the median, from dragging a coil that starts
    /// 50 mm / 50° off into a wrong valley (Table 2 ×100, coil 2).
    pub robust_start: bool,
}

impl Default for CalibrationOptions {
    /// 500 iterations; steps of 1e-12 m and 1e-12 rad; relative cost decrease 1e-15; gradient
    /// cosine 1e-12; λ₀ = 1e-3; 30 retries. Tight because the noise-free check asks for 1e-3 mm
    /// and 1e-3° after calibration; far tighter than that is reached in practice.
    fn default() -> Self {
        Self {
            max_iterations: 500,
            step_tol_m: 1e-12,
            step_tol_rad: 1e-12,
            cost_tol: 1e-15,
            gradient_tol: 1e-12,
            initial_lambda: 1e-3,
            max_retries: 30,
            max_step_m: 0.005,
            max_step_rad: 5f64.to_radians(),
            robust_start: true,
        }
    }
}

/// One line of the calibration history: the state after `iteration` iterations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationRecord {
    /// Iterations done (0 = the nominal layout, before any step).
    pub iteration: usize,
    /// RMS residual over all channels and poses, `√(Σ (U_model − U_measured)² / (n_poses n_coils))`, V.
    pub residual_v: f64,
    /// Σ over the coils of `|r_est − r_true|`, mm; `None` when the true layout is unknown.
    pub coil_position_error_sum_mm: Option<f64>,
    /// Σ over the coils of the angle between the estimated and the true axis, degrees.
    pub coil_orientation_error_sum_deg: Option<f64>,
    /// The largest coil position error, mm.
    pub max_coil_position_error_mm: Option<f64>,
    /// The largest coil axis error, degrees.
    pub max_coil_orientation_error_deg: Option<f64>,
}

/// The pose error of one coil of a layout against the true one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoilError {
    /// `|r_est − r_true|`, mm.
    pub position_mm: f64,
    /// Angle between the estimated and the true axis, degrees.
    pub orientation_deg: f64,
}

/// The measurements of a 6-DOF sensor with `coils` as those of one-coil sensors: at each pose,
/// each sensor coil is a 5-DOF coil at its world position and axis ([`Pose6::coil_in_world`])
/// measuring its own channels of the row (coil-major, `u<c>_<i>_v`). The transmitters' fields do
/// not depend on the sensor frame, so the calibration of their poses from these is the
/// calibration from the 6-DOF data; pose-major, coil c of pose p at `p·C + c`.
pub fn coil_measurements6(
    coils: &[SensorCoilPlacement],
    poses: &[Pose6],
    voltages: &[Vec<f64>],
) -> (Vec<Pose>, Vec<Vec<f64>>) {
    let c = coils.len().max(1);
    let mut out_poses = Vec::with_capacity(poses.len() * c);
    let mut out_voltages = Vec::with_capacity(poses.len() * c);
    for (pose, row) in poses.iter().zip(voltages) {
        let n = row.len() / c;
        for (coil, block) in coils.iter().zip(row.chunks_exact(n.max(1))) {
            let (position, axis) = pose.coil_in_world(coil);
            let (phi, theta) = angles_from_axis(axis).unwrap_or((0.0, 0.0));
            out_poses.push(Pose::new(position, phi, theta));
            out_voltages.push(block.to_vec());
        }
    }
    (out_poses, out_voltages)
}

/// The errors of every coil of `estimate` against `truth` (same coil order).
pub fn coil_errors(estimate: &Layout, truth: &Layout) -> Vec<CoilError> {
    estimate
        .coils
        .iter()
        .zip(&truth.coils)
        .map(|(e, t)| CoilError {
            position_mm: e.position.distance(t.position) * 1e3,
            orientation_deg: angle_between(e.axis(), t.axis()).to_degrees(),
        })
        .collect()
}

/// The shifts of the paper's Table 2 in SI units: per coil `[ΔX, ΔY, ΔZ (m), ΔΦ, ΔΘ (rad)]`
/// (the table gives mm and degrees).
pub fn table2_shifts() -> Vec<[f64; 5]> {
    const DX_MM: [f64; 8] = [
        0.1011, 0.0369, -0.0492, -0.3852, -0.1208, -0.4132, -0.0382, -0.2443,
    ];
    const DY_MM: [f64; 8] = [
        0.2956, -0.1565, -0.4444, 0.3971, 0.4929, 0.3175, 0.1244, 0.1419,
    ];
    const DZ_MM: [f64; 8] = [
        -0.2684, 0.4684, 0.3638, 0.3123, -0.1747, -0.0577, 0.2663, 0.1636,
    ];
    const DPHI_DEG: [f64; 8] = [
        0.0491, 0.3687, -0.3103, 0.4939, 0.3095, -0.2088, 0.2121, -0.2074,
    ];
    const DTHETA_DEG: [f64; 8] = [
        0.3339, -0.2371, -0.4461, 0.0313, -0.3451, -0.3193, -0.1298, -0.0436,
    ];
    (0..8)
        .map(|i| {
            [
                DX_MM[i] * 1e-3,
                DY_MM[i] * 1e-3,
                DZ_MM[i] * 1e-3,
                DPHI_DEG[i].to_radians(),
                DTHETA_DEG[i].to_radians(),
            ]
        })
        .collect()
}

/// Why a coil's iteration stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CoilStatus {
    /// Still iterating.
    Running,
    /// Stopped on a tolerance (step, cost decrease, gradient or an exact fit).
    Converged,
    /// Stopped without meeting a tolerance (iteration limit, or no descent found).
    Stopped,
}

/// The iteration state of one coil's 5-parameter problem.
#[derive(Clone, Debug)]
struct CoilFit {
    /// Absolute parameters `[X, Y, Z (m), Φ, Θ (rad)]`.
    params: [f64; 5],
    /// `Σ_j r_j²` over the poses, V².
    cost: f64,
    lambda: f64,
    nu: f64,
    /// Running maximum of the Jacobian column norms (Moré's scaling).
    scale: [f64; 5],
    status: CoilStatus,
    /// In the robust phase (weighted residuals, see [`CalibrationOptions::robust_start`]).
    robust: bool,
}

/// A step-wise calibration. See the module documentation.
#[derive(Clone, Debug)]
pub struct Calibration {
    nominal: Layout,
    positions: Vec<DVec3>,
    axes: Vec<DVec3>,
    /// `measured[j][i]`: channel i at pose j, volts.
    measured: Vec<Vec<f64>>,
    /// `weights[i][j]`: the robust phase's weight of channel i at pose j.
    weights: Vec<Vec<f64>>,
    options: CalibrationOptions,
    coils: Vec<CoilFit>,
    truth: Option<Layout>,
    history: Vec<CalibrationRecord>,
    iterations: usize,
}

fn coil_params(layout: &Layout, i: usize) -> [f64; 5] {
    let c = &layout.coils[i];
    [c.position.x, c.position.y, c.position.z, c.phi, c.theta]
}

/// `layout` with coil `i` set to the absolute parameters `p`.
fn with_coil(layout: &Layout, i: usize, p: &[f64; 5]) -> Layout {
    let mut l = layout.clone();
    let c = &mut l.coils[i];
    c.position = DVec3::new(p[0], p[1], p[2]);
    c.phi = p[3];
    c.theta = p[4];
    l
}

impl Calibration {
    /// A calibration of `nominal` from `measured[j]` (one voltage per coil, V) at the known sensor
    /// poses `poses[j]`. Starts at the nominal layout (all shifts zero).
    ///
    /// Errors: fewer than 5 poses, a row of the wrong length, non-finite values, a pose at a coil
    /// centre ([`SimError::PoseOnCoil`]), or an invalid layout.
    pub fn new(
        nominal: &Layout,
        poses: &[Pose],
        measured: &[Vec<f64>],
        options: CalibrationOptions,
    ) -> Result<Self, SimError> {
        nominal.validate()?;
        let n_coils = nominal.coils.len();
        if poses.len() != measured.len() {
            return Err(SimError::Mismatch(format!(
                "{} poses but {} rows of voltages: each pose needs one row",
                poses.len(),
                measured.len()
            )));
        }
        if poses.len() < 5 {
            return Err(SimError::Mismatch(format!(
                "{} poses: the calibration needs at least 5 to determine the 5 shifts of a coil",
                poses.len()
            )));
        }
        for (j, (p, u)) in poses.iter().zip(measured).enumerate() {
            if !p.is_finite() {
                return Err(SimError::invalid(
                    format!("pose {}", j + 1),
                    "not a finite pose",
                ));
            }
            if u.len() != n_coils {
                return Err(SimError::Mismatch(format!(
                    "voltage row {} has {} values but the layout has {n_coils} coils",
                    j + 1,
                    u.len()
                )));
            }
            if let Some(i) = u.iter().position(|v| !v.is_finite()) {
                return Err(SimError::invalid(
                    format!("voltage row {}, u{}_v", j + 1, i + 1),
                    "not a finite number",
                ));
            }
        }
        let mut cal = Self {
            nominal: nominal.clone(),
            positions: poses.iter().map(|p| p.position).collect(),
            axes: poses.iter().map(Pose::axis).collect(),
            measured: measured.to_vec(),
            weights: robust_weights(measured, n_coils),
            options,
            coils: Vec::with_capacity(n_coils),
            truth: None,
            history: Vec::new(),
            iterations: 0,
        };
        let model = ForwardModel::new(nominal)?;
        for i in 0..n_coils {
            let (cost, _) = cal.coil_cost(&model, i, false)?;
            cal.coils.push(CoilFit {
                params: coil_params(nominal, i),
                cost,
                lambda: options.initial_lambda,
                nu: 2.0,
                scale: [0.0; 5],
                status: CoilStatus::Running,
                robust: options.robust_start,
            });
        }
        cal.history.push(cal.record());
        Ok(cal)
    }

    /// Enables the error fields of the history (coil errors against `truth`) for the current
    /// record and every later one; call it right after [`Self::new`] to have them from record 0.
    pub fn with_truth(mut self, truth: &Layout) -> Self {
        self.truth = Some(truth.clone());
        // Only the current state's errors can be computed; earlier records would need the past
        // estimates. The usual call is right after `new`, when the history is record 0.
        let last = self.record();
        if let Some(r) = self.history.last_mut() {
            *r = last;
        }
        self
    }

    /// `(Σ_j r_j², Σ_j (w_j r_j)²)` of coil `i` under `model`, `r_j = U_i(pose_j) − measured_ji`,
    /// with the weights of the robust phase (all 1 when `weighted` is false).
    fn coil_cost(
        &self,
        model: &ForwardModel,
        i: usize,
        weighted: bool,
    ) -> Result<(f64, f64), SimError> {
        let mut cost = 0.0;
        let mut weighted_cost = 0.0;
        for (j, (&x, &n)) in self.positions.iter().zip(&self.axes).enumerate() {
            let (u, _) = model
                .coil_parameter_gradient(i, x, n)
                .map_err(|e| match e {
                    SimError::PoseOnCoil { coil, .. } => SimError::PoseOnCoil { pose: j, coil },
                    other => other,
                })?;
            let r = u - self.measured[j][i];
            let w = if weighted { self.weights[i][j] } else { 1.0 };
            cost += r * r;
            weighted_cost += (w * r) * (w * r);
        }
        Ok((cost, weighted_cost))
    }

    /// The layout of the current estimate with coil `i` at `p` (for trials).
    fn trial_model(&self, i: usize, p: &[f64; 5]) -> Option<ForwardModel> {
        // The current layout is valid; only coil i moved (validating the whole layout on every
        // trial made a 1000-coil calibration quadratic in the coils).
        ForwardModel::for_moved_coil(&with_coil(&self.current_layout(), i, p), i).ok()
    }

    /// ONE Levenberg–Marquardt iteration for every coil still running; returns the new history
    /// record. After [`Self::is_finished`] it does nothing and returns the last record.
    pub fn step(&mut self) -> &CalibrationRecord {
        if self.is_finished() {
            return self.history.last().expect("record 0 exists");
        }
        self.iterations += 1;
        let layout = self.current_layout();
        let Ok(model) = ForwardModel::new(&layout) else {
            // The current estimate is always a valid layout (trials are checked), so this is
            // unreachable in practice; stop rather than loop.
            for c in &mut self.coils {
                c.status = CoilStatus::Stopped;
            }
            self.history.push(self.record());
            return self.history.last().expect("just pushed");
        };
        let this = &*self;
        let updated: Vec<CoilFit> = (0..this.coils.len())
            .into_par_iter()
            .map(|i| {
                let mut fit = this.coils[i].clone();
                if fit.status == CoilStatus::Running {
                    this.iterate_coil(&model, i, &mut fit);
                }
                fit
            })
            .collect();
        self.coils = updated;
        if self.iterations >= self.options.max_iterations {
            for c in &mut self.coils {
                if c.status == CoilStatus::Running {
                    c.status = CoilStatus::Stopped;
                }
            }
        }
        self.history.push(self.record());
        self.history.last().expect("just pushed")
    }

    /// The residuals `r_j = w_j (U_i(pose_j) − measured_ji)` of coil `i` under `model` and their
    /// Jacobian `w_j ∂U_i/∂(X_i, Y_i, Z_i, Φ_i, Θ_i)` (n_poses × 5), with the robust weights or
    /// all weights 1.
    fn coil_system(
        &self,
        model: &ForwardModel,
        i: usize,
        robust: bool,
    ) -> Result<(DMatrix<f64>, DVector<f64>), SimError> {
        let n = self.positions.len();
        let mut jac = DMatrix::<f64>::zeros(n, 5);
        let mut res = DVector::<f64>::zeros(n);
        for j in 0..n {
            let (u, g) = model
                .coil_parameter_gradient(i, self.positions[j], self.axes[j])
                .map_err(|e| match e {
                    SimError::PoseOnCoil { coil, .. } => SimError::PoseOnCoil { pose: j, coil },
                    other => other,
                })?;
            let w = if robust { self.weights[i][j] } else { 1.0 };
            res[j] = w * (u - self.measured[j][i]);
            for k in 0..5 {
                jac[(j, k)] = w * g[k];
            }
        }
        Ok((jac, res))
    }

    /// The residuals `U_i(pose_j) − measured_ji` (V) of coil `i`'s channel at the current estimate
    /// and their Jacobian with respect to that coil's `(X_i, Y_i, Z_i, Φ_i, Θ_i)` (V/m, V/rad),
    /// one row per pose: the 5-column block of the calibration's (block-diagonal) Jacobian.
    pub fn residuals_and_jacobian(
        &self,
        coil: usize,
    ) -> Result<(Vec<f64>, Vec<[f64; 5]>), SimError> {
        if coil >= self.coils.len() {
            return Err(SimError::invalid(
                "coil",
                format!("{} is not a coil of the layout", coil + 1),
            ));
        }
        let model = ForwardModel::new(&self.current_layout())?;
        let (jac, res) = self.coil_system(&model, coil, false)?;
        let rows = (0..jac.nrows())
            .map(|j| std::array::from_fn(|k| jac[(j, k)]))
            .collect();
        Ok((res.iter().copied().collect(), rows))
    }

    /// One LM iteration of coil `i` (see the module documentation).
    fn iterate_coil(&self, model: &ForwardModel, i: usize, fit: &mut CoilFit) {
        let o = &self.options;
        let Ok((jac, res)) = self.coil_system(model, i, fit.robust) else {
            fit.status = CoilStatus::Stopped;
            return;
        };
        let cost = res.norm_squared();
        match self.lm_iteration(i, fit, &jac, &res, cost) {
            CoilStatus::Converged if fit.robust => {
                // The robust phase has brought the coil into the basin of the solution: go on
                // with the plain least squares, from fresh damping and scaling.
                fit.robust = false;
                fit.lambda = o.initial_lambda;
                fit.nu = 2.0;
                fit.scale = [0.0; 5];
            }
            status => fit.status = status,
        }
    }

    /// The damped step, its trial and the damping update for the (weighted) residual `res` with
    /// Jacobian `jac` and cost `‖res‖²`. Returns the coil's status after the iteration.
    fn lm_iteration(
        &self,
        i: usize,
        fit: &mut CoilFit,
        jac: &DMatrix<f64>,
        res: &DVector<f64>,
        cost: f64,
    ) -> CoilStatus {
        let o = &self.options;
        if cost == 0.0 {
            return CoilStatus::Converged;
        }
        // Moré's scaling: the largest column norm seen so far; a vanished column (Φ at a pole)
        // borrows the scale of its sibling (Θ), positions likewise.
        for k in 0..5 {
            fit.scale[k] = fit.scale[k].max(jac.column(k).norm());
        }
        let group_max = |a: usize, b: usize| (a..b).map(|k| fit.scale[k]).fold(0.0, f64::max);
        let (pos_max, ang_max) = (group_max(0, 3), group_max(3, 5));
        let scale: [f64; 5] = std::array::from_fn(|k| {
            let floor = if k < 3 { pos_max } else { ang_max } * 1e-8;
            fit.scale[k].max(floor).max(f64::MIN_POSITIVE.sqrt())
        });
        // MINPACK's gradient test: the cosine between the residual and every column.
        let r_norm = cost.sqrt();
        let cosine = (0..5)
            .map(|k| {
                let c = jac.column(k);
                let cn = c.norm();
                if cn == 0.0 {
                    0.0
                } else {
                    c.dot(res).abs() / (cn * r_norm)
                }
            })
            .fold(0.0, f64::max);
        if cosine <= o.gradient_tol {
            return CoilStatus::Converged;
        }
        let mut scaled = jac.clone();
        for (k, s) in scale.iter().enumerate() {
            scaled.column_mut(k).scale_mut(1.0 / s);
        }
        for _ in 0..=o.max_retries {
            let Some(mut delta) = damped_step(&scaled, res, fit.lambda, &scale) else {
                fit.lambda *= fit.nu;
                fit.nu *= 2.0;
                continue;
            };
            // The step cap: a trust region in metres and radians.
            let step_m = DVec3::new(delta[0], delta[1], delta[2]).length();
            let step_rad = delta[3].hypot(delta[4]);
            let shrink = (o.max_step_m / step_m)
                .min(o.max_step_rad / step_rad)
                .min(1.0);
            if shrink < 1.0 {
                delta = delta.map(|v| v * shrink);
            }
            let small_step = step_m * shrink <= o.step_tol_m && step_rad * shrink <= o.step_tol_rad;
            let linear = res + jac * DVector::from_column_slice(&delta);
            let predicted = cost - linear.norm_squared();
            let trial: [f64; 5] = std::array::from_fn(|k| fit.params[k] + delta[k]);
            let (new_plain, new_cost) = self
                .trial_model(i, &trial)
                .and_then(|m| self.coil_cost(&m, i, fit.robust).ok())
                .filter(|(a, b)| a.is_finite() && b.is_finite())
                .unwrap_or((f64::INFINITY, f64::INFINITY));
            let rho = if predicted > 0.0 {
                (cost - new_cost) / predicted
            } else {
                -1.0
            };
            if rho > 0.0 {
                fit.params = trial;
                fit.cost = new_plain;
                fit.lambda *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                fit.nu = 2.0;
                if small_step || cost - new_cost <= o.cost_tol * cost {
                    return CoilStatus::Converged;
                }
                return CoilStatus::Running;
            }
            if small_step {
                // No descent left at the resolution of the step tolerance.
                return CoilStatus::Converged;
            }
            fit.lambda *= fit.nu;
            fit.nu *= 2.0;
        }
        CoilStatus::Stopped
    }

    /// The record of the current state.
    fn record(&self) -> CalibrationRecord {
        let n = (self.positions.len() * self.coils.len()) as f64;
        let residual_v = (self.coils.iter().map(|c| c.cost).sum::<f64>() / n).sqrt();
        let errors = self
            .truth
            .as_ref()
            .map(|t| coil_errors(&self.current_layout(), t));
        let sum = |f: fn(&CoilError) -> f64| errors.as_ref().map(|e| e.iter().map(f).sum::<f64>());
        let max =
            |f: fn(&CoilError) -> f64| errors.as_ref().map(|e| e.iter().map(f).fold(0.0, f64::max));
        CalibrationRecord {
            iteration: self.iterations,
            residual_v,
            coil_position_error_sum_mm: sum(|e| e.position_mm),
            coil_orientation_error_sum_deg: sum(|e| e.orientation_deg),
            max_coil_position_error_mm: max(|e| e.position_mm),
            max_coil_orientation_error_deg: max(|e| e.orientation_deg),
        }
    }

    /// True when every coil has stopped (converged, or hit a limit).
    pub fn is_finished(&self) -> bool {
        self.coils.iter().all(|c| c.status != CoilStatus::Running)
    }

    /// True when every coil stopped on a tolerance.
    pub fn converged(&self) -> bool {
        self.coils.iter().all(|c| c.status == CoilStatus::Converged)
    }

    /// Why each coil stopped (or that it still runs).
    pub fn coil_status(&self) -> Vec<CoilStatus> {
        self.coils.iter().map(|c| c.status).collect()
    }

    /// Iterations done.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The options.
    pub fn options(&self) -> &CalibrationOptions {
        &self.options
    }

    /// Number of sensor poses used.
    pub fn n_poses(&self) -> usize {
        self.positions.len()
    }

    /// The history; record 0 is the nominal layout, record k the state after k iterations.
    pub fn history(&self) -> &[CalibrationRecord] {
        &self.history
    }

    /// The estimated shifts per coil, `[ΔX, ΔY, ΔZ (m), ΔΦ, ΔΘ (rad)]`, relative to the nominal
    /// layout. The angles are the representation of the estimated axis closest to the nominal
    /// angles (in `|ΔΦ| + |ΔΘ|`), so `nominal.shifted(&shifts())` is [`Self::current_layout`]'s
    /// geometry.
    pub fn shifts(&self) -> Vec<[f64; 5]> {
        self.coils
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let n = coil_params(&self.nominal, i);
                let (phi, theta) = closest_equivalent(c.params[3], c.params[4], n[3], n[4]);
                [
                    c.params[0] - n[0],
                    c.params[1] - n[1],
                    c.params[2] - n[2],
                    phi - n[3],
                    theta - n[4],
                ]
            })
            .collect()
    }

    /// The nominal layout shifted by the current estimate.
    pub fn current_layout(&self) -> Layout {
        let mut l = self.nominal.clone();
        for (c, fit) in l.coils.iter_mut().zip(&self.coils) {
            c.position = DVec3::new(fit.params[0], fit.params[1], fit.params[2]);
            c.phi = fit.params[3];
            c.theta = fit.params[4];
        }
        l
    }

    /// The current coil errors against the true layout, when it is known.
    pub fn coil_errors(&self) -> Option<Vec<CoilError>> {
        self.truth
            .as_ref()
            .map(|t| coil_errors(&self.current_layout(), t))
    }

    /// The current RMS residual over all channels and poses, V.
    pub fn residual_v(&self) -> f64 {
        self.history.last().map_or(f64::NAN, |r| r.residual_v)
    }

    /// Steps until finished.
    pub fn run(mut self) -> Self {
        while !self.is_finished() {
            self.step();
        }
        self
    }
}

/// `weights[i][j] = 1 / max(|U_ij|, median_j |U_ij|)`, or 1 where a channel is all zero.
fn robust_weights(measured: &[Vec<f64>], n_coils: usize) -> Vec<Vec<f64>> {
    (0..n_coils)
        .map(|i| {
            let mut mags: Vec<f64> = measured.iter().map(|u| u[i].abs()).collect();
            mags.sort_by(f64::total_cmp);
            let median = mags[mags.len() / 2];
            measured
                .iter()
                .map(|u| {
                    let d = u[i].abs().max(median);
                    if d > 0.0 { 1.0 / d } else { 1.0 }
                })
                .collect()
        })
        .collect()
}

/// The LM step `δ = D⁻¹ y` with `y = argmin ‖A y + r‖² + λ‖y‖²`, `A = J D⁻¹`, by a QR of the
/// stacked `[A; √λ I]`. `None` when the triangular factor is singular.
fn damped_step(
    scaled: &DMatrix<f64>,
    res: &DVector<f64>,
    lambda: f64,
    scale: &[f64; 5],
) -> Option<[f64; 5]> {
    let n = scaled.nrows();
    let mut a = DMatrix::<f64>::zeros(n + 5, 5);
    a.view_mut((0, 0), (n, 5)).copy_from(scaled);
    let s = lambda.sqrt();
    for k in 0..5 {
        a[(n + k, k)] = s;
    }
    let mut b = DVector::<f64>::zeros(n + 5);
    b.rows_mut(0, n).copy_from(&(-res));
    let qr = a.qr();
    qr.q_tr_mul(&mut b);
    let r = qr.r();
    let y = r.solve_upper_triangular(&b.rows(0, 5).into_owned())?;
    if y.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some(std::array::from_fn(|k| y[k] / scale[k]))
}

/// Header of a calibration history CSV.
pub const HISTORY_HEADER: [&str; 6] = [
    "iteration",
    "residual_v",
    "coil_position_error_sum_mm",
    "coil_orientation_error_sum_deg",
    "max_coil_position_error_mm",
    "max_coil_orientation_error_deg",
];

/// The CSV row of one calibration record, in the columns of [`HISTORY_HEADER`] (error columns
/// empty when the true layout is unknown). The one calibration CSV format of the project:
/// `calibrate --history`, `experiment calibration`, the report (which puts the run's shift scale
/// and noise level in front) and the workbench's export all write these rows.
pub fn history_csv_row(r: &CalibrationRecord) -> Vec<String> {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v}"));
    vec![
        r.iteration.to_string(),
        format!("{}", r.residual_v),
        opt(r.coil_position_error_sum_mm),
        opt(r.coil_orientation_error_sum_deg),
        opt(r.max_coil_position_error_mm),
        opt(r.max_coil_orientation_error_deg),
    ]
}

/// Writes a calibration history as CSV ([`HISTORY_HEADER`], [`history_csv_row`]), atomically.
pub fn write_history_csv(
    path: &std::path::Path,
    history: &[CalibrationRecord],
) -> Result<(), SimError> {
    let header: Vec<String> = HISTORY_HEADER.iter().map(|s| s.to_string()).collect();
    crate::sim::csv_io::write_rows(path, &header, history.iter().map(history_csv_row))
}
