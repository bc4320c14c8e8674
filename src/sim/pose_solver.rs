//! The pose solver: least squares over the channels (paper eq. 4) by Levenberg–Marquardt with the
//! analytic Jacobian.
//!
//! Written by hand rather than with the `levenberg-marquardt` crate for two reasons, both measured
//! in `benches/core.rs` (`solve`): speed (fixed 5×5 normal equations on the stack, no dynamic
//! matrices; about 1–3 µs per solve against the 10 µs budget) and numerical control. The axis is
//! not updated through (φ, θ), whose Jacobian loses rank at θ = 0 and θ = π (the φ column
//! vanishes, e.g. at test pose 363), but on the sphere: each step rotates n by a tangent vector
//! `a e1 + b e2` (see [`tangent_basis`]). The minimiser is the same as the paper's (φ, θ)
//! formulation — the model is the same function of (x, n) — but the normal equations stay
//! well-conditioned everywhere. Angles are converted and normalised only in the report.
//!
//! One call of [`PoseSolver::step`] is one LM iteration, so a caller can show progress and stop
//! between iterations. [`solve_with_retries`] implements docs/MODEL.md "Pose solving": start at a given
//! pose, retry from perturbed starts when a solve fails or leaves the half-space z ≥ 0.

use super::channel_buf::ChannelBuf;
use super::direction::{angles_from_axis, rotate_on_sphere, tangent_basis};
use super::error::Result;
use super::forward_model::{ChannelDerivatives, ForwardModel};
use super::pose::Pose;
use glam::DVec3;

/// Tolerances of the LM iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverOptions {
    /// Most iterations of one solve.
    pub max_iterations: usize,
    /// Stop when a step moves the position less than this (m) and the axis less than
    /// `step_tol_rad`.
    pub step_tol_m: f64,
    /// Axis part of the step criterion, radians.
    pub step_tol_rad: f64,
    /// Stop when the cosine between the residual and every Jacobian column is at most this.
    pub gradient_tol: f64,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub cost_tol: f64,
    /// A solve is *converged* only when the RMS residual per channel is at most this (V). A wrong
    /// local minimum stops with a large residual and is reported as not converged.
    pub residual_tol_v: f64,
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            step_tol_m: 1e-12,
            step_tol_rad: 1e-11,
            gradient_tol: 1e-10,
            cost_tol: 1e-12,
            residual_tol_v: 1e-4,
        }
    }
}

impl SolverOptions {
    /// Options for voltages with white noise of standard deviation `sigma_v`: the residual
    /// threshold is 6σ per channel (at the optimum the RMS residual is about σ√((k−5)/k)), and
    /// 10 nV for noise-free data.
    pub fn for_noise_sigma(sigma_v: f64) -> Self {
        Self {
            residual_tol_v: (6.0 * sigma_v).max(1e-8),
            ..Self::default()
        }
    }
}

/// The outcome of one solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// The estimated pose, normalised (θ ∈ [0, π], φ ∈ (−π, π]).
    pub pose: Pose,
    /// `√F` of eq. 4: the 2-norm of the residual vector, volts.
    pub residual_v: f64,
    /// LM iterations taken (summed over all starts by [`solve_with_retries`]).
    pub iterations: usize,
    /// Stopped on the step criterion with an RMS residual below the threshold, within
    /// [`MAX_RANGE_M`] of a coil.
    pub converged: bool,
    /// Number of starts tried (1 when the first start succeeded).
    pub starts: usize,
}

/// State of one iterating solve. See the module documentation. Its per-channel scratch lives on
/// the stack for layouts of up to [`super::channel_buf::INLINE_CHANNELS`] coils, so a solve
/// allocates nothing.
pub struct PoseSolver<'a> {
    model: &'a ForwardModel,
    measured: &'a [f64],
    options: SolverOptions,
    position: DVec3,
    axis: DVec3,
    cost: f64,
    lambda: f64,
    nu: f64,
    iterations: usize,
    finished: Option<bool>,
    /// Whether the solve stopped on its tolerances (at a local minimum, converged or not), not on
    /// the iteration limit or a failed evaluation.
    at_minimum: bool,
    /// `derivs` hold the derivatives at the current estimate (computed by [`Self::new`] for the
    /// first iteration, which would otherwise evaluate the voltages there twice).
    derivs_current: bool,
    derivs: ChannelBuf<ChannelDerivatives>,
    /// Whether a trial step is evaluated with its derivatives (layouts with an exact field model;
    /// see [`Self::step`]); they then go to `trial_derivs`, empty otherwise.
    derivs_at_trials: bool,
    trial_derivs: Vec<ChannelDerivatives>,
    /// With trial derivatives: the next iteration may reuse `derivs` (the Jacobian of the
    /// iteration before) with the voltages of the accepted point, `accepted_voltages` (a chord
    /// step, see [`CHORD_STEP_M`]).
    chord_ready: bool,
    accepted_voltages: Vec<f64>,
    trial: ChannelBuf<f64>,
    /// Whether the acceleration's curvature comes from the model's dipole surrogate (see
    /// [`Self::surrogate_curvature`]); then `curvature` holds its three voltage vectors, empty
    /// otherwise (a dipole solve keeps its scratch small, on the stack).
    surrogate_curvature: bool,
    curvature: Vec<f64>,
    rows: ChannelBuf<[f64; 5]>,
    residuals: ChannelBuf<f64>,
}

