//! Geometry of the 3D view, built on the CPU: the unit cylinder mesh every coil is an instance
//! of, and the line segments of the volume box, the world axes, the ground grid, polylines and
//! highlight rings. Kept deliberately small (24-segment cylinders) so that a software
//! rasteriser draws the view well within a frame.

use bytemuck::{Pod, Zeroable};
use glam::Vec3;

/// Number of segments around a cylinder (and around highlight rings).
pub const CYLINDER_SEGMENTS: usize = 24;

/// One vertex of a lit mesh: position and outward unit normal, in the mesh's local frame.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct MeshVertex {
    /// Position (local units).
    pub position: [f32; 3],
    /// Unit normal.
    pub normal: [f32; 3],
}

/// The closed cylinder of radius 1 and height 1 along local z, centred on the origin
/// (z ∈ [−½, ½]): a mantle with smooth normals and two flat caps, `segments` around.
/// Returns (vertices, triangle-list indices) with counter-clockwise front faces seen from
/// outside.
pub fn unit_cylinder(segments: usize) -> (Vec<MeshVertex>, Vec<u16>) {
    let n = segments.max(3);
    let mut v = Vec::with_capacity(4 * n + 2);
    let mut idx = Vec::with_capacity(12 * n);
    let ring = |i: usize| {
        let a = std::f32::consts::TAU * i as f32 / n as f32;
        (a.cos(), a.sin())
    };
    // Mantle: 2 vertices per segment edge.
    for i in 0..n {
        let (c, s) = ring(i);
        v.push(MeshVertex {
            position: [c, s, -0.5],
            normal: [c, s, 0.0],
        });
        v.push(MeshVertex {
            position: [c, s, 0.5],
            normal: [c, s, 0.0],
        });
    }
    for i in 0..n {
        let j = (i + 1) % n;
        let (b0, t0, b1, t1) = (2 * i, 2 * i + 1, 2 * j, 2 * j + 1);
        idx.extend([b0, b1, t1, b0, t1, t0].map(|k| k as u16));
    }
    // Caps: centre + ring each.
    for (z, nz) in [(0.5f32, 1.0f32), (-0.5, -1.0)] {
        let centre = v.len();
        v.push(MeshVertex {
            position: [0.0, 0.0, z],
            normal: [0.0, 0.0, nz],
        });
        let first = v.len();
        for i in 0..n {
            let (c, s) = ring(i);
            v.push(MeshVertex {
                position: [c, s, z],
                normal: [0.0, 0.0, nz],
            });
        }
        for i in 0..n {
            let (a, b) = (first + i, first + (i + 1) % n);
            let tri = if nz > 0.0 {
                [centre, a, b]
            } else {
                [centre, b, a]
            };
            idx.extend(tri.map(|k| k as u16));
        }
    }
    (v, idx)
}

/// A straight line segment with a colour and a width in screen pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// Start (m).
    pub a: Vec3,
    /// End (m).
    pub b: Vec3,
    /// Linear premultiplied colour.
    pub color: egui::Rgba,
    /// Width (physical pixels).
    pub width_px: f32,
}

/// The 12 edges of the axis-aligned box `min..max`.
pub fn box_edges(min: Vec3, max: Vec3) -> [(Vec3, Vec3); 12] {
    let c = |i: u8| {
        Vec3::new(
            if i & 1 == 0 { min.x } else { max.x },
            if i & 2 == 0 { min.y } else { max.y },
            if i & 4 == 0 { min.z } else { max.z },
        )
    };
    // Pairs of corners differing in one bit.
    let pairs: [(u8, u8); 12] = [
        (0, 1),
        (2, 3),
        (4, 5),
        (6, 7),
        (0, 2),
        (1, 3),
        (4, 6),
        (5, 7),
        (0, 4),
        (1, 5),
        (2, 6),
        (3, 7),
    ];
    pairs.map(|(i, j)| (c(i), c(j)))
}

/// A circle of `radius` around `centre` in the plane perpendicular to unit `normal`, as
/// `segments` chords.
pub fn circle(centre: Vec3, normal: Vec3, radius: f32, segments: usize) -> Vec<(Vec3, Vec3)> {
    let n = normal.normalize_or(Vec3::Z);
    let (u, w) = n.any_orthonormal_pair();
    let point = |i: usize| {
        let a = std::f32::consts::TAU * i as f32 / segments as f32;
        centre + radius * (a.cos() * u + a.sin() * w)
    };
    (0..segments).map(|i| (point(i), point(i + 1))).collect()
}

/// Lines of a square grid on the plane z = 0: from −`half` to +`half` in x and y, every `step`.
pub fn ground_grid(half_m: f32, step_m: f32) -> Vec<(Vec3, Vec3)> {
    let k = (half_m / step_m).round() as i32;
    let mut out = Vec::with_capacity(2 * (2 * k as usize + 1));
    for i in -k..=k {
        let s = i as f32 * step_m;
        out.push((Vec3::new(s, -half_m, 0.0), Vec3::new(s, half_m, 0.0)));
        out.push((Vec3::new(-half_m, s, 0.0), Vec3::new(half_m, s, 0.0)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_is_closed_and_normals_point_out() {
        let (v, idx) = unit_cylinder(CYLINDER_SEGMENTS);
        assert_eq!(idx.len(), 12 * CYLINDER_SEGMENTS);
        assert!(idx.iter().all(|&i| (i as usize) < v.len()));
        for tri in idx.chunks_exact(3) {
            let tri: [u16; 3] = tri.try_into().unwrap();
            let p = tri.map(|i| Vec3::from(v[i as usize].position));
            let face_n = (p[1] - p[0]).cross(p[2] - p[0]);
            let centroid = (p[0] + p[1] + p[2]) / 3.0;
            // Counter-clockwise seen from outside: the face normal points away from the axis
            // (mantle) or away from the mid-plane (caps).
            let outward = Vec3::new(centroid.x, centroid.y, 0.0) + Vec3::new(0.0, 0.0, centroid.z);
            assert!(face_n.dot(outward) > 0.0, "{p:?}");
        }
        for vert in &v {
            assert!((Vec3::from(vert.normal).length() - 1.0).abs() < 1e-6);
            let p = Vec3::from(vert.position);
            assert!(p.z.abs() <= 0.5 && p.truncate().length() <= 1.0 + 1e-6);
        }
    }

    #[test]
    fn box_edges_have_axis_aligned_lengths() {
        let (lo, hi) = (Vec3::new(-0.25, -0.25, 0.05), Vec3::new(0.25, 0.25, 0.55));
        let edges = box_edges(lo, hi);
        let total: f32 = edges.iter().map(|(a, b)| (*b - *a).length()).sum();
        assert!((total - 4.0 * (0.5 + 0.5 + 0.5)).abs() < 1e-5);
        for (a, b) in edges {
            assert_eq!(
                ((b - a).abs().cmpgt(Vec3::splat(1e-9)))
                    .bitmask()
                    .count_ones(),
                1
            );
        }
    }

    #[test]
    fn circle_lies_on_its_plane() {
        let n = Vec3::new(1.0, 2.0, 2.0).normalize();
        let c = Vec3::new(0.1, 0.2, 0.3);
        for (a, _) in circle(c, n, 0.02, 24) {
            assert!((a - c).dot(n).abs() < 1e-6);
            assert!(((a - c).length() - 0.02).abs() < 1e-6);
        }
    }
}
