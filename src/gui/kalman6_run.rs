//! The Kalman experiment of a 6-DOF sensor (a layout with `[[sensor.coil]]` tables) as a long run
//! of the workbench: a thin adapter over the core's step-wise [`Kalman6Experiment`] (the CLI's
//! `experiment kalman` on a 6-DOF layout: the error-state filter on SO(3) and its RTS smoother).
//! The Kalman tab's traces show the sensor's position and the direction (φ, θ) of its mean coil
//! axis, the one-coil view of its rotation; its error plot the 6-DOF errors over time (position,
//! rotation angle, signed roll); the figures are the 6-DOF RMS errors.

use super::run_events::{ExperimentRun, KalmanPoint, RunOutcome, StepData, StepUpdate};
use crate::experiments::kalman6_experiment::{
    Kalman6Config, Kalman6Experiment, Kalman6Result, Rms6Errors, Trajectory6,
};
use crate::sim::direction::angles_from_axis;
use crate::sim::pose6::Pose6;
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{Layout, NoiseModel, Pose};
use glam::DVec3;

/// The 6-DOF experiment in progress.
pub struct Kalman6Run {
    experiment: Option<Kalman6Experiment>,
    /// The sensor's mean coil axis in its own frame.
    mean_axis: DVec3,
    samples: usize,
}

impl Kalman6Run {
    /// The experiment on `layout`'s 6-DOF sensor with `noise`, `seed` and the filter `config`.
    pub fn new(
        layout: &Layout,
        noise: NoiseModel,
        seed: u64,
        config: Kalman6Config,
    ) -> Result<Self, String> {
        let mean_axis = SensorCoilPlacement::sensor_mean_axis(
            &layout.sensor_coils,
            "the 6-DOF Kalman experiment",
        )
        .map_err(|e| e.to_string())?;
        // The paper's track sampled every `config.dt_s` (the tab's rate).
        let trajectory = Trajectory6::paper_every(config.dt_s)
            .ok_or_else(|| format!("{} s is not a sample interval", config.dt_s))?;
        let experiment =
            Kalman6Experiment::with_trajectory(layout, noise, seed, config, trajectory)
                .map_err(|e| e.to_string())?;
        let samples = experiment.trajectory().base.samples.max(1);
        Ok(Self {
            experiment: Some(experiment),
            mean_axis,
            samples,
        })
    }
}

/// The one-coil view of a 6-DOF pose: its position and the direction of the sensor's mean coil
/// axis `R ā` (the traces of the Kalman tab and the 3D view's paths).
pub fn mean_axis_pose(pose: &Pose6, mean_axis: DVec3) -> Pose {
    let (phi, theta) = angles_from_axis(pose.rotation * mean_axis).unwrap_or((0.0, 0.0));
    Pose::new(pose.position, phi, theta)
}

impl ExperimentRun for Kalman6Run {
    fn step(&mut self) -> Result<StepUpdate, String> {
        let e = self
            .experiment
            .as_mut()
            .ok_or("the Kalman run has finished")?;
        let s = *e.step().map_err(|err| err.to_string())?;
        let p = KalmanPoint {
            t_s: s.t_s,
            truth: mean_axis_pose(&s.truth, self.mean_axis),
            raw: mean_axis_pose(&s.raw, self.mean_axis),
            filtered: mean_axis_pose(&s.filtered, self.mean_axis),
            raw_error_mm: s.raw_errors.position_m * 1e3,
            filtered_error_mm: s.filtered_errors.position_m * 1e3,
            errors6: Some([s.raw_errors, s.filtered_errors]),
            truth_rotation: Some(s.truth.rotation),
        };
        let done = e.samples().len();
        Ok(StepUpdate {
            fraction: Some(done as f32 / self.samples as f32),
            text: format!(
                "sample {done} of {}: raw error {:.2} mm, {:.2}°; filtered {:.2} mm, {:.2}°",
                self.samples,
                p.raw_error_mm,
                s.raw_errors.rotation_rad.to_degrees(),
                p.filtered_error_mm,
                s.filtered_errors.rotation_rad.to_degrees()
            ),
            data: StepData::Kalman(p),
            ghost: None,
            target: None,
        })
    }

