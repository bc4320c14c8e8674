//! The field-model picker of the Transmitter section: the model of every coil (`model` in
//! `[transmitter]`), its geometry keys (solenoid: layers, inner radius; spiral: turns per layer,
//! side, track, gap, board, rotation) in mm, turns and degrees, and the override of the selected
//! coil (`model` in its `[[coil]]`). Every change is one [`AppCommand::EditLayout`] (undoable);
//! the core's typed check (`sim::coil_validation`) marks a geometry that cannot be built.

use super::commands::AppCommand;
use super::layout_panel::number_field;
use super::panel_context::PanelContext;
use crate::sim::coil_validation::validate_coil_model;
use crate::sim::field_model::{CoilGeometry, FieldModel};
use crate::sim::{Layout, TransmitterCoil};
use egui::{RichText, Ui};

/// One-line description of a model, for the picker's tooltips.
pub fn model_hint(model: FieldModel) -> &'static str {
    match model {
        FieldModel::Dipole => "the paper's point dipole, moment π N_t I_t R_t²",
        FieldModel::Loop => "all N_t turns as one circular filament of radius R_t (exact)",
        FieldModel::Solenoid => "N_t circular turns over the height D_t, in radial layers",
        FieldModel::Spiral => "a printed two-layer square spiral (Anser EMT), straight filaments",
    }
}

/// A geometry key of a model as shown in the picker: its file key, label and display value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeometryKey {
    /// The key of the layout file (and of the core's error messages).
    pub key: &'static str,
    /// The label with its unit.
    pub label: &'static str,
}

/// The geometry keys of `model` (none for the dipole and the loop).
pub fn geometry_keys(model: FieldModel) -> &'static [GeometryKey] {
    const SOLENOID: [GeometryKey; 2] = [
        GeometryKey {
            key: "layers",
            label: "layers",
        },
        GeometryKey {
            key: "inner_radius_mm",
            label: "inner radius (mm)",
        },
    ];
    const SPIRAL: [GeometryKey; 6] = [
        GeometryKey {
            key: "spiral_turns",
            label: "turns per layer",
        },
        GeometryKey {
            key: "side_mm",
            label: "side (mm)",
        },
        GeometryKey {
            key: "track_mm",
            label: "track (mm)",
        },
        GeometryKey {
            key: "gap_mm",
            label: "gap (mm)",
        },
        GeometryKey {
            key: "board_mm",
            label: "board (mm)",
        },
        GeometryKey {
            key: "spiral_angle_deg",
            label: "rotation (°)",
        },
    ];
    match model {
        FieldModel::Solenoid => &SOLENOID,
        FieldModel::Spiral => &SPIRAL,
        _ => &[],
    }
}

/// The display value of `key` of a coil (mm, turns, degrees); the inner radius defaults to R_t.
pub fn geometry_value(coil: &TransmitterCoil, key: &str) -> f64 {
    let g = &coil.geometry;
    match key {
        "layers" => g.layers as f64,
        "inner_radius_mm" => g.inner_radius_m.unwrap_or(coil.radius_m) * 1e3,
        "spiral_turns" => g.spiral_turns as f64,
        "side_mm" => g.side_m * 1e3,
        "track_mm" => g.track_m * 1e3,
        "gap_mm" => g.gap_m * 1e3,
        "board_mm" => g.board_m * 1e3,
        "spiral_angle_deg" => g.spiral_angle_rad.to_degrees(),
        _ => f64::NAN,
    }
}

/// Sets `key` of a geometry from its display value (integers rounded; the inner radius equal to
/// R_t is stored as the default, a thin winding).
pub fn set_geometry_value(geometry: &mut CoilGeometry, radius_m: f64, key: &str, v: f64) {
    let count = |v: f64| v.round().clamp(0.0, u32::MAX as f64) as u32;
    match key {
        "layers" => geometry.layers = count(v),
        "inner_radius_mm" => {
            let r = v * 1e-3;
            geometry.inner_radius_m = ((r - radius_m).abs() > 1e-12).then_some(r);
        }
        "spiral_turns" => geometry.spiral_turns = count(v),
        "side_mm" => geometry.side_m = v * 1e-3,
        "track_mm" => geometry.track_m = v * 1e-3,
        "gap_mm" => geometry.gap_m = v * 1e-3,
        "board_mm" => geometry.board_m = v * 1e-3,
        "spiral_angle_deg" => geometry.spiral_angle_rad = v.to_radians(),
        _ => {}
    }
}

