//! The standard accuracy protocol (Hummel et al. 2005; README "Metal and electronics") as a long
//! run of the workbench: a thin adapter over the core's step-wise
//! [`AccuracyProtocol`] (one grid position or one rotation orientation per step), on the
//! document's layout (with its distorters and chain), noise and seed. The rows of its figures
//! beside the published NDI Aurora figures are built here for the Protocol tab.

use super::document::Settings;
use super::run_events::{ExperimentRun, RunOutcome, StepData, StepUpdate};
use crate::experiments::accuracy_protocol::{
    AccuracyProtocol, ProtocolConfig, ProtocolResult, aurora,
};
use crate::sim::Layout;
use crate::sim::measurement_simulator::MeasurementSimulator;

/// Options of the protocol run (the layout, noise and seed are the document's).
#[derive(Clone, Debug, PartialEq)]
pub struct ProtocolRunOptions {
    /// Solves per grid position and per rotation orientation (the CLI's `--samples`).
    pub samples: usize,
}

impl Default for ProtocolRunOptions {
    fn default() -> Self {
        Self { samples: 100 }
    }
}

/// The protocol in progress.
pub struct ProtocolRun {
    protocol: Option<AccuracyProtocol>,
    /// A 6-DOF sensor's rotation test after the protocol: its layout, noise and seed.
    sixdof: Option<(Layout, crate::sim::NoiseModel, u64)>,
}

impl ProtocolRun {
    /// The standard protocol ([`ProtocolConfig::standard`], `options.samples` per position) of
    /// `layout` with the document's noise and seed.
    pub fn new(
        layout: &Layout,
        settings: &Settings,
        options: &ProtocolRunOptions,
    ) -> Result<Self, String> {
        layout.validate().map_err(|e| e.to_string())?;
        settings.validate()?;
        if options.samples < 2 {
            return Err(format!(
                "samples: {} is fewer than 2 (the spread needs two solves)",
                options.samples
            ));
        }
        let config = ProtocolConfig {
            samples: options.samples,
            ..ProtocolConfig::standard()
        };
        let simulator = MeasurementSimulator::new(layout, settings.noise(), settings.seed)
            .map_err(|e| e.to_string())?;
        let noise = simulator.noise;
        let protocol =
            AccuracyProtocol::new(layout, simulator, config).map_err(|e| e.to_string())?;
        Ok(Self {
            protocol: Some(protocol),
            sixdof: (!layout.sensor_coils.is_empty())
                .then(|| (layout.clone(), noise, settings.seed)),
        })
    }
}

impl ExperimentRun for ProtocolRun {
    fn step(&mut self) -> Result<StepUpdate, String> {
        let p = self.protocol.as_mut().ok_or("the protocol has finished")?;
        let (done, total) = p.step().ok_or("the protocol has finished")?;
        if let Some(e) = p.error() {
            return Err(e.to_string());
        }
        let grid = total - (ProtocolConfig::standard().rotation_steps + 1);
        let what = if done <= grid {
            format!("grid position {done} of {grid}")
        } else {
            format!("rotation step {} of {}", done - grid, total - grid)
        };
        Ok(StepUpdate {
            fraction: Some(done as f32 / total.max(1) as f32),
            text: format!("{what} measured"),
            data: StepData::Protocol(done),
            ghost: None,
            target: None,
        })
    }

    fn is_finished(&self) -> bool {
        self.protocol
            .as_ref()
            .is_none_or(AccuracyProtocol::is_finished)
    }

