//! The 6-DOF part of the sensor section: the coils of a 6-DOF sensor (`[[sensor.coil]]`), each
//! with its axis φ, θ (degrees) and its offset (mm) in the sensor frame, buttons to add and
//! remove coils, and the core's check (`SensorCoilPlacement::check_all`): with every axis parallel
//! the roll cannot be measured, which is marked in red. Edits are [`AppCommand::EditLayout`]s
//! (undoable). The live Monte-Carlo and CRLB maps and the summary are then the 6-DOF sensor's
//! (`gui::sixdof_map`), and so are the distortion and model-error maps.

use super::commands::AppCommand;
use super::layout_panel::number_field;
use crate::sim::Layout;
use crate::sim::sensor_coils::{SensorCoilDoc, SensorCoilPlacement};
use egui::{RichText, Ui};

/// The two coils a 5-DOF sensor becomes when made 6-DOF: axes ±5° from z (10° apart, as
/// Anser's sensor and `presets/b-6dof.toml`), centres 2 mm either side of the origin.
pub fn default_six_dof_coils() -> Vec<SensorCoilPlacement> {
    vec![
        SensorCoilPlacement::from_mm_deg(0.0, 5.0, [0.0, 0.0, -2.0]),
        SensorCoilPlacement::from_mm_deg(180.0, 5.0, [0.0, 0.0, 2.0]),
    ]
}

/// The coil added by *+ coil*: 10° from z, a quarter turn on from the last coil's φ, 2 mm
/// beyond its offset.
pub fn next_coil(coils: &[SensorCoilPlacement]) -> SensorCoilPlacement {
    let last = coils.last().map(SensorCoilDoc::of);
    let (phi, z) = last.map_or((0.0, 0.0), |d| (d.axis_phi_deg + 90.0, d.offset_z_mm + 2.0));
    SensorCoilPlacement::from_mm_deg(phi, 10.0, [0.0, 0.0, z])
}

/// The core's objection to the sensor's coils, if any (e.g. coincident axes: roll unobservable).
pub fn sensor_coils_problem(layout: &Layout) -> Option<String> {
    SensorCoilPlacement::check_all(&layout.sensor_coils)
        .err()
        .map(|e| e.to_string())
}

/// True when the core's objection is that the roll cannot be measured (the axes coincide).
pub fn roll_unobservable(layout: &Layout) -> bool {
    sensor_coils_problem(layout).is_some_and(|e| e.contains("roll"))
}

fn push_coils(
    layout: &Layout,
    coils: Vec<SensorCoilPlacement>,
    merge: Option<egui::Id>,
) -> AppCommand {
    let mut l = layout.clone();
    l.sensor_coils = coils;
    AppCommand::EditLayout {
        layout: Box::new(l),
        merge,
    }
}