    fn is_finished(&self) -> bool {
        self.experiment
            .as_ref()
            .is_none_or(Kalman6Experiment::is_finished)
    }

    fn finish(&mut self) -> Result<RunOutcome, String> {
        let e = self
            .experiment
            .take()
            .ok_or("the Kalman run has finished")?;
        let c = *e.config();
        let r = e.finish();
        Ok(RunOutcome {
            text: format!(
                "6-DOF sensor, {} samples: position RMS raw {:.2} mm, filtered {:.2} mm, smoothed \
                 {:.2} mm; rotation RMS raw {:.2}°, filtered {:.2}°, smoothed {:.2}° (process \
                 noise {} mm/s², {} °/s²)",
                r.samples.len(),
                r.raw.position_rms_mm,
                r.filtered.position_rms_mm,
                r.smoothed.position_rms_mm,
                r.raw.rotation_rms_deg,
                r.filtered.rotation_rms_deg,
                r.smoothed.rotation_rms_deg,
                crate::figures::accuracy_figures::short(c.process_accel_std.position_m_s2 * 1e3),
                crate::figures::accuracy_figures::short(
                    c.process_accel_std.angle_rad_s2.to_degrees()
                )
            ),
            layout: None,
            figures: figure_rows(&r),
            kalman: None,
            kalman6: Some(Box::new(r)),
            protocol: None,
        })
    }
}

/// The figures of a finished 6-DOF run: the RMS position, rotation-angle and roll errors of the
/// raw solves, the filter and the smoother, and the failed solves.
pub fn figure_rows(r: &Kalman6Result) -> Vec<(String, String)> {
    let f4 = |v: f64| format!("{v:.4}");
    let mut rows = Vec::new();
    for (what, unit, pick) in [
        (
            "position",
            "mm",
            (|e: &Rms6Errors| e.position_rms_mm) as fn(&Rms6Errors) -> f64,
        ),
        ("rotation", "°", |e| e.rotation_rms_deg),
        ("roll", "°", |e| e.roll_rms_deg),
    ] {
        for (name, e) in [
            ("raw", &r.raw),
            ("filtered", &r.filtered),
            ("smoothed", &r.smoothed),
        ] {
            rows.push((format!("{name} {what} RMS ({unit})"), f4(pick(e))));
        }
    }
    rows.push(("failed raw solves".into(), r.failed_solves.to_string()));
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::kalman6_experiment::Kalman6Experiment;
    use crate::sim::presets::preset;

    /// Driven to its end through the worker's interface, the run gives the core's experiment
    /// run directly: the same result, its figures, and the traces of each sample's mean axis.
    #[test]
    fn the_run_is_the_cores_6dof_kalman_experiment() {
        let mut layout = preset("b").unwrap();
        layout.sensor_coils = super::super::sensor_panel::default_six_dof_coils();
        let noise = NoiseModel::Dbw(-100.0);
        let config = Kalman6Config::default();
        let mut run = Kalman6Run::new(&layout, noise, 3, config).unwrap();
        let mut points = Vec::new();
        while !run.is_finished() {
            match run.step().unwrap().data {
                StepData::Kalman(p) => points.push(p),
                other => panic!("{other:?}"),
            }
        }
        let outcome = run.finish().unwrap();
        let direct = Kalman6Experiment::new(&layout, noise, 3, config)
            .unwrap()
            .run()
            .unwrap();
        let got = outcome.kalman6.as_deref().unwrap();
        assert_eq!(got.to_json(), direct.to_json());
        assert_eq!(outcome.figures, figure_rows(&direct));
        assert_eq!(points.len(), direct.samples.len());
        let axis = SensorCoilPlacement::mean_axis(&layout.sensor_coils).unwrap();
        for (p, s) in points.iter().zip(&direct.samples) {
            assert_eq!(p.raw_error_mm, s.raw_errors.position_m * 1e3);
            // The trace's direction is the world mean axis of the raw pose.
            assert!((p.raw.axis() - s.raw.rotation * axis).length() < 1e-12);
        }
        // A one-coil layout has no 6-DOF experiment.
        assert!(Kalman6Run::new(&preset("b").unwrap(), noise, 3, config).is_err());
    }
}
