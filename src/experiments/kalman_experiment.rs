//! The paper's Kalman experiment (sections 4.3, 5.3; docs/MODEL.md "Kalman filtering").
//!
//! Layout (b), −100 dBW, 1 Hz, 100 samples. The sensor moves from (0, 0, 350) mm at
//! (1, 2, 3) mm/s, its angles from (φ, θ) = (−180°, −180°) at (1, 2) °/s ([`Trajectory::paper`]).
//! At each sample k (t = k·Δt):
//! 1. the true pose's voltages plus noise (seed, stream k), as the layout's true system measures
//!    them ([`MeasurementSimulator`]: its distorters, and its `[electronics]` chain where it has
//!    one — the noise is then the chain's, and σ below the chain's prediction
//!    [`MeasurementSimulator::solver_sigma_v`]);
//! 2. the raw solve with [`solve_with_retries`] from the previous raw estimate (sample 0: from the
//!    true start pose), as a tracker would;
//! 3. the raw solve as the filter's measurement ([`PoseMeasurement`]: sample 0 with its angles
//!    written next to the true start angles; later samples in the chart of the filter's
//!    prediction, `R` ([`MeasurementStd`]) linearised at the prediction, the second-order bias of
//!    the (φ, θ) chart taken off, φ left out near the poles);
//! 4. the filter: initialised from sample 0, then predict + update.
//!
//! [`KalmanExperiment::finish`] runs the RTS smoother over the steps. Errors (eqs. 7, 8 and the axis
//! angle) are computed after normalising the poses ([`PoseErrors::between`]).
//!
//! # Measurement noise derived from the noise level
//! The solve is a least-squares estimate from voltages with white noise σ (V), so to first order
//! its covariance is the Gauss–Newton / Cramér–Rao covariance `σ² (JᵀJ)⁻¹`, `J = ∂U/∂(x, y, z, φ, θ)`
//! ([`ForwardModel::jacobian`]), linearised at the filter's prediction (sample 0: at the solve).
//! It grows with the distance to the coils (the x std is ≈ 0.3 mm at z = 350 mm and ≈ 5–6 mm at
//! z ≈ 600 mm for layout b at −100 dBW; it also depends on the sensor axis), which a constant R
//! cannot follow. Where θ is near 0 or π the φ column of J vanishes (φ is undefined
//! there); a weak prior of 1 m and π rad per coordinate is added to `JᵀJ/σ²` so that R stays finite
//! and the filter then simply ignores the raw φ, and uses the position and θ of such a sample with
//! their cross-covariance dropped (the linearisation's coupling is not to be trusted there: with
//! it, about one seed in 25 ended with the filtered RMS only 1.4–3 times below the raw one, and
//! without it none of seeds 0–230 does; mean filtered RMS 0.85 → 0.71 mm over those seeds).
//! For noise-free voltages σ is floored at 1 nV.

use super::constant_velocity_kalman::{
    ConstantVelocityKalman, FilterStep, Measurement, MeasurementCov, ProcessNoise, State,
};
use super::crlb::normal_matrix;
use super::pose_measurement::{PoseMeasurement, state_pose};
use super::rts_smoother::rts_smooth;
use crate::sim::direction::{closest_equivalent, tangent_basis};
use crate::sim::error_metrics::PoseErrors;
use crate::sim::measurement_simulator::MeasurementSimulator;
use crate::sim::pose_solver::{SolverOptions, solve_with_retries};
use crate::sim::{ForwardModel, Layout, NoiseModel, Pose, SimError};
use glam::DVec3;
use serde_json::{Value, json};
use std::f64::consts::PI;

/// The measurement covariance of the filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MeasurementStd {
    /// `R = (JᵀJ/σ² + prior)⁻¹` at each raw solve, σ from the noise level (module documentation).
    FromNoiseLevel,
    /// A constant diagonal `R`.
    Fixed {
        /// Standard deviation of x, y and z, m.
        position_m: f64,
        /// Standard deviation of φ and θ, rad.
        angle_rad: f64,
    },
}

