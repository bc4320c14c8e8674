//! The objectives of the layout optimisation (paper section 3.3, SPEC "Layout optimisation").
//!
//! - **F1** ([`Objective::MaxVoltage`], eq. 9): `F1 = 1 / mean|U|`, the mean over the 2178 poses of
//!   [`TestVolume::optimisation_set`] (the 726 positions with the sensor along z, x and y) and over
//!   all channels of the absolute induced voltage. Units 1/V. Minimising F1 maximises the signal.
//! - **F2** ([`Objective::MinRmse`], eq. 12): `F2 = √(Σ E_p² / n)`, the position RMSE over the 726
//!   test poses of [`TestVolume::paper`], in metres (mm at the CLI). The measurement is the
//!   layout's voltages plus white noise (−100 dBW by default) drawn once per pose from a fixed
//!   seed — pose j's stream [`NoiseModel::stream`]`(seed, j)`, exactly as [`AccuracySweep`] draws
//!   it — so the objective is a deterministic function of the layout, and equal to the RMS
//!   position error that `emtsim accuracy` reports for the same seed. Each pose is solved from its
//!   true pose with the SPEC retries ([`solve_with_retries`]).
//!
//! [`ObjectiveEvaluator`] prepares what does not depend on the layout (the poses, and for F2 the
//! noise of every pose and channel) once, and keeps per-coil results of a *centre* layout in a
//! [`ChannelCache`]: F1 is a sum over coils, so a layout that differs from the centre in one coil
//! needs only that coil's 2178 voltages (1/8 of the work); for F2 the clean voltages of the 726
//! poses are cached per channel and only the moved coil's column is recomputed. The 726 solves
//! of F2 cannot be reused — every channel enters every solve — and they are almost all of its cost
//! (`benches/optimizer.rs`, release, on a busy 2-core machine: F1 108 µs full, 21 µs with one
//! coil moved; F2 3.0 ms full, 2.5 ms with one coil moved).
//!
//! [`AccuracySweep`]: crate::sim::AccuracySweep

use crate::sim::constants::{MU0_OVER_4PI, PAPER_NOISE_DBW};
use crate::sim::dipole::MIN_DISTANCE_M;
use crate::sim::pose_solver::solve_with_retries;
use crate::sim::{
    ForwardModel, Layout, NoiseModel, Pose, SimError, SolverOptions, TestVolume, TransmitterCoil,
};
use glam::DVec3;
use rayon::prelude::*;
use std::fmt;
use std::str::FromStr;

/// The seed of F2's noise unless told otherwise (the same default as `emtsim accuracy`).
pub const DEFAULT_OBJECTIVE_SEED: u64 = 1;

/// Which objective the optimiser minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Objective {
    /// F1 = 1 / mean|U| over the 2178 poses (eq. 9), 1/V.
    MaxVoltage,
    /// F2 = position RMSE over the 726 test poses with fixed-seed noise (eq. 12), metres.
    MinRmse,
}

impl Objective {
    /// Both objectives.
    pub const ALL: [Objective; 2] = [Objective::MaxVoltage, Objective::MinRmse];

    /// The CLI name: `max-voltage` or `min-rmse`.
    pub fn name(self) -> &'static str {
        match self {
            Objective::MaxVoltage => "max-voltage",
            Objective::MinRmse => "min-rmse",
        }
    }

    /// The unit of [`Objective::display_value`].
    pub fn display_unit(self) -> &'static str {
        match self {
            Objective::MaxVoltage => "1/V",
            Objective::MinRmse => "mm",
        }
    }

    /// The value in display units: F1 in 1/V, F2 in mm.
    pub fn display_value(self, value: f64) -> f64 {
        match self {
            Objective::MaxVoltage => value,
            Objective::MinRmse => value * 1e3,
        }
    }

    /// The poses the objective averages over.
    pub fn volume(self) -> TestVolume {
        match self {
            Objective::MaxVoltage => TestVolume::optimisation_set(),
            Objective::MinRmse => TestVolume::paper(),
        }
    }
}

impl fmt::Display for Objective {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Objective {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "max-voltage" | "f1" => Ok(Objective::MaxVoltage),
            "min-rmse" | "f2" => Ok(Objective::MinRmse),
            other => Err(format!(
                "unknown objective '{other}'; use max-voltage or min-rmse"
            )),
        }
    }
}

/// The objective's value for `layout` with F2's noise at the paper's −100 dBW from `seed`
/// (F1 ignores the seed). Errors when the layout is invalid or a pose is on a coil centre.
pub fn evaluate_objective(
    layout: &Layout,
    objective: Objective,
    seed: u64,
) -> Result<f64, SimError> {
    ObjectiveEvaluator::new(
        objective,
        layout.coils.len(),
        seed,
        NoiseModel::Dbw(PAPER_NOISE_DBW),
    )
    .value(layout)
}

