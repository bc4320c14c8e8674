//! The map mode *distortion*: per grid point, the error of the solve with the layout's metal
//! minus the error of the solve without it (same noise draw), and the core's distortion flag
//! (fit residual or quadrature above its noise threshold), from the core's distortion experiment
//! ([`crate::experiments::distortion_experiment`]). The worker computes it beside the sweep when
//! the layout has distorters; this file only reads the per-pose records.

use super::document::ErrorMeasure;
use super::worker::AccuracyResult;
use crate::experiments::distortion_experiment::{
    Detection, DistortionPose, DistortionSetup, FlagThresholds, MetalPose,
};
use crate::experiments::distortion_experiment6::{DistortionPose6, DistortionSetup6};
use crate::sim::error_metrics::PoseErrors;
use crate::sim::pose6::Pose6Errors;
use crate::sim::{Layout, NoiseModel, SimError, TestVolume};

/// The per-pose records of the experiment: of a one-coil sensor, or of a 6-DOF one (the core's
/// [`DistortionSetup6`], each grid point's roll equal to its yaw as in the 6-DOF sweep).
#[derive(Clone, Debug)]
pub enum DistortionRecords {
    /// A one-coil (5-DOF) sensor.
    OneCoil(Vec<DistortionPose>),
    /// A 6-DOF sensor.
    SixDof(Vec<DistortionPose6>),
}

/// The distortion experiment over the shown grid.
#[derive(Clone, Debug)]
pub struct DistortionMap {
    /// One record per pose of the volume, in its order.
    pub records: DistortionRecords,
    /// Recall and false alarms of the flag (the core's [`Detection`]).
    pub detection: Detection,
    /// The thresholds the flag used.
    pub thresholds: FlagThresholds,
}

impl DistortionMap {
    /// The experiment on every pose of `volume` (stream = pose index, as the sweep's noise), of
    /// the layout's 6-DOF sensor where it has one, or `None` when `layout` has no distorters.
    /// `progress(done, total)` after each chunk; false cancels with [`SimError::Cancelled`].
    pub fn compute(
        layout: &Layout,
        volume: &TestVolume,
        noise: NoiseModel,
        seed: u64,
        progress: impl FnMut(usize, usize) -> bool,
    ) -> Result<Option<Self>, SimError> {
        if layout.distorters.is_empty() {
            return Ok(None);
        }
        if !layout.sensor_coils.is_empty() {
            let setup = DistortionSetup6::new(layout, noise, seed)?;
            let poses = setup.run_poses(
                &crate::experiments::sixdof_accuracy::poses6_of(volume),
                progress,
            )?;
            return Ok(Some(Self {
                detection: Detection::of(&poses),
                thresholds: setup.thresholds,
                records: DistortionRecords::SixDof(poses),
            }));
        }
        let setup = DistortionSetup::new(layout, noise, seed)?;
        let poses = setup.run_volume(volume, progress)?;
        Ok(Some(Self {
            detection: Detection::of(&poses),
            thresholds: setup.thresholds,
            records: DistortionRecords::OneCoil(poses),
        }))
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        match &self.records {
            DistortionRecords::OneCoil(p) => p.len(),
            DistortionRecords::SixDof(p) => p.len(),
        }
    }

    /// True without poses.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether the records are a 6-DOF sensor's.
    pub fn is_six_dof(&self) -> bool {
        matches!(self.records, DistortionRecords::SixDof(_))
    }

    /// Pose `i` as the detection figures read it.
    fn pose(&self, i: usize) -> Option<&dyn MetalPose> {
        match &self.records {
            DistortionRecords::OneCoil(p) => p.get(i).map(|p| p as &dyn MetalPose),
            DistortionRecords::SixDof(p) => p.get(i).map(|p| p as &dyn MetalPose),
        }
    }

    /// Indices of the flagged poses.
    pub fn flagged(&self) -> Vec<usize> {
        (0..self.len())
            .filter(|&i| self.pose(i).is_some_and(|p| p.flagged()))
            .collect()
    }
}

/// `measure` of the one-coil errors `e` in display units (mm or degrees).
fn measure_of(e: &PoseErrors, measure: ErrorMeasure) -> f64 {
    match measure {
        ErrorMeasure::Position => e.position_m * 1e3,
        ErrorMeasure::AxisAngle => e.axis_rad.to_degrees(),
        ErrorMeasure::PhiThetaSum => e.orientation_rad.to_degrees(),
        // A one-coil map: the 6-DOF measures stand for their 5-DOF counterparts
        // (`accuracy_view::shown_measure`), so they never reach it.
        ErrorMeasure::Rotation | ErrorMeasure::Roll => f64::NAN,
    }
}

/// `measure` of the 6-DOF errors `e` in display units (mm or degrees).
fn measure6_of(e: &Pose6Errors, measure: ErrorMeasure) -> f64 {
    match measure {
        ErrorMeasure::Position => e.position_m * 1e3,
        ErrorMeasure::Rotation => e.rotation_rad.to_degrees(),
        ErrorMeasure::Roll => e.roll_rad.abs().to_degrees(),
        // The 5-DOF measures stand for the 6-DOF ones on this map (`shown_measure`).
        ErrorMeasure::AxisAngle | ErrorMeasure::PhiThetaSum => f64::NAN,
    }
}

