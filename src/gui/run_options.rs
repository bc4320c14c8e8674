//! The options of the long runs as the tabs edit them, and the construction of each run from the
//! core's step-wise experiment types.

use super::document::Settings;
use super::run_adapters::{CalibrationRun, KalmanRun, OptimisationRun};
use super::run_events::{ExperimentKind, ExperimentRun};
use crate::experiments::calibration_experiment::CalibrationExperimentConfig;
use crate::experiments::constant_velocity_kalman::ProcessNoise;
use crate::experiments::kalman_experiment::KalmanConfig;
use crate::experiments::kalman6_experiment::Kalman6Config;
use crate::experiments::layout_objective::{
    DEFAULT_OBJECTIVE_SEED, DEFAULT_WEIGHTS, ObjectiveWeights,
};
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
    /// The filter's process noise: white acceleration std of x, y, z per interval, mm/s² (the
    /// CLI's `--process-accel-mm-s2`).
    pub process_accel_mm_s2: f64,
    /// The filter's angular process noise, °/s² (`--process-accel-deg-s2`): of φ, θ for a
    /// one-coil sensor, of the rotation vector for a 6-DOF one; `None` for the filter's own
    /// default ([`Self::default_deg_s2`]), which differs between the two.
    pub process_accel_deg_s2: Option<f64>,
    /// Samples per second along the paper's 100 s track (the CLI's `--rate-hz`; the paper: 1).
    pub rate_hz: f64,
}

impl Default for KalmanRunOptions {
    /// The paper's noise, seed 1, the core's default filter ([`KalmanConfig::default`]).
    fn default() -> Self {
        let q = KalmanConfig::default().process_accel_std;
        Self {
            noise_dbw: crate::sim::constants::PAPER_NOISE_DBW,
            seed: 1,
            process_accel_mm_s2: q.position_m_s2 * 1e3,
            process_accel_deg_s2: None,
            rate_hz: 1.0,
        }
    }
}

impl KalmanRunOptions {
    /// The core's default angular process noise (°/s²) of the one-coil filter
    /// ([`KalmanConfig::default`]: the paper's angles move at constant rates) or of the 6-DOF
    /// one ([`Kalman6Config::default`]: the 6-DOF trajectory's rotation vector turns).
    pub fn default_deg_s2(six_dof: bool) -> f64 {
        if six_dof {
            Kalman6Config::default()
                .process_accel_std
                .angle_rad_s2
                .to_degrees()
        } else {
            KalmanConfig::default()
                .process_accel_std
                .angle_rad_s2
                .to_degrees()
        }
    }

    /// The angular process noise in use for a 6-DOF sensor or not, °/s².
    pub fn deg_s2_for(&self, six_dof: bool) -> f64 {
        self.process_accel_deg_s2
            .unwrap_or_else(|| Self::default_deg_s2(six_dof))
    }

    /// The process noise of these options for a 6-DOF sensor or not; an error naming the field
    /// when a value is outside its valid range (the CLI's ranges).
    fn process_noise(&self, six_dof: bool) -> Result<ProcessNoise, String> {
        use crate::sim::valid_range::{PROCESS_ACCEL_DEG_S2, PROCESS_ACCEL_MM_S2};
        PROCESS_ACCEL_MM_S2
            .check(self.process_accel_mm_s2)
            .map_err(|e| format!("process noise (position): {e}"))?;
        let deg = self.deg_s2_for(six_dof);
        PROCESS_ACCEL_DEG_S2
            .check(deg)
            .map_err(|e| format!("process noise (angles): {e}"))?;
        Ok(ProcessNoise {
            position_m_s2: self.process_accel_mm_s2 * 1e-3,
            angle_rad_s2: deg.to_radians(),
        })
    }

