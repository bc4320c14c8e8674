//! The distorters of the layout panel: metal near the tracker (README "Metal and electronics"),
//! a conducting or ferrite sphere or a conducting or ferromagnetic half-space. Lists them, adds
//! (sphere or plane), removes and edits every field in user units (mm, S/m); each edit is one
//! [`AppCommand::EditLayout`] (one undo step per widget drag). A value the core rejects marks its
//! distorter and field from the core's typed error ([`SimError::InvalidDistorterValue`]), as
//! coil errors are marked; nothing here computes physics.

use super::commands::AppCommand;
use super::layout_panel::number_field;
use super::panel_context::PanelContext;
use crate::sim::distorter::{Distorter, PlaneDistorter, PlaneMaterial, SphereDistorter};
use crate::sim::{Layout, SimError};
use egui::{RichText, Ui};
use glam::DVec3;

/// A distorter named by the layout's validation error.
#[derive(Clone, Debug, PartialEq)]
pub struct DistorterIssue {
    /// The distorter (0-based).
    pub index: usize,
    /// The field in user units (`x_mm`, `radius_mm`, `normal_x`, …).
    pub field: String,
    /// The whole message.
    pub text: String,
}

/// The distorter a [`Layout::validate`] error names, from the error's index (no parsing of the
/// message).
pub fn distorter_issue(layout: &Layout) -> Option<DistorterIssue> {
    let e = layout.validate().err()?;
    let SimError::InvalidDistorterValue {
        distorter, field, ..
    } = &e
    else {
        return None;
    };
    Some(DistorterIssue {
        index: distorter - 1,
        field: field.clone(),
        text: e.to_string(),
    })
}

/// Conductivity of the sphere a user adds: aluminium, S/m.
pub const NEW_SPHERE_CONDUCTIVITY_S_PER_M: f64 = 3.5e7;
/// Radius of the sphere a user adds, m.
pub const NEW_SPHERE_RADIUS_M: f64 = 0.020;

/// A new aluminium sphere of 20 mm radius beside the paper's test volume (y = 300 mm, z = 300 mm,
/// 30 mm outside its y face), each further one 60 mm further out, so that it neither overlaps a
/// coil nor holds a test pose.
pub fn new_sphere(layout: &Layout) -> Distorter {
    let n = layout
        .distorters
        .iter()
        .filter(|d| matches!(d, Distorter::Sphere(_)))
        .count();
    Distorter::Sphere(SphereDistorter {
        centre: DVec3::new(0.0, 0.300 + 0.060 * n as f64, 0.300),
        radius_m: NEW_SPHERE_RADIUS_M,
        conductivity_s_per_m: NEW_SPHERE_CONDUCTIVITY_S_PER_M,
        relative_permeability: 1.0,
    })
}

/// A new conducting plane (a metal table) 50 mm below the lowest coil, normal +z, so that every
/// coil and test pose is on its front side.
pub fn new_plane(layout: &Layout) -> Distorter {
    let z = layout
        .coils
        .iter()
        .map(|c| c.position.z - c.radius_m.max(0.5 * c.height_m))
        .fold(0.0_f64, f64::min);
    Distorter::Plane(PlaneDistorter {
        point: DVec3::new(0.0, 0.0, z - 0.050),
        normal: DVec3::Z,
        material: PlaneMaterial::Conductor,
    })
}

/// Colour of a conducting sphere or plane in the 3D view.
pub const CONDUCTOR_COLOR: egui::Color32 = egui::Color32::from_rgb(170, 185, 205);
/// Colour of a ferrite sphere or a ferromagnetic plane.
pub const MAGNETIC_COLOR: egui::Color32 = egui::Color32::from_rgb(150, 110, 200);

