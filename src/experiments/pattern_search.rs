//! Generalised pattern search (GPS) over a bounded box with a constraint callback — the method of
//! MATLAB's `patternsearch` that the paper used for the layout optimisation (section 3.3).
//!
//! Torczon (1997), "On the convergence of pattern search algorithms"; Audet & Dennis (2003),
//! "Analysis of generalized pattern searches". Each iteration ([`PatternSearch::step`]):
//!
//! 1. **Poll.** The 2n points `x ± Δ·s_k·e_k` (mesh size Δ, per-coordinate scale `s_k`, the
//!    positive basis `[I, −I]` of MATLAB's "GPS Positive basis 2N"). A poll step that would cross
//!    a bound stops at the bound (so the search can reach a bound exactly); a point that does not
//!    move is skipped. Points that violate the constraint callback are *rejected without being
//!    evaluated* (the extreme barrier: f = +∞ outside the feasible set). The poll is *complete*
//!    by default: every poll point is evaluated, in parallel (rayon), and the best one is taken.
//!    With [`PatternSearchOptions::poll_batch`] it is *opportunistic*: the points, in a seeded
//!    random order, are evaluated in batches of that size, and the poll stops after the first
//!    batch that holds a success (the best of the points evaluated is taken). The batch size
//!    is fixed, not the thread count, so the result does not depend on the number of threads.
//! 2. **Search** (optional, GPS's "search step": any finite set of trial points may be added
//!    without harming the convergence theory): `search_points` points that move two randomly
//!    chosen coordinates by ±Δ·s at once (seeded ChaCha8), evaluated together with the poll.
//!    These diagonal moves let the iterate slide along a constraint boundary that is not aligned
//!    with the coordinate axes, where the coordinate poll alone stalls (the classic limitation of
//!    GPS with the extreme barrier).
//! 3. **Combined step** (optional): when several coordinates improved, the point that takes each
//!    improving coordinate's better step at once is evaluated too and kept if it is better still.
//!    On (nearly) separable objectives — the mean voltage F1 is a sum over coils — this moves
//!    every coil in one iteration instead of one coordinate.
//! 4. **Mesh update.** Success (a point strictly below the centre's value): move there and expand
//!    the mesh (×`expansion`, at most `max_mesh`). Failure: contract it (×`contraction`).
//!
//! The search stops when the mesh falls below `min_mesh` (the GPS stationarity measure) or when
//! `max_evals` evaluations are spent (the last poll is truncated to the remaining budget, in the
//! seeded random poll order). NaN values count as +∞.

use crate::sim::SimError;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// A bounded minimisation problem for [`PatternSearch`].
///
/// Only [`lower`](Self::lower), [`upper`](Self::upper) and [`value`](Self::value) are required.
/// A problem that can evaluate a point faster when it knows which coordinates differ from the
/// current centre overrides [`trial_value`](Self::trial_value) and keeps its cache in
/// [`set_centre`](Self::set_centre).
pub trait SearchProblem: Sync {
    /// Lower bounds, one per coordinate (may be `-inf`).
    fn lower(&self) -> &[f64];
    /// Upper bounds, one per coordinate (may be `+inf`).
    fn upper(&self) -> &[f64];
    /// The objective at `x`; `+inf` (or NaN) where it cannot be evaluated.
    fn value(&self, x: &[f64]) -> f64;
    /// Whether `x` satisfies the (nonlinear) constraints; infeasible points are never evaluated.
    fn is_feasible(&self, x: &[f64]) -> bool {
        let _ = x;
        true
    }
    /// Poll step of coordinate `k` is `Δ · scale(k)`; 1 by default.
    fn scale(&self, k: usize) -> f64 {
        let _ = k;
        1.0
    }
    /// The objective at a trial point `x` that differs from the current centre only in the
    /// coordinates `changed`. By default [`value`](Self::value).
    fn trial_value(&self, x: &[f64], changed: &[usize]) -> f64 {
        let _ = changed;
        self.value(x)
    }
    /// Called once at the start and whenever the centre moves to `x` (with its value).
    fn set_centre(&mut self, x: &[f64], value: f64) {
        let _ = (x, value);
    }
}

/// A [`SearchProblem`] from closures: an objective and an optional constraint.
pub struct FnProblem<F, C> {
    lower: Vec<f64>,
    upper: Vec<f64>,
    objective: F,
    constraint: C,
}

impl<F: Fn(&[f64]) -> f64 + Sync> FnProblem<F, fn(&[f64]) -> bool> {
    /// An unconstrained problem in the box `[lower, upper]`.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>, objective: F) -> Self {
        fn always(_: &[f64]) -> bool {
            true
        }
        Self {
            lower,
            upper,
            objective,
            constraint: always,
        }
    }
}