/// A step of at most this (m, and [`CHORD_STEP_RAD`] for the axis) from fresh derivatives lets
/// the next iteration of an exact field model keep them (a *chord* step: the Jacobian of the
/// point before with the residual of this one) instead of evaluating its derivatives: a step
/// this small puts the estimate within about `|δ|²/d` (d the distance to the coils, ≥ 1 cm) of
/// the minimum, and the chord's next step differs from Newton's by `|δ|·|δ_J|/d`: both below
/// the step tolerance, so that iteration only confirms convergence, at the cost of voltages
/// rather than derivatives (for a spiral 1.7 against 4.3 µs).
pub const CHORD_STEP_M: f64 = 1e-7;

/// The axis part of [`CHORD_STEP_M`], radians.
pub const CHORD_STEP_RAD: f64 = 1e-6;

/// Whether a tangent step `(δx, δy, δz, a, b)` is small enough for a chord iteration after it.
fn is_chord_step(delta: &[f64; 5]) -> bool {
    DVec3::new(delta[0], delta[1], delta[2]).length() <= CHORD_STEP_M
        && delta[3].hypot(delta[4]) <= CHORD_STEP_RAD
}

/// What one [`PoseSolver::step`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepOutcome {
    /// The iteration ran; call again.
    Running,
    /// The solve has stopped; `converged` as in [`SolveReport`].
    Finished {
        /// Whether it converged.
        converged: bool,
    },
}

impl<'a> PoseSolver<'a> {
    /// Starts a solve of `measured` (one voltage per channel) from `initial`.
    /// Errors when the start is on a coil centre.
    pub fn new(
        model: &'a ForwardModel,
        measured: &'a [f64],
        initial: &Pose,
        options: SolverOptions,
    ) -> Result<Self> {
        let mut slot = None;
        Self::start_in(&mut slot, model, measured, initial, options)?;
        Ok(slot.expect("start_in fills the slot when it succeeds"))
    }

    /// [`Self::new`] written into `slot` (its solver, if any, replaced), `None` there where it
    /// errs. The solver is about 2 KB of stack scratch: returned by value, it was copied on its
    /// way into the caller's `Option` and again into the retry loop, `memmove` 4.4 % of a solve
    /// (`benches/core.rs` `solve`, preset b at −100 dBW, `perf record`); built in place, it is
    /// not moved at all on the solve's path.
    pub fn start_in(
        slot: &mut Option<Self>,
        model: &'a ForwardModel,
        measured: &'a [f64],
        initial: &Pose,
        options: SolverOptions,
    ) -> Result<()> {
        let n = model.n_coils();
        let exact = model.has_exact_channels();
        let surrogate = model.curvature_surrogate().is_some();
        let s = slot.insert(Self {
            model,
            measured,
            options,
            position: initial.position,
            axis: initial.axis(),
            cost: 0.0,
            lambda: -1.0,
            nu: 2.0,
            iterations: 0,
            finished: None,
            at_minimum: false,
            derivs_current: false,
            derivs: ChannelBuf::new(n),
            derivs_at_trials: exact,
            trial_derivs: if exact {
                vec![ChannelDerivatives::default(); n]
            } else {
                Vec::new()
            },
            chord_ready: false,
            accepted_voltages: if exact { vec![0.0; n] } else { Vec::new() },
            trial: ChannelBuf::new(n),
            surrogate_curvature: surrogate,
            curvature: if surrogate {
                vec![0.0; 3 * n]
            } else {
                Vec::new()
            },
            rows: ChannelBuf::new(n),
            residuals: ChannelBuf::new(n),
        });
        // The start's cost from the derivatives the first iteration needs anyway; where they
        // fail, the voltages decide whether the start is an error (on a coil) or only a solve
        // that cannot step.
        if model
            .derivatives_at(s.position, s.axis, &mut s.derivs)
            .is_ok()
        {
            s.derivs_current = true;
            s.cost = s
                .derivs
                .iter()
                .zip(measured)
                .map(|(c, m)| (c.voltage - m) * (c.voltage - m))
                .sum();
        } else {
            match s.cost_at(s.position, s.axis) {
                Ok(cost) => s.cost = cost,
                Err(e) => {
                    *slot = None;
                    return Err(e);
                }
            }
        }
        Ok(())
    }

    fn cost_at(&mut self, position: DVec3, axis: DVec3) -> Result<f64> {
        self.model.voltages_at(position, axis, &mut self.trial)?;
        Ok(self
            .trial
            .iter()
            .zip(self.measured)
            .map(|(u, m)| (u - m) * (u - m))
            .sum())
    }