    /// The filter's interval Δt = 1 / rate, s; an error when the rate is outside its range or
    /// above [`KalmanRunOptions::MAX_RATE_HZ`].
    fn dt_s(&self) -> Result<f64, String> {
        crate::sim::valid_range::KALMAN_RATE_HZ
            .check(self.rate_hz)
            .map_err(|e| format!("rate: {e}"))?;
        if self.rate_hz > Self::MAX_RATE_HZ {
            return Err(format!(
                "rate: {} Hz is above the workbench's {} Hz ({} samples, which its plots and 3D \
                 view draw each frame); `emtsim experiment kalman --rate-hz` runs up to 1000 Hz",
                self.rate_hz,
                Self::MAX_RATE_HZ,
                (100.0 * Self::MAX_RATE_HZ) as usize
            ));
        }
        Ok(1.0 / self.rate_hz)
    }

    /// The workbench's highest sample rate, Hz: 10 000 samples over the 100 s track, each drawn
    /// every frame by the traces and the 3D view's paths (the CLI's limit is 1000 Hz).
    pub const MAX_RATE_HZ: f64 = 100.0;

    /// The one-coil filter of these options: the core's default with this process noise and
    /// rate.
    pub fn config(&self) -> Result<KalmanConfig, String> {
        Ok(KalmanConfig {
            process_accel_std: self.process_noise(false)?,
            dt_s: self.dt_s()?,
            ..KalmanConfig::default()
        })
    }

    /// The 6-DOF filter of these options: the core's default with this process noise and rate.
    pub fn config6(&self) -> Result<Kalman6Config, String> {
        Ok(Kalman6Config {
            process_accel_std: self.process_noise(true)?,
            dt_s: self.dt_s()?,
            ..Kalman6Config::default()
        })
    }
}

/// The optimiser's objective, as the tab picks it (the core's [`Objective`] without its
/// weights, which [`OptimisationRunOptions::weights`] holds).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ObjectiveChoice {
    /// F1 = 1 / mean |U| over the 2178 poses (eq. 9).
    #[default]
    MaxVoltage,
    /// F2 = position RMSE over the test poses (eq. 12).
    MinRmse,
    /// RMS axis angle error of the same noisy solves as F2.
    MinAxisRmse,
    /// Weighted F2 (mm) and axis RMSE (deg) of the same solves.
    MinCombined,
    /// RMS of the CRLB position standard deviation (deterministic, no solves).
    ExpectedRmse,
    /// RMS of the CRLB axis standard deviation.
    ExpectedAxis,
    /// Weighted CRLB RMS position (mm) and axis (deg).
    Combined,
}

impl ObjectiveChoice {
    /// Every objective of the core, in the order of the selector.
    pub const ALL: [ObjectiveChoice; 7] = [
        ObjectiveChoice::MaxVoltage,
        ObjectiveChoice::MinRmse,
        ObjectiveChoice::MinAxisRmse,
        ObjectiveChoice::MinCombined,
        ObjectiveChoice::ExpectedRmse,
        ObjectiveChoice::ExpectedAxis,
        ObjectiveChoice::Combined,
    ];

    /// The core's objective, with `weights` for the combined ones.
    pub fn objective(self, weights: ObjectiveWeights) -> Objective {
        match self {
            ObjectiveChoice::MaxVoltage => Objective::MaxVoltage,
            ObjectiveChoice::MinRmse => Objective::MinRmse,
            ObjectiveChoice::MinAxisRmse => Objective::MinAxisRmse,
            ObjectiveChoice::MinCombined => Objective::MinCombined(weights),
            ObjectiveChoice::ExpectedRmse => Objective::ExpectedRmse,
            ObjectiveChoice::ExpectedAxis => Objective::ExpectedAxis,
            ObjectiveChoice::Combined => Objective::Combined(weights),
        }
    }

