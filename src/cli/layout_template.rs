//! The commented layout template that `emtsim layout new` writes: every key of the layout file
//! with its default and unit, the coils of the paper's layout (b).
//!
//! The text is generated from the model's defaults and the preset, so it cannot drift from them;
//! a test parses it back and compares it with preset (b). A new key of the layout file adds its
//! line (with its default and unit) to the table it belongs to here.

use crate::sim::Layout;
use crate::sim::SensorCoil;
use crate::sim::constants::{
    FREQUENCY_HZ, TRANSMITTER_HEIGHT_M, TRANSMITTER_RADIUS_M, TRANSMITTER_TURNS,
    transmitter_current_a,
};
use crate::sim::presets::preset;

/// The name written into the template.
pub const TEMPLATE_NAME: &str = "my-layout";

/// A number as TOML text: the shortest text that reads back to the same `f64`, after rounding to
/// 1e-9 of the unit, so that a value that came from a short decimal (−60.0 mm stored as −0.06 m)
/// is written as that decimal again.
fn num(v: f64) -> String {
    let r = (v * 1e9).round() / 1e9;
    let r = if r == 0.0 { 0.0 } else { r }; // no "-0.0"
    format!("{r:?}")
}

/// The template text (TOML with comments).
pub fn template_toml() -> String {
    let b: Layout = preset("b").expect("preset b is built in");
    let s = SensorCoil::default();
    let mut out = format!(
        "\
# An emtsim layout: the transmitter coils, the sensor and the excitation (README \"File formats\").
# Lengths in mm, angles in degrees, everything else in SI units. Every value below is the default,
# from the paper (Li, Hansen, Rose) and its simulator; the coils are the paper's layout (b), Table 1.
# Edit it, then check it with `emtsim layout check --layout FILE`. Unknown keys are errors.

name = \"{TEMPLATE_NAME}\"    # a short name, shown in results (default: the file name)
description = \"the paper's layout (b) as a starting point\"    # one line (default: empty)

# The parameters every coil shares; a [[coil]] table may override radius_mm, height_mm, turns and
# current_a for its coil. The whole table is optional.
[transmitter]
radius_mm = {radius}    # R_t, coil radius, mm (> 0)
height_mm = {height}    # D_t, coil height, mm (> 0); for the spacing rule (eq. 11) and drawing
turns = {turns}    # N_t, turns (> 0)
current_a = {current}    # I_t, current amplitude, A (> 0): 1 V x 10.9 / |14.8 + j 2 pi 1 kHz 1.165 mH| ohm
frequency_hz = {freq}    # f, excitation frequency of all coils, Hz (> 0)

# The sensor coil (eq. 3). The whole table is optional.
[sensor]
radius_mm = {s_radius}    # R_s, sensor coil radius, mm (> 0)
turns = {s_turns}    # N_s, turns (> 0)
core_permeability = {s_mu}    # mu_core, relative permeability of the core (> 0)
amplifier_gain = {s_gain}    # G, amplifier gain (> 0)

# One [[coil]] table per transmitter coil, in channel order (u1_v, u2_v, ... in the CSV files);
# at least 5 coils, no two at one place; the spacing rule of eq. 11 asks for centres at least
# L_min = sqrt(R_t^2 + (D_t/2)^2) = 21.2 mm apart (`emtsim layout check` lists the pairs closer).
# The axis is (sin theta cos phi, sin theta sin phi, cos theta).
",
        radius = num(TRANSMITTER_RADIUS_M * 1e3),
        height = num(TRANSMITTER_HEIGHT_M * 1e3),
        turns = num(TRANSMITTER_TURNS),
        current = num_exact(transmitter_current_a()),
        freq = num(FREQUENCY_HZ),
        s_radius = num(s.radius_m * 1e3),
        s_turns = num(s.turns),
        s_mu = num(s.core_permeability),
        s_gain = num_exact(s.amplifier_gain),
    );
    for (i, c) in b.coils.iter().enumerate() {
        out += &format!(
            "\n[[coil]]    # coil {k}\nx_mm = {x}    # centre, mm\ny_mm = {y}\nz_mm = {z}\n\
             phi_deg = {phi}    # yaw, degrees\ntheta_deg = {theta}    # pitch, degrees\n",
            k = i + 1,
            x = num(c.position.x * 1e3),
            y = num(c.position.y * 1e3),
            z = num(c.position.z * 1e3),
            phi = num(c.phi.to_degrees()),
            theta = num(c.theta.to_degrees()),
        );
        if i == 0 {
            out += &format!(
                "# radius_mm = {}    # per-coil overrides of [transmitter], optional\n\
                 # height_mm = {}\n# turns = {}\n# current_a = {}\n",
                num(TRANSMITTER_RADIUS_M * 1e3),
                num(TRANSMITTER_HEIGHT_M * 1e3),
                num(TRANSMITTER_TURNS),
                num_exact(transmitter_current_a()),
            );
        }
    }
    out
}

/// A computed constant (the current, the gain) with all its digits: the shortest text that reads
/// back to the same `f64`.
fn num_exact(v: f64) -> String {
    format!("{v:?}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::layout_file::parse_layout;
    use std::path::Path;

    #[test]
    fn the_template_parses_back_to_preset_b_and_the_defaults() {
        let text = template_toml();
        let parsed = parse_layout(&text, Path::new("template.toml")).unwrap();
        let b = preset("b").unwrap();
        assert_eq!(parsed.name, TEMPLATE_NAME);
        // Bit for bit the preset, whose file has no [transmitter] or [sensor] table: the
        // template's written defaults are the loader's defaults.
        assert_eq!(parsed.coils, b.coils);
        assert_eq!(parsed.sensor, b.sensor);
        assert_eq!(parsed.frequency_hz, b.frequency_hz);
        // And the model's constants, to rounding of the mm conversion.
        let c = &parsed.coils[0];
        assert!((c.radius_m - TRANSMITTER_RADIUS_M).abs() < 1e-15);
        assert!((c.height_m - TRANSMITTER_HEIGHT_M).abs() < 1e-15);
        assert_eq!(c.turns, TRANSMITTER_TURNS);
        assert_eq!(c.current_a, transmitter_current_a());
        assert_eq!(parsed.sensor, SensorCoil::default());
        assert_eq!(parsed.frequency_hz, FREQUENCY_HZ);
    }

    #[test]
    fn every_key_of_the_template_has_a_comment() {
        for line in template_toml().lines() {
            let l = line.trim();
            if l.is_empty() || l.starts_with('#') {
                continue;
            }
            let is_table = l.starts_with('[');
            let is_continuation_key = ["y_mm", "z_mm"].iter().any(|k| l.starts_with(k));
            assert!(
                is_table || is_continuation_key || l.contains(" # "),
                "no comment: {line}"
            );
        }
    }

    #[test]
    fn the_commented_overrides_parse_when_uncommented() {
        let text = template_toml()
            .replace("# radius_mm = ", "radius_mm = ")
            .replace("# height_mm = ", "height_mm = ");
        let text = text
            .replace("# turns = ", "turns = ")
            .replace("# current_a = ", "current_a = ");
        let parsed = parse_layout(&text, Path::new("t.toml")).unwrap();
        assert_eq!(parsed.coils, preset("b").unwrap().coils);
    }
}
