//! Checks of a coil's field-model geometry (README "Field models"): the values a model cannot
//! use are errors naming the coil and the key, located in the file by
//! [`super::layout_file`].

use super::error::{Result, SimError};
use super::field_model::FieldModel;
use super::layout::TransmitterCoil;
use super::spiral::spiral_fits;

/// Checks the keys of `coil`'s model; `k` is the 1-based coil number.
pub fn validate_coil_model(k: usize, coil: &TransmitterCoil) -> Result<()> {
    let g = &coil.geometry;
    let bad =
        |key: &str, reason: String| Err(SimError::invalid(format!("coil {k}: {key}"), reason));
    match coil.model {
        FieldModel::Dipole | FieldModel::Loop => Ok(()),
        FieldModel::Solenoid => {
            if g.layers == 0 {
                return bad("layers", "0 layers; a solenoid needs at least 1".into());
            }
            let turns = coil.turns;
            if turns.fract() != 0.0 || turns < 1.0 || turns > 1e6 {
                return bad(
                    "turns",
                    format!("{turns} turns; a solenoid needs a whole number of turns (1 to 1e6)"),
                );
            }
            if (turns as u64) % g.layers as u64 != 0 {
                return bad(
                    "layers",
                    format!("{} layers do not divide the {turns} turns", g.layers),
                );
            }
            if let Some(r) = g.inner_radius_m
                && !(r.is_finite() && r > 0.0 && r <= coil.radius_m)
            {
                return bad(
                    "inner_radius_mm",
                    format!(
                        "{} mm must be positive and at most the radius {} mm",
                        r * 1e3,
                        coil.radius_m * 1e3
                    ),
                );
            }
            Ok(())
        }
        FieldModel::Spiral => {
            for (key, v) in [
                ("side_mm", g.side_m),
                ("track_mm", g.track_m),
                ("board_mm", g.board_m),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return bad(key, format!("{} must be a positive number", v * 1e3));
                }
            }
            if !(g.gap_m.is_finite() && g.gap_m >= 0.0) {
                return bad(
                    "gap_mm",
                    format!("{} must be zero or positive", g.gap_m * 1e3),
                );
            }
            if !g.spiral_angle_rad.is_finite() {
                return bad("spiral_angle_deg", "not a finite number".into());
            }
            if g.spiral_turns == 0 || g.spiral_turns > 10_000 {
                return bad(
                    "spiral_turns",
                    format!(
                        "{} turns; a spiral needs 1 to 10000 per layer",
                        g.spiral_turns
                    ),
                );
            }
            if !spiral_fits(g) {
                return bad(
                    "spiral_turns",
                    format!(
                        "{} turns x (track {} mm + gap {} mm) do not fit in half the side {} mm",
                        g.spiral_turns,
                        g.track_m * 1e3,
                        g.gap_m * 1e3,
                        g.side_m * 1e3
                    ),
                );
            }
            Ok(())
        }
    }
}
