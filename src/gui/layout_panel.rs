//! The layout panel: preset picker, coil table, transmitter and sensor parameters, noise and seed,
//! test volume, and the layout file buttons. It only draws and pushes [`AppCommand`]s.

use super::commands::AppCommand;
use super::document::{LayoutOrigin, MAX_GRID_POSES, Settings};
use super::file_dialog::FilePurpose;
use super::panel_context::PanelContext;
use crate::sim::presets::{preset, preset_ids};
use crate::sim::{Layout, TransmitterCoil};
use egui::{RichText, Ui};

/// What is wrong with the layout, located for display in the table.
#[derive(Clone, Debug, PartialEq)]
pub struct LayoutIssue {
    /// The coils concerned (0-based).
    pub coils: Vec<usize>,
    /// The message (from `Layout::validate`).
    pub text: String,
}

/// Locates a [`Layout::validate`] error.
pub fn layout_issue(layout: &Layout) -> Option<LayoutIssue> {
    let e = layout.validate().err()?;
    // The core's error names its coils (1-based); no parsing of the message.
    Some(LayoutIssue {
        coils: e.coils().into_iter().map(|k| k - 1).collect(),
        text: e.to_string(),
    })
}

/// Pairs of coils closer than the spacing rule of eq. 11 (`L_min = √(R_t² + (D_t/2)²)`), with a
/// message each. A warning only: the model still computes, but such coils would overlap.
pub fn spacing_warnings(layout: &Layout) -> Vec<(usize, usize, String)> {
    let mut out = Vec::new();
    for i in 0..layout.coils.len() {
        for j in i + 1..layout.coils.len() {
            let (a, b) = (&layout.coils[i], &layout.coils[j]);
            let d = a.position.distance(b.position);
            let lmin = a.min_spacing_m().max(b.min_spacing_m());
            if d < lmin && d >= crate::sim::dipole::MIN_DISTANCE_M {
                out.push((
                    i,
                    j,
                    format!(
                        "coils {} and {} overlap: {:.1} mm apart, less than L_min = {:.1} mm (eq. 11)",
                        i + 1,
                        j + 1,
                        d * 1e3,
                        lmin * 1e3
                    ),
                ));
            }
        }
    }
    out
}

/// A number field with an accessible name and a tooltip naming its unit.
pub fn number_field(
    ui: &mut Ui,
    value: &mut f64,
    speed: f64,
    range: std::ops::RangeInclusive<f64>,
    name: &str,
    width: f32,
) -> egui::Response {
    ui.add(
        egui::DragValue::new(value)
            .speed(speed)
            .range(range)
            .max_decimals(3)
            .min_size(egui::vec2(width, 0.0)),
    )
    .accessible_name(name)
    .on_hover_text(name)
}

/// Draws the layout panel.
pub fn layout_panel_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    egui::ScrollArea::vertical()
        .auto_shrink([false, false])
        .show(ui, |ui| {
            ui.add_space(4.0);
            preset_ui(cx, ui, cmds);
            ui.separator();
            coils_ui(cx, ui, cmds);
            ui.separator();
            egui::CollapsingHeader::new("Transmitter and sensor")
                .default_open(false)
                .open(cx.ui_state.open_transmitter_section.then_some(true))
                .show(ui, |ui| {
                    transmitter_ui(&cx.doc.layout, ui, cmds);
                    super::model_picker::field_model_ui(cx, ui, cmds);
                    ui.add_space(6.0);
                    sensor_ui(&cx.doc.layout, ui, cmds);
                    super::sensor_panel::sensor_coils_ui(&cx.doc.layout, ui, cmds);
                });
            egui::CollapsingHeader::new("Electronics")
                .default_open(true)
                .show(ui, |ui| {
                    super::electronics_panel::electronics_ui(&cx.doc.layout, ui, cmds)
                });
            ui.separator();
            super::distorter_panel::distorters_ui(cx, ui, cmds);
            ui.separator();
            noise_ui(&cx.doc.settings, ui, cmds);
            ui.separator();
            volume_ui(&cx.doc.settings, ui, cmds);
        });
}

