//! The simulated tracker behind `emtsim stream`: what a real 5-DOF tracker does at each update.
//!
//! At sample k (time `t_k`), from the true pose of the trajectory:
//! 1. the layout's voltages at the true pose, as its true system measures them (its distorters;
//!    its `[electronics]` chain, or the white noise of the level given), with the noise of sample
//!    k (seed, stream k, as in every experiment);
//! 2. a dropout with probability `dropout_rate` (its own random stream): the solve is lost and
//!    nothing is reported, as a real tracker marks a missing sample;
//! 3. the solve ([`solve_with_retries`]) from the previous estimate (the first sample and the
//!    first after [`TrackerSimulation::reset`]: from the true pose); a solve that does not
//!    converge is lost too;
//! 4. optionally a constant-velocity Kalman filter on `(x, y, z, φ, θ)`
//!    ([`ConstantVelocityKalman`]) at the stream's interval, the raw solve made its measurement as
//!    in the Kalman experiment ([`PoseMeasurement`]: in the chart of the prediction,
//!    `R = (JᵀJ/σ² + prior)⁻¹` at the prediction, the chart's second-order bias taken off, φ left
//!    out of an update where its std exceeds 10° (near the poles), with the position–angle
//!    coupling of `R` dropped there). A lost sample only predicts.

use super::shortest_rotation::rotation_z_to;
use crate::experiments::constant_velocity_kalman::{ConstantVelocityKalman, ProcessNoise};
use crate::experiments::kalman_experiment::{KalmanConfig, measurement_cov_from_sigma};
use crate::experiments::pose_measurement::PoseMeasurement;
use crate::sim::direction::axis_from_angles;
use crate::sim::measurement_simulator::MeasurementSimulator;
use crate::sim::pose_solver::{SolverOptions, solve_with_retries};
use crate::sim::pose6::Pose6;
use crate::sim::pose6_solver::solve6;
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{ForwardModel, Layout, NoiseModel, Pose, SimError};
use glam::{DQuat, DVec3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The random stream of the dropouts (the noise uses streams 0, 1, 2, … per sample).
const DROPOUT_STREAM: u64 = 1 << 63;

/// Parameters of the stream's Kalman filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StreamFilter {
    /// White acceleration per interval (position m/s², angles rad/s²).
    pub process: ProcessNoise,
    /// Standard deviation of the initial rates, `[m/s, rad/s]` (the filter starts at rest).
    pub initial_rate_std: [f64; 2],
}

impl Default for StreamFilter {
    /// 50 mm/s² and 50 °/s² of white acceleration (hand motion, not the paper's constant
    /// velocity), initial rates ±50 mm/s and ±50 °/s.
    fn default() -> Self {
        Self {
            process: ProcessNoise {
                position_m_s2: 0.05,
                angle_rad_s2: 50f64.to_radians(),
            },
            initial_rate_std: [0.05, 50f64.to_radians()],
        }
    }
}

/// What the tracker reports for one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackedSample {
    /// The raw solve: position (m) and rotation `world_from_sensor`.
    pub raw: (DVec3, DQuat),
    /// The filtered estimate, when a filter runs.
    pub filtered: Option<(DVec3, DQuat)>,
}

/// The simulated tracker (module documentation).
pub struct TrackerSimulation {
    model: ForwardModel,
    /// The layout's true system: its distorters and, unless the noise is off, its
    /// `[electronics]` chain (else the stream's white noise).
    truth: MeasurementSimulator,
    noise: NoiseModel,
    /// The noise per channel the solver and the filter assume (V;
    /// [`MeasurementSimulator::solver_sigma_v`]).
    sigma_v: f64,
    seed: u64,
    dropout_rate: f64,
    dt_s: f64,
    options: SolverOptions,
    filter_config: Option<StreamFilter>,
    filter: Option<ConstantVelocityKalman>,
    previous: Option<Pose>,
    coils: Vec<SensorCoilPlacement>,
    previous6: Option<Pose6>,
    dropout_rng: ChaCha8Rng,
    voltages: Vec<f64>,
}

