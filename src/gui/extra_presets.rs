//! The presets beyond the paper in the preset picker (`anser`: the Anser EMT field generator,
//! `sim::presets::EXTRA_PRESETS`) and its test grid (7 × 7 positions 31.75 mm apart in five
//! layers, `GridSpec::ANSER`, as `--grid anser` of `experiment model-mismatch`) offered as the
//! test volume.

use super::commands::AppCommand;
use super::document::Settings;
use crate::sim::presets::{EXTRA_PRESETS, preset};
use crate::sim::test_volume::GridSpec;
use egui::Ui;

/// The entries of the extra presets, below the paper's (a)–(h).
pub fn extra_presets_ui(current: Option<&str>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    ui.separator();
    for (id, _) in EXTRA_PRESETS {
        let desc = preset(id).map(|l| l.description).unwrap_or_default();
        if ui
            .selectable_label(current == Some(id), format!("({id})  {desc}"))
            .on_hover_text(
                "Beyond the paper (no Table 3 figures); its test grid is offered under Test volume",
            )
            .clicked()
        {
            cmds.push(AppCommand::LoadPreset(id.to_string()));
        }
    }
}

/// Sets `s` to the Anser test grid as a user grid.
pub fn set_anser_grid(s: &mut Settings) {
    let g = GridSpec::ANSER;
    s.paper_grid = false;
    s.grid_min_mm = g.min_mm;
    s.grid_max_mm = g.max_mm();
    s.grid_step_mm = g.step_mm;
}

/// True when `s` holds the Anser test grid.
pub fn is_anser_grid(s: &Settings) -> bool {
    let g = GridSpec::ANSER;
    let near = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9);
    !s.paper_grid
        && near(s.grid_min_mm, g.min_mm)
        && near(s.grid_max_mm, g.max_mm())
        && near(s.grid_step_mm, g.step_mm)
}

/// The *Anser grid* radio button of the test volume; true when it was chosen.
pub fn anser_grid_button_ui(s: &mut Settings, ui: &mut Ui) -> bool {
    let on = is_anser_grid(s);
    let n = GridSpec::ANSER.len();
    if ui
        .radio(on, format!("Anser grid ({n} poses)"))
        .on_hover_text(
            "The Anser EMT test grid: 7 × 7 positions 31.75 mm apart, z = 50 … 250 mm in 50 mm steps",
        )
        .clicked()
        && !on
    {
        set_anser_grid(s);
        return true;
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_anser_grid_is_seven_by_seven_at_its_pitch() {
        let mut s = Settings::default();
        assert!(!is_anser_grid(&s));
        set_anser_grid(&mut s);
        assert!(is_anser_grid(&s));
        let g = s.grid().unwrap();
        assert_eq!(g.count, [7, 7, 5]);
        let v = s.test_volume().unwrap();
        assert_eq!(v.len(), 245);
        let xs: Vec<f64> = (0..7).map(|i| v.poses[i].position.x * 1e3).collect();
        for w in xs.windows(2) {
            assert!((w[1] - w[0] - 31.75).abs() < 1e-9, "{xs:?}");
        }
        assert!((xs[3]).abs() < 1e-9, "centred on x = 0: {xs:?}");
    }
}
