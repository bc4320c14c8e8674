//! Finding a pose without knowing the truth (the `solve` command without `--init`).
//!
//! For a fixed position x the voltages are linear in the axis: `U = M(x) n` with the rows of
//! `M(x)` the channels' scaled fields ([`ForwardModel::axis_gradients_at`]). So a coarse search
//! needs to scan positions only: at every point, the best axis is the linear least-squares
//! solution `n = (MᵀM)⁻¹ Mᵀ U`, normalised, and the residual of that pose ranks the point.
//!
//! The points form two kinds of lattice, so that the spacing follows the length scale of the
//! field (the distance to the nearest coil, on which a dipole field changes):
//! - a Cartesian grid over the search box with spacing `step_m`, for the far field;
//! - around every coil centre within `1.6 step_m` of the box, a spherical lattice of radii from
//!   `step_m / 2` to `1.6 step_m` in steps of ×1.3 and directions every 18°, for the near field,
//!   where a uniform grid is too coarse to hold a point in the small basin of the truth.
//!
//! The candidates are the best local minima of each lattice (no lower point among the 26
//! neighbours), with a quota per lattice so that the many minima of a near-field lattice do not
//! crowd out the far field. Every candidate first runs three Levenberg–Marquardt iterations from
//! its lattice point, the 20 lowest costs then run three more (`SCREEN_STAGES`), and only the
//! `SCREEN_KEPT` with the lowest cost after them are refined in full, with the retries of
//! docs/MODEL.md ([`solve_with_retries`]; the φ-shifted
//! and reversed-axis starts matter here, since the grid's linear axis can lie in the wrong basin),
//! at most [`SEARCH_ITERATIONS`] iterations per start; when none of those converges in the
//! half-space, the candidates passed over are refined too. The search stops early only on an
//! exact fit (RMS residual below [`EXACT_FIT_RELATIVE`] of the RMS voltage): the converged flag is
//! no stop rule, since with the default threshold (100 µV) wrong minima near a coil pass it.
//! Otherwise the best few distinct ends are polished by longer solves (slow valleys near a coil)
//! and the lowest residual in the half-space z ≥ 0 wins. When the first pass finds no exact fit
//! (always, with noise) and its best end has not converged or lies in a coil's near field (within
//! the outer radius of its lattice), a second pass lays the coils' lattices twice as finely and
//! screens four times as many minima before the polishing.
//!
//! Measured (`RAYON_NUM_THREADS=1 /usr/bin/time -f %U emtsim solve --preset b --voltages V.csv
//! --out S.csv` over the 726 paper poses, release build, 2-core development machine while it was
//! shared, 2026-12-17, median of three runs alternating with the build before this one): noise-free
//! 0.9 ms a pose for preset b and 2.0 ms for g (1.4 and 2.8 ms before); at −100 dBW, where no fit
//! is exact and poses near a coil take the second pass, 2.0 ms (b) and 5.6 ms (g; 2.7 and 6.3 ms
//! before). The gain is the scan's (`f32` fields and the residual from the normal equations,
//! [`super::search_scan`]) and the refinement's, which continues the screening's solves instead
//! of repeating their iterations (352 iterations a pose for b at −100 dBW instead of 410; 2000
//! when every candidate was refined in full). Noise-free, all 8 × 726 poses come back within
//! 2e-10 mm; at −100 dBW the answers for b and g are those of the build before to 3e-6 mm and
//! 1.5e-6°. At −100 dBW the screening changes the answer of the full refinement on 6 of the
//! 8 × 726 poses, all of preset a at z = 550 mm, where two minima have residuals within 20 % of
//! each other. Of what remains for b at −100 dBW (`perf record`), a third is the solver's
//! iterations, 28 % the lattice scan (about 2·10⁴ points of 8 channels, bound by memory), 16 %
//! the local minima. Then (measured the same way on an AMD EPYC VM, 2026-12-17, three
//! alternating runs): with the minima by a block minimum, the refinement's solves abandoned in
//! the basin of a minimum found already (`PreparedSearch::watch_known`) and the screening in
//! two stages, b at −100 dBW 0.73 → 0.60–0.61 s for the 726 poses (352 → 248 iterations a pose),
//! g 2.14–2.17 → 1.91–1.95 s (1357 → 1101), noise-free b 0.26–0.32 s before and after; over the
//! 8 × 726 poses at −100 dBW the answers are those before to 5e-5 mm (preset a, pose 690; the
//! others to 3.2e-6 mm), noise-free to 1e-10 mm.

