//! The paper's Kalman experiment with a 6-DOF sensor (two or more coils; docs/MODEL.md "Kalman
//! filtering", "Beyond the paper"): the filter is the multiplicative (error-state) filter of
//! [`super::error_state_kalman6`], whose rotation error is a rotation vector on SO(3) (why: that
//! module's documentation).
//!
//! The trajectory ([`Trajectory6::paper`]) is the paper's ([`Trajectory::paper`]: from
//! (0, 0, 350) mm at (1, 2, 3) mm/s, the axis angles from (−180°, −180°) at (1, 2) °/s) with the
//! sensor's mean coil axis along the paper's axis and a roll equal to the yaw, as the 6-DOF
//! accuracy sweep's poses ([`super::sixdof_accuracy::poses6_of`]): `R(t) = Rz(φ) Ry(θ) Rz(φ)`.
//! Its world angular velocity is not constant (it turns with φ: an angular acceleration of about
//! 1.5·10⁻³ rad/s² ≈ 0.09 °/s²), so the rotational process noise must allow that much
//! ([`Kalman6Config::default`]).
//!
//! At each sample k (t = k·Δt): the true pose's voltages of every coil–transmitter channel plus
//! noise (seed, stream k), as the layout's true system measures them (its distorters, and its
//! `[electronics]` chain where it has one: σ is then the chain's prediction); the raw 6-DOF solve ([`solve6`]) from the previous raw estimate
//! (sample 0: from the truth); the measurement covariance `R₆ = (JᵀJ/σ² + prior)⁻¹` with `J` the
//! solver's Jacobian ([`jacobian6`], in exactly the filter's error coordinates) and a prior of
//! 1 m and π rad per coordinate; then predict + update. [`Kalman6Experiment::finish`] runs the
//! smoother. Errors: position, rotation angle and roll about the mean coil axis
//! ([`Pose6Errors`]).

use super::constant_velocity_kalman::ProcessNoise;
use super::error_state_kalman6::{ErrorStateKalman6, FilterStep6, Measurement6Cov, rts_smooth6};
use super::kalman_experiment::{MeasurementStd, RateStd, Trajectory};
use crate::sim::measurement_simulator::MeasurementSimulator;
use crate::sim::pose_solver::SolverOptions;
use crate::sim::pose6::{Pose6, Pose6Errors};
use crate::sim::pose6_solver::{jacobian6, solve6};
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{ForwardModel, Layout, NoiseModel, SimError};
use glam::DVec3;
use serde_json::{Value, json};
use std::f64::consts::PI;

/// Parameters of the 6-DOF filter in the experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kalman6Config {
    /// Sampling interval, s.
    pub dt_s: f64,
    /// White acceleration per interval: m/s² and rad/s² (of the rotation vector).
    pub process_accel_std: ProcessNoise,
    /// The measurement covariance: from the noise level, or fixed (the angle std then applies to
    /// each rotation-vector component).
    pub measurement_std: MeasurementStd,
    /// Standard deviation of the initial velocities (the filter starts at rest).
    pub initial_rate_std: RateStd,
}

impl Default for Kalman6Config {
    /// Δt = 1 s; process noise 0.01 mm/s² (as the 5-DOF filter: the position moves at constant
    /// velocity) and 0.1 °/s² (the trajectory's angular acceleration is about 0.09 °/s²; module
    /// documentation); R from the noise level; initial rate std 10 mm/s and 10 °/s.
    fn default() -> Self {
        Self {
            dt_s: 1.0,
            process_accel_std: ProcessNoise {
                position_m_s2: 1e-5,
                angle_rad_s2: 0.1f64.to_radians(),
            },
            measurement_std: MeasurementStd::FromNoiseLevel,
            initial_rate_std: RateStd {
                position_m_s: 0.01,
                angle_rad_s: 10f64.to_radians(),
            },
        }
    }
}

/// The 6-DOF trajectory (module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trajectory6 {
    /// The 5-DOF trajectory of the position and the mean coil axis; the roll equals φ(t).
    pub base: Trajectory,
}

