//! Turns a [`Scene`] and the camera into the plain per-frame instance data the GPU draws
//! ([`FrameData`]), and draws the same data flat with egui's painter when there is no GPU.

use glam::Vec3;

use super::mesh::{CYLINDER_SEGMENTS, box_edges, circle, ground_grid};
use super::overlay::AXIS_LENGTH_M;
use super::renderer::{CoilGpu, FrameData, PointGpu, SegmentGpu, Uniforms};
use super::{PickTarget, Projector, Scene, View3d, handle_distance_m};

const HIGHLIGHT: egui::Rgba = egui::Rgba::from_rgba_premultiplied(1.0, 0.78, 0.15, 1.0);

fn rgba(c: egui::Rgba) -> [f32; 4] {
    c.to_array()
}

fn push_segment(out: &mut Vec<SegmentGpu>, a: Vec3, b: Vec3, color: egui::Rgba, width_px: f32) {
    out.push(SegmentGpu {
        a_width: a.extend(width_px).to_array(),
        b: b.extend(0.0).to_array(),
        color: rgba(color),
    });
}

/// The in-plane directions `(u, w)` of a coil's body and the shader's square flag
/// (`params[1]`: 1 maps the unit cylinder's rim onto the square `max(|x|, |y|) = 1`).
pub(super) fn shape_frame(axis: Vec3, shape: super::CoilShape) -> (Vec3, Vec3, f32) {
    match shape {
        super::CoilShape::Square { side_dir } => {
            let u =
                (side_dir - side_dir.dot(axis) * axis).normalize_or(axis.any_orthonormal_vector());
            (u, axis.cross(u), 1.0)
        }
        super::CoilShape::Cylinder => {
            let (u, w) = axis.any_orthonormal_pair();
            (u, w, 0.0)
        }
    }
}

/// A point of the unit cylinder's rim at angle `a`, on the square when `square` (as the shader
/// maps it).
pub(super) fn rim_point(a: f32, square: bool) -> (f32, f32) {
    let (c, s) = (a.cos(), a.sin());
    if square {
        let m = c.abs().max(s.abs());
        (c / m, s / m)
    } else {
        (c, s)
    }
}