/// Parameters of the filter in the experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KalmanConfig {
    /// Sampling interval, s (the paper: 1 Hz).
    pub dt_s: f64,
    /// Process noise: white acceleration per interval.
    pub process_accel_std: ProcessNoise,
    /// Measurement covariance.
    pub measurement_std: MeasurementStd,
    /// Standard deviation of the initial rates (the filter starts with zero rates).
    pub initial_rate_std: RateStd,
    /// The raw φ is left out of an update when its standard deviation (√R_φφ) exceeds this, rad.
    /// Near θ = 0 or π the raw φ error is `axis error / sin θ`, far from Gaussian; its large
    /// innovations would act on the position through the correlations of R. The other four
    /// components are then used with their marginal covariance.
    pub max_phi_std_rad: f64,
}

/// Standard deviations of rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateStd {
    /// Of ẋ, ẏ, ż, m/s.
    pub position_m_s: f64,
    /// Of φ̇, θ̇, rad/s.
    pub angle_rad_s: f64,
}

impl Default for KalmanConfig {
    /// Δt = 1 s; process noise 0.01 mm/s² and 0.01 °/s²; R from the noise level; initial rate
    /// std 10 mm/s and 10 °/s; φ left out where its std exceeds 10°.
    ///
    /// The true motion has constant velocity, so the right process noise is small: over the 100 s
    /// of the track 0.01 mm/s² lets the filter follow a velocity change of about 1 mm/s, five
    /// times below the smallest velocity component, while it averages the raw jitter over tens of
    /// samples. (The filtered RMS error falls as the process noise falls; with the truth exactly
    /// constant-velocity, zero would be best, but a filter that can never adapt is not one a user
    /// would run.)
    fn default() -> Self {
        Self {
            dt_s: 1.0,
            process_accel_std: ProcessNoise {
                position_m_s2: 1e-5,
                angle_rad_s2: 0.01f64.to_radians(),
            },
            measurement_std: MeasurementStd::FromNoiseLevel,
            initial_rate_std: RateStd {
                position_m_s: 0.01,
                angle_rad_s: 10f64.to_radians(),
            },
            max_phi_std_rad: 10f64.to_radians(),
        }
    }
}

/// The duration of the paper's track: 100 samples at 1 Hz, s.
pub const PAPER_DURATION_S: f64 = 100.0;

/// A constant-velocity trajectory of the sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Trajectory {
    /// The pose at t = 0.
    pub start: Pose,
    /// Velocity, m/s.
    pub velocity_m_s: DVec3,
    /// `(φ̇, θ̇)`, rad/s.
    pub angular_rate_rad_s: [f64; 2],
    /// Number of samples.
    pub samples: usize,
}

impl Trajectory {
    /// docs/MODEL.md "Kalman filtering": from (0, 0, 350) mm at (1, 2, 3) mm/s, angles from
    /// (−180°, −180°) at (1, 2) °/s, 100 samples.
    pub fn paper() -> Self {
        Self {
            start: Pose::from_mm_deg(0.0, 0.0, 350.0, -180.0, -180.0),
            velocity_m_s: DVec3::new(1.0, 2.0, 3.0) * 1e-3,
            angular_rate_rad_s: [1f64.to_radians(), 2f64.to_radians()],
            samples: 100,
        }
    }

    /// The paper's motion sampled every `dt_s` seconds over its duration ([`PAPER_DURATION_S`]):
    /// `round(100 s / dt_s)` samples, at least 2 (`dt_s` = 1 s is [`Self::paper`]). A tracker's
    /// own update rate (a measurement chain's window) with the paper's track. `None` for a
    /// non-positive or non-finite `dt_s`.
    pub fn paper_every(dt_s: f64) -> Option<Self> {
        (dt_s > 0.0 && dt_s.is_finite()).then(|| Self {
            samples: ((PAPER_DURATION_S / dt_s).round() as usize).max(2),
            ..Self::paper()
        })
    }

