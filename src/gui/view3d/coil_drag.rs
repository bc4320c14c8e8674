//! Moving and rotating a coil with the mouse: the geometry of a drag, kept free of egui so it
//! can be tested with plain rays.
//!
//! * Moving in the view plane: the grabbed point follows the pointer on the plane through it
//!   perpendicular to the viewing direction, so the coil keeps its depth from the camera.
//! * Moving along a world axis: the grabbed point slides along the line through it parallel
//!   to x, y or z, to the point of that line closest to the pointer's ray.
//! * Rotating: the handle at the end of the coil's axis is dragged over the sphere around the
//!   coil centre that it lies on; the new axis points from the centre to the pointer on that
//!   sphere.
//!
//! Positions leave the view rounded to 1 µm (see [`round_to_micrometre`]).

use glam::{DVec3, Vec2, Vec3};

use super::camera::Projector;
use super::picking::{Ray, line_param_closest_to_ray, ray_plane, ray_sphere_both};

/// A world coordinate axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WorldAxis {
    /// x
    X,
    /// y
    Y,
    /// z
    Z,
}

impl WorldAxis {
    /// All three.
    pub const ALL: [WorldAxis; 3] = [WorldAxis::X, WorldAxis::Y, WorldAxis::Z];

    /// Unit vector along the axis.
    pub fn unit(&self) -> Vec3 {
        match self {
            WorldAxis::X => Vec3::X,
            WorldAxis::Y => Vec3::Y,
            WorldAxis::Z => Vec3::Z,
        }
    }

    /// "x", "y" or "z".
    pub fn name(&self) -> &'static str {
        match self {
            WorldAxis::X => "x",
            WorldAxis::Y => "y",
            WorldAxis::Z => "z",
        }
    }
}

/// How a coil drag is constrained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DragConstraint {
    /// In the plane through the grabbed point perpendicular to the viewing direction.
    ViewPlane,
    /// Along one world axis.
    Axis(WorldAxis),
    /// Along the world axis whose screen direction best matches the pointer's motion since
    /// the drag began (resolved to `Axis` each frame by [`dominant_axis`]).
    DominantAxis,
}

/// A coil being moved: what was grabbed and where the coil started.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoilDrag {
    /// Index of the coil in the scene.
    pub index: usize,
    /// Centre of the coil when the drag began (m).
    pub start_centre_m: Vec3,
    /// Grabbed point minus the start centre (m).
    pub grab_offset_m: Vec3,
    /// Pointer position when the drag began (points).
    pub start_pointer: egui::Pos2,
}

impl CoilDrag {
    /// Begins a drag of coil `index` (centre `centre_m`) grabbed at `grab_point_m` (the ray's
    /// hit on the coil) with the pointer at `pointer`.
    pub fn begin(index: usize, centre_m: Vec3, grab_point_m: Vec3, pointer: egui::Pos2) -> Self {
        Self {
            index,
            start_centre_m: centre_m,
            grab_offset_m: grab_point_m - centre_m,
            start_pointer: pointer,
        }
    }

    /// The coil centre for the pointer's ray `ray`, with the camera looking along `forward`.
    /// `None` where the constraint cannot be met (the ray parallel to the drag plane, or to
    /// the axis line — a line seen end-on), in which case the coil stays where it is.
    pub fn centre_for(&self, ray: &Ray, forward: Vec3, axis: Option<WorldAxis>) -> Option<Vec3> {
        let grab = self.start_centre_m + self.grab_offset_m;
        match axis {
            None => {
                let t = ray_plane(ray, grab, forward)?;
                Some(ray.at(t) - self.grab_offset_m)
            }
            Some(a) => {
                let s = line_param_closest_to_ray(grab, a.unit(), ray)?;
                // Only the chosen coordinate changes: the other two components of s·e_a are
                // exactly zero.
                Some(self.start_centre_m + s * a.unit())
            }
        }
    }

