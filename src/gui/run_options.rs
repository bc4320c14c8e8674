//! The options of the long runs as the tabs edit them, and the construction of each run from the
//! core's step-wise experiment types.

use super::document::Settings;
use super::run_adapters::{CalibrationRun, KalmanRun, OptimisationRun};
use super::run_events::{ExperimentKind, ExperimentRun};
use crate::experiments::calibration_experiment::CalibrationExperimentConfig;
use crate::experiments::{Objective, OptimizerOptions, Region};
use crate::sim::{Layout, NoiseModel};

/// Calibration options (docs/MODEL.md, "Calibration").
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationRunOptions {
    /// Multiple of the Table 2 shifts that make the true layout (1, 10, 100).
    pub scale: f64,
    /// Noise on the measured voltages, dBW (`None`: noise-free).
    pub noise_dbw: Option<f64>,
    /// Number of the 726 test poses used (50…726).
    pub samples: usize,
    /// Noise seed.
    pub seed: u64,
}

impl Default for CalibrationRunOptions {
    fn default() -> Self {
        Self {
            scale: 1.0,
            noise_dbw: None,
            samples: 726,
            seed: 1,
        }
    }
}

/// Kalman options (docs/MODEL.md, "Kalman filtering").
#[derive(Clone, Debug, PartialEq)]
pub struct KalmanRunOptions {
    /// Noise level, dBW.
    pub noise_dbw: f64,
    /// Seed.
    pub seed: u64,
}

impl Default for KalmanRunOptions {
    fn default() -> Self {
        Self {
            noise_dbw: crate::sim::constants::PAPER_NOISE_DBW,
            seed: 1,
        }
    }
}

/// The optimiser's objective.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ObjectiveChoice {
    /// F1 = 1 / mean |U| over the 2178 poses (eq. 9).
    #[default]
    MaxVoltage,
    /// F2 = position RMSE over the test poses (eq. 12).
    MinRmse,
}

/// The optimiser's region.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RegionChoice {
    /// Coils in the field-generator box, z below 70 mm.
    #[default]
    Box,
    /// Coils anywhere outside the test volume.
    Volume,
}

/// Optimisation options (docs/MODEL.md, "Layout optimisation").
#[derive(Clone, Debug, PartialEq)]
pub struct OptimisationRunOptions {
    /// Objective.
    pub objective: ObjectiveChoice,
    /// Region.
    pub region: RegionChoice,
    /// Most objective evaluations.
    pub max_evals: usize,
    /// Seed of the F2 noise.
    pub seed: u64,
}

impl Default for OptimisationRunOptions {
    fn default() -> Self {
        Self {
            objective: ObjectiveChoice::MaxVoltage,
            region: RegionChoice::Box,
            max_evals: 20_000,
            seed: 1,
        }
    }
}

/// All run options.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunOptions {
    /// Calibration.
    pub calibration: CalibrationRunOptions,
    /// Kalman.
    pub kalman: KalmanRunOptions,
    /// Optimisation.
    pub optimisation: OptimisationRunOptions,
    /// The accuracy protocol.
    pub protocol: super::protocol_run::ProtocolRunOptions,
}

/// Builds the run of `kind` for `layout`.
pub fn build_run(
    kind: ExperimentKind,
    options: &RunOptions,
    layout: &Layout,
    settings: &Settings,
) -> Result<Box<dyn ExperimentRun>, String> {
    match kind {
        ExperimentKind::Calibration => {
            let o = &options.calibration;
            let config = CalibrationExperimentConfig {
                scale: o.scale,
                noise: NoiseModel::from_dbw(o.noise_dbw),
                samples: o.samples,
                seed: o.seed,
            };
            Ok(Box::new(CalibrationRun::new(&config)?))
        }
        ExperimentKind::Kalman => {
            layout.validate().map_err(|e| e.to_string())?;
            let o = &options.kalman;
            if !o.noise_dbw.is_finite() {
                return Err(format!(
                    "noise level {} dBW is not a finite number",
                    o.noise_dbw
                ));
            }
            Ok(Box::new(KalmanRun::new(
                layout,
                NoiseModel::Dbw(o.noise_dbw),
                o.seed,
            )?))
        }
        ExperimentKind::Optimisation => {
            layout.validate().map_err(|e| e.to_string())?;
            let o = &options.optimisation;
            let objective = match o.objective {
                ObjectiveChoice::MaxVoltage => Objective::MaxVoltage,
                ObjectiveChoice::MinRmse => Objective::MinRmse,
            };
            let region = match o.region {
                RegionChoice::Box => Region::Box,
                RegionChoice::Volume => Region::Volume,
            };
            let opts = OptimizerOptions {
                max_evals: o.max_evals.max(1),
                seed: o.seed,
                ..OptimizerOptions::default()
            };
            Ok(Box::new(OptimisationRun::new(
                layout, objective, region, opts,
            )))
        }
        ExperimentKind::Protocol => Ok(Box::new(super::protocol_run::ProtocolRun::new(
            layout,
            settings,
            &options.protocol,
        )?)),
    }
}