/// The distorters of `layout` as the 3D view draws them (a distorter named by the layout's
/// error in the coil error colour), with their tooltips in user units.
pub fn distorter_instances(layout: &Layout) -> Vec<crate::gui::view3d::DistorterInstance> {
    use crate::gui::view3d::{DistorterInstance, DistorterShape};
    let bad = distorter_issue(layout).map(|i| i.index);
    layout
        .distorters
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let k = i + 1;
            let (shape, base, hover_text) = match d {
                Distorter::Sphere(s) => {
                    let c = s.centre * 1e3;
                    let magnetic = s.conductivity_s_per_m == 0.0;
                    (
                        DistorterShape::Sphere {
                            centre_m: s.centre.as_vec3(),
                            radius_m: s.radius_m as f32,
                        },
                        if magnetic { MAGNETIC_COLOR } else { CONDUCTOR_COLOR },
                        format!(
                            "distorter {k}: sphere at ({:.1}, {:.1}, {:.1}) mm, R {:.1} mm\nσ {:.3e} S/m, μr {}\ndrag to move",
                            c.x,
                            c.y,
                            c.z,
                            s.radius_m * 1e3,
                            s.conductivity_s_per_m,
                            s.relative_permeability
                        ),
                    )
                }
                Distorter::Plane(p) => {
                    let c = p.point * 1e3;
                    (
                        DistorterShape::Plane {
                            point_m: p.point.as_vec3(),
                            normal: p.normal.as_vec3(),
                        },
                        match p.material {
                            PlaneMaterial::Conductor => CONDUCTOR_COLOR,
                            PlaneMaterial::Ferromagnetic => MAGNETIC_COLOR,
                        },
                        format!(
                            "distorter {k}: {} plane through ({:.1}, {:.1}, {:.1}) mm, normal ({:.3}, {:.3}, {:.3})\ndrag the handle to move",
                            p.material.name(),
                            c.x,
                            c.y,
                            c.z,
                            p.normal.x,
                            p.normal.y,
                            p.normal.z
                        ),
                    )
                }
            };
            let color = if bad == Some(i) {
                crate::gui::scene::COIL_ERROR_COLOR
            } else {
                base
            };
            DistorterInstance {
                shape,
                color: egui::Rgba::from(color),
                hover_text,
            }
        })
        .collect()
}

/// The layout with distorter `index`'s anchor (a sphere's centre, a plane's point) at
/// `anchor_m`: what a drag in the 3D view does.
pub fn moved_distorter(layout: &Layout, index: usize, anchor_m: DVec3) -> Option<Layout> {
    let d = match layout.distorters.get(index)? {
        Distorter::Sphere(s) => Distorter::Sphere(SphereDistorter {
            centre: anchor_m,
            ..s.clone()
        }),
        Distorter::Plane(p) => Distorter::Plane(PlaneDistorter {
            point: anchor_m,
            ..p.clone()
        }),
    };
    Some(with_distorter(layout, index, d))
}

/// Preset b with an aluminium sphere (R 40 mm) beside the test volume and the default
/// measurement chain in frequency multiplexing: the scene of the README's metal screenshots. (A
/// conducting table even 400 mm under the coils raises preset b's mean error from 1.8 to 43 mm,
/// the sphere to 2.2 mm: `emtsim experiment distortion --preset b --plane 0,0,-400,0,0,1,conductor`.)
pub fn demo_layout() -> Layout {
    let mut l = crate::sim::presets::preset("b").expect("preset b exists");
    let sphere = Distorter::Sphere(SphereDistorter {
        centre: DVec3::new(0.0, 0.300, 0.250),
        radius_m: 0.040,
        conductivity_s_per_m: NEW_SPHERE_CONDUCTIVITY_S_PER_M,
        relative_permeability: 1.0,
    });
    l.distorters = vec![sphere];
    let e = super::electronics_panel::default_electronics();
    let freqs = super::electronics_panel::spread_frequencies(&l, &e);
    for (c, f) in l.coils.iter_mut().zip(freqs) {
        c.frequency_hz = Some(f);
    }
    l.electronics = Some(e);
    l.name = "b with metal".into();
    l
}

/// The layout with distorter `index` replaced by `d`.
fn with_distorter(layout: &Layout, index: usize, d: Distorter) -> Layout {
    let mut l = layout.clone();
    l.distorters[index] = d;
    l
}

