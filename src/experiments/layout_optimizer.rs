//! Layout optimisation (paper section 3.3): a generalised pattern search
//! ([`PatternSearch`]) over the 8×5 matrix of coil shifts of eq. 10, minimising F1 or F2
//! ([`Objective`]) under the constraints of a [`Region`] ([`LayoutConstraints`]).
//!
//! Variables: for coil i (0-based) the five shifts `(ΔX_i, ΔY_i, ΔZ_i, ΔΦ_i, ΔΘ_i)` from the start
//! layout are coordinates `5i … 5i+4`, positions in **millimetres** and angles in **degrees**;
//! one mesh size serves both (a mesh of 1 moves a coil by 1 mm or turns it by 1°). Bounds: the
//! region's bounds on the coil centres (converted to shift bounds around the start), and
//! `|ΔΦ_i|, |ΔΘ_i| ≤ angle_bound_deg` (360° by default — angles are periodic, the bound only keeps
//! the numbers finite). Constraints (spacing, outside the test volume) act as an extreme barrier.
//! Internally the distance rules are tightened by 1 nm so that the result still satisfies them
//! after the round trip through a layout file in mm and degrees.
//!
//! The start layout must satisfy the region's constraints: [`LayoutOptimizer::new`] returns an
//! error that lists every violation (no repair; move the coils, or choose the other region).
//!
//! Restarts (basin hopping): the pattern search finds a local minimum; the mean voltage in
//! particular has one near every grid point of the test volume that a coil can approach. When a
//! search has converged and evaluations are left, a new one starts from the best layout so far
//! with [`OptimizerOptions::restart_coils`] random coils moved (seeded; infeasible draws are
//! redrawn), and its result replaces the best only when it is better. The reported best value is
//! therefore never worse than the first search's. Restarts stop when they stop paying: after
//! [`OptimizerOptions::restart_patience`] (5) restarts in a row that each lowered the best value
//! by less than [`RESTART_MIN_GAIN`] (a relative 1e-4), no further one begins.
//!
//! Sufficient decrease: the Monte-Carlo objectives accept a step only when it gains a relative
//! [`MONTE_CARLO_MIN_REL_DECREASE`] (3e-4), the Cramér–Rao ones [`EXPECTED_MIN_REL_DECREASE`]
//! (1e-6); F1 accepts any gain, as MATLAB's `patternsearch` does. The Monte-Carlo objectives
//! also poll opportunistically in batches of [`MONTE_CARLO_POLL_BATCH`] (MATLAB's default poll
//! is opportunistic too) and do not restart by default.
//!
//! Held-out figures ([`LayoutOptimizer::held_out`]): the best layout's objective under the seeds
//! `seed + 1 … seed + 5`, which the search never saw.
//!
//! Work reused between polls: the objective's poses and F2's noise are prepared once
//! ([`ObjectiveEvaluator`]); a poll point moves one coil, so its value is computed from the
//! centre's per-coil cache with only that coil's channel recomputed
//! ([`ObjectiveEvaluator::value_with_moved_coil`]). The poll points of one iteration are
//! evaluated in parallel (rayon).

