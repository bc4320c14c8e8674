//! The objectives of the layout optimisation (paper section 3.3, docs/MODEL.md "Layout optimisation").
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
//!   true pose with the retries of docs/MODEL.md ([`solve_with_retries`]); an unconverged solve counts with
//!   the error it ended with.
//! - **Axis RMSE** ([`Objective::MinAxisRmse`]): the RMS over the same solves of the angle between
//!   the true and the estimated sensor axis, radians (degrees at the CLI);
//!   [`Objective::MinCombined`] weighs both: `w_p · F2 (mm) + w_a · axis RMSE (deg)`.
//! - **Expected forms** (beyond the paper): [`Objective::ExpectedRmse`] =
//!   `√(mean_j σ² tr P_pos,j)` and [`Objective::ExpectedAxis`] = `√(mean_j σ² tr P_axis,j)`, with
//!   `P_j = (J_jᵀ J_j)⁻¹` the Cramér–Rao bound of pose j ([`crlb_at`], Kay eq. 3.31) over the
//!   same 726 poses; [`Objective::Combined`] weighs them as above. They are what F2 and the axis
//!   RMSE estimate: for an efficient estimator `E[F2²] = expected-rmse²`. That holds while the
//!   noise is small against the signal (errors small against the distances to the coils, the
//!   linear regime of the bound) and no solve fails; where errors are large (layout a's 200 mm
//!   maxima) the Monte-Carlo value departs from it. They are deterministic (no noise is drawn),
//!   smooth in the layout, and cost one 5×5 inversion per pose instead of a solve.
//!
//! Held-out figures ([`held_out`]): the objective of a layout under fresh seeds
//! ([`held_out_seeds`]), so that a Monte-Carlo optimum that fitted its seed's noise shows what it
//! is worth on new noise.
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

use super::crlb::crlb_at;
use crate::sim::constants::{MU0_OVER_4PI, PAPER_NOISE_DBW};
use crate::sim::dipole::MIN_DISTANCE_M;
use crate::sim::direction::angle_between;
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

/// Weights of the combined objectives ([`Objective::Combined`], [`Objective::MinCombined`]):
/// `value = position · (RMS position error in mm) + axis · (RMS axis angle error in degrees)`.
/// CLI syntax `position=1,axis=0.5` (a key left out weighs 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectiveWeights {
    /// Weight per mm of RMS position error (≥ 0).
    pub position: f64,
    /// Weight per degree of RMS axis angle error (≥ 0).
    pub axis: f64,
}

/// The default weights, `position=1,axis=0.5`.
pub const DEFAULT_WEIGHTS: ObjectiveWeights = ObjectiveWeights {
    position: 1.0,
    axis: 0.5,
};

impl Default for ObjectiveWeights {
    /// [`DEFAULT_WEIGHTS`]: two degrees of RMS axis error cost as much as one mm of position.
    fn default() -> Self {
        DEFAULT_WEIGHTS
    }
}

impl fmt::Display for ObjectiveWeights {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "position={},axis={}", self.position, self.axis)
    }
}

impl FromStr for ObjectiveWeights {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let mut w = ObjectiveWeights {
            position: 0.0,
            axis: 0.0,
        };
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| format!("'{part}': expected KEY=VALUE (position=1,axis=0.5)"))?;
            let v: f64 = value
                .trim()
                .parse()
                .map_err(|_| format!("'{part}': '{}' is not a number", value.trim()))?;
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("'{part}': a weight must be a finite number ≥ 0"));
            }
            match key.trim().to_ascii_lowercase().as_str() {
                "position" => w.position = v,
                "axis" => w.axis = v,
                other => return Err(format!("unknown weight '{other}'; use position and axis")),
            }
        }
        if w.position == 0.0 && w.axis == 0.0 {
            return Err("at least one weight must be positive (position=1,axis=0.5)".into());
        }
        Ok(w)
    }
}