/// Error with the metal minus error without at pose `i`, display units (also where the solve
/// with the metal did not converge: its error is what the tracker would report, as in the
/// Monte-Carlo map); NaN without a distortion map (no distorters).
pub fn distortion_value(result: &AccuracyResult, measure: ErrorMeasure, i: usize) -> f64 {
    match result.distortion.as_ref().map(|m| &m.records) {
        Some(DistortionRecords::OneCoil(p)) => p.get(i).map_or(f64::NAN, |p| {
            measure_of(&p.with_metal, measure) - measure_of(&p.without_metal, measure)
        }),
        Some(DistortionRecords::SixDof(p)) => p.get(i).map_or(f64::NAN, |p| {
            measure6_of(&p.with_metal, measure) - measure6_of(&p.without_metal, measure)
        }),
        None => f64::NAN,
    }
}

/// The hover line of pose `i`: errors with and without the metal, residual, quadrature, flag.
pub fn distortion_hover_line(result: &AccuracyResult, i: usize) -> Option<String> {
    let m = result.distortion.as_ref()?;
    let p = m.pose(i)?;
    let (with, without) = p.position_errors_m();
    Some(format!(
        "metal: position error {:.3} mm (without {:.3} mm){}, residual {:.3} µV, quadrature {:.3} µV{}",
        with * 1e3,
        without * 1e3,
        if p.converged() { "" } else { " (solve failed)" },
        p.residual_v() * 1e6,
        p.quadrature_v() * 1e6,
        if p.flagged() {
            format!(
                " — FLAGGED (threshold {:.3} / {:.3} µV)",
                m.thresholds.residual_v * 1e6,
                m.thresholds.quadrature_v * 1e6
            )
        } else {
            String::new()
        }
    ))
}

/// One line of the detection figures for the map's caption.
pub fn detection_line(m: &DistortionMap) -> String {
    let d = &m.detection;
    let pct = |r: Option<f64>| r.map_or("—".into(), |r| format!("{:.0} %", 100.0 * r));
    format!(
        "{} of {} poses flagged; errors > 1 mm: {} ({} flagged, recall {}); false alarms {}",
        d.flagged,
        m.len(),
        d.over_1mm,
        d.over_1mm_flagged,
        pct(d.recall),
        d.false_alarms
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::presets::preset;
    use crate::sim::test_volume::GridSpec;

    fn small_volume() -> TestVolume {
        let g = GridSpec::from_ranges([-100.0, -100.0, 150.0], [100.0, 100.0, 250.0], [100.0; 3])
            .unwrap();
        TestVolume::grid_with_sweep("small", g)
    }

    #[test]
    fn no_distorters_no_map_and_the_values_are_the_cores_differences() {
        let l = preset("b").unwrap();
        let v = small_volume();
        let none = DistortionMap::compute(&l, &v, NoiseModel::None, 1, |_, _| true).unwrap();
        assert!(none.is_none());
        let mut l = preset("b").unwrap();
        l.distorters
            .push(super::super::distorter_panel::new_sphere(&l));
        let map = DistortionMap::compute(&l, &v, NoiseModel::Dbw(-100.0), 3, |_, _| true)
            .unwrap()
            .unwrap();
        assert_eq!(map.len(), v.len());
        let DistortionRecords::OneCoil(poses) = &map.records else {
            panic!("a one-coil sensor's records");
        };
        // Independent truth: the core's experiment at one pose, run directly.
        let setup = DistortionSetup::new(&l, NoiseModel::Dbw(-100.0), 3).unwrap();
        let j = 5;
        let direct = setup.run_pose(&v.poses[j], j as u64).unwrap();
        assert_eq!(poses[j], direct);
        assert_eq!(
            map.flagged().len(),
            poses.iter().filter(|p| p.flagged).count()
        );
        assert_eq!(map.detection, Detection::of(poses));
        // A 6-DOF sensor: the core's 6-DOF experiment, each point's roll equal to its yaw, and
        // its errors on the map.
        l.sensor_coils = super::super::sensor_panel::default_six_dof_coils();
        let map6 = DistortionMap::compute(&l, &v, NoiseModel::Dbw(-100.0), 3, |_, _| true)
            .unwrap()
            .unwrap();
        let DistortionRecords::SixDof(poses6) = &map6.records else {
            panic!("a 6-DOF sensor's records");
        };
        let setup6 = DistortionSetup6::new(&l, NoiseModel::Dbw(-100.0), 3).unwrap();
        let truth6 = crate::experiments::sixdof_accuracy::poses6_of(&v);
        assert_eq!(poses6[j], setup6.run_pose(&truth6[j], j as u64).unwrap());
        assert_eq!(map6.detection, Detection::of(poses6));
        // Cancelling stops it.
        let r = DistortionMap::compute(&l, &v, NoiseModel::None, 1, |_, _| false);
        assert!(matches!(r, Err(SimError::Cancelled)));
    }
}
