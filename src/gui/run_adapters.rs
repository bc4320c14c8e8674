//! The long runs as [`ExperimentRun`]s: thin adapters over the core's step-wise experiments,
//! driven through the core's one stepping interface ([`Stepper`]: one step, progress), turning
//! each step's record into a [`StepUpdate`] for the plots.

use super::held_out_live::{HeldOutFigures, LiveHeldOut};
use super::run_events::{
    ExperimentRun, KalmanPoint, OptimisationPoint, RunOutcome, StepData, StepUpdate,
};
use crate::experiments::calibration_experiment::{
    CalibrationExperiment, CalibrationExperimentConfig,
};
use crate::experiments::kalman_experiment::{KalmanConfig, KalmanExperiment, Trajectory};
use crate::experiments::{
    LayoutOptimizer, Objective, OptimizerOptions, OptimizerRecord, Region, Stepper,
};
use crate::figures::accuracy_figures::short;
use crate::sim::{Layout, NoiseModel};

fn f4(v: f64) -> String {
    format!("{v:.4}")
}

/// The paper's calibration experiment on the layout being edited (Table 2 shifts × scale;
/// [`CalibrationExperiment::new`]).
pub struct CalibrationRun {
    experiment: Option<CalibrationExperiment>,
    initial_sent: bool,
}

impl CalibrationRun {
    /// Sets the experiment up on `layout` (simulates the measured voltages).
    pub fn new(layout: &Layout, config: &CalibrationExperimentConfig) -> Result<Self, String> {
        let experiment = CalibrationExperiment::new(layout, config).map_err(|e| e.to_string())?;
        Ok(Self {
            experiment: Some(experiment),
            initial_sent: false,
        })
    }
}

impl ExperimentRun for CalibrationRun {
    fn step(&mut self) -> Result<StepUpdate, String> {
        let e = self
            .experiment
            .as_mut()
            .ok_or("the calibration has finished")?;
        // The first "step" reports record 0 (the nominal layout), so the plots start there.
        let r = if self.initial_sent {
            Stepper::step(e).map_err(|e| e.to_string())?
        } else {
            self.initial_sent = true;
            *e.calibration()
                .history()
                .first()
                .ok_or("the calibration has no record 0")?
        };
        Ok(StepUpdate {
            fraction: Some(Stepper::progress(e).fraction() as f32),
            text: format!("iteration {}: residual {:.3e} V", r.iteration, r.residual_v),
            data: StepData::Calibration(r),
            ghost: Some(e.calibration().current_layout()),
            target: Some(e.truth().clone()),
        })
    }

    fn is_finished(&self) -> bool {
        self.initial_sent
            && self
                .experiment
                .as_ref()
                .is_none_or(CalibrationExperiment::is_finished)
    }

    fn finish(&mut self) -> Result<RunOutcome, String> {
        let e = self
            .experiment
            .take()
            .ok_or("the calibration has finished")?;
        let r = e.finish().map_err(|e| e.to_string())?;
        let t = r.tracking_position_rms_mm;
        Ok(RunOutcome {
            text: format!(
                "{} after {} iterations: max coil error {:.4} mm / {:.4}° (before {:.2} mm / {:.2}°)",
                if r.converged { "converged" } else { "stopped" },
                r.iterations,
                r.max_coil_position_error_mm.after,
                r.max_coil_orientation_error_deg.after,
                r.max_coil_position_error_mm.before,
                r.max_coil_orientation_error_deg.before,
            ),
            layout: Some(r.calibrated),
            kalman: None,
            kalman6: None,
            protocol: None,
            figures: vec![
                (
                    "max coil position error before (mm)".into(),
                    f4(r.max_coil_position_error_mm.before),
                ),
                (
                    "max coil position error after (mm)".into(),
                    f4(r.max_coil_position_error_mm.after),
                ),
                (
                    "max coil orientation error before (°)".into(),
                    f4(r.max_coil_orientation_error_deg.before),
                ),
                (
                    "max coil orientation error after (°)".into(),
                    f4(r.max_coil_orientation_error_deg.after),
                ),
                // The tracking sweeps have noise of their own, whatever the calibration's
                // (calibration_experiment.rs): the labels say which.
                (tracking_label("nominal"), f4(t.before)),
                (tracking_label("calibrated"), f4(t.after)),
                (tracking_label("true"), f4(t.unshifted)),
            ]
            .into_iter()
            .chain(r.tracking_rotation_rms_deg.iter().flat_map(|t| {
                [
                    (
                        "6-DOF rotation RMS, nominal model (°)".to_string(),
                        f4(t.before),
                    ),
                    (
                        "6-DOF rotation RMS, calibrated model (°)".to_string(),
                        f4(t.after),
                    ),
                    (
                        "6-DOF rotation RMS, true model (°)".to_string(),
                        f4(t.unshifted),
                    ),
                ]
            }))
            .collect(),
        })
    }
}