use super::layout_constraints::{LayoutConstraints, Region};
use super::layout_objective::{
    ChannelCache, DEFAULT_OBJECTIVE_SEED, HeldOut, Objective, ObjectiveEvaluator, held_out,
    held_out_seeds,
};
use super::pattern_search::{PatternSearch, PatternSearchOptions, SearchProblem, StopReason};
use crate::sim::constants::PAPER_NOISE_DBW;
use crate::sim::direction::normalize_angles;
use crate::sim::{Layout, NoiseModel, SimError};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Settings of a [`LayoutOptimizer`]. Mesh sizes in mm (positions) and degrees (angles).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OptimizerOptions {
    /// Stop after this many objective evaluations (the start counts as one).
    pub max_evals: usize,
    /// Seed of F2's noise and of the poll order and search points.
    pub seed: u64,
    /// Initial mesh size, mm and degrees.
    pub initial_mesh: f64,
    /// Stop when the mesh falls below this, mm and degrees.
    pub min_mesh: f64,
    /// Sufficient decrease of a success, relative (see [`PatternSearchOptions`]); 0 for F1,
    /// [`MONTE_CARLO_MIN_REL_DECREASE`] or [`EXPECTED_MIN_REL_DECREASE`] for the others.
    pub min_rel_decrease: f64,
    /// Largest mesh, mm and degrees.
    pub max_mesh: f64,
    /// Mesh factor on success (2).
    pub expansion: f64,
    /// Poll points evaluated together; 0: the complete poll (see [`PatternSearchOptions`]).
    pub poll_batch: usize,
    /// Mesh factor on failure (0.5).
    pub contraction: f64,
    /// Bound on every angle shift `|ΔΦ|, |ΔΘ|`, degrees.
    pub angle_bound_deg: f64,
    /// The noise of F2's measurement (−100 dBW).
    pub noise: NoiseModel,
    /// Random two-coordinate search points per iteration (see [`PatternSearch`]).
    pub search_points: usize,
    /// Try the combined step of all improving coordinates (see [`PatternSearch`]).
    pub combine_steps: bool,
    /// Restarts after the first search has converged (budget permitting): each starts from the
    /// best layout so far with `restart_coils` coils moved at random, and is kept if it ends
    /// better (basin hopping; see the module documentation).
    pub restarts: usize,
    /// Coils moved per restart.
    pub restart_coils: usize,
    /// A moved coil's position changes by up to ± this per axis, mm (uniform); its angles by up to
    /// ±180°.
    pub restart_radius_mm: f64,
    /// The rule that stops restarting once restarts stop paying: after this many consecutive
    /// restarts that each lowered the best value by less than [`RESTART_MIN_GAIN`] (relative),
    /// no further restart begins (0: never stop early; see the module documentation).
    pub restart_patience: usize,
}

/// The relative gain below which a restart counts as not paying (see
/// [`OptimizerOptions::restart_patience`]).
pub const RESTART_MIN_GAIN: f64 = 1e-4;

impl OptimizerOptions {
    /// The defaults for `objective`: F1 is cheap (2178 voltages of one coil per poll point) and
    /// gets a budget of 600 000 evaluations (the first search and about 40 restarts, seconds),
    /// F2 (726 solves per point, about 2 ms) one of 20 000 — under a minute on two free cores in
    /// a release build. The Monte-Carlo forms poll in batches ([`MONTE_CARLO_POLL_BATCH`]),
    /// accept steps that gain [`MONTE_CARLO_MIN_REL_DECREASE`] and do not restart: from preset b
    /// F2 converges after about 10⁴ evaluations.
    pub fn for_objective(objective: Objective) -> Self {
        let max_evals = match objective {
            Objective::MaxVoltage => 600_000,
            o if o.is_monte_carlo() => 20_000,
            _ => 100_000,
        };
        let min_rel_decrease = match objective {
            Objective::MaxVoltage => 0.0,
            o if o.is_monte_carlo() => MONTE_CARLO_MIN_REL_DECREASE,
            _ => EXPECTED_MIN_REL_DECREASE,
        };
        let monte_carlo = objective.is_monte_carlo();
        Self {
            max_evals,
            min_rel_decrease,
            poll_batch: if monte_carlo {
                MONTE_CARLO_POLL_BATCH
            } else {
                0
            },
            // A restart of F2 costs a whole search (about 10⁴ evaluations), and what it could
            // gain lies inside the seed's noise: the Monte-Carlo forms end when the first
            // search converges.
            restarts: if monte_carlo { 0 } else { 40 },
            ..Self::default()
        }
    }
}

impl Default for OptimizerOptions {
    fn default() -> Self {
        Self {
            max_evals: 20_000,
            seed: DEFAULT_OBJECTIVE_SEED,
            initial_mesh: 16.0,
            min_mesh: 1e-3,
            min_rel_decrease: 0.0,
            max_mesh: 256.0,
            expansion: 2.0,
            poll_batch: 0,
            contraction: 0.5,
            angle_bound_deg: 360.0,
            noise: NoiseModel::Dbw(PAPER_NOISE_DBW),
            search_points: 20,
            combine_steps: true,
            restarts: 40,
            restart_coils: 1,
            restart_radius_mm: 300.0,
            restart_patience: 5,
        }
    }
}

/// The sufficient decrease of the Monte-Carlo objectives (F2 and the other `min-*`): a step must
/// gain a relative 3e-4 (0.12 µm on an F2 of 0.4 mm), far inside the spread of F2 between noise
/// seeds (held-out 0.43–0.50 mm). Smaller gains only fit the seed's noise: with 1e-6 the search
/// kept finding gains of a few 1e-5 at 2–8 mm meshes and never converged. Measured from preset b
/// (box, seed 1, with [`MONTE_CARLO_POLL_BATCH`]): converged after 10 168 evaluations at
/// 0.4051 mm (held-out 0.469); 1e-4 converged after 13 063 at 0.4096 mm, 1e-3 after 8 881 at
/// 0.4364 mm (batches of 16).
pub const MONTE_CARLO_MIN_REL_DECREASE: f64 = 3e-4;

