//! The 6-DOF pose solver: one least-squares fit of position and rotation over all channels of
//! every sensor coil (docs/MODEL.md "Beyond the paper"), Levenberg–Marquardt on ℝ³ × SO(3) with the analytic
//! Jacobian.
//!
//! The model follows [`super::pose_solver`]: channel `(c, i)` (sensor coil c, transmitter i) is
//! `U_i(x + R o_c, R a_c)` ([`ForwardModel::voltages_at`]); measured voltages are coil-major
//! (`u1_1_v … u1_N_v, u2_1_v …`). The rotation is updated on SO(3), never through angles: each
//! step is `x ← x + δ`, `R ← exp([ω]×) R` with `ω` a rotation vector in the world frame. With
//! `w_c = R o_c` and `n_c = R a_c`, to first order `w_c → w_c + ω × w_c` and `n_c → n_c + ω × n_c`,
//! so the Jacobian row of channel (c, i) is
//!
//! `∂U/∂δ = g_x`, `∂U/∂ω = w_c × g_x + n_c × g_n`,
//!
//! with `g_x = ∂U_i/∂x` and `g_n = ∂U_i/∂n` at the coil's world pose
//! ([`ForwardModel::derivatives_at`]). Any field model that provides those derivatives works
//! unchanged.
//!
//! Observability: with every coil axis parallel the roll about it leaves all voltages unchanged
//! and `JᵀJ` is singular; [`SensorCoilPlacement::check_all`] rejects such sensors. For two coils
//! at an angle α the roll is measured through the difference of their axes, so its noise grows
//! as `σ_axis / (√2 sin(α/2))` (docs/MODEL.md); the Cramér–Rao bound is [`crlb6_at`].
//!
//! One [`Pose6Solver::step`] is one LM iteration (Nielsen's damping update, Marquardt scaling).
//! Without an initial pose, [`initial_pose_from_coils`] solves every coil alone as a 5-DOF
//! sensor (the global search of `solve`) and aligns the sensor frame to those axes and
//! positions (Kabsch).

use super::channel_buf::ChannelBuf;
use super::error::{Result, SimError};
use super::forward_model::{ChannelDerivatives, ForwardModel};
use super::global_search::PreparedSearch;
use super::pose_solver::SolverOptions;
use super::pose6::{Pose6, quat_exp};
use super::sensor_coils::SensorCoilPlacement;
use glam::{DMat3, DQuat, DVec3};

/// Voltages of all channels of a 6-DOF sensor at `pose`, coil-major (`out.len() = C·N`).
pub fn voltages6(
    model: &ForwardModel,
    coils: &[SensorCoilPlacement],
    pose: &Pose6,
    out: &mut [f64],
) -> Result<()> {
    let n = model.n_coils();
    debug_assert_eq!(out.len(), n * coils.len());
    for (coil, block) in coils.iter().zip(out.chunks_exact_mut(n)) {
        let (p, a) = pose.coil_in_world(coil);
        model.voltages_at(p, a, block)?;
    }
    Ok(())
}

/// Voltages and the analytic Jacobian rows `∂U/∂(δx, δy, δz, ωx, ωy, ωz)` (V/m, V/rad; module
/// documentation), coil-major.
pub fn jacobian6(
    model: &ForwardModel,
    coils: &[SensorCoilPlacement],
    pose: &Pose6,
    voltages: &mut [f64],
    rows: &mut [[f64; 6]],
) -> Result<()> {
    let n = model.n_coils();
    // On the stack for up to `INLINE_CHANNELS` transmitters: no allocation an iteration.
    let mut buf = ChannelBuf::<ChannelDerivatives>::new(n);
    for (c, coil) in coils.iter().enumerate() {
        let (p, a) = pose.coil_in_world(coil);
        let w = p - pose.position;
        model.derivatives_at(p, a, &mut buf)?;
        for (i, d) in buf.iter().enumerate() {
            voltages[c * n + i] = d.voltage;
            rows[c * n + i] = row6(d, w, a);
        }
    }
    Ok(())
}

#[inline]
fn row6(d: &ChannelDerivatives, w: DVec3, n: DVec3) -> [f64; 6] {
    let g = d.d_position;
    let r = w.cross(g) + n.cross(d.d_axis);
    [g.x, g.y, g.z, r.x, r.y, r.z]
}

