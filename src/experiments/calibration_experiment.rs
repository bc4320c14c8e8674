//! The paper's calibration experiment (sections 4.2, 5.2; docs/MODEL.md "Calibration"), on the
//! paper's layout (b) or any other.
//!
//! - Nominal layout: the layout given (the paper: preset b) as a model of its coils alone
//!   ([`coils_only`]: its distorters and `[electronics]` chain left out, so the experiment
//!   isolates the coil pose errors). True layout: nominal shifted by the Table 2 shifts × `scale`
//!   ([`table2_shifts_for`]: coil i gets row i mod 8 of the table's eight).
//! - "Measured" voltages: the true layout's voltages at the chosen test poses, plus the noise of
//!   `noise` drawn with `seed` (pose j of the 726 draws from stream j, so a subset sees the same
//!   noise as the full set at its poses). A 6-DOF sensor (`[[sensor.coil]]`) is at the 6-DOF
//!   test poses of [`poses6_of`]; each of its coils at each pose is one measurement of the
//!   transmitters ([`coil_measurements6`]).
//! - Samples: `samples` of the 726 test poses, evenly spaced in index ([`sample_indices`]). The
//!   test volume's index runs x fastest, then y, then z, with the orientation sweeping with the
//!   index, so an even spacing covers all layers and orientations.
//! - The calibration ([`Calibration`]) starts at the nominal layout.
//! - Coil errors before/after: the largest over the coils of `|r_est − r_true|` (mm) and of the
//!   angle between the estimated and the true axis (degrees); "before" is the nominal layout.
//! - Tracking error ([`tracking_summary`], or for a 6-DOF sensor the 6-DOF sweep of
//!   [`accuracy6_with`]): all 726 test poses, measured with the TRUE layout at −100 dBW
//!   ([`TRACKING_NOISE_DBW`], seed `seed + 1`, the same noise for the three models), solved from
//!   the true pose with retries (docs/MODEL.md "Pose solving") using as model
//!   - `before`: the nominal layout (what a user has without calibration),
//!   - `after`: the calibrated layout,
//!   - `unshifted`: the true layout itself, i.e. a system whose model has no pose error: the
//!     level calibration can at best return to.
//!
//!   `tracking_position_rms_mm` is the RMS position error (eq. 7) of each sweep.

use super::calibration::{
    Calibration, CalibrationOptions, CalibrationRecord, CoilError, coil_errors, coil_measurements6,
    table2_shifts,
};
use super::sixdof_accuracy::{Accuracy6Summary, accuracy6_with, poses6_of};
use crate::sim::constants::PAPER_NOISE_DBW;
use crate::sim::error_metrics::{ErrorSummary, PoseErrors};
use crate::sim::measurement_simulator::MeasurementSimulator;
use crate::sim::pose_solver::{SolverOptions, solve_with_retries};
use crate::sim::pose6::Pose6;
use crate::sim::pose6_solver::voltages6;
use crate::sim::{ForwardModel, Layout, NoiseModel, SimError, TestVolume};
use rayon::prelude::*;
use serde_json::{Value, json};
use std::time::Instant;

/// The noise of the tracking sweeps that judge a calibration, dBW (the paper's −100 dBW).
pub const TRACKING_NOISE_DBW: f64 = PAPER_NOISE_DBW;

/// The sample counts of the paper's Figure 8 sweep (50 … 726 poses).
pub const PAPER_SAMPLE_COUNTS: [usize; 8] = [50, 100, 200, 300, 400, 500, 600, 726];

/// Configuration of one run of the experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationExperimentConfig {
    /// Factor on the Table 2 shifts (the paper uses 1, 10 and 100).
    pub scale: f64,
    /// Noise on the measured voltages.
    pub noise: NoiseModel,
    /// Number of the 726 test poses used (5 … 726), evenly spaced.
    pub samples: usize,
    /// Seed of the measurement noise (the tracking sweeps use `seed + 1`).
    pub seed: u64,
}