    fn finish(&mut self) -> Result<RunOutcome, String> {
        let p = self.protocol.take().ok_or("the protocol has finished")?;
        let r = p.finish().map_err(|e| e.to_string())?;
        let d = r.distance_error_mm();
        let (jm, _) = r.per_position_mm(|p| p.jitter_m);
        // A 6-DOF sensor: the rotation test of its full rotation, on the streams after the
        // protocol's, as `emtsim experiment protocol`.
        let figures = match &self.sixdof {
            Some((layout, noise, seed)) => {
                let c = &r.config;
                let first = (c.positions() + c.rotation_steps + 1) as u64 * c.samples as u64;
                let t = crate::experiments::protocol_rotation6::rotation_test6(
                    layout, *noise, *seed, first, c,
                )
                .map_err(|e| e.to_string())?;
                rotation6_rows(&t)
            }
            None => Vec::new(),
        };
        Ok(RunOutcome {
            text: format!(
                "{} positions × {} samples: jitter {jm:.4} mm, distance error {:.4} ± {:.4} mm",
                r.positions.len(),
                r.config.samples,
                d.mean,
                d.sd
            ),
            layout: None,
            figures,
            kalman: None,
            kalman6: None,
            protocol: Some(Box::new(r)),
        })
    }
}

/// The name of the figures table's row of failed solves (the tab explains it on hover).
pub const FAILED_SOLVES_ROW: &str = "failed solves";

/// One row of the figures table: name, emtsim's value, the Aurora's (empty where Hummel gives
/// none).
pub type FigureRow = (String, String, String);

/// The protocol's figures beside the published NDI Aurora figures (Hummel et al. 2005), as the
/// CLI prints them.
pub fn figure_rows(r: &ProtocolResult) -> Vec<FigureRow> {
    let (jm, jx) = r.per_position_mm(|p| p.jitter_m);
    let (tm, tx) = r.per_position_mm(|p| p.trueness_m);
    let (pm, px) = r.per_position_mm(|p| p.precision_m);
    let d = r.distance_error_mm();
    let rot = r.rotation_error_deg();
    vec![
        (
            "jitter (mm), mean / max".into(),
            format!("{jm:.4} / {jx:.4}"),
            format!("{:.2}", aurora::JITTER_MM),
        ),
        (
            "distance error (mm), mean ± SD".into(),
            format!("{:.4} ± {:.4}", d.mean, d.sd),
            format!(
                "{:.2} ± {:.2}",
                aurora::DISTANCE_ERROR_MEAN_MM,
                aurora::DISTANCE_ERROR_SD_MM
            ),
        ),
        (
            "distance error (mm), range".into(),
            format!("{:.4} … {:.4}", d.min, d.max),
            format!(
                "{:.2} … {:.2}",
                aurora::DISTANCE_ERROR_RANGE_MM.0,
                aurora::DISTANCE_ERROR_RANGE_MM.1
            ),
        ),
        (
            "rotation error (°), mean ± SD".into(),
            format!("{:.4} ± {:.4}", rot.mean, rot.sd),
            String::new(),
        ),
        (
            "rotation error (°), max |err|".into(),
            format!("{:.4}", rot.max_abs),
            String::new(),
        ),
        (
            "trueness (mm), mean / max".into(),
            format!("{tm:.4} / {tx:.4}"),
            String::new(),
        ),
        (
            "precision (mm), mean / max".into(),
            format!("{pm:.4} / {px:.4}"),
            String::new(),
        ),
        (
            FAILED_SOLVES_ROW.into(),
            format!("{} of {}", r.failed(), r.solves()),
            String::new(),
        ),
    ]
}

/// The rows of a 6-DOF sensor's rotation test (the turn about z and the roll, in steps of the
/// protocol's angle), for the Protocol tab under the protocol's figures.
pub fn rotation6_rows(
    t: &crate::experiments::protocol_rotation6::Rotation6Result,
) -> Vec<(String, String)> {
    let row = |name: &str, s: crate::experiments::accuracy_protocol::Spread| {
        (
            format!("6-DOF {name} step error (°), mean ± SD / max |err|"),
            format!("{:.4} ± {:.4} / {:.4}", s.mean, s.sd, s.max_abs),
        )
    };
    vec![
        row("turn about z", t.about_z_deg()),
        row("roll", t.roll_deg()),
        (
            "6-DOF rotation test failed solves".into(),
            t.failed.to_string(),
        ),
    ]
}