    /// The label of the selector: the CLI name, with the paper's name where there is one.
    pub fn label(self) -> &'static str {
        match self {
            ObjectiveChoice::MaxVoltage => "F1: max-voltage",
            ObjectiveChoice::MinRmse => "F2: min-rmse",
            ObjectiveChoice::MinAxisRmse => "min-axis-rmse",
            ObjectiveChoice::MinCombined => "min-combined",
            ObjectiveChoice::ExpectedRmse => "expected-rmse",
            ObjectiveChoice::ExpectedAxis => "expected-axis",
            ObjectiveChoice::Combined => "combined",
        }
    }

    /// Whether the objective takes [`OptimisationRunOptions::weights`].
    pub fn is_weighted(self) -> bool {
        matches!(
            self,
            ObjectiveChoice::MinCombined | ObjectiveChoice::Combined
        )
    }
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
    /// Objective (set it with [`OptimisationRunOptions::set_objective`], which also resets the
    /// budget to the objective's default).
    pub objective: ObjectiveChoice,
    /// Weights of the combined objectives (per mm of position, per degree of axis error).
    pub weights: ObjectiveWeights,
    /// Region.
    pub region: RegionChoice,
    /// Most objective evaluations (the core's default of the objective unless changed:
    /// [`OptimizerOptions::for_objective`]).
    pub max_evals: usize,
    /// Seed of the F2 noise.
    pub seed: u64,
}

impl Default for OptimisationRunOptions {
    fn default() -> Self {
        let objective = ObjectiveChoice::default();
        Self {
            objective,
            weights: DEFAULT_WEIGHTS,
            region: RegionChoice::Box,
            max_evals: OptimizerOptions::for_objective(objective.objective(DEFAULT_WEIGHTS))
                .max_evals,
            seed: DEFAULT_OBJECTIVE_SEED,
        }
    }
}

impl OptimisationRunOptions {
    /// The core's objective of these options.
    pub fn objective(&self) -> Objective {
        self.objective.objective(self.weights)
    }

    /// Picks `choice`; when it is another objective, the budget becomes that objective's
    /// default ([`OptimizerOptions::for_objective`]: 600 000 for F1, 20 000 for the
    /// Monte-Carlo forms, 100 000 for the CRLB forms).
    pub fn set_objective(&mut self, choice: ObjectiveChoice) {
        if choice != self.objective {
            self.objective = choice;
            self.max_evals = OptimizerOptions::for_objective(self.objective()).max_evals;
        }
    }