    /// The second directional derivative of the voltages along `delta` from the coils as dipoles
    /// ([`ForwardModel::curvature_surrogate`]), into the first third of `curvature`, by a central
    /// difference `(U(x + hδ) − 2 U(x) + U(x − hδ))/h²` at `probe = x + hδ`; `false` where a point
    /// is on a coil. With an exact field model the exact probe (see [`Self::step`]) costs as much
    /// as a trial; these are three dipole evaluations. The acceleration is only a proposal (the
    /// step is accepted on the exact cost, and the plain step is tried when it is rejected), so
    /// the surrogate changes the path, not the minimum.
    fn surrogate_curvature(
        &mut self,
        delta: &[f64; 5],
        h: f64,
        probe: (DVec3, DVec3),
        retract: &impl Fn(DVec3, DVec3, &[f64; 5]) -> (DVec3, DVec3),
    ) -> bool {
        let Some(dipoles) = self.model.curvature_surrogate() else {
            return false;
        };
        let n = self.trial.len();
        let (second, rest) = self.curvature.split_at_mut(n);
        let (here, behind) = rest.split_at_mut(n);
        let (mp, mn) = retract(self.position, self.axis, &delta.map(|v| -v * h));
        if dipoles.voltages_at(probe.0, probe.1, second).is_err()
            || dipoles.voltages_at(self.position, self.axis, here).is_err()
            || dipoles.voltages_at(mp, mn, behind).is_err()
        {
            return false;
        }
        for k in 0..n {
            second[k] = (second[k] - 2.0 * here[k] + behind[k]) / (h * h);
        }
        true
    }

    /// The cost at a trial point from its derivatives (into `trial_derivs`), whose voltages are
    /// those of [`Self::cost_at`] up to rounding (`c (B·n)` against `(c B)·n`).
    fn trial_cost_with_derivatives(&mut self, position: DVec3, axis: DVec3) -> Result<f64> {
        self.model
            .derivatives_at(position, axis, &mut self.trial_derivs)?;
        Ok(self
            .trial_derivs
            .iter()
            .zip(self.measured)
            .map(|(c, m)| (c.voltage - m) * (c.voltage - m))
            .sum())
    }

    /// The solver without the shortcuts of exact models (trial derivatives, the surrogate's
    /// curvature), for the test that compares the paths.
    #[cfg(test)]
    fn without_shortcuts(mut self, trial_derivatives: bool, surrogate: bool) -> Self {
        self.derivs_at_trials &= !trial_derivatives;
        self.surrogate_curvature &= !surrogate;
        self
    }

    /// The current estimate (not normalised until the report).
    pub fn current(&self) -> (DVec3, DVec3) {
        (self.position, self.axis)
    }

    /// The current cost `F` (eq. 4), V².
    pub fn cost(&self) -> f64 {
        self.cost
    }

    /// The current damping λ.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// Iterations so far.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// Whether the solve has stopped on its tolerances: at a local minimum of the cost, whether
    /// or not its residual is below the threshold of convergence (`false` while it runs, and
    /// where it stopped on the iteration limit or a failed evaluation).
    pub fn at_minimum(&self) -> bool {
        self.at_minimum
    }

    fn finish(&mut self, by_tolerance: bool) -> StepOutcome {
        let rms = (self.cost / self.measured.len() as f64).sqrt();
        let converged = by_tolerance
            && rms <= self.options.residual_tol_v
            && within_range(self.model, self.position);
        self.finished = Some(converged);
        self.at_minimum = by_tolerance;
        StepOutcome::Finished { converged }
    }