/// The label of one tracking-RMS row: the model, and the noise of the tracking sweeps.
fn tracking_label(model: &str) -> String {
    let dbw = crate::experiments::calibration_experiment::TRACKING_NOISE_DBW;
    // A typographic minus, as the tab's other noise levels.
    let level = format!("{dbw:.0}").replace('-', "−");
    format!("tracking RMS at {level} dBW, {model} model (mm)")
}

/// The paper's Kalman experiment on a layout.
pub struct KalmanRun {
    experiment: Option<KalmanExperiment>,
    samples: usize,
}

impl KalmanRun {
    /// The experiment on `layout` with `noise` and `seed` and the filter `config`, along the
    /// paper's track sampled every `config.dt_s` ([`Trajectory::paper_every`]).
    pub fn new(
        layout: &Layout,
        noise: NoiseModel,
        seed: u64,
        config: KalmanConfig,
    ) -> Result<Self, String> {
        let trajectory = Trajectory::paper_every(config.dt_s)
            .ok_or_else(|| format!("{} s is not a sample interval", config.dt_s))?;
        let experiment = KalmanExperiment::with_trajectory(layout, noise, seed, config, trajectory)
            .map_err(|e| e.to_string())?;
        let samples = experiment.trajectory().samples.max(1);
        Ok(Self {
            experiment: Some(experiment),
            samples,
        })
    }
}

impl ExperimentRun for KalmanRun {
    fn step(&mut self) -> Result<StepUpdate, String> {
        let e = self
            .experiment
            .as_mut()
            .ok_or("the Kalman run has finished")?;
        let total = self.samples;
        match Stepper::step(e) {
            Ok(s) => {
                let p = KalmanPoint {
                    t_s: s.t_s,
                    truth: s.truth,
                    raw: s.raw,
                    filtered: s.filtered,
                    raw_error_mm: s.raw_errors.position_m * 1e3,
                    filtered_error_mm: s.filtered_errors.position_m * 1e3,
                    errors6: None,
                    truth_rotation: None,
                };
                let progress = Stepper::progress(e);
                let done = progress.done;
                Ok(StepUpdate {
                    fraction: Some(progress.fraction() as f32),
                    text: format!(
                        "sample {done} of {total}: raw error {:.2} mm, filtered {:.2} mm",
                        p.raw_error_mm, p.filtered_error_mm
                    ),
                    data: StepData::Kalman(p),
                    ghost: None,
                    target: None,
                })
            }
            Err(err) => Err(err.to_string()),
        }
    }

    fn is_finished(&self) -> bool {
        self.experiment
            .as_ref()
            .is_none_or(KalmanExperiment::is_finished)
    }

