//! `emtsim bench`'s layout-optimisation figures (issue 12 item 5): one F2 evaluation, and with
//! `--optimize` the whole default F2 search from preset b in the box.

use crate::experiments::layout_constraints::Region;
use crate::experiments::layout_objective::{Objective, evaluate_objective};
use crate::experiments::layout_optimizer::{LayoutOptimizer, OptimizerOptions};
use crate::experiments::pattern_search::StopReason;
use crate::sim::Layout;
use anyhow::Result;
use std::hint::black_box;
use std::time::Instant;

/// The optimisation figures of `emtsim bench`.
pub(super) struct F2Figures {
    /// One F2 evaluation of the layout (726 noisy solves, all threads), milliseconds: the
    /// median of 5.
    evaluation_ms: f64,
    /// The default F2 search from the layout, when asked for.
    search: Option<F2Search>,
}

/// One default F2 search ([`OptimizerOptions::for_objective`]).
struct F2Search {
    wall_s: f64,
    evaluations: usize,
    converged: bool,
    best_mm: f64,
    held_out_mm: f64,
}

impl F2Figures {
    /// Measures F2 on `layout` (preset b); `search` also runs the default F2 search in the box
    /// region (about 10⁴ evaluations: tens of seconds on two cores).
    pub(super) fn measure(layout: &Layout, search: bool) -> Result<Self> {
        let mut times = Vec::new();
        for _ in 0..5 {
            let t = Instant::now();
            black_box(evaluate_objective(layout, Objective::MinRmse, 1)?);
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(f64::total_cmp);
        let search = if search {
            let objective = Objective::MinRmse;
            let options = OptimizerOptions::for_objective(objective);
            let t = Instant::now();
            let mut opt = LayoutOptimizer::new(layout, objective, Region::Box, options)?;
            opt.run_with_progress(|_| true)?;
            let wall_s = t.elapsed().as_secs_f64();
            Some(F2Search {
                wall_s,
                evaluations: opt.evaluations(),
                converged: opt.stop_reason() == Some(StopReason::MeshConverged),
                best_mm: opt.best_value() * 1e3,
                held_out_mm: opt.held_out()?.mean() * 1e3,
            })
        } else {
            None
        };
        Ok(Self {
            evaluation_ms: times[times.len() / 2],
            search,
        })
    }

    /// The figures as JSON keys of `bench --json`: `f2_evaluation_ms`, and `f2_search` with
    /// `--optimize`.
    pub(super) fn add_json(&self, v: &mut serde_json::Value) {
        v["f2_evaluation_ms"] = serde_json::json!(self.evaluation_ms);
        if let Some(s) = &self.search {
            v["f2_search"] = serde_json::json!({
                "wall_s": s.wall_s,
                "evaluations": s.evaluations,
                "converged": s.converged,
                "best_mm": s.best_mm,
                "held_out_mm": s.held_out_mm,
            });
        }
    }

    /// The figures as lines of the plain report.
    pub(super) fn lines(&self) -> String {
        let mut s = format!(
            "one F2 evaluation (b, 726 solves, all threads): {:.2} ms\n",
            self.evaluation_ms
        );
        if let Some(f) = &self.search {
            s += &format!(
                "F2 search from b (box, defaults):               {:.1} s, {} evaluations, {}, {:.4} mm (held-out {:.4} mm)\n",
                f.wall_s,
                f.evaluations,
                if f.converged {
                    "converged"
                } else {
                    "on the budget"
                },
                f.best_mm,
                f.held_out_mm
            );
        }
        s
    }
}
