//! Analytic ray casting on the CPU for hovering and clicking in the 3D view: rays against
//! finite capped cylinders (the transmitter coils), spheres (grid points, handles) and planes.
//! No GPU read-back is involved, so picking works the same with or without a GPU.

use glam::Vec3;

/// A half-line `origin + t · dir`, `t ≥ 0`, with a unit direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point (m).
    pub origin: Vec3,
    /// Unit direction.
    pub dir: Vec3,
}

impl Ray {
    /// A ray from `origin` along `dir` (normalised here; a zero `dir` gives +z rather than NaN).
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Self {
            origin,
            dir: dir.try_normalize().unwrap_or(Vec3::Z),
        }
    }

    /// The point at parameter `t` (m along the ray).
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + t * self.dir
    }
}

/// Smallest `t ≥ 0` where the ray meets the sphere of `radius` around `centre`; a ray that
/// starts inside gives the exit point. Solves `|o + t d − c|² = r²`.
pub fn ray_sphere(ray: &Ray, centre: Vec3, radius: f32) -> Option<f32> {
    let (near, far) = ray_sphere_both(ray, centre, radius)?;
    if near >= 0.0 {
        Some(near)
    } else if far >= 0.0 {
        Some(far)
    } else {
        None
    }
}

/// Both parameters `(t_near, t_far)` (possibly negative) where the *line* of the ray meets the
/// sphere, or `None` if it misses.
pub fn ray_sphere_both(ray: &Ray, centre: Vec3, radius: f32) -> Option<(f32, f32)> {
    let w = ray.origin - centre;
    let b = w.dot(ray.dir);
    let c = w.length_squared() - radius * radius;
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some((-b - s, -b + s))
}

/// Smallest `t ≥ 0` where the ray meets the closed cylinder with centre `centre`, unit
/// `axis`, `radius` and `height` (caps included).
///
/// With `w = o − c` split along the axis (`w_a = w·a`, `d_a = d·a`) and across it
/// (`w⊥ = w − w_a a`, `d⊥ = d − d_a a`): the mantle solves `|w⊥ + t d⊥|² = r²` with
/// `|w_a + t d_a| ≤ h/2`; the caps are `t = (±h/2 − w_a)/d_a` with `|w⊥ + t d⊥| ≤ r`. A ray
/// parallel to the axis meets only the caps; one perpendicular to it only the mantle.
pub fn ray_capped_cylinder(
    ray: &Ray,
    centre: Vec3,
    axis: Vec3,
    radius: f32,
    height: f32,
) -> Option<f32> {
    let a = axis.try_normalize()?;
    let half = 0.5 * height;
    let w = ray.origin - centre;
    let (wa, da) = (w.dot(a), ray.dir.dot(a));
    let wp = w - wa * a;
    let dp = ray.dir - da * a;
    let r2 = radius * radius;
    let mut best: Option<f32> = None;
    let mut consider = |t: f32| {
        if t >= 0.0 && best.is_none_or(|b| t < b) {
            best = Some(t);
        }
    };
    // Mantle.
    let qa = dp.length_squared();
    if qa > 1e-12 {
        let qb = wp.dot(dp);
        let qc = wp.length_squared() - r2;
        let disc = qb * qb - qa * qc;
        if disc >= 0.0 {
            let s = disc.sqrt();
            for t in [(-qb - s) / qa, (-qb + s) / qa] {
                if (wa + t * da).abs() <= half {
                    consider(t);
                }
            }
        }
    }
    // Caps.
    if da.abs() > 1e-12 {
        for h in [-half, half] {
            let t = (h - wa) / da;
            if (wp + t * dp).length_squared() <= r2 {
                consider(t);
            }
        }
    }
    best
}

/// Parameter `t` where the ray meets the plane through `point` with normal `normal`; `None`
/// when the ray is parallel to the plane or the plane lies behind the origin.
pub fn ray_plane(ray: &Ray, point: Vec3, normal: Vec3) -> Option<f32> {
    let denom = ray.dir.dot(normal);
    if denom.abs() < 1e-9 {
        return None;
    }
    let t = (point - ray.origin).dot(normal) / denom;
    (t >= 0.0).then_some(t)
}