/// The first coil whose model geometry the core rejects, with the core's message.
pub fn model_problem(layout: &Layout) -> Option<(usize, String)> {
    layout.coils.iter().enumerate().find_map(|(i, c)| {
        validate_coil_model(i + 1, c)
            .err()
            .map(|e| (i, e.to_string()))
    })
}

/// The layout with every coil under `model`, keeping each coil's geometry.
pub fn with_every_coil(layout: &Layout, model: FieldModel) -> Layout {
    let mut l = layout.clone();
    for c in &mut l.coils {
        c.model = model;
    }
    l
}

fn model_combo_ui(
    ui: &mut Ui,
    id: &str,
    label: &str,
    shown: &str,
    current: Option<FieldModel>,
) -> Option<FieldModel> {
    let label = ui.label(label);
    let mut picked = None;
    egui::ComboBox::from_id_salt(id)
        .selected_text(shown)
        .width(100.0)
        .show_ui(ui, |ui| {
            for m in FieldModel::ALL {
                if ui
                    .selectable_label(current == Some(m), m.name())
                    .on_hover_text(model_hint(m))
                    .clicked()
                    && current != Some(m)
                {
                    picked = Some(m);
                }
            }
        })
        .response
        .labelled_by(label.id)
        .on_hover_text("Field model of the coil (README \"Field models\")");
    picked
}

/// The geometry rows of `coil`'s model; returns the new geometry and the merge id on a change.
fn geometry_rows_ui(
    ui: &mut Ui,
    coil: &TransmitterCoil,
    prefix: &str,
) -> Option<(CoilGeometry, egui::Id)> {
    let mut out = None;
    for k in geometry_keys(coil.model) {
        ui.label(k.label);
        let mut v = geometry_value(coil, k.key);
        let (speed, range) = match k.key {
            "layers" | "spiral_turns" => (1.0, 1.0..=10_000.0),
            "spiral_angle_deg" => (1.0, -360.0..=360.0),
            "gap_mm" => (0.01, 0.0..=100.0),
            _ => (0.05, 0.001..=1000.0),
        };
        let r = number_field(
            ui,
            &mut v,
            speed,
            range,
            &format!("{prefix} {}", k.label),
            80.0,
        );
        if r.changed() {
            let mut g = coil.geometry.clone();
            set_geometry_value(&mut g, coil.radius_m, k.key, v);
            out = Some((g, r.id));
        }
        ui.end_row();
    }
    out
}