    /// One frame of the drag: the centre under the pointer at `pointer` with `constraint`, or
    /// `None` when it cannot be met or equals `last_centre` (nothing to send). `last_centre`
    /// becomes the new centre.
    pub fn next_centre(
        &self,
        last_centre: &mut Option<Vec3>,
        constraint: DragConstraint,
        projector: &Projector,
        pointer: egui::Pos2,
        forward: Vec3,
    ) -> Option<Vec3> {
        let axis = self.axis_for(constraint, projector, pointer);
        let c = self.centre_for(&projector.ray(pointer), forward, axis)?;
        if *last_centre == Some(c) {
            return None;
        }
        *last_centre = Some(c);
        Some(c)
    }

    /// Resolves a [`DragConstraint`] to an axis (or none for the view plane) for the pointer
    /// now at `pointer`.
    pub fn axis_for(
        &self,
        constraint: DragConstraint,
        projector: &Projector,
        pointer: egui::Pos2,
    ) -> Option<WorldAxis> {
        match constraint {
            DragConstraint::ViewPlane => None,
            DragConstraint::Axis(a) => Some(a),
            DragConstraint::DominantAxis => {
                let delta = pointer - self.start_pointer;
                Some(dominant_axis(
                    projector,
                    self.start_centre_m,
                    Vec2::new(delta.x, delta.y),
                ))
            }
        }
    }
}

/// The world axis whose projection at `at_m` is most nearly parallel (either sign) to the
/// screen motion `delta_pt`, weighting each axis by its on-screen length so that an axis seen
/// end-on is not chosen. A zero motion gives x.
pub fn dominant_axis(projector: &Projector, at_m: Vec3, delta_pt: Vec2) -> WorldAxis {
    let Some((origin, _)) = projector.project(at_m) else {
        return WorldAxis::X;
    };
    let scale = 0.05; // 5 cm: long enough to measure a direction on screen
    let mut best = (WorldAxis::X, f32::NEG_INFINITY);
    for axis in WorldAxis::ALL {
        let Some((tip, _)) = projector.project(at_m + scale * axis.unit()) else {
            continue;
        };
        let s = tip - origin;
        let score = (s.x * delta_pt.x + s.y * delta_pt.y).abs();
        if score > best.1 {
            best = (axis, score);
        }
    }
    best.0
}

/// A coil's axis being tilted with its rotation handle.
///
/// The handle lies on the sphere of radius `handle_distance_m` around the coil centre, in the
/// direction `start_handle_dir`, which is the coil's axis unless the axis points (nearly) at the
/// camera (see [`handle_direction`]). Dragging the handle to a new point of the sphere turns the
/// axis by the same rotation (the shortest arc from the old handle direction to the new one), so
/// with the handle on the axis the axis points at the pointer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotateDrag {
    /// Index of the coil in the scene.
    pub index: usize,
    /// Coil centre (m) — the pivot.
    pub centre_m: Vec3,
    /// Distance from the centre to the handle (m): the radius of the sphere the handle moves on.
    pub handle_distance_m: f32,
    /// The coil's axis when the drag began (unit).
    pub start_axis: Vec3,
    /// The handle's direction from the centre when the drag began (unit).
    pub start_handle_dir: Vec3,
    /// The handle's direction in the last frame (unit), to pick the sphere intersection that
    /// continues the motion.
    pub last_handle_dir: Vec3,
    /// The axis the last frame gave (unit).
    pub last_axis: Vec3,
}

impl RotateDrag {
    /// Begins tilting coil `index` whose axis is `axis` (unit), with its handle at
    /// `centre + handle_distance · handle_dir`.
    pub fn begin(
        index: usize,
        centre_m: Vec3,
        axis: Vec3,
        handle_dir: Vec3,
        handle_distance_m: f32,
    ) -> Self {
        let axis = axis.normalize_or(Vec3::Z);
        let handle_dir = handle_dir.normalize_or(axis);
        Self {
            index,
            centre_m,
            handle_distance_m,
            start_axis: axis,
            start_handle_dir: handle_dir,
            last_handle_dir: handle_dir,
            last_axis: axis,
        }
    }