impl Trajectory6 {
    /// The paper's trajectory with the roll following the yaw.
    pub fn paper() -> Self {
        Self {
            base: Trajectory::paper(),
        }
    }

    /// The paper's trajectory with the roll following the yaw, sampled every `dt_s` seconds over
    /// its 100 s ([`Trajectory::paper_every`]).
    pub fn paper_every(dt_s: f64) -> Option<Self> {
        Trajectory::paper_every(dt_s).map(|base| Self { base })
    }

    /// The true pose at time `t_s`, for a sensor whose mean coil axis is `mean_axis` (sensor
    /// frame): the rotation `Rz(φ) Ry(θ) Rz(φ)` that takes the sensor z axis along the paper's
    /// axis, after the fixed rotation taking `mean_axis` to z.
    pub fn pose(&self, t_s: f64, mean_axis: DVec3) -> Pose6 {
        let p = self.base.pose(t_s);
        let zyz = Pose6::from_zyz(p.position, p.phi, p.theta, p.phi);
        let align = glam::DQuat::from_rotation_arc(mean_axis, DVec3::Z);
        Pose6::new(zyz.position, zyz.rotation * align)
    }
}

/// One sample of the 6-DOF experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kalman6Sample {
    /// Time, s.
    pub t_s: f64,
    /// The true pose.
    pub truth: Pose6,
    /// The raw solve.
    pub raw: Pose6,
    /// The filtered estimate.
    pub filtered: Pose6,
    /// The smoothed estimate (after [`Kalman6Experiment::finish`]).
    pub smoothed: Option<Pose6>,
    /// Errors of the raw solve.
    pub raw_errors: Pose6Errors,
    /// Errors of the filter.
    pub filtered_errors: Pose6Errors,
    /// Errors of the smoother.
    pub smoothed_errors: Option<Pose6Errors>,
    /// Whether the raw solve converged.
    pub raw_converged: bool,
    /// √diag R₆: m, m, m, rad, rad, rad.
    pub measurement_std: [f64; 6],
    /// √diag of the filter's pose error covariance: m, m, m, rad, rad, rad.
    pub filtered_std: [f64; 6],
}

/// RMS errors of one estimator over the samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rms6Errors {
    /// RMS position error, mm.
    pub position_rms_mm: f64,
    /// RMS rotation angle of `R_est R_trueᵀ`, degrees.
    pub rotation_rms_deg: f64,
    /// RMS roll error about the mean coil axis, degrees.
    pub roll_rms_deg: f64,
}

impl Rms6Errors {
    /// The RMS of `errors` (NaN for none).
    pub fn of<'a>(errors: impl IntoIterator<Item = &'a Pose6Errors>) -> Self {
        let (mut n, mut p, mut r, mut l) = (0usize, 0.0, 0.0, 0.0);
        for e in errors {
            n += 1;
            p += e.position_m * e.position_m;
            r += e.rotation_rad * e.rotation_rad;
            l += e.roll_rad * e.roll_rad;
        }
        let rms = |s: f64| (s / n as f64).sqrt();
        Self {
            position_rms_mm: rms(p) * 1e3,
            rotation_rms_deg: rms(r).to_degrees(),
            roll_rms_deg: rms(l).to_degrees(),
        }
    }

    fn to_json(self) -> Value {
        let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
        json!({
            "position_rms_mm": num(self.position_rms_mm),
            "rotation_rms_deg": num(self.rotation_rms_deg),
            "roll_rms_deg": num(self.roll_rms_deg),
        })
    }
}

/// The outcome of the 6-DOF experiment.
#[derive(Clone, Debug)]
pub struct Kalman6Result {
    /// Every sample, smoothed estimates filled in.
    pub samples: Vec<Kalman6Sample>,
    /// RMS of the raw solves.
    pub raw: Rms6Errors,
    /// RMS of the filter.
    pub filtered: Rms6Errors,
    /// RMS of the smoother.
    pub smoothed: Rms6Errors,
    /// Raw solves that did not converge.
    pub failed_solves: usize,
    /// The number of sensor coils.
    pub sensor_coils: usize,
    /// The sample interval Δt, s.
    pub dt_s: f64,
}

