//! The layout TOML format (README "File formats"): lengths in mm, angles in degrees.
//!
//! ```toml
//! name = "b"
//! description = "single plane, multi-orientation"
//! [transmitter]            # optional; defaults are the paper's (docs/MODEL.md)
//! radius_mm = 15.0
//! height_mm = 30.0
//! turns = 207
//! current_a = 0.66016
//! frequency_hz = 1000.0
//! [sensor]                 # optional
//! radius_mm = 0.2832
//! turns = 500
//! core_permeability = 898.4
//! amplifier_gain = 144.398
//! [[coil]]                 # one per transmitter, in channel order
//! x_mm = -60.0
//! y_mm = 50.0
//! z_mm = 0.0
//! phi_deg = 0.0
//! theta_deg = 0.0
//! # radius_mm, height_mm, turns, current_a, frequency_hz: optional per-coil overrides
//! # model, layers, inner_radius_mm, spiral_turns, side_mm, track_mm, gap_mm, board_mm,
//! # spiral_angle_deg: the field model (README "Field models"), in [transmitter] or per coil
//! ```
//! Unknown keys are errors; so is a value outside its valid range ([`super::valid_range`],
//! README "Valid ranges", e.g. `radius_mm` 0.01 to 1000 mm) and more than 256 coils. Every error
//! names the file, the 1-based line and the field, in the file's units.
//! Optional: `[electronics]` (the measurement chain, [`super::electronics_file`]) and
//! `[[distorter]]` tables (metal, [`super::distorter_file`]).

use super::atomic_write::write_string_atomic;
use super::constants::*;
use super::error::{Result, SimError};
use super::field_model::{CoilGeometry, FieldModel};
use super::layout::{Layout, SensorCoil, TransmitterCoil};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Serialize, Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct LayoutDoc {
    #[serde(default)]
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    transmitter: TransmitterDoc,
    #[serde(default)]
    sensor: SensorDoc,
    #[serde(default)]
    coil: Vec<CoilDoc>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    electronics: Option<super::electronics_file::ElectronicsDoc>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    distorter: Vec<super::distorter_file::DistorterDoc>,
}

#[derive(Serialize, Deserialize, Debug)]
#[serde(deny_unknown_fields, default)]
struct TransmitterDoc {
    radius_mm: f64,
    height_mm: f64,
    turns: f64,
    current_a: f64,
    frequency_hz: f64,
    // Field model keys (README "Field models"); also per [[coil]].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    model: Option<FieldModel>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    layers: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    inner_radius_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spiral_turns: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    side_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    track_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    gap_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    board_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spiral_angle_deg: Option<f64>,
}

impl Default for TransmitterDoc {
    fn default() -> Self {
        Self {
            radius_mm: TRANSMITTER_RADIUS_M * 1e3,
            height_mm: TRANSMITTER_HEIGHT_M * 1e3,
            turns: TRANSMITTER_TURNS,
            current_a: transmitter_current_a(),
            frequency_hz: FREQUENCY_HZ,
            model: None,
            layers: None,
            inner_radius_mm: None,
            spiral_turns: None,
            side_mm: None,
            track_mm: None,
            gap_mm: None,
            board_mm: None,
            spiral_angle_deg: None,
        }
    }
}

#[derive(Serialize, Deserialize, Debug)]
#[serde(deny_unknown_fields, default)]
struct SensorDoc {
    radius_mm: f64,
    turns: f64,
    core_permeability: f64,
    amplifier_gain: f64,
    /// The coils of a 6-DOF sensor (`[[sensor.coil]]`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    coil: Vec<super::sensor_coils::SensorCoilDoc>,
}

impl Default for SensorDoc {
    fn default() -> Self {
        let s = SensorCoil::default();
        Self {
            radius_mm: s.radius_m * 1e3,
            turns: s.turns,
            core_permeability: s.core_permeability,
            amplifier_gain: s.amplifier_gain,
            coil: Vec::new(),
        }
    }
}

#[derive(Serialize, Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct CoilDoc {
    x_mm: f64,
    y_mm: f64,
    z_mm: f64,
    phi_deg: f64,
    theta_deg: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    radius_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    height_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    turns: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    current_a: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    model: Option<FieldModel>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    layers: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    inner_radius_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spiral_turns: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    side_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    track_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    gap_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    board_mm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spiral_angle_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    frequency_hz: Option<f64>,
}

/// 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

