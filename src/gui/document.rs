//! The saved state of the workbench: the layout being edited and the settings of the accuracy
//! experiment. Everything here is plain data; widgets keep their own per-frame state elsewhere.
//!
//! The document is persisted by eframe (feature `persistence`) as [`PersistedDocument`]: the
//! layout as its TOML text (the project's layout file format, `sim::layout_file`) and the settings
//! as they are.

use crate::sim::layout_file::{layout_to_toml, parse_layout};
use crate::sim::presets::preset;
use crate::sim::test_volume::GridSpec;
use crate::sim::{Layout, NoiseModel, TestVolume};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The largest user grid the live view accepts (a sweep of 20 000 poses takes about 0.2 s on two
/// cores in a release build).
pub const MAX_GRID_POSES: usize = 20_000;

pub use super::state::{ErrorMeasure, MapMode};

/// The settings of the accuracy experiment (what is shown is [`super::state::DisplaySettings`],
/// not part of the document: switching it is not an undo step and runs nothing).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// Add noise to the simulated voltages.
    pub noise_enabled: bool,
    /// Noise level, dBW per channel (−100 dBW: σ = 10 µV).
    pub noise_dbw: f64,
    /// Seed of the noise streams.
    pub seed: u64,
    /// Use the paper's 726-pose grid (else the user grid below).
    pub paper_grid: bool,
    /// User grid: first point per axis, mm.
    pub grid_min_mm: [f64; 3],
    /// User grid: last point per axis (inclusive), mm.
    pub grid_max_mm: [f64; 3],
    /// User grid: step per axis, mm.
    pub grid_step_mm: [f64; 3],
}

impl Default for Settings {
    fn default() -> Self {
        let g = GridSpec::PAPER;
        Self {
            noise_enabled: true,
            noise_dbw: crate::sim::constants::PAPER_NOISE_DBW,
            seed: 1,
            paper_grid: true,
            grid_min_mm: g.min_mm,
            grid_max_mm: g.max_mm(),
            grid_step_mm: g.step_mm,
        }
    }
}

impl Settings {
    /// The noise model.
    pub fn noise(&self) -> NoiseModel {
        if self.noise_enabled {
            NoiseModel::Dbw(self.noise_dbw)
        } else {
            NoiseModel::None
        }
    }

    /// The grid of the test volume, or why the user grid is unusable.
    pub fn grid(&self) -> Result<GridSpec, String> {
        if self.paper_grid {
            return Ok(GridSpec::PAPER);
        }
        let names = ["x", "y", "z"];
        for a in 0..3 {
            let (lo, hi, st) = (
                self.grid_min_mm[a],
                self.grid_max_mm[a],
                self.grid_step_mm[a],
            );
            if !(lo.is_finite() && hi.is_finite() && st.is_finite()) {
                return Err(format!(
                    "test volume {}: the range and step must be finite numbers",
                    names[a]
                ));
            }
            if hi < lo {
                return Err(format!(
                    "test volume {}: the last point ({hi} mm) is below the first ({lo} mm)",
                    names[a]
                ));
            }
            if st <= 0.0 {
                return Err(format!(
                    "test volume {}: the step ({st} mm) must be positive",
                    names[a]
                ));
            }
            if ((hi - lo) / st) > MAX_GRID_POSES as f64 {
                return Err(format!(
                    "test volume {}: more than {MAX_GRID_POSES} points",
                    names[a]
                ));
            }
        }
        let g = GridSpec::from_ranges(self.grid_min_mm, self.grid_max_mm, self.grid_step_mm)
            .ok_or_else(|| "test volume: the ranges or steps are invalid".to_string())?;
        if g.len() > MAX_GRID_POSES {
            return Err(format!(
                "test volume: {} × {} × {} = {} poses; the live view takes at most {MAX_GRID_POSES}",
                g.count[0],
                g.count[1],
                g.count[2],
                g.len()
            ));
        }
        Ok(g)
    }

    /// The test volume: the paper's 726 poses or the user grid with the paper's orientation sweep.
    pub fn test_volume(&self) -> Result<TestVolume, String> {
        if self.paper_grid {
            return Ok(TestVolume::paper());
        }
        let g = self.grid()?;
        Ok(TestVolume::grid_with_sweep(
            &format!("grid {}×{}×{}", g.count[0], g.count[1], g.count[2]),
            g,
        ))
    }

    /// Why the settings cannot run, if they cannot.
    pub fn validate(&self) -> Result<(), String> {
        if self.noise_enabled && !self.noise_dbw.is_finite() {
            return Err(format!(
                "noise level: {} dBW is not a finite number",
                self.noise_dbw
            ));
        }
        self.grid().map(|_| ())
    }
}

/// Where the layout came from; decides whether the paper's figures apply and the window title.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum LayoutOrigin {
    /// A preset a–h (unmodified when the layout still equals it).
    Preset(String),
    /// A layout file.
    File(PathBuf),
    /// The result of the optimiser or of the calibration.
    Experiment(String),
    /// Anything else.
    #[default]
    New,
}