    /// One Levenberg–Marquardt iteration (Nielsen's damping update): builds `JᵀJ` and `Jᵀr` in the
    /// tangent parametrisation `(δx, δy, δz, a, b)`, solves the damped normal equations with
    /// Marquardt scaling, and accepts or rejects the step by its gain ratio.
    pub fn step(&mut self) -> StepOutcome {
        if let Some(converged) = self.finished {
            return StepOutcome::Finished { converged };
        }
        if self.iterations >= self.options.max_iterations {
            return self.finish(false);
        }
        // A chord iteration (see [`CHORD_STEP_M`]): the derivatives of the point before, the
        // voltages of this one. Only one in a row: its own step takes fresh derivatives.
        let chord = std::mem::take(&mut self.chord_ready);
        if !std::mem::take(&mut self.derivs_current) {
            if chord {
                for (d, &u) in self.derivs.iter_mut().zip(&self.accepted_voltages) {
                    d.voltage = u;
                }
            } else if self
                .model
                .derivatives_at(self.position, self.axis, &mut self.derivs)
                .is_err()
            {
                return self.finish(false);
            }
        }
        let (e1, e2) = tangent_basis(self.axis);
        let mut a = [[0.0f64; 5]; 5];
        let mut g = [0.0f64; 5];
        let mut cost = 0.0;
        for (k, (c, m)) in self.derivs.iter().zip(self.measured).enumerate() {
            let r = c.voltage - m;
            cost += r * r;
            let row = c.tangent_row(e1, e2);
            self.rows[k] = row;
            self.residuals[k] = r;
            for i in 0..5 {
                g[i] += row[i] * r;
                for j in i..5 {
                    a[i][j] += row[i] * row[j];
                }
            }
        }
        for i in 0..5 {
            for j in 0..i {
                a[i][j] = a[j][i];
            }
        }
        self.cost = cost;
        let max_diag = (0..5).map(|i| a[i][i]).fold(0.0, f64::max);
        if max_diag == 0.0 || cost == 0.0 {
            return self.finish(true);
        }
        // MINPACK's gradient test: the residual is orthogonal to every Jacobian column to within
        // `gradient_tol` (the cosine of the angle between r and column i).
        let r_norm = cost.sqrt();
        let cosine = (0..5)
            .map(|i| g[i].abs() / (a[i][i].sqrt() * r_norm).max(f64::MIN_POSITIVE))
            .fold(0.0, f64::max);
        if cosine <= self.options.gradient_tol {
            return self.finish(true);
        }
        if self.lambda < 0.0 {
            self.lambda = 1e-9;
        }
        self.iterations += 1;
        let diag: [f64; 5] = std::array::from_fn(|i| a[i][i].max(1e-15 * max_diag));
        // Up to a few damping increases inside one iteration, so that an iteration is a step.
        for round in 0..30 {
            let mut m = a;
            for i in 0..5 {
                m[i][i] += self.lambda * diag[i];
            }
            let Some(chol) = Cholesky5::factor(&m) else {
                self.lambda *= self.nu;
                self.nu *= 2.0;
                continue;
            };
            let delta = chol.solve(&g.map(|v| -v));
            let retract = |p: DVec3, n: DVec3, d: &[f64; 5]| {
                (
                    p + DVec3::new(d[0], d[1], d[2]),
                    rotate_on_sphere(n, e1 * d[3] + e2 * d[4]),
                )
            };
            let norm_d = |d: &[f64; 5]| (0..5).map(|i| diag[i] * d[i] * d[i]).sum::<f64>().sqrt();
            let small_step = DVec3::new(delta[0], delta[1], delta[2]).length()
                <= self.options.step_tol_m
                && delta[3].hypot(delta[4]) <= self.options.step_tol_rad;
            // Geodesic acceleration (Transtrum & Sethna 2012): the second directional derivative
            // of the residuals along δ, by a finite difference, gives a second-order correction
            // `a`. It lets the step follow the curved valleys that a dominant near-field channel
            // makes (e.g. preset g at 21 mm from a coil), where plain LM crawls. With an exact
            // field model the curvature comes from the coils as dipoles
            // ([`Self::surrogate_curvature`]).
            let h = 0.1;
            let probe = delta.map(|v| v * h);
            let (pp, pn) = retract(self.position, self.axis, &probe);
            let mut step = delta;
            let curved = if self.surrogate_curvature {
                self.surrogate_curvature(&delta, h, (pp, pn), &retract)
            } else {
                self.cost_at(pp, pn).is_ok()
            };
            if curved {
                let mut jtr2 = [0.0f64; 5];
                for k in 0..self.rows.len() {
                    let second = if self.surrogate_curvature {
                        self.curvature[k]
                    } else {
                        // Transtrum & Sethna 2012, eq. 15, from the exact probe.
                        let jd: f64 = (0..5).map(|i| self.rows[k][i] * delta[i]).sum();
                        let r_probe = self.trial[k] - self.measured[k];
                        2.0 / h * ((r_probe - self.residuals[k]) / h - jd)
                    };
                    for i in 0..5 {
                        jtr2[i] += self.rows[k][i] * second;
                    }
                }
                let accel = chol.solve(&jtr2.map(|v| -v));
                if 2.0 * norm_d(&accel) <= 0.75 * norm_d(&delta) {
                    step = std::array::from_fn(|i| delta[i] + 0.5 * accel[i]);
                }
            }
            let predicted: f64 = (0..5)
                .map(|i| delta[i] * (self.lambda * diag[i] * delta[i] - g[i]))
                .sum();
            // The accelerated step first; the plain one when that is rejected or gains almost
            // nothing. Near the minimum the finite-difference acceleration is rounding noise of
            // the dominant channel (a 177 V channel beside 0.01 V ones, preset g 21 mm from
            // coil 7), and without the fallback the solve stalled nanometres from the minimum.
            let accelerated = step != delta;
            // With an exact field model the first trial of an iteration is evaluated with its
            // derivatives, which the next iteration needs if it is accepted: one field evaluation
            // fewer an iteration, for 1–1.5 field evaluations wasted on a rejected trial. Only at
            // the first damping round, for a step above the step tolerance and a predicted gain
            // above 10× the cost tolerance (below it the step ends the solve). Counted over 726
            // near starts of the anser board, with the exact probe: 6.6 → 4.3 field and 3.3
            // derivative evaluations a solve; over its −100 dBW map 10.1 → 8.1 and 3.3 (a
            // threshold of 1e-6 of the cost saved half that, none at all wasted more derivatives). Not for the dipole: its path
            // stays the recorded one (tests/reference.rs), and its derivatives cost more.
            let chord_next = self.derivs_at_trials && !chord && is_chord_step(&delta);
            let trial_derivs = self.derivs_at_trials
                && round == 0
                && !small_step
                && !chord_next
                && predicted > 10.0 * self.options.cost_tol * cost;
            let mut best: Option<(DVec3, DVec3, f64, f64, bool)> = None;
            for (index, candidate) in [Some(step), accelerated.then_some(delta)]
                .into_iter()
                .flatten()
                .enumerate()
            {
                let (new_position, new_axis) = retract(self.position, self.axis, &candidate);
                let with_derivs = trial_derivs && index == 0;
                let new_cost = if with_derivs {
                    self.trial_cost_with_derivatives(new_position, new_axis)
                } else {
                    self.cost_at(new_position, new_axis)
                }
                .unwrap_or(f64::INFINITY);
                let rho = if predicted > 0.0 {
                    (cost - new_cost) / predicted
                } else {
                    -1.0
                };
                if rho > 0.0
                    && new_cost.is_finite()
                    && best.is_none_or(|(_, _, c, _, _)| new_cost < c)
                {
                    best = Some((new_position, new_axis, new_cost, rho, with_derivs));
                    if chord_next && !with_derivs {
                        self.accepted_voltages.copy_from_slice(&self.trial);
                    }
                }
                let tiny_gain = cost - new_cost <= self.options.cost_tol * cost;
                if best.is_some() && !tiny_gain {
                    break;
                }
            }
            if let Some((new_position, new_axis, new_cost, rho, with_derivs)) = best {
                if with_derivs {
                    self.derivs.copy_from_slice(&self.trial_derivs);
                    self.derivs_current = true;
                } else {
                    self.chord_ready = chord_next;
                }
                self.position = new_position;
                self.axis = new_axis;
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
                // No descent left at the resolution of the step tolerance.
                return self.finish(true);
            }
            self.lambda *= self.nu;
            self.nu *= 2.0;
        }
        self.finish(true)
    }