/// Draws the picker (inside the Transmitter section).
pub fn field_model_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let layout = &cx.doc.layout;
    let Some(first) = layout.coils.first() else {
        return;
    };
    let uniform = layout.coils.iter().all(|c| c.model == first.model);
    egui::Grid::new("field-model-grid")
        .num_columns(2)
        .show(ui, |ui| {
            let shown = if uniform { first.model.name() } else { "mixed" };
            let current = uniform.then_some(first.model);
            if let Some(m) = model_combo_ui(
                ui,
                "field-model-all",
                "field model (every coil)",
                shown,
                current,
            ) {
                cmds.push(AppCommand::EditLayout {
                    layout: Box::new(with_every_coil(layout, m)),
                    merge: None,
                });
            }
            ui.end_row();
            // The geometry of the shared model, shown as coil 1's and set on every coil of it.
            if let Some((g, id)) = geometry_rows_ui(ui, first, "every coil") {
                let mut l = layout.clone();
                for c in l.coils.iter_mut().filter(|c| c.model == first.model) {
                    c.geometry = g.clone();
                }
                cmds.push(AppCommand::EditLayout {
                    layout: Box::new(l),
                    merge: Some(id),
                });
            }
        });
    if !uniform {
        ui.label(
            RichText::new(
                "The coils differ; a geometry edit here applies to the coils of coil 1's model.",
            )
            .small()
            .weak(),
        );
    }
    ui.add_space(4.0);
    match cx
        .ui_state
        .selected_coil
        .and_then(|i| Some((i, layout.coils.get(i)?)))
    {
        Some((i, coil)) => {
            ui.label(RichText::new(format!("Coil {} (override)", i + 1)).strong());
            egui::Grid::new("coil-model-grid")
                .num_columns(2)
                .show(ui, |ui| {
                    if let Some(m) = model_combo_ui(
                        ui,
                        "field-model-coil",
                        &format!("field model (coil {})", i + 1),
                        coil.model.name(),
                        Some(coil.model),
                    ) {
                        let mut c = coil.clone();
                        c.model = m;
                        cmds.push(AppCommand::EditCoil {
                            index: i,
                            coil: c,
                            merge: None,
                        });
                    }
                    ui.end_row();
                    if let Some((g, id)) = geometry_rows_ui(ui, coil, &format!("coil {}", i + 1)) {
                        let mut c = coil.clone();
                        c.geometry = g;
                        cmds.push(AppCommand::EditCoil {
                            index: i,
                            coil: c,
                            merge: Some(id),
                        });
                    }
                });
        }
        None => {
            ui.label(
                RichText::new("Select a coil to give it its own model.")
                    .small()
                    .weak(),
            );
        }
    }
    if let Some((_, text)) = model_problem(layout) {
        ui.colored_label(ui.visuals().error_fg_color, format!("Error: {text}"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::presets::preset;

    #[test]
    fn geometry_values_round_trip_in_display_units() {
        let mut c = preset("anser").unwrap().coils[1].clone();
        for k in geometry_keys(FieldModel::Spiral)
            .iter()
            .chain(geometry_keys(FieldModel::Solenoid))
        {
            let v = geometry_value(&c, k.key);
            let mut g = c.geometry.clone();
            set_geometry_value(&mut g, c.radius_m, k.key, v + 1.0);
            c.geometry = g;
            let back = geometry_value(&c, k.key);
            assert!(
                (back - (v + 1.0)).abs() < 1e-9,
                "{}: {v} + 1 → {back}",
                k.key
            );
        }
        // Anser: 25 turns, side 70 mm, rotation 45° on coil 2 (presets/anser.toml) — before +1.
        let a = &preset("anser").unwrap().coils[1];
        assert_eq!(geometry_value(a, "spiral_turns"), 25.0);
        assert!((geometry_value(a, "side_mm") - 70.0).abs() < 1e-9);
        assert!((geometry_value(a, "spiral_angle_deg") - 45.0).abs() < 1e-9);
    }

    #[test]
    fn a_spiral_that_does_not_fit_is_the_cores_error_on_its_coil() {
        let mut l = with_every_coil(&preset("b").unwrap(), FieldModel::Spiral);
        assert_eq!(model_problem(&l), None, "70 mm default side fits 25 turns");
        l.coils[2].geometry.side_m = 0.030; // 2 × 25 × 0.75 mm = 37.5 mm > 30 mm
        let (i, text) = model_problem(&l).unwrap();
        assert_eq!(i, 2);
        assert!(text.starts_with("coil 3: spiral_turns"), "{text}");
        // The same error blocks the layout (the worker is not asked).
        assert!(l.validate().is_err());
        // Layers that do not divide the turns (207 = 3² × 23): layers 2 is rejected.
        let mut l = with_every_coil(&preset("b").unwrap(), FieldModel::Solenoid);
        l.coils[0].geometry.layers = 2;
        assert!(model_problem(&l).unwrap().1.contains("layers"));
        l.coils[0].geometry.layers = 3;
        assert_eq!(model_problem(&l), None);
    }
}