/// Which objective the optimiser minimises.
///
/// The Monte-Carlo forms (`min-*`) solve the 726 test poses under one noise realisation drawn
/// from the seed; the expected forms (`expected-*`, `combined`) are their Cramér–Rao
/// counterparts ([`crlb_at`]): deterministic, no solves, independent of the seed. For an
/// efficient estimator (noise small against the signal, no failed solves) `E[F2²]` equals
/// `expected-rmse²`, and likewise for the axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Objective {
    /// F1 = 1 / mean|U| over the 2178 poses (eq. 9), 1/V.
    MaxVoltage,
    /// F2 = position RMSE over the 726 test poses with fixed-seed noise (eq. 12), metres.
    MinRmse,
    /// RMS over the 726 test poses of the axis angle error under the same noise and solves as
    /// F2, radians.
    MinAxisRmse,
    /// `w_p · F2 (mm) + w_a · axis RMSE (deg)` from the same solves, dimensionless.
    MinCombined(ObjectiveWeights),
    /// `√(mean over the 726 poses of σ² tr P_pos)`, `P_pos` the position block of `(JᵀJ)⁻¹`:
    /// the RMS of the CRLB position standard deviation (what F2 estimates), metres.
    ExpectedRmse,
    /// `√(mean of σ² tr P_axis)`: the RMS of the CRLB axis standard deviation, radians.
    ExpectedAxis,
    /// `w_p · expected-rmse (mm) + w_a · expected-axis (deg)`, dimensionless.
    Combined(ObjectiveWeights),
}

impl Objective {
    /// Every objective (the combined ones with [`DEFAULT_WEIGHTS`]).
    pub const ALL: [Objective; 7] = [
        Objective::MaxVoltage,
        Objective::MinRmse,
        Objective::MinAxisRmse,
        Objective::MinCombined(DEFAULT_WEIGHTS),
        Objective::ExpectedRmse,
        Objective::ExpectedAxis,
        Objective::Combined(DEFAULT_WEIGHTS),
    ];

    /// The CLI name: `max-voltage`, `min-rmse`, `min-axis-rmse`, `min-combined`,
    /// `expected-rmse`, `expected-axis` or `combined`.
    pub fn name(self) -> &'static str {
        match self {
            Objective::MaxVoltage => "max-voltage",
            Objective::MinRmse => "min-rmse",
            Objective::MinAxisRmse => "min-axis-rmse",
            Objective::MinCombined(_) => "min-combined",
            Objective::ExpectedRmse => "expected-rmse",
            Objective::ExpectedAxis => "expected-axis",
            Objective::Combined(_) => "combined",
        }
    }

    /// A short description, with the paper's equation where there is one.
    pub fn description(self) -> String {
        match self {
            Objective::MaxVoltage => "F1 = 1/mean|U|, eq. 9".into(),
            Objective::MinRmse => "F2 = position RMSE, eq. 12".into(),
            Objective::MinAxisRmse => "RMS axis angle error".into(),
            Objective::MinCombined(w) => format!("{w} on F2 (mm) and the axis RMSE (deg)"),
            Objective::ExpectedRmse => "RMS of the CRLB position std".into(),
            Objective::ExpectedAxis => "RMS of the CRLB axis std".into(),
            Objective::Combined(w) => format!("{w} on the CRLB RMS position (mm) and axis (deg)"),
        }
    }

    /// The combined objectives' weights.
    pub fn weights(self) -> Option<ObjectiveWeights> {
        match self {
            Objective::MinCombined(w) | Objective::Combined(w) => Some(w),
            _ => None,
        }
    }

    /// The same objective with `weights` (unchanged unless it is a combined one).
    pub fn with_weights(self, weights: ObjectiveWeights) -> Self {
        match self {
            Objective::MinCombined(_) => Objective::MinCombined(weights),
            Objective::Combined(_) => Objective::Combined(weights),
            other => other,
        }
    }

    /// The unit of [`Objective::display_value`].
    pub fn display_unit(self) -> &'static str {
        match self {
            Objective::MaxVoltage => "1/V",
            Objective::MinRmse | Objective::ExpectedRmse => "mm",
            Objective::MinAxisRmse | Objective::ExpectedAxis => "deg",
            Objective::MinCombined(_) | Objective::Combined(_) => "(weighted mm + deg)",
        }
    }

    /// The value in display units: F1 in 1/V, positions in mm, axes in degrees, combined as is.
    pub fn display_value(self, value: f64) -> f64 {
        match self {
            Objective::MaxVoltage | Objective::MinCombined(_) | Objective::Combined(_) => value,
            Objective::MinRmse | Objective::ExpectedRmse => value * 1e3,
            Objective::MinAxisRmse | Objective::ExpectedAxis => value.to_degrees(),
        }
    }

    /// The poses the objective averages over.
    pub fn volume(self) -> TestVolume {
        match self {
            Objective::MaxVoltage => TestVolume::optimisation_set(),
            _ => TestVolume::paper(),
        }
    }

    /// Whether the value comes from noisy solves (the `min-*` forms), so that it depends on the
    /// seed.
    pub fn is_monte_carlo(self) -> bool {
        matches!(
            self,
            Objective::MinRmse | Objective::MinAxisRmse | Objective::MinCombined(_)
        )
    }

    /// Whether it uses the Cramér–Rao bound (`expected-*`, `combined`).
    pub fn is_expected(self) -> bool {
        matches!(
            self,
            Objective::ExpectedRmse | Objective::ExpectedAxis | Objective::Combined(_)
        )
    }

    /// Whether the value is the same for every noise seed (F1 and the CRLB forms).
    pub fn is_deterministic(self) -> bool {
        !self.is_monte_carlo()
    }

    /// The Monte-Carlo form that a CRLB form predicts (`expected-rmse` → `min-rmse`, …);
    /// `None` for the others.
    pub fn monte_carlo_counterpart(self) -> Option<Objective> {
        match self {
            Objective::ExpectedRmse => Some(Objective::MinRmse),
            Objective::ExpectedAxis => Some(Objective::MinAxisRmse),
            Objective::Combined(w) => Some(Objective::MinCombined(w)),
            _ => None,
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
    /// A CLI name (or `f1`, `f2`); the combined ones get [`DEFAULT_WEIGHTS`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "max-voltage" | "f1" => Ok(Objective::MaxVoltage),
            "min-rmse" | "f2" => Ok(Objective::MinRmse),
            "min-axis-rmse" => Ok(Objective::MinAxisRmse),
            "min-combined" => Ok(Objective::MinCombined(DEFAULT_WEIGHTS)),
            "expected-rmse" => Ok(Objective::ExpectedRmse),
            "expected-axis" => Ok(Objective::ExpectedAxis),
            "combined" => Ok(Objective::Combined(DEFAULT_WEIGHTS)),
            other => Err(format!(
                "unknown objective '{other}'; use max-voltage, min-rmse, min-axis-rmse, \
                 min-combined, expected-rmse, expected-axis or combined"
            )),
        }
    }
}