    /// The (unnormalised) pose at time `t_s`.
    pub fn pose(&self, t_s: f64) -> Pose {
        Pose::new(
            self.start.position + self.velocity_m_s * t_s,
            self.start.phi + self.angular_rate_rad_s[0] * t_s,
            self.start.theta + self.angular_rate_rad_s[1] * t_s,
        )
    }
}

/// One sample of the experiment. Poses are normalised (θ ∈ [0, π], φ ∈ (−π, π]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KalmanSample {
    /// Time, s.
    pub t_s: f64,
    /// The true pose.
    pub truth: Pose,
    /// The raw solve.
    pub raw: Pose,
    /// The filtered estimate `x_{k|k}`.
    pub filtered: Pose,
    /// The smoothed estimate `x_{k|N}` (after [`KalmanExperiment::finish`]).
    pub smoothed: Option<Pose>,
    /// Errors of the raw solve.
    pub raw_errors: PoseErrors,
    /// Errors of the filtered estimate.
    pub filtered_errors: PoseErrors,
    /// Errors of the smoothed estimate.
    pub smoothed_errors: Option<PoseErrors>,
    /// Whether the raw solve converged.
    pub raw_converged: bool,
    /// The measurement standard deviations used (√diag R): m, m, m, rad, rad.
    pub measurement_std: [f64; 5],
    /// The filter's standard deviations (√diag P of the pose part): m, m, m, rad, rad.
    pub filtered_std: [f64; 5],
}

/// RMS errors of one estimator over the samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RmsErrors {
    /// RMS position error (eq. 7), mm.
    pub position_rms_mm: f64,
    /// RMS angle between the true and the estimated axis, degrees.
    pub axis_rms_deg: f64,
    /// RMS of `|Δφ| + |Δθ|` (eq. 8, normalised and wrapped), degrees.
    pub orientation_rms_deg: f64,
}

impl RmsErrors {
    /// The RMS of `errors` (NaN for none).
    pub fn of<'a>(errors: impl IntoIterator<Item = &'a PoseErrors>) -> Self {
        let (mut n, mut p, mut a, mut o) = (0usize, 0.0, 0.0, 0.0);
        for e in errors {
            n += 1;
            p += e.position_m * e.position_m;
            a += e.axis_rad * e.axis_rad;
            o += e.orientation_rad * e.orientation_rad;
        }
        let rms = |s: f64| (s / n as f64).sqrt();
        Self {
            position_rms_mm: rms(p) * 1e3,
            axis_rms_deg: rms(a).to_degrees(),
            orientation_rms_deg: rms(o).to_degrees(),
        }
    }

    fn to_json(self) -> Value {
        let num = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
        json!({
            "position_rms_mm": num(self.position_rms_mm),
            "axis_rms_deg": num(self.axis_rms_deg),
            "orientation_rms_deg": num(self.orientation_rms_deg),
        })
    }
}

/// The outcome of the experiment.
#[derive(Clone, Debug)]
pub struct KalmanResult {
    /// Every sample, with the smoothed estimates filled in.
    pub samples: Vec<KalmanSample>,
    /// RMS of the raw solves.
    pub raw: RmsErrors,
    /// RMS of the filter.
    pub filtered: RmsErrors,
    /// RMS of the RTS smoother.
    pub smoothed: RmsErrors,
    /// Raw solves that did not converge.
    pub failed_solves: usize,
    /// The noise of the measurement.
    pub noise: NoiseModel,
    /// The seed.
    pub seed: u64,
    /// The filter's parameters.
    pub config: KalmanConfig,
}