/// The key assigned on line `line` (1-based), if that line is `key = value`, or the table header
/// (`[transmitter]`) if it is one.
fn key_on_line(text: &str, line: usize) -> Option<String> {
    let l = text.lines().nth(line.checked_sub(1)?)?;
    let header = l.split('#').next().unwrap_or("").trim();
    if header.starts_with('[') && header.ends_with(']') {
        return Some(super::error::one_printable_line(
            header,
            super::error::QUOTE_MAX_CHARS,
        ));
    }
    let (k, _) = l.split_once('=')?;
    let k = k.trim();
    (!k.is_empty() && !k.starts_with('['))
        .then(|| super::error::one_printable_line(k, super::error::QUOTE_MAX_CHARS))
}

/// Line of `key` inside the `index`-th (0-based) `[[coil]]` table, or inside `[table]`, or at top level.
fn find_key_line(text: &str, table: Option<&str>, index: usize, key: &str) -> usize {
    let mut in_target = table.is_none();
    let mut seen = 0usize;
    for (i, raw) in text.lines().enumerate() {
        let l = raw.trim();
        if l.starts_with('[') {
            in_target = match table {
                Some("coil") if l.starts_with("[[coil]]") => {
                    seen += 1;
                    seen == index + 1
                }
                Some("distorter") if l.starts_with("[[distorter]]") => {
                    seen += 1;
                    seen == index + 1
                }
                Some(t) => l == format!("[{t}]"),
                None => false,
            };
            continue;
        }
        if in_target && l.split_once('=').is_some_and(|(k, _)| k.trim() == key) {
            return i + 1;
        }
    }
    0
}

/// The 1-based line of the `nth` (1-based) table header `header` (e.g. `[[coil]]`), the last
/// line of the file when there are fewer.
fn table_header_line(text: &str, header: &str, nth: usize) -> usize {
    let mut seen = 0;
    for (i, l) in text.lines().enumerate() {
        if l.trim_start().starts_with(header) {
            seen += 1;
            if seen == nth {
                return i + 1;
            }
        }
    }
    text.lines().count().max(1)
}

/// Parses layout TOML text; `path` is used in error messages only.
pub fn parse_layout(text: &str, path: &Path) -> Result<Layout> {
    let doc: LayoutDoc = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(0);
        let field = key_on_line(text, line).unwrap_or_else(|| "layout".into());
        SimError::File {
            path: path.to_path_buf(),
            line,
            field,
            reason: super::error::shorten_quotes(e.message().trim()),
        }
    })?;
    let t = &doc.transmitter;
    let coils = doc
        .coil
        .iter()
        .map(|c| TransmitterCoil {
            position: DVec3::new(c.x_mm, c.y_mm, c.z_mm) * 1e-3,
            phi: c.phi_deg.to_radians(),
            theta: c.theta_deg.to_radians(),
            radius_m: c.radius_mm.unwrap_or(t.radius_mm) * 1e-3,
            height_m: c.height_mm.unwrap_or(t.height_mm) * 1e-3,
            turns: c.turns.unwrap_or(t.turns),
            current_a: c.current_a.unwrap_or(t.current_a),
            model: c.model.or(t.model).unwrap_or_default(),
            geometry: resolve_geometry(c, t),
            frequency_hz: c.frequency_hz,
        })
        .collect();
    let layout = Layout {
        name: if doc.name.is_empty() {
            path.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        } else {
            doc.name.clone()
        },
        description: doc.description.clone(),
        coils,
        sensor: SensorCoil {
            radius_m: doc.sensor.radius_mm * 1e-3,
            turns: doc.sensor.turns,
            core_permeability: doc.sensor.core_permeability,
            amplifier_gain: doc.sensor.amplifier_gain,
        },
        sensor_coils: doc.sensor.coil.iter().map(|c| c.placement()).collect(),
        frequency_hz: t.frequency_hz,
        distorters: doc.distorter.iter().map(Into::into).collect(),
        electronics: doc.electronics.as_ref().map(Into::into),
    };
    layout
        .validate()
        .and_then(|_| super::measurement_chain::MeasurementChain::new(&layout).map(|_| ()))
        .map_err(|e| locate_validation_error(e, text, path, &doc))?;
    Ok(layout)
}

