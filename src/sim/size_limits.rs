//! Limits on every size a user controls (README "Limits"), checked before the work starts, so
//! that no input makes emtsim allocate without bound or run for days without saying so.
//!
//! Each limit is far above what the paper's experiments use (8 coils, 726 or 2178 poses, 600 000
//! evaluations) and below what fits in memory and finishes in hours on a laptop.

use super::error::{Result, SimError};

/// A named upper limit on a count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SizeLimit {
    /// The option or file element it applies to, e.g. `--max-evals`.
    pub name: &'static str,
    /// What is counted, e.g. `evaluations`.
    pub counts: &'static str,
    /// The largest allowed count.
    pub max: u64,
}

impl SizeLimit {
    /// `Ok(())` when `n` is at most the limit; else an error naming the limit, e.g.
    /// `--grid: 8000000 points is more than the limit of 1000000 points`.
    pub fn check(&self, n: u64) -> Result<()> {
        if n > self.max {
            return Err(SimError::invalid(
                self.name,
                format!(
                    "{n} {} is more than the limit of {} {}",
                    self.counts, self.max, self.counts
                ),
            ));
        }
        Ok(())
    }

    /// [`Self::check`] of a count that may not fit a `u64` (`None`: overflowed, over the limit).
    pub fn check_f64(&self, n: f64) -> Result<()> {
        if !(n.is_finite() && n <= self.max as f64) {
            return Err(SimError::invalid(
                self.name,
                format!(
                    "{n:.3e} {} is more than the limit of {} {}",
                    self.counts, self.max, self.counts
                ),
            ));
        }
        Ok(())
    }
}

/// Transmitter coils of a layout (`[[coil]]` tables).
pub const COILS: SizeLimit = SizeLimit {
    name: "coil",
    counts: "transmitter coils",
    max: 256,
};
/// Poses of a test grid (`accuracy --grid`, `crlb --grid`).
pub const GRID_POSES: SizeLimit = SizeLimit {
    name: "--grid",
    counts: "points",
    max: 1_000_000,
};
/// Rows of a poses or voltages CSV.
pub const CSV_ROWS: SizeLimit = SizeLimit {
    name: "rows",
    counts: "data rows",
    max: 1_000_000,
};
/// Points of the search grid of `solve` without `--init` (`--search-mm` / `--search-step-mm`).
pub const SEARCH_GRID_POINTS: SizeLimit = SizeLimit {
    name: "--search-step-mm",
    counts: "search grid points",
    max: 1_000_000,
};
/// `optimize --max-evals`.
pub const EVALUATIONS: SizeLimit = SizeLimit {
    name: "--max-evals",
    counts: "evaluations",
    max: 100_000_000,
};
/// `optimize --restarts`.
pub const RESTARTS: SizeLimit = SizeLimit {
    name: "--restarts",
    counts: "restarts",
    max: 100_000,
};
/// `optimize --poll-batch`.
pub const POLL_BATCH: SizeLimit = SizeLimit {
    name: "--poll-batch",
    counts: "points",
    max: 100_000,
};
/// `calibrate --max-iterations`.
pub const ITERATIONS: SizeLimit = SizeLimit {
    name: "--max-iterations",
    counts: "iterations",
    max: 100_000,
};

/// Every limit, in the order of the README table.
pub const ALL: [&SizeLimit; 8] = [
    &COILS,
    &GRID_POSES,
    &CSV_ROWS,
    &SEARCH_GRID_POINTS,
    &EVALUATIONS,
    &RESTARTS,
    &POLL_BATCH,
    &ITERATIONS,
];
