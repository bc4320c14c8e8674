//! The distortion experiment: the accuracy of a layout with metal against the same layout
//! without, per pose, and whether the tracker could tell (docs/MODEL.md "Beyond the paper", issue 8).
//!
//! At every pose the measurement with the distorters and the one without draw the same noise
//! (same seed and stream), and each is solved from the true pose with the retries of docs/MODEL.md "Pose solving", with the tracker's undistorted model. Reported per pose: the position error with and
//! without the metal, the fit residual `√F` (eq. 4) of the distorted solve, the quadrature
//! magnitude `|q| = √(Σ q_i²)` and a distortion flag.
//!
//! **Flag.** A pose is flagged when its residual or its quadrature exceeds what noise alone gives
//! with probability 10⁻³: with white noise σ per amplitude, `F/σ² ~ χ²_{k−5}` (k channels, 5 pose
//! unknowns) and `|q|²/σ² ~ χ²_k`, so the thresholds are `σ √χ²_{k−5}(0.999)` and
//! `σ √χ²_k(0.999)` (quantiles by the Wilson–Hilferty approximation, within 2 % of the exact
//! ones for ν ≥ 3), never below 1 nV (the noise-free case). A clean pose is thus flagged with
//! probability about 0.2 %. **Recall** is the share of poses with error > 1 mm that are flagged;
//! **false alarms** the flagged poses with error ≤ 1 mm. Where noise alone gives errors over
//! 1 mm (preset b at −100 dBW: 40 % of the poses), the recall of the errors the metal *raised*
//! by over 1 mm is reported beside.

use crate::sim::distorter::Distorter;
use crate::sim::error::{Result, SimError};
use crate::sim::error_metrics::{PoseErrors, Stats};
use crate::sim::measurement_simulator::{Measured, MeasurementSimulator};
use crate::sim::pose_solver::{SolverOptions, solve_with_retries};
use crate::sim::{ForwardModel, Layout, NoiseModel, Pose, TestVolume};
use glam::DVec3;
use rayon::prelude::*;

/// Errors above this (m) count as a distortion to detect.
pub const DETECTION_ERROR_M: f64 = 1e-3;
/// The smallest flag threshold (V), for noise-free runs.
pub const MIN_THRESHOLD_V: f64 = 1e-9;
/// The false-alarm probability of each test under noise alone.
pub const FLAG_PROBABILITY: f64 = 1e-3;

/// The `1 − p` quantile of χ²_ν, Wilson–Hilferty: `ν (1 − 2/(9ν) + z √(2/(9ν)))³`; 0 for ν = 0.
pub fn chi2_quantile(nu: usize, p_upper: f64) -> f64 {
    if nu == 0 {
        return 0.0;
    }
    let z = normal_upper_quantile(p_upper);
    let v = nu as f64;
    let a = 2.0 / (9.0 * v);
    v * (1.0 - a + z * a.sqrt()).powi(3)
}

/// The upper `p` quantile of the standard normal (Acklam's rational approximation of the
/// inverse, relative error below 1.2·10⁻⁹).
fn normal_upper_quantile(p: f64) -> f64 {
    // Lower-tail quantile of 1 − p.
    let q = 1.0 - p;
    let a = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    let b = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    let c = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    let d = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |r: f64| {
        (((((c[0] * r + c[1]) * r + c[2]) * r + c[3]) * r + c[4]) * r + c[5])
            / ((((d[0] * r + d[1]) * r + d[2]) * r + d[3]) * r + 1.0)
    };
    if q > 0.97575 {
        -tail((-2.0 * (1.0 - q).ln()).sqrt())
    } else if q < 0.02425 {
        tail((-2.0 * q.ln()).sqrt())
    } else {
        let x = q - 0.5;
        let r = x * x;
        (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * x
            / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
    }
}

/// The flag thresholds of the module documentation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlagThresholds {
    /// On the residual `√F`, V.
    pub residual_v: f64,
    /// On the quadrature magnitude, V.
    pub quadrature_v: f64,
}

impl FlagThresholds {
    /// The thresholds for `k` channels with white noise `sigma_v` per amplitude and the 5
    /// unknowns of a 5-DOF pose.
    pub fn for_noise(k: usize, sigma_v: f64) -> Self {
        Self::for_unknowns(k, 5, sigma_v)
    }

