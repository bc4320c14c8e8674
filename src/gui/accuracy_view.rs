//! The accuracy results the workbench shows, and which of them are current.
//!
//! The worker answers accuracy requests with job ids. A result replaces the shown one only when it
//! is newer; while the layout is invalid or a newer request is still running, the shown result
//! stays and is marked stale. The per-pose values of the selected measure are taken from the
//! core's results (errors from `sim::error_metrics`, statistics from `sim::Stats`); nothing here
//! computes physics.

use super::document::{ErrorMeasure, MapMode};
use super::view3d::colormap::Colormap;
use super::worker::{AccuracyResult, JobId};
use crate::sim::Stats;
use std::sync::Arc;
use std::time::Instant;

/// The state of the live accuracy.
#[derive(Default)]
pub struct AccuracyState {
    /// The newest job sent to the worker.
    pub requested: Option<JobId>,
    /// When the newest job was sent.
    pub requested_at: Option<Instant>,
    /// The result shown.
    pub shown: Option<Arc<AccuracyResult>>,
    /// The job of the shown result (or of the newest failure).
    pub shown_job: JobId,
    /// Why the newest computation failed (e.g. a grid point at a coil centre).
    pub failure: Option<String>,
    /// Why the document cannot be computed now (invalid layout or settings).
    pub blocked: Option<String>,
    /// Progress of the running job (done, total).
    pub progress: Option<(usize, usize)>,
    /// Latency from the newest request to its result, seconds.
    pub last_latency_s: Option<f64>,
    /// How many results arrived.
    pub results_received: usize,
    /// While a request is pending: since when nothing has arrived (the first pending request,
    /// or the last result of an older one). See [`AccuracyState::looks_stale_at`].
    pub waiting_since: Option<Instant>,
}

/// How long a pending request may go without any result before the shown figures are called
/// stale on screen (a drag's results arrive every frame or two; a 20 000-pose grid takes
/// seconds).
pub const STALE_AFTER_S: f64 = 0.5;

impl AccuracyState {
    /// A newer job was sent.
    pub fn requested(&mut self, job: JobId) {
        let now = Instant::now();
        if !self.is_running() {
            self.waiting_since = Some(now);
        }
        self.requested = Some(job);
        self.requested_at = Some(now);
        self.blocked = None;
    }

    /// True while the newest request has not been answered.
    pub fn is_running(&self) -> bool {
        self.requested.is_some_and(|j| j > self.shown_job)
    }

    /// True when the shown result is not that of the current document.
    pub fn is_stale(&self) -> bool {
        self.blocked.is_some() || self.is_running() || self.failure.is_some()
    }

    /// Whether the figures should be marked stale on screen at `now`: the layout cannot be
    /// computed, the newest computation failed, or a request has been pending
    /// [`STALE_AFTER_S`] without any result. Not while results keep coming (a drag): marking
    /// those made the summary's warning and its paper rows flash on and off with every edit.
    pub fn looks_stale_at(&self, now: Instant) -> bool {
        self.blocked.is_some()
            || self.failure.is_some()
            || (self.is_running()
                && self.waiting_since.is_some_and(|t| {
                    now.saturating_duration_since(t).as_secs_f64() >= STALE_AFTER_S
                }))
    }

    /// Takes a result from the worker; returns false when it was older than the shown one.
    pub fn receive(&mut self, job: JobId, outcome: Result<Arc<AccuracyResult>, String>) -> bool {
        if job <= self.shown_job {
            return false;
        }
        self.shown_job = job;
        self.results_received += 1;
        self.waiting_since = self.is_running().then(Instant::now);
        if self.requested == Some(job) {
            self.progress = None;
            self.last_latency_s = self.requested_at.map(|t| t.elapsed().as_secs_f64());
        }
        match outcome {
            Ok(r) => {
                self.shown = Some(r);
                self.failure = None;
            }
            Err(e) => self.failure = Some(e),
        }
        true
    }
}

/// Per-pose values of one measure, in display units (mm or degrees); NaN where undefined.
pub fn pose_values(result: &AccuracyResult, measure: ErrorMeasure, mode: MapMode) -> Vec<f64> {
    (0..result.sweep.poses.len())
        .map(|i| pose_value(result, measure, mode, i))
        .collect()
}

/// Whether the values of `mode` are a 6-DOF sensor's (every map of a layout with one).
pub fn six_dof_values(result: &AccuracyResult, mode: MapMode) -> bool {
    match mode {
        MapMode::MonteCarlo | MapMode::Crlb => result.is_six_dof(),
        MapMode::Distortion => result.distortion.as_ref().is_some_and(|d| d.is_six_dof()),
        MapMode::ModelError => result.model_error.as_ref().is_some_and(|m| m.is_six_dof()),
    }
}