impl KalmanResult {
    /// The JSON object of issue 3 item 6: `{"samples", "rate_hz", "raw": {"position_rms_mm",
    /// "axis_rms_deg", "orientation_rms_deg"}, "filtered": {…}, "smoothed": {…},
    /// "failed_solves"}` (`rate_hz`: samples per second, 1/Δt; `failed_solves` as in the 6-DOF
    /// result).
    pub fn to_json(&self) -> Value {
        json!({
            "samples": self.samples.len(),
            "rate_hz": 1.0 / self.config.dt_s,
            "raw": self.raw.to_json(),
            "filtered": self.filtered.to_json(),
            "smoothed": self.smoothed.to_json(),
            "failed_solves": self.failed_solves,
        })
    }
}

/// The experiment, one sample per [`Self::step`].
#[derive(Clone, Debug)]
pub struct KalmanExperiment {
    model: ForwardModel,
    /// The layout's true system: its distorters and, unless the noise is off, its
    /// `[electronics]` chain (else the experiment's white noise).
    truth: MeasurementSimulator,
    noise: NoiseModel,
    /// The noise per channel the solver and `R` assume (V): the chain's or the white noise's
    /// ([`MeasurementSimulator::solver_sigma_v`]).
    sigma_v: f64,
    seed: u64,
    config: KalmanConfig,
    trajectory: Trajectory,
    options: SolverOptions,
    filter: Option<ConstantVelocityKalman>,
    previous_raw: Pose,
    steps: Vec<FilterStep>,
    samples: Vec<KalmanSample>,
    /// Why the run stopped early (the message of the error).
    error: Option<String>,
}

/// The measurement covariance of `std` at the pose `z` (in the filter's chart).
fn measurement_cov(
    std: MeasurementStd,
    model: &ForwardModel,
    sigma_v: f64,
    z: &Pose,
) -> MeasurementCov {
    match std {
        MeasurementStd::Fixed {
            position_m,
            angle_rad,
        } => {
            let (p2, a2) = (position_m * position_m, angle_rad * angle_rad);
            MeasurementCov::from_diagonal(&Measurement::new(p2, p2, p2, a2, a2))
        }
        MeasurementStd::FromNoiseLevel => measurement_cov_from_sigma(model, sigma_v, z),
    }
}

impl KalmanExperiment {
    /// The paper's experiment ([`Trajectory::paper`]) on `layout`.
    pub fn new(
        layout: &Layout,
        noise: NoiseModel,
        seed: u64,
        config: KalmanConfig,
    ) -> Result<Self, SimError> {
        Self::with_trajectory(layout, noise, seed, config, Trajectory::paper())
    }

    /// The experiment along any constant-velocity trajectory.
    pub fn with_trajectory(
        layout: &Layout,
        noise: NoiseModel,
        seed: u64,
        config: KalmanConfig,
        trajectory: Trajectory,
    ) -> Result<Self, SimError> {
        if !(config.dt_s > 0.0 && config.dt_s.is_finite()) {
            return Err(SimError::invalid(
                "dt_s",
                format!("{} must be a positive number", config.dt_s),
            ));
        }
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
        // Checks the process noise (the filter itself is built at the first sample).
        ConstantVelocityKalman::new(
            State::zeros(),
            Default::default(),
            config.dt_s,
            config.process_accel_std,
        )?;
        let truth = MeasurementSimulator::new(layout, noise, seed)?;
        let sigma_v = truth.solver_sigma_v();
        Ok(Self {
            model: ForwardModel::new(layout)?,
            truth,
            noise,
            sigma_v,
            seed,
            config,
            options: SolverOptions::for_noise_sigma(sigma_v),
            filter: None,
            previous_raw: trajectory.start,
            trajectory,
            steps: Vec::with_capacity(trajectory.samples),
            samples: Vec::with_capacity(trajectory.samples),
            error: None,
        })
    }

    /// The true system: its noise, and its measurement chain where one is in use (for the
    /// caller's labels and JSON).
    pub fn simulator(&self) -> &MeasurementSimulator {
        &self.truth
    }

