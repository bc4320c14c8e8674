//! Error measures (paper eqs. 7, 8; docs/MODEL.md "Error measures") and their summaries.

use super::direction::{angle_between, normalize_angles, wrap_angle};
use super::pose::Pose;
use rayon::prelude::*;
use serde::Serialize;

/// The errors of one estimated pose against the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseErrors {
    /// `E_p = |x_est − x_true|` (eq. 7), metres.
    pub position_m: f64,
    /// `|Δφ| + |Δθ|` (eq. 8) after normalising both poses and wrapping each difference into
    /// (−π, π], radians.
    pub orientation_rad: f64,
    /// Angle between the true and the estimated axis, radians, in [0, π].
    pub axis_rad: f64,
}

impl PoseErrors {
    /// Errors of `estimate` against `truth`.
    pub fn between(truth: &Pose, estimate: &Pose) -> Self {
        let (pt, tt) = normalize_angles(truth.phi, truth.theta);
        let (pe, te) = normalize_angles(estimate.phi, estimate.theta);
        Self {
            position_m: truth.position.distance(estimate.position),
            orientation_rad: wrap_angle(pe - pt).abs() + wrap_angle(te - tt).abs(),
            axis_rad: angle_between(truth.axis(), estimate.axis()),
        }
    }
}

/// Mean, RMS, max, 95th percentile and median of a sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Default)]
pub struct Stats {
    /// Arithmetic mean.
    pub mean: f64,
    /// Root mean square.
    pub rms: f64,
    /// Maximum.
    pub max: f64,
    /// 95th percentile (linear interpolation between order statistics, as numpy's default).
    pub p95: f64,
    /// Median.
    pub median: f64,
}

/// The `q`-quantile (0..=1) of sorted data by linear interpolation between closest ranks.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

impl Stats {
    /// Statistics of `values`; all NaN for an empty sample.
    pub fn of(values: &[f64]) -> Self {
        if values.is_empty() {
            return Self {
                mean: f64::NAN,
                rms: f64::NAN,
                max: f64::NAN,
                p95: f64::NAN,
                median: f64::NAN,
            };
        }
        Self::of_in_place(&mut values.to_vec())
    }

    /// [`Self::of`] without a copy: `values` is left sorted. The sums run in the given order
    /// first, so the figures are those of [`Self::of`] bit for bit.
    pub fn of_in_place(values: &mut [f64]) -> Self {
        if values.is_empty() {
            return Self::of(values);
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let rms = (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
        // Equal keys under `total_cmp` are equal bits, so an unstable sort gives the same order.
        values.par_sort_unstable_by(f64::total_cmp);
        Self {
            mean,
            rms,
            max: values[values.len() - 1],
            p95: quantile_sorted(values, 0.95),
            median: quantile_sorted(values, 0.5),
        }
    }

    /// Every statistic multiplied by `k` (unit conversion).
    pub fn scaled(&self, k: f64) -> Self {
        Self {
            mean: self.mean * k,
            rms: self.rms * k,
            max: self.max * k,
            p95: self.p95 * k,
            median: self.median * k,
        }
    }
}

/// The summary of an accuracy sweep, in display units (mm and degrees).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Default)]
pub struct ErrorSummary {
    /// Position error statistics, mm.
    pub position_mm: Stats,
    /// `|Δφ| + |Δθ|` statistics, degrees.
    pub orientation_deg: Stats,
    /// Axis angle statistics, degrees.
    pub axis_deg: Stats,
    /// Number of failed solves.
    pub failed: usize,
}

impl ErrorSummary {
    /// Summary of the per-pose errors of the converged solves; `failed` counts the solves that did
    /// not converge, whose errors are left out ([`super::SweepResult::from_poses`]). With no
    /// converged solve every statistic is NaN, which the writers show as empty or `null`.
    pub fn of(errors: &[PoseErrors], failed: usize) -> Self {
        let pick = |f: fn(&PoseErrors) -> f64, k: f64| {
            Stats::of(&errors.iter().map(f).collect::<Vec<_>>()).scaled(k)
        };
        Self {
            position_mm: pick(|e| e.position_m, 1e3),
            orientation_deg: pick(|e| e.orientation_rad, 180.0 / std::f64::consts::PI),
            axis_deg: pick(|e| e.axis_rad, 180.0 / std::f64::consts::PI),
            failed,
        }
    }
}

/// The three errors of every pose of a sweep, one column each (24 bytes a pose): what an exact
/// [`ErrorSummary`] needs, without the rest of the per-pose results.
#[derive(Clone, Debug, Default)]
pub struct ErrorColumns {
    position_m: Vec<f64>,
    orientation_rad: Vec<f64>,
    axis_rad: Vec<f64>,
}

/// One pose's place in [`ErrorColumns`].
pub struct ErrorRow<'a> {
    position_m: &'a mut f64,
    orientation_rad: &'a mut f64,
    axis_rad: &'a mut f64,
}

impl ErrorRow<'_> {
    /// Stores `e`.
    pub fn set(self, e: &PoseErrors) {
        *self.position_m = e.position_m;
        *self.orientation_rad = e.orientation_rad;
        *self.axis_rad = e.axis_rad;
    }

    /// Marks the pose as failed: it is left out of the summary (a failed solve's estimate is not
    /// a measurement).
    pub fn set_failed(self) {
        *self.position_m = f64::NAN;
        *self.orientation_rad = f64::NAN;
        *self.axis_rad = f64::NAN;
    }
}

impl ErrorColumns {
    /// Columns for `n` poses, all zero.
    pub fn zeroed(n: usize) -> Self {
        Self {
            position_m: vec![0.0; n],
            orientation_rad: vec![0.0; n],
            axis_rad: vec![0.0; n],
        }
    }

    /// The rows in pose order, to fill in parallel.
    pub fn par_rows(&mut self) -> impl IndexedParallelIterator<Item = ErrorRow<'_>> {
        self.position_m
            .par_iter_mut()
            .zip(self.orientation_rad.par_iter_mut())
            .zip(self.axis_rad.par_iter_mut())
            .map(|((p, o), a)| ErrorRow {
                position_m: p,
                orientation_rad: o,
                axis_rad: a,
            })
    }

    /// The summary, equal bit for bit to [`ErrorSummary::of`] of the errors that were set, in the
    /// same order (the rows marked failed are left out; `failed` counts them).
    pub fn summary(mut self, failed: usize) -> ErrorSummary {
        if self.position_m.iter().any(|v| v.is_nan()) {
            let keep: Vec<bool> = self.position_m.iter().map(|v| !v.is_nan()).collect();
            for col in [
                &mut self.position_m,
                &mut self.orientation_rad,
                &mut self.axis_rad,
            ] {
                let mut k = keep.iter();
                col.retain(|_| *k.next().unwrap());
            }
        }
        let deg = 180.0 / std::f64::consts::PI;
        ErrorSummary {
            position_mm: Stats::of_in_place(&mut self.position_m).scaled(1e3),
            orientation_deg: Stats::of_in_place(&mut self.orientation_rad).scaled(deg),
            axis_deg: Stats::of_in_place(&mut self.axis_rad).scaled(deg),
            failed,
        }
    }
}