    /// The new unit axis for the pointer's ray. The handle goes to the ray's intersection with
    /// the handle sphere that is closer to its last direction (so it never jumps to the other
    /// side of the sphere), or, when the ray misses the sphere, towards the ray's closest point
    /// to the centre; the axis turns with it. Updates `last_handle_dir` and `last_axis`.
    pub fn axis_for(&mut self, ray: &Ray) -> Vec3 {
        let last = self.last_handle_dir;
        let dir = match ray_sphere_both(ray, self.centre_m, self.handle_distance_m) {
            Some((t0, t1)) => {
                let a = (ray.at(t0) - self.centre_m).normalize_or(last);
                let b = (ray.at(t1) - self.centre_m).normalize_or(last);
                if a.dot(last) >= b.dot(last) { a } else { b }
            }
            None => {
                let t = (self.centre_m - ray.origin).dot(ray.dir);
                (ray.at(t) - self.centre_m).normalize_or(last)
            }
        };
        let turn = glam::Quat::from_rotation_arc(self.start_handle_dir, dir);
        let axis = (turn * self.start_axis).normalize_or(self.last_axis);
        self.last_handle_dir = dir;
        self.last_axis = axis;
        axis
    }

    /// Where the handle is now (m).
    pub fn handle_m(&self) -> Vec3 {
        self.centre_m + self.last_handle_dir * self.handle_distance_m
    }
}

/// The smallest angle (rad) between a coil's axis and the line of sight at which its rotation
/// handle sits on the axis. Closer to the line of sight the handle on the axis would be drawn
/// over the coil's body, so [`handle_direction`] tilts it away.
pub const HANDLE_MIN_SIGHT_ANGLE_RAD: f32 = 50.0 * std::f32::consts::PI / 180.0;

/// The direction (unit) from a coil's centre to its rotation handle, for a coil with axis `axis`
/// seen along `forward` with the screen's up `up`: the axis itself where it makes at least
/// [`HANDLE_MIN_SIGHT_ANGLE_RAD`] with the line of sight, else the direction at exactly that
/// angle from the line of sight, on the axis' side of it (towards the screen's up for an axis
/// seen end-on). Continuous where the axis crosses that angle, so the handle never jumps while
/// the camera orbits; off the body in every view, so that pressing the body moves the coil.
pub fn handle_direction(axis: Vec3, forward: Vec3, up: Vec3) -> Vec3 {
    let axis = axis.normalize_or(Vec3::Z);
    let f = forward.normalize_or(-Vec3::Z);
    let along = axis.dot(f);
    let across = axis - along * f;
    let (sin_min, cos_min) = HANDLE_MIN_SIGHT_ANGLE_RAD.sin_cos();
    if across.length() >= sin_min {
        return axis;
    }
    let side = if across.length() > 1e-4 {
        across.normalize()
    } else {
        (up - up.dot(f) * f).normalize_or(Vec3::Z)
    };
    let sign = if along >= 0.0 { 1.0 } else { -1.0 };
    (side * sin_min + f * (sign * cos_min)).normalize()
}

/// `(φ, θ)` of a unit axis `n = (sin θ cos φ, sin θ sin φ, cos θ)` (docs/MODEL.md, "Conventions"): θ in
/// [0, π], φ in (−π, π]; on the poles (sin θ ≈ 0) φ is arbitrary and 0 is returned.
pub fn angles_from_axis(n: DVec3) -> (f64, f64) {
    let n = n.normalize_or(DVec3::Z);
    let theta = n.z.clamp(-1.0, 1.0).acos();
    let phi = if n.x.hypot(n.y) < 1e-12 {
        0.0
    } else {
        n.y.atan2(n.x)
    };
    (phi, theta)
}

