//! The standard accuracy protocol of electromagnetic trackers (Hummel et al. 2005, "Design and
//! application of an assessment protocol for electromagnetic tracking systems", Med. Phys. 32;
//! Frantz et al. 2003, "Accuracy assessment protocols for electromagnetic tracking systems",
//! Phys. Med. Biol. 48), on a simulated tracker.
//!
//! - **Grid.** [`ProtocolConfig::standard`]: a 5 × 5 × 5 grid of positions 50 mm apart, x and
//!   y from −100 to 100 mm, z from 100 to 300 mm — the central part of the paper's test volume
//!   (x, y ±250 mm, z 50…550 mm) nearest the field generator, where every preset's working volume
//!   lies. The sensor axis stays fixed along +x (φ = 0, θ = 90°) over the grid, as a sensor held
//!   by a plate would.
//! - **Jitter** at a position: the RMS distance of its `samples` solves from their mean
//!   (Hummel), `√(Σ|p_k − p̄|²/n)`.
//! - **Precision** (ISO 5725, Frantz): the sample standard deviation of those solves,
//!   `√(Σ|p_k − p̄|²/(n − 1))`; the same spread as the jitter, by the other convention.
//! - **Trueness**: the systematic error `|p̄ − p_true|` of the mean at a position.
//! - **Distance error**: for each pair of grid neighbours (one step along x, y or z), the distance
//!   of their mean measured positions minus the grid step; mean ± SD (n − 1) and range.
//! - **Rotation**: at the grid centre the sensor turns in 32 steps of 11.25° about the fixed
//!   axis z (its own axis stays perpendicular to z, so a 5-DOF sensor sees every step: φ = k ·
//!   11.25°, θ = 90°, k = 0…32). Each orientation is measured `samples` times; the measured step
//!   is the angle between the mean measured axes of orientations k and k + 1, and its error the
//!   measured step minus 11.25°: mean, SD (signed) and the largest |error|.
//!
//! Every solve starts at the true pose with the retries of docs/MODEL.md "Pose solving", as the accuracy
//! experiment does: the figures measure noise and model error, not a lost track. Sample `s` of
//! grid position `p` draws noise stream `p · samples + s`; the rotation's streams follow the
//! grid's. The protocol advances one grid position or one orientation per [`AccuracyProtocol::step`].

use crate::sim::error::{Result, SimError};
use crate::sim::measurement_simulator::{Measured, MeasurementSimulator};
use crate::sim::pose_solver::{SolverOptions, solve_with_retries};
use crate::sim::{ForwardModel, Layout, NoiseModel, Pose};
use glam::DVec3;
use rayon::prelude::*;

/// Published figures of the NDI Aurora under this protocol (Hummel et al. 2005, docs/MODEL.md).
pub mod aurora {
    /// Jitter, mm.
    pub const JITTER_MM: f64 = 0.14;
    /// Distance error mean, mm.
    pub const DISTANCE_ERROR_MEAN_MM: f64 = 0.96;
    /// Distance error SD, mm.
    pub const DISTANCE_ERROR_SD_MM: f64 = 0.68;
    /// Distance error range, mm.
    pub const DISTANCE_ERROR_RANGE_MM: (f64, f64) = (-0.06, 2.23);
}

/// What the protocol measures.
#[derive(Clone, Debug, PartialEq)]
pub struct ProtocolConfig {
    /// First grid position (m).
    pub grid_min: DVec3,
    /// Positions per axis.
    pub grid_count: [usize; 3],
    /// Grid step (m), the same along every axis.
    pub grid_step_m: f64,
    /// Sensor yaw φ and pitch θ over the grid (rad).
    pub grid_axis: (f64, f64),
    /// Solves per position and per orientation.
    pub samples: usize,
    /// Centre of the rotation test (m).
    pub rotation_centre: DVec3,
    /// Number of rotation steps.
    pub rotation_steps: usize,
    /// Rotation step (rad).
    pub rotation_step_rad: f64,
}

impl ProtocolConfig {
    /// The standard protocol of the module documentation: 125 positions, 100 samples each,
    /// 32 steps of 11.25° at (0, 0, 200) mm.
    pub fn standard() -> Self {
        Self {
            grid_min: DVec3::new(-0.1, -0.1, 0.1),
            grid_count: [5, 5, 5],
            grid_step_m: 0.05,
            grid_axis: (0.0, std::f64::consts::FRAC_PI_2),
            samples: 100,
            rotation_centre: DVec3::new(0.0, 0.0, 0.2),
            rotation_steps: 32,
            rotation_step_rad: 11.25f64.to_radians(),
        }
    }

