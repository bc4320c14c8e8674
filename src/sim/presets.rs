//! The paper's eight layouts (Table 1), shipped as `presets/a.toml` … `presets/h.toml` and compiled
//! into the binary.

use super::error::{Result, SimError};
use super::layout::Layout;
use super::layout_file::parse_layout;
use std::path::Path;
use std::sync::OnceLock;

/// `(id, file text)` of every preset, in the paper's order.
pub const PRESETS: [(&str, &str); 8] = [
    ("a", include_str!("../../presets/a.toml")),
    ("b", include_str!("../../presets/b.toml")),
    ("c", include_str!("../../presets/c.toml")),
    ("d", include_str!("../../presets/d.toml")),
    ("e", include_str!("../../presets/e.toml")),
    ("f", include_str!("../../presets/f.toml")),
    ("g", include_str!("../../presets/g.toml")),
    ("h", include_str!("../../presets/h.toml")),
];

/// Presets beyond the paper (not in Table 3): the Anser EMT field generator.
pub const EXTRA_PRESETS: [(&str, &str); 1] = [("anser", include_str!("../../presets/anser.toml"))];

/// The ids `a` … `h`.
pub fn preset_ids() -> impl Iterator<Item = &'static str> {
    PRESETS.iter().map(|(id, _)| *id)
}

/// The preset layout `id` (`a` … `h`, or `anser`).
pub fn preset(id: &str) -> Result<Layout> {
    if let Some(k) = EXTRA_PRESETS
        .iter()
        .position(|(p, _)| p.eq_ignore_ascii_case(id))
    {
        static EXTRA: [OnceLock<Layout>; 1] = [const { OnceLock::new() }; 1];
        if let Some(layout) = EXTRA[k].get() {
            return Ok(layout.clone());
        }
        let (name, text) = EXTRA_PRESETS[k];
        let layout = parse_layout(text, Path::new(&format!("presets/{name}.toml")))?;
        return Ok(EXTRA[k].get_or_init(|| layout).clone());
    }
    // Parsed once per preset: the workbench asks every frame whether the layout still equals its
    // preset.
    static PARSED: [OnceLock<Layout>; 8] = [const { OnceLock::new() }; 8];
    let (k, (_, text)) = PRESETS
        .iter()
        .enumerate()
        .find(|(_, (p, _))| p.eq_ignore_ascii_case(id))
        .ok_or_else(|| {
            SimError::invalid(
                "preset",
                format!("unknown preset '{id}'; the presets are a, b, c, d, e, f, g, h and anser"),
            )
        })?;
    if let Some(layout) = PARSED[k].get() {
        return Ok(layout.clone());
    }
    let layout = parse_layout(text, Path::new(&format!("presets/{id}.toml")))?;
    Ok(PARSED[k].get_or_init(|| layout).clone())
}

/// The paper's Table 3 position and orientation figures for preset `id`:
/// `[mean, rms, max, p95]` in mm and in degrees.
pub fn paper_table3(id: &str) -> Option<([f64; 4], [f64; 4])> {
    let i = PRESETS
        .iter()
        .position(|(p, _)| p.eq_ignore_ascii_case(id))?;
    const POS: [[f64; 4]; 8] = [
        [7.98, 17.02, 128.91, 36.19],
        [1.67, 3.41, 31.11, 6.75],
        [0.84, 1.60, 10.16, 3.50],
        [0.61, 1.15, 11.21, 2.59],
        [0.57, 0.80, 6.45, 1.58],
        [0.52, 0.72, 6.73, 1.43],
        [0.24, 0.48, 3.86, 0.97],
        [0.22, 0.31, 1.72, 0.65],
    ];
    const ORI: [[f64; 4]; 8] = [
        [6.49, 19.07, 265.42, 28.18],
        [1.60, 6.29, 78.89, 4.62],
        [0.84, 5.19, 118.68, 2.82],
        [0.50, 1.84, 32.3, 1.78],
        [0.46, 1.61, 28.69, 1.52],
        [0.38, 1.27, 16.61, 1.16],
        [0.32, 1.16, 20.32, 0.97],
        [0.26, 1.03, 17.56, 0.80],
    ];
    Some((POS[i], ORI[i]))
}