    fn finish(&mut self) -> Result<RunOutcome, String> {
        let e = self
            .experiment
            .take()
            .ok_or("the Kalman run has finished")?;
        if let Some(err) = e.error() {
            return Err(err.to_string());
        }
        let r = e.finish();
        let mut outcome = RunOutcome {
            text: format!(
                "{} samples: position RMS raw {:.2} mm, filtered {:.2} mm, smoothed {:.2} mm \
                 (process noise {} mm/s², {} °/s²)",
                r.samples.len(),
                r.raw.position_rms_mm,
                r.filtered.position_rms_mm,
                r.smoothed.position_rms_mm,
                short(r.config.process_accel_std.position_m_s2 * 1e3),
                short(r.config.process_accel_std.angle_rad_s2.to_degrees())
            ),
            layout: None,
            kalman: None,
            kalman6: None,
            protocol: None,
            figures: vec![
                ("raw position RMS (mm)".into(), f4(r.raw.position_rms_mm)),
                (
                    "filtered position RMS (mm)".into(),
                    f4(r.filtered.position_rms_mm),
                ),
                (
                    "smoothed position RMS (mm)".into(),
                    f4(r.smoothed.position_rms_mm),
                ),
                ("raw axis RMS (°)".into(), f4(r.raw.axis_rms_deg)),
                ("filtered axis RMS (°)".into(), f4(r.filtered.axis_rms_deg)),
                ("smoothed axis RMS (°)".into(), f4(r.smoothed.axis_rms_deg)),
                (
                    "raw |Δφ|+|Δθ| RMS (°)".into(),
                    f4(r.raw.orientation_rms_deg),
                ),
                (
                    "filtered |Δφ|+|Δθ| RMS (°)".into(),
                    f4(r.filtered.orientation_rms_deg),
                ),
                (
                    "smoothed |Δφ|+|Δθ| RMS (°)".into(),
                    f4(r.smoothed.orientation_rms_deg),
                ),
                ("failed raw solves".into(), r.failed_solves.to_string()),
            ],
        };
        outcome.kalman = Some(Box::new(r));
        Ok(outcome)
    }
}

/// The layout optimiser (pattern search over the coil shifts), set up on the worker at its first
/// step (evaluating the start layout takes a sweep). After each step that changed the best
/// layout it computes the held-out figures of the new best ([`LiveHeldOut`]), on the worker.
pub struct OptimisationRun {
    start: Layout,
    objective: Objective,
    region: Region,
    options: OptimizerOptions,
    optimizer: Option<LayoutOptimizer>,
    held_out: LiveHeldOut,
    done: bool,
}

impl OptimisationRun {
    /// An optimisation of `start`.
    pub fn new(
        start: &Layout,
        objective: Objective,
        region: Region,
        options: OptimizerOptions,
    ) -> Self {
        Self {
            start: start.clone(),
            objective,
            region,
            options,
            optimizer: None,
            held_out: LiveHeldOut::default(),
            done: false,
        }
    }

    /// The optimiser's settings.
    pub fn options(&self) -> &OptimizerOptions {
        &self.options
    }

    /// The held-out figures of `o`'s best layout, for a Monte-Carlo objective only: F1 and the
    /// CRLB forms have the same value on every seed, and their "held-out" figures would only
    /// repeat the best value as if noise had been drawn.
    fn held_out_of(
        held_out: &mut LiveHeldOut,
        o: &LayoutOptimizer,
    ) -> Result<Option<HeldOutFigures>, String> {
        if o.objective().is_deterministic() {
            return Ok(None);
        }
        held_out.refresh(o).map(Some)
    }

    fn update(
        objective: Objective,
        o: &LayoutOptimizer,
        r: &OptimizerRecord,
        held_out: Option<HeldOutFigures>,
    ) -> StepUpdate {
        let unit = objective.display_unit();
        let best = objective.display_value(r.best_value);
        let held_text = held_out
            .map(|h| format!(", held-out mean {:.6}", h.mean))
            .unwrap_or_default();
        StepUpdate {
            fraction: Some(Stepper::progress(o).fraction() as f32),
            text: format!(
                "iteration {}, {} evaluations: best {best:.6} {unit}{held_text}",
                r.iteration, r.evaluations
            ),
            data: StepData::Optimisation(OptimisationPoint {
                iteration: r.iteration,
                evaluations: r.evaluations,
                best_value: best,
                mesh: r.mesh_size,
                held_out,
            }),
            ghost: Some(o.best_layout()),
            target: None,
        }
    }