impl<F: Fn(&[f64]) -> f64 + Sync, C: Fn(&[f64]) -> bool + Sync> FnProblem<F, C> {
    /// The same problem with a feasibility callback (true = feasible).
    pub fn with_constraint<C2: Fn(&[f64]) -> bool + Sync>(
        self,
        constraint: C2,
    ) -> FnProblem<F, C2> {
        FnProblem {
            lower: self.lower,
            upper: self.upper,
            objective: self.objective,
            constraint,
        }
    }
}

impl<F: Fn(&[f64]) -> f64 + Sync, C: Fn(&[f64]) -> bool + Sync> SearchProblem for FnProblem<F, C> {
    fn lower(&self) -> &[f64] {
        &self.lower
    }
    fn upper(&self) -> &[f64] {
        &self.upper
    }
    fn value(&self, x: &[f64]) -> f64 {
        (self.objective)(x)
    }
    fn is_feasible(&self, x: &[f64]) -> bool {
        (self.constraint)(x)
    }
}

/// Settings of a [`PatternSearch`]. Mesh sizes are in the units of the coordinates (times their
/// [`SearchProblem::scale`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PatternSearchOptions {
    /// Initial mesh size Δ₀.
    pub initial_mesh: f64,
    /// Stop when Δ falls below this.
    pub min_mesh: f64,
    /// Δ never grows beyond this.
    pub max_mesh: f64,
    /// Mesh factor after a successful iteration (MATLAB's default 2).
    pub expansion: f64,
    /// Mesh factor after an unsuccessful iteration (MATLAB's default 0.5).
    pub contraction: f64,
    /// Stop after this many objective evaluations (the start point counts as one).
    pub max_evals: usize,
    /// Random two-coordinate search points per iteration (0: pure coordinate poll).
    pub search_points: usize,
    /// Try the combined step of all improving coordinates (see the module documentation).
    pub combine_steps: bool,
    /// Seed of the poll order and of the search points.
    pub seed: u64,
    /// Sufficient decrease: a trial point counts as a success only when its value is below
    /// `f(x) − min_rel_decrease · |f(x)|` (0: any decrease, plain GPS). A positive share stops
    /// the search from creeping at small meshes on gains below what matters, so the mesh
    /// contracts and the search converges (a relative form of the forcing function of
    /// Kolda, Lewis & Torczon 2003, section 3.7).
    pub min_rel_decrease: f64,
    /// Poll points evaluated together, in the seeded poll order; the poll stops after the first
    /// batch that holds a success (an opportunistic poll, as MATLAB's default `CompletePoll`
    /// off, in batches of a fixed size so that the result does not depend on the threads).
    /// 0: the complete poll.
    pub poll_batch: usize,
}

impl Default for PatternSearchOptions {
    fn default() -> Self {
        Self {
            initial_mesh: 1.0,
            min_mesh: 1e-6,
            max_mesh: 1e6,
            expansion: 2.0,
            contraction: 0.5,
            max_evals: 100_000,
            search_points: 0,
            combine_steps: true,
            seed: 1,
            min_rel_decrease: 0.0,
            poll_batch: 0,
        }
    }
}

/// Why a search stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// The mesh fell below `min_mesh`: no mesh neighbour improves (a GPS stationary point at
    /// that resolution).
    MeshConverged,
    /// `max_evals` evaluations were spent.
    EvaluationBudget,
}

/// What one iteration did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterationReport {
    /// 1-based iteration number (0 for the start).
    pub iteration: usize,
    /// Objective evaluations so far, the start point included.
    pub evaluations: usize,
    /// Best value so far (the centre's).
    pub value: f64,
    /// The mesh size after the iteration's update.
    pub mesh: f64,
    /// Whether the iteration moved the centre.
    pub improved: bool,
}

struct Trial {
    x: Vec<f64>,
    changed: Vec<usize>,
    /// `(coordinate, signed step)` of a poll point; `None` for a search point.
    poll: Option<(usize, f64)>,
}

/// A generalised pattern search in progress; one [`step`](Self::step) is one poll iteration.
pub struct PatternSearch<P: SearchProblem> {
    problem: P,
    options: PatternSearchOptions,
    x: Vec<f64>,
    value: f64,
    mesh: f64,
    evaluations: usize,
    iteration: usize,
    rng: ChaCha8Rng,
    stop: Option<StopReason>,
    last: IterationReport,
}

fn clean(v: f64) -> f64 {
    if v.is_nan() { f64::INFINITY } else { v }
}

