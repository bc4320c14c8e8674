//! What `emtsim layout check` reports about a valid layout: its parts, the spacing rule of eq. 11,
//! the optimiser's region constraints, and warnings.
//!
//! The report is data, so that each part of a layout is one entry:
//! - [`SECTIONS`]: one function per part (coils, transmitter, sensor, spacing, regions); each gives
//!   a [`Section`] with the lines for people and the JSON value for scripts. A new part of the
//!   layout (a field model, a distorter, a multi-coil sensor) adds one line there.
//! - [`COIL_COLUMNS`]: the columns of the coil table, the same in the text and in the JSON; a new
//!   per-coil value adds one line there.
//! - [`CHECKS`] (in `layout_warnings.rs`): the warnings, one function each; a new warning adds
//!   one line there.
//!
//! Lengths are mm and angles degrees, as in the layout file.

pub use super::layout_warnings::{CHECKS, Warning};
use crate::experiments::layout_constraints::{
    LayoutConstraints, Region, TABLE1_TOLERANCE_M, distance_to_box,
};
use crate::sim::constants::{FREQUENCY_HZ, TRANSMITTER_HEIGHT_M, TRANSMITTER_RADIUS_M};
use crate::sim::constants::{TRANSMITTER_TURNS, transmitter_current_a};
use crate::sim::test_volume::GridSpec;
use crate::sim::{Layout, SensorCoil, TransmitterCoil};
use glam::DVec3;
use serde_json::{Value, json};

/// One part of the report: a heading and lines for people, a key and a value for the JSON.
#[derive(Clone, Debug, PartialEq)]
pub struct Section {
    /// The JSON key of the section (`coils`, `sensor`, …).
    pub key: &'static str,
    /// The heading of the text.
    pub title: String,
    /// The lines below the heading.
    pub lines: Vec<String>,
    /// The section in the JSON object.
    pub json: Value,
}

/// The sections of the report, in order (module documentation).
pub const SECTIONS: &[fn(&Layout) -> Section] = &[
    coils_section,
    transmitter_section,
    sensor_section,
    spacing_section,
    regions_section,
];

/// One column of the coil table: the JSON key (also the header), the decimals shown in the text,
/// and the value of a coil.
pub struct CoilColumn {
    /// Key in the JSON and header of the text column.
    pub key: &'static str,
    /// Decimals of the numbers in the text.
    pub decimals: usize,
    /// The value of one coil: a number, an array of numbers or a string.
    pub value: fn(&TransmitterCoil) -> Value,
}

/// The columns of the coil table (module documentation).
pub const COIL_COLUMNS: &[CoilColumn] = &[
    CoilColumn {
        key: "x_mm",
        decimals: 2,
        value: |c| json!(c.position.x * 1e3),
    },
    CoilColumn {
        key: "y_mm",
        decimals: 2,
        value: |c| json!(c.position.y * 1e3),
    },
    CoilColumn {
        key: "z_mm",
        decimals: 2,
        value: |c| json!(c.position.z * 1e3),
    },
    CoilColumn {
        key: "phi_deg",
        decimals: 2,
        value: |c| json!(c.phi.to_degrees()),
    },
    CoilColumn {
        key: "theta_deg",
        decimals: 2,
        value: |c| json!(c.theta.to_degrees()),
    },
    CoilColumn {
        key: "axis",
        decimals: 3,
        value: |c| json!(c.axis().to_array()),
    },
    CoilColumn {
        key: "radius_mm",
        decimals: 2,
        value: |c| json!(c.radius_m * 1e3),
    },
    CoilColumn {
        key: "height_mm",
        decimals: 2,
        value: |c| json!(c.height_m * 1e3),
    },
    CoilColumn {
        key: "turns",
        decimals: 0,
        value: |c| json!(c.turns),
    },
    CoilColumn {
        key: "current_a",
        decimals: 5,
        value: |c| json!(c.current_a),
    },
    CoilColumn {
        key: "moment_a_m2",
        decimals: 4,
        value: |c| json!(c.moment_magnitude()),
    },
];