impl Kalman6Result {
    /// `{"samples", "rate_hz", "sensor_coils", "raw": {"position_rms_mm", "rotation_rms_deg",
    /// "roll_rms_deg"}, "filtered": {…}, "smoothed": {…}, "failed_solves"}`.
    pub fn to_json(&self) -> Value {
        json!({
            "samples": self.samples.len(),
            "rate_hz": 1.0 / self.dt_s,
            "sensor_coils": self.sensor_coils,
            "raw": self.raw.to_json(),
            "filtered": self.filtered.to_json(),
            "smoothed": self.smoothed.to_json(),
            "failed_solves": self.failed_solves,
        })
    }
}

/// The experiment, one sample per [`Self::step`].
#[derive(Clone, Debug)]
pub struct Kalman6Experiment {
    model: ForwardModel,
    /// The layout's true system: its distorters and, unless the noise is off, its
    /// `[electronics]` chain (else the experiment's white noise).
    truth: MeasurementSimulator,
    coils: Vec<SensorCoilPlacement>,
    mean_axis: DVec3,
    noise: NoiseModel,
    /// The noise per channel the solver and `R₆` assume (V; [`MeasurementSimulator::solver_sigma_v`]).
    sigma_v: f64,
    seed: u64,
    config: Kalman6Config,
    trajectory: Trajectory6,
    options: SolverOptions,
    filter: Option<ErrorStateKalman6>,
    previous_raw: Pose6,
    steps: Vec<FilterStep6>,
    samples: Vec<Kalman6Sample>,
}

impl Kalman6Experiment {
    /// The experiment on the paper's trajectory ([`Trajectory6::paper`]) with the 6-DOF sensor of
    /// `layout`. Errors for a layout without `[[sensor.coil]]` tables, a sensor whose roll is
    /// unobservable, or invalid filter parameters.
    pub fn new(
        layout: &Layout,
        noise: NoiseModel,
        seed: u64,
        config: Kalman6Config,
    ) -> Result<Self, SimError> {
        Self::with_trajectory(layout, noise, seed, config, Trajectory6::paper())
    }

    /// [`Self::new`] along any trajectory of the paper's form (e.g. [`Trajectory6::paper_every`]
    /// at the tracker's update interval, with `config.dt_s` that interval).
    pub fn with_trajectory(
        layout: &Layout,
        noise: NoiseModel,
        seed: u64,
        config: Kalman6Config,
        trajectory: Trajectory6,
    ) -> Result<Self, SimError> {
        let coils = layout.sensor_coils.clone();
        let mean_axis =
            SensorCoilPlacement::sensor_mean_axis(&coils, "the 6-DOF Kalman experiment")?;
        if let MeasurementStd::Fixed {
            position_m,
            angle_rad,
        } = config.measurement_std
            && !(position_m > 0.0
                && angle_rad > 0.0
                && position_m.is_finite()
                && angle_rad.is_finite())
        {
            return Err(SimError::invalid(
                "measurement std",
                "the fixed standard deviations must be positive",
            ));
        }
        let r = config.initial_rate_std;
        if !(r.position_m_s > 0.0
            && r.angle_rad_s > 0.0
            && r.position_m_s.is_finite()
            && r.angle_rad_s.is_finite())
        {
            return Err(SimError::invalid("initial rate std", "must be positive"));
        }
        // Checks Δt and the process noise.
        ErrorStateKalman6::from_measurement(
            &trajectory.pose(0.0, mean_axis),
            &Measurement6Cov::identity(),
            [1.0, 1.0],
            config.dt_s,
            config.process_accel_std,
        )?;
        let truth = MeasurementSimulator::new(layout, noise, seed)?;
        let sigma_v = truth.solver_sigma_v();
        Ok(Self {
            model: ForwardModel::new(&Layout {
                sensor_coils: Vec::new(),
                ..layout.clone()
            })?,
            truth,
            previous_raw: trajectory.pose(0.0, mean_axis),
            coils,
            mean_axis,
            noise,
            sigma_v,
            seed,
            config,
            trajectory,
            options: SolverOptions::for_noise_sigma(sigma_v),
            filter: None,
            steps: Vec::with_capacity(trajectory.base.samples),
            samples: Vec::with_capacity(trajectory.base.samples),
        })
    }