/// The measure shown for the display's choice `measure` in `mode`: a 6-DOF sensor's measures
/// (position, rotation, roll) where the values are its ([`six_dof_values`]), a 5-DOF one's
/// elsewhere — [`ErrorMeasure::for_sensor`].
pub fn shown_measure(
    result: &AccuracyResult,
    measure: ErrorMeasure,
    mode: MapMode,
) -> ErrorMeasure {
    measure.for_sensor(six_dof_values(result, mode))
}

/// The value of pose `i` in [`pose_values`] (NaN where there is none), of the measure
/// [`shown_measure`] gives for `measure`.
pub fn pose_value(result: &AccuracyResult, measure: ErrorMeasure, mode: MapMode, i: usize) -> f64 {
    let measure = shown_measure(result, measure, mode);
    if let (Some(six), MapMode::MonteCarlo | MapMode::Crlb) = (&result.sixdof, mode) {
        return six.value(measure, mode, i);
    }
    match mode {
        MapMode::MonteCarlo => result
            .sweep
            .poses
            .get(i)
            .map_or(f64::NAN, |p| match measure {
                ErrorMeasure::Position => p.errors.position_m * 1e3,
                ErrorMeasure::AxisAngle => p.errors.axis_rad.to_degrees(),
                ErrorMeasure::PhiThetaSum => p.errors.orientation_rad.to_degrees(),
                // A one-coil result has no 6-DOF measures (`shown_measure` never gives them).
                ErrorMeasure::Rotation | ErrorMeasure::Roll => f64::NAN,
            }),
        MapMode::Crlb => match result.crlb.as_ref().and_then(|m| m.get(i)) {
            Some(Some((pos, _))) if measure == ErrorMeasure::Position => pos * 1e3,
            Some(Some((_, axis))) => axis.to_degrees(),
            _ => f64::NAN,
        },
        MapMode::Distortion => super::distortion_map::distortion_value(result, measure, i),
        MapMode::ModelError => super::model_error::model_error_value(result, measure, i),
    }
}

/// The caption of the values [`pose_value`] gives for `measure` in `mode`.
pub fn values_caption(result: &AccuracyResult, measure: ErrorMeasure, mode: MapMode) -> String {
    match (mode, shown_measure(result, measure, mode)) {
        (MapMode::MonteCarlo, m) => m.label().to_string(),
        (MapMode::Crlb, ErrorMeasure::Position) => "CRLB position std (mm)".into(),
        (MapMode::Crlb, ErrorMeasure::Rotation) => "CRLB rotation std (°)".into(),
        (MapMode::Crlb, ErrorMeasure::Roll) => "CRLB roll std (°)".into(),
        (MapMode::Crlb, _) => "CRLB axis std (°)".into(),
        (MapMode::Distortion, m) => format!("{} with metal − without", m.label()),
        (MapMode::ModelError, m) => format!("dipole model error: {}", m.label()),
    }
}

/// Statistics of the finite values (the core's [`Stats::of`]).
pub fn finite_stats(values: &[f64]) -> Stats {
    let v: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    Stats::of(&v)
}

/// The colour scale of a map: from 0 to the 95th percentile (larger values saturate), never empty.
pub fn color_range(values: &[f64]) -> (f64, f64) {
    let s = finite_stats(values);
    let hi = if s.p95.is_finite() && s.p95 > 0.0 {
        s.p95
    } else if s.max.is_finite() && s.max > 0.0 {
        s.max
    } else {
        1.0
    };
    (0.0, hi)
}

/// The colours of a map of `mode`: `(lo, hi, colormap)`. Unsigned values: [`color_range`] on
/// viridis. Signed values ([`MapMode::is_signed`]): from −a to a, a the 95th percentile of the
/// finite values' magnitudes (larger ones saturate), on the diverging coolwarm, so that 0 is its
/// grey middle and a negative value is not shown as 0.
pub fn color_scale(values: &[f64], mode: MapMode) -> (f64, f64, Colormap) {
    if !mode.is_signed() {
        let (lo, hi) = color_range(values);
        return (lo, hi, Colormap::Viridis);
    }
    let magnitudes: Vec<f64> = values.iter().map(|v| v.abs()).collect();
    let (_, a) = color_range(&magnitudes);
    (-a, a, Colormap::CoolWarm)
}