/// The poll batch of the Monte-Carlo objectives: the poll stops after the first batch of 32 points
/// that holds a success (see [`PatternSearchOptions::poll_batch`]). An F2 evaluation is 726
/// solves, and the complete poll spends 101 of them on every iteration, most on points that are
/// never used. From preset b (box, seed 1, sufficient decrease 3e-4): the complete poll converged
/// after 19 495 evaluations (0.3737 mm, held-out 0.452), batches of 32 after 10 168 (0.4051 mm,
/// held-out 0.469), of 16 after 11 722 (0.4138 mm, held-out 0.437).
pub const MONTE_CARLO_POLL_BATCH: usize = 32;

/// The sufficient decrease of the Cramér–Rao objectives (smooth and noise-free): a relative 1e-6.
/// Without it the search creeps on gains of 1e-7 per iteration at meshes of 0.01–0.1 mm.
pub const EXPECTED_MIN_REL_DECREASE: f64 = 1e-6;

/// One row of the optimisation history.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OptimizerRecord {
    /// Iteration (0: the start layout).
    pub iteration: usize,
    /// Objective evaluations so far.
    pub evaluations: usize,
    /// Best objective value so far (F1 in 1/V, F2 in m).
    pub best_value: f64,
    /// Mesh size after the iteration, mm and degrees.
    pub mesh_size: f64,
    /// Whether the iteration found a better layout.
    pub improved: bool,
    /// Whether this step began a restart (a new search from a perturbed best layout).
    pub restart: bool,
}

/// Coordinates per coil: ΔX, ΔY, ΔZ (mm), ΔΦ, ΔΘ (deg).
const PER_COIL: usize = 5;

/// The layout of shift vector `x` (mm, degrees) from `start`.
pub fn layout_from_shifts(start: &Layout, x: &[f64]) -> Layout {
    let shifts: Vec<[f64; 5]> = x
        .chunks(PER_COIL)
        .map(|s| {
            [
                s[0] * 1e-3,
                s[1] * 1e-3,
                s[2] * 1e-3,
                s[3].to_radians(),
                s[4].to_radians(),
            ]
        })
        .collect();
    start.shifted(&shifts)
}

/// The search problem: shifts → objective, with the constraints as the barrier.
struct LayoutProblem {
    start: Layout,
    constraints: LayoutConstraints,
    evaluator: ObjectiveEvaluator,
    lower: Vec<f64>,
    upper: Vec<f64>,
    centre: Option<ChannelCache>,
}

impl SearchProblem for LayoutProblem {
    fn lower(&self) -> &[f64] {
        &self.lower
    }
    fn upper(&self) -> &[f64] {
        &self.upper
    }
    fn value(&self, x: &[f64]) -> f64 {
        self.evaluator
            .value(&layout_from_shifts(&self.start, x))
            .unwrap_or(f64::INFINITY)
    }
    fn is_feasible(&self, x: &[f64]) -> bool {
        self.constraints
            .satisfied(&layout_from_shifts(&self.start, x))
    }
    fn trial_value(&self, x: &[f64], changed: &[usize]) -> f64 {
        let coil = changed[0] / PER_COIL;
        match &self.centre {
            Some(cache) if changed.iter().all(|&k| k / PER_COIL == coil) => self
                .evaluator
                .value_with_moved_coil(&layout_from_shifts(&self.start, x), cache, coil)
                .unwrap_or(f64::INFINITY),
            _ => self.value(x),
        }
    }
    fn set_centre(&mut self, x: &[f64], _value: f64) {
        self.centre = self
            .evaluator
            .cache(&layout_from_shifts(&self.start, x))
            .ok();
    }
}