/// Mean |U| (V) over the 2178 poses and all channels (the denominator of eq. 9).
pub fn mean_abs_voltage(layout: &Layout) -> Result<f64, SimError> {
    Ok(1.0 / evaluate_objective(layout, Objective::MaxVoltage, 0)?)
}

/// One coil's scaled moment `k_i = −ω μ_core N_s A_s G · μ0/4π · m_i` (V·m³), computed exactly as
/// [`ForwardModel::new`] does.
fn scaled_moment(layout: &Layout, coil: &TransmitterCoil) -> DVec3 {
    let scale = layout.sensor.volts_per_tesla(layout.frequency_hz) * MU0_OVER_4PI;
    coil.moment() * scale
}

/// One channel's voltage, the same arithmetic as [`ForwardModel::voltages_at`] (bit-identical,
/// checked by a test), so that cached columns and full evaluations agree exactly. Written here
/// because the core computes all channels at once; `None` on the coil centre.
#[inline]
fn channel_voltage(centre: DVec3, k: DVec3, position: DVec3, axis: DVec3) -> Option<f64> {
    let d = position - centre;
    let r2 = d.length_squared();
    if r2 < MIN_DISTANCE_M * MIN_DISTANCE_M || !r2.is_finite() {
        return None;
    }
    let inv_r2 = 1.0 / r2;
    let inv_r3 = inv_r2 * inv_r2.sqrt();
    Some(inv_r3 * (3.0 * axis.dot(d) * k.dot(d) * inv_r2 - axis.dot(k)))
}

/// F2's error of a pose whose solve failed, at least: 1 m, more than the diagonal of the test
/// volume (0.87 m), so that an optimiser never prefers a layout where solves fail.
pub const FAILED_SOLVE_PENALTY_M: f64 = 1.0;

/// Per-coil results of one layout (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub enum ChannelCache {
    /// F1: Σ over the poses of |U_i|, per coil (V).
    AbsSums(Vec<f64>),
    /// F2: the noise-free voltages, pose-major (`[j * n_coils + i]`, V).
    Voltages(Vec<f64>),
}

/// Evaluates one objective for many layouts of the same coil count, reusing the poses, the noise
/// and per-coil results (see the module documentation).
#[derive(Clone, Debug)]
pub struct ObjectiveEvaluator {
    objective: Objective,
    poses: Vec<Pose>,
    axes: Vec<DVec3>,
    n_coils: usize,
    /// F2: noise per pose and channel, pose-major (V).
    noise_v: Vec<f64>,
    options: SolverOptions,
}

impl ObjectiveEvaluator {
    /// An evaluator of `objective` for layouts with `n_coils` coils; F2 adds `noise` drawn from
    /// `seed` (pose j from stream j, channels in order, as [`NoiseModel::apply_indexed`]).
    pub fn new(objective: Objective, n_coils: usize, seed: u64, noise: NoiseModel) -> Self {
        let poses = objective.volume().poses;
        let axes = poses.iter().map(Pose::axis).collect();
        let noise_v = match objective {
            Objective::MaxVoltage => Vec::new(),
            Objective::MinRmse => {
                let mut v = vec![0.0; poses.len() * n_coils];
                if n_coils > 0 {
                    for (j, row) in v.chunks_mut(n_coils).enumerate() {
                        noise.apply_indexed(row, seed, j as u64);
                    }
                }
                v
            }
        };
        Self {
            objective,
            poses,
            axes,
            n_coils,
            noise_v,
            options: SolverOptions::for_noise_sigma(noise.sigma_v()),
        }
    }

    /// The objective.
    pub fn objective(&self) -> Objective {
        self.objective
    }

    /// The poses it averages over.
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    fn check(&self, layout: &Layout) -> Result<(), SimError> {
        if layout.coils.len() != self.n_coils {
            return Err(SimError::Mismatch(format!(
                "the objective was prepared for {} coils, the layout has {}",
                self.n_coils,
                layout.coils.len()
            )));
        }
        layout.validate()
    }

    fn on_coil(j: usize, coil: usize) -> SimError {
        SimError::PoseOnCoil {
            pose: j,
            coil: coil + 1,
        }
    }

    fn abs_sum(&self, layout: &Layout, coil: usize) -> Result<f64, SimError> {
        let c = &layout.coils[coil];
        let k = scaled_moment(layout, c);
        let mut sum = 0.0;
        for (j, (p, n)) in self.poses.iter().zip(&self.axes).enumerate() {
            sum += channel_voltage(c.position, k, p.position, *n)
                .ok_or_else(|| Self::on_coil(j, coil))?
                .abs();
        }
        Ok(sum)
    }