impl TrackerSimulation {
    /// A tracker over `layout` sampling every `dt_s` seconds. Errors for a dropout rate outside
    /// [0, 1) or a non-positive interval.
    pub fn new(
        layout: &Layout,
        noise: NoiseModel,
        seed: u64,
        dropout_rate: f64,
        dt_s: f64,
        filter: Option<StreamFilter>,
    ) -> Result<Self, SimError> {
        if !(0.0..1.0).contains(&dropout_rate) {
            return Err(SimError::invalid(
                "dropout rate",
                format!("{dropout_rate} must be in [0, 1)"),
            ));
        }
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return Err(SimError::invalid(
                "interval",
                format!("{dt_s} s must be positive"),
            ));
        }
        if filter.is_some() && !layout.sensor_coils.is_empty() {
            return Err(SimError::invalid(
                "filter",
                "the Kalman filter runs on 5-DOF poses; a 6-DOF sensor streams its raw solves",
            ));
        }
        let model = ForwardModel::new(layout)?;
        let n = model.n_coils() * layout.sensor_coils.len().max(1);
        let truth = MeasurementSimulator::new(layout, noise, seed)?;
        let sigma_v = truth.solver_sigma_v();
        Ok(Self {
            truth,
            model,
            noise,
            sigma_v,
            seed,
            dropout_rate,
            dt_s,
            options: SolverOptions::for_noise_sigma(sigma_v),
            filter_config: filter,
            filter: None,
            previous: None,
            coils: layout.sensor_coils.clone(),
            previous6: None,
            dropout_rng: NoiseModel::stream(seed, DROPOUT_STREAM),
            voltages: vec![0.0; n],
        })
    }

    /// Forgets the previous estimate and the filter (the trajectory starts over, `--loop`).
    pub fn reset(&mut self) {
        self.previous = None;
        self.previous6 = None;
        self.filter = None;
    }

    /// True for a 6-DOF sensor.
    pub fn is_six_dof(&self) -> bool {
        !self.coils.is_empty()
    }

    /// Sample `k` of a 6-DOF sensor at the true pose: `None` when lost (module documentation).
    fn sample6(&mut self, k: u64, truth: Pose6) -> Result<Option<TrackedSample>, SimError> {
        self.truth.measure6_in_phase(
            self.noise,
            self.seed,
            &self.coils,
            &truth,
            k,
            &mut self.voltages,
        )?;
        if self.dropout_rate > 0.0 && self.dropout_rng.random::<f64>() < self.dropout_rate {
            return Ok(None);
        }
        let start = self.previous6.unwrap_or(truth);
        let r = solve6(
            &self.model,
            &self.coils,
            &self.voltages,
            &start,
            self.options,
        )?;
        if !(r.converged && r.pose.is_finite()) {
            return Ok(None);
        }
        self.previous6 = Some(r.pose);
        Ok(Some(TrackedSample {
            raw: (r.pose.position, r.pose.rotation),
            filtered: None,
        }))
    }

    /// Sample `k` of the true pose `position` (m), `rotation` (`world_from_sensor`; a 5-DOF
    /// sensor uses only its axis `rotation · z`): `None` when the sample is lost (dropout or a
    /// failed solve). Errors when the true pose is on a transmitter centre.
    pub fn sample(
        &mut self,
        k: u64,
        position: DVec3,
        rotation: DQuat,
    ) -> Result<Option<TrackedSample>, SimError> {
        if self.is_six_dof() {
            return self.sample6(k, Pose6::new(position, rotation));
        }
        let axis = rotation * DVec3::Z;
        self.truth.measure_at_in_phase(
            self.noise,
            self.seed,
            position,
            axis,
            k,
            &mut self.voltages,
        )?;
        let lost = self.dropout_rate > 0.0 && self.dropout_rng.random::<f64>() < self.dropout_rate;
        let raw = if lost {
            None
        } else {
            let start = self.previous.unwrap_or_else(|| {
                let (phi, theta) =
                    crate::sim::direction::angles_from_axis(axis).unwrap_or((0.0, 0.0));
                Pose::new(position, phi, theta)
            });
            let r = solve_with_retries(&self.model, &self.voltages, &start, self.options)?;
            (r.converged && r.pose.is_finite()).then_some(r.pose)
        };
        if let Some(p) = raw {
            self.previous = Some(p);
        }
        let filtered = match self.filter_config {
            None => None,
            Some(cfg) => self.filter_step(cfg, raw)?,
        };
        Ok(raw.map(|p| TrackedSample {
            raw: (p.position, rotation_z_to(p.axis())),
            filtered: filtered.map(|(x, n)| (x, rotation_z_to(n))),
        }))
    }

    fn filter_step(
        &mut self,
        cfg: StreamFilter,
        raw: Option<Pose>,
    ) -> Result<Option<(DVec3, DVec3)>, SimError> {
        let state_pose = |f: &ConstantVelocityKalman| {
            let x = f.state();
            (DVec3::new(x[0], x[1], x[2]), axis_from_angles(x[3], x[4]))
        };
        let Some(raw) = raw else {
            if let Some(f) = &mut self.filter {
                f.predict();
            }
            return Ok(None);
        };
        // φ left out where its std exceeds the Kalman experiment's limit (10°).
        let max_phi = KalmanConfig::default().max_phi_std_rad;
        let (model, sigma_v) = (&self.model, self.sigma_v);
        let r_at = |z: &Pose| measurement_cov_from_sigma(model, sigma_v, z);
        match &mut self.filter {
            None => {
                let m = PoseMeasurement::first(&raw, max_phi, r_at);
                let f = ConstantVelocityKalman::from_measurement(
                    &m.z,
                    &m.r,
                    cfg.initial_rate_std,
                    self.dt_s,
                    cfg.process,
                )?;
                let out = state_pose(&f);
                self.filter = Some(f);
                Ok(Some(out))
            }
            Some(f) => {
                let (x, p) = f.predict();
                let (x, p) = (*x, *p);
                let m = PoseMeasurement::at_prediction(&raw, &x, &p, max_phi, r_at);
                // A measurement the filter cannot use (non-finite R) leaves the prediction.
                let _ = f.update_components(&m.z, &m.r, [true, true, true, m.use_phi, true]);
                Ok(Some(state_pose(f)))
            }
        }
    }

    /// The true system: its noise, and its chain where one is in use.
    pub fn simulator(&self) -> &MeasurementSimulator {
        &self.truth
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::presets::preset;

    #[test]
    fn noise_free_samples_are_the_true_pose() {
        let layout = preset("b").unwrap();
        let mut t = TrackerSimulation::new(&layout, NoiseModel::None, 1, 0.0, 0.025, None).unwrap();
        let axis = DVec3::new(0.3, 0.4, 0.5).normalize();
        let p = DVec3::new(0.01, -0.02, 0.3);
        let s = t.sample(0, p, rotation_z_to(axis)).unwrap().unwrap();
        assert!((s.raw.0 - p).length() < 1e-9);
        assert!((s.raw.1 * DVec3::Z - axis).length() < 1e-9);
        assert!(s.filtered.is_none());
    }

    /// The stream measures the layout's metal (it streamed the plain model's solves): a sample
    /// near a sphere is the distortion experiment's solve with the metal at that pose (the same
    /// noise draw and start), and it differs from the solve without the metal.
    #[test]
    fn a_stream_near_metal_streams_the_distorted_solve() {
        use crate::experiments::distortion_experiment::DistortionSetup;
        use crate::sim::distorter::{Distorter, SphereDistorter};
        let mut layout = preset("b").unwrap();
        layout.distorters = vec![Distorter::Sphere(SphereDistorter {
            centre: DVec3::new(0.1, 0.0, 0.3),
            radius_m: 0.02,
            conductivity_s_per_m: 3.5e7,
            relative_permeability: 1.0,
        })];
        let noise = NoiseModel::Dbw(-100.0);
        let axis = DVec3::new(0.3, 0.4, 0.5).normalize();
        let p = DVec3::new(0.0, 0.0, 0.3);
        let sample = |layout: &Layout| {
            TrackerSimulation::new(layout, noise, 1, 0.0, 0.025, None)
                .unwrap()
                .sample(0, p, rotation_z_to(axis))
                .unwrap()
                .expect("a converged solve")
        };
        let (with, without) = (sample(&layout), sample(&preset("b").unwrap()));
        let (phi, theta) = crate::sim::direction::angles_from_axis(axis).unwrap();
        let d = DistortionSetup::new(&layout, noise, 1)
            .unwrap()
            .run_pose(&Pose::new(p, phi, theta), 0)
            .unwrap();
        let (e_with, e_without) = ((with.raw.0 - p).length(), (without.raw.0 - p).length());
        assert!(
            (e_with - d.with_metal.position_m).abs() < 1e-9
                && (e_without - d.without_metal.position_m).abs() < 1e-9,
            "{e_with} {e_without} against {:?}",
            d
        );
        assert!((e_with - e_without).abs() > 1e-5, "{e_with} {e_without}");
    }

    #[test]
    fn dropout_rate_loses_that_fraction_of_samples() {
        let layout = preset("b").unwrap();
        let mut t =
            TrackerSimulation::new(&layout, NoiseModel::None, 3, 0.25, 0.025, None).unwrap();
        let p = DVec3::new(0.0, 0.0, 0.3);
        let n = 2000;
        let lost = (0..n)
            .filter(|&k| t.sample(k, p, DQuat::IDENTITY).unwrap().is_none())
            .count();
        // Binomial(2000, 0.25): std 19.4, so ±4.5 std is ±87.
        assert!((lost as i64 - 500).abs() < 87, "{lost}");
    }
}

#[cfg(test)]
mod six_dof_tests {
    use super::*;

    #[test]
    fn a_six_dof_sensor_reports_its_rotation_with_roll() {
        let mut layout = crate::sim::presets::preset("b").unwrap();
        layout.sensor_coils = vec![
            SensorCoilPlacement::from_mm_deg(0.0, 5.0, [0.0; 3]),
            SensorCoilPlacement::from_mm_deg(180.0, 5.0, [0.0; 3]),
        ];
        let mut t = TrackerSimulation::new(&layout, NoiseModel::None, 1, 0.0, 0.025, None).unwrap();
        let q = Pose6::from_zyz(DVec3::ZERO, 0.4, 1.0, 2.0).rotation;
        let p = DVec3::new(0.01, 0.02, 0.25);
        let s = t.sample(0, p, q).unwrap().unwrap();
        assert!((s.raw.0 - p).length() < 1e-9);
        assert!(s.raw.1.angle_between(q) < 1e-9);
        assert!(
            TrackerSimulation::new(
                &layout,
                NoiseModel::None,
                1,
                0.0,
                0.025,
                Some(StreamFilter::default())
            )
            .is_err()
        );
    }
}