/// The outcome of one 6-DOF solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Solve6Report {
    /// The estimate.
    pub pose: Pose6,
    /// 2-norm of the residual vector, volts.
    pub residual_v: f64,
    /// LM iterations.
    pub iterations: usize,
    /// Stopped on a tolerance with an RMS residual at most `residual_tol_v`.
    pub converged: bool,
}

/// State of one iterating 6-DOF solve (module documentation).
pub struct Pose6Solver<'a> {
    model: &'a ForwardModel,
    coils: &'a [SensorCoilPlacement],
    measured: &'a [f64],
    options: SolverOptions,
    pose: Pose6,
    cost: f64,
    lambda: f64,
    nu: f64,
    iterations: usize,
    finished: Option<bool>,
    voltages: Vec<f64>,
    rows: Vec<[f64; 6]>,
    trial: Vec<f64>,
    /// With an exact field model: the first trial of an iteration is evaluated with its
    /// Jacobian (into `trial` and `trial_rows`), which the next iteration uses when the trial is
    /// accepted (`jacobian_current`), as [`super::pose_solver::PoseSolver`] does: one
    /// evaluation of the derivatives an accepted iteration instead of derivatives and voltages.
    /// Not for dipoles, whose derivatives cost more than their voltages and whose path stays
    /// the one it was.
    jacobian_at_trials: bool,
    trial_rows: Vec<[f64; 6]>,
    jacobian_current: bool,
}

impl<'a> Pose6Solver<'a> {
    /// Starts a solve of `measured` (coil-major, `C·N` values) from `initial`. Errors for a
    /// sensor whose roll is unobservable, a wrong number of voltages or a start on a coil.
    pub fn new(
        model: &'a ForwardModel,
        coils: &'a [SensorCoilPlacement],
        measured: &'a [f64],
        initial: &Pose6,
        options: SolverOptions,
    ) -> Result<Self> {
        if coils.is_empty() {
            return Err(SimError::invalid(
                "sensor",
                "a 6-DOF solve needs [[sensor.coil]] tables",
            ));
        }
        SensorCoilPlacement::check_all(coils)?;
        let m = model.n_coils() * coils.len();
        if measured.len() != m {
            return Err(SimError::Mismatch(format!(
                "{} voltages for a 6-DOF sensor of {} coils × {} transmitters ({m} channels)",
                measured.len(),
                coils.len(),
                model.n_coils()
            )));
        }
        let mut s = Self {
            model,
            coils,
            measured,
            options,
            pose: *initial,
            cost: 0.0,
            lambda: -1.0,
            nu: 2.0,
            iterations: 0,
            finished: None,
            voltages: vec![0.0; m],
            rows: vec![[0.0; 6]; m],
            trial: vec![0.0; m],
            jacobian_at_trials: model.has_exact_channels(),
            trial_rows: Vec::new(),
            jacobian_current: false,
        };
        if s.jacobian_at_trials {
            s.trial_rows = vec![[0.0; 6]; m];
            // The start's cost from the Jacobian the first iteration needs anyway.
            let start = s.pose;
            if s.trial_cost_with_jacobian(&start).is_ok() {
                s.accept_trial_jacobian();
                s.cost = s.squared_residual(&s.voltages);
                return Ok(s);
            }
        }
        s.cost = s.cost_at(&s.pose.clone())?;
        Ok(s)
    }

    fn cost_at(&mut self, pose: &Pose6) -> Result<f64> {
        voltages6(self.model, self.coils, pose, &mut self.trial)?;
        Ok(self
            .trial
            .iter()
            .zip(self.measured)
            .map(|(u, m)| (u - m) * (u - m))
            .sum())
    }

    fn squared_residual(&self, u: &[f64]) -> f64 {
        u.iter()
            .zip(self.measured)
            .map(|(u, m)| (u - m) * (u - m))
            .sum()
    }

    /// The cost at `pose` from its Jacobian, into `trial` and `trial_rows` (its voltages are
    /// those of [`Self::cost_at`] up to rounding).
    fn trial_cost_with_jacobian(&mut self, pose: &Pose6) -> Result<f64> {
        jacobian6(
            self.model,
            self.coils,
            pose,
            &mut self.trial,
            &mut self.trial_rows,
        )?;
        Ok(self.squared_residual(&self.trial))
    }

