//! The *model error* map of the 3D view: what the paper's dipole model costs for the layout being
//! edited. The worker simulates noise-free voltages with the layout's own field models (the truth:
//! loop, solenoid, spiral, mixed) and solves them with every coil as a dipole of the same moment,
//! each solve started at the true pose — the core's model-mismatch experiment
//! ([`crate::experiments::model_mismatch::ModelMismatch::against_own_models`]). The GUI only
//! shows the result.

use super::state::ErrorMeasure;
use super::worker::{AccuracyRequest, AccuracyResult};
use crate::experiments::model_mismatch::ModelMismatch;
use crate::experiments::model_mismatch6::{ModelMismatch6, converged_summary};
use crate::experiments::sixdof_accuracy::{Accuracy6Summary, Pose6Result};
use crate::sim::Stats;
use crate::sim::field_model::FieldModel;
use crate::sim::{NoiseModel, SimError, SweepResult};

/// The per-pose results of the dipole solves of the truth's voltages: of a one-coil sensor, or of
/// a 6-DOF one (the core's [`ModelMismatch6`], each point's roll equal to its yaw).
#[derive(Clone, Debug)]
pub enum ModelErrorRecords {
    /// A one-coil (5-DOF) sensor.
    OneCoil(SweepResult),
    /// A 6-DOF sensor, with the statistics of its converged solves.
    SixDof(Vec<Pose6Result>, Accuracy6Summary),
}

impl ModelErrorRecords {
    /// The position error statistics of the converged solves (mm) and the failed count.
    pub fn position_summary(&self) -> (Stats, usize) {
        match self {
            ModelErrorRecords::OneCoil(r) => (r.summary.position_mm, r.summary.failed),
            ModelErrorRecords::SixDof(_, s) => (s.position_mm, s.failed),
        }
    }

    /// Whether the records are a 6-DOF sensor's.
    pub fn is_six_dof(&self) -> bool {
        matches!(self, ModelErrorRecords::SixDof(..))
    }
}

/// The model error of the layout; `None` when every coil is a dipole (truth and model agree: no
/// model error by definition).
pub type ModelErrorMap = Option<ModelErrorRecords>;

/// True when some coil of the request's layout has another model than the dipole.
pub fn has_model_error(req: &AccuracyRequest) -> bool {
    req.layout
        .coils
        .iter()
        .any(|c| c.model != FieldModel::Dipole)
}

/// Runs the model-mismatch experiment for the request (noise-free, the request's poses) on the
/// worker; cancelled (`SimError::Cancelled`) when `should_stop` says so between chunks.
pub fn model_error_map(
    req: &AccuracyRequest,
    should_stop: &dyn Fn() -> bool,
) -> Result<ModelErrorMap, SimError> {
    if !has_model_error(req) {
        return Ok(None);
    }
    if !req.layout.sensor_coils.is_empty() {
        let run = ModelMismatch6::against_own_models(
            &req.layout,
            FieldModel::Dipole,
            req.volume.clone(),
            NoiseModel::None,
            req.seed,
        )?;
        let results = run.run_with_progress(|_, _| !should_stop())?;
        let summary = converged_summary(&results);
        return Ok(Some(ModelErrorRecords::SixDof(results, summary)));
    }
    let run = ModelMismatch::against_own_models(
        &req.layout,
        FieldModel::Dipole,
        req.volume.clone(),
        NoiseModel::None,
        req.seed,
    )?;
    Ok(Some(ModelErrorRecords::OneCoil(
        run.run_with_progress(|_, _| !should_stop())?,
    )))
}