    /// The optimiser's settings: the core's defaults for the objective
    /// ([`OptimizerOptions::for_objective`]: budget, sufficient decrease) with the tab's budget
    /// and seed.
    pub fn optimizer_options(&self) -> OptimizerOptions {
        OptimizerOptions {
            max_evals: self.max_evals.max(1),
            seed: self.seed,
            ..OptimizerOptions::for_objective(self.objective())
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
            Ok(Box::new(CalibrationRun::new(layout, &config)?))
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
            if !layout.sensor_coils.is_empty() {
                // A 6-DOF sensor: the core's 6-DOF experiment with the tab's process noise.
                return Ok(Box::new(super::kalman6_run::Kalman6Run::new(
                    layout,
                    NoiseModel::Dbw(o.noise_dbw),
                    o.seed,
                    o.config6()?,
                )?));
            }
            Ok(Box::new(KalmanRun::new(
                layout,
                NoiseModel::Dbw(o.noise_dbw),
                o.seed,
                o.config()?,
            )?))
        }
        ExperimentKind::Optimisation => {
            layout.validate().map_err(|e| e.to_string())?;
            let o = &options.optimisation;
            if o.objective.is_weighted() && !(o.weights.position > 0.0 || o.weights.axis > 0.0) {
                return Err("at least one weight must be positive (position=1,axis=0.5)".into());
            }
            let objective = o.objective();
            let region = match o.region {
                RegionChoice::Box => Region::Box,
                RegionChoice::Volume => Region::Volume,
            };
            Ok(Box::new(OptimisationRun::new(
                layout,
                objective,
                region,
                o.optimizer_options(),
            )))
        }
        ExperimentKind::Protocol => Ok(Box::new(super::protocol_run::ProtocolRun::new(
            layout,
            settings,
            &options.protocol,
        )?)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::layout_optimizer::{
        EXPECTED_MIN_REL_DECREASE, MONTE_CARLO_MIN_REL_DECREASE,
    };

    /// The bug: the tab built its runs from `OptimizerOptions::default()`, so an F2 run accepted
    /// steps of any gain (sufficient decrease 0 instead of the Monte-Carlo 1e-6) and every CRLB
    /// run got F2's budget.
    #[test]
    fn f2_runs_from_the_tab_get_the_cores_defaults_for_their_objective() {
        let mut o = OptimisationRunOptions::default();
        for choice in ObjectiveChoice::ALL {
            o.set_objective(choice);
            let objective = o.objective();
            let built = o.optimizer_options();
            let core = OptimizerOptions::for_objective(objective);
            assert_eq!(
                built,
                OptimizerOptions {
                    seed: o.seed,
                    ..core
                },
                "{choice:?}"
            );
            let expected_decrease = if objective.is_monte_carlo() {
                MONTE_CARLO_MIN_REL_DECREASE
            } else if objective.is_expected() {
                EXPECTED_MIN_REL_DECREASE
            } else {
                0.0
            };
            assert_eq!(built.min_rel_decrease, expected_decrease, "{choice:?}");
        }
        o.set_objective(ObjectiveChoice::MinRmse);
        assert_eq!(o.optimizer_options().min_rel_decrease, 3e-4);
        assert_eq!(o.optimizer_options().max_evals, 20_000);
        // A budget typed in the tab is kept until another objective is picked.
        o.max_evals = 500;
        o.seed = 9;
        o.set_objective(ObjectiveChoice::MinRmse);
        assert_eq!(
            (o.optimizer_options().max_evals, o.optimizer_options().seed),
            (500, 9)
        );
        o.set_objective(ObjectiveChoice::ExpectedRmse);
        assert_eq!(o.optimizer_options().max_evals, 100_000);
    }

    #[test]
    fn every_objective_of_the_core_is_selectable_with_its_weights() {
        let w = ObjectiveWeights {
            position: 2.0,
            axis: 0.25,
        };
        let mut names: Vec<&str> = ObjectiveChoice::ALL
            .iter()
            .map(|c| c.objective(w).name())
            .collect();
        let mut core: Vec<&str> = Objective::ALL.iter().map(|o| o.name()).collect();
        names.sort_unstable();
        core.sort_unstable();
        assert_eq!(names, core);
        assert_eq!(ObjectiveChoice::Combined.objective(w).weights(), Some(w));
        assert_eq!(ObjectiveChoice::MinCombined.objective(w).weights(), Some(w));
        assert!(
            ObjectiveChoice::ALL
                .iter()
                .filter(|c| c.is_weighted())
                .count()
                == 2
        );
    }

    /// The tab's rate sets the filter's Δt (the CLI's `--rate-hz`), within the CLI's range and
    /// the workbench's own limit, each refused with a message naming the field.
    #[test]
    fn the_kalman_rate_sets_the_interval_within_the_workbenchs_limit() {
        let at = |rate_hz: f64| KalmanRunOptions {
            rate_hz,
            ..KalmanRunOptions::default()
        };
        assert_eq!(KalmanRunOptions::default().config().unwrap().dt_s, 1.0);
        assert_eq!(at(20.0).config().unwrap().dt_s, 0.05);
        assert_eq!(at(20.0).config6().unwrap().dt_s, 0.05);
        assert_eq!(
            at(KalmanRunOptions::MAX_RATE_HZ).config().unwrap().dt_s,
            0.01
        );
        let too_fast = at(500.0).config().unwrap_err();
        assert!(
            too_fast.starts_with("rate:") && too_fast.contains("1000 Hz"),
            "{too_fast}"
        );
        assert!(at(0.0).config6().unwrap_err().starts_with("rate:"));
        assert!(at(f64::NAN).config().is_err());
    }
}