    /// The true system: its noise, and its measurement chain where one is in use (for the
    /// caller's labels and JSON).
    pub fn simulator(&self) -> &MeasurementSimulator {
        &self.truth
    }

    /// The measurement covariance at the raw pose `z`.
    fn measurement_cov(&self, z: &Pose6) -> Measurement6Cov {
        match self.config.measurement_std {
            MeasurementStd::Fixed {
                position_m,
                angle_rad,
            } => {
                let (p2, a2) = (position_m * position_m, angle_rad * angle_rad);
                Measurement6Cov::from_diagonal(&nalgebra::Vector6::new(p2, p2, p2, a2, a2, a2))
            }
            MeasurementStd::FromNoiseLevel => {
                measurement_cov6_from_sigma(&self.model, &self.coils, self.sigma_v, z)
            }
        }
    }

    /// ONE sample: measure, solve from the previous raw estimate, filter. Errors when the sample
    /// cannot be simulated (a coil on a transmitter centre) or the run is finished.
    pub fn step(&mut self) -> Result<&Kalman6Sample, SimError> {
        if self.is_finished() {
            return Err(SimError::invalid("Kalman run", "the run is finished"));
        }
        let k = self.samples.len();
        let t_s = k as f64 * self.config.dt_s;
        let truth = self.trajectory.pose(t_s, self.mean_axis);
        // The layout's metal included; the same numbers as the plain model where it has none.
        let mut u = vec![0.0; self.model.n_coils() * self.coils.len()];
        self.truth.measure6_in_phase(
            self.noise,
            self.seed,
            &self.coils,
            &truth,
            k as u64,
            &mut u,
        )?;
        let solve = solve6(
            &self.model,
            &self.coils,
            &u,
            &self.previous_raw,
            self.options,
        )?;
        self.previous_raw = solve.pose;
        let r = self.measurement_cov(&solve.pose);
        let cfg = self.config;
        let step = match &mut self.filter {
            None => {
                let rates = [
                    cfg.initial_rate_std.position_m_s,
                    cfg.initial_rate_std.angle_rad_s,
                ];
                let f = ErrorStateKalman6::from_measurement(
                    &solve.pose,
                    &r,
                    rates,
                    cfg.dt_s,
                    cfg.process_accel_std,
                )?;
                let step = FilterStep6 {
                    prior: *f.state(),
                    prior_cov: *f.covariance(),
                    posterior: *f.state(),
                    posterior_cov: *f.covariance(),
                };
                self.filter = Some(f);
                step
            }
            Some(f) => {
                let (prior, prior_cov) = {
                    let (x, p) = f.predict();
                    (*x, *p)
                };
                // A measurement the filter cannot use (non-finite R) leaves the prediction.
                let _ = f.update(&solve.pose, &r);
                FilterStep6 {
                    prior,
                    prior_cov,
                    posterior: *f.state(),
                    posterior_cov: *f.covariance(),
                }
            }
        };
        self.steps.push(step);
        let filtered = step.posterior.pose();
        self.samples.push(Kalman6Sample {
            t_s,
            truth,
            raw: solve.pose,
            filtered,
            smoothed: None,
            raw_errors: Pose6Errors::between(&truth, &solve.pose, self.mean_axis),
            filtered_errors: Pose6Errors::between(&truth, &filtered, self.mean_axis),
            smoothed_errors: None,
            raw_converged: solve.converged,
            measurement_std: std::array::from_fn(|i| r[(i, i)].sqrt()),
            filtered_std: std::array::from_fn(|i| step.posterior_cov[(i, i)].sqrt()),
        });
        Ok(self.samples.last().expect("just pushed"))
    }

