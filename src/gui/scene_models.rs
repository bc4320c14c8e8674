//! What the 3D view draws of the coils' field models and of a 6-DOF sensor, added to the scene
//! that [`super::scene`] builds:
//!
//! - a `spiral` coil as a flat square of its side (the board, half its thickness) with its
//!   printed track on both faces, the core's filament polyline (`CoilField::filaments`, the same
//!   that `emtsim coil-geometry` writes) as line geometry;
//! - a `loop` coil as a thin ring of its radius R_t (a tenth of R_t high);
//! - a `solenoid` and the `dipole` as the cylinder of R_t × D_t (the winding's real size);
//! - a 6-DOF sensor (`[[sensor.coil]]`) as a small frame — x, y, z of the sensor in red, green,
//!   blue, 40 mm long — with its coils' axes (yellow, at their offsets), along the Kalman run's
//!   true path (the rotation that turns z onto the path's axis, as `emtsim stream` sends a 5-DOF
//!   track), or, before a Kalman run, at the centre of the test volume.
//!
//! Geometry only, in metres; the GUI computes no field here.

use super::panel_context::PanelContext;
use super::view3d::{CoilShape, Polyline, Scene};
use crate::igtl::shortest_rotation::rotation_z_to;
use crate::sim::coil_field::{CoilField, world_from_coil};
use crate::sim::field_model::FieldModel;
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{Layout, TransmitterCoil};
use egui::{Color32, Rgba};
use glam::{DQuat, DVec3, Vec3};

/// Colour of a spiral's printed track (copper).
pub const TRACK_COLOR: Color32 = Color32::from_rgb(255, 170, 90);
/// Colour of a spiral's board (printed-circuit green), unless the coil is marked as an error.
pub const BOARD_COLOR: Color32 = Color32::from_rgb(40, 110, 60);
/// Length of the axes of a 6-DOF sensor's frame (m).
pub const FRAME_AXIS_M: f64 = 0.040;
/// Length of a sensor coil's axis in the frame (m).
pub const COIL_AXIS_M: f64 = 0.030;
/// How many frames are drawn along a Kalman path (plus one at its last sample).
pub const FRAMES_ON_PATH: usize = 8;
/// Colour of the sensor coils' axes.
pub const SENSOR_COIL_COLOR: Color32 = Color32::from_rgb(250, 230, 60);

/// The body of coil `c` as drawn: shape, radius and height (m).
pub fn coil_body(c: &TransmitterCoil) -> (CoilShape, f32, f32) {
    match c.model {
        FieldModel::Spiral => {
            let g = &c.geometry;
            let side_dir = world_from_coil(c.phi, c.theta)
                * DVec3::new(g.spiral_angle_rad.cos(), g.spiral_angle_rad.sin(), 0.0);
            (
                CoilShape::Square {
                    side_dir: side_dir.as_vec3(),
                },
                (0.5 * g.side_m) as f32,
                (0.5 * g.board_m) as f32,
            )
        }
        FieldModel::Loop => (
            CoilShape::Cylinder,
            c.radius_m as f32,
            (0.1 * c.radius_m) as f32,
        ),
        FieldModel::Dipole | FieldModel::Solenoid => {
            (CoilShape::Cylinder, c.radius_m as f32, c.height_m as f32)
        }
    }
}

/// The printed tracks of the layout's spiral coils (world, m), one polyline each.
pub fn spiral_tracks(layout: &Layout) -> Vec<Polyline> {
    layout
        .coils
        .iter()
        .filter(|c| c.model == FieldModel::Spiral && layout_coil_ok(c))
        .flat_map(|c| CoilField::new(c).filaments(0))
        .map(|f| Polyline {
            points_m: f.iter().map(|p| p.as_vec3()).collect(),
            color: Rgba::from(TRACK_COLOR),
            label: String::new(),
        })
        .collect()
}

/// The spiral's geometry is the core's to judge: a track that does not fit is not drawn.
fn layout_coil_ok(c: &TransmitterCoil) -> bool {
    crate::sim::coil_validation::validate_coil_model(1, c).is_ok()
}

