//! Distorters in the 3D view: a sphere drawn as a shaded disc of its projected size, a plane as a
//! translucent square around its point with its normal and a handle, and rings around flagged
//! grid points. Drawn with egui's painter over (spheres, rings) or under (planes) the 3D
//! content, so they look the same with the GPU and in the flat fallback and need no pipeline;
//! picked analytically on the CPU like everything else ([`super::picking`]).

use super::camera::Projector;
use super::picking::{Ray, ray_sphere};
use glam::Vec3;

/// The shape of a distorter (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DistorterShape {
    /// A sphere.
    Sphere {
        /// Centre (m).
        centre_m: Vec3,
        /// Radius (m).
        radius_m: f32,
    },
    /// The surface of a half-space.
    Plane {
        /// A point on it (m): where it is drawn and grabbed.
        point_m: Vec3,
        /// Unit normal, out of the metal.
        normal: Vec3,
    },
}

/// One distorter as the view draws it.
#[derive(Clone, Debug, PartialEq)]
pub struct DistorterInstance {
    /// Where and what.
    pub shape: DistorterShape,
    /// Colour (linear, premultiplied).
    pub color: egui::Rgba,
    /// Tooltip when hovered.
    pub hover_text: String,
}

impl DistorterInstance {
    /// The point a drag moves: the sphere's centre, the plane's point (m).
    pub fn anchor_m(&self) -> Vec3 {
        match self.shape {
            DistorterShape::Sphere { centre_m, .. } => centre_m,
            DistorterShape::Plane { point_m, .. } => point_m,
        }
    }
}

/// Half the side of the square a plane is drawn as (m): it covers the paper's test volume.
pub const PLANE_HALF_SIZE_M: f32 = 0.35;
/// Radius of a plane's handle on screen (points).
pub const PLANE_HANDLE_RADIUS_PT: f32 = 9.0;

/// The nearest distorter the ray meets: a sphere's body or a plane's handle (a sphere of
/// [`PLANE_HANDLE_RADIUS_PT`] around its point; the plane itself would cover the whole view).
/// Returns `(index, t)`.
pub fn pick_distorter(
    ray: &Ray,
    projector: &Projector,
    distorters: &[DistorterInstance],
) -> Option<(usize, f32)> {
    let mut best: Option<(usize, f32)> = None;
    for (i, d) in distorters.iter().enumerate() {
        let t = match d.shape {
            DistorterShape::Sphere { centre_m, radius_m } => ray_sphere(ray, centre_m, radius_m),
            DistorterShape::Plane { point_m, .. } => {
                let r = PLANE_HANDLE_RADIUS_PT / projector.points_per_metre_at(point_m);
                ray_sphere(ray, point_m, r)
            }
        };
        if let Some(t) = t
            && best.is_none_or(|(_, b)| t < b)
        {
            best = Some((i, t));
        }
    }
    best
}

/// Two unit vectors spanning the plane of `normal`.
fn plane_basis(normal: Vec3) -> (Vec3, Vec3) {
    let n = normal.try_normalize().unwrap_or(Vec3::Z);
    let u = n.any_orthonormal_vector();
    (u, n.cross(u))
}

/// Draws the planes (call before the 3D content, so that coils and points cover them).
pub fn draw_planes_ui(
    painter: &egui::Painter,
    projector: &Projector,
    distorters: &[DistorterInstance],
) {
    for d in distorters {
        let DistorterShape::Plane { point_m, normal } = d.shape else {
            continue;
        };
        let (u, v) = plane_basis(normal);
        let s = PLANE_HALF_SIZE_M;
        let corners = [u + v, u - v, -u - v, -u + v].map(|c| point_m + c * s);
        let pts: Option<Vec<egui::Pos2>> = corners
            .iter()
            .map(|&c| projector.project(c).map(|(p, _)| p))
            .collect();
        let color = egui::Color32::from(d.color);
        if let Some(pts) = pts {
            painter.add(egui::Shape::convex_polygon(
                pts.clone(),
                color.gamma_multiply(0.18),
                egui::Stroke::new(1.5, color.gamma_multiply(0.8)),
            ));
            // A few grid lines, so that the plane reads as a surface in perspective.
            for k in 1..4 {
                let f = -1.0 + 0.5 * k as f32;
                for (a, b) in [
                    (point_m + (u * f + v) * s, point_m + (u * f - v) * s),
                    (point_m + (v * f + u) * s, point_m + (v * f - u) * s),
                ] {
                    if let (Some((pa, _)), Some((pb, _))) =
                        (projector.project(a), projector.project(b))
                    {
                        painter.line_segment(
                            [pa, pb],
                            egui::Stroke::new(0.8, color.gamma_multiply(0.35)),
                        );
                    }
                }
            }
        }
    }
}