/// Draws the distorters section.
pub fn distorters_ui(cx: &PanelContext<'_>, ui: &mut Ui, cmds: &mut Vec<AppCommand>) {
    let layout = &cx.doc.layout;
    let issue = distorter_issue(layout);
    ui.horizontal(|ui| {
        ui.strong(format!("Distorters ({})", layout.distorters.len()))
            .on_hover_text("Metal near the tracker: the simulated measurement includes its field, the solver does not know it");
        if ui
            .button("+ Sphere")
            .on_hover_text("Add an aluminium sphere (R 20 mm, σ 3.5e7 S/m) beside the test volume")
            .clicked()
        {
            let mut l = layout.clone();
            l.distorters.push(new_sphere(layout));
            cmds.push(AppCommand::EditLayout {
                layout: Box::new(l),
                merge: None,
            });
        }
        if ui
            .button("+ Plane")
            .on_hover_text("Add a conducting half-space 50 mm below the coils (a metal table)")
            .clicked()
        {
            let mut l = layout.clone();
            l.distorters.push(new_plane(layout));
            cmds.push(AppCommand::EditLayout {
                layout: Box::new(l),
                merge: None,
            });
        }
    });
    let err = ui.visuals().error_fg_color;
    for (i, d) in layout.distorters.iter().enumerate() {
        let bad = issue.as_ref().filter(|is| is.index == i);
        let mut num = RichText::new(format!("{:>2}", i + 1));
        if bad.is_some() {
            num = num.color(err).strong();
        }
        // Two lines per distorter: where it is, then what it is (with the remove button).
        let remove = |ui: &mut Ui, cmds: &mut Vec<AppCommand>| {
            if let Some(is) = bad {
                ui.label(RichText::new("(!)").color(err))
                    .on_hover_text(&is.text);
            }
            if ui
                .small_button("Remove")
                .accessible_name(format!("remove distorter {}", i + 1))
                .on_hover_text(format!("remove distorter {}", i + 1))
                .clicked()
            {
                let mut l = layout.clone();
                l.distorters.remove(i);
                cmds.push(AppCommand::EditLayout {
                    layout: Box::new(l),
                    merge: None,
                });
            }
        };
        match d {
            Distorter::Sphere(s) => sphere_row_ui(layout, i, s, bad, num, remove, ui, cmds),
            Distorter::Plane(p) => plane_row_ui(layout, i, p, bad, num, remove, ui, cmds),
        }
    }
    if let Some(is) = &issue {
        ui.colored_label(err, format!("Error: {}", is.text));
        ui.label(
            RichText::new("The accuracy shown is that of the last valid layout (stale).")
                .small()
                .weak(),
        );
    }
    if !layout.distorters.is_empty() {
        ui.label(
            RichText::new(
                "The map's \"distortion\" mode shows the error with the metal minus without; \
                 rings mark the poses the tracker would flag (fit residual or quadrature above \
                 its noise threshold). Drag a distorter in the 3D view to move it.",
            )
            .small()
            .weak(),
        );
    }
}

/// A label that turns red when the error names `field`.
/// The x, y, z fields (mm) of distorter `k`'s centre or point, named `distorter {k} {what}x (mm)`
/// and so on; `changed` becomes the id of a field that changed.
fn xyz_fields_ui(
    ui: &mut Ui,
    v: &mut [f64],
    k: usize,
    what: &str,
    bad: Option<&DistorterIssue>,
    changed: &mut Option<egui::Id>,
) {
    for ((short, field), value) in [("x", "x_mm"), ("y", "y_mm"), ("z", "z_mm")]
        .into_iter()
        .zip(v.iter_mut())
    {
        field_label(ui, short, field, bad);
        let r = number_field(
            ui,
            value,
            1.0,
            -5000.0..=5000.0,
            &format!("distorter {k} {what}{short} (mm)"),
            50.0,
        );
        if r.changed() {
            *changed = Some(r.id);
        }
    }
}

fn field_label(ui: &mut Ui, text: &str, field: &str, bad: Option<&DistorterIssue>) {
    let mut t = RichText::new(text);
    if bad.is_some_and(|b| b.field == field) {
        t = t.color(ui.visuals().error_fg_color).strong();
    }
    ui.label(t);
}

/// A number field for a conductivity (S/m, shown as `3.500e7`), speed 1 % of its value.
fn conductivity_field(ui: &mut Ui, value: &mut f64, name: &str) -> egui::Response {
    let speed = (value.abs() * 0.01).max(1.0);
    ui.add(
        egui::DragValue::new(value)
            .speed(speed)
            .range(-1.0e9..=1.0e9)
            .custom_formatter(|v, _| format!("{v:.3e}"))
            .custom_parser(|t| t.trim().parse::<f64>().ok())
            .min_size(egui::vec2(70.0, 0.0)),
    )
    .accessible_name(name)
    .on_hover_text(format!(
        "{name}: aluminium 3.5e7, copper 5.8e7, stainless steel 1.4e6; 0 for a ferrite"
    ))
}