    /// Number of grid positions.
    pub fn positions(&self) -> usize {
        self.grid_count.iter().product()
    }

    /// Grid position `j` (x fastest, then y, then z), metres.
    pub fn position(&self, j: usize) -> DVec3 {
        let [nx, ny, _] = self.grid_count;
        let (i, k, l) = (j % nx, (j / nx) % ny, j / (nx * ny));
        self.grid_min + DVec3::new(i as f64, k as f64, l as f64) * self.grid_step_m
    }

    /// The pairs of neighbouring grid positions (indices), one step apart along x, y or z.
    pub fn neighbour_pairs(&self) -> Vec<(usize, usize)> {
        let [nx, ny, nz] = self.grid_count;
        let idx = |i: usize, k: usize, l: usize| i + nx * (k + ny * l);
        let mut pairs = Vec::new();
        for l in 0..nz {
            for k in 0..ny {
                for i in 0..nx {
                    if i + 1 < nx {
                        pairs.push((idx(i, k, l), idx(i + 1, k, l)));
                    }
                    if k + 1 < ny {
                        pairs.push((idx(i, k, l), idx(i, k + 1, l)));
                    }
                    if l + 1 < nz {
                        pairs.push((idx(i, k, l), idx(i, k, l + 1)));
                    }
                }
            }
        }
        pairs
    }

    /// The sensor pose of rotation step `k` (φ = k · step, θ = 90°).
    pub fn rotation_pose(&self, k: usize) -> Pose {
        Pose::new(
            self.rotation_centre,
            k as f64 * self.rotation_step_rad,
            std::f64::consts::FRAC_PI_2,
        )
    }

    fn check(&self) -> Result<()> {
        if self.samples < 2 {
            return Err(SimError::invalid(
                "samples",
                "at least 2 samples per position are needed for a spread",
            ));
        }
        if self.positions() < 2
            || self.grid_step_m.is_nan()
            || self.grid_step_m <= 0.0
            || self.rotation_steps == 0
        {
            return Err(SimError::invalid(
                "grid",
                "the protocol needs at least two grid positions, a positive step and one rotation step",
            ));
        }
        Ok(())
    }
}

/// The figures at one grid position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionFigures {
    /// The true position (m).
    pub truth: DVec3,
    /// Mean of the measured positions (m).
    pub mean: DVec3,
    /// RMS distance from the mean (m).
    pub jitter_m: f64,
    /// Sample standard deviation about the mean, n − 1 (m).
    pub precision_m: f64,
    /// `|mean − truth|` (m).
    pub trueness_m: f64,
    /// Solves that did not converge.
    pub failed: usize,
}

/// Mean, SD (n − 1), min and max of a sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1); 0 for one value.
    pub sd: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Largest |value|.
    pub max_abs: f64,
}