fn preset_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    ui.horizontal(|ui| {
        ui.heading("Layout");
        ui.label(RichText::new(cx.doc.title()).weak());
    });
    ui.horizontal(|ui| {
        let label = ui.label("Preset");
        let current = cx.doc.unmodified_preset().map(str::to_string);
        let selected = match &current {
            Some(id) => format!("({id})"),
            None => "choose…".into(),
        };
        egui::ComboBox::from_id_salt("preset-picker")
            .selected_text(selected)
            .width(90.0)
            .height(600.0)
            .show_ui(ui, |ui| {
                for id in preset_ids() {
                    let desc = preset(id).map(|l| l.description).unwrap_or_default();
                    let item = ui
                        .selectable_label(
                            current.as_deref() == Some(id),
                            format!("({id})  {}", short(&desc, 90)),
                        )
                        .on_hover_text(&desc);
                    if item.clicked() {
                        cmds.push(AppCommand::LoadPreset(id.to_string()));
                    }
                }
                super::extra_presets::extra_presets_ui(current.as_deref(), ui, cmds);
            })
            .response
            .labelled_by(label.id)
            .on_hover_text("The paper's layouts (a)–(h), Table 1");
        if ui
            .button("Open…")
            .on_hover_text("Open a layout TOML file (Ctrl+O)")
            .clicked()
        {
            cmds.push(AppCommand::ChooseFile(FilePurpose::OpenLayout));
        }
        if ui
            .button("Save…")
            .on_hover_text("Save the layout as TOML (Ctrl+S)")
            .clicked()
        {
            cmds.push(AppCommand::ChooseFile(FilePurpose::SaveLayout));
        }
    });
    let description = &cx.doc.layout.description;
    if !description.is_empty() {
        // A preset's description ("eight coils in the z = 0 plane …") is no longer true of it
        // once edited.
        let edited = matches!(cx.doc.origin, LayoutOrigin::Preset(_))
            && cx.doc.unmodified_preset().is_none();
        let text = if edited {
            format!("edited from {description}")
        } else {
            description.clone()
        };
        ui.label(RichText::new(text).small());
    }
}

fn short(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        s.chars().take(n - 1).collect::<String>() + "…"
    }
}

fn coils_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let layout = &cx.doc.layout;
    let issue = layout_issue(layout);
    let warnings = spacing_warnings(layout);
    let selected = cx.ui_state.selected_coil;
    ui.horizontal(|ui| {
        ui.strong(format!("Transmitter coils ({})", layout.coils.len()));
        if ui
            .button("+ Add")
            .on_hover_text("Add a coil at a free place next to the last one")
            .clicked()
        {
            cmds.push(AppCommand::AddCoil);
        }
        let has_sel = selected.is_some();
        if ui
            .add_enabled(has_sel, egui::Button::new("Duplicate"))
            .on_hover_text("Duplicate the selected coil, offset to a free place")
            .clicked()
            && let Some(s) = selected
        {
            cmds.push(AppCommand::DuplicateCoil(s));
        }
        if ui
            .add_enabled(has_sel, egui::Button::new("Remove"))
            .on_hover_text("Remove the selected coil (Delete)")
            .clicked()
            && let Some(s) = selected
        {
            cmds.push(AppCommand::RemoveCoil(s));
        }
    });
    let err = ui.visuals().error_fg_color;
    let warn = ui.visuals().warn_fg_color;
    egui::ScrollArea::horizontal()
        .id_salt("coil-table-scroll")
        .show(ui, |ui| {
            egui::Grid::new("coil-table")
                .striped(true)
                .spacing([4.0, 3.0])
                .show(ui, |ui| {
                    // The fields at rest draw no background of their own (the rows' stripes
                    // structure the table; a field shows its frame under the pointer): 72 small
                    // rectangles less a frame, about a quarter of llvmpipe's time for the whole
                    // window (`emtsim bench --gui --gui-compare no-widget-fill`, README).
                    ui.visuals_mut().widgets.inactive.weak_bg_fill = egui::Color32::TRANSPARENT;
                    for (h, tip) in [
                        ("#", "Coil number (click to select)"),
                        ("x mm", "Centre x, millimetres"),
                        ("y mm", "Centre y, millimetres"),
                        ("z mm", "Centre z, millimetres"),
                        ("φ °", "Axis yaw φ, degrees"),
                        ("θ °", "Axis pitch θ, degrees"),
                        ("R mm", "Coil radius, millimetres"),
                        ("turns", "Number of turns"),
                        ("I A", "Current amplitude, amperes"),
                        ("", ""),
                    ] {
                        ui.label(RichText::new(h).strong()).on_hover_text(tip);
                    }
                    ui.end_row();
                    for (i, coil) in layout.coils.iter().enumerate() {
                        let k = i + 1;
                        let bad = issue.as_ref().is_some_and(|is| is.coils.contains(&i));
                        let warned = warnings.iter().any(|(a, b, _)| *a == i || *b == i);
                        let mut num = RichText::new(format!("{k}"));
                        if bad {
                            num = num.color(err).strong();
                        } else if warned {
                            num = num.color(warn);
                        }
                        if ui
                            .selectable_label(selected == Some(i), num)
                            .accessible_name(format!("select coil {k}"))
                            .on_hover_text(format!("select coil {k}"))
                            .clicked()
                        {
                            cmds.push(AppCommand::SelectCoil(if selected == Some(i) {
                                None
                            } else {
                                Some(i)
                            }));
                        }
                        coil_row_ui(ui, i, coil, cmds);
                        if bad {
                            ui.label(RichText::new("(!)").color(err))
                                .on_hover_text(issue.as_ref().map_or("", |is| is.text.as_str()));
                        } else if warned {
                            ui.label(RichText::new("(!)").color(warn))
                                .on_hover_text("closer than L_min to another coil (eq. 11)");
                        } else {
                            ui.label("");
                        }
                        ui.end_row();
                    }
                });
            // Room for egui's floating scroll bar under the last row: over the row, the bar's
            // hover area took the clicks on the lower half of its cells.
            ui.add_space(ui.spacing().scroll.bar_width + ui.spacing().scroll.bar_outer_margin);
        });
    // A distorter's error is shown at the distorter (`distorter_panel`).
    let distorter_error = super::distorter_panel::distorter_issue(layout).is_some();
    if let Some(is) = issue.as_ref().filter(|_| !distorter_error) {
        ui.colored_label(err, format!("Error: {}", is.text));
        ui.label(
            RichText::new("The accuracy below is that of the last valid layout (stale).")
                .small()
                .weak(),
        );
    }
    for (_, _, w) in &warnings {
        ui.colored_label(warn, w);
    }
}