#[allow(clippy::too_many_arguments)]
fn sphere_row_ui(
    layout: &Layout,
    i: usize,
    s: &SphereDistorter,
    bad: Option<&DistorterIssue>,
    num: RichText,
    remove: impl FnOnce(&mut Ui, &mut Vec<AppCommand>),
    ui: &mut Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let k = i + 1;
    let mut v = [
        s.centre.x * 1e3,
        s.centre.y * 1e3,
        s.centre.z * 1e3,
        s.radius_m * 1e3,
        s.conductivity_s_per_m,
        s.relative_permeability,
    ];
    let mut changed = None;
    ui.horizontal(|ui| {
        ui.label(num);
        ui.label(RichText::new("sphere").weak());
        xyz_fields_ui(ui, &mut v[..3], k, "", bad, &mut changed);
        ui.label("mm");
    });
    ui.horizontal(|ui| {
        ui.add_space(28.0);
        field_label(ui, "R", "radius_mm", bad);
        let r = number_field(
            ui,
            &mut v[3],
            0.1,
            -1000.0..=1000.0,
            &format!("distorter {k} radius (mm)"),
            40.0,
        );
        if r.changed() {
            changed = Some(r.id);
        }
        ui.label("mm");
        field_label(ui, "σ", "conductivity_s_per_m", bad);
        let r = conductivity_field(ui, &mut v[4], &format!("distorter {k} conductivity (S/m)"));
        if r.changed() {
            changed = Some(r.id);
        }
        ui.label("S/m");
        field_label(ui, "μr", "relative_permeability", bad);
        let r = number_field(
            ui,
            &mut v[5],
            1.0,
            -1.0e6..=1.0e6,
            &format!("distorter {k} relative permeability"),
            40.0,
        );
        if r.changed() {
            changed = Some(r.id);
        }
        remove(ui, cmds);
    });
    if let Some(id) = changed {
        let d = Distorter::Sphere(SphereDistorter {
            centre: DVec3::new(v[0], v[1], v[2]) * 1e-3,
            radius_m: v[3] * 1e-3,
            conductivity_s_per_m: v[4],
            relative_permeability: v[5],
        });
        cmds.push(AppCommand::EditLayout {
            layout: Box::new(with_distorter(layout, i, d)),
            merge: Some(id),
        });
    }
}

#[allow(clippy::too_many_arguments)]
fn plane_row_ui(
    layout: &Layout,
    i: usize,
    p: &PlaneDistorter,
    bad: Option<&DistorterIssue>,
    num: RichText,
    remove: impl FnOnce(&mut Ui, &mut Vec<AppCommand>),
    ui: &mut Ui,
    cmds: &mut Vec<AppCommand>,
) {
    let k = i + 1;
    let mut v = [
        p.point.x * 1e3,
        p.point.y * 1e3,
        p.point.z * 1e3,
        p.normal.x,
        p.normal.y,
        p.normal.z,
    ];
    let mut changed = None;
    let mut normal_edited = None;
    ui.horizontal(|ui| {
        ui.label(num);
        ui.label(RichText::new("plane").weak()).on_hover_text(
            "A half-space of metal: the tracker is on the side its normal points to",
        );
        xyz_fields_ui(ui, &mut v[..3], k, "point ", bad, &mut changed);
        ui.label("mm");
    });
    let mut material = p.material;
    ui.horizontal(|ui| {
        ui.add_space(28.0);
        field_label(ui, "normal", "normal_x", bad);
        for (j, axis) in ["x", "y", "z"].into_iter().enumerate() {
            let r = number_field(
                ui,
                &mut v[3 + j],
                0.01,
                -1.0..=1.0,
                &format!("distorter {k} normal {axis}"),
                40.0,
            );
            if r.changed() {
                changed = Some(r.id);
                normal_edited = Some(j);
            }
        }
        egui::ComboBox::from_id_salt(("distorter-material", i))
            .selected_text(material.name())
            .width(110.0)
            .show_ui(ui, |ui| {
                for m in [PlaneMaterial::Conductor, PlaneMaterial::Ferromagnetic] {
                    ui.selectable_value(&mut material, m, m.name());
                }
            })
            .response
            .on_hover_text(
                "conductor: the normal field vanishes on the surface (eddy currents at high \
                 frequency); ferromagnetic: the tangential field vanishes (μ → ∞)",
            );
        remove(ui, cmds);
    });
    if changed.is_some() || material != p.material {
        // The normal is kept of unit length: the component typed stays, the other two scale.
        let mut n = DVec3::new(v[3], v[4], v[5]);
        if let Some(j) = normal_edited {
            n = unit_normal_keeping(n, j);
        }
        let d = Distorter::Plane(PlaneDistorter {
            point: DVec3::new(v[0], v[1], v[2]) * 1e-3,
            normal: n,
            material,
        });
        cmds.push(AppCommand::EditLayout {
            layout: Box::new(with_distorter(layout, i, d)),
            merge: changed,
        });
    }
}