    /// ONE sample: measure, solve from the previous estimate, unwrap, filter. `None` when the
    /// trajectory is done, or when the sample could not be simulated (a pose at a coil centre):
    /// the run then stops early and [`Self::error`] says why.
    pub fn step(&mut self) -> Option<&KalmanSample> {
        if self.is_finished() {
            return None;
        }
        match self.try_step() {
            Ok(()) => self.samples.last(),
            Err(e) => {
                self.error = Some(e.to_string());
                None
            }
        }
    }

    /// Why the run stopped early, if it did.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    fn try_step(&mut self) -> Result<(), SimError> {
        let k = self.samples.len();
        let t_s = k as f64 * self.config.dt_s;
        let truth = self.trajectory.pose(t_s);
        // The layout's metal included; the same numbers as the plain model where it has none.
        let mut u = vec![0.0; self.model.n_coils()];
        self.truth
            .measure_in_phase(self.noise, self.seed, &truth, k as u64, &mut u)?;
        let solve = solve_with_retries(&self.model, &u, &self.previous_raw, self.options)?;
        self.previous_raw = solve.pose;
        let max_phi = self.config.max_phi_std_rad;
        let (model, sigma_v, std) = (&self.model, self.sigma_v, self.config.measurement_std);
        let r_at = |p: &Pose| measurement_cov(std, model, sigma_v, p);
        let (m, prior) = match &mut self.filter {
            None => {
                let (phi, theta) =
                    closest_equivalent(solve.pose.phi, solve.pose.theta, truth.phi, truth.theta);
                let raw = Pose::new(solve.pose.position, phi, theta);
                (PoseMeasurement::first(&raw, max_phi, r_at), None)
            }
            Some(f) => {
                let (x, p) = f.predict();
                let (x, p) = (*x, *p);
                let m = PoseMeasurement::at_prediction(&solve.pose, &x, &p, max_phi, r_at);
                (m, Some((x, p)))
            }
        };
        let cfg = &self.config;
        let step = match (&mut self.filter, prior) {
            (None, _) => {
                let rates = [
                    cfg.initial_rate_std.position_m_s,
                    cfg.initial_rate_std.angle_rad_s,
                ];
                let f = ConstantVelocityKalman::from_measurement(
                    &m.z,
                    &m.r,
                    rates,
                    cfg.dt_s,
                    cfg.process_accel_std,
                )?;
                let step = FilterStep {
                    prior_state: *f.state(),
                    prior_cov: *f.covariance(),
                    posterior_state: *f.state(),
                    posterior_cov: *f.covariance(),
                };
                self.filter = Some(f);
                step
            }
            (Some(f), prior) => {
                let (prior_state, prior_cov) = prior.expect("a prediction for a running filter");
                // A measurement the filter cannot use (non-finite R) leaves the prediction.
                let _ = f.update_components(&m.z, &m.r, [true, true, true, m.use_phi, true]);
                FilterStep {
                    prior_state,
                    prior_cov,
                    posterior_state: *f.state(),
                    posterior_cov: *f.covariance(),
                }
            }
        };
        self.steps.push(step);
        let filtered = state_pose(&step.posterior_state);
        let std: [f64; 5] = std::array::from_fn(|i| step.posterior_cov[(i, i)].sqrt());
        self.samples.push(KalmanSample {
            t_s,
            truth: truth.normalized(),
            raw: solve.pose.normalized(),
            filtered: filtered.normalized(),
            smoothed: None,
            raw_errors: PoseErrors::between(&truth, &solve.pose),
            filtered_errors: PoseErrors::between(&truth, &filtered),
            smoothed_errors: None,
            raw_converged: solve.converged,
            measurement_std: std::array::from_fn(|i| m.r[(i, i)].sqrt()),
            filtered_std: std,
        });
        Ok(())
    }

    /// True when every sample of the trajectory has been processed, or the run stopped early.
    pub fn is_finished(&self) -> bool {
        self.samples.len() >= self.trajectory.samples || self.error.is_some()
    }

    /// The samples so far.
    pub fn samples(&self) -> &[KalmanSample] {
        &self.samples
    }

    /// The trajectory.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// The filter's parameters.
    pub fn config(&self) -> &KalmanConfig {
        &self.config
    }

    /// Runs the RTS smoother over the samples processed so far (step to the end first for the
    /// whole experiment) and summarises raw, filtered and smoothed errors.
    pub fn finish(mut self) -> KalmanResult {
        let f = super::constant_velocity_kalman::transition(self.config.dt_s);
        if let Ok(smoothed) = rts_smooth(&self.steps, &f) {
            for (sample, (x, _)) in self.samples.iter_mut().zip(&smoothed) {
                let pose = state_pose(x);
                let truth = self.trajectory.pose(sample.t_s);
                sample.smoothed = Some(pose.normalized());
                sample.smoothed_errors = Some(PoseErrors::between(&truth, &pose));
            }
        }
        KalmanResult {
            raw: RmsErrors::of(self.samples.iter().map(|s| &s.raw_errors)),
            filtered: RmsErrors::of(self.samples.iter().map(|s| &s.filtered_errors)),
            smoothed: RmsErrors::of(
                self.samples
                    .iter()
                    .filter_map(|s| s.smoothed_errors.as_ref()),
            ),
            failed_solves: self.samples.iter().filter(|s| !s.raw_converged).count(),
            samples: self.samples,
            noise: self.noise,
            seed: self.seed,
            config: self.config,
        }
    }

    /// Steps to the end and finishes.
    pub fn run(mut self) -> KalmanResult {
        while self.step().is_some() {}
        self.finish()
    }
}