fn coil_row_ui(ui: &mut Ui, i: usize, coil: &TransmitterCoil, cmds: &mut Vec<AppCommand>) {
    let k = i + 1;
    let mut vals = [
        coil.position.x * 1e3,
        coil.position.y * 1e3,
        coil.position.z * 1e3,
        coil.phi.to_degrees(),
        coil.theta.to_degrees(),
        coil.radius_m * 1e3,
        coil.turns,
        coil.current_a,
    ];
    let specs: [(&str, f64, std::ops::RangeInclusive<f64>, f32); 8] = [
        ("x (mm)", 1.0, -5000.0..=5000.0, 54.0),
        ("y (mm)", 1.0, -5000.0..=5000.0, 54.0),
        ("z (mm)", 1.0, -5000.0..=5000.0, 54.0),
        ("φ (°)", 1.0, -720.0..=720.0, 48.0),
        ("θ (°)", 1.0, -720.0..=720.0, 48.0),
        ("radius (mm)", 0.1, 0.1..=500.0, 44.0),
        ("turns", 1.0, 1.0..=100000.0, 44.0),
        ("current (A)", 0.01, 1e-6..=1000.0, 50.0),
    ];
    for (j, (name, speed, range, width)) in specs.into_iter().enumerate() {
        let r = number_field(
            ui,
            &mut vals[j],
            speed,
            range,
            &format!("coil {k} {name}"),
            width,
        );
        if r.changed() {
            let mut c = coil.clone();
            c.position = glam::DVec3::new(vals[0], vals[1], vals[2]) * 1e-3;
            c.phi = vals[3].to_radians();
            c.theta = vals[4].to_radians();
            c.radius_m = vals[5] * 1e-3;
            c.turns = vals[6];
            c.current_a = vals[7];
            cmds.push(AppCommand::EditCoil {
                index: i,
                coil: c,
                merge: Some(r.id),
            });
            cmds.push(AppCommand::SelectCoil(Some(i)));
        }
    }
}