/// The whole report of a valid layout: every section, then every warning.
pub fn check_layout(layout: &Layout) -> (Vec<Section>, Vec<Warning>) {
    let sections = SECTIONS.iter().map(|s| s(layout)).collect();
    let warnings = CHECKS.iter().flat_map(|c| c(layout)).collect();
    (sections, warnings)
}

/// The report as text: a line on the layout, each section, then the warnings.
pub fn report_text(layout: &Layout, source: &str) -> String {
    let (sections, warnings) = check_layout(layout);
    let mut out = format!("layout {} ({source}): valid\n", layout.name);
    if !layout.description.is_empty() {
        out += &format!("{}\n", layout.description);
    }
    for s in &sections {
        out += &format!("\n{}\n", s.title);
        for l in &s.lines {
            out += &format!("  {l}\n");
        }
    }
    out += "\n";
    if warnings.is_empty() {
        out += "warnings: none\n";
    } else {
        for w in &warnings {
            out += &format!("warning: {}\n", w.message);
        }
    }
    out
}

/// The report as one JSON object: `valid`, `name`, `description`, `source`, one key per section,
/// and `warnings` (an array of [`Warning::to_json`]).
pub fn report_json(layout: &Layout, source: &str) -> Value {
    let (sections, warnings) = check_layout(layout);
    let mut v = json!({
        "valid": true,
        "name": layout.name,
        "description": layout.description,
        "source": source,
    });
    for s in sections {
        v[s.key] = s.json;
    }
    v["warnings"] = Value::Array(warnings.iter().map(Warning::to_json).collect());
    v
}

/// A value of a [`CoilColumn`] as text.
fn cell(value: &Value, decimals: usize) -> String {
    match value {
        Value::Number(n) => {
            let text = format!("{:.*}", decimals, n.as_f64().unwrap_or(f64::NAN));
            // No "-0.000" for a value that rounds to zero.
            match text.strip_prefix('-') {
                Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
                _ => text,
            }
        }
        Value::Array(a) => {
            let parts: Vec<String> = a.iter().map(|x| cell(x, decimals)).collect();
            format!("({})", parts.join(","))
        }
        Value::String(s) => s.clone(),
        Value::Null => "-".into(),
        other => other.to_string(),
    }
}

/// The coils in channel order: position, axis angles and unit axis, size, turns, current, moment.
pub fn coils_section(layout: &Layout) -> Section {
    let rows: Vec<Vec<Value>> = layout
        .coils
        .iter()
        .map(|c| COIL_COLUMNS.iter().map(|col| (col.value)(c)).collect())
        .collect();
    let text: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            r.iter()
                .zip(COIL_COLUMNS)
                .map(|(v, col)| cell(v, col.decimals))
                .collect()
        })
        .collect();
    let width = |k: usize| {
        text.iter()
            .map(|r| r[k].len())
            .chain([COIL_COLUMNS[k].key.len()])
            .max()
            .unwrap_or(0)
    };
    let widths: Vec<usize> = (0..COIL_COLUMNS.len()).map(width).collect();
    let line = |cells: Vec<&str>, index: &str| {
        let mut l = format!("{index:>4}");
        for (c, w) in cells.iter().zip(&widths) {
            l += &format!("  {c:>w$}");
        }
        l
    };
    let mut lines = vec![line(COIL_COLUMNS.iter().map(|c| c.key).collect(), "coil")];
    for (i, r) in text.iter().enumerate() {
        lines.push(line(
            r.iter().map(String::as_str).collect(),
            &(i + 1).to_string(),
        ));
    }
    let json = rows
        .into_iter()
        .enumerate()
        .map(|(i, r)| {
            let mut o = serde_json::Map::new();
            o.insert("coil".into(), json!(i + 1));
            for (v, col) in r.into_iter().zip(COIL_COLUMNS) {
                o.insert(col.key.into(), v);
            }
            Value::Object(o)
        })
        .collect();
    Section {
        key: "coils",
        title: format!(
            "coils ({}, in channel order; axis = (sin θ cos φ, sin θ sin φ, cos θ))",
            layout.coils.len()
        ),
        lines,
        json: Value::Array(json),
    }
}