    /// True when every sample has been processed.
    pub fn is_finished(&self) -> bool {
        self.samples.len() >= self.trajectory.base.samples
    }

    /// The samples so far.
    pub fn samples(&self) -> &[Kalman6Sample] {
        &self.samples
    }

    /// The trajectory.
    pub fn trajectory(&self) -> &Trajectory6 {
        &self.trajectory
    }

    /// The filter's parameters.
    pub fn config(&self) -> &Kalman6Config {
        &self.config
    }

    /// Runs the smoother over the samples so far and summarises raw, filtered and smoothed errors.
    pub fn finish(mut self) -> Kalman6Result {
        if let Ok(smoothed) = rts_smooth6(&self.steps, self.config.dt_s) {
            for (s, (x, _)) in self.samples.iter_mut().zip(&smoothed) {
                let pose = x.pose();
                s.smoothed = Some(pose);
                s.smoothed_errors = Some(Pose6Errors::between(&s.truth, &pose, self.mean_axis));
            }
        }
        Kalman6Result {
            raw: Rms6Errors::of(self.samples.iter().map(|s| &s.raw_errors)),
            filtered: Rms6Errors::of(self.samples.iter().map(|s| &s.filtered_errors)),
            smoothed: Rms6Errors::of(
                self.samples
                    .iter()
                    .filter_map(|s| s.smoothed_errors.as_ref()),
            ),
            failed_solves: self.samples.iter().filter(|s| !s.raw_converged).count(),
            sensor_coils: self.coils.len(),
            dt_s: self.config.dt_s,
            samples: self.samples,
        }
    }

    /// Steps to the end and finishes.
    pub fn run(mut self) -> Result<Kalman6Result, SimError> {
        while !self.is_finished() {
            self.step()?;
        }
        Ok(self.finish())
    }
}

/// The linearised covariance of a 6-DOF solve at `z`: `R₆ = (JᵀJ/σ² + prior)⁻¹` in
/// `(δp, δθ)` (m², rad²), `J` the solver's Jacobian ([`jacobian6`]), σ the noise per channel
/// (floored at 1 nV), a prior of 1 m and π rad per coordinate (the fallback where `J` cannot be
/// evaluated, e.g. on a coil).
pub fn measurement_cov6_from_noise(
    model: &ForwardModel,
    coils: &[SensorCoilPlacement],
    noise: NoiseModel,
    z: &Pose6,
) -> Measurement6Cov {
    measurement_cov6_from_sigma(model, coils, noise.sigma_v(), z)
}

/// [`measurement_cov6_from_noise`] for the noise `sigma_v` per channel (V; floored at 1 nV): a
/// measurement chain's ([`MeasurementSimulator::solver_sigma_v`]) or the white noise's.
pub fn measurement_cov6_from_sigma(
    model: &ForwardModel,
    coils: &[SensorCoilPlacement],
    sigma_v: f64,
    z: &Pose6,
) -> Measurement6Cov {
    let sigma = sigma_v.max(1e-9);
    let m = model.n_coils() * coils.len();
    let (mut u, mut rows) = (vec![0.0; m], vec![[0.0; 6]; m]);
    let a = 1.0 / (PI * PI);
    let prior = nalgebra::Vector6::new(1.0, 1.0, 1.0, a, a, a);
    let mut info = Measurement6Cov::from_diagonal(&prior);
    if jacobian6(model, coils, z, &mut u, &mut rows).is_ok() {
        for row in &rows {
            let j = nalgebra::Vector6::from_column_slice(row);
            info += j * j.transpose() / (sigma * sigma);
        }
    }
    info.cholesky().map_or_else(
        || Measurement6Cov::from_diagonal(&prior.map(|v| 1.0 / v)),
        |c| c.inverse(),
    )
}