impl Default for CalibrationExperimentConfig {
    /// Table 2 × 1, no noise, all 726 poses, seed 1.
    fn default() -> Self {
        Self {
            scale: 1.0,
            noise: NoiseModel::None,
            samples: 726,
            seed: 1,
        }
    }
}

/// A pair of values before and after calibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeforeAfter {
    /// With the nominal layout.
    pub before: f64,
    /// With the calibrated layout.
    pub after: f64,
}

/// The tracking RMS position error (mm) with three models of the same true system.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingRms {
    /// Model = nominal layout.
    pub before: f64,
    /// Model = calibrated layout.
    pub after: f64,
    /// Model = true layout (no model error).
    pub unshifted: f64,
}

/// Everything one run produces.
#[derive(Clone, Debug)]
pub struct CalibrationExperimentResult {
    /// The configuration.
    pub config: CalibrationExperimentConfig,
    /// Iterations of the calibration.
    pub iterations: usize,
    /// Whether every coil stopped on a tolerance.
    pub converged: bool,
    /// Largest coil position error, mm.
    pub max_coil_position_error_mm: BeforeAfter,
    /// Largest coil axis error, degrees.
    pub max_coil_orientation_error_deg: BeforeAfter,
    /// Per-coil errors of the nominal layout.
    pub coil_errors_before: Vec<CoilError>,
    /// Per-coil errors of the calibrated layout.
    pub coil_errors_after: Vec<CoilError>,
    /// The true shifts (Table 2 × scale), SI.
    pub true_shifts: Vec<[f64; 5]>,
    /// The estimated shifts, SI.
    pub estimated_shifts: Vec<[f64; 5]>,
    /// Tracking RMS position errors, mm.
    pub tracking_position_rms_mm: TrackingRms,
    /// A 6-DOF sensor's tracking RMS rotation-angle errors (of `R_est R_trueᵀ`) in the same
    /// sweeps, degrees; `None` for one coil.
    pub tracking_rotation_rms_deg: Option<TrackingRms>,
    /// The calibration history (record 0 = nominal).
    pub history: Vec<CalibrationRecord>,
    /// The calibrated layout: the layout given with the estimated coil poses (its distorters
    /// and electronics kept).
    pub calibrated: Layout,
    /// Wall time of the calibration (without the tracking sweeps), seconds.
    pub calibration_s: f64,
}

impl CalibrationExperimentResult {
    /// The JSON object of issue 3 item 6: `{"scale", "noise_dbw", "samples", "iterations",
    /// "max_coil_position_error_mm": {"before", "after"}, "max_coil_orientation_error_deg":
    /// {"before", "after"}, "tracking_position_rms_mm": {"before", "after", "unshifted"}}`, and
    /// for a 6-DOF sensor `"tracking_rotation_rms_deg"` alike.
    pub fn to_json(&self) -> Value {
        let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
        let tracking = |t: &TrackingRms| json!({"before": num(t.before), "after": num(t.after), "unshifted": num(t.unshifted)});
        let mut v = json!({
            "scale": num(self.config.scale),
            "noise_dbw": self.config.noise.dbw(),
            "samples": self.config.samples,
            "iterations": self.iterations,
            "max_coil_position_error_mm": {
                "before": num(self.max_coil_position_error_mm.before),
                "after": num(self.max_coil_position_error_mm.after),
            },
            "max_coil_orientation_error_deg": {
                "before": num(self.max_coil_orientation_error_deg.before),
                "after": num(self.max_coil_orientation_error_deg.after),
            },
            "tracking_position_rms_mm": tracking(&self.tracking_position_rms_mm),
        });
        if let Some(t) = &self.tracking_rotation_rms_deg {
            v["tracking_rotation_rms_deg"] = tracking(t);
        }
        v
    }
}