    /// Makes the trial's voltages and Jacobian the current ones.
    fn accept_trial_jacobian(&mut self) {
        std::mem::swap(&mut self.voltages, &mut self.trial);
        std::mem::swap(&mut self.rows, &mut self.trial_rows);
        self.jacobian_current = true;
    }

    /// The current estimate.
    pub fn current(&self) -> Pose6 {
        self.pose
    }

    /// The current cost (sum of squared residuals), V².
    pub fn cost(&self) -> f64 {
        self.cost
    }

    fn finish(&mut self, by_tolerance: bool) -> super::pose_solver::StepOutcome {
        let rms = (self.cost / self.measured.len() as f64).sqrt();
        // Beyond the coils' range a fit is of the noise alone (as for 5 DOF).
        let converged = by_tolerance
            && rms <= self.options.residual_tol_v
            && super::pose_solver::within_range(self.model, self.pose.position);
        self.finished = Some(converged);
        super::pose_solver::StepOutcome::Finished { converged }
    }

    /// One Levenberg–Marquardt iteration in `(δx, δy, δz, ωx, ωy, ωz)`.
    pub fn step(&mut self) -> super::pose_solver::StepOutcome {
        use super::pose_solver::StepOutcome;
        if let Some(converged) = self.finished {
            return StepOutcome::Finished { converged };
        }
        if self.iterations >= self.options.max_iterations {
            return self.finish(false);
        }
        let pose = self.pose;
        if !std::mem::take(&mut self.jacobian_current)
            && jacobian6(
                self.model,
                self.coils,
                &pose,
                &mut self.voltages,
                &mut self.rows,
            )
            .is_err()
        {
            return self.finish(false);
        }
        let mut a = [[0.0f64; 6]; 6];
        let mut g = [0.0f64; 6];
        let mut cost = 0.0;
        for ((u, m), row) in self.voltages.iter().zip(self.measured).zip(&self.rows) {
            let r = u - m;
            cost += r * r;
            for i in 0..6 {
                g[i] += row[i] * r;
                for j in i..6 {
                    a[i][j] += row[i] * row[j];
                }
            }
        }
        for i in 0..6 {
            for j in 0..i {
                a[i][j] = a[j][i];
            }
        }
        self.cost = cost;
        let max_diag = (0..6).map(|i| a[i][i]).fold(0.0, f64::max);
        if max_diag == 0.0 || cost == 0.0 {
            return self.finish(true);
        }
        let r_norm = cost.sqrt();
        let cosine = (0..6)
            .map(|i| g[i].abs() / (a[i][i].sqrt() * r_norm).max(f64::MIN_POSITIVE))
            .fold(0.0, f64::max);
        if cosine <= self.options.gradient_tol {
            return self.finish(true);
        }
        if self.lambda < 0.0 {
            self.lambda = 1e-9;
        }
        self.iterations += 1;
        let diag: [f64; 6] = std::array::from_fn(|i| a[i][i].max(1e-15 * max_diag));
        for round in 0..30 {
            let mut m = a;
            for i in 0..6 {
                m[i][i] += self.lambda * diag[i];
            }
            let Some(delta) = cholesky_solve(&m, &g.map(|v| -v)) else {
                self.lambda *= self.nu;
                self.nu *= 2.0;
                continue;
            };
            let dp = DVec3::new(delta[0], delta[1], delta[2]);
            let omega = DVec3::new(delta[3], delta[4], delta[5]);
            let small_step = dp.length() <= self.options.step_tol_m
                && omega.length() <= self.options.step_tol_rad;
            let candidate = Pose6::new(pose.position + dp, quat_exp(omega) * pose.rotation);
            let predicted: f64 = (0..6)
                .map(|i| delta[i] * (self.lambda * diag[i] * delta[i] - g[i]))
                .sum();
            // With derivatives only where the next iteration will likely need them: the first
            // damping round, a step above the step tolerance and a gain above 10× the cost
            // tolerance (below them an accepted step ends the solve).
            let with_jacobian = self.jacobian_at_trials
                && round == 0
                && !small_step
                && predicted > 10.0 * self.options.cost_tol * cost;
            let new_cost = if with_jacobian {
                self.trial_cost_with_jacobian(&candidate)
            } else {
                self.cost_at(&candidate)
            }
            .unwrap_or(f64::INFINITY);
            let rho = if predicted > 0.0 {
                (cost - new_cost) / predicted
            } else {
                -1.0
            };
            if rho > 0.0 && new_cost.is_finite() {
                if with_jacobian {
                    self.accept_trial_jacobian();
                }
                self.pose = candidate;
                self.cost = new_cost;
                self.lambda *= 0.1f64.max(1.0 - (2.0 * rho - 1.0).powi(3));
                self.nu = 2.0;
                let tiny_gain = cost - new_cost <= self.options.cost_tol * cost;
                if small_step || tiny_gain {
                    return self.finish(true);
                }
                return StepOutcome::Running;
            }
            if small_step {
                return self.finish(true);
            }
            self.lambda *= self.nu;
            self.nu *= 2.0;
        }
        self.finish(true)
    }