/// Turns a [`Layout::validate`] error into a file error with a line number.
fn locate_validation_error(e: SimError, text: &str, path: &Path, doc: &LayoutDoc) -> SimError {
    let file = |line: usize, field: String, reason: String| SimError::File {
        path: path.to_path_buf(),
        line,
        field,
        reason,
    };
    // A coil's value is located like any `coil K: key` field.
    let e = match e {
        SimError::InvalidCoilValue {
            coil,
            field,
            reason,
        } => SimError::InvalidValue {
            field: format!("coil {coil}: {field}"),
            reason,
        },
        SimError::InvalidDistorterValue {
            distorter,
            field,
            reason,
        } => SimError::InvalidValue {
            field: format!("distorter {distorter}: {field}"),
            reason,
        },
        other => other,
    };
    match e {
        SimError::InvalidValue { field, reason } => {
            let (table, index, key) = if let Some(rest) = field.strip_prefix("coil ") {
                let (k, key) = rest.split_once(": ").unwrap_or((rest, ""));
                let k: usize = k.parse().unwrap_or(1);
                // A per-coil value may come from the [transmitter] defaults.
                let own = find_key_line(text, Some("coil"), k.saturating_sub(1), key);
                if own > 0 {
                    return file(own, format!("coil {k}: {key}"), reason);
                }
                let shared = find_key_line(text, Some("transmitter"), 0, key);
                if shared > 0 {
                    // The value is the [transmitter] default that this coil inherits.
                    return file(shared, format!("transmitter: {key}"), reason);
                }
                (Some("transmitter"), 0, key.to_string())
            } else if field == "coil" {
                // The limit on the coil count: the first [[coil]] over it.
                let over = crate::sim::size_limits::COILS.max as usize + 1;
                return file(table_header_line(text, "[[coil]]", over), field, reason);
            } else if let Some(rest) = field.strip_prefix("sensor coil ") {
                let (k, key) = rest.split_once(": ").unwrap_or((rest, ""));
                let k: usize = k.parse().unwrap_or(1);
                let line = super::sensor_coils::sensor_coil_key_line(text, k - 1, key);
                return file(line, field.clone(), reason);
            } else if let Some(key) = field.strip_prefix("sensor: ") {
                (Some("sensor"), 0, key.to_string())
            } else if let Some(key) = field.strip_prefix("electronics: ") {
                (Some("electronics"), 0, key.to_string())
            } else if let Some(rest) = field.strip_prefix("distorter ") {
                let (k, key) = rest.split_once(": ").unwrap_or((rest, "kind"));
                let k: usize = k.parse().unwrap_or(1);
                (Some("distorter"), k - 1, key.to_string())
            } else {
                (Some("transmitter"), 0, field.clone())
            };
            let line = find_key_line(text, table, index, &key);
            file(line, field, reason)
        }
        SimError::TooFewCoils(n) => file(
            table_header_line(text, "[[coil]]", n.max(1)).max(1),
            "coil".into(),
            format!(
                "{n} [[coil]] tables; at least 5 transmitter coils are needed to solve the 5 pose unknowns"
            ),
        ),
        SimError::CoincidentCoils(a, b) => {
            let line = find_key_line(text, Some("coil"), b - 1, "x_mm");
            let _ = doc;
            file(
                line,
                format!("coil {b}"),
                format!("at the same place as coil {a}"),
            )
        }
        other => other,
    }
}

/// Reads and validates a layout file.
pub fn load_layout(path: &Path) -> Result<Layout> {
    let text = std::fs::read_to_string(path).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_layout(&text, path)
}

/// The layout as TOML text. Coil parameters equal to the first coil's go in `[transmitter]`;
/// others are written per coil.
pub fn layout_to_toml(layout: &Layout) -> String {
    let first = layout
        .coils
        .first()
        .cloned()
        .unwrap_or_else(|| TransmitterCoil::with_defaults(DVec3::ZERO, 0.0, 0.0));
    let differs = |a: f64, b: f64| (a != b).then_some(a);
    let doc = LayoutDoc {
        name: layout.name.clone(),
        description: layout.description.clone(),
        transmitter: TransmitterDoc {
            radius_mm: first.radius_m * 1e3,
            height_mm: first.height_m * 1e3,
            turns: first.turns,
            current_a: first.current_a,
            frequency_hz: layout.frequency_hz,
            ..transmitter_model_keys(&first)
        },
        sensor: SensorDoc {
            radius_mm: layout.sensor.radius_m * 1e3,
            turns: layout.sensor.turns,
            core_permeability: layout.sensor.core_permeability,
            amplifier_gain: layout.sensor.amplifier_gain,
            coil: layout
                .sensor_coils
                .iter()
                .map(super::sensor_coils::SensorCoilDoc::of)
                .collect(),
        },
        coil: layout
            .coils
            .iter()
            .map(|c| CoilDoc {
                x_mm: c.position.x * 1e3,
                y_mm: c.position.y * 1e3,
                z_mm: c.position.z * 1e3,
                phi_deg: c.phi.to_degrees(),
                theta_deg: c.theta.to_degrees(),
                radius_mm: differs(c.radius_m * 1e3, first.radius_m * 1e3),
                height_mm: differs(c.height_m * 1e3, first.height_m * 1e3),
                turns: differs(c.turns, first.turns),
                current_a: differs(c.current_a, first.current_a),
                frequency_hz: c.frequency_hz,
                ..model_keys_of(c, Some(&first))
            })
            .collect(),
        electronics: layout.electronics.as_ref().map(Into::into),
        distorter: layout.distorters.iter().map(Into::into).collect(),
    };
    toml::to_string(&doc).expect("a layout always serialises")
}