/// A layout optimisation in progress; one [`step`](Self::step) is one poll iteration.
pub struct LayoutOptimizer {
    search: PatternSearch<LayoutProblem>,
    search_options: PatternSearchOptions,
    options: OptimizerOptions,
    objective: Objective,
    region: Region,
    constraints: LayoutConstraints,
    start_value: f64,
    /// Evaluations of the finished searches.
    evaluations_before: usize,
    /// The best point over all searches and its value.
    best_x: Vec<f64>,
    best_value: f64,
    restarts_done: usize,
    /// The best value when the current restart began (`None` for the first search).
    best_at_restart: Option<f64>,
    /// Consecutive finished restarts that gained less than [`RESTART_MIN_GAIN`].
    restarts_without_gain: usize,
    /// Evaluations (over all searches) when the first search converged on the mesh.
    first_converged_at: Option<usize>,
    rng: ChaCha8Rng,
    history: Vec<OptimizerRecord>,
}

impl LayoutOptimizer {
    /// Prepares the optimisation of `start` and evaluates it. Errors when the start violates the
    /// region's constraints (the message lists them), when its objective cannot be evaluated, or
    /// when the options are unusable.
    pub fn new(
        start: &Layout,
        objective: Objective,
        region: Region,
        options: OptimizerOptions,
    ) -> Result<Self, SimError> {
        start.validate()?;
        let constraints = LayoutConstraints::for_region(region, start);
        let violations = constraints.violations(start);
        if !violations.is_empty() {
            return Err(SimError::invalid(
                "start layout",
                format!(
                    "violates the {region} region's constraints: {}",
                    violations.join("; ")
                ),
            ));
        }
        if !(options.angle_bound_deg > 0.0 && options.angle_bound_deg.is_finite()) {
            return Err(SimError::invalid(
                "angle_bound_deg",
                format!("{} must be positive", options.angle_bound_deg),
            ));
        }
        if !(options.restart_radius_mm >= 0.0 && options.restart_radius_mm.is_finite()) {
            return Err(SimError::invalid(
                "restart_radius_mm",
                format!("{} must be a finite number ≥ 0", options.restart_radius_mm),
            ));
        }
        let evaluator =
            ObjectiveEvaluator::new(objective, start.coils.len(), options.seed, options.noise);
        let start_value = evaluator.value(start)?;
        // The distance rules 1 nm stricter inside the search, so that the result survives the
        // mm/degree round trip through a layout file (the bounds have their own 1 nm slack).
        let mut inner = constraints.clone();
        inner.tolerance_m -= 1e-9;
        if !inner.satisfied(start) {
            inner.tolerance_m = constraints.tolerance_m;
        }
        let mut lower = Vec::with_capacity(start.coils.len() * PER_COIL);
        let mut upper = Vec::with_capacity(start.coils.len() * PER_COIL);
        for c in &start.coils {
            for a in 0..3 {
                // The start lies within the bounds: a coordinate on a bound gets a zero-width
                // side, never an inverted interval.
                lower.push(((inner.lower_m[a] - c.position[a]) * 1e3).min(0.0));
                upper.push(((inner.upper_m[a] - c.position[a]) * 1e3).max(0.0));
            }
            for _ in 0..2 {
                lower.push(-options.angle_bound_deg);
                upper.push(options.angle_bound_deg);
            }
        }
        let x0 = vec![0.0; lower.len()];
        let problem = LayoutProblem {
            start: start.clone(),
            constraints: inner,
            evaluator,
            lower,
            upper,
            centre: None,
        };
        let search_options = PatternSearchOptions {
            initial_mesh: options.initial_mesh,
            min_mesh: options.min_mesh,
            max_mesh: options.max_mesh,
            expansion: options.expansion,
            contraction: options.contraction,
            max_evals: options.max_evals,
            search_points: options.search_points,
            combine_steps: options.combine_steps,
            seed: options.seed,
            min_rel_decrease: options.min_rel_decrease,
            poll_batch: options.poll_batch,
        };
        let search = PatternSearch::new(problem, &x0, search_options)?;
        let first = search.last_report();
        let history = vec![OptimizerRecord {
            iteration: 0,
            evaluations: first.evaluations,
            best_value: first.value,
            mesh_size: first.mesh,
            improved: false,
            restart: false,
        }];
        Ok(Self {
            best_x: x0,
            best_value: first.value,
            search,
            search_options,
            options,
            objective,
            region,
            constraints,
            start_value,
            evaluations_before: 0,
            restarts_done: 0,
            best_at_restart: None,
            restarts_without_gain: 0,
            first_converged_at: None,
            rng: ChaCha8Rng::seed_from_u64(options.seed ^ 0x05ee_d4e5_7a27_u64),
            history,
        })
    }

    fn can_restart(&self) -> bool {
        self.restarts_done < self.options.restarts
            && self.evaluations() < self.options.max_evals
            && !self.restarts_stopped_paying()
    }