/// `n` scaled to unit length keeping component `j` as typed (clamped to ±1): the other two
/// components share the rest, `√(1 − n_j²)`, in their old proportion (equally when both were 0).
/// A normal that cannot be made unit is returned unchanged (the core's check then names it).
pub fn unit_normal_keeping(n: DVec3, j: usize) -> DVec3 {
    let mut a = n.to_array();
    let nj = a[j].clamp(-1.0, 1.0);
    let rest = (1.0 - nj * nj).max(0.0).sqrt();
    let others: Vec<usize> = (0..3).filter(|&o| o != j).collect();
    let len = (a[others[0]].powi(2) + a[others[1]].powi(2)).sqrt();
    if !nj.is_finite() {
        return n;
    }
    a[j] = nj;
    if len > 0.0 {
        for &o in &others {
            a[o] *= rest / len;
        }
    } else {
        for &o in &others {
            a[o] = rest / 2f64.sqrt();
        }
    }
    DVec3::from_array(a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::presets::preset;

    #[test]
    fn new_distorters_are_valid_in_every_preset() {
        for id in crate::sim::presets::preset_ids() {
            let mut l = preset(id).unwrap();
            l.distorters.push(new_sphere(&l));
            l.distorters.push(new_sphere(&l));
            l.distorters.push(new_plane(&l));
            l.validate().unwrap_or_else(|e| panic!("preset {id}: {e}"));
            // The paper's test poses are in front of the plane and outside the spheres.
            for p in crate::sim::TestVolume::paper().poses.iter().step_by(37) {
                crate::sim::distorter::check_sensor_position(&l.distorters, p.position)
                    .unwrap_or_else(|e| panic!("preset {id}: {e}"));
            }
        }
    }

    #[test]
    fn a_bad_distorter_value_is_located_by_index_and_field() {
        let mut l = preset("b").unwrap();
        l.distorters.push(new_plane(&l));
        l.distorters.push(new_sphere(&l));
        if let Distorter::Sphere(s) = &mut l.distorters[1] {
            s.conductivity_s_per_m = -5.0;
        }
        let is = distorter_issue(&l).unwrap();
        assert_eq!(is.index, 1);
        assert_eq!(is.field, "conductivity_s_per_m");
        assert!(
            is.text.starts_with("distorter 2: conductivity_s_per_m:"),
            "{}",
            is.text
        );
        // A plane behind a coil names the plane's normal.
        let mut l = preset("b").unwrap();
        l.distorters.push(Distorter::Plane(PlaneDistorter {
            point: DVec3::new(0.0, 0.0, 0.5),
            normal: DVec3::Z,
            material: PlaneMaterial::Conductor,
        }));
        let is = distorter_issue(&l).unwrap();
        assert_eq!((is.index, is.field.as_str()), (0, "normal_x"));
        assert!(distorter_issue(&preset("b").unwrap()).is_none());
    }

    #[test]
    fn the_typed_normal_component_stays_and_the_normal_is_unit() {
        let n = unit_normal_keeping(DVec3::new(0.6, 0.0, 1.0), 0);
        assert!((n.length() - 1.0).abs() < 1e-12);
        assert!((n.x - 0.6).abs() < 1e-12 && n.y == 0.0 && (n.z - 0.8).abs() < 1e-12);
        // Both others zero: they share the rest equally.
        let n = unit_normal_keeping(DVec3::new(0.0, 0.0, 0.0), 2);
        assert!((n.length() - 1.0).abs() < 1e-12 && n.z == 0.0);
        assert!((n.x - n.y).abs() < 1e-15);
        // Over 1 is clamped to the axis.
        assert_eq!(
            unit_normal_keeping(DVec3::new(0.0, 3.0, 0.5), 1),
            DVec3::new(0.0, 1.0, 0.0)
        );
    }
}