impl Spread {
    /// The spread of `v` (NaN for an empty sample).
    pub fn of(v: &[f64]) -> Self {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = if v.len() > 1 {
            (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        let fold = |init: f64, f: fn(f64, f64) -> f64| v.iter().copied().fold(init, f);
        Self {
            mean,
            sd,
            min: fold(f64::INFINITY, f64::min),
            max: fold(f64::NEG_INFINITY, f64::max),
            max_abs: v.iter().map(|x| x.abs()).fold(0.0, f64::max),
        }
    }
}

/// The protocol's result.
#[derive(Clone, Debug)]
pub struct ProtocolResult {
    /// Layout name.
    pub layout: String,
    /// Noise level (dBW), `None` without noise.
    pub noise_dbw: Option<f64>,
    /// Seed.
    pub seed: u64,
    /// The configuration measured.
    pub config: ProtocolConfig,
    /// Per grid position.
    pub positions: Vec<PositionFigures>,
    /// Distance error of every neighbour pair (m), in [`ProtocolConfig::neighbour_pairs`] order.
    pub distance_errors_m: Vec<f64>,
    /// Error of every rotation step (rad).
    pub rotation_errors_rad: Vec<f64>,
    /// Failed solves of the rotation test.
    pub rotation_failed: usize,
    /// The white-noise σ of each amplitude (V).
    pub amplitude_sigma_v: f64,
    /// `{"update_rate_hz", "amplitude_sigma_v"}` of the measurement chain, if one is used.
    pub electronics: Option<serde_json::Value>,
}

impl ProtocolResult {
    /// Mean and max of one per-position figure, in mm.
    pub fn per_position_mm(&self, f: impl Fn(&PositionFigures) -> f64) -> (f64, f64) {
        let v: Vec<f64> = self.positions.iter().map(|p| f(p) * 1e3).collect();
        let s = Spread::of(&v);
        (s.mean, s.max)
    }

    /// Distance errors (mm).
    pub fn distance_error_mm(&self) -> Spread {
        let v: Vec<f64> = self.distance_errors_m.iter().map(|e| e * 1e3).collect();
        Spread::of(&v)
    }

    /// Rotation step errors (degrees).
    pub fn rotation_error_deg(&self) -> Spread {
        let v: Vec<f64> = self
            .rotation_errors_rad
            .iter()
            .map(|e| e.to_degrees())
            .collect();
        Spread::of(&v)
    }

    /// Solves over the grid and the rotation: `samples` at each grid position and each of the
    /// `rotation_steps + 1` rotation poses.
    pub fn solves(&self) -> usize {
        (self.positions.len() + self.rotation_errors_rad.len() + 1) * self.config.samples
    }

    /// Failed solves over the grid and the rotation.
    pub fn failed(&self) -> usize {
        self.positions.iter().map(|p| p.failed).sum::<usize>() + self.rotation_failed
    }

    /// The JSON of the protocol (README "experiment protocol"):
    /// `{"layout", "noise_dbw", "seed", "jitter_mm": {"mean", "max"}, "distance_error_mm":
    /// {"mean", "sd", "min", "max"}, "rotation_error_deg": {"mean", "sd", "max"}, "trueness_mm":
    /// {"mean", "max"}, "precision_mm": {"mean", "max"}, "positions", "samples_per_position"}`,
    /// and `"electronics": {"update_rate_hz", "amplitude_sigma_v"}` with a measurement chain
    /// (`noise_dbw` is then the AWGN level of the chain's white-noise prediction).
    pub fn to_json(&self) -> serde_json::Value {
        let mm = |(mean, max): (f64, f64)| serde_json::json!({"mean": mean, "max": max});
        let d = self.distance_error_mm();
        let r = self.rotation_error_deg();
        let mut v = serde_json::json!({
            "layout": self.layout,
            "noise_dbw": self.noise_dbw,
            "seed": self.seed,
            "jitter_mm": mm(self.per_position_mm(|p| p.jitter_m)),
            "distance_error_mm": {"mean": d.mean, "sd": d.sd, "min": d.min, "max": d.max},
            "rotation_error_deg": {"mean": r.mean, "sd": r.sd, "max": r.max_abs},
            "trueness_mm": mm(self.per_position_mm(|p| p.trueness_m)),
            "precision_mm": mm(self.per_position_mm(|p| p.precision_m)),
            "positions": self.positions.len(),
            "samples_per_position": self.config.samples,
        });
        if let Some(e) = &self.electronics {
            v["electronics"] = e.clone();
        }
        v
    }
}

/// The protocol in progress: one grid position or one rotation orientation per [`step`](Self::step).
pub struct AccuracyProtocol {
    simulator: MeasurementSimulator,
    model: ForwardModel,
    options: SolverOptions,
    config: ProtocolConfig,
    layout: String,
    positions: Vec<PositionFigures>,
    /// Mean measured axis of each rotation orientation done.
    rotation_axes: Vec<DVec3>,
    rotation_failed: usize,
    error: Option<SimError>,
}

impl AccuracyProtocol {
    /// The protocol of `config` on the tracker `simulator` measures; the solver fits with the
    /// tracker's own model of `layout` (undistorted, noise-free).
    pub fn new(
        layout: &Layout,
        simulator: MeasurementSimulator,
        config: ProtocolConfig,
    ) -> Result<Self> {
        config.check()?;
        Ok(Self {
            options: SolverOptions::for_noise_sigma(simulator.solver_sigma_v()),
            model: ForwardModel::new(layout)?,
            simulator,
            layout: layout.name.clone(),
            positions: Vec::new(),
            rotation_axes: Vec::new(),
            rotation_failed: 0,
            error: None,
            config,
        })
    }

    /// The protocol of `layout` with the paper's white noise.
    pub fn with_noise(
        layout: &Layout,
        noise: NoiseModel,
        seed: u64,
        config: ProtocolConfig,
    ) -> Result<Self> {
        Self::new(
            layout,
            MeasurementSimulator::new(layout, noise, seed)?,
            config,
        )
    }

    /// Steps in all: grid positions plus rotation orientations.
    pub fn total_steps(&self) -> usize {
        self.config.positions() + self.config.rotation_steps + 1
    }

    /// Steps done.
    pub fn steps_done(&self) -> usize {
        self.positions.len() + self.rotation_axes.len()
    }

    /// Whether every step is done (or one failed).
    pub fn is_finished(&self) -> bool {
        self.error.is_some() || self.steps_done() == self.total_steps()
    }

    /// The `samples` solves at `truth`, noise streams from `first_stream`: the estimated poses and
    /// the count of failed solves.
    fn solve_samples(&self, truth: &Pose, first_stream: u64) -> Result<(Vec<Pose>, usize)> {
        let n = self.simulator.n_coils();
        let reports: Vec<_> = (0..self.config.samples)
            .into_par_iter()
            .map_init(
                || Measured::zeros(n),
                |m, s| {
                    self.simulator.measure(truth, first_stream + s as u64, m)?;
                    solve_with_retries(&self.model, &m.in_phase, truth, self.options)
                },
            )
            .collect::<Result<_>>()?;
        let failed = reports.iter().filter(|r| !r.converged).count();
        Ok((reports.into_iter().map(|r| r.pose).collect(), failed))
    }

    /// Measures the next grid position or rotation orientation. Returns `(done, total)`, or `None`
    /// once finished.
    pub fn step(&mut self) -> Option<(usize, usize)> {
        if self.is_finished() {
            return None;
        }
        let samples = self.config.samples as u64;
        let outcome = if self.positions.len() < self.config.positions() {
            let j = self.positions.len();
            let (phi, theta) = self.config.grid_axis;
            let truth = Pose::new(self.config.position(j), phi, theta);
            self.solve_samples(&truth, j as u64 * samples)
                .map(|(poses, failed)| {
                    let n = poses.len() as f64;
                    let mean = poses.iter().map(|p| p.position).sum::<DVec3>() / n;
                    let ss: f64 = poses
                        .iter()
                        .map(|p| p.position.distance_squared(mean))
                        .sum();
                    self.positions.push(PositionFigures {
                        truth: truth.position,
                        mean,
                        jitter_m: (ss / n).sqrt(),
                        precision_m: (ss / (n - 1.0)).sqrt(),
                        trueness_m: mean.distance(truth.position),
                        failed,
                    });
                })
        } else {
            let k = self.rotation_axes.len();
            let truth = self.config.rotation_pose(k);
            let first = (self.config.positions() + k) as u64 * samples;
            self.solve_samples(&truth, first).map(|(poses, failed)| {
                let sum: DVec3 = poses.iter().map(|p| p.axis()).sum();
                self.rotation_axes.push(sum.normalize_or_zero());
                self.rotation_failed += failed;
            })
        };
        if let Err(e) = outcome {
            self.error = Some(e);
        }
        Some((self.steps_done(), self.total_steps()))
    }

    /// The error that stopped the protocol, if any.
    pub fn error(&self) -> Option<&SimError> {
        self.error.as_ref()
    }

    /// The result; runs the remaining steps first. Errors when a step failed.
    pub fn finish(mut self) -> Result<ProtocolResult> {
        while self.step().is_some() {}
        if let Some(e) = self.error {
            return Err(e);
        }
        let step = self.config.grid_step_m;
        let distance_errors_m = self
            .config
            .neighbour_pairs()
            .iter()
            .map(|&(a, b)| self.positions[a].mean.distance(self.positions[b].mean) - step)
            .collect();
        let rotation_errors_rad = self
            .rotation_axes
            .windows(2)
            .map(|w| {
                crate::sim::direction::angle_between(w[0], w[1]) - self.config.rotation_step_rad
            })
            .collect();
        Ok(ProtocolResult {
            layout: self.layout,
            noise_dbw: self.simulator.noise_dbw(),
            electronics: self.simulator.electronics_json(),
            seed: self.simulator.seed,
            amplitude_sigma_v: self.simulator.amplitude_sigma_v(),
            config: self.config,
            positions: self.positions,
            distance_errors_m,
            rotation_errors_rad,
            rotation_failed: self.rotation_failed,
        })
    }
}