/// Parameter `s` of the point `p + s · u` (`u` unit) on a line that comes closest to the ray's
/// line; `None` when the two are (nearly) parallel, where every `s` is equally close.
/// Minimises `|p + s u − o − t d|²`: `s = (b e − c d') / (1 − b²)` with `b = u·d`,
/// `w = p − o`, `d' = u·w`, `e = d·w`.
pub fn line_param_closest_to_ray(p: Vec3, u: Vec3, ray: &Ray) -> Option<f32> {
    let w = p - ray.origin;
    let b = u.dot(ray.dir);
    let denom = 1.0 - b * b;
    if denom < 1e-6 {
        return None;
    }
    let (d, e) = (u.dot(w), ray.dir.dot(w));
    Some((b * e - d) / denom)
}

/// What the pointer is over in the 3D view.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PickTarget {
    /// The i-th coil of the scene.
    Coil(usize),
    /// The i-th grid point of the scene.
    Point(usize),
    /// The rotation handle of the i-th coil (only the selected coil has one).
    RotateHandle(usize),
    /// The i-th distorter of the scene (a sphere's body, a plane's handle).
    Distorter(usize),
}

/// The nearest thing a ray meets, with its ray parameter (m from the eye).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// What was hit.
    pub target: PickTarget,
    /// Ray parameter of the hit (m).
    pub t: f32,
}

impl Hit {
    fn nearer(self, other: Option<Hit>) -> Hit {
        match other {
            Some(o) if o.t < self.t => o,
            _ => self,
        }
    }
}

/// A sphere that can be picked: the rotation handle of a coil.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandleSphere {
    /// Index of the coil it rotates.
    pub coil: usize,
    /// Centre (m).
    pub centre_m: Vec3,
    /// Pick radius (m).
    pub radius_m: f32,
}