/// Draws the spheres as shaded discs and the planes' handles and normals (call after the 3D
/// content).
pub fn draw_distorters_ui(
    painter: &egui::Painter,
    projector: &Projector,
    distorters: &[DistorterInstance],
    hovered: Option<usize>,
) {
    for (i, d) in distorters.iter().enumerate() {
        let color = egui::Color32::from(d.color);
        let outline = if hovered == Some(i) {
            egui::Stroke::new(2.5, egui::Color32::WHITE)
        } else {
            egui::Stroke::new(1.0, egui::Color32::from_gray(20))
        };
        match d.shape {
            DistorterShape::Sphere { centre_m, radius_m } => {
                let Some((c, depth)) = projector.project(centre_m) else {
                    continue;
                };
                if !(0.0..=1.0).contains(&depth) {
                    continue;
                }
                let r = (radius_m * projector.points_per_metre_at(centre_m)).max(3.0);
                // Shading: concentric discs shifted towards the light (upper left), darker
                // outside, lighter inside: reads as a lit sphere without a mesh.
                painter.circle_filled(c, r, color.gamma_multiply(0.55));
                for k in 1..=5 {
                    let f = k as f32 / 6.0;
                    let centre = c + egui::vec2(-0.35, -0.35) * r * f;
                    let light = egui::Color32::from_rgb(
                        lerp(color.r(), 255, 0.5 * f * f),
                        lerp(color.g(), 255, 0.5 * f * f),
                        lerp(color.b(), 255, 0.5 * f * f),
                    );
                    painter.circle_filled(centre, r * (1.0 - f), light);
                }
                painter.circle_stroke(c, r, outline);
            }
            DistorterShape::Plane { point_m, normal } => {
                let Some((p, _)) = projector.project(point_m) else {
                    continue;
                };
                let n = normal.try_normalize().unwrap_or(Vec3::Z);
                if let Some((tip, _)) = projector.project(point_m + n * 0.05) {
                    painter.arrow(p, tip - p, egui::Stroke::new(2.0, color));
                }
                painter.circle_filled(p, PLANE_HANDLE_RADIUS_PT, color.gamma_multiply(0.9));
                painter.circle_stroke(p, PLANE_HANDLE_RADIUS_PT, outline);
            }
        }
    }
}

fn lerp(a: u8, b: u8, t: f32) -> u8 {
    (f32::from(a) + (f32::from(b) - f32::from(a)) * t).round() as u8
}

/// Colour of the rings around flagged grid points: amber, outside the distortion map's blue –
/// grey – red scale, so that a ring stands out around a red point too.
pub const FLAG_RING_COLOR: egui::Color32 = egui::Color32::from_rgb(255, 196, 40);

/// Rings around the grid points `rings` (indices into `points`), a little larger than a point.
pub fn draw_rings_ui(
    painter: &egui::Painter,
    projector: &Projector,
    points: &[super::PointInstance],
    rings: &[usize],
    point_radius_m: f32,
) {
    for &i in rings {
        let Some(p) = points.get(i) else { continue };
        if let Some((c, depth)) = projector.project(p.position_m)
            && (0.0..=1.0).contains(&depth)
        {
            let r = (point_radius_m * projector.points_per_metre_at(p.position_m)).max(2.0) + 3.0;
            painter.circle_stroke(c, r, egui::Stroke::new(1.5, FLAG_RING_COLOR));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gui::view3d::OrbitCamera;

    #[test]
    fn the_ray_through_a_spheres_projected_centre_picks_it_and_a_plane_by_its_handle() {
        let cam = OrbitCamera::default();
        let rect = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(800.0, 600.0));
        let p = cam.projector(rect);
        let ds = vec![
            DistorterInstance {
                shape: DistorterShape::Sphere {
                    centre_m: Vec3::new(0.0, 0.3, 0.3),
                    radius_m: 0.02,
                },
                color: egui::Rgba::WHITE,
                hover_text: String::new(),
            },
            DistorterInstance {
                shape: DistorterShape::Plane {
                    point_m: Vec3::new(0.0, 0.0, -0.05),
                    normal: Vec3::Z,
                },
                color: egui::Rgba::WHITE,
                hover_text: String::new(),
            },
        ];
        for (i, d) in ds.iter().enumerate() {
            let (c, _) = p.project(d.anchor_m()).unwrap();
            let hit = pick_distorter(&p.ray(c), &p, &ds).unwrap();
            assert_eq!(hit.0, i);
            // The hit is in front of the anchor, at most a radius (or the handle's) nearer.
            let along = (d.anchor_m() - p.ray(c).origin).length();
            assert!(
                hit.1 <= along + 1e-4 && hit.1 > along - 0.05,
                "{hit:?} {along}"
            );
        }
        // 40 points beside the plane's handle: the plane is not picked.
        let (c, _) = p.project(ds[1].anchor_m()).unwrap();
        let miss = pick_distorter(&p.ray(c + egui::vec2(40.0, 0.0)), &p, &ds[1..]);
        assert!(miss.is_none());
    }

    #[test]
    fn the_plane_basis_spans_the_plane() {
        for n in [Vec3::Z, Vec3::X, Vec3::new(1.0, 2.0, -0.5).normalize()] {
            let (u, v) = plane_basis(n);
            assert!(u.dot(n).abs() < 1e-6 && v.dot(n).abs() < 1e-6 && u.dot(v).abs() < 1e-6);
            assert!((u.length() - 1.0).abs() < 1e-6 && (v.length() - 1.0).abs() < 1e-6);
        }
    }
}