/// Whether the Aurora's figures are meant to be compared: an unmodified preset at the paper's
/// noise (−100 dBW), without a chain, as the CLI decides.
pub fn comparable(doc: &super::document::Document) -> bool {
    doc.unmodified_preset().is_some()
        && doc.layout.electronics.is_none()
        && doc.settings.noise_enabled
        && doc.settings.noise_dbw == crate::sim::constants::PAPER_NOISE_DBW
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::presets::preset;

    /// Runs `run` to its end through the worker's interface.
    fn drive(mut run: ProtocolRun) -> (usize, RunOutcome) {
        let mut steps = 0;
        while !run.is_finished() {
            run.step().unwrap();
            steps += 1;
        }
        (steps, run.finish().unwrap())
    }

    #[test]
    fn the_run_steps_through_the_cores_protocol_and_gives_its_result() {
        let layout = preset("b").unwrap();
        let settings = Settings {
            seed: 4,
            ..Settings::default()
        };
        let opts = ProtocolRunOptions { samples: 3 };
        let (steps, outcome) = drive(ProtocolRun::new(&layout, &settings, &opts).unwrap());
        let c = ProtocolConfig::standard();
        assert_eq!(steps, c.positions() + c.rotation_steps + 1);
        let got = outcome.protocol.unwrap();
        // Independent: the core's protocol run directly with the same inputs.
        let direct = AccuracyProtocol::with_noise(
            &layout,
            settings.noise(),
            4,
            ProtocolConfig {
                samples: 3,
                ..ProtocolConfig::standard()
            },
        )
        .unwrap()
        .finish()
        .unwrap();
        assert_eq!(got.to_json(), direct.to_json());
        let rows = figure_rows(&got);
        let d = direct.distance_error_mm();
        assert_eq!(rows[1].1, format!("{:.4} ± {:.4}", d.mean, d.sd));
        assert_eq!(rows[1].2, "0.96 ± 0.68");
    }

    /// With a 6-DOF sensor the run ends with the core's rotation test of its full rotation (the
    /// CLI's `rotation6`), on the streams after the protocol's.
    #[test]
    fn a_6dof_layout_adds_the_rotation_test_of_its_full_rotation() {
        let mut layout = preset("b").unwrap();
        layout.sensor_coils = super::super::sensor_panel::default_six_dof_coils();
        let settings = Settings {
            seed: 5,
            ..Settings::default()
        };
        let opts = ProtocolRunOptions { samples: 3 };
        let (_, outcome) = drive(ProtocolRun::new(&layout, &settings, &opts).unwrap());
        let config = ProtocolConfig {
            samples: 3,
            ..ProtocolConfig::standard()
        };
        let first = (config.positions() + config.rotation_steps + 1) as u64 * 3;
        let direct = crate::experiments::protocol_rotation6::rotation_test6(
            &layout,
            settings.noise(),
            5,
            first,
            &config,
        )
        .unwrap();
        assert_eq!(outcome.figures, rotation6_rows(&direct));
        assert_eq!(outcome.figures.len(), 3);
        let one_coil = drive(ProtocolRun::new(&preset("b").unwrap(), &settings, &opts).unwrap()).1;
        assert!(one_coil.figures.is_empty());
    }

    #[test]
    fn noise_free_protocol_has_no_jitter_and_bad_options_are_refused() {
        let layout = preset("b").unwrap();
        let settings = Settings {
            noise_enabled: false,
            ..Settings::default()
        };
        let (_, outcome) = drive(
            ProtocolRun::new(&layout, &settings, &ProtocolRunOptions { samples: 2 }).unwrap(),
        );
        let r = outcome.protocol.unwrap();
        let (jm, jx) = r.per_position_mm(|p| p.jitter_m);
        assert_eq!((jm, jx), (0.0, 0.0));
        assert!(r.distance_error_mm().max_abs <= 1e-6);
        let e = ProtocolRun::new(&layout, &settings, &ProtocolRunOptions { samples: 1 })
            .err()
            .unwrap();
        assert!(e.contains("fewer than 2"), "{e}");
    }
}