impl<P: SearchProblem> PatternSearch<P> {
    /// Starts a search at `x0` and evaluates it. Errors when the options are not usable, when
    /// the dimensions disagree, or when `x0` is outside the bounds or infeasible (the search
    /// moves only between feasible points).
    pub fn new(problem: P, x0: &[f64], options: PatternSearchOptions) -> Result<Self, SimError> {
        let mut s = Self {
            problem,
            options,
            x: Vec::new(),
            value: f64::INFINITY,
            mesh: options.initial_mesh,
            evaluations: 0,
            iteration: 0,
            rng: ChaCha8Rng::seed_from_u64(options.seed),
            stop: Some(StopReason::EvaluationBudget),
            last: IterationReport {
                iteration: 0,
                evaluations: 0,
                value: f64::INFINITY,
                mesh: 0.0,
                improved: false,
            },
        };
        s.restart(x0, options)?;
        Ok(s)
    }

    /// Starts the search afresh at `x0` with `options` (counters reset), keeping the problem.
    /// Errors as [`new`](Self::new); on error the search is left unchanged.
    pub fn restart(&mut self, x0: &[f64], options: PatternSearchOptions) -> Result<(), SimError> {
        let n = x0.len();
        let problem = &self.problem;
        if problem.lower().len() != n || problem.upper().len() != n {
            return Err(SimError::Mismatch(format!(
                "pattern search: start point has {n} coordinates, bounds have {} and {}",
                problem.lower().len(),
                problem.upper().len()
            )));
        }
        let o = options;
        if !(o.initial_mesh > 0.0
            && o.min_mesh > 0.0
            && o.max_mesh >= o.initial_mesh
            && o.initial_mesh.is_finite())
        {
            return Err(SimError::invalid(
                "pattern search: mesh",
                format!(
                    "need 0 < min_mesh, 0 < initial_mesh ≤ max_mesh (got {}, {}, {})",
                    o.min_mesh, o.initial_mesh, o.max_mesh
                ),
            ));
        }
        if !(o.min_rel_decrease >= 0.0 && o.min_rel_decrease < 1.0) {
            return Err(SimError::invalid(
                "pattern search: min_rel_decrease",
                format!("need 0 ≤ min_rel_decrease < 1 (got {})", o.min_rel_decrease),
            ));
        }
        if !(o.expansion >= 1.0 && o.contraction > 0.0 && o.contraction < 1.0) {
            return Err(SimError::invalid(
                "pattern search: mesh factors",
                format!(
                    "need expansion ≥ 1 and 0 < contraction < 1 (got {}, {})",
                    o.expansion, o.contraction
                ),
            ));
        }
        if o.max_evals == 0 {
            return Err(SimError::invalid(
                "pattern search: max_evals",
                "must be at least 1",
            ));
        }
        for (k, &v) in x0.iter().enumerate() {
            let (lo, hi) = (problem.lower()[k], problem.upper()[k]);
            if !(lo <= v && v <= hi) {
                return Err(SimError::invalid(
                    format!("pattern search: coordinate {k}"),
                    format!("start {v} is outside the bounds [{lo}, {hi}]"),
                ));
            }
        }
        if !problem.is_feasible(x0) {
            return Err(SimError::invalid(
                "pattern search: start point",
                "violates the constraints",
            ));
        }
        let value = clean(self.problem.value(x0));
        self.problem.set_centre(x0, value);
        self.options = o;
        self.x = x0.to_vec();
        self.value = value;
        self.mesh = o.initial_mesh;
        self.evaluations = 1;
        self.iteration = 0;
        self.rng = ChaCha8Rng::seed_from_u64(o.seed);
        self.stop = if o.max_evals <= 1 {
            Some(StopReason::EvaluationBudget)
        } else {
            None
        };
        self.last = IterationReport {
            iteration: 0,
            evaluations: 1,
            value,
            mesh: o.initial_mesh,
            improved: false,
        };
        Ok(())
    }

    fn moved(&self, k: usize, step: f64, x: &mut [f64]) -> bool {
        let lo = self.problem.lower()[k];
        let hi = self.problem.upper()[k];
        let v = (self.x[k] + step).clamp(lo, hi);
        x[k] = v;
        v != self.x[k]
    }

    fn poll_trials(&mut self) -> Vec<Trial> {
        let n = self.x.len();
        let mut order: Vec<usize> = (0..2 * n).collect();
        order.shuffle(&mut self.rng);
        let mut trials = Vec::with_capacity(2 * n + self.options.search_points);
        for d in order {
            let k = d / 2;
            let sign = if d % 2 == 0 { 1.0 } else { -1.0 };
            let step = sign * self.mesh * self.problem.scale(k);
            let mut x = self.x.clone();
            if self.moved(k, step, &mut x) && self.problem.is_feasible(&x) {
                trials.push(Trial {
                    x,
                    changed: vec![k],
                    poll: Some((k, step)),
                });
            }
        }
        if n >= 2 {
            for _ in 0..self.options.search_points {
                let a = self.rng.random_range(0..n);
                let b = (a + self.rng.random_range(1..n)) % n;
                let mut x = self.x.clone();
                let mut any = false;
                for k in [a, b] {
                    let sign = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
                    any |= self.moved(k, sign * self.mesh * self.problem.scale(k), &mut x);
                }
                if any && self.problem.is_feasible(&x) {
                    let changed = if a < b { vec![a, b] } else { vec![b, a] };
                    trials.push(Trial {
                        x,
                        changed,
                        poll: None,
                    });
                }
            }
        }
        trials
    }