fn transmitter_ui(layout: &Layout, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    ui.strong("Transmitter (every coil)");
    let Some(first) = layout.coils.first() else {
        ui.label("no coils");
        return;
    };
    let uniform = layout.coils.iter().all(|c| {
        c.radius_m == first.radius_m
            && c.height_m == first.height_m
            && c.turns == first.turns
            && c.current_a == first.current_a
    });
    if !uniform {
        ui.label(
            RichText::new(
                "The coils differ; editing here sets every coil to the value shown (coil 1's).",
            )
            .small()
            .weak(),
        );
    }
    let mut v = [
        first.radius_m * 1e3,
        first.height_m * 1e3,
        first.turns,
        first.current_a,
        layout.frequency_hz,
    ];
    let mut changed = None;
    egui::Grid::new("transmitter-grid")
        .num_columns(2)
        .show(ui, |ui| {
            for (j, (name, speed, range)) in [
                ("radius R_t (mm)", 0.1, 0.1..=500.0),
                ("height D_t (mm)", 0.1, 0.1..=500.0),
                ("turns N_t", 1.0, 1.0..=100000.0),
                ("current I_t (A)", 0.001, 1e-6..=1000.0),
                ("frequency f (Hz)", 10.0, 1.0..=1.0e7),
            ]
            .into_iter()
            .enumerate()
            {
                ui.label(name);
                let r = number_field(ui, &mut v[j], speed, range, name, 80.0);
                if r.changed() {
                    changed = Some(r.id);
                }
                ui.end_row();
            }
        });
    if let Some(id) = changed {
        let mut l = layout.clone();
        for c in &mut l.coils {
            c.radius_m = v[0] * 1e-3;
            c.height_m = v[1] * 1e-3;
            c.turns = v[2];
            c.current_a = v[3];
        }
        l.frequency_hz = v[4];
        cmds.push(AppCommand::EditLayout {
            layout: Box::new(l),
            merge: Some(id),
        });
    }
}

fn sensor_ui(layout: &Layout, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    ui.strong("Sensor");
    let s = &layout.sensor;
    let mut v = [
        s.radius_m * 1e3,
        s.turns,
        s.core_permeability,
        s.amplifier_gain,
    ];
    let mut changed = None;
    egui::Grid::new("sensor-grid")
        .num_columns(2)
        .show(ui, |ui| {
            for (j, (name, speed, range)) in [
                ("radius R_s (mm)", 0.001, 1e-4..=100.0),
                ("turns N_s", 1.0, 1.0..=1.0e6),
                ("core permeability μ_core", 1.0, 1.0..=1.0e6),
                ("amplifier gain G", 1.0, 1e-3..=1.0e9),
            ]
            .into_iter()
            .enumerate()
            {
                ui.label(name);
                let r = number_field(ui, &mut v[j], speed, range, name, 80.0);
                if r.changed() {
                    changed = Some(r.id);
                }
                ui.end_row();
            }
        });
    if let Some(id) = changed {
        let mut l = layout.clone();
        l.sensor.radius_m = v[0] * 1e-3;
        l.sensor.turns = v[1];
        l.sensor.core_permeability = v[2];
        l.sensor.amplifier_gain = v[3];
        cmds.push(AppCommand::EditLayout {
            layout: Box::new(l),
            merge: Some(id),
        });
    }
}

fn noise_ui(settings: &Settings, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    ui.strong("Noise and seed");
    let mut s = settings.clone();
    let mut merge = None;
    let mut changed = false;
    ui.horizontal(|ui| {
        changed |= ui
            .checkbox(&mut s.noise_enabled, "noise")
            .on_hover_text("White Gaussian noise on every channel")
            .changed();
        ui.add_enabled_ui(s.noise_enabled, |ui| {
            let r = ui
                .add(
                    egui::DragValue::new(&mut s.noise_dbw)
                        .speed(0.5)
                        .range(-250.0..=0.0)
                        .suffix(" dBW")
                        .max_decimals(2),
                )
                .accessible_name("noise level (dBW)")
                .on_hover_text("Noise power per channel in dBW into 1 Ω (−100 dBW: σ = 10 µV)");
            if r.changed() {
                changed = true;
                merge = Some(r.id);
            }
        });
        let sigma = s.noise().sigma_v();
        ui.label(
            RichText::new(if sigma > 0.0 {
                format!("σ = {:.3} µV", sigma * 1e6)
            } else {
                "noise-free".into()
            })
            .weak(),
        );
    });
    ui.horizontal(|ui| {
        let l = ui.label("seed");
        let r = ui
            .add(egui::DragValue::new(&mut s.seed).speed(1.0))
            .labelled_by(l.id)
            .on_hover_text("Seed of the noise (one random stream per pose)");
        if r.changed() {
            changed = true;
            merge = Some(r.id);
        }
    });
    if changed {
        cmds.push(AppCommand::EditSettings {
            settings: Box::new(s),
            merge,
        });
    }
}