/// Header of the Kalman CSV: per sample the time, the true, raw, filtered and smoothed poses
/// (normalised; mm and degrees), their errors (position mm, axis angle and |Δφ|+|Δθ| degrees)
/// and whether the raw solve converged.
pub const KALMAN_CSV_HEADER: [&str; 31] = [
    "t_s",
    "true_x_mm",
    "true_y_mm",
    "true_z_mm",
    "true_phi_deg",
    "true_theta_deg",
    "raw_x_mm",
    "raw_y_mm",
    "raw_z_mm",
    "raw_phi_deg",
    "raw_theta_deg",
    "filtered_x_mm",
    "filtered_y_mm",
    "filtered_z_mm",
    "filtered_phi_deg",
    "filtered_theta_deg",
    "smoothed_x_mm",
    "smoothed_y_mm",
    "smoothed_z_mm",
    "smoothed_phi_deg",
    "smoothed_theta_deg",
    "raw_pos_err_mm",
    "raw_axis_err_deg",
    "raw_ori_err_deg",
    "filtered_pos_err_mm",
    "filtered_axis_err_deg",
    "filtered_ori_err_deg",
    "smoothed_pos_err_mm",
    "smoothed_axis_err_deg",
    "smoothed_ori_err_deg",
    "raw_converged",
];

