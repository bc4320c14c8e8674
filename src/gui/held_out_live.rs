//! The held-out figures of a running optimisation (issue 14): the objective of the best layout so
//! far under the 5 seeds the search never saw ([`LayoutOptimizer::held_out`]), recomputed on the
//! worker after each step that changed the best layout, so the Optimise tab shows them live
//! beside the best value. The UI thread only displays them.
//!
//! Cost: a Monte-Carlo objective (F2 and the other `min-*`) evaluates the best layout under 5
//! seeds, 5 evaluations against the dozens of poll points of every iteration, and only when the
//! best layout changed. F1 and the CRLB objectives have the same value on every seed: the workbench
//! shows no held-out figures for them (a CRLB form shows its Monte-Carlo counterpart's instead).

use crate::experiments::LayoutOptimizer;
use crate::experiments::layout_objective::{HeldOut, Objective};

/// Held-out figures in the objective's display units ([`Objective::display_value`]: mm,
/// degrees, 1/V or the weighted sum).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeldOutFigures {
    /// Mean over the seeds.
    pub mean: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// The first held-out seed (they are `first_seed … first_seed + count − 1`).
    pub first_seed: u64,
    /// Number of seeds.
    pub count: usize,
}

impl HeldOutFigures {
    /// The core's figures of `objective`, in display units.
    pub fn from_core(objective: Objective, h: &HeldOut) -> Self {
        Self {
            mean: objective.display_value(h.mean()),
            min: objective.display_value(h.min()),
            max: objective.display_value(h.max()),
            first_seed: h.seeds.first().copied().unwrap_or_default(),
            count: h.seeds.len(),
        }
    }

    /// The seeds in words, e.g. "seeds 2–6".
    pub fn seeds_text(&self) -> String {
        let last = self
            .first_seed
            .wrapping_add(self.count.saturating_sub(1) as u64);
        format!("seeds {}–{last}", self.first_seed)
    }
}

/// Keeps the held-out figures of an optimiser's best layout up to date, computing them again only
/// when the best layout changed.
#[derive(Default)]
pub struct LiveHeldOut {
    /// The best shifts the figures belong to.
    computed_for: Option<Vec<[f64; 5]>>,
    figures: Option<HeldOutFigures>,
    /// How often the figures were computed (for tests: once per change of the best layout).
    pub computations: usize,
}

impl LiveHeldOut {
    /// The figures of `o`'s best layout now, computed when the best layout changed since the
    /// last call.
    pub fn refresh(&mut self, o: &LayoutOptimizer) -> Result<HeldOutFigures, String> {
        let best = o.best_shifts();
        if let (Some(f), Some(at)) = (self.figures, &self.computed_for)
            && *at == best
        {
            return Ok(f);
        }
        let h = o.held_out().map_err(|e| e.to_string())?;
        let f = HeldOutFigures::from_core(o.objective(), &h);
        self.computations += 1;
        self.figures = Some(f);
        self.computed_for = Some(best);
        Ok(f)
    }

    /// The last figures computed.
    pub fn figures(&self) -> Option<HeldOutFigures> {
        self.figures
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::layout_objective::held_out;
    use crate::experiments::{OptimizerOptions, Region, Stepper};
    use crate::sim::presets::preset;

    #[test]
    fn the_live_figures_are_the_cores_held_out_of_the_best_layout_and_follow_it() {
        let start = preset("b").unwrap();
        let objective = Objective::MinRmse;
        let options = OptimizerOptions {
            max_evals: 120,
            ..OptimizerOptions::for_objective(objective)
        };
        let mut o = LayoutOptimizer::new(&start, objective, Region::Box, options).unwrap();
        let mut live = LiveHeldOut::default();
        let mut changes = 0;
        let mut last_best = o.best_shifts();
        let first = live.refresh(&o).unwrap();
        // Independent of the optimiser: F2 of the start layout under seeds 2…6 (its best layout
        // is the start with normalised angles, equal to rounding).
        let truth = held_out(&start, objective, options.noise, &[2, 3, 4, 5, 6]).unwrap();
        let truth = HeldOutFigures::from_core(objective, &truth);
        for (a, b) in [
            (first.mean, truth.mean),
            (first.min, truth.min),
            (first.max, truth.max),
        ] {
            assert!((a - b).abs() <= 1e-6 * b, "{a} vs {b}");
        }
        let exact = held_out(&o.best_layout(), objective, options.noise, &[2, 3, 4, 5, 6]);
        assert_eq!(first, HeldOutFigures::from_core(objective, &exact.unwrap()));
        assert_eq!(first.seeds_text(), "seeds 2–6");
        assert!(first.min <= first.mean && first.mean <= first.max);
        while !Stepper::is_finished(&o) {
            Stepper::step(&mut o).unwrap();
            let f = live.refresh(&o).unwrap();
            if o.best_shifts() != last_best {
                changes += 1;
                last_best = o.best_shifts();
            }
            let h = o.held_out().unwrap();
            assert_eq!(f, HeldOutFigures::from_core(objective, &h));
        }
        assert!(changes > 0, "the search never improved: {:?}", o.history());
        // Computed once at the start and once per change of the best layout, never more.
        assert_eq!(live.computations, 1 + changes);
    }

    #[test]
    fn a_deterministic_objective_reports_its_value_for_every_seed() {
        let start = preset("b").unwrap();
        let objective = Objective::ExpectedRmse;
        let options = OptimizerOptions {
            max_evals: 60,
            ..OptimizerOptions::for_objective(objective)
        };
        let o = LayoutOptimizer::new(&start, objective, Region::Box, options).unwrap();
        let f = LiveHeldOut::default().refresh(&o).unwrap();
        let v = objective.display_value(o.best_value());
        assert_eq!((f.mean, f.min, f.max, f.count), (v, v, v, 5));
    }
}