use super::error::Result;
use super::forward_model::ForwardModel;
use super::pose::Pose;
use super::pose_solver::{
    PoseSolver, SolveReport, SolverOptions, StepOutcome, solve_with_retries,
    solve_with_retries_watched, within_range,
};
use super::search_lattice::PreparedLattice;
use glam::DVec3;
use std::sync::OnceLock;

/// An RMS residual per channel below this fraction of the RMS measured voltage counts as an exact
/// fit (noise-free data): no other candidate can do better, so the search stops there.
pub const EXACT_FIT_RELATIVE: f64 = 1e-10;

/// How many times [`SolverOptions::max_iterations`] a polishing solve may take.
const POLISH_ITERATION_FACTOR: usize = 20;

/// How many of the best distinct candidate ends are polished when none fits exactly.
const POLISHED: usize = 3;

/// Ends closer than this (m) count as the same minimum when choosing those to polish.
const DISTINCT_M: f64 = 1e-3;

/// A refining solve whose axis has at least this cosine (1°) with that of a local minimum found
/// already, near it, is in its basin ([`PreparedSearch::watch_known`]).
const SAME_AXIS_COS: f64 = 0.999_847_695_156_391_2;

/// Most iterations of each start while candidates are compared (the best are polished after).
pub const SEARCH_ITERATIONS: usize = 40;

/// The screening's stages: every candidate runs to the first stage's iterations, the lowest costs
/// then go on to the next stage, and so on; (iterations taken by the end of the stage,
/// candidates kept after it). Two stages of three iterations, 20 and then 10 kept, choose the
/// same candidates as one stage of six on the 8 × 726 paper poses at −100 dBW (every answer the
/// same) for 13 % fewer iterations (preset b); three stages (2, 4, 6 iterations; 18, 13, 10
/// kept) lost the answer of one pose of preset a.
const SCREEN_STAGES: [(usize, usize); 2] = [(3, 20), (6, SCREEN_KEPT)];

/// How many candidates of a pass, the lowest costs after their short solve, are refined in full
/// (with retries). Chosen on the 8 × 726 paper poses at −100 dBW: 6 iterations and 10 kept end at
/// the full search's minimum, or at one whose residual is within 1.3× of it, on every pose
/// (docs/MODEL.md "Pose solving").
const SCREEN_KEPT: usize = 10;

/// Inner and outer radius of the spherical lattice around a coil, in grid steps.
const SHELL_RADII_STEPS: (f64, f64) = (0.5, 1.6);

/// How finely the lattices are laid and how many of their minima are refined.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Density {
    /// Ratio of successive radii of the spherical lattice around a coil.
    shell_ratio: f64,
    /// Angular spacing of the spherical lattice, degrees (polar and azimuth).
    shell_angle_step_deg: f64,
    /// Factor on [`GlobalSearch::candidates`] and [`GlobalSearch::candidates_per_coil`].
    quota_factor: usize,
}

/// The first pass: enough for almost every pose.
const COARSE: Density = Density {
    shell_ratio: 1.3,
    shell_angle_step_deg: 18.0,
    quota_factor: 1,
};

/// The second pass, run only when the first found no exact fit and its best end is unconverged or
/// near a coil (see the module docs): a coil's lattice twice as fine
/// in angle and radius and four times the minima refined. Noise-free, it finds the poses next
/// to a coil whose basin the first pass's lattice misses (3 of the 726 paper poses of preset g,
/// 20–35 mm from a coil, before it was added; none after).
const FINE: Density = Density {
    shell_ratio: 1.14,
    shell_angle_step_deg: 9.0,
    quota_factor: 4,
};