/// The CSV rows of a Kalman run, one per sample, in the columns of [`KALMAN_CSV_HEADER`]
/// (smoothed columns empty for samples without a smoothed estimate). The one Kalman CSV format
/// of the project: `experiment kalman --csv`, the report's `kalman.csv` and the workbench's
/// export all write these rows.
pub fn kalman_csv_rows(result: &KalmanResult) -> Vec<Vec<String>> {
    let num = |v: f64| format!("{v}");
    let pose = |p: Option<&Pose>| -> Vec<String> {
        p.map_or_else(
            || vec![String::new(); 5],
            |p| p.to_mm_deg().map(num).to_vec(),
        )
    };
    let errors = |e: Option<&PoseErrors>| -> Vec<String> {
        e.map_or_else(
            || vec![String::new(); 3],
            |e| {
                vec![
                    num(e.position_m * 1e3),
                    num(e.axis_rad.to_degrees()),
                    num(e.orientation_rad.to_degrees()),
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

/// Writes the samples of a Kalman run as CSV ([`KALMAN_CSV_HEADER`], [`kalman_csv_rows`]),
/// atomically.
pub fn write_kalman_csv(path: &std::path::Path, result: &KalmanResult) -> Result<(), SimError> {
    let header: Vec<String> = KALMAN_CSV_HEADER.iter().map(|s| s.to_string()).collect();
    crate::sim::csv_io::write_rows(path, &header, kalman_csv_rows(result))
}

/// The linearised measurement covariance of a 5-DOF solve at the pose `z` (in the filter's chart
/// of the angles), m² and rad²: the first-order covariance of the solve on the sphere,
/// `C = (JₜᵀJₜ/σ² + prior)⁻¹` with `Jₜ` the analytic Jacobian of the voltages (eq. 4) in the
/// solver's tangent parameters `(x, y, z, a, b)` (the axis moving as `n + a e1 + b e2`), σ the
/// noise per channel (floored at 1 nV) and a prior of 1 m and π rad per coordinate that keeps the
/// information matrix positive definite (the fallback is the prior itself, e.g. on a coil);
/// then mapped to the chart, `R = T C Tᵀ`, where `δθ = t·e_θ` and `δφ = t·ê_φ / sin θ` for the
/// tangent step `t = a e1 + b e2`.
///
/// Linearised in the tangent plane, the position block is the same at every chart point of the
/// axis, the pole included: linearised in (φ, θ) itself, the φ column of `J` vanishes at a pole
/// and the position block came out as if the axis were known across the meridian (preset b at
/// θ = 0: σ_x 0.9 mm against σ_y 4.4 mm, the raw errors 4.4 mm both; `tests/kalman.rs`). At a
/// pole `R_φφ` is huge (|sin θ| floored at 1e-9), as φ is undefined there.
pub fn measurement_cov_from_noise(
    model: &ForwardModel,
    noise: NoiseModel,
    z: &Pose,
) -> MeasurementCov {
    measurement_cov_from_sigma(model, noise.sigma_v(), z)
}

/// [`measurement_cov_from_noise`] for the noise `sigma_v` per channel (V; floored at 1 nV): a
/// measurement chain's ([`MeasurementSimulator::solver_sigma_v`]) or the white noise's.
pub fn measurement_cov_from_sigma(model: &ForwardModel, sigma_v: f64, z: &Pose) -> MeasurementCov {
    let sigma = sigma_v.max(1e-9);
    let (e1, e2) = tangent_basis(z.axis());
    let prior = Measurement::new(1.0, 1.0, 1.0, 1.0 / (PI * PI), 1.0 / (PI * PI));
    let mut info = MeasurementCov::from_diagonal(&prior);
    if let Some(a) = normal_matrix(model, z) {
        info += a / (sigma * sigma);
    }
    let tangent = info.cholesky().map_or_else(
        || MeasurementCov::from_diagonal(&prior.map(|v| 1.0 / v)),
        |c| c.inverse(),
    );
    let (sp, cp) = z.phi.sin_cos();
    let (st, ct) = z.theta.sin_cos();
    let e_phi_unit = DVec3::new(-sp, cp, 0.0);
    let e_theta = DVec3::new(ct * cp, ct * sp, -st);
    let st = if st.abs() < 1e-9 {
        1e-9f64.copysign(st)
    } else {
        st
    };
    let mut t = MeasurementCov::identity();
    t[(3, 3)] = e_phi_unit.dot(e1) / st;
    t[(3, 4)] = e_phi_unit.dot(e2) / st;
    t[(4, 3)] = e_theta.dot(e1);
    t[(4, 4)] = e_theta.dot(e2);
    t * tangent * t.transpose()
}