    /// Iterates until finished and reports.
    pub fn run(mut self) -> SolveReport {
        while let StepOutcome::Running = self.step() {}
        self.report()
    }

    /// The report of the solve so far.
    pub fn report(&self) -> SolveReport {
        let (phi, theta) = angles_from_axis(self.axis).unwrap_or((0.0, 0.0));
        SolveReport {
            pose: Pose::new(self.position, phi, theta),
            residual_v: self.cost.sqrt(),
            iterations: self.iterations,
            converged: self.finished == Some(true),
            starts: 1,
        }
    }
}

/// The Cholesky factor `L` of a 5×5 symmetric positive definite matrix, `M = L Lᵀ`. It divides by
/// the diagonal rather than multiplying by its reciprocals: those took a 35 301-pose sweep of
/// preset b from 0.20–0.23 to 0.18–0.21 s of CPU (one thread, three alternating runs), but they
/// move the seeded summaries by up to 2e-9 of their value, beyond the 1e-9 of the recorded
/// references (tests/reference.rs).
struct Cholesky5 {
    l: [[f64; 5]; 5],
}

impl Cholesky5 {
    /// Factors `m`; `None` when it is not positive definite.
    fn factor(m: &[[f64; 5]; 5]) -> Option<Self> {
        let mut l = [[0.0f64; 5]; 5];
        for i in 0..5 {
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
        Some(Self { l })
    }

    /// Solves `M x = b`.
    fn solve(&self, b: &[f64; 5]) -> [f64; 5] {
        let l = &self.l;
        let mut y = [0.0f64; 5];
        for i in 0..5 {
            let mut s = b[i];
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s / l[i][i];
        }
        let mut x = [0.0f64; 5];
        for i in (0..5).rev() {
            let mut s = y[i];
            for k in i + 1..5 {
                s -= l[k][i] * x[k];
            }
            x[i] = s / l[i][i];
        }
        x
    }
}

/// One solve from `initial` to the end.
pub fn solve(
    model: &ForwardModel,
    measured: &[f64],
    initial: &Pose,
    options: SolverOptions,
) -> Result<SolveReport> {
    Ok(PoseSolver::new(model, measured, initial, options)?.run())
}

/// How many starts [`retry_starts`] gives.
pub const RETRY_STARTS: usize = 9;

/// The perturbed starts of docs/MODEL.md "Pose solving", after `initial` itself: ±10 mm with ±1°, and φ
/// shifted by ±90°, 180°, 270° and 360°; then the axis reversed, for signals whose sign is lost.
pub fn retry_starts(initial: &Pose) -> [Pose; RETRY_STARTS] {
    let mm = 1e-3;
    let deg = 1f64.to_radians();
    let p = initial.position;
    let shift = DVec3::splat(10.0 * mm);
    let phi_shift = |dphi: f64| Pose::new(p, initial.phi + dphi.to_radians(), initial.theta);
    [
        *initial,
        Pose::new(p + shift, initial.phi + deg, initial.theta + deg),
        Pose::new(p - shift, initial.phi - deg, initial.theta - deg),
        phi_shift(90.0),
        phi_shift(-90.0),
        phi_shift(180.0),
        phi_shift(270.0),
        phi_shift(360.0),
        Pose::new(
            p,
            initial.phi + std::f64::consts::PI,
            std::f64::consts::PI - initial.theta,
        ),
    ]
}

/// A solve that ends farther than this from every coil centre (m) is no measurement, whatever
/// its residual: where the signal is below the noise (σ = 1 mV for preset b at z = 550 mm), the
/// least-squares fit of the noise is at infinity, where the model's voltages vanish and the
/// residual is the noise's own norm, within the threshold; the solver walked out to 1e11 m and
/// reported that as converged. A coil's dipole field 10 m away is 1e-9 of its field at 10 cm:
/// no electromagnetic tracker measures there. A [`PoseSolver`] that ends there has not
/// converged, so [`solve_with_retries`] tries its other starts.
pub const MAX_RANGE_M: f64 = 10.0;

/// Whether `x` is within [`MAX_RANGE_M`] of a coil centre of `model`.
pub fn within_range(model: &ForwardModel, x: DVec3) -> bool {
    (0..model.n_coils())
        .any(|i| (x - model.coil_centre(i)).length_squared() <= MAX_RANGE_M * MAX_RANGE_M)
}

/// docs/MODEL.md "Pose solving": solve from `initial`; when the solve fails, ends with z < 0 or
/// beyond [`MAX_RANGE_M`] of every coil, retry from [`retry_starts`] and keep the first start
/// that converges in the half-space z ≥ 0 within range, else the lowest residual (reported as
/// not converged). Iterations are summed over the starts tried.
pub fn solve_with_retries(
    model: &ForwardModel,
    measured: &[f64],
    initial: &Pose,
    options: SolverOptions,
) -> Result<SolveReport> {
    let mut solver = None;
    // An error leaves `None`: the retries decide (as for a start on a coil).
    let _ = PoseSolver::start_in(&mut solver, model, measured, initial, options);
    solve_with_retries_watched(model, measured, initial, &mut solver, options, |_| None)
}

/// [`solve_with_retries`] with the solve from `initial` already started and a watch on every
/// start's solve. `slot` holds `PoseSolver::new(model, measured, initial, options)`, `None` where
/// that failed, possibly stepped some iterations already (the global search's screening): it is
/// run to its end and the retries follow, its iterations counted from its start; each retry is
/// started in `slot` (so no solver is moved; it holds the last start's at the end). `watch` sees
/// the solver after each of its iterations (and after it has finished), and where it returns a
/// report, that start's solve is abandoned and ends with that report (its iterations counted):
/// the global search abandons a solve that has come into the basin of a minimum it already
/// knows. With `|_| None` and a fresh solver in `slot`, this is [`solve_with_retries`].
pub fn solve_with_retries_watched<'a>(
    model: &'a ForwardModel,
    measured: &'a [f64],
    initial: &Pose,
    slot: &mut Option<PoseSolver<'a>>,
    options: SolverOptions,
    mut watch: impl FnMut(&PoseSolver<'a>) -> Option<SolveReport>,
) -> Result<SolveReport> {
    let mut best: Option<SolveReport> = None;
    let mut iterations = 0;
    let starts = retry_starts(initial);
    for (k, start) in starts.iter().enumerate() {
        if k > 0 {
            // An error leaves `None`: a start on a coil is skipped.
            let _ = PoseSolver::start_in(slot, model, measured, start, options);
        }
        let Some(solver) = slot.as_mut() else {
            continue;
        };
        let mut r = loop {
            let outcome = solver.step();
            if let Some(known) = watch(solver) {
                break SolveReport {
                    iterations: solver.iterations(),
                    ..known
                };
            }
            if let StepOutcome::Finished { .. } = outcome {
                break solver.report();
            }
        };
        iterations += r.iterations;
        r.starts = k + 1;
        let ok = r.converged && r.pose.position.z >= 0.0;
        if ok {
            r.iterations = iterations;
            return Ok(r);
        }
        r.converged = false;
        if best.is_none_or(|b| r.residual_v < b.residual_v) {
            best = Some(r);
        }
    }
    match best {
        Some(mut b) => {
            b.iterations = iterations;
            b.starts = starts.len();
            Ok(b)
        }
        None => PoseSolver::new(model, measured, initial, options).map(|s| s.report()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::field_model::FieldModel;
    use crate::sim::noise::NoiseModel;
    use crate::sim::presets::preset;
    use crate::sim::test_volume::TestVolume;

    /// The shortcuts of exact models end where the plain iteration ends: from near starts, noisy
    /// and noise-free, a solve with trial derivatives, with the dipole surrogate's curvature, or
    /// with both, ends at the plain solve's minimum (the exact model decides every step). Trial
    /// derivatives only reorder evaluations, and the chord iteration after a small step (which
    /// comes with them, [`CHORD_STEP_M`]) keeps the Jacobian of the point before: the same
    /// iterations to 3 % (measured: +1.5 % for preset b as loops at −100 dBW, where a chord
    /// step that does not end the solve is followed by a fresh one). The surrogate changes the
    /// path: at most 30 % more iterations (measured over 726 near starts: +7 % for preset b as
    /// solenoids, +17 % for anser's spirals, for a quarter of the exact field evaluations).
    /// Derivatives kept from a trial that was not the accepted one would send the next iteration
    /// down another path.
    #[test]
    fn exact_model_shortcuts_end_where_the_plain_iteration_ends() {
        for (id, model) in [("b", FieldModel::Loop), ("anser", FieldModel::Spiral)] {
            let mut layout = preset(id).unwrap();
            for c in &mut layout.coils {
                c.model = model;
            }
            let forward = ForwardModel::new(&layout).unwrap();
            let poses = TestVolume::paper().poses;
            for noise in [NoiseModel::None, NoiseModel::Dbw(-100.0)] {
                // Iterations per variant: plain, trial derivatives, surrogate, both.
                let mut iterations = [0usize; 4];
                for (j, truth) in poses.iter().enumerate().step_by(7) {
                    let mut measured = forward.voltages_vec(truth).unwrap();
                    noise.apply(&mut measured, &mut NoiseModel::stream(5, j as u64));
                    let start = Pose::new(
                        truth.position + DVec3::new(0.003, -0.002, 0.002),
                        truth.phi + 0.03,
                        truth.theta - 0.02,
                    );
                    let options = SolverOptions::for_noise_sigma(noise.sigma_v());
                    let run = |off_trial: bool, off_surrogate: bool| {
                        let s = PoseSolver::new(&forward, &measured, &start, options).unwrap();
                        assert!(s.derivs_at_trials && s.surrogate_curvature);
                        s.without_shortcuts(off_trial, off_surrogate).run()
                    };
                    let plain = run(true, true);
                    let error = (plain.pose.position - truth.position).length();
                    let variants = [plain, run(false, true), run(true, false), run(false, false)];
                    for (v, r) in variants.iter().enumerate() {
                        // Within the solver's tolerances of one minimum: a picometre apart where
                        // it is well determined (most trial-derivative ends are identical), up to
                        // 1e-5 of the error the noise makes where the valley is flat and a solve
                        // takes 15–21 iterations (anser seen from 300 mm to the side: 1.3e-8 m
                        // at an error of 6.7 mm, 1.9e-6 of it, was the largest).
                        let moved = (r.pose.position - plain.pose.position).length();
                        assert!(
                            moved <= 1e-12 + 1e-5 * error && r.converged == plain.converged,
                            "{id} {noise:?} pose {j} variant {v}: {moved:e} m from the plain end \
                             (error {error:e} m), converged {} / {}",
                            r.converged,
                            plain.converged
                        );
                        iterations[v] += r.iterations;
                    }
                }
                let ratio = |v: usize| iterations[v] as f64 / iterations[0] as f64;
                assert!(
                    (ratio(1) - 1.0).abs() <= 0.03 && ratio(2) <= 1.3 && ratio(3) <= 1.3,
                    "{id} {noise:?}: iterations plain, trial derivatives, surrogate, both: \
                     {iterations:?}"
                );
            }
        }
    }

    /// `at_minimum` tells a solve that stopped on its tolerances from one cut off by the
    /// iteration limit: from a start 5 mm and 0.05 rad off, noise-free, the full solve stops at
    /// the truth (to 1e-9 m) at a minimum and converged; the same solve limited to one iteration
    /// is neither; and at a wrong minimum (noise 1000× the convergence threshold) a solve stops
    /// at a minimum without converging.
    #[test]
    fn at_minimum_tells_a_stop_on_the_tolerances_from_the_iteration_limit() {
        let forward = ForwardModel::new(&preset("b").unwrap()).unwrap();
        let truth = Pose::new(DVec3::new(0.02, -0.03, 0.2), 0.4, 0.9);
        let measured = forward.voltages_vec(&truth).unwrap();
        let start = Pose::new(
            truth.position + DVec3::new(0.003, 0.004, 0.0),
            truth.phi + 0.05,
            truth.theta - 0.05,
        );
        let options = SolverOptions::default();
        let mut full = PoseSolver::new(&forward, &measured, &start, options).unwrap();
        assert!(!full.at_minimum());
        while let StepOutcome::Running = full.step() {}
        let r = full.report();
        assert!(full.at_minimum() && r.converged, "{r:?}");
        assert!((r.pose.position - truth.position).length() < 1e-9, "{r:?}");
        let one = SolverOptions {
            max_iterations: 1,
            ..options
        };
        let mut cut = PoseSolver::new(&forward, &measured, &start, one).unwrap();
        while let StepOutcome::Running = cut.step() {}
        assert!(!cut.at_minimum() && !cut.report().converged);
        let mut noisy = measured.clone();
        NoiseModel::Dbw(-40.0).apply(&mut noisy, &mut NoiseModel::stream(3, 0));
        let mut wrong = PoseSolver::new(&forward, &noisy, &start, options).unwrap();
        while let StepOutcome::Running = wrong.step() {}
        let rms = wrong.report().residual_v / (noisy.len() as f64).sqrt();
        assert!(
            wrong.at_minimum() && !wrong.report().converged && rms > options.residual_tol_v,
            "rms {rms:e} V, {:?}",
            wrong.report()
        );
    }

    /// The 5×5 Cholesky solve against an independent truth: `M x = b` to 1e-12 of `|M||x|` for
    /// random symmetric positive definite `M = AᵀA + I/10` (condition up to about 10⁴), and
    /// `None` for an indefinite matrix (one negative eigenvalue) and for a singular one.
    #[test]
    fn cholesky5_solves_spd_systems_and_refuses_the_others() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        for _ in 0..500 {
            let a: [[f64; 5]; 5] =
                std::array::from_fn(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)));
            let m: [[f64; 5]; 5] = std::array::from_fn(|i| {
                std::array::from_fn(|j| {
                    (0..5).map(|k| a[k][i] * a[k][j]).sum::<f64>() + if i == j { 0.1 } else { 0.0 }
                })
            });
            let b: [f64; 5] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let x = Cholesky5::factor(&m).expect("positive definite").solve(&b);
            let norm_m = m.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
            let norm_x = x.iter().map(|v| v * v).sum::<f64>().sqrt();
            for i in 0..5 {
                let r = (0..5).map(|j| m[i][j] * x[j]).sum::<f64>() - b[i];
                assert!(
                    r.abs() <= 1e-12 * norm_m * norm_x,
                    "row {i}: residual {r:e}"
                );
            }
        }
        let mut indefinite = [[0.0f64; 5]; 5];
        for (i, row) in indefinite.iter_mut().enumerate() {
            row[i] = if i == 3 { -1.0 } else { 2.0 };
        }
        assert!(Cholesky5::factor(&indefinite).is_none());
        let singular = [[1.0f64; 5]; 5];
        assert!(Cholesky5::factor(&singular).is_none());
    }