/// The box searched and its grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlobalSearch {
    /// Lower corner, metres.
    pub min: DVec3,
    /// Upper corner, metres.
    pub max: DVec3,
    /// Grid spacing, metres.
    pub step_m: f64,
    /// How many of the grid's best local minima are refined.
    pub candidates: usize,
    /// How many of the best local minima of each coil's spherical lattice are refined.
    pub candidates_per_coil: usize,
}

impl Default for GlobalSearch {
    /// The paper's test volume padded by 50 mm (x, y ∈ [−300, 300] mm, z ∈ [0, 600] mm), 30 mm grid,
    /// 16 grid minima and 3 minima per coil lattice refined.
    fn default() -> Self {
        Self {
            min: DVec3::new(-0.3, -0.3, 0.0),
            max: DVec3::new(0.3, 0.3, 0.6),
            step_m: 0.03,
            candidates: 16,
            candidates_per_coil: 3,
        }
    }
}

impl GlobalSearch {
    fn in_box(&self, p: DVec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// The Cartesian grid over the box.
    fn grid(&self, model: &ForwardModel) -> PreparedLattice {
        let count = |a: f64, b: f64| ((b - a) / self.step_m).floor().max(0.0) as usize + 1;
        let dims = [
            count(self.min.x, self.max.x),
            count(self.min.y, self.max.y),
            count(self.min.z, self.max.z),
        ];
        let points = (0..dims[2]).flat_map(move |iz| {
            (0..dims[1]).flat_map(move |iy| {
                (0..dims[0]).map(move |ix| {
                    Some(self.min + DVec3::new(ix as f64, iy as f64, iz as f64) * self.step_m)
                })
            })
        });
        PreparedLattice::new(model, dims, false, points)
    }

    /// The spherical lattice around coil `i`: index a = azimuth, b = polar angle, c = radius.
    /// `None` when no point of it is in the box.
    fn shells(&self, model: &ForwardModel, i: usize, density: Density) -> Option<PreparedLattice> {
        let centre = model.coil_centre(i);
        let r_min = SHELL_RADII_STEPS.0 * self.step_m;
        let r_max = SHELL_RADII_STEPS.1 * self.step_m;
        let closest = centre.clamp(self.min, self.max);
        if closest.distance(centre) > r_max {
            return None;
        }
        let n_r = ((r_max / r_min).ln() / density.shell_ratio.ln()).ceil() as usize + 1;
        let n_polar = (180.0 / density.shell_angle_step_deg).round() as usize;
        let n_azimuth = 2 * n_polar;
        let step = density.shell_angle_step_deg.to_radians();
        let points = (0..n_r).flat_map(move |c| {
            let r = r_min * density.shell_ratio.powi(c as i32);
            (0..n_polar).flat_map(move |b| {
                let polar = (b as f64 + 0.5) * step;
                (0..n_azimuth).map(move |a| {
                    let azimuth = a as f64 * step;
                    let p = centre + r * super::direction::axis_from_angles(azimuth, polar);
                    self.in_box(p).then_some(p)
                })
            })
        });
        Some(PreparedLattice::new(
            model,
            [n_azimuth, n_polar, n_r],
            true,
            points,
        ))
    }

    /// Precomputes the lattices of this search for `model` (the fine pass's on first use), to
    /// solve many measurements of one layout.
    pub fn prepare<'a>(&self, model: &'a ForwardModel) -> PreparedSearch<'a> {
        PreparedSearch {
            search: *self,
            model,
            grid: self.grid(model),
            coarse: (0..model.n_coils())
                .map(|i| self.shells(model, i, COARSE))
                .collect(),
            fine: OnceLock::new(),
        }
    }

    /// The starting poses, best first: the `candidates` best local minima of the grid and the
    /// `candidates_per_coil` best of each coil's spherical lattice (a quota each, so that the many
    /// minima of a near-field lattice do not crowd out the far field).
    pub fn candidates(&self, model: &ForwardModel, measured: &[f64]) -> Vec<Pose> {
        let prepared = self.prepare(model);
        let grid = prepared.grid_minima(measured);
        prepared.candidates_at(measured, COARSE, &grid)
    }

    /// Solves `measured` without an initial guess. To solve many measurements of one layout,
    /// [`Self::prepare`] once and call [`PreparedSearch::solve`].
    pub fn solve(
        &self,
        model: &ForwardModel,
        measured: &[f64],
        options: SolverOptions,
    ) -> Result<SolveReport> {
        self.prepare(model).solve(measured, options)
    }
}