/// The frame's instance data: coils with highlight, grid points, the selected coil's handle,
/// and line segments for the ground grid, box, axes, paths and selection rings.
pub(super) fn build(
    view: &View3d,
    scene: &Scene,
    projector: &Projector,
    pixels_per_point: f32,
) -> FrameData {
    let cam = &view.camera;
    let rect = projector.rect;
    let ppp = pixels_per_point;
    let light = (0.35 * cam.right() + 0.6 * cam.up() + cam.back()).normalize();
    let uniforms = Uniforms {
        clip_from_world: projector.clip_from_world.to_cols_array_2d(),
        eye: cam.eye_m().extend(1.0).to_array(),
        cam_right: cam.right().extend(0.0).to_array(),
        cam_up: cam.up().extend(0.0).to_array(),
        light_dir: light.extend(0.35).to_array(),
        viewport_px: [rect.width() * ppp, rect.height() * ppp],
        encode_srgb: 0, // set in prepare from the target format
        _pad: 0,
    };

    let hovered_coil = match view.hovered {
        Some(PickTarget::Coil(i)) => Some(i),
        _ => None,
    };
    let coils = scene
        .coils
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let axis = c.axis.normalize_or(Vec3::Z);
            let shape = scene.coil_shapes.get(i).copied().unwrap_or_default();
            let (u, w, square) = shape_frame(axis, shape);
            let m = glam::Mat4::from_cols(
                (u * c.radius_m).extend(0.0),
                (w * c.radius_m).extend(0.0),
                (axis * c.height_m).extend(0.0),
                c.centre_m.extend(1.0),
            );
            let highlight = if scene.selected_coil == Some(i) {
                1.0
            } else if hovered_coil == Some(i) {
                0.5
            } else {
                0.0
            };
            CoilGpu {
                world_from_local: m.to_cols_array_2d(),
                color: rgba(c.color),
                params: [highlight, square, 0.0, 0.0],
            }
        })
        .collect();

    let mut points: Vec<PointGpu> = scene
        .points
        .iter()
        .map(|p| PointGpu {
            position_radius: p.position_m.extend(view.options.point_radius_m).to_array(),
            color: rgba(p.color),
        })
        .collect();

    let mut segments =
        Vec::with_capacity(64 + scene.paths.iter().map(|p| p.points_m.len()).sum::<usize>());
    let line_px = ppp;
    if view.options.show_ground_grid {
        let extent = view
            .last_bounds
            .map_or(0.3, |(lo, hi)| {
                lo.abs().max(hi.abs()).truncate().max_element()
            })
            .clamp(0.1, 2.0);
        let half = (extent / 0.05).ceil() * 0.05 + 0.05;
        let grid = egui::Rgba::from_rgba_premultiplied(0.05, 0.055, 0.065, 0.4);
        for (a, b) in ground_grid(half, 0.05) {
            push_segment(&mut segments, a, b, grid, line_px);
        }
    }
    if let Some((lo, hi)) = scene.volume_box_m {
        let c = egui::Rgba::from_rgba_premultiplied(0.55, 0.55, 0.6, 1.0);
        for (a, b) in box_edges(lo, hi) {
            push_segment(&mut segments, a, b, c, 1.5 * line_px);
        }
    }
    if view.options.show_axes {
        for (dir, c) in [
            (Vec3::X, egui::Rgba::from_rgb(0.9, 0.12, 0.12)),
            (Vec3::Y, egui::Rgba::from_rgb(0.12, 0.75, 0.12)),
            (Vec3::Z, egui::Rgba::from_rgb(0.15, 0.3, 1.0)),
        ] {
            push_segment(
                &mut segments,
                Vec3::ZERO,
                dir * AXIS_LENGTH_M,
                c,
                2.5 * line_px,
            );
        }
    }
    // Ghost coils: the outline of each (both caps and four lines along the side).
    for g in &scene.ghost_coils {
        let axis = g.axis.normalize_or(Vec3::Z);
        let caps = [-0.5, 0.5].map(|h| g.centre_m + axis * h * g.height_m);
        for cap in caps {
            for (a, b) in circle(cap, axis, g.radius_m, CYLINDER_SEGMENTS) {
                push_segment(&mut segments, a, b, g.color, 1.5 * line_px);
            }
        }
        let (u, w) = axis.any_orthonormal_pair();
        for side in [u, w, -u, -w] {
            let r = side * g.radius_m;
            push_segment(
                &mut segments,
                caps[0] + r,
                caps[1] + r,
                g.color,
                1.5 * line_px,
            );
        }
    }
    for path in &scene.paths {
        for pair in path.points_m.windows(2) {
            push_segment(&mut segments, pair[0], pair[1], path.color, 2.0 * line_px);
        }
    }
    // Each coil's axis direction (the sign of its moment) as a short stub out of its +axis cap.
    for c in &scene.coils {
        let axis = c.axis.normalize_or(Vec3::Z);
        let top = c.centre_m + axis * 0.5 * c.height_m;
        let stub = egui::Rgba::from_rgb(0.85, 0.85, 0.85);
        push_segment(
            &mut segments,
            top,
            top + axis * 0.6 * c.height_m,
            stub,
            1.5 * line_px,
        );
    }
    // Selected coil: rings around its caps, the handle's stem and knob.
    if let Some(i) = scene.selected_coil
        && let Some(c) = scene.coils.get(i)
    {
        let axis = c.axis.normalize_or(Vec3::Z);
        for h in [-0.5, 0.5] {
            for (a, b) in circle(
                c.centre_m + axis * h * c.height_m,
                axis,
                c.radius_m * 1.12,
                CYLINDER_SEGMENTS,
            ) {
                push_segment(&mut segments, a, b, HIGHLIGHT, 2.0 * line_px);
            }
        }
        let dir = view.handle_direction(scene).map_or(axis, |(_, d)| d);
        let knob = c.centre_m + dir * handle_distance_m(c);
        // The stem leaves the body at the rim (or cap) nearest the handle.
        let across = dir - dir.dot(axis) * axis;
        let base = c.centre_m
            + axis * (0.5 * c.height_m * dir.dot(axis).signum())
            + across.normalize_or_zero() * c.radius_m * across.length().min(1.0);
        push_segment(&mut segments, base, knob, HIGHLIGHT, 2.0 * line_px);
        let ppm = projector.points_per_metre_at(knob);
        let radius = (6.0 / ppm).max(0.3 * c.radius_m);
        let hot = matches!(view.hovered, Some(PickTarget::RotateHandle(_)))
            || matches!(view.interaction, super::Interaction::Rotate(_));
        let knob_color = if hot {
            egui::Rgba::from_rgb(1.0, 1.0, 0.6)
        } else {
            HIGHLIGHT
        };
        points.push(PointGpu {
            position_radius: knob.extend(radius).to_array(),
            color: rgba(knob_color),
        });
    }

    FrameData {
        uniforms,
        coils,
        points,
        segments,
    }
}