    /// The watch of [`solve_with_retries_watched`] ends a start where it says so: a watch that
    /// hands back a converged report after the first iteration ends the whole solve with that
    /// report and one iteration counted; a watch that never answers gives the solve of
    /// [`solve_with_retries`] to the bit.
    #[test]
    fn a_watched_start_ends_with_the_report_its_watch_hands_back() {
        let forward = ForwardModel::new(&preset("b").unwrap()).unwrap();
        let truth = Pose::new(DVec3::new(-0.05, 0.04, 0.25), 1.1, 0.7);
        let measured = forward.voltages_vec(&truth).unwrap();
        let start = Pose::new(truth.position + DVec3::new(0.004, 0.0, -0.003), 1.15, 0.66);
        let options = SolverOptions::default();
        let plain = solve_with_retries(&forward, &measured, &start, options).unwrap();
        let mut first = PoseSolver::new(&forward, &measured, &start, options).ok();
        let unwatched =
            solve_with_retries_watched(&forward, &measured, &start, &mut first, options, |_| None)
                .unwrap();
        assert_eq!(plain.pose.position, unwatched.pose.position);
        assert_eq!(plain.iterations, unwatched.iterations);
        assert!(plain.iterations > 1, "{plain:?}");
        let known = SolveReport {
            pose: truth,
            residual_v: 0.0,
            iterations: 99,
            converged: true,
            starts: 1,
        };
        let mut first = PoseSolver::new(&forward, &measured, &start, options).ok();
        let watched =
            solve_with_retries_watched(&forward, &measured, &start, &mut first, options, |_| {
                Some(known)
            })
            .unwrap();
        assert_eq!(watched.pose.position, truth.position);
        assert_eq!((watched.iterations, watched.converged), (1, true));
    }