/// A candidate that the screening kept: its index among the pass's starts, the start, and its
/// screening solve, `None` where the start is on a coil.
struct Screened<'s> {
    index: usize,
    start: Pose,
    solver: Option<PoseSolver<'s>>,
}

/// What the refinements of a search have found so far: the end of every refined candidate, the
/// local minima that any of their solves stopped at ([`PreparedSearch::watch_known`]), and the
/// iterations of all solves.
#[derive(Default)]
struct Refined {
    ends: Vec<SolveReport>,
    known: Vec<SolveReport>,
    iterations: usize,
}

/// A [`GlobalSearch`] with the lattices of one layout precomputed ([`PreparedLattice`]): the
/// fields and `(MᵀM)⁻¹` at every point, which do not depend on the measurement.
#[derive(Debug)]
pub struct PreparedSearch<'a> {
    search: GlobalSearch,
    model: &'a ForwardModel,
    grid: PreparedLattice,
    coarse: Vec<Option<PreparedLattice>>,
    fine: OnceLock<Vec<Option<PreparedLattice>>>,
}

impl<'a> PreparedSearch<'a> {
    /// The spherical lattices of every coil at `density`.
    fn shells(&self, density: Density) -> &[Option<PreparedLattice>] {
        if density == COARSE {
            &self.coarse
        } else {
            self.fine.get_or_init(|| {
                (0..self.model.n_coils())
                    .map(|i| self.search.shells(self.model, i, FINE))
                    .collect()
            })
        }
    }

    /// The local minima of `lattice` for `measured`, best first.
    fn minima(lattice: &PreparedLattice, measured: &[f64]) -> Vec<(u32, f64)> {
        let mut costs = Vec::new();
        lattice.scan(measured, &mut costs);
        let mut minima = Vec::new();
        lattice.local_minima(&costs, &mut minima);
        minima.sort_by(|a, b| a.1.total_cmp(&b.1));
        minima
    }

    /// The local minima of the Cartesian grid, best first. The grid does not depend on the
    /// [`Density`], so both passes of [`Self::solve`] share one scan.
    fn grid_minima(&self, measured: &[f64]) -> Vec<(Pose, f64)> {
        Self::minima(&self.grid, measured)
            .into_iter()
            .filter_map(|(s, c)| Some((self.grid.seed(s, measured)?, c)))
            .collect()
    }

    /// The starting poses at `density`, best first: the best of `grid` (from
    /// [`Self::grid_minima`]) and of each coil's spherical lattice, a quota each.
    fn candidates_at(&self, measured: &[f64], density: Density, grid: &[(Pose, f64)]) -> Vec<Pose> {
        let q = density.quota_factor;
        let mut all: Vec<(Pose, f64)> = grid
            .iter()
            .take(self.search.candidates * q)
            .copied()
            .collect();
        for l in self.shells(density).iter().flatten() {
            let mut minima = Self::minima(l, measured);
            minima.truncate(self.search.candidates_per_coil * q);
            all.extend(
                minima
                    .into_iter()
                    .filter_map(|(s, c)| Some((l.seed(s, measured)?, c))),
            );
        }
        all.sort_by(|a, b| a.1.total_cmp(&b.1));
        all.into_iter().map(|s| s.0).collect()
    }