    fn outcome(&mut self, finished: bool) -> Result<RunOutcome, String> {
        let o = self
            .optimizer
            .as_ref()
            .ok_or("the optimiser did not start")?;
        let unit = self.objective.display_unit();
        let start = self.objective.display_value(o.start_value());
        let best = self.objective.display_value(o.best_value());
        let layout = o.best_layout();
        let ok = o.constraints().satisfied(&layout);
        let held = Self::held_out_of(&mut self.held_out, o)?;
        let mut figures = vec![
            (format!("start value ({unit})"), format!("{start:.6}")),
            (format!("best value ({unit})"), format!("{best:.6}")),
        ];
        if let Some(h) = held {
            figures.extend([
                (
                    format!("held-out mean, {} ({unit})", h.seeds_text()),
                    format!("{:.6}", h.mean),
                ),
                (
                    format!("held-out min … max ({unit})"),
                    format!("{:.6} … {:.6}", h.min, h.max),
                ),
            ]);
        }
        // A CRLB objective's prediction, measured: its Monte-Carlo form on the same seeds.
        if let Some(mc) = o.held_out_monte_carlo() {
            let (mc, m) = mc.map_err(|e| e.to_string())?;
            let m = HeldOutFigures::from_core(mc, &m);
            figures.push((
                format!("held-out {} mean ({})", mc.name(), mc.display_unit()),
                format!("{:.6}", m.mean),
            ));
            figures.push((
                format!("held-out {} min … max ({})", mc.name(), mc.display_unit()),
                format!("{:.6} … {:.6}", m.min, m.max),
            ));
        }
        figures.extend([
            ("evaluations".into(), o.evaluations().to_string()),
            ("restarts done".into(), o.restarts_done().to_string()),
            (
                "constraints satisfied".into(),
                if ok { "yes".into() } else { "no".into() },
            ),
        ]);
        Ok(RunOutcome {
            text: format!(
                "{}: {} from {} to {best:.6} {unit}{} after {} evaluations{}",
                if finished { "finished" } else { "best so far" },
                self.objective.name(),
                format_args!("{start:.6}"),
                held.map(|h| format!(" (held-out {:.6})", h.mean))
                    .unwrap_or_default(),
                o.evaluations(),
                if ok { "" } else { " (constraints violated!)" }
            ),
            layout: Some(layout),
            kalman: None,
            kalman6: None,
            protocol: None,
            figures,
        })
    }
}

impl ExperimentRun for OptimisationRun {
    fn step(&mut self) -> Result<StepUpdate, String> {
        match &mut self.optimizer {
            None => {
                let o =
                    LayoutOptimizer::new(&self.start, self.objective, self.region, self.options)
                        .map_err(|e| e.to_string())?;
                let first = *o
                    .history()
                    .first()
                    .ok_or("the optimiser has no start record")?;
                let h = Self::held_out_of(&mut self.held_out, &o)?;
                let update = Self::update(self.objective, &o, &first, h);
                self.optimizer = Some(o);
                Ok(update)
            }
            Some(o) => {
                let r = Stepper::step(o).map_err(|e| e.to_string())?;
                self.done = Stepper::is_finished(o);
                let h = Self::held_out_of(&mut self.held_out, o)?;
                Ok(Self::update(self.objective, o, &r, h))
            }
        }
    }

    fn is_finished(&self) -> bool {
        self.done
    }

    fn finish(&mut self) -> Result<RunOutcome, String> {
        self.outcome(true)
    }

    fn cancelled(&mut self) -> Option<RunOutcome> {
        self.outcome(false).ok()
    }
}