    /// One iteration: poll (and search) in parallel, then the mesh update. Returns what it did;
    /// after the search has stopped it returns the last report again without evaluating.
    pub fn step(&mut self) -> IterationReport {
        if self.stop.is_some() {
            return self.last;
        }
        let mut trials = self.poll_trials();
        let remaining = self.options.max_evals - self.evaluations;
        trials.truncate(remaining);
        // A success must reach below this (sufficient decrease; the centre itself when 0).
        let threshold = self.value - self.options.min_rel_decrease * self.value.abs();
        let batch = match self.options.poll_batch {
            0 => trials.len().max(1),
            b => b,
        };
        let problem = &self.problem;
        let mut values: Vec<f64> = Vec::with_capacity(trials.len());
        for chunk in trials.chunks(batch) {
            let first = values.len();
            values.par_extend(
                chunk
                    .par_iter()
                    .map(|t| clean(problem.trial_value(&t.x, &t.changed))),
            );
            if values[first..].iter().any(|&v| v < threshold) {
                break;
            }
        }
        trials.truncate(values.len());
        self.evaluations += trials.len();

        let mut best: Option<(usize, f64)> = None;
        for (i, &v) in values.iter().enumerate() {
            if v < threshold && best.is_none_or(|(_, b)| v < b) {
                best = Some((i, v));
            }
        }
        let mut best_point = best.map(|(i, v)| (trials[i].x.clone(), v));

        if self.options.combine_steps && best.is_some() && self.evaluations < self.options.max_evals
        {
            // The better improving step of each coordinate.
            let n = self.x.len();
            let mut per_coord: Vec<Option<(f64, f64)>> = vec![None; n];
            for (t, &v) in trials.iter().zip(&values) {
                if let Some((k, step)) = t.poll
                    && v < threshold
                    && per_coord[k].is_none_or(|(_, b)| v < b)
                {
                    per_coord[k] = Some((step, v));
                }
            }
            let changed: Vec<usize> = (0..n).filter(|&k| per_coord[k].is_some()).collect();
            if changed.len() >= 2 {
                let mut x = self.x.clone();
                for &k in &changed {
                    let (step, _) = per_coord[k].unwrap_or((0.0, 0.0));
                    self.moved(k, step, &mut x);
                }
                if self.problem.is_feasible(&x) {
                    let v = clean(self.problem.trial_value(&x, &changed));
                    self.evaluations += 1;
                    if best_point.as_ref().is_some_and(|(_, b)| v < *b) {
                        best_point = Some((x, v));
                    }
                }
            }
        }

        self.iteration += 1;
        let improved = best_point.is_some();
        if let Some((x, v)) = best_point {
            self.x = x;
            self.value = v;
            self.problem.set_centre(&self.x, v);
            self.mesh = (self.mesh * self.options.expansion).min(self.options.max_mesh);
        } else {
            self.mesh *= self.options.contraction;
        }
        if self.mesh < self.options.min_mesh {
            self.stop = Some(StopReason::MeshConverged);
        } else if self.evaluations >= self.options.max_evals {
            self.stop = Some(StopReason::EvaluationBudget);
        }
        self.last = IterationReport {
            iteration: self.iteration,
            evaluations: self.evaluations,
            value: self.value,
            mesh: self.mesh,
            improved,
        };
        self.last
    }

    /// Iterates until the search stops; returns the last report.
    pub fn run(&mut self) -> IterationReport {
        while self.stop.is_none() {
            self.step();
        }
        self.last
    }

    /// True once the search has stopped.
    pub fn is_finished(&self) -> bool {
        self.stop.is_some()
    }

    /// Why the search stopped (`None` while it runs).
    pub fn stop_reason(&self) -> Option<StopReason> {
        self.stop
    }

    /// The best point so far (the centre).
    pub fn best_point(&self) -> &[f64] {
        &self.x
    }

    /// Its value.
    pub fn best_value(&self) -> f64 {
        self.value
    }

    /// The current mesh size Δ.
    pub fn mesh(&self) -> f64 {
        self.mesh
    }

    /// Objective evaluations since the (re)start, the start point included (rejected infeasible
    /// points are not evaluated and not counted).
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }

    /// Iterations so far.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// The report of the last iteration (iteration 0: the start).
    pub fn last_report(&self) -> IterationReport {
        self.last
    }

    /// The problem.
    pub fn problem(&self) -> &P {
        &self.problem
    }

    /// The options.
    pub fn options(&self) -> &PatternSearchOptions {
        &self.options
    }
}