    /// The candidates of one pass worth a full refinement, in their order in `starts`, each with
    /// its index there and its screening solve (`None` where the start is on a coil) to be
    /// continued: every start runs LM iterations (no retries) in the stages of [`SCREEN_STAGES`],
    /// and the [`SCREEN_KEPT`] with the lowest cost after the last are kept; the lowest cost of
    /// the first stage so far runs through every stage at once. A short solve that already fits exactly
    /// (cost at most `exact_cost`, V²) ends the screening with that start alone. Without this,
    /// every candidate was refined with its retries to full precision, about 2000 iterations a
    /// pose at −100 dBW for preset b, of which the winner needed about 20.
    fn screened<'s>(
        &self,
        starts: &[Pose],
        measured: &'s [f64],
        options: SolverOptions,
        exact_cost: f64,
        iterations: &mut usize,
    ) -> Vec<Screened<'s>>
    where
        'a: 's,
    {
        // The screened solvers in start order, and their costs beside them: the ranking sorts
        // the costs, and each solver (about 2 KB) is started in its place in `all` and moves
        // once, out of it, if kept. Sorting the solvers themselves moved them many times:
        // `memmove` took 2.9 % of `solve` (preset b, −100 dBW, one thread, `perf record`), 1.7 %
        // with this, and the answers are the same bytes.
        let mut all: Vec<Screened<'s>> = starts
            .iter()
            .enumerate()
            .map(|(index, start)| Screened {
                index,
                start: *start,
                solver: None,
            })
            .collect();
        for s in &mut all {
            // A start on a coil cannot be solved from, though its retries may be: it ranks
            // last (its slot stays `None`).
            let _ = PoseSolver::start_in(&mut s.solver, self.model, measured, &s.start, options);
        }
        let mut costs = vec![f64::INFINITY; all.len()];
        let mut alive: Vec<usize> = (0..all.len()).collect();
        let mut exact = None;
        let last = SCREEN_STAGES[SCREEN_STAGES.len() - 1].0;
        // Steps a screened solve until it has taken `target` iterations (or stopped) and records
        // its cost; `true` where it fits exactly in the half-space.
        let advance = |s: &mut Screened<'s>, costs: &mut [f64], target: usize| {
            let Some(solver) = s.solver.as_mut() else {
                return false;
            };
            while solver.iterations() < target {
                if let StepOutcome::Finished { .. } = solver.step() {
                    break;
                }
            }
            let cost = solver.cost();
            costs[s.index] = if cost.is_nan() { f64::INFINITY } else { cost };
            cost <= exact_cost && solver.current().0.z >= 0.0
        };
        'stages: for (stage, &(target, keep)) in SCREEN_STAGES.iter().enumerate() {
            let mut lowest = f64::INFINITY;
            for &i in &alive {
                if advance(&mut all[i], &mut costs, target) {
                    exact = Some(i);
                    break 'stages;
                }
                // The lowest cost so far goes through every stage at once, so that an exact
                // fit (noise-free data) ends the screening as early as with one stage. Its cost
                // then ranks in this stage after its later iterations, ahead of the others'
                // (checked on the 8 × 726 paper poses: the same kept candidates).
                if stage == 0 && costs[i] < lowest {
                    lowest = costs[i];
                    if advance(&mut all[i], &mut costs, last) {
                        exact = Some(i);
                        break 'stages;
                    }
                }
            }
            alive.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]).then(a.cmp(&b)));
            alive.truncate(keep);
        }
        *iterations += all
            .iter()
            .filter_map(|s| s.solver.as_ref())
            .map(PoseSolver::iterations)
            .sum::<usize>();
        let mut kept = vec![false; all.len()];
        match exact {
            Some(i) => kept[i] = true,
            None => alive.iter().for_each(|&i| kept[i] = true),
        }
        all.into_iter().filter(|s| kept[s.index]).collect()
    }

    /// Refines `kept` (from [`Self::screened`]) in order, each continuing its screening solve with
    /// the retries ([`solve_with_retries_watched`]: the ends are those of [`solve_with_retries`]
    /// from the start, without running the screened iterations twice, which were 58 of 410 a
    /// pose at −100 dBW for preset b, and without following a solve into the basin of a minimum
    /// found already, [`Self::watch_known`]), appending the ends to `out`; stops at the first end
    /// that is `exact` and says whether there was one.
    fn refine_screened<'s>(
        &self,
        kept: Vec<Screened<'s>>,
        measured: &'s [f64],
        options: SolverOptions,
        exact: &impl Fn(&SolveReport) -> bool,
        out: &mut Refined,
    ) -> Result<bool>
    where
        'a: 's,
    {
        let mut kept = kept;
        for Screened { start, solver, .. } in &mut kept {
            let screened = solver.as_ref().map_or(0, PoseSolver::iterations);
            let known = &mut out.known;
            let r =
                solve_with_retries_watched(self.model, measured, start, solver, options, |s| {
                    Self::watch_known(known, s)
                })?;
            out.iterations += r.iterations - screened;
            out.ends.push(r);
            if exact(&r) {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// The watch of every refining solve ([`solve_with_retries_watched`]): a solve that stops at
    /// a local minimum adds it to `known`; a running one that has come within [`DISTINCT_M`] of
    /// a known minimum, its axis within [`SAME_AXIS_COS`] of the minimum's, at no lower a cost,
    /// is in that minimum's basin and would end there again, so it is abandoned with the
    /// minimum's report. Of preset b's 10 refined candidates a pose at −100 dBW (726 paper poses),
    /// 8.8 ended within 0.1 mm of an earlier end, and a candidate in a wrong basin retries from
    /// nine starts, most of which end in a minimum it has found already (up to 40 iterations each
    /// in the slow valleys near one).
    fn watch_known(known: &mut Vec<SolveReport>, s: &PoseSolver<'_>) -> Option<SolveReport> {
        if s.at_minimum() {
            known.push(s.report());
            return None;
        }
        let (position, axis) = s.current();
        let cost = s.cost();
        known
            .iter()
            .find(|m| {
                m.residual_v * m.residual_v <= cost
                    && m.pose.position.distance(position) < DISTINCT_M
                    && m.pose.axis().dot(axis) >= SAME_AXIS_COS
            })
            .copied()
    }

    /// Refines `starts` in order, each with its retries ([`solve_with_retries`], watched as in
    /// [`Self::refine_screened`]), appending the ends to `out`; stops at the first end that is
    /// `exact` and says whether there was one.
    fn refine<'s>(
        &self,
        starts: impl IntoIterator<Item = &'s Pose>,
        measured: &[f64],
        options: SolverOptions,
        exact: &impl Fn(&SolveReport) -> bool,
        out: &mut Refined,
    ) -> Result<bool> {
        for start in starts {
            let mut solver = None;
            // An error leaves `None`: the retries decide.
            let _ = PoseSolver::start_in(&mut solver, self.model, measured, start, options);
            let known = &mut out.known;
            let r = solve_with_retries_watched(
                self.model,
                measured,
                start,
                &mut solver,
                options,
                |s| Self::watch_known(known, s),
            )?;
            out.iterations += r.iterations;
            out.ends.push(r);
            if exact(&r) {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Solves `measured` without an initial guess.
    pub fn solve(&self, measured: &[f64], options: SolverOptions) -> Result<SolveReport> {
        let model = self.model;
        let grid = self.grid_minima(measured);
        let starts = self.candidates_at(measured, COARSE, &grid);
        let rms_measured =
            (measured.iter().map(|v| v * v).sum::<f64>() / measured.len().max(1) as f64).sqrt();
        let exact = |r: &SolveReport| {
            r.pose.position.z >= 0.0
                && r.residual_v / (measured.len() as f64).sqrt()
                    <= EXACT_FIT_RELATIVE * rms_measured
        };
        // Ranks a report: in the half-space and within range of the coils first, then by
        // residual.
        let key = |r: &SolveReport| {
            (
                r.pose.position.z < 0.0 || !within_range(model, r.pose.position),
                r.residual_v,
            )
        };
        let mut out = Refined::default();
        let search = SolverOptions {
            max_iterations: options.max_iterations.min(SEARCH_ITERATIONS),
            ..options
        };
        let exact_cost = measured.len() as f64 * (EXACT_FIT_RELATIVE * rms_measured).powi(2);
        let kept = self.screened(&starts, measured, search, exact_cost, &mut out.iterations);
        let first: Vec<Pose> = kept.iter().map(|k| k.start).collect();
        let mut found_exact = self.refine_screened(kept, measured, search, &exact, &mut out)?;
        let near_coil = |p: DVec3| {
            (0..model.n_coils()).any(|i| {
                model.coil_centre(i).distance(p) <= SHELL_RADII_STEPS.1 * self.search.step_m
            })
        };
        let best_so_far = out.ends.iter().min_by(|a, b| {
            key(a)
                .partial_cmp(&key(b))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let second_pass = best_so_far.is_some_and(|b| !b.converged || near_coil(b.pose.position));
        let mut fine: Vec<Pose> = Vec::new();
        let mut fine_kept: Vec<Pose> = Vec::new();
        if !found_exact && second_pass {
            // The second, finer pass (starts already tried are skipped).
            fine = self
                .candidates_at(measured, FINE, &grid)
                .into_iter()
                .filter(|f| {
                    !starts
                        .iter()
                        .any(|s| s.position.distance(f.position) < 1e-9)
                })
                .collect();
            let kept = self.screened(&fine, measured, search, exact_cost, &mut out.iterations);
            fine_kept = kept.iter().map(|k| k.start).collect();
            found_exact = self.refine_screened(kept, measured, search, &exact, &mut out)?;
        }
        // The screening's safety net: when no end has converged in the half-space, every start
        // that the screening passed over is refined too, as the search did before it had one
        // (noise-free, preset e's paper pose 279 is found only from such a start).
        if !found_exact
            && !out
                .ends
                .iter()
                .any(|r| r.converged && r.pose.position.z >= 0.0)
        {
            let passed_over = starts
                .iter()
                .filter(|s| !first.contains(s))
                .chain(fine.iter().filter(|s| !fine_kept.contains(s)));
            self.refine(passed_over, measured, search, &exact, &mut out)?;
        }
        let Refined {
            mut ends,
            mut iterations,
            ..
        } = out;
        ends.sort_by(|a, b| {
            key(a)
                .partial_cmp(&key(b))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        let mut best = *ends.first().ok_or_else(|| {
            super::error::SimError::invalid("solve", "no candidate pose in the search box")
        })?;
        if !exact(&best) || !best.converged {
            // The best few may have run out of iterations in a slow valley near a coil: polish the
            // best distinct ends with a longer solve and keep the lowest residual (only the best
            // when it fits exactly but stopped at the iteration limit short of full precision).
            let polished = if exact(&best) { 1 } else { POLISHED };
            let long = SolverOptions {
                max_iterations: options.max_iterations * POLISH_ITERATION_FACTOR,
                ..options
            };
            let mut polished_from: Vec<DVec3> = Vec::new();
            for end in &ends {
                if polished_from.len() >= polished {
                    break;
                }
                if polished_from
                    .iter()
                    .any(|p| p.distance(end.pose.position) < DISTINCT_M)
                {
                    continue;
                }
                polished_from.push(end.pose.position);
                let r = PoseSolver::new(model, measured, &end.pose, long)?.run();
                iterations += r.iterations;
                if key(&r) < key(&best) {
                    best = r;
                }
            }
        }
        best.iterations = iterations;
        Ok(best)
    }
}

/// `solve --init`: [`solve_with_retries`] from `initial`; when every start fails (no end converged
/// in the half-space z ≥ 0, or a start ran into a coil), the search without a guess (`search()`,
/// prepared on first need) and the better of the two: the search's end when it converged or has
/// the lower residual.
///
/// On random layouts, noise-free, from guesses 10 mm / 5° off, about one pose in 36,600 ended
/// unconverged 11 mm away (residual 23 mV) before this fallback (issue 12); the search finds it.
pub fn solve_from_guess<'p, 'm: 'p>(
    model: &ForwardModel,
    measured: &[f64],
    initial: &Pose,
    options: SolverOptions,
    search: impl FnOnce() -> &'p PreparedSearch<'m>,
) -> Result<SolveReport> {
    let r = match solve_with_retries(model, measured, initial, options) {
        Ok(r) if r.converged => return Ok(r),
        Ok(r) => r,
        // Every start ran into a coil: the search may still find the pose; if not, this error.
        Err(e) => return search().solve(measured, options).or(Err(e)),
    };
    let s = search().solve(measured, options)?;
    Ok(if s.converged || s.residual_v < r.residual_v {
        s
    } else {
        r
    })
}