/// The nearest coil, grid point or handle on the ray. Grid points are spheres of
/// `point_radius_m`. The handle wins over anything else it overlaps on screen (it is small and
/// drawn on top) except its own coil's body, and a coil wins over the grid points in front of it.
pub fn pick(
    ray: &Ray,
    coils: &[super::CoilInstance],
    points: &[super::PointInstance],
    point_radius_m: f32,
    handle: Option<HandleSphere>,
) -> Option<Hit> {
    // The handle sits off its coil's body (see `coil_drag::handle_direction`); where the two
    // overlap on screen the body wins, so that a coil can always be moved from its body.
    if let Some(h) = handle
        && let Some(t) = ray_sphere(ray, h.centre_m, h.radius_m)
    {
        let on_body = coils.get(h.coil).is_some_and(|c| {
            ray_capped_cylinder(ray, c.centre_m, c.axis, c.radius_m, c.height_m).is_some()
        });
        if !on_body {
            return Some(Hit {
                target: PickTarget::RotateHandle(h.coil),
                t,
            });
        }
    }
    let mut best: Option<Hit> = None;
    for (i, c) in coils.iter().enumerate() {
        if let Some(t) = ray_capped_cylinder(ray, c.centre_m, c.axis, c.radius_m, c.height_m) {
            let hit = Hit {
                target: PickTarget::Coil(i),
                t,
            };
            best = Some(hit.nearer(best));
        }
    }
    // A coil under the pointer wins over the grid points in front of it (in the top view every
    // z layer of the test volume lies over the coils): coils are what a user drags, points only
    // show their values.
    if best.is_some() {
        return best;
    }
    for (i, p) in points.iter().enumerate() {
        if let Some(t) = ray_sphere(ray, p.position_m, point_radius_m) {
            let hit = Hit {
                target: PickTarget::Point(i),
                t,
            };
            best = Some(hit.nearer(best));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn sphere_hits_by_hand() {
        // Ray along +x from (−1, 0.3, 0) meets the sphere of radius 0.5 at the origin where
        // x² + 0.09 = 0.25 → x = −0.4, t = 0.6.
        let ray = Ray::new(Vec3::new(-1.0, 0.3, 0.0), Vec3::X);
        assert!(close(ray_sphere(&ray, Vec3::ZERO, 0.5).unwrap(), 0.6));
        // Started inside at (0, 0.3, 0): the exit at x = +0.4, t = 0.4.
        let inside = Ray::new(Vec3::new(0.0, 0.3, 0.0), Vec3::X);
        assert!(close(ray_sphere(&inside, Vec3::ZERO, 0.5).unwrap(), 0.4));
        // Misses (offset 0.6 > 0.5) and sphere behind the origin.
        assert!(
            ray_sphere(
                &Ray::new(Vec3::new(-1.0, 0.6, 0.0), Vec3::X),
                Vec3::ZERO,
                0.5
            )
            .is_none()
        );
        assert!(
            ray_sphere(
                &Ray::new(Vec3::new(1.0, 0.0, 0.0), Vec3::X),
                Vec3::ZERO,
                0.5
            )
            .is_none()
        );
    }

    #[test]
    fn cylinder_side_hit_by_hand() {
        // Coil radius 15 mm, height 30 mm along z at (0, 0, 0.1); ray along +x at z = 0.11
        // (inside the height) and y = 0.009: hits the mantle at x = −√(0.015² − 0.009²) = −0.012.
        let ray = Ray::new(Vec3::new(-1.0, 0.009, 0.11), Vec3::X);
        let t = ray_capped_cylinder(&ray, Vec3::new(0.0, 0.0, 0.1), Vec3::Z, 0.015, 0.03).unwrap();
        assert!(close(t, 1.0 - 0.012), "{t}");
        // Above the top cap (z = 0.116 > 0.115): misses.
        let above = Ray::new(Vec3::new(-1.0, 0.0, 0.116), Vec3::X);
        assert!(
            ray_capped_cylinder(&above, Vec3::new(0.0, 0.0, 0.1), Vec3::Z, 0.015, 0.03).is_none()
        );
    }

    #[test]
    fn cylinder_cap_hit_by_hand() {
        // Straight down onto the top cap at z = 0.115 from z = 1.
        let ray = Ray::new(Vec3::new(0.01, 0.0, 1.0), -Vec3::Z);
        let t = ray_capped_cylinder(&ray, Vec3::new(0.0, 0.0, 0.1), Vec3::Z, 0.015, 0.03).unwrap();
        assert!(close(t, 1.0 - 0.115), "{t}");
        // Outside the radius: misses.
        let off = Ray::new(Vec3::new(0.016, 0.0, 1.0), -Vec3::Z);
        assert!(
            ray_capped_cylinder(&off, Vec3::new(0.0, 0.0, 0.1), Vec3::Z, 0.015, 0.03).is_none()
        );
    }

    #[test]
    fn tilted_cylinder_hit_matches_the_rotated_problem() {
        // A cylinder along +x (axis tilted 90°) seen from above: the ray straight down through
        // (0.02, 0.01) meets the mantle at z = c_z + √(r² − y²) if |x − c_x| ≤ h/2.
        let c = Vec3::new(0.0, 0.0, 0.2);
        let ray = Ray::new(Vec3::new(0.012, 0.01, 1.0), -Vec3::Z);
        let t = ray_capped_cylinder(&ray, c, Vec3::X, 0.015, 0.03).unwrap();
        let z_hit = 0.2 + (0.015f32 * 0.015 - 0.01 * 0.01).sqrt();
        assert!(close(t, 1.0 - z_hit), "{t}");
        // x = 0.016 is beyond h/2 = 0.015: misses.
        let beyond = Ray::new(Vec3::new(0.016, 0.01, 1.0), -Vec3::Z);
        assert!(ray_capped_cylinder(&beyond, c, Vec3::X, 0.015, 0.03).is_none());
        // A diagonal ray enters through the cap x = −h/2: direction (1, 0, −1)/√2 from
        // (−0.1, 0, 0.2 + 0.085): reaches x = −0.015 after Δx = 0.085, z = 0.2 there.
        let diag = Ray::new(Vec3::new(-0.1, 0.0, 0.285), Vec3::new(1.0, 0.0, -1.0));
        let t = ray_capped_cylinder(&diag, c, Vec3::X, 0.015, 0.03).unwrap();
        assert!(close(t, 0.085 * 2f32.sqrt()), "{t}");
    }

    #[test]
    fn closest_line_param_by_hand() {
        // Line along x through (0, 0, 0); ray along y from (0.3, −1, 0.5): closest at s = 0.3.
        let ray = Ray::new(Vec3::new(0.3, -1.0, 0.5), Vec3::Y);
        let s = line_param_closest_to_ray(Vec3::ZERO, Vec3::X, &ray).unwrap();
        assert!(close(s, 0.3));
        assert!(line_param_closest_to_ray(Vec3::ZERO, Vec3::Y, &ray).is_none());
        let t = ray_plane(&ray, Vec3::ZERO, Vec3::Y).unwrap();
        assert!(close(t, 1.0));
    }

    #[test]
    fn pick_returns_the_nearest() {
        let coil = |x: f32| super::super::CoilInstance {
            centre_m: Vec3::new(x, 0.0, 0.0),
            axis: Vec3::Z,
            radius_m: 0.015,
            height_m: 0.03,
            color: egui::Rgba::WHITE,
            hover_text: String::new(),
        };
        let coils = [coil(0.5), coil(0.2)];
        let points = [super::super::PointInstance {
            position_m: Vec3::new(0.35, 0.0, 0.0),
            color: egui::Rgba::WHITE,
            hover_text: String::new(),
        }];
        let ray = Ray::new(Vec3::new(-1.0, 0.0, 0.0), Vec3::X);
        let hit = pick(&ray, &coils, &points, 0.005, None).unwrap();
        assert_eq!(hit.target, PickTarget::Coil(1));
        assert!(close(hit.t, 1.2 - 0.015));
        let from_right = Ray::new(Vec3::new(1.0, 0.0, 0.0), -Vec3::X);
        assert_eq!(
            pick(&from_right, &coils, &points, 0.005, None)
                .unwrap()
                .target,
            PickTarget::Coil(0)
        );
        // The point between them, seen from above.
        let down = Ray::new(Vec3::new(0.35, 0.0, 1.0), -Vec3::Z);
        let hit = pick(&down, &coils, &points, 0.005, None).unwrap();
        assert_eq!(hit.target, PickTarget::Point(0));
        assert!(close(hit.t, 0.995));
    }

    /// In the top view the grid points of every z layer lie over the coils; pressing a coil's
    /// body there grabbed the point in front of it, so the drag orbited instead of moving the
    /// coil (preset b coil 1 under the point at (−50, 50, 550) mm).
    #[test]
    fn a_coil_under_a_grid_point_is_picked_in_the_top_view() {
        let coils = [super::super::CoilInstance {
            centre_m: Vec3::new(-0.06, 0.05, 0.0),
            axis: Vec3::Z,
            radius_m: 0.015,
            height_m: 0.03,
            color: egui::Rgba::WHITE,
            hover_text: String::new(),
        }];
        let point = |x: f32| super::super::PointInstance {
            position_m: Vec3::new(x, 0.05, 0.55),
            color: egui::Rgba::WHITE,
            hover_text: String::new(),
        };
        let points = [point(-0.055), point(0.05)];
        let down = Ray::new(Vec3::new(-0.056, 0.05, 2.0), -Vec3::Z);
        let hit = pick(&down, &coils, &points, 0.006, None).unwrap();
        assert_eq!(hit.target, PickTarget::Coil(0));
        assert!(close(hit.t, 2.0 - 0.015), "{}", hit.t);
        // Off the coils, a point is still picked.
        let off = Ray::new(Vec3::new(0.05, 0.05, 2.0), -Vec3::Z);
        let hit = pick(&off, &coils, &points, 0.006, None).unwrap();
        assert_eq!(hit.target, PickTarget::Point(1));
        assert!(close(hit.t, 2.0 - 0.556), "{}", hit.t);
    }
}