/// `n` of `total` indices, evenly spaced: `⌊k·total/n⌋` for k = 0 … n−1 (all distinct for
/// n ≤ total; n = total gives every index).
pub fn sample_indices(total: usize, n: usize) -> Vec<usize> {
    (0..n).map(|k| k * total / n).collect()
}

/// Table 2 × `scale` (the paper's eight coils).
pub fn scaled_table2(scale: f64) -> Vec<[f64; 5]> {
    table2_shifts_for(8, scale)
}

/// The true shifts of the experiment for a layout of `n_coils` coils, SI: Table 2 × `scale`,
/// coil i getting row i mod 8 of the table's eight (so the paper's layout b gets Table 2 itself,
/// and any layout shifts of the paper's sizes, 0.04–0.49 mm and 0.03–0.49° × `scale`).
pub fn table2_shifts_for(n_coils: usize, scale: f64) -> Vec<[f64; 5]> {
    let table = table2_shifts();
    (0..n_coils)
        .map(|i| table[i % table.len()].map(|v| v * scale))
        .collect()
}

/// `layout` as the experiment models it: its coils, field models and sensor, without its
/// distorters and `[electronics]` chain (the experiment isolates the coil pose errors, and its
/// noise is the white-noise level of its configuration).
pub fn coils_only(layout: &Layout) -> Layout {
    let mut l = layout.clone();
    l.distorters.clear();
    l.electronics = None;
    l
}

/// Whether [`coils_only`] leaves anything of `layout` out (what a caller tells its user).
pub fn leaves_out_anything(layout: &Layout) -> bool {
    !layout.distorters.is_empty() || layout.electronics.is_some()
}

/// The accuracy sweep of `volume` measured with `truth` (plus `noise` with `seed`, stream = pose
/// index) and solved with `model` from the true pose with retries (docs/MODEL.md "Pose solving").
pub fn tracking_summary(
    model: &Layout,
    truth: &Layout,
    volume: &TestVolume,
    noise: NoiseModel,
    seed: u64,
) -> Result<ErrorSummary, SimError> {
    let model = ForwardModel::new(model)?;
    let truth_model = ForwardModel::new(truth)?;
    if model.n_coils() != truth_model.n_coils() {
        return Err(SimError::Mismatch(format!(
            "the model has {} coils but the true layout {}",
            model.n_coils(),
            truth_model.n_coils()
        )));
    }
    let options = SolverOptions::for_noise_sigma(noise.sigma_v());
    let results: Vec<(PoseErrors, bool)> = volume
        .poses
        .par_iter()
        .enumerate()
        .map(|(j, pose)| {
            let mut u = truth_model.voltages_vec(pose).map_err(|e| match e {
                SimError::PoseOnCoil { coil, .. } => SimError::PoseOnCoil { pose: j, coil },
                other => other,
            })?;
            noise.apply_indexed(&mut u, seed, j as u64);
            let solve = solve_with_retries(&model, &u, pose, options)?;
            Ok((PoseErrors::between(pose, &solve.pose), solve.converged))
        })
        .collect::<Result<_, SimError>>()?;
    let errors: Vec<PoseErrors> = results.iter().map(|r| r.0).collect();
    let failed = results.iter().filter(|r| !r.1).count();
    Ok(ErrorSummary::of(&errors, failed))
}

/// The experiment, step-wise: [`Self::step`] is one calibration iteration; [`Self::finish`] runs
/// the tracking sweeps and gathers the result.
#[derive(Clone, Debug)]
pub struct CalibrationExperiment {
    config: CalibrationExperimentConfig,
    /// The layout given, with its distorters and electronics.
    layout: Layout,
    nominal: Layout,
    truth: Layout,
    true_shifts: Vec<[f64; 5]>,
    calibration: Calibration,
    calibration_s: f64,
}