/// Whether every coil has the same value of `f`.
fn uniform(layout: &Layout, f: fn(&TransmitterCoil) -> f64) -> Option<f64> {
    let first = f(layout.coils.first()?);
    layout.coils.iter().all(|c| f(c) == first).then_some(first)
}

/// The excitation and the coil parameters shared by all coils (or that they differ).
pub fn transmitter_section(layout: &Layout) -> Section {
    // (key, value of a coil in SI, the paper's value, factor to the key's unit)
    type Param = (&'static str, fn(&TransmitterCoil) -> f64, f64, f64);
    let params: [Param; 4] = [
        ("radius_mm", |c| c.radius_m, TRANSMITTER_RADIUS_M, 1e3),
        ("height_mm", |c| c.height_m, TRANSMITTER_HEIGHT_M, 1e3),
        ("turns", |c| c.turns, TRANSMITTER_TURNS, 1.0),
        ("current_a", |c| c.current_a, transmitter_current_a(), 1.0),
    ];
    let mut json = json!({
        "frequency_hz": layout.frequency_hz,
        "paper_frequency": layout.frequency_hz == FREQUENCY_HZ,
    });
    let mut lines = vec![format!(
        "frequency_hz = {}{}",
        layout.frequency_hz,
        if layout.frequency_hz == FREQUENCY_HZ {
            " (the paper's)"
        } else {
            ""
        }
    )];
    for (key, f, paper, scale) in params {
        match uniform(layout, f) {
            Some(v) => {
                json[key] = json!(v * scale);
                let own = if (v - paper).abs() <= 1e-12 * paper.abs() {
                    " (the paper's)"
                } else {
                    ""
                };
                lines.push(format!("{key} = {}{own}, every coil", v * scale));
            }
            None => {
                json[key] = Value::Null;
                lines.push(format!("{key}: differs between coils (see the coil table)"));
            }
        }
    }
    Section {
        key: "transmitter",
        title: "transmitter".into(),
        lines,
        json,
    }
}

/// The sensor coil: radius, turns, core, gain, and the resulting volts per tesla (eq. 3).
pub fn sensor_section(layout: &Layout) -> Section {
    let s = &layout.sensor;
    let paper = *s == SensorCoil::default();
    let vpt = s.volts_per_tesla(layout.frequency_hz);
    Section {
        key: "sensor",
        title: format!("sensor{}", if paper { " (the paper's)" } else { "" }),
        lines: vec![
            format!("radius_mm = {}, turns = {}", s.radius_m * 1e3, s.turns),
            format!(
                "core_permeability = {}, amplifier_gain = {}",
                s.core_permeability, s.amplifier_gain
            ),
            format!(
                "{vpt:.6e} V per T of B along the sensor axis at {} Hz (eq. 3)",
                layout.frequency_hz
            ),
        ],
        json: json!({
            "radius_mm": s.radius_m * 1e3,
            "turns": s.turns,
            "core_permeability": s.core_permeability,
            "amplifier_gain": s.amplifier_gain,
            "volts_per_tesla": vpt,
            "paper_defaults": paper,
        }),
    }
}

/// `L_min` of eq. 11 for the layout (the largest coil's) and the limit with Table 1's tolerance.
pub(crate) fn l_min(layout: &Layout) -> (f64, f64) {
    let l = layout
        .coils
        .iter()
        .map(TransmitterCoil::min_spacing_m)
        .fold(0.0, f64::max);
    (l, l - TABLE1_TOLERANCE_M)
}

/// The pairs of coils (1-based) whose centres are closer than `L_min`, with their distance (m).
pub(crate) fn close_pairs(layout: &Layout) -> Vec<(usize, usize, f64)> {
    let (_, limit) = l_min(layout);
    let c = &layout.coils;
    let mut out = Vec::new();
    for i in 0..c.len() {
        for j in i + 1..c.len() {
            let d = c[i].position.distance(c[j].position);
            if d < limit {
                out.push((i + 1, j + 1, d));
            }
        }
    }
    out
}

/// The paper's test-volume box (min, max), metres.
pub(crate) fn test_volume() -> (DVec3, DVec3) {
    GridSpec::PAPER.bounds_m()
}

/// The spacing rule of eq. 11: `L_min = √(R_t² + (D_t/2)²)`, the closest pair, the pairs closer
/// than `L_min` and each coil's distance to the test volume.
pub fn spacing_section(layout: &Layout) -> Section {
    let (l, _) = l_min(layout);
    let c = &layout.coils;
    let mut closest: Option<(usize, usize, f64)> = None;
    for i in 0..c.len() {
        for j in i + 1..c.len() {
            let d = c[i].position.distance(c[j].position);
            if closest.is_none_or(|(_, _, best)| d < best) {
                closest = Some((i + 1, j + 1, d));
            }
        }
    }
    let pairs = close_pairs(layout);
    let (lo, hi) = test_volume();
    let to_volume: Vec<f64> = c
        .iter()
        .map(|c| distance_to_box(c.position, lo, hi) * 1e3)
        .collect();
    let mut lines = vec![format!(
        "L_min = sqrt(R_t^2 + (D_t/2)^2) = {:.3} mm; distances within {} mm of it pass (Table 1's resolution)",
        l * 1e3,
        TABLE1_TOLERANCE_M * 1e3
    )];
    if let Some((i, j, d)) = closest {
        lines.push(format!(
            "closest pair: coils {i} and {j}, {:.3} mm apart",
            d * 1e3
        ));
    }
    if pairs.is_empty() {
        lines.push("no pair of coils is closer than L_min".into());
    }
    for (i, j, d) in &pairs {
        lines.push(format!(
            "coils {i} and {j}: {:.3} mm apart, closer than L_min",
            d * 1e3
        ));
    }
    let nearest = to_volume
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1));
    if let Some((k, d)) = nearest {
        lines.push(format!(
            "nearest coil to the test volume [{:.0},{:.0}]x[{:.0},{:.0}]x[{:.0},{:.0}] mm: coil {}, {d:.3} mm",
            lo.x * 1e3,
            hi.x * 1e3,
            lo.y * 1e3,
            hi.y * 1e3,
            lo.z * 1e3,
            hi.z * 1e3,
            k + 1
        ));
    }
    Section {
        key: "spacing",
        title: "spacing rule (eq. 11)".into(),
        lines,
        json: json!({
            "l_min_mm": l * 1e3,
            "tolerance_mm": TABLE1_TOLERANCE_M * 1e3,
            "closest_pair": closest.map(|(i, j, d)| json!({"coils": [i, j], "distance_mm": d * 1e3})),
            "pairs_closer_than_l_min": pairs
                .iter()
                .map(|(i, j, d)| json!({"coils": [i, j], "distance_mm": d * 1e3}))
                .collect::<Vec<_>>(),
            "distance_to_test_volume_mm": to_volume,
        }),
    }
}