    /// The stopping rule of [`OptimizerOptions::restart_patience`], counting the restart that
    /// has just finished (if any).
    fn restarts_stopped_paying(&self) -> bool {
        let patience = self.options.restart_patience;
        if patience == 0 {
            return false;
        }
        let mut misses = self.restarts_without_gain;
        if self.search.is_finished()
            && let Some(before) = self.best_at_restart
            && self.best_value > before * (1.0 - RESTART_MIN_GAIN)
        {
            misses += 1;
        }
        misses >= patience
    }

    /// Whether restarting stopped because restarts stopped paying
    /// ([`OptimizerOptions::restart_patience`]).
    pub fn restarts_stopped_early(&self) -> bool {
        self.is_finished()
            && self.restarts_done < self.options.restarts
            && self.evaluations() < self.options.max_evals
    }

    /// A feasible perturbation of the best point: `restart_coils` random coils moved.
    fn perturbed_start(&mut self) -> Vec<f64> {
        let problem = self.search.problem();
        let n_coils = self.best_x.len() / PER_COIL;
        let r = self.options.restart_radius_mm;
        for _ in 0..1000 {
            let mut x = self.best_x.clone();
            let mut coils: Vec<usize> = (0..n_coils).collect();
            coils.shuffle(&mut self.rng);
            for &c in coils.iter().take(self.options.restart_coils.min(n_coils)) {
                for a in 0..PER_COIL {
                    let k = c * PER_COIL + a;
                    let half = if a < 3 { r } else { 180.0 };
                    let v = x[k] + self.rng.random_range(-1.0..=1.0) * half;
                    x[k] = v.clamp(problem.lower[k], problem.upper[k]);
                }
            }
            if problem.is_feasible(&x) {
                return x;
            }
        }
        self.best_x.clone()
    }

    /// Starts the next search from a perturbed best point.
    fn restart(&mut self) {
        if let Some(before) = self.best_at_restart {
            if self.best_value > before * (1.0 - RESTART_MIN_GAIN) {
                self.restarts_without_gain += 1;
            } else {
                self.restarts_without_gain = 0;
            }
        }
        self.best_at_restart = Some(self.best_value);
        let x0 = self.perturbed_start();
        self.restarts_done += 1;
        let mut options = self.search_options;
        options.max_evals = self.options.max_evals - self.evaluations();
        options.seed = self.options.seed.wrapping_add(self.restarts_done as u64);
        let before = self.evaluations();
        // The perturbed point is feasible and inside the bounds, and the options were accepted
        // once: a failure here can only leave the old (finished) search in place, which ends
        // the optimisation.
        if self.search.restart(&x0, options).is_ok() {
            self.evaluations_before = before;
        } else {
            self.restarts_done = self.options.restarts;
        }
    }

    /// One poll iteration (the poll points evaluated in parallel); returns its record. When the
    /// current search has converged and restarts and evaluations are left, the step instead
    /// starts the next search from a perturbed best layout (one evaluation; its record shows the
    /// mesh reset to the initial size). After the optimisation has finished it returns the last
    /// record without evaluating.
    pub fn step(&mut self) -> &OptimizerRecord {
        if self.search.is_finished() && self.can_restart() {
            self.restart();
            self.history.push(OptimizerRecord {
                iteration: self.history.len(),
                evaluations: self.evaluations(),
                best_value: self.best_value,
                mesh_size: self.search.mesh(),
                improved: false,
                restart: true,
            });
        } else if !self.search.is_finished() {
            let r = self.search.step();
            if self.restarts_done == 0
                && self.search.stop_reason() == Some(StopReason::MeshConverged)
            {
                self.first_converged_at = Some(self.evaluations());
            }
            let improved = r.value < self.best_value;
            if improved {
                self.best_value = r.value;
                self.best_x = self.search.best_point().to_vec();
            }
            self.history.push(OptimizerRecord {
                iteration: self.history.len(),
                evaluations: self.evaluations(),
                best_value: self.best_value,
                mesh_size: r.mesh,
                improved,
                restart: false,
            });
        }
        self.history.last().expect("the history holds the start")
    }

    /// Steps until finished; `progress(record)` after each step, returning false cancels
    /// ([`SimError::Cancelled`]; the best layout so far stays available).
    pub fn run_with_progress(
        &mut self,
        mut progress: impl FnMut(&OptimizerRecord) -> bool,
    ) -> Result<(), SimError> {
        while !self.is_finished() {
            let r = *self.step();
            if !progress(&r) {
                return Err(SimError::Cancelled);
            }
        }
        Ok(())
    }