/// The frame of a 6-DOF sensor at `position` with `world_from_sensor`: three axes, then the
/// coils' axes; the first axis and the first coil carry the legend's labels when `labelled`.
pub fn sensor_frame(
    coils: &[SensorCoilPlacement],
    position: DVec3,
    world_from_sensor: DQuat,
    labelled: bool,
) -> Vec<Polyline> {
    let v = |p: DVec3| p.as_vec3();
    let mut out = Vec::new();
    for (k, (dir, color)) in [
        (DVec3::X, Color32::from_rgb(235, 60, 60)),
        (DVec3::Y, Color32::from_rgb(60, 210, 60)),
        (DVec3::Z, Color32::from_rgb(70, 120, 255)),
    ]
    .into_iter()
    .enumerate()
    {
        out.push(Polyline {
            points_m: vec![
                v(position),
                v(position + world_from_sensor * dir * FRAME_AXIS_M),
            ],
            color: Rgba::from(color),
            label: if labelled && k == 0 {
                "6-DOF sensor frame (x, y, z)".into()
            } else {
                String::new()
            },
        });
    }
    for (k, c) in coils.iter().enumerate() {
        let centre = position + world_from_sensor * c.offset_m;
        let axis = world_from_sensor * c.axis;
        out.push(Polyline {
            points_m: vec![
                v(centre - axis * 0.5 * COIL_AXIS_M),
                v(centre + axis * 0.5 * COIL_AXIS_M),
            ],
            color: Rgba::from(SENSOR_COIL_COLOR),
            label: if labelled && k == 0 {
                "sensor coil axes".into()
            } else {
                String::new()
            },
        });
    }
    out
}

/// Where the 6-DOF frames are drawn: along the Kalman run's true path (the true rotation of a
/// 6-DOF run, roll included), else at the centre of the test volume with the sensor's z up.
/// Empty for a 5-DOF sensor.
pub fn sensor_frames(cx: &PanelContext<'_>) -> Vec<Polyline> {
    let coils = &cx.doc.layout.sensor_coils;
    if coils.is_empty() {
        return Vec::new();
    }
    let path = &cx.runs.kalman.kalman_points;
    let mut poses: Vec<(DVec3, DQuat)> = Vec::new();
    if path.is_empty() {
        if let Ok(g) = cx.doc.settings.grid() {
            let (lo, hi) = g.bounds_m();
            poses.push((0.5 * (lo + hi), DQuat::IDENTITY));
        }
    } else {
        let n = path.len();
        let step = n.div_ceil(FRAMES_ON_PATH).max(1);
        let mut idx: Vec<usize> = (0..n).step_by(step).collect();
        if idx.last() != Some(&(n - 1)) {
            idx.push(n - 1);
        }
        // The sensor's true rotation, its roll included (a 6-DOF run's points carry it); a
        // one-coil run's path has only the axis.
        poses.extend(idx.into_iter().map(|i| {
            let t = &path[i].truth;
            let rotation = path[i]
                .truth_rotation
                .unwrap_or_else(|| rotation_z_to(t.axis()));
            (t.position, rotation)
        }));
    }
    poses
        .into_iter()
        .enumerate()
        .flat_map(|(k, (p, q))| sensor_frame(coils, p, q, k == 0))
        .collect()
}

/// Adds the model shapes, the spiral tracks and the 6-DOF frames to `scene` (built from `cx`).
pub fn add_model_geometry(cx: &PanelContext<'_>, scene: &mut Scene) {
    let layout = &cx.doc.layout;
    scene.coil_shapes = layout
        .coils
        .iter()
        .zip(&mut scene.coils)
        .map(|(c, inst)| {
            let (shape, r, h) = coil_body(c);
            inst.radius_m = r;
            inst.height_m = h;
            inst.hover_text
                .push_str(&format!("\nfield model: {}", c.model));
            if c.model == FieldModel::Spiral && inst.color == Rgba::from(super::scene::COIL_COLOR) {
                inst.color = Rgba::from(BOARD_COLOR);
            }
            shape
        })
        .collect();
    scene.paths.extend(spiral_tracks(layout));
    scene.paths.extend(sensor_frames(cx));
}

