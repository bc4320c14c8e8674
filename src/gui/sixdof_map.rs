//! The live accuracy of a 6-DOF sensor (a layout with `[[sensor.coil]]` tables): the core's 6-DOF
//! sweep ([`crate::experiments::sixdof_accuracy`]) over the shown grid, each point's orientation
//! with the roll equal to its yaw ([`poses6_of`]), and the 6-DOF Cramér–Rao bounds
//! ([`crlb6_map`]). The worker computes it beside the one-coil sweep when the layout has a 6-DOF
//! sensor; the Monte-Carlo and CRLB maps, the summary and the per-pose export then show its
//! position, rotation-angle and roll errors. This file only runs the core and reads its records.

use super::state::{ErrorMeasure, MapMode};
use crate::experiments::crlb::{Crlb6Std, crlb6_map};
use crate::experiments::sixdof_accuracy::{
    Accuracy6Summary, Pose6Result, accuracy6_with_progress, poses6_of,
};
use crate::sim::measurement_simulator::MeasurementSimulator;
use crate::sim::{Layout, NoiseModel, SimError, TestVolume};

/// The 6-DOF accuracy of the shown grid.
#[derive(Clone, Debug)]
pub struct SixDofMap {
    /// One result per pose of the volume, in its order.
    pub poses: Vec<Pose6Result>,
    /// Their statistics.
    pub summary: Accuracy6Summary,
    /// The bounds per pose (`None` where singular) for the amplitude noise in use; `None` without
    /// noise, where every bound is 0.
    pub crlb: Option<Vec<Option<Crlb6Std>>>,
}

impl SixDofMap {
    /// The 6-DOF sweep of `layout` over `volume` with `noise` and `seed` (the layout's true
    /// system: distorters, chain), or `None` when its sensor is one coil. `progress(done,
    /// total)` after each chunk; false cancels with [`SimError::Cancelled`].
    pub fn compute(
        layout: &Layout,
        volume: &TestVolume,
        noise: NoiseModel,
        seed: u64,
        progress: impl FnMut(usize, usize) -> bool,
    ) -> Result<Option<Self>, SimError> {
        if layout.sensor_coils.is_empty() {
            return Ok(None);
        }
        let sim = MeasurementSimulator::new(layout, noise, seed)?;
        let poses6 = poses6_of(volume);
        let poses = accuracy6_with_progress(layout, &sim, &poses6, progress)?;
        // The bound of the amplitude noise in use: the AWGN's, or a chain's white-noise one.
        let crlb = match sim.noise_dbw() {
            Some(db) => Some(crlb6_map(layout, &poses6, NoiseModel::Dbw(db))?),
            None => None,
        };
        Ok(Some(Self {
            summary: Accuracy6Summary::of(&poses),
            poses,
            crlb,
        }))
    }

    /// The value of pose `i` for `measure` (a 6-DOF one: position, rotation or roll) in `mode`
    /// (Monte-Carlo or CRLB), display units; NaN where there is none.
    pub fn value(&self, measure: ErrorMeasure, mode: MapMode, i: usize) -> f64 {
        match mode {
            MapMode::Crlb => match self.crlb.as_ref().and_then(|c| c.get(i).copied().flatten()) {
                Some(b) => match measure {
                    ErrorMeasure::Position => b.position_std_m * 1e3,
                    ErrorMeasure::Rotation => b.rotation_std_rad.to_degrees(),
                    ErrorMeasure::Roll => b.roll_std_rad.to_degrees(),
                    _ => f64::NAN,
                },
                None => f64::NAN,
            },
            _ => self.poses.get(i).map_or(f64::NAN, |p| match measure {
                ErrorMeasure::Position => p.errors.position_m * 1e3,
                ErrorMeasure::Rotation => p.errors.rotation_rad.to_degrees(),
                ErrorMeasure::Roll => p.errors.roll_rad.abs().to_degrees(),
                _ => f64::NAN,
            }),
        }
    }

    /// The hover line of pose `i`: its 6-DOF errors and whether the solve converged.
    pub fn hover_line(&self, i: usize) -> Option<String> {
        let p = self.poses.get(i)?;
        Some(format!(
            "6-DOF sensor: position error {:.3} mm, rotation {:.3}°, roll {:.3}°{}",
            p.errors.position_m * 1e3,
            p.errors.rotation_rad.to_degrees(),
            p.errors.roll_rad.to_degrees(),
            if p.solve.converged {
                ""
            } else {
                " (solve failed)"
            }
        ))
    }
}