/// Header of the 6-DOF Kalman CSV: the true, raw, filtered and smoothed poses (mm and a
/// quaternion `qw ≥ 0`), their errors (position mm, rotation and signed roll degrees) and
/// whether the raw solve converged.
pub fn kalman6_csv_header() -> Vec<String> {
    let mut h = vec!["t_s".to_string()];
    for who in ["true", "raw", "filtered", "smoothed"] {
        for c in ["x_mm", "y_mm", "z_mm", "qw", "qx", "qy", "qz"] {
            h.push(format!("{who}_{c}"));
        }
    }
    for who in ["raw", "filtered", "smoothed"] {
        for c in ["pos_err_mm", "rot_err_deg", "roll_err_deg"] {
            h.push(format!("{who}_{c}"));
        }
    }
    h.push("raw_converged".into());
    h
}

/// The CSV rows of a 6-DOF Kalman run in the columns of [`kalman6_csv_header`] (smoothed columns
/// empty where there is no smoothed estimate).
pub fn kalman6_csv_rows(result: &Kalman6Result) -> Vec<Vec<String>> {
    let num = |v: f64| format!("{v}");
    let pose = |p: Option<&Pose6>| -> Vec<String> {
        p.map_or_else(
            || vec![String::new(); 7],
            |p| p.to_mm_quat().map(num).to_vec(),
        )
    };
    let errors = |e: Option<&Pose6Errors>| -> Vec<String> {
        e.map_or_else(
            || vec![String::new(); 3],
            |e| {
                vec![
                    num(e.position_m * 1e3),
                    num(e.rotation_rad.to_degrees()),
                    num(e.roll_rad.to_degrees()),
                ]
            },
        )
    };
    result
        .samples
        .iter()
        .map(|s| {
            let mut row = vec![num(s.t_s)];
            row.extend(pose(Some(&s.truth)));
            row.extend(pose(Some(&s.raw)));
            row.extend(pose(Some(&s.filtered)));
            row.extend(pose(s.smoothed.as_ref()));
            row.extend(errors(Some(&s.raw_errors)));
            row.extend(errors(Some(&s.filtered_errors)));
            row.extend(errors(s.smoothed_errors.as_ref()));
            row.push(s.raw_converged.to_string());
            row
        })
        .collect()
}

/// Writes a 6-DOF Kalman run as CSV, atomically.
pub fn write_kalman6_csv(path: &std::path::Path, result: &Kalman6Result) -> Result<(), SimError> {
    crate::sim::csv_io::write_rows(path, &kalman6_csv_header(), kalman6_csv_rows(result))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The trajectory keeps the mean coil axis on the paper's axis.
    #[test]
    fn the_mean_axis_follows_the_papers_axis() {
        let axis = DVec3::new(0.1, 0.0, 1.0).normalize();
        let t = Trajectory6::paper();
        for ts in [0.0, 37.0, 99.0] {
            let p = t.pose(ts, axis);
            let want = t.base.pose(ts).axis();
            assert!((p.rotation * axis - want).length() < 1e-12);
            assert!((p.position - t.base.pose(ts).position).length() < 1e-15);
        }
    }

    /// Noise-free, the covariance from the noise level is the prior-regularised CRLB: it matches
    /// the 6-DOF CRLB's position std at the paper's start pose within 1 % (the prior is weak).
    #[test]
    fn measurement_covariance_matches_the_crlb() {
        let layout = crate::sim::layout_file::load_layout(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/presets/b-6dof.toml"
        )))
        .unwrap();
        let model = ForwardModel::new(&Layout {
            sensor_coils: Vec::new(),
            ..layout.clone()
        })
        .unwrap();
        let axis = SensorCoilPlacement::mean_axis(&layout.sensor_coils).unwrap();
        let z = Trajectory6::paper().pose(0.0, axis);
        let noise = NoiseModel::from_dbw(Some(-100.0));
        let r = measurement_cov6_from_noise(&model, &layout.sensor_coils, noise, &z);
        let c =
            crate::sim::pose6_solver::crlb6_at(&model, &layout.sensor_coils, &z, noise.sigma_v())
                .unwrap()
                .unwrap();
        for i in 0..3 {
            let rel = r[(i, i)].sqrt() / c.position_m[i] - 1.0;
            assert!(rel.abs() < 0.01, "axis {i}: {rel}");
        }
    }
}