impl CalibrationExperiment {
    /// Sets up the experiment on `layout` (module documentation): the measured voltages, the
    /// calibration at the nominal layout ([`coils_only`]`(layout)`).
    /// Errors: an invalid layout, `samples` outside 5 … 726, a non-finite scale, a test pose on a
    /// transmitter's centre.
    pub fn new(layout: &Layout, config: &CalibrationExperimentConfig) -> Result<Self, SimError> {
        let volume = TestVolume::paper();
        if !config.scale.is_finite() {
            return Err(SimError::invalid(
                "scale",
                format!("{} is not a finite number", config.scale),
            ));
        }
        if !(5..=volume.len()).contains(&config.samples) {
            return Err(SimError::invalid(
                "samples",
                format!(
                    "{} is outside 5 … {} (the test poses)",
                    config.samples,
                    volume.len()
                ),
            ));
        }
        layout.validate()?;
        let nominal = coils_only(layout);
        let true_shifts = table2_shifts_for(nominal.coils.len(), config.scale);
        let truth = nominal.shifted(&true_shifts);
        let truth_model = ForwardModel::new(&truth)?;
        let indices = sample_indices(volume.len(), config.samples);
        let (poses, measured) = if nominal.sensor_coils.is_empty() {
            let poses: Vec<_> = indices.iter().map(|&j| volume.poses[j]).collect();
            let measured = indices
                .iter()
                .map(|&j| {
                    let mut u = truth_model.voltages_vec(&volume.poses[j])?;
                    config.noise.apply_indexed(&mut u, config.seed, j as u64);
                    Ok(u)
                })
                .collect::<Result<Vec<_>, SimError>>()?;
            (poses, measured)
        } else {
            // A 6-DOF sensor: the noise over all C·N amplitudes of pose j from its stream, as
            // the 6-DOF accuracy sweep draws it.
            let coils = &nominal.sensor_coils;
            let all6 = poses6_of(&volume);
            let poses6: Vec<Pose6> = indices.iter().map(|&j| all6[j]).collect();
            let measured6 = indices
                .iter()
                .zip(&poses6)
                .map(|(&j, p)| {
                    let mut u = vec![0.0; truth_model.n_coils() * coils.len()];
                    voltages6(&truth_model, coils, p, &mut u).map_err(|e| match e {
                        SimError::PoseOnCoil { coil, .. } => SimError::PoseOnCoil { pose: j, coil },
                        other => other,
                    })?;
                    config.noise.apply_indexed(&mut u, config.seed, j as u64);
                    Ok(u)
                })
                .collect::<Result<Vec<_>, SimError>>()?;
            coil_measurements6(coils, &poses6, &measured6)
        };
        let calibration =
            Calibration::new(&nominal, &poses, &measured, CalibrationOptions::default())?
                .with_truth(&truth);
        Ok(Self {
            config: *config,
            layout: layout.clone(),
            nominal,
            truth,
            true_shifts,
            calibration,
            calibration_s: 0.0,
        })
    }

    /// ONE calibration iteration.
    pub fn step(&mut self) -> &CalibrationRecord {
        let t = Instant::now();
        self.calibration.step();
        self.calibration_s += t.elapsed().as_secs_f64();
        self.calibration.history().last().expect("record 0 exists")
    }

    /// True when the calibration has stopped.
    pub fn is_finished(&self) -> bool {
        self.calibration.is_finished()
    }

    /// The calibration in progress.
    pub fn calibration(&self) -> &Calibration {
        &self.calibration
    }

    /// The true layout (nominal + the shifts of [`table2_shifts_for`]).
    pub fn truth(&self) -> &Layout {
        &self.truth
    }

    /// The nominal layout ([`coils_only`] of the layout given).
    pub fn nominal(&self) -> &Layout {
        &self.nominal
    }

