//! The distortion experiment with a 6-DOF sensor (a layout with `[[sensor.coil]]` tables): as
//! [`super::distortion_experiment`], each pose measured with the metal and without (the same
//! noise draw, [`MeasurementSimulator::measure6`]: every sensor coil's channels at its world
//! position and axis) and solved from the true pose by the 6-DOF solver with the tracker's
//! undistorted model ([`solve6`]). Reported per pose: the position, rotation-angle and roll
//! errors with and without the metal, the fit residual `√F` over all `k = C·N` channels, the
//! quadrature magnitude `|q|` over them, and the flag, whose residual threshold has `k − 6`
//! degrees of freedom (6 pose unknowns; [`FlagThresholds::for_unknowns`]).

use super::distortion_experiment::{
    DistortionSetup, FlagThresholds, SweepPoint, impl_metal_pose, sweep_distance_with,
};
use crate::sim::distorter::Distorter;
use crate::sim::error::{Result, SimError};
use crate::sim::measurement_simulator::{Measured, MeasurementSimulator};
use crate::sim::pose6::{Pose6, Pose6Errors};
use crate::sim::pose6_solver::solve6;
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{Layout, NoiseModel};
use glam::DVec3;
use rayon::prelude::*;

/// One pose of the 6-DOF experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DistortionPose6 {
    /// The true pose.
    pub truth: Pose6,
    /// Errors of the solve with the metal.
    pub with_metal: Pose6Errors,
    /// Errors of the solve without.
    pub without_metal: Pose6Errors,
    /// Residual `√F` of the solve with the metal over all channels, V.
    pub residual_v: f64,
    /// `|q|` with the metal over all channels, V.
    pub quadrature_v: f64,
    /// The distortion flag.
    pub flagged: bool,
    /// Whether the solve with the metal converged.
    pub converged: bool,
}

impl_metal_pose!(DistortionPose6, rotation_rad);

/// The two measurements of a 6-DOF sensor (with and without metal) and the tracker's model.
pub struct DistortionSetup6 {
    base: DistortionSetup,
    coils: Vec<SensorCoilPlacement>,
    mean_axis: DVec3,
    /// The flag thresholds (`k = C·N` channels, 6 unknowns).
    pub thresholds: FlagThresholds,
}

impl DistortionSetup6 {
    /// `layout` (with its distorters and 6-DOF sensor) against the same layout without the
    /// distorters. Errors without distorters or without a valid 6-DOF sensor.
    pub fn new(layout: &Layout, noise: NoiseModel, seed: u64) -> Result<Self> {
        let coils = layout.sensor_coils.clone();
        let mean_axis =
            SensorCoilPlacement::sensor_mean_axis(&coils, "the 6-DOF distortion experiment")?;
        let base = DistortionSetup::new(layout, noise, seed)?;
        let k = base.with_metal.n_coils() * coils.len();
        let thresholds = FlagThresholds::for_unknowns(k, 6, base.with_metal.amplitude_sigma_v());
        Ok(Self {
            base,
            coils,
            mean_axis,
            thresholds,
        })
    }

    /// The measurement with the metal.
    pub fn simulator(&self) -> &MeasurementSimulator {
        &self.base.with_metal
    }

    /// The experiment at `truth`, noise stream `index`.
    pub fn run_pose(&self, truth: &Pose6, index: u64) -> Result<DistortionPose6> {
        let b = &self.base;
        let mut m = Measured::zeros(b.model.n_coils() * self.coils.len());
        b.without_metal
            .measure6(&self.coils, truth, index, &mut m)?;
        let clean = solve6(&b.model, &self.coils, &m.in_phase, truth, b.options)?;
        b.with_metal.measure6(&self.coils, truth, index, &mut m)?;
        let dist = solve6(&b.model, &self.coils, &m.in_phase, truth, b.options)?;
        let quadrature_v = m.quadrature_norm_v();
        Ok(DistortionPose6 {
            truth: *truth,
            with_metal: Pose6Errors::between(truth, &dist.pose, self.mean_axis),
            without_metal: Pose6Errors::between(truth, &clean.pose, self.mean_axis),
            residual_v: dist.residual_v,
            quadrature_v,
            flagged: self.thresholds.flags(dist.residual_v, quadrature_v),
            converged: dist.converged,
        })
    }

    /// Every pose of `poses` (stream = pose index), in parallel chunks; `progress(done, total)`
    /// after each, cancelling with [`SimError::Cancelled`] when it returns false.
    pub fn run_poses(
        &self,
        poses: &[Pose6],
        mut progress: impl FnMut(usize, usize) -> bool,
    ) -> Result<Vec<DistortionPose6>> {
        let n = poses.len();
        let mut out = Vec::with_capacity(n);
        for (c, chunk) in poses.chunks(128).enumerate() {
            let first = c * 128;
            let results: Vec<DistortionPose6> = chunk
                .par_iter()
                .enumerate()
                .map(|(k, p)| self.run_pose(p, (first + k) as u64))
                .collect::<Result<_>>()?;
            out.extend(results);
            if !progress(out.len(), n) {
                return Err(SimError::Cancelled);
            }
        }
        Ok(out)
    }
}

/// The error of a 6-DOF sensor at `sensor` against the sensor–metal distance, as
/// [`super::distortion_experiment::sweep_distance`]: the distorter placed from the sensor's
/// origin, noise stream 0 at every distance.
pub fn sweep_distance6(
    layout: &Layout,
    distorter: &Distorter,
    sensor: &Pose6,
    distances_m: &[f64],
    noise: NoiseModel,
    seed: u64,
) -> Result<Vec<SweepPoint<DistortionPose6>>> {
    sweep_distance_with(
        layout,
        distorter,
        sensor.position,
        distances_m,
        |l| DistortionSetup6::new(l, noise, seed),
        |setup| setup.run_pose(sensor, 0),
    )
}