/// The held-out figures of one layout: its objective under fresh noise seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct HeldOut {
    /// The seeds (see [`held_out_seeds`]).
    pub seeds: Vec<u64>,
    /// The objective under each seed (internal units, as [`ObjectiveEvaluator::value`]).
    pub values: Vec<f64>,
}

impl HeldOut {
    /// Mean of [`values`](Self::values).
    pub fn mean(&self) -> f64 {
        self.values.iter().sum::<f64>() / self.values.len().max(1) as f64
    }

    /// Smallest value.
    pub fn min(&self) -> f64 {
        self.values.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Largest value.
    pub fn max(&self) -> f64 {
        self.values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Held-out seeds per optimisation.
pub const HELD_OUT_COUNT: u64 = 5;

/// The held-out seeds of a run with `seed`: `seed + 1 … seed + 5` (wrapping), never the seed the
/// search fitted.
pub fn held_out_seeds(seed: u64) -> Vec<u64> {
    (1..=HELD_OUT_COUNT).map(|k| seed.wrapping_add(k)).collect()
}

/// `objective` of `layout` under each of `seeds` with `noise`. A deterministic objective is
/// evaluated once and reported for every seed (its value does not depend on the seed).
pub fn held_out(
    layout: &Layout,
    objective: Objective,
    noise: NoiseModel,
    seeds: &[u64],
) -> Result<HeldOut, SimError> {
    let n = layout.coils.len();
    let values = if objective.is_deterministic() {
        let v = ObjectiveEvaluator::new(objective, n, 0, noise).value(layout)?;
        vec![v; seeds.len()]
    } else {
        seeds
            .iter()
            .map(|&s| ObjectiveEvaluator::new(objective, n, s, noise).value(layout))
            .collect::<Result<_, _>>()?
    };
    Ok(HeldOut {
        seeds: seeds.to_vec(),
        values,
    })
}

/// The objective's value for `layout` with the noise at the paper's −100 dBW, drawn from `seed`
/// for the Monte-Carlo forms (F1 and the CRLB forms ignore the seed). Errors when the layout is
/// invalid or a pose is on a coil centre (or, for the CRLB forms, where the bound is singular).
pub fn evaluate_objective(
    layout: &Layout,
    objective: Objective,
    seed: u64,
) -> Result<f64, SimError> {
    evaluate_objective_with_noise(layout, objective, seed, NoiseModel::Dbw(PAPER_NOISE_DBW))
}

/// [`evaluate_objective`] at the noise level `noise`.
pub fn evaluate_objective_with_noise(
    layout: &Layout,
    objective: Objective,
    seed: u64,
    noise: NoiseModel,
) -> Result<f64, SimError> {
    ObjectiveEvaluator::new(objective, layout.coils.len(), seed, noise).value(layout)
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
    /// The Monte-Carlo forms: the noise-free voltages, pose-major (`[j * n_coils + i]`, V).
    Voltages(Vec<f64>),
    /// The CRLB forms: nothing (every channel enters every pose's Fisher matrix, and the 5×5
    /// inversion, not the channels, is most of the cost).
    Nothing,
}

/// Evaluates one objective for many layouts of the same coil count, reusing the poses, the noise
/// and per-coil results (see the module documentation).
#[derive(Clone, Debug)]
pub struct ObjectiveEvaluator {
    objective: Objective,
    poses: Vec<Pose>,
    axes: Vec<DVec3>,
    n_coils: usize,
    /// The Monte-Carlo forms: noise per pose and channel, pose-major (V).
    noise_v: Vec<f64>,
    /// σ per channel, V.
    sigma_v: f64,
    options: SolverOptions,
    /// The seed and noise (for a 6-DOF sensor's solves, [`super::layout_objective6`]).
    seed: u64,
    noise: NoiseModel,
}

impl ObjectiveEvaluator {
    /// An evaluator of `objective` for layouts with `n_coils` coils; the Monte-Carlo forms add
    /// `noise` drawn from `seed` (pose j from stream j, channels in order, as
    /// [`NoiseModel::apply_indexed`]); the CRLB forms use its σ.
    pub fn new(objective: Objective, n_coils: usize, seed: u64, noise: NoiseModel) -> Self {
        let poses = objective.volume().poses;
        let axes = poses.iter().map(Pose::axis).collect();
        let noise_v = if objective.is_monte_carlo() {
            let mut v = vec![0.0; poses.len() * n_coils];
            if n_coils > 0 {
                for (j, row) in v.chunks_mut(n_coils).enumerate() {
                    noise.apply_indexed(row, seed, j as u64);
                }
            }
            v
        } else {
            Vec::new()
        };
        Self {
            objective,
            poses,
            axes,
            n_coils,
            noise_v,
            sigma_v: noise.sigma_v(),
            options: SolverOptions::for_noise_sigma(noise.sigma_v()),
            seed,
            noise,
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
        if self.is_sixdof(layout) {
            return Ok(ChannelCache::Nothing);
        }
        match self.objective {
            Objective::MaxVoltage => Ok(ChannelCache::AbsSums(
                (0..self.n_coils)
                    .map(|i| self.abs_sum(layout, i))
                    .collect::<Result<_, _>>()?,
            )),
            o if o.is_monte_carlo() => {
                let mut v = vec![0.0; self.poses.len() * self.n_coils];
                for i in 0..self.n_coils {
                    self.fill_column(layout, i, &mut v)?;
                }
                Ok(ChannelCache::Voltages(v))
            }
            _ => Ok(ChannelCache::Nothing),
        }
    }

    /// The objective of `layout` (F1 in 1/V, positions in m, axes in radians, combined
    /// dimensionless).
    pub fn value(&self, layout: &Layout) -> Result<f64, SimError> {
        let cache = self.cache(layout)?;
        self.value_from_cache(layout, &cache)
    }

    /// The objective of `layout` given its own per-coil results.
    pub fn value_from_cache(&self, layout: &Layout, cache: &ChannelCache) -> Result<f64, SimError> {
        if self.is_sixdof(layout) {
            return self.value6(layout);
        }
        match cache {
            ChannelCache::AbsSums(sums) => self.f1_from_sums(sums),
            ChannelCache::Voltages(v) => self.monte_carlo_from_voltages(layout, v),
            ChannelCache::Nothing => self.expected(layout),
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
        if self.is_sixdof(layout) {
            return self.value6(layout);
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
                self.monte_carlo_from_voltages(layout, &v)
            }
            ChannelCache::Nothing => self.expected(layout),
        }
    }

    /// Whether `layout` is evaluated with its 6-DOF sensor: every objective but F1 when the
    /// layout has `[[sensor.coil]]` tables ([`super::layout_objective6`]).
    fn is_sixdof(&self, layout: &Layout) -> bool {
        !layout.sensor_coils.is_empty() && self.objective != Objective::MaxVoltage
    }

    /// The objective with the 6-DOF sensor: its orientation terms include the roll.
    fn value6(&self, layout: &Layout) -> Result<f64, SimError> {
        let (position_m, orientation_rad) =
            super::layout_objective6::figures6(self.objective, layout, self.seed, self.noise)?;
        Ok(self.combine(position_m, orientation_rad))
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

    /// The RMS position error (m) and RMS axis angle error (rad) of the solves of the noisy
    /// measurements, combined as the objective asks.
    fn monte_carlo_from_voltages(&self, layout: &Layout, clean: &[f64]) -> Result<f64, SimError> {
        let model = ForwardModel::new(layout)?;
        let n = self.n_coils;
        let want_axis = self.objective != Objective::MinRmse;
        let squared: Vec<(f64, f64)> = (0..self.poses.len())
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
                let axis_sq = if want_axis {
                    angle_between(self.axes[j], report.pose.axis()).powi(2)
                } else {
                    0.0
                };
                // A failed solve never counts as a small error (its estimate is often its start,
                // the truth): it counts as at least FAILED_SOLVE_PENALTY_M and, for the axis, a
                // right angle (NaN included).
                Ok(if report.converged {
                    (e2, axis_sq)
                } else {
                    (
                        e2.max(FAILED_SOLVE_PENALTY_M * FAILED_SOLVE_PENALTY_M),
                        if want_axis {
                            axis_sq.max(std::f64::consts::FRAC_PI_2.powi(2))
                        } else {
                            0.0
                        },
                    )
                })
            })
            .collect::<Result<_, SimError>>()?;
        let count = squared.len() as f64;
        let position_m = (squared.iter().map(|s| s.0).sum::<f64>() / count).sqrt();
        let axis_rad = (squared.iter().map(|s| s.1).sum::<f64>() / count).sqrt();
        Ok(self.combine(position_m, axis_rad))
    }

    /// The objective's value from the RMS position (m) and axis (rad) figures.
    fn combine(&self, position_m: f64, axis_rad: f64) -> f64 {
        match self.objective {
            Objective::MinRmse | Objective::ExpectedRmse => position_m,
            Objective::MinAxisRmse | Objective::ExpectedAxis => axis_rad,
            Objective::MinCombined(w) | Objective::Combined(w) => {
                w.position * position_m * 1e3 + w.axis * axis_rad.to_degrees()
            }
            Objective::MaxVoltage => f64::NAN,
        }
    }

    /// The CRLB forms: `√(mean σ² tr P_pos)` (m) and `√(mean σ² tr P_axis)` (rad) over the poses
    /// ([`crlb_at`]), combined as the objective asks. Errors without noise (every bound is 0)
    /// and at a pose where the Fisher matrix is singular or on a coil centre.
    fn expected(&self, layout: &Layout) -> Result<f64, SimError> {
        if !(self.sigma_v > 0.0 && self.sigma_v.is_finite()) {
            return Err(SimError::invalid(
                "noise",
                format!(
                    "{} needs noise (σ > 0): without it every bound is 0",
                    self.objective
                ),
            ));
        }
        let model = ForwardModel::new(layout)?;
        let variances: Vec<(f64, f64)> = self
            .poses
            .par_iter()
            .enumerate()
            .map(|(j, p)| {
                crlb_at(&model, p, self.sigma_v)
                    .map(|b| (b.position_std_m.powi(2), b.axis_std_rad.powi(2)))
                    .ok_or_else(|| {
                        SimError::invalid(
                            format!("pose {}", j + 1),
                            "no Cramér–Rao bound (singular Fisher matrix or on a coil centre)",
                        )
                    })
            })
            .collect::<Result<_, SimError>>()?;
        let count = variances.len() as f64;
        let position_m = (variances.iter().map(|v| v.0).sum::<f64>() / count).sqrt();
        let axis_rad = (variances.iter().map(|v| v.1).sum::<f64>() / count).sqrt();
        Ok(self.combine(position_m, axis_rad))
    }
}