    /// The thresholds for `k` channels, white noise `sigma_v` per amplitude and `unknowns` pose
    /// unknowns (6 for a 6-DOF sensor): `F/σ² ~ χ²_{k−unknowns}`, `|q|²/σ² ~ χ²_k`.
    pub fn for_unknowns(k: usize, unknowns: usize, sigma_v: f64) -> Self {
        let t =
            |nu: usize| (sigma_v * chi2_quantile(nu, FLAG_PROBABILITY).sqrt()).max(MIN_THRESHOLD_V);
        Self {
            residual_v: t(k.saturating_sub(unknowns)),
            quadrature_v: t(k),
        }
    }

    /// Whether a solve with this residual and quadrature is flagged.
    pub fn flags(&self, residual_v: f64, quadrature_v: f64) -> bool {
        residual_v > self.residual_v || quadrature_v > self.quadrature_v
    }
}

/// One pose of the experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DistortionPose {
    /// The true pose.
    pub truth: Pose,
    /// Errors of the solve with the metal.
    pub with_metal: PoseErrors,
    /// Errors of the solve without.
    pub without_metal: PoseErrors,
    /// Residual `√F` of the solve with the metal, V.
    pub residual_v: f64,
    /// `|q|` with the metal, V.
    pub quadrature_v: f64,
    /// The distortion flag.
    pub flagged: bool,
    /// Whether the solve with the metal converged.
    pub converged: bool,
}

/// What the detection figures, the summaries and the distance sweep read of one pose of the
/// experiment, 5-DOF ([`DistortionPose`]) or 6-DOF
/// ([`super::distortion_experiment6::DistortionPose6`]).
pub trait MetalPose {
    /// The position errors (m) with the metal and without.
    fn position_errors_m(&self) -> (f64, f64);
    /// The orientation error with the metal (rad): the axis angle of a 5-DOF sensor, the
    /// rotation angle of a 6-DOF one.
    fn orientation_error_rad(&self) -> f64;
    /// Residual `√F` of the solve with the metal, V.
    fn residual_v(&self) -> f64;
    /// `|q|` with the metal, V.
    fn quadrature_v(&self) -> f64;
    /// The distortion flag.
    fn flagged(&self) -> bool;
    /// Whether the solve with the metal converged.
    fn converged(&self) -> bool;
}

/// [`MetalPose`] for a pose record with the fields of [`DistortionPose`] (`with_metal`,
/// `without_metal`, `residual_v`, `quadrature_v`, `flagged`, `converged`), its orientation error
/// the `with_metal` field named `$orientation`.
macro_rules! impl_metal_pose {
    ($record:ty, $orientation:ident) => {
        impl $crate::experiments::distortion_experiment::MetalPose for $record {
            fn position_errors_m(&self) -> (f64, f64) {
                (self.with_metal.position_m, self.without_metal.position_m)
            }
            fn orientation_error_rad(&self) -> f64 {
                self.with_metal.$orientation
            }
            fn residual_v(&self) -> f64 {
                self.residual_v
            }
            fn quadrature_v(&self) -> f64 {
                self.quadrature_v
            }
            fn flagged(&self) -> bool {
                self.flagged
            }
            fn converged(&self) -> bool {
                self.converged
            }
        }
    };
}
pub(super) use impl_metal_pose;

impl_metal_pose!(DistortionPose, axis_rad);

/// Detection figures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Detection {
    /// Poses with error > 1 mm.
    pub over_1mm: usize,
    /// Of those, flagged.
    pub over_1mm_flagged: usize,
    /// `over_1mm_flagged / over_1mm`; `None` when no pose is over 1 mm.
    pub recall: Option<f64>,
    /// Flagged poses with error ≤ 1 mm.
    pub false_alarms: usize,
    /// All flagged poses.
    pub flagged: usize,
    /// Poses whose error the metal raised by more than 1 mm (with minus without): the errors
    /// the metal caused, where noise alone already gives errors over 1 mm.
    pub raised_over_1mm: usize,
    /// Of those, flagged.
    pub raised_flagged: usize,
    /// `raised_flagged / raised_over_1mm`; `None` when there are none.
    pub raised_recall: Option<f64>,
}