/// The document: the layout, where it came from, and the settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Document {
    /// The layout being edited (may be invalid while the user edits it).
    pub layout: Layout,
    /// Where it came from.
    pub origin: LayoutOrigin,
    /// The accuracy settings.
    pub settings: Settings,
}

impl Default for Document {
    fn default() -> Self {
        Self::from_preset("b").expect("preset b exists")
    }
}

impl Document {
    /// A document holding preset `id` with default settings.
    pub fn from_preset(id: &str) -> Result<Self, String> {
        let layout = preset(id).map_err(|e| e.to_string())?;
        Ok(Self {
            layout,
            origin: LayoutOrigin::Preset(id.to_ascii_lowercase()),
            settings: Settings::default(),
        })
    }

    /// The preset id when the layout is an unmodified preset.
    pub fn unmodified_preset(&self) -> Option<&str> {
        match &self.origin {
            LayoutOrigin::Preset(id) => preset(id)
                .ok()
                .filter(|p| *p == self.layout)
                .map(|_| id.as_str()),
            _ => None,
        }
    }

    /// True when the paper's Table 3 figures apply: an unmodified preset over the paper's grid at
    /// the paper's noise level (−100 dBW).
    pub fn paper_conditions(&self) -> Option<&str> {
        let s = &self.settings;
        let paper_noise = s.noise_enabled && s.noise_dbw == crate::sim::constants::PAPER_NOISE_DBW;
        self.unmodified_preset()
            .filter(|_| s.paper_grid && paper_noise)
    }

    /// A short title: the layout's name and origin.
    pub fn title(&self) -> String {
        let modified = match &self.origin {
            LayoutOrigin::Preset(_) if self.unmodified_preset().is_none() => " (modified)",
            _ => "",
        };
        match &self.origin {
            LayoutOrigin::Preset(id) => format!("preset {id}{modified}"),
            LayoutOrigin::File(p) => format!("{}", p.display()),
            LayoutOrigin::Experiment(what) => what.clone(),
            LayoutOrigin::New => self.layout.name.clone(),
        }
    }
}

/// The document as eframe stores it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PersistedDocument {
    /// The layout as layout-file TOML.
    pub layout_toml: String,
    /// Its origin.
    pub origin: LayoutOrigin,
    /// The settings.
    pub settings: Settings,
}

impl PersistedDocument {
    /// The stored form of `doc`.
    pub fn from_document(doc: &Document) -> Self {
        Self {
            layout_toml: layout_to_toml(&doc.layout),
            origin: doc.origin.clone(),
            settings: doc.settings.clone(),
        }
    }

    /// The document again; an error when the stored layout no longer parses or validates (then
    /// the caller starts from preset b).
    pub fn to_document(&self) -> Result<Document, String> {
        let layout = parse_layout(&self.layout_toml, Path::new("<saved workbench layout>"))
            .map_err(|e| e.to_string())?;
        Ok(Document {
            layout,
            origin: self.origin.clone(),
            settings: self.settings.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn persisted_round_trip_keeps_layout_and_settings() {
        let mut doc = Document::from_preset("f").unwrap();
        doc.layout.coils[2].position.x += 0.0123;
        doc.settings.seed = 77;
        doc.settings.paper_grid = false;
        doc.settings.grid_step_mm = [25.0, 50.0, 100.0];
        let back = PersistedDocument::from_document(&doc)
            .to_document()
            .unwrap();
        assert_eq!(back.settings, doc.settings);
        assert_eq!(back.origin, doc.origin);
        for (a, b) in back.layout.coils.iter().zip(&doc.layout.coils) {
            assert!((a.position - b.position).length() < 1e-12);
            assert!((a.phi - b.phi).abs() < 1e-12 && (a.theta - b.theta).abs() < 1e-12);
        }
    }

    #[test]
    fn user_grid_counts_and_rejections() {
        let mut s = Settings {
            paper_grid: false,
            ..Settings::default()
        };
        s.grid_min_mm = [-100.0, -100.0, 100.0];
        s.grid_max_mm = [100.0, 100.0, 300.0];
        s.grid_step_mm = [50.0, 100.0, 100.0];
        assert_eq!(s.test_volume().unwrap().len(), 5 * 3 * 3);
        s.grid_step_mm[1] = 0.0;
        assert!(s.grid().unwrap_err().contains("y"));
        s.grid_step_mm = [0.5, 0.5, 0.5];
        assert!(s.grid().unwrap_err().contains("at most"));
    }

    #[test]
    fn paper_conditions_only_for_unmodified_preset() {
        let mut doc = Document::from_preset("c").unwrap();
        assert_eq!(doc.paper_conditions(), Some("c"));
        doc.settings.noise_dbw = -90.0;
        assert_eq!(doc.paper_conditions(), None);
        doc.settings.noise_dbw = -100.0;
        doc.layout.coils[0].theta += 0.01;
        assert_eq!(doc.unmodified_preset(), None);
        assert!(doc.title().contains("modified"));
    }
}