    /// True when the last search has stopped and no restart is left (restarts used up or the
    /// evaluation budget spent).
    pub fn is_finished(&self) -> bool {
        self.search.is_finished() && !self.can_restart()
    }

    /// Why the last search stopped (`None` while it runs).
    pub fn stop_reason(&self) -> Option<StopReason> {
        self.search.stop_reason()
    }

    /// The evaluations (all searches counted) after which the first search converged on the mesh
    /// (`min_mesh`), or `None` when it ended on the budget or still runs.
    pub fn first_search_converged_at(&self) -> Option<usize> {
        self.first_converged_at
    }

    /// Restarts begun so far.
    pub fn restarts_done(&self) -> usize {
        self.restarts_done
    }

    /// The best layout so far, coil angles normalised (θ ∈ [0°, 180°], φ ∈ (−180°, 180°], the
    /// same axes), named after the start with the suffix `-opt-<objective>-<region>`.
    pub fn best_layout(&self) -> Layout {
        let problem = self.search.problem();
        let mut l = layout_from_shifts(&problem.start, &self.best_x);
        for c in &mut l.coils {
            (c.phi, c.theta) = normalize_angles(c.phi, c.theta);
        }
        l.name = format!(
            "{}-opt-{}-{}",
            problem.start.name, self.objective, self.region
        );
        l.description = format!(
            "optimised from layout {} by pattern search: objective {} ({}), region {}, {} evaluations",
            problem.start.name,
            self.objective,
            self.objective.description(),
            self.region,
            self.evaluations()
        );
        l
    }

    /// The objective of [`best_layout`](Self::best_layout) under the 5 held-out seeds
    /// ([`held_out_seeds`] of the run's seed) at the run's noise; a deterministic objective
    /// reports its value for each.
    pub fn held_out(&self) -> Result<HeldOut, SimError> {
        let seeds = held_out_seeds(self.options.seed);
        if self.objective.is_deterministic() {
            // The same value under every seed: the best value itself, to the last bit.
            return Ok(HeldOut {
                values: vec![self.best_value; seeds.len()],
                seeds,
            });
        }
        held_out(
            &self.best_layout(),
            self.objective,
            self.options.noise,
            &held_out_seeds(self.options.seed),
        )
    }

    /// For a CRLB objective, its Monte-Carlo counterpart ([`Objective::monte_carlo_counterpart`])
    /// of the best layout under the held-out seeds: what the expectation predicts, measured.
    pub fn held_out_monte_carlo(&self) -> Option<Result<(Objective, HeldOut), SimError>> {
        let mc = self.objective.monte_carlo_counterpart()?;
        Some(
            held_out(
                &self.best_layout(),
                mc,
                self.options.noise,
                &held_out_seeds(self.options.seed),
            )
            .map(|h| (mc, h)),
        )
    }

    /// The best shifts so far: per coil `[ΔX, ΔY, ΔZ (mm), ΔΦ, ΔΘ (deg)]` from the start.
    pub fn best_shifts(&self) -> Vec<[f64; 5]> {
        self.best_x
            .chunks(PER_COIL)
            .map(|s| [s[0], s[1], s[2], s[3], s[4]])
            .collect()
    }

    /// The best objective value so far (F1 in 1/V, F2 in m).
    pub fn best_value(&self) -> f64 {
        self.best_value
    }

    /// The start layout's objective value.
    pub fn start_value(&self) -> f64 {
        self.start_value
    }

    /// One record per iteration, the start first.
    pub fn history(&self) -> &[OptimizerRecord] {
        &self.history
    }

    /// Objective evaluations so far, over all searches.
    pub fn evaluations(&self) -> usize {
        self.evaluations_before + self.search.evaluations()
    }

    /// The current search's mesh size, mm and degrees.
    pub fn mesh_size(&self) -> f64 {
        self.search.mesh()
    }

    /// The objective.
    pub fn objective(&self) -> Objective {
        self.objective
    }

    /// The region.
    pub fn region(&self) -> Region {
        self.region
    }

    /// The options.
    pub fn options(&self) -> &OptimizerOptions {
        &self.options
    }

    /// The region's constraints (as reported, without the internal 1 nm margin).
    pub fn constraints(&self) -> &LayoutConstraints {
        &self.constraints
    }
}