impl Detection {
    /// The figures of `poses`.
    pub fn of<P: MetalPose>(poses: &[P]) -> Self {
        let over: Vec<_> = poses
            .iter()
            .filter(|p| p.position_errors_m().0 > DETECTION_ERROR_M)
            .collect();
        let over_flagged = over.iter().filter(|p| p.flagged()).count();
        let flagged = poses.iter().filter(|p| p.flagged()).count();
        let raised: Vec<_> = poses
            .iter()
            .filter(|p| {
                let (with, without) = p.position_errors_m();
                with - without > DETECTION_ERROR_M
            })
            .collect();
        let raised_flagged = raised.iter().filter(|p| p.flagged()).count();
        Self {
            raised_over_1mm: raised.len(),
            raised_flagged,
            raised_recall: (!raised.is_empty())
                .then(|| raised_flagged as f64 / raised.len() as f64),
            over_1mm: over.len(),
            over_1mm_flagged: over_flagged,
            recall: (!over.is_empty()).then(|| over_flagged as f64 / over.len() as f64),
            false_alarms: flagged - over_flagged,
            flagged,
        }
    }
}

/// The two measurements (with and without metal) and the tracker's model.
pub struct DistortionSetup {
    pub(super) with_metal: MeasurementSimulator,
    pub(super) without_metal: MeasurementSimulator,
    pub(super) model: ForwardModel,
    pub(super) options: SolverOptions,
    /// The flag thresholds.
    pub thresholds: FlagThresholds,
}

impl DistortionSetup {
    /// `layout` (with its distorters) against the same layout without them.
    pub fn new(layout: &Layout, noise: NoiseModel, seed: u64) -> Result<Self> {
        if layout.distorters.is_empty() {
            return Err(SimError::invalid(
                "distorter",
                "the layout has no distorters: give --distorter FILE, --sphere or --plane",
            ));
        }
        let mut clean = layout.clone();
        clean.distorters.clear();
        let with_metal = MeasurementSimulator::new(layout, noise, seed)?;
        let without_metal = MeasurementSimulator::new(&clean, noise, seed)?;
        let sigma = with_metal.amplitude_sigma_v();
        Ok(Self {
            options: SolverOptions::for_noise_sigma(with_metal.solver_sigma_v()),
            thresholds: FlagThresholds::for_noise(layout.coils.len(), sigma),
            model: ForwardModel::new(&clean)?,
            with_metal,
            without_metal,
        })
    }

    /// The measurement with the metal.
    pub fn simulator(&self) -> &MeasurementSimulator {
        &self.with_metal
    }

    /// The experiment at `truth`, noise stream `index`.
    pub fn run_pose(&self, truth: &Pose, index: u64) -> Result<DistortionPose> {
        let n = self.model.n_coils();
        let mut m = Measured::zeros(n);
        self.without_metal.measure(truth, index, &mut m)?;
        let clean = solve_with_retries(&self.model, &m.in_phase, truth, self.options)?;
        self.with_metal.measure(truth, index, &mut m)?;
        let dist = solve_with_retries(&self.model, &m.in_phase, truth, self.options)?;
        let quadrature_v = m.quadrature_norm_v();
        Ok(DistortionPose {
            truth: truth.normalized(),
            with_metal: PoseErrors::between(truth, &dist.pose),
            without_metal: PoseErrors::between(truth, &clean.pose),
            residual_v: dist.residual_v,
            quadrature_v,
            flagged: self.thresholds.flags(dist.residual_v, quadrature_v),
            converged: dist.converged,
        })
    }

    /// Every pose of `volume` (stream = pose index), in parallel chunks; `progress(done, total)`
    /// after each, cancelling with [`SimError::Cancelled`] when it returns false.
    pub fn run_volume(
        &self,
        volume: &TestVolume,
        mut progress: impl FnMut(usize, usize) -> bool,
    ) -> Result<Vec<DistortionPose>> {
        let n = volume.len();
        let mut out = Vec::with_capacity(n);
        let mut start = 0;
        while start < n {
            let end = (start + 128).min(n);
            let chunk: Vec<DistortionPose> = (start..end)
                .into_par_iter()
                .map(|j| self.run_pose(&volume.poses[j], j as u64))
                .collect::<Result<_>>()?;
            out.extend(chunk);
            start = end;
            if !progress(start, n) {
                return Err(SimError::Cancelled);
            }
        }
        Ok(out)
    }
}