/// A position rounded to the micrometre (1e-6 m), so that coordinates a drag does not change
/// come back exactly as the layout had them (up to 1 µm) despite the view's `f32` geometry.
pub fn round_to_micrometre(p: Vec3) -> DVec3 {
    let r = |v: f32| (v as f64 * 1e6).round() / 1e6;
    DVec3::new(r(p.x), r(p.y), r(p.z))
}

/// Accumulates mouse-wheel rotation of one coil (Δφ, Δθ per notch) without normalising in
/// between, so that tilting through a pole continues smoothly. It is seeded from the coil's
/// axis and re-seeded whenever the scene's axis no longer matches what it last emitted (the
/// app changed the coil in between, or another coil is rotated).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelRotation {
    /// Coil index.
    pub index: usize,
    /// Accumulated yaw (rad).
    pub phi_rad: f64,
    /// Accumulated pitch (rad).
    pub theta_rad: f64,
    /// Time of the last wheel step (s, egui input time), to end the gesture.
    pub last_time_s: f64,
}

impl WheelRotation {
    /// Angles after adding `(dphi, dtheta)` to the gesture on coil `index`, whose axis in the
    /// scene is `axis`; starts a new gesture when `state` is for another coil or stale.
    pub fn step(
        state: &mut Option<WheelRotation>,
        index: usize,
        axis: Vec3,
        dphi_rad: f64,
        dtheta_rad: f64,
        now_s: f64,
    ) -> (f64, f64) {
        let axis_d = axis.as_dvec3();
        let matches = state.is_some_and(|s| {
            s.index == index
                && crate::sim::direction::axis_from_angles(s.phi_rad, s.theta_rad).dot(axis_d)
                    > 1.0 - 1e-5
        });
        if !matches {
            let (phi, theta) = angles_from_axis(axis_d);
            *state = Some(WheelRotation {
                index,
                phi_rad: phi,
                theta_rad: theta,
                last_time_s: now_s,
            });
        }
        let s = state.as_mut().expect("seeded above");
        s.phi_rad += dphi_rad;
        s.theta_rad += dtheta_rad;
        s.last_time_s = now_s;
        (s.phi_rad, s.theta_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gui::view3d::camera::OrbitCamera;

    fn setup() -> (OrbitCamera, Projector) {
        let cam = OrbitCamera {
            target_m: Vec3::new(0.0, 0.0, 0.25),
            distance_m: 1.4,
            yaw_rad: -1.0,
            pitch_rad: 0.5,
            fov_y_rad: 0.7,
        };
        let rect = egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(900.0, 600.0));
        (cam, cam.projector(rect))
    }

    #[test]
    fn view_plane_drag_keeps_depth_and_follows_pointer() {
        let (cam, p) = setup();
        let centre = Vec3::new(0.1, -0.2, 0.03);
        // Grab the coil at a point on its surface slightly in front of the centre.
        let grab = centre + Vec3::new(0.0, -0.015, 0.005);
        let (grab_screen, _) = p.project(grab).unwrap();
        let drag = CoilDrag::begin(0, centre, grab, grab_screen);
        let pointer = grab_screen + egui::vec2(120.0, -45.0);
        let new_centre = drag
            .centre_for(&p.ray(pointer), cam.forward(), None)
            .unwrap();
        let depth = |w: Vec3| (w - cam.eye_m()).dot(cam.forward());
        assert!((depth(new_centre) - depth(centre)).abs() < 1e-5);
        // The grabbed point is under the pointer.
        let (s, _) = p.project(new_centre + drag.grab_offset_m).unwrap();
        assert!((s - pointer).length() < 1e-2, "{s:?}");
        // No motion → no change.
        let same = drag
            .centre_for(&p.ray(grab_screen), cam.forward(), None)
            .unwrap();
        assert!((same - centre).length() < 1e-5);
    }

    #[test]
    fn axis_drag_changes_only_that_coordinate() {
        let (cam, p) = setup();
        let centre = Vec3::new(0.1, -0.2, 0.03);
        let grab = centre + Vec3::new(0.004, -0.01, 0.015);
        let (gs, _) = p.project(grab).unwrap();
        let drag = CoilDrag::begin(3, centre, grab, gs);
        for axis in WorldAxis::ALL {
            let pointer = gs + egui::vec2(80.0, 60.0);
            let c = drag
                .centre_for(&p.ray(pointer), cam.forward(), Some(axis))
                .unwrap();
            let moved = c - centre;
            for other in WorldAxis::ALL.into_iter().filter(|&o| o != axis) {
                assert_eq!(moved.dot(other.unit()), 0.0, "{axis:?} moved {other:?}");
            }
            assert!(moved.dot(axis.unit()).abs() > 1e-3, "{axis:?} did not move");
            // The grabbed point is where the axis line comes closest to the pointer's ray:
            // the gap between them is perpendicular to both the axis and the ray.
            let ray = p.ray(pointer);
            let g = c + drag.grab_offset_m;
            let q = ray.at((g - ray.origin).dot(ray.dir));
            assert!((g - q).dot(axis.unit()).abs() < 1e-5, "{axis:?}");
            assert!((g - q).dot(ray.dir).abs() < 1e-5, "{axis:?}");
        }
    }

    #[test]
    fn dominant_axis_follows_screen_motion() {
        let (_, p) = setup();
        let at = Vec3::new(0.0, 0.0, 0.1);
        let (o, _) = p.project(at).unwrap();
        for axis in WorldAxis::ALL {
            let (tip, _) = p.project(at + 0.05 * axis.unit()).unwrap();
            let d = tip - o;
            assert_eq!(dominant_axis(&p, at, Vec2::new(d.x, d.y)), axis);
            assert_eq!(dominant_axis(&p, at, Vec2::new(-d.x, -d.y)), axis);
        }
    }

    #[test]
    fn rotate_drag_points_axis_at_pointer_on_sphere() {
        let (_, p) = setup();
        let centre = Vec3::new(0.0, 0.0, 0.1);
        let mut rot = RotateDrag::begin(1, centre, Vec3::Z, Vec3::Z, 0.05);
        // Pointer over the world point centre + 0.05·(x + z)/√2, which lies on the sphere.
        let target = centre + 0.05 * Vec3::new(1.0, 0.0, 1.0).normalize();
        let (s, _) = p.project(target).unwrap();
        let axis = rot.axis_for(&p.ray(s));
        assert!(
            (axis - Vec3::new(1.0, 0.0, 1.0).normalize()).length() < 1e-3,
            "{axis}"
        );
        let (phi, theta) = angles_from_axis(axis.as_dvec3());
        assert!(phi.abs() < 1e-3 && (theta - std::f64::consts::FRAC_PI_4).abs() < 1e-3);
    }

    #[test]
    fn an_off_axis_handle_turns_the_axis_by_the_handles_rotation() {
        let (_, p) = setup();
        let centre = Vec3::new(0.0, 0.0, 0.1);
        // Axis +z, handle towards +x: moving the handle from +x to +z turns the axis by the
        // same quarter turn about −y, from +z to −x.
        let mut rot = RotateDrag::begin(0, centre, Vec3::Z, Vec3::X, 0.05);
        let mut axis = Vec3::Z;
        // In steps of 10° (as a pointer moves), so that each step's sphere point is the one
        // near the last.
        for k in 1..=9 {
            let a = (10.0 * k as f32).to_radians();
            let handle = centre + 0.05 * Vec3::new(a.cos(), 0.0, a.sin());
            let (s, _) = p.project(handle).unwrap();
            axis = rot.axis_for(&p.ray(s));
        }
        assert!((axis - -Vec3::X).length() < 1e-3, "{axis}");
        for k in (0..9).rev() {
            let a = (10.0 * k as f32).to_radians();
            let handle = centre + 0.05 * Vec3::new(a.cos(), 0.0, a.sin());
            let (s, _) = p.project(handle).unwrap();
            axis = rot.axis_for(&p.ray(s));
        }
        // Back to the start: the axis comes back.
        assert!((axis - Vec3::Z).length() < 1e-3, "{axis}");
    }

    #[test]
    fn the_handle_of_an_axis_seen_end_on_is_off_the_line_of_sight() {
        let forward = -Vec3::Z; // top view
        let up = Vec3::Y;
        for axis in [Vec3::Z, -Vec3::Z, Vec3::new(0.1, 0.0, 1.0).normalize()] {
            let h = handle_direction(axis, forward, up);
            let sight = h.dot(forward).abs().acos();
            assert!(
                (sight - HANDLE_MIN_SIGHT_ANGLE_RAD).abs() < 1e-4,
                "{axis}: {sight}"
            );
            // On the same side of the screen plane as the axis.
            assert!(h.dot(forward) * axis.dot(forward) > 0.0);
        }
        // Seen end-on the handle goes towards the screen's up.
        assert!(handle_direction(Vec3::Z, forward, up).y > 0.0);
        // An axis across the line of sight keeps its handle on the axis.
        let across = Vec3::new(1.0, 0.0, 0.2).normalize();
        assert_eq!(handle_direction(across, forward, up), across);
        // Continuous at the threshold angle.
        let at = |deg: f32| {
            let a = deg.to_radians();
            Vec3::new(a.sin(), 0.0, -a.cos())
        };
        let lo = handle_direction(at(49.99), Vec3::Z * -1.0, up);
        let hi = handle_direction(at(50.01), Vec3::Z * -1.0, up);
        assert!((lo - hi).length() < 1e-3, "{lo} {hi}");
    }

    #[test]
    fn angles_from_axis_inverts_axis_from_angles() {
        use crate::sim::direction::axis_from_angles;
        for (phi, theta) in [
            (0.3, 1.0),
            (-2.5, 0.2),
            (3.0, 2.9),
            (-0.1, std::f64::consts::FRAC_PI_2),
        ] {
            let (p, t) = angles_from_axis(axis_from_angles(phi, theta));
            assert!(
                (p - phi).abs() < 1e-9 && (t - theta).abs() < 1e-9,
                "{phi},{theta}"
            );
        }
        assert_eq!(angles_from_axis(DVec3::Z), (0.0, 0.0));
        let (_, t) = angles_from_axis(-DVec3::Z);
        assert!((t - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn wheel_rotation_accumulates_through_the_pole() {
        use crate::sim::direction::axis_from_angles;
        let mut state = None;
        let dtheta = -5f64.to_radians();
        // Coil tilted 7° towards +x: two steps of −5° go through the pole to −3°.
        let mut axis = axis_from_angles(0.0, 7f64.to_radians()).as_vec3();
        let mut last = (0.0, 0.0);
        for k in 0..2 {
            last = WheelRotation::step(&mut state, 2, axis, 0.0, dtheta, k as f64);
            axis = axis_from_angles(last.0, last.1).as_vec3(); // the app applies it
        }
        assert!((last.1 - (-3f64).to_radians()).abs() < 1e-6, "{last:?}");
        // An unrelated change of the coil re-seeds the gesture.
        let other = axis_from_angles(1.0, 1.0).as_vec3();
        let (p, t) = WheelRotation::step(&mut state, 2, other, 0.1, 0.0, 3.0);
        assert!((p - 1.1).abs() < 1e-6 && (t - 1.0).abs() < 1e-6);
    }

    #[test]
    fn micrometre_rounding_restores_f64_coordinates() {
        let exact = DVec3::new(0.1, -0.25, 0.03);
        let back = round_to_micrometre(exact.as_vec3());
        assert!((back - exact).abs().max_element() < 1e-15);
    }
}