fn volume_ui(settings: &Settings, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    ui.strong("Test volume");
    let mut s = settings.clone();
    let mut changed = false;
    let mut merge = None;
    ui.horizontal(|ui| {
        changed |= ui
            .radio_value(&mut s.paper_grid, true, "paper grid (726 poses)")
            .on_hover_text(
                "x, y from −250 to 250 mm in 50 mm steps, z from 50 to 550 mm in 100 mm steps",
            )
            .changed();
        changed |= ui
            .radio_value(&mut s.paper_grid, false, "user grid")
            .changed();
        changed |= super::extra_presets::anser_grid_button_ui(&mut s, ui);
    });
    ui.add_enabled_ui(!s.paper_grid, |ui| {
        egui::Grid::new("volume-grid")
            .num_columns(4)
            .show(ui, |ui| {
                ui.label("");
                ui.label("from (mm)");
                ui.label("to (mm)");
                ui.label("step (mm)");
                ui.end_row();
                for (a, axis) in ["x", "y", "z"].iter().enumerate() {
                    ui.label(*axis);
                    for (field, arr) in [
                        ("from", &mut s.grid_min_mm),
                        ("to", &mut s.grid_max_mm),
                        ("step", &mut s.grid_step_mm),
                    ] {
                        let range = if field == "step" {
                            1.0..=2000.0
                        } else {
                            -5000.0..=5000.0
                        };
                        let r = number_field(
                            ui,
                            &mut arr[a],
                            1.0,
                            range,
                            &format!("grid {axis} {field} (mm)"),
                            60.0,
                        );
                        if r.changed() {
                            changed = true;
                            merge = Some(r.id);
                        }
                    }
                    ui.end_row();
                }
            });
    });
    match s.grid() {
        Ok(g) => {
            ui.label(
                RichText::new(format!(
                    "{} × {} × {} = {} poses; orientation sweeps as in the paper",
                    g.count[0],
                    g.count[1],
                    g.count[2],
                    g.len()
                ))
                .small()
                .weak(),
            );
        }
        Err(e) => {
            ui.colored_label(ui.visuals().error_fg_color, format!("Error: {e}"));
            ui.label(
                RichText::new(format!("at most {MAX_GRID_POSES} poses"))
                    .small()
                    .weak(),
            );
        }
    }
    if changed {
        cmds.push(AppCommand::EditSettings {
            settings: Box::new(s),
            merge,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issues_name_the_coils_concerned() {
        let mut l = preset("b").unwrap();
        l.coils[4].position = l.coils[1].position;
        let is = layout_issue(&l).unwrap();
        assert_eq!(is.coils, vec![1, 4]);
        assert!(is.text.contains("same place"));
        let mut l = preset("b").unwrap();
        l.coils.truncate(4);
        let is = layout_issue(&l).unwrap();
        assert!(is.coils.is_empty() && is.text.contains("at least 5"));
        assert!(layout_issue(&preset("b").unwrap()).is_none());
        // A bad value of one coil marks that coil (from the error's coil index).
        let mut l = preset("b").unwrap();
        l.coils[6].radius_m = -1e-3;
        let is = layout_issue(&l).unwrap();
        assert_eq!(is.coils, vec![6]);
        assert!(is.text.starts_with("coil 7: radius_mm:"), "{}", is.text);
    }

    #[test]
    fn spacing_warning_below_l_min_only() {
        let mut l = preset("b").unwrap();
        assert!(
            spacing_warnings(&l).is_empty(),
            "preset b coils are 40 mm apart, L_min = 21.2 mm"
        );
        l.coils[1].position = l.coils[0].position + glam::DVec3::new(0.020, 0.0, 0.0);
        let w = spacing_warnings(&l);
        assert_eq!(w.len(), 1);
        assert_eq!((w[0].0, w[0].1), (0, 1));
    }
}