/// Writes the layout TOML atomically (temporary file, then rename).
pub fn save_layout(layout: &Layout, path: &Path) -> Result<()> {
    write_string_atomic(path, &layout_to_toml(layout))
}

/// The geometry of a coil: its own keys, else the `[transmitter]` ones, else the defaults.
fn resolve_geometry(c: &CoilDoc, t: &TransmitterDoc) -> CoilGeometry {
    let d = CoilGeometry::default();
    let mm = |own: Option<f64>, all: Option<f64>, default_m: f64| {
        own.or(all).map_or(default_m, |v| v * 1e-3)
    };
    CoilGeometry {
        layers: c.layers.or(t.layers).unwrap_or(d.layers),
        inner_radius_m: c.inner_radius_mm.or(t.inner_radius_mm).map(|v| v * 1e-3),
        spiral_turns: c.spiral_turns.or(t.spiral_turns).unwrap_or(d.spiral_turns),
        side_m: mm(c.side_mm, t.side_mm, d.side_m),
        track_m: mm(c.track_mm, t.track_mm, d.track_m),
        gap_m: mm(c.gap_mm, t.gap_mm, d.gap_m),
        board_m: mm(c.board_mm, t.board_mm, d.board_m),
        spiral_angle_rad: c
            .spiral_angle_deg
            .or(t.spiral_angle_deg)
            .map_or(d.spiral_angle_rad, f64::to_radians),
    }
}

/// The field-model keys of a coil for `[[coil]]`: those that differ from `first`'s (all of its
/// model's keys when `first` is `None`).
fn model_keys_of(c: &TransmitterCoil, first: Option<&TransmitterCoil>) -> CoilDoc {
    let (g, m) = (&c.geometry, c.model);
    let f = first;
    let differs = |mine: f64, theirs: Option<f64>| (Some(mine) != theirs).then_some(mine);
    let solenoid = m == FieldModel::Solenoid;
    let spiral = m == FieldModel::Spiral;
    let fg = f.map(|f| &f.geometry);
    let same_model = f.is_some_and(|f| f.model == m);
    let keep = |on: bool, v: Option<f64>, theirs: Option<f64>| {
        if !on {
            None
        } else if same_model {
            v.and_then(|v| differs(v, theirs))
        } else {
            v
        }
    };
    CoilDoc {
        x_mm: 0.0,
        y_mm: 0.0,
        z_mm: 0.0,
        phi_deg: 0.0,
        theta_deg: 0.0,
        radius_mm: None,
        height_mm: None,
        turns: None,
        current_a: None,
        frequency_hz: None,
        model: (f.map(|f| f.model) != Some(m)).then_some(m),
        layers: keep(solenoid, Some(g.layers as f64), fg.map(|g| g.layers as f64))
            .map(|v| v as u32),
        inner_radius_mm: keep(
            solenoid,
            g.inner_radius_m.map(|r| r * 1e3),
            fg.and_then(|g| g.inner_radius_m.map(|r| r * 1e3)),
        ),
        spiral_turns: keep(
            spiral,
            Some(g.spiral_turns as f64),
            fg.map(|g| g.spiral_turns as f64),
        )
        .map(|v| v as u32),
        side_mm: keep(spiral, Some(g.side_m * 1e3), fg.map(|g| g.side_m * 1e3)),
        track_mm: keep(spiral, Some(g.track_m * 1e3), fg.map(|g| g.track_m * 1e3)),
        gap_mm: keep(spiral, Some(g.gap_m * 1e3), fg.map(|g| g.gap_m * 1e3)),
        board_mm: keep(spiral, Some(g.board_m * 1e3), fg.map(|g| g.board_m * 1e3)),
        spiral_angle_deg: keep(
            spiral,
            Some(g.spiral_angle_rad.to_degrees()),
            fg.map(|g| g.spiral_angle_rad.to_degrees()),
        ),
    }
}

/// The `[transmitter]` field-model keys of the first coil (none for the default dipole).
fn transmitter_model_keys(first: &TransmitterCoil) -> TransmitterDoc {
    let k = model_keys_of(first, None);
    TransmitterDoc {
        model: (first.model != FieldModel::Dipole).then_some(first.model),
        layers: k.layers,
        inner_radius_mm: k.inner_radius_mm,
        spiral_turns: k.spiral_turns,
        side_mm: k.side_mm,
        track_mm: k.track_mm,
        gap_mm: k.gap_mm,
        board_mm: k.board_mm,
        spiral_angle_deg: k.spiral_angle_deg,
        ..TransmitterDoc::default()
    }
}