    #[test]
    fn a_solver_started_in_place_is_the_one_new_returns_and_a_start_on_a_coil_empties_the_slot() {
        let layout = preset("b").unwrap();
        let forward = ForwardModel::new(&layout).unwrap();
        let truth = Pose::new(DVec3::new(0.03, -0.02, 0.2), 0.4, 1.2);
        let measured = forward.voltages_vec(&truth).unwrap();
        let start = Pose::new(
            truth.position + DVec3::new(0.003, 0.002, -0.004),
            0.45,
            1.15,
        );
        let options = SolverOptions::default();
        let by_value = PoseSolver::new(&forward, &measured, &start, options)
            .unwrap()
            .run();
        // The slot holds another solve first: starting in it replaces that one.
        let mut slot = PoseSolver::new(&forward, &measured, &truth, options).ok();
        PoseSolver::start_in(&mut slot, &forward, &measured, &start, options).unwrap();
        let in_place = slot.take().unwrap().run();
        assert_eq!(in_place.pose, by_value.pose);
        assert_eq!(in_place.iterations, by_value.iterations);
        assert!(
            in_place.iterations > 1 && in_place.converged,
            "{in_place:?}"
        );
        // On coil 1's centre the voltages are singular: an error, and no solver left behind.
        let on_coil = Pose::new(layout.coils[0].position, 0.4, 1.2);
        slot = PoseSolver::new(&forward, &measured, &start, options).ok();
        assert!(PoseSolver::start_in(&mut slot, &forward, &measured, &on_coil, options).is_err());
        assert!(slot.is_none());
    }
}