/// Draws `frame` with egui's painter, flat and without depth testing (far things first):
/// used when there is no wgpu renderer, so the view still shows where things are and still
/// reacts to the mouse.
pub(super) fn flat_fallback_ui(painter: &egui::Painter, projector: &Projector, frame: &FrameData) {
    let to_color = |c: [f32; 4]| {
        egui::Color32::from(egui::Rgba::from_rgba_premultiplied(c[0], c[1], c[2], c[3]))
    };
    let ppp = (frame.uniforms.viewport_px[0] / projector.rect.width().max(1.0)).max(0.1);
    for s in &frame.segments {
        let a = Vec3::new(s.a_width[0], s.a_width[1], s.a_width[2]);
        let b = Vec3::new(s.b[0], s.b[1], s.b[2]);
        if let (Some((pa, _)), Some((pb, _))) = (projector.project(a), projector.project(b)) {
            painter.line_segment(
                [pa, pb],
                egui::Stroke::new(s.a_width[3] / ppp, to_color(s.color)),
            );
        }
    }
    // Coils as their projected cap outlines and points as discs, far to near.
    enum Item<'a> {
        Coil(&'a CoilGpu),
        Point(&'a PointGpu),
    }
    let mut items: Vec<(f32, Item<'_>)> = Vec::new();
    for c in &frame.coils {
        let m = glam::Mat4::from_cols_array_2d(&c.world_from_local);
        if let Some((_, d)) = projector.project(m.w_axis.truncate()) {
            items.push((d, Item::Coil(c)));
        }
    }
    for p in &frame.points {
        let pos = Vec3::new(
            p.position_radius[0],
            p.position_radius[1],
            p.position_radius[2],
        );
        if let Some((_, d)) = projector.project(pos) {
            items.push((d, Item::Point(p)));
        }
    }
    items.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, item) in items {
        match item {
            Item::Coil(c) => {
                let m = glam::Mat4::from_cols_array_2d(&c.world_from_local);
                let fill = to_color(c.color);
                let stroke = egui::Stroke::new(
                    if c.params[0] > 0.9 { 2.5 } else { 1.0 },
                    if c.params[0] > 0.9 {
                        egui::Color32::from_rgb(255, 200, 40)
                    } else {
                        egui::Color32::from_gray(220)
                    },
                );
                let ring = |z: f32| -> Vec<egui::Pos2> {
                    (0..CYLINDER_SEGMENTS)
                        .filter_map(|k| {
                            let a = std::f32::consts::TAU * k as f32 / CYLINDER_SEGMENTS as f32;
                            let (x, y) = rim_point(a, c.params[1] > 0.5);
                            let p = m.transform_point3(Vec3::new(x, y, z));
                            projector.project(p).map(|(s, _)| s)
                        })
                        .collect()
                };
                for z in [-0.5, 0.5] {
                    let pts = ring(z);
                    if pts.len() == CYLINDER_SEGMENTS {
                        painter.add(egui::Shape::convex_polygon(pts, fill, stroke));
                    }
                }
            }
            Item::Point(p) => {
                let pos = Vec3::new(
                    p.position_radius[0],
                    p.position_radius[1],
                    p.position_radius[2],
                );
                if let Some((s, _)) = projector.project(pos) {
                    let r = (p.position_radius[3] * projector.points_per_metre_at(pos)).max(1.5);
                    painter.circle_filled(s, r, to_color(p.color));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_body_has_its_rim_on_the_square_and_its_sides_along_side_dir() {
        // Every rim vertex of the cylinder mesh lands on max(|x|, |y|) = 1, the corners included
        // (24 segments: 45° is a vertex).
        for k in 0..CYLINDER_SEGMENTS {
            let a = std::f32::consts::TAU * k as f32 / CYLINDER_SEGMENTS as f32;
            let (x, y) = rim_point(a, true);
            assert!((x.abs().max(y.abs()) - 1.0).abs() < 1e-6, "{k}: ({x}, {y})");
            let (cx, cy) = rim_point(a, false);
            assert!(((cx * cx + cy * cy).sqrt() - 1.0).abs() < 1e-6);
        }
        let (x, y) = rim_point(std::f32::consts::FRAC_PI_4, true);
        assert!((x - 1.0).abs() < 1e-6 && (y - 1.0).abs() < 1e-6);
        // The square's u is side_dir (made perpendicular to the axis), (u, w, axis) right-handed.
        let axis = Vec3::new(0.0, 0.6, 0.8);
        let (u, w, flag) = shape_frame(
            axis,
            super::super::CoilShape::Square {
                side_dir: Vec3::new(1.0, 0.0, 0.1),
            },
        );
        assert_eq!(flag, 1.0);
        assert!(u.dot(axis).abs() < 1e-6 && (u.length() - 1.0).abs() < 1e-6);
        assert!(u.x > 0.99, "{u}");
        assert!((u.cross(w) - axis).length() < 1e-6);
        let (_, _, flag) = shape_frame(axis, super::super::CoilShape::Cylinder);
        assert_eq!(flag, 0.0);
    }
}