    /// Iterates until finished and reports.
    pub fn run(mut self) -> Solve6Report {
        while let super::pose_solver::StepOutcome::Running = self.step() {}
        self.report()
    }

    /// The report of the solve so far.
    pub fn report(&self) -> Solve6Report {
        Solve6Report {
            pose: self.pose,
            residual_v: self.cost.sqrt(),
            iterations: self.iterations,
            converged: self.finished == Some(true),
        }
    }
}

/// Solves `m x = b` for a symmetric positive definite 6×6 `m` by Cholesky; `None` when `m` is
/// not positive definite.
fn cholesky_solve(m: &[[f64; 6]; 6], b: &[f64; 6]) -> Option<[f64; 6]> {
    let mut l = [[0.0f64; 6]; 6];
    for i in 0..6 {
        for j in 0..=i {
            let mut s = m[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                if s.is_nan() || s <= 0.0 {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0f64; 6];
    for i in 0..6 {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0f64; 6];
    for i in (0..6).rev() {
        let mut s = y[i];
        for k in i + 1..6 {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    Some(x)
}

/// One 6-DOF solve from `initial`; when it does not converge (an end beyond
/// [`super::pose_solver::MAX_RANGE_M`] of every coil does not), again from starts 10 mm and 1°
/// away (as the model's (docs/MODEL.md) retries), keeping the first that converges, else the
/// lowest residual.
pub fn solve6(
    model: &ForwardModel,
    coils: &[SensorCoilPlacement],
    measured: &[f64],
    initial: &Pose6,
    options: SolverOptions,
) -> Result<Solve6Report> {
    let shift = DVec3::splat(0.01);
    let tilt = DVec3::new(1.0, -1.0, 1.0).normalize() * 1f64.to_radians();
    let starts = [
        *initial,
        Pose6::new(initial.position + shift, quat_exp(tilt) * initial.rotation),
        Pose6::new(initial.position - shift, quat_exp(-tilt) * initial.rotation),
    ];
    let mut best: Option<Solve6Report> = None;
    let mut iterations = 0;
    for start in &starts {
        let Ok(solver) = Pose6Solver::new(model, coils, measured, start, options) else {
            continue;
        };
        let mut r = solver.run();
        iterations += r.iterations;
        r.iterations = iterations;
        if r.converged {
            return Ok(r);
        }
        if best.is_none_or(|b| r.residual_v < b.residual_v) {
            best = Some(r);
        }
    }
    match best {
        Some(b) => Ok(b),
        // No start could be evaluated: report the reason of the first.
        None => Pose6Solver::new(model, coils, measured, initial, options).map(|s| s.report()),
    }
}

/// The sensor pose without an initial guess: every coil's channels are solved alone as a 5-DOF
/// sensor ([`PreparedSearch::solve`]; `search` is prepared for `model` once, by
/// [`super::global_search::GlobalSearch::prepare`], since its lattices do not depend on the
/// measurement, and serves every row and coil), giving its world position `p_c` and axis `n_c`;
/// the rotation is the one that best turns the sensor-frame axes `a_c` onto `n_c` and the offsets
/// `o_c − ō` onto `p_c − p̄` (Kabsch: the SVD of `Σ n_c a_cᵀ + Σ (p_c−p̄)(o_c−ō)ᵀ/L²`, `L` = 10 mm,
/// a proper rotation), and the position the mean of `p_c − R o_c`.
pub fn initial_pose_from_coils(
    model: &ForwardModel,
    coils: &[SensorCoilPlacement],
    measured: &[f64],
    search: &PreparedSearch<'_>,
    options: SolverOptions,
) -> Result<Pose6> {
    SensorCoilPlacement::check_all(coils)?;
    let n = model.n_coils();
    if measured.len() != n * coils.len() {
        return Err(SimError::Mismatch(format!(
            "{} voltages for {} × {} channels",
            measured.len(),
            coils.len(),
            n
        )));
    }
    let mut found = Vec::with_capacity(coils.len());
    for block in measured.chunks_exact(n) {
        let r = search.solve(block, options)?;
        found.push((r.pose.position, r.pose.axis()));
    }
    let p_mean = found.iter().map(|f| f.0).sum::<DVec3>() / coils.len() as f64;
    let o_mean = coils.iter().map(|c| c.offset_m).sum::<DVec3>() / coils.len() as f64;
    let scale = 1.0 / (0.01 * 0.01);
    let mut b = nalgebra::Matrix3::<f64>::zeros();
    let v = |d: DVec3| nalgebra::Vector3::new(d.x, d.y, d.z);
    for (coil, (p, axis)) in coils.iter().zip(&found) {
        b += v(*axis) * v(coil.axis).transpose();
        b += v(*p - p_mean) * v(coil.offset_m - o_mean).transpose() * scale;
    }
    let svd = b.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(SimError::invalid(
            "sensor",
            "the coils' axes could not be aligned",
        ));
    };
    let d = (u * vt).determinant().signum();
    let r = u * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, d)) * vt;
    let m = DMat3::from_cols_array(&[
        r[(0, 0)],
        r[(1, 0)],
        r[(2, 0)],
        r[(0, 1)],
        r[(1, 1)],
        r[(2, 1)],
        r[(0, 2)],
        r[(1, 2)],
        r[(2, 2)],
    ]);
    let rotation = DQuat::from_mat3(&m).normalize();
    let position = found
        .iter()
        .zip(coils)
        .map(|((p, _), c)| *p - rotation * c.offset_m)
        .sum::<DVec3>()
        / coils.len() as f64;
    Ok(Pose6::new(position, rotation))
}

/// `solve --init` of a 6-DOF sensor, as the 5-DOF
/// [`super::global_search::solve_from_guess`]: [`solve6`] from `initial`; when that does not
/// converge, or no start from it could be evaluated (a coil at a transmitter's centre), again from
/// the coils' own 5-DOF solutions ([`initial_pose_from_coils`] over `search()`, prepared on first
/// need) and the better of the two: the second's end when it converged or has the lower
/// residual. Where the second cannot be made, the first stands (or its error).
pub fn solve6_from_guess<'p, 'm: 'p>(
    model: &ForwardModel,
    coils: &[SensorCoilPlacement],
    measured: &[f64],
    initial: &Pose6,
    options: SolverOptions,
    search: impl FnOnce() -> &'p PreparedSearch<'m>,
) -> Result<Solve6Report> {
    let from_coils = |search: &PreparedSearch<'_>| {
        let start = initial_pose_from_coils(model, coils, measured, search, options)?;
        solve6(model, coils, measured, &start, options)
    };
    let r = match solve6(model, coils, measured, initial, options) {
        Ok(r) if r.converged => return Ok(r),
        Ok(r) => r,
        Err(e) => return from_coils(search()).or(Err(e)),
    };
    Ok(match from_coils(search()) {
        Ok(s) if s.converged || s.residual_v < r.residual_v => s,
        _ => r,
    })
}