/// Position error statistics (mm) with and without the metal.
pub fn error_stats_mm<P: MetalPose>(poses: &[P]) -> (Stats, Stats) {
    let w: Vec<f64> = poses
        .iter()
        .map(|p| p.position_errors_m().0 * 1e3)
        .collect();
    let wo: Vec<f64> = poses
        .iter()
        .map(|p| p.position_errors_m().1 * 1e3)
        .collect();
    (Stats::of(&w), Stats::of(&wo))
}

/// One point of the distance sweep (of a 5-DOF sensor by default, `P` =
/// [`super::distortion_experiment6::DistortionPose6`] for a 6-DOF one).
#[derive(Clone, Debug, PartialEq)]
pub struct SweepPoint<P = DistortionPose> {
    /// Distance from the sensor to the metal's surface, m.
    pub distance_m: f64,
    /// The pose result there, or why the distance was skipped (the metal overlapping a coil).
    pub result: std::result::Result<P, String>,
}

/// The distances of `--sweep-distance`, m: 5 mm to 300 mm.
pub const SWEEP_DISTANCES_M: [f64; 12] = [
    0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.075, 0.1, 0.15, 0.2, 0.25, 0.3,
];

/// `distorter` moved so that its surface is `d` from the sensor position: a sphere along the
/// direction from the sensor to its given centre (+y if they coincide), a plane along its normal.
pub fn placed_at(distorter: &Distorter, sensor: DVec3, d: f64) -> Distorter {
    match distorter {
        Distorter::Sphere(s) => {
            let u = (s.centre - sensor).try_normalize().unwrap_or(DVec3::Y);
            let mut s = s.clone();
            s.centre = sensor + u * (s.radius_m + d);
            Distorter::Sphere(s)
        }
        Distorter::Plane(p) => {
            let mut p = p.clone();
            p.point = sensor - p.normal * d;
            Distorter::Plane(p)
        }
    }
}

/// The error against the sensor–metal distance (Hummel et al. 2005): `distorter` placed by
/// [`placed_at`] at each distance, alone in `layout` (whose own distorters are dropped), the
/// sensor at `sensor`. Each distance solves one measurement with noise stream 0 — the same
/// noise draw at every distance, so the curve shows the metal's effect alone. A distance where
/// the metal would overlap a coil is skipped with the reason.
pub fn sweep_distance(
    layout: &Layout,
    distorter: &Distorter,
    sensor: &Pose,
    distances_m: &[f64],
    noise: NoiseModel,
    seed: u64,
) -> Result<Vec<SweepPoint>> {
    sweep_distance_with(
        layout,
        distorter,
        sensor.position,
        distances_m,
        |l| DistortionSetup::new(l, noise, seed),
        |setup| setup.run_pose(sensor, 0),
    )
}

/// [`sweep_distance`] for any sensor at `sensor_position`: `setup(layout)` sets the experiment
/// up for the layout with the placed distorter (its invalid-value errors skip the distance), and
/// `run` runs the sensor's pose there (stream 0).
pub(super) fn sweep_distance_with<S, P>(
    layout: &Layout,
    distorter: &Distorter,
    sensor_position: DVec3,
    distances_m: &[f64],
    setup: impl Fn(&Layout) -> Result<S>,
    run: impl Fn(&S) -> Result<P>,
) -> Result<Vec<SweepPoint<P>>> {
    let mut out = Vec::with_capacity(distances_m.len());
    for &d in distances_m {
        let mut l = layout.clone();
        l.distorters = vec![placed_at(distorter, sensor_position, d)];
        let result = match setup(&l) {
            Ok(s) => Ok(run(&s)?),
            Err(SimError::InvalidValue { field, reason }) => Err(format!("{field}: {reason}")),
            Err(e @ SimError::InvalidDistorterValue { .. }) => Err(e.to_string()),
            Err(e) => return Err(e),
        };
        out.push(SweepPoint {
            distance_m: d,
            result,
        });
    }
    Ok(out)
}