    /// Runs the three tracking sweeps and gathers the result (from the calibration's state as it
    /// is; call after [`Self::is_finished`] for the converged figures).
    pub fn finish(self) -> Result<CalibrationExperimentResult, SimError> {
        let estimate = self.calibration.current_layout();
        let before = coil_errors(&self.nominal, &self.truth);
        let after = coil_errors(&estimate, &self.truth);
        let max = |e: &[CoilError], f: fn(&CoilError) -> f64| e.iter().map(f).fold(0.0, f64::max);
        let volume = TestVolume::paper();
        let noise = NoiseModel::Dbw(TRACKING_NOISE_DBW);
        let seed = self.config.seed.wrapping_add(1);
        let poses6 = (!self.truth.sensor_coils.is_empty()).then(|| poses6_of(&volume));
        // (position RMS mm, a 6-DOF sensor's rotation RMS deg) of the sweep with `model`.
        let rms = |model: &Layout| -> Result<(f64, f64), SimError> {
            Ok(match &poses6 {
                None => {
                    let s = tracking_summary(model, &self.truth, &volume, noise, seed)?;
                    (s.position_mm.rms, f64::NAN)
                }
                Some(poses6) => {
                    let sim = MeasurementSimulator::new(&self.truth, noise, seed)?;
                    let s = Accuracy6Summary::of(&accuracy6_with(model, &sim, poses6)?);
                    (s.position_mm.rms, s.rotation_deg.rms)
                }
            })
        };
        let (rms_before, rms_after, rms_true) =
            (rms(&self.nominal)?, rms(&estimate)?, rms(&self.truth)?);
        let tracking = TrackingRms {
            before: rms_before.0,
            after: rms_after.0,
            unshifted: rms_true.0,
        };
        let tracking_rotation = poses6.is_some().then_some(TrackingRms {
            before: rms_before.1,
            after: rms_after.1,
            unshifted: rms_true.1,
        });
        Ok(CalibrationExperimentResult {
            config: self.config,
            iterations: self.calibration.iterations(),
            converged: self.calibration.converged(),
            max_coil_position_error_mm: BeforeAfter {
                before: max(&before, |e| e.position_mm),
                after: max(&after, |e| e.position_mm),
            },
            max_coil_orientation_error_deg: BeforeAfter {
                before: max(&before, |e| e.orientation_deg),
                after: max(&after, |e| e.orientation_deg),
            },
            coil_errors_before: before,
            coil_errors_after: after,
            true_shifts: self.true_shifts,
            estimated_shifts: self.calibration.shifts(),
            tracking_position_rms_mm: tracking,
            tracking_rotation_rms_deg: tracking_rotation,
            history: self.calibration.history().to_vec(),
            // The layout given with the estimated coil poses: its distorters and electronics
            // are kept (a user who loads it loses nothing of the layout).
            calibrated: Layout {
                coils: estimate.coils,
                ..self.layout
            },
            calibration_s: self.calibration_s,
        })
    }
}

/// Runs the experiment on `layout` to the end.
pub fn run_calibration_experiment(
    layout: &Layout,
    cfg: &CalibrationExperimentConfig,
) -> Result<CalibrationExperimentResult, SimError> {
    let mut exp = CalibrationExperiment::new(layout, cfg)?;
    while !exp.is_finished() {
        exp.step();
    }
    exp.finish()
}

/// The experiment on `layout` for each sample count in `samples` (the paper's Figure 8 sweep),
/// `cfg.samples` ignored. `progress(done, total)` is called after each run; returning false
/// cancels with [`SimError::Cancelled`].
pub fn run_calibration_sweep(
    layout: &Layout,
    cfg: &CalibrationExperimentConfig,
    samples: &[usize],
    mut progress: impl FnMut(usize, usize) -> bool,
) -> Result<Vec<CalibrationExperimentResult>, SimError> {
    let mut out = Vec::with_capacity(samples.len());
    for (k, &n) in samples.iter().enumerate() {
        out.push(run_calibration_experiment(
            layout,
            &CalibrationExperimentConfig { samples: n, ..*cfg },
        )?);
        if !progress(k + 1, samples.len()) {
            return Err(SimError::Cancelled);
        }
    }
    Ok(out)
}