/// Cramér–Rao standard deviations of a 6-DOF pose for white noise σ (V) per channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crlb6 {
    /// Of x, y, z, metres.
    pub position_m: [f64; 3],
    /// Of the small rotations about the world x, y and z axes, radians.
    pub rotation_rad: [f64; 3],
    /// Of the roll about the sensor's mean coil axis, radians.
    pub roll_rad: f64,
}

/// The Cramér–Rao bound at `pose`: the covariance `σ² (JᵀJ)⁻¹` of the unbiased estimators of
/// `(δx, δy, δz, ωx, ωy, ωz)` ([`jacobian6`]); the roll std is `√(mᵀ Σ_ω m)` with `m` the
/// world mean axis `R ā`. `None` where `JᵀJ` is singular (an unobservable roll) by the scale-free
/// test of [`super::fisher_inverse::inverse_normal_matrix`]; an error on a transmitter's centre.
pub fn crlb6_at(
    model: &ForwardModel,
    coils: &[SensorCoilPlacement],
    pose: &Pose6,
    sigma_v: f64,
) -> Result<Option<Crlb6>> {
    let m = model.n_coils() * coils.len();
    let mut u = vec![0.0; m];
    let mut rows = vec![[0.0; 6]; m];
    jacobian6(model, coils, pose, &mut u, &mut rows)?;
    let mut info = nalgebra::Matrix6::<f64>::zeros();
    for r in &rows {
        let j = nalgebra::Vector6::from_column_slice(r);
        info += j * j.transpose();
    }
    let Some(inverse) = super::fisher_inverse::inverse_normal_matrix(&info) else {
        return Ok(None);
    };
    let cov = inverse * (sigma_v * sigma_v);
    let Some(axis) = SensorCoilPlacement::mean_axis(coils) else {
        return Ok(None);
    };
    let w = pose.rotation * axis;
    let wv = nalgebra::Vector3::new(w.x, w.y, w.z);
    let rot = cov.fixed_view::<3, 3>(3, 3);
    let roll_var = (wv.transpose() * rot * wv)[(0, 0)];
    Ok(Some(Crlb6 {
        position_m: std::array::from_fn(|i| cov[(i, i)].sqrt()),
        rotation_rad: std::array::from_fn(|i| cov[(i + 3, i + 3)].sqrt()),
        roll_rad: roll_var.max(0.0).sqrt(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::field_model::FieldModel;
    use crate::sim::noise::NoiseModel;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// With an exact field model the trial's Jacobian only saves evaluations: from near starts
    /// (3 mm, 2° off), noise-free and at −100 dBW, the solve ends where the plain iteration
    /// (Jacobian at every iterate, trials by voltages) ends — within a picometre, or 1e-5 of the
    /// noise's error — in as many iterations to 3 % (a trial's voltages from its derivatives
    /// differ from `voltages_at`'s by rounding, which can reorder the last steps).
    #[test]
    fn exact_model_trial_jacobians_end_where_the_plain_iteration_ends() {
        let mut layout = super::super::layout_file::load_layout(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/presets/b-6dof.toml"
        )))
        .unwrap();
        for c in &mut layout.coils {
            c.model = FieldModel::Loop;
        }
        let model = ForwardModel::new(&layout).unwrap();
        let coils = &layout.sensor_coils;
        let m = model.n_coils() * coils.len();
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for noise in [NoiseModel::None, NoiseModel::from_dbw(Some(-100.0))] {
            let opts = SolverOptions::for_noise_sigma(noise.sigma_v());
            let (mut it_fast, mut it_plain) = (0, 0);
            for j in 0..80 {
                let truth = Pose6::from_zyz(
                    DVec3::new(
                        rng.random_range(-0.15..0.15),
                        rng.random_range(-0.15..0.15),
                        rng.random_range(0.08..0.4),
                    ),
                    rng.random_range(-3.1..3.1),
                    rng.random_range(0.05..3.09),
                    rng.random_range(-3.1..3.1),
                );
                let mut u = vec![0.0; m];
                voltages6(&model, coils, &truth, &mut u).unwrap();
                noise.apply_indexed(&mut u, 3, j);
                let start = Pose6::new(
                    truth.position + DVec3::new(0.002, -0.002, 0.001),
                    quat_exp(DVec3::new(0.02, -0.02, 0.01)) * truth.rotation,
                );
                let fast = Pose6Solver::new(&model, coils, &u, &start, opts).unwrap();
                assert!(fast.jacobian_at_trials);
                let mut plain = Pose6Solver::new(&model, coils, &u, &start, opts).unwrap();
                plain.jacobian_at_trials = false;
                let (a, b) = (fast.run(), plain.run());
                assert!(a.converged && b.converged, "pose {j}");
                let err = (b.pose.position - truth.position).length();
                let apart = (a.pose.position - b.pose.position).length();
                assert!(
                    apart <= 1e-12 + 1e-5 * err,
                    "pose {j}: {apart} m apart, error {err} m"
                );
                it_fast += a.iterations;
                it_plain += b.iterations;
            }
            assert!(
                it_fast as f64 <= 1.03 * it_plain as f64,
                "{it_fast} iterations against {it_plain}"
            );
        }
    }
}