/// Statistics of the values per z layer of a grid: `(z_mm, stats)` for each layer.
pub fn layer_stats(result: &AccuracyResult, values: &[f64]) -> Vec<(f64, Stats)> {
    let Some(grid) = result.request.volume.grid else {
        return Vec::new();
    };
    let per_layer = grid.count[0] * grid.count[1];
    (0..grid.count[2])
        .map(|k| {
            let z = grid.min_mm[2] + k as f64 * grid.step_mm[2];
            let slice =
                &values[(k * per_layer).min(values.len())..((k + 1) * per_layer).min(values.len())];
            (z, finite_stats(slice))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn older_results_are_dropped_and_staleness_follows_requests() {
        let mut st = AccuracyState::default();
        st.requested(3);
        assert!(st.is_running() && st.is_stale());
        assert!(st.receive(2, Err("old".into())));
        assert!(st.is_running());
        assert!(!st.receive(1, Err("older".into())));
        assert_eq!(st.failure.as_deref(), Some("old"));
        assert!(st.receive(3, Err("x".into())));
        assert!(!st.is_running());
        assert!(st.last_latency_s.is_some());
    }

    #[test]
    fn figures_look_stale_only_when_results_stop_coming() {
        use std::time::Duration;
        let ms = Duration::from_millis;
        // A result arrives (what it holds does not matter to the timing: an `Err` without its
        // failure stands for an `Ok`, whose sweep is costly to build here).
        let arrive = |st: &mut AccuracyState, job| {
            assert!(st.receive(job, Err(String::new())));
            st.failure = None;
        };
        let mut st = AccuracyState::default();
        st.requested(1);
        let t0 = st.waiting_since.unwrap();
        assert!(st.is_stale() && !st.looks_stale_at(t0 + ms(100)));
        assert!(st.looks_stale_at(t0 + ms(600)));
        // A drag: a new request every frame, a result of an older one every frame or two; the
        // wait restarts at each result.
        st.requested(2);
        assert_eq!(
            st.waiting_since,
            Some(t0),
            "a newer request does not restart the wait"
        );
        arrive(&mut st, 1);
        let t1 = st.waiting_since.expect("job 2 still pending");
        assert!(t1 >= t0 && !st.looks_stale_at(t1 + ms(100)));
        assert!(st.looks_stale_at(t1 + ms(600)));
        arrive(&mut st, 2);
        assert!(!st.is_running() && st.waiting_since.is_none());
        assert!(!st.looks_stale_at(t1 + ms(600)));
        // A failure and an invalid layout are stale at once.
        st.requested(3);
        assert!(st.receive(3, Err("a grid point on a coil centre".into())));
        assert!(st.looks_stale_at(Instant::now()));
        st.failure = None;
        st.blocked = Some("4 coils".into());
        assert!(st.looks_stale_at(Instant::now()));
    }

    #[test]
    fn a_signed_map_is_coloured_symmetrically_about_zero_on_a_diverging_map() {
        // The bug: the distortion map's colours ran from 0 to the p95, so the poses whose error
        // the metal lowered (a third of preset b's with a sphere near the volume) were drawn as
        // unchanged. Values −10 … 10 in steps of 0.1: the p95 of the magnitudes is 9.5.
        let v: Vec<f64> = (-100..=100).map(|i| f64::from(i) / 10.0).collect();
        let (lo, hi, cmap) = color_scale(&v, MapMode::Distortion);
        assert!((hi - 9.5).abs() < 0.05, "{hi}");
        assert_eq!(lo, -hi);
        assert_eq!(cmap, Colormap::CoolWarm);
        // 0 is the middle of the map; −2 is bluer than it, +2 redder.
        let at = |x: f64| cmap.sample_srgb(((x - lo) / (hi - lo)) as f32);
        assert_eq!(at(0.0), [0xdd, 0xdd, 0xdd]);
        let (neg, pos) = (at(-2.0), at(2.0));
        assert!(neg[2] > neg[0] && pos[0] > pos[2], "{neg:?} {pos:?}");
        // Unsigned modes keep 0 … p95 on viridis.
        let (lo, _, cmap) = color_scale(&v, MapMode::MonteCarlo);
        assert_eq!((lo, cmap), (0.0, Colormap::Viridis));
    }

    #[test]
    fn color_range_is_the_p95_of_finite_values() {
        let v: Vec<f64> = (0..=100).map(f64::from).chain([f64::NAN]).collect();
        let (lo, hi) = color_range(&v);
        assert_eq!(lo, 0.0);
        assert!((hi - 95.0).abs() < 1e-9);
        assert_eq!(color_range(&[f64::NAN]), (0.0, 1.0));
    }
}