    fn fill_column(
        &self,
        layout: &Layout,
        coil: usize,
        voltages: &mut [f64],
    ) -> Result<(), SimError> {
        let c = &layout.coils[coil];
        let k = scaled_moment(layout, c);
        for (j, (p, n)) in self.poses.iter().zip(&self.axes).enumerate() {
            voltages[j * self.n_coils + coil] = channel_voltage(c.position, k, p.position, *n)
                .ok_or_else(|| Self::on_coil(j, coil))?;
        }
        Ok(())
    }

    /// The per-coil results of `layout`.
    pub fn cache(&self, layout: &Layout) -> Result<ChannelCache, SimError> {
        self.check(layout)?;
        match self.objective {
            Objective::MaxVoltage => Ok(ChannelCache::AbsSums(
                (0..self.n_coils)
                    .map(|i| self.abs_sum(layout, i))
                    .collect::<Result<_, _>>()?,
            )),
            Objective::MinRmse => {
                let mut v = vec![0.0; self.poses.len() * self.n_coils];
                for i in 0..self.n_coils {
                    self.fill_column(layout, i, &mut v)?;
                }
                Ok(ChannelCache::Voltages(v))
            }
        }
    }

    /// The objective of `layout` (F1 in 1/V, F2 in m).
    pub fn value(&self, layout: &Layout) -> Result<f64, SimError> {
        let cache = self.cache(layout)?;
        self.value_from_cache(layout, &cache)
    }

    /// The objective of `layout` given its own per-coil results.
    pub fn value_from_cache(&self, layout: &Layout, cache: &ChannelCache) -> Result<f64, SimError> {
        match cache {
            ChannelCache::AbsSums(sums) => self.f1_from_sums(sums),
            ChannelCache::Voltages(v) => self.f2_from_voltages(layout, v),
        }
    }

    /// The objective of `layout`, which differs from the layout of `centre` only in coil `coil`:
    /// only that coil's channel is recomputed.
    pub fn value_with_moved_coil(
        &self,
        layout: &Layout,
        centre: &ChannelCache,
        coil: usize,
    ) -> Result<f64, SimError> {
        self.check(layout)?;
        if coil >= self.n_coils {
            return Err(SimError::invalid(
                "coil",
                format!("{} does not exist", coil + 1),
            ));
        }
        match centre {
            ChannelCache::AbsSums(sums) => {
                let mut s = sums.clone();
                s[coil] = self.abs_sum(layout, coil)?;
                self.f1_from_sums(&s)
            }
            ChannelCache::Voltages(v) => {
                let mut v = v.clone();
                self.fill_column(layout, coil, &mut v)?;
                self.f2_from_voltages(layout, &v)
            }
        }
    }

    fn f1_from_sums(&self, sums: &[f64]) -> Result<f64, SimError> {
        let total: f64 = sums.iter().sum();
        let mean = total / (self.poses.len() * self.n_coils) as f64;
        if mean > 0.0 && mean.is_finite() {
            Ok(1.0 / mean)
        } else {
            Err(SimError::invalid(
                "mean voltage",
                format!("{mean} V: F1 = 1/mean|U| is undefined"),
            ))
        }
    }

    fn f2_from_voltages(&self, layout: &Layout, clean: &[f64]) -> Result<f64, SimError> {
        let model = ForwardModel::new(layout)?;
        let n = self.n_coils;
        let squared: Vec<f64> = (0..self.poses.len())
            .into_par_iter()
            .map(|j| {
                let measured: Vec<f64> = clean[j * n..(j + 1) * n]
                    .iter()
                    .zip(&self.noise_v[j * n..(j + 1) * n])
                    .map(|(u, e)| u + e)
                    .collect();
                let truth = &self.poses[j];
                let report = solve_with_retries(&model, &measured, truth, self.options).map_err(
                    |e| match e {
                        SimError::PoseOnCoil { coil, .. } => SimError::PoseOnCoil { pose: j, coil },
                        other => other,
                    },
                )?;
                let e2 = truth.position.distance_squared(report.pose.position);
                // A failed solve never counts as a small error (its estimate is often its start,
                // the truth): it counts as at least FAILED_SOLVE_PENALTY_M (NaN included).
                Ok(if report.converged {
                    e2
                } else {
                    e2.max(FAILED_SOLVE_PENALTY_M * FAILED_SOLVE_PENALTY_M)
                })
            })
            .collect::<Result<_, SimError>>()?;
        Ok((squared.iter().sum::<f64>() / squared.len() as f64).sqrt())
    }
}