/// Draws the 6-DOF coil list under the sensor's parameters.
pub fn sensor_coils_ui(layout: &Layout, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let coils = &layout.sensor_coils;
    ui.horizontal(|ui| {
        ui.label(RichText::new("Sensor coils").strong());
        if coils.is_empty() {
            ui.label(RichText::new("one coil (5-DOF)").weak());
            if ui
                .small_button("Make 6-DOF")
                .on_hover_text(
                    "Two coils 10° apart (as Anser's sensor): the roll becomes measurable",
                )
                .clicked()
            {
                cmds.push(push_coils(layout, default_six_dof_coils(), None));
            }
        } else {
            ui.label(RichText::new(format!("{} coils (6-DOF)", coils.len())).weak());
            if ui
                .small_button("+ coil")
                .on_hover_text("Add a sensor coil")
                .clicked()
            {
                let mut c = coils.clone();
                c.push(next_coil(coils));
                cmds.push(push_coils(layout, c, None));
            }
            if ui
                .small_button("5-DOF")
                .on_hover_text("Remove every sensor coil table: the paper's single coil")
                .clicked()
            {
                cmds.push(push_coils(layout, Vec::new(), None));
            }
        }
    });
    if coils.is_empty() {
        return;
    }
    let mut remove = None;
    egui::Grid::new("sensor-coil-table")
        .striped(true)
        .spacing([4.0, 3.0])
        .show(ui, |ui| {
            for (h, tip) in [
                ("#", "Sensor coil"),
                ("φ °", "Axis yaw in the sensor frame, degrees"),
                ("θ °", "Axis pitch in the sensor frame, degrees"),
                ("x mm", "Offset of the coil centre, millimetres"),
                ("y mm", "Offset of the coil centre, millimetres"),
                ("z mm", "Offset of the coil centre, millimetres"),
                ("", ""),
            ] {
                ui.label(RichText::new(h).strong()).on_hover_text(tip);
            }
            ui.end_row();
            for (c, coil) in coils.iter().enumerate() {
                let k = c + 1;
                ui.label(format!("{k}"));
                let d = SensorCoilDoc::of(coil);
                let mut v = [
                    d.axis_phi_deg,
                    d.axis_theta_deg,
                    d.offset_x_mm,
                    d.offset_y_mm,
                    d.offset_z_mm,
                ];
                let mut changed = None;
                for (j, name) in [
                    "axis φ (°)",
                    "axis θ (°)",
                    "offset x (mm)",
                    "offset y (mm)",
                    "offset z (mm)",
                ]
                .into_iter()
                .enumerate()
                {
                    let (speed, range) = if j < 2 {
                        (1.0, -720.0..=720.0)
                    } else {
                        (0.1, -100.0..=100.0)
                    };
                    let r = number_field(
                        ui,
                        &mut v[j],
                        speed,
                        range,
                        &format!("sensor coil {k} {name}"),
                        48.0,
                    );
                    if r.changed() {
                        changed = Some(r.id);
                    }
                }
                if let Some(id) = changed {
                    let mut all = coils.clone();
                    all[c] = SensorCoilPlacement::from_mm_deg(v[0], v[1], [v[2], v[3], v[4]]);
                    cmds.push(push_coils(layout, all, Some(id)));
                }
                if ui
                    .small_button("remove")
                    .on_hover_text(format!("Remove sensor coil {k}"))
                    .clicked()
                {
                    remove = Some(c);
                }
                ui.end_row();
            }
        });
    if let Some(c) = remove {
        let mut all = coils.clone();
        all.remove(c);
        cmds.push(push_coils(layout, all, None));
    }
    if let Some(e) = sensor_coils_problem(layout) {
        let err = ui.visuals().error_fg_color;
        if roll_unobservable(layout) {
            ui.colored_label(
                err,
                RichText::new("(!) roll unobservable: coincident coil axes").strong(),
            );
        }
        ui.colored_label(err, format!("Error: {e}"));
    } else {
        ui.label(
            RichText::new(
                "The live maps and the summary solve the 6-DOF sensor (position, rotation, \
                 roll). The 3D view draws the sensor as a frame.",
            )
            .small()
            .weak(),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::direction::angle_between;
    use crate::sim::presets::preset;

    #[test]
    fn the_default_six_dof_coils_are_ten_degrees_apart_and_valid() {
        let c = default_six_dof_coils();
        let a = angle_between(c[0].axis, c[1].axis).to_degrees();
        assert!((a - 10.0).abs() < 1e-9, "{a}");
        let mut l = preset("b").unwrap();
        l.sensor_coils = c;
        assert_eq!(sensor_coils_problem(&l), None);
        assert!(l.validate().is_ok());
    }

    #[test]
    fn coincident_axes_are_marked_roll_unobservable_from_the_cores_check() {
        let mut l = preset("b").unwrap();
        l.sensor_coils = vec![
            SensorCoilPlacement::from_mm_deg(0.0, 5.0, [0.0; 3]),
            SensorCoilPlacement::from_mm_deg(0.0, 5.0, [0.0, 0.0, 3.0]),
        ];
        assert!(roll_unobservable(&l));
        assert!(l.validate().is_err());
        // Antiparallel is as bad; 1° apart is fine.
        l.sensor_coils[1] = SensorCoilPlacement::from_mm_deg(180.0, 175.0, [0.0; 3]);
        assert!(roll_unobservable(&l));
        l.sensor_coils[1] = SensorCoilPlacement::from_mm_deg(0.0, 6.0, [0.0; 3]);
        assert!(!roll_unobservable(&l));
        // One coil is another error (not a roll one).
        l.sensor_coils.truncate(1);
        assert!(sensor_coils_problem(&l).is_some() && !roll_unobservable(&l));
        // An added coil keeps a valid sensor valid.
        let mut c = default_six_dof_coils();
        c.push(next_coil(&c));
        l.sensor_coils = c;
        assert_eq!(sensor_coils_problem(&l), None);
    }
}