/// The value the map shows at pose `i` in display units (mm or degrees): the error of the dipole
/// solve; NaN without a map or where the solve failed.
pub fn model_error_value(result: &AccuracyResult, measure: ErrorMeasure, i: usize) -> f64 {
    match &result.model_error {
        Some(ModelErrorRecords::OneCoil(m)) => match m.poses.get(i) {
            Some(p) if p.solve.converged => match measure {
                ErrorMeasure::Position => p.errors.position_m * 1e3,
                ErrorMeasure::AxisAngle => p.errors.axis_rad.to_degrees(),
                ErrorMeasure::PhiThetaSum => p.errors.orientation_rad.to_degrees(),
                // A one-coil map: the 6-DOF measures stand for their 5-DOF counterparts
                // (`accuracy_view::shown_measure`), so they never reach it.
                ErrorMeasure::Rotation | ErrorMeasure::Roll => f64::NAN,
            },
            _ => f64::NAN,
        },
        Some(ModelErrorRecords::SixDof(poses, _)) => match poses.get(i) {
            Some(p) if p.solve.converged => match measure {
                ErrorMeasure::Position => p.errors.position_m * 1e3,
                ErrorMeasure::Rotation => p.errors.rotation_rad.to_degrees(),
                ErrorMeasure::Roll => p.errors.roll_rad.abs().to_degrees(),
                // The 5-DOF measures stand for the 6-DOF ones on this map (`shown_measure`).
                ErrorMeasure::AxisAngle | ErrorMeasure::PhiThetaSum => f64::NAN,
            },
            _ => f64::NAN,
        },
        None => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::TestVolume;
    use crate::sim::presets::preset;
    use crate::sim::test_volume::GridSpec;

    fn request(layout: crate::sim::Layout) -> AccuracyRequest {
        let grid =
            GridSpec::from_ranges([-100.0, -100.0, 150.0], [100.0, 100.0, 250.0], [100.0; 3])
                .unwrap();
        AccuracyRequest {
            job: 1,
            layout,
            volume: TestVolume::grid_with_sweep("small", grid),
            noise: NoiseModel::Dbw(-100.0),
            seed: 1,
        }
    }

    #[test]
    fn dipole_layouts_have_no_model_error_map() {
        let req = request(preset("b").unwrap());
        assert!(!has_model_error(&req));
        assert!(model_error_map(&req, &|| false).unwrap().is_none());
    }

    #[test]
    fn the_map_is_the_cores_mismatch_of_the_layouts_own_model_and_noise_free() {
        let layout = preset("b").unwrap().with_model(FieldModel::Loop);
        let req = request(layout.clone());
        let Some(ModelErrorRecords::OneCoil(map)) = model_error_map(&req, &|| false).unwrap()
        else {
            panic!("a one-coil map");
        };
        // Independently: the core's experiment with the truth named explicitly, noise off.
        let core = ModelMismatch::new(
            &layout,
            FieldModel::Loop,
            FieldModel::Dipole,
            req.volume.clone(),
            NoiseModel::None,
            7,
        )
        .unwrap()
        .run()
        .unwrap();
        assert_eq!(map.poses.len(), 18);
        for (a, b) in map.poses.iter().zip(&core.poses) {
            assert!((a.errors.position_m - b.errors.position_m).abs() < 1e-12);
        }
        // The loop is not a dipole: a visible error (README: 1.6–2.7 mm mean on the paper grid).
        assert!(map.summary.position_mm.mean > 0.1, "{:?}", map.summary);
        // A 6-DOF sensor: the core's 6-DOF experiment with the truth named explicitly.
        let mut six = layout.clone();
        six.sensor_coils = super::super::sensor_panel::default_six_dof_coils();
        let req6 = request(six.clone());
        let Some(ModelErrorRecords::SixDof(map6, summary6)) =
            model_error_map(&req6, &|| false).unwrap()
        else {
            panic!("a 6-DOF map");
        };
        let core6 = ModelMismatch6::new(
            &six,
            FieldModel::Loop,
            FieldModel::Dipole,
            req6.volume.clone(),
            NoiseModel::None,
            7,
        )
        .unwrap()
        .run_with_progress(|_, _| true)
        .unwrap();
        assert_eq!(map6, core6);
        assert_eq!(summary6, converged_summary(&core6));
        assert!(summary6.position_mm.mean > 0.1, "{summary6:?}");
        // Cancelling between chunks is reported as such.
        assert!(matches!(
            model_error_map(&req, &|| true),
            Err(SimError::Cancelled)
        ));
    }
}