/// The constraints of the layout optimiser's two regions (eq. 11 and the region bounds), as
/// `emtsim optimize` checks them.
pub fn regions_section(layout: &Layout) -> Section {
    let mut lines = Vec::new();
    let mut json = serde_json::Map::new();
    for region in Region::ALL {
        let v = LayoutConstraints::for_region(region, layout).violations(layout);
        if v.is_empty() {
            lines.push(format!("{region}: all constraints satisfied"));
        } else {
            lines.push(format!("{region}: {} constraint(s) violated", v.len()));
            lines.extend(v.iter().map(|s| format!("  {s}")));
        }
        json.insert(
            region.name().into(),
            json!({"satisfied": v.is_empty(), "violations": v}),
        );
    }
    Section {
        key: "regions",
        title: "optimiser regions (emtsim optimize --region)".into(),
        lines,
        json: Value::Object(json),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::presets::{preset, preset_ids};

    fn checks(layout: &Layout) -> Vec<&'static str> {
        check_layout(layout).1.iter().map(|w| w.check).collect()
    }

    #[test]
    fn the_presets_warn_only_where_they_should() {
        // (a) is planar with parallel axes ((e) has parallel axes, but around the volume); no
        // preset has overlapping coils or coils in or next to the test volume.
        for id in preset_ids() {
            let w = checks(&preset(id).unwrap());
            if id == "a" {
                assert_eq!(w, ["planar_parallel_axes"], "{id}");
            } else {
                assert!(w.is_empty(), "{id}: {w:?}");
            }
        }
    }

    #[test]
    fn a_coil_moved_next_to_another_is_a_close_pair_at_its_distance() {
        let mut l = preset("b").unwrap();
        // Coil 2 at 15 mm from coil 1 along x: closer than L_min = 21.21 mm.
        l.coils[1].position = l.coils[0].position + DVec3::new(0.015, 0.0, 0.0);
        let (sections, warnings) = check_layout(&l);
        let spacing = sections.iter().find(|s| s.key == "spacing").unwrap();
        let pairs = spacing.json["pairs_closer_than_l_min"].as_array().unwrap();
        assert_eq!(pairs.len(), 1);
        assert_eq!(pairs[0]["coils"], json!([1, 2]));
        assert!((pairs[0]["distance_mm"].as_f64().unwrap() - 15.0).abs() < 1e-9);
        let l_min = (15.0f64.powi(2) + 15.0f64.powi(2)).sqrt();
        assert!((spacing.json["l_min_mm"].as_f64().unwrap() - l_min).abs() < 1e-9);
        assert!(
            warnings
                .iter()
                .any(|w| w.check == "coils_closer_than_l_min" && w.coils == [1, 2])
        );
    }

    #[test]
    fn a_coil_in_the_volume_or_below_the_plane_facing_down_is_warned_about() {
        let mut l = preset("b").unwrap();
        l.coils[2].position = DVec3::new(0.0, 0.0, 0.3); // the centre of the test volume
        l.coils[4].position.z = -0.05;
        l.coils[4].theta = 170f64.to_radians(); // axis mostly -z, away from the volume
        l.coils[5].position = DVec3::new(0.0, 0.0, 0.040); // 10 mm below the volume's bottom
        let w = check_layout(&l).1;
        let find = |check: &str| -> Vec<Vec<usize>> {
            w.iter()
                .filter(|x| x.check == check)
                .map(|x| x.coils.clone())
                .collect()
        };
        assert_eq!(find("coil_inside_test_volume"), [vec![3]]);
        assert_eq!(find("coil_below_plane_facing_away"), [vec![5]]);
        assert_eq!(find("coil_near_test_volume"), [vec![6]]);
    }

    #[test]
    fn the_coil_table_has_one_row_per_coil_and_one_column_per_entry() {
        let l = preset("h").unwrap();
        let s = coils_section(&l);
        assert_eq!(s.lines.len(), l.coils.len() + 1);
        let rows = s.json.as_array().unwrap();
        assert_eq!(rows.len(), l.coils.len());
        for (row, c) in rows.iter().zip(&l.coils) {
            assert_eq!(row.as_object().unwrap().len(), COIL_COLUMNS.len() + 1);
            assert_eq!(row["x_mm"].as_f64().unwrap(), c.position.x * 1e3);
            let axis: Vec<f64> = row["axis"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert!((DVec3::from_slice(&axis) - c.axis()).length() < 1e-15);
        }
    }
}