/// The unit vector of `v` as f32 (for tests and callers comparing directions).
pub fn unit(v: Vec3) -> Vec3 {
    v.normalize_or_zero()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::presets::preset;

    #[test]
    fn anser_spirals_are_squares_of_their_side_with_the_cores_track() {
        let layout = preset("anser").unwrap();
        for c in &layout.coils {
            let (shape, r, h) = coil_body(c);
            assert!((r - 0.035).abs() < 1e-7 && (h - 0.0008).abs() < 1e-7);
            let CoilShape::Square { side_dir } = shape else {
                panic!("a spiral is drawn square")
            };
            // The first side of the track (its vertices 0 → 1) runs along side_dir.
            let track = CoilField::new(c).filaments(0).remove(0);
            let first = (track[1] - track[0]).as_vec3();
            assert!(
                unit(first).dot(side_dir) > 1.0 - 1e-6,
                "{first} vs {side_dir}"
            );
            // Every vertex lies within the square (half side 35 mm) around the centre, but the
            // bottom layer's lead, which runs one pitch (0.75 mm) outside beside the top's.
            let u = side_dir.as_dvec3();
            let w = c.axis().cross(u);
            let bound = 0.035 + c.geometry.spiral_pitch_m() + 1e-7;
            let mut outside = 0;
            for p in &track {
                let d = *p - c.position;
                assert!(d.dot(u).abs() <= bound && d.dot(w).abs() <= bound, "{d}");
                outside += usize::from(d.dot(u).abs().max(d.dot(w).abs()) > 0.035 + 1e-7);
            }
            assert!(outside <= 3, "{outside} vertices outside the square");
        }
        let tracks = spiral_tracks(&layout);
        assert_eq!(tracks.len(), 8);
        // 25 turns per layer on two layers: 4 × 25 × 2 segments plus via, feed and the closing vertex.
        assert_eq!(tracks[0].points_m.len(), 2 * 100 + 3);
        // The paper's dipoles keep their cylinders of R_t × D_t and have no track.
        let b = preset("b").unwrap();
        assert!(spiral_tracks(&b).is_empty());
        let (shape, r, h) = coil_body(&b.coils[0]);
        assert_eq!(shape, CoilShape::Cylinder);
        assert!((r - 0.015).abs() < 1e-7 && (h - 0.030).abs() < 1e-7);
        let (_, r, h) = coil_body(&b.coils[0].with_model(FieldModel::Loop));
        assert!((r - 0.015).abs() < 1e-7 && (h - 0.0015).abs() < 1e-7);
    }

    #[test]
    fn the_sensor_frame_is_orthonormal_and_its_coil_axes_are_rotated_with_it() {
        let coils = super::super::sensor_panel::default_six_dof_coils();
        let q = DQuat::from_rotation_x(0.7) * DQuat::from_rotation_z(0.3);
        let p = DVec3::new(0.01, 0.02, 0.2);
        let lines = sensor_frame(&coils, p, q, true);
        assert_eq!(lines.len(), 3 + coils.len());
        let dirs: Vec<Vec3> = lines[..3]
            .iter()
            .map(|l| l.points_m[1] - l.points_m[0])
            .collect();
        for (i, d) in dirs.iter().enumerate() {
            assert!((d.length() - FRAME_AXIS_M as f32).abs() < 1e-6);
            for e in &dirs[i + 1..] {
                assert!(d.dot(*e).abs() < 1e-9);
            }
        }
        assert!((dirs[0].cross(dirs[1]).normalize() - dirs[2].normalize()).length() < 1e-5);
        for (l, c) in lines[3..].iter().zip(&coils) {
            let axis = unit(l.points_m[1] - l.points_m[0]);
            assert!((axis - (q * c.axis).as_vec3()).length() < 1e-5);
            let mid = 0.5 * (l.points_m[0] + l.points_m[1]);
            assert!((mid - (p + q * c.offset_m).as_vec3()).length() < 1e-6);
        }
        assert_eq!(lines[0].label, "6-DOF sensor frame (x, y, z)");
        assert!(
            sensor_frame(&coils, p, q, false)
                .iter()
                .all(|l| l.label.is_empty())
        );
    }
}
