//! The orbit camera of the 3D view: where it looks from, its projection, the mapping between
//! world points and screen points, and the preset views.
//!
//! World frame: metres, z up, the field-generator plane at z = 0. Camera frame (right-handed,
//! as in OpenGL/wgpu convention): x to the right of the screen, y up the screen, the camera looks
//! along −z. Clip space is wgpu's: depth 0 (near) … 1 (far).

use glam::{Mat4, Vec2, Vec3, Vec4};
use serde::{Deserialize, Serialize};

use super::picking::Ray;

/// The preset viewing directions (world z up).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PresetView {
    /// From above, looking along −z; +x to the right, +y up the screen.
    Top,
    /// From −y, looking along +y; +x to the right, +z up.
    Front,
    /// From +x, looking along −x; +y to the right, +z up.
    Side,
    /// Oblique view from (+x, −y, +z), 30° above the horizon.
    Iso,
}

impl PresetView {
    /// Every preset, in toolbar order.
    pub const ALL: [PresetView; 4] = [
        PresetView::Top,
        PresetView::Front,
        PresetView::Side,
        PresetView::Iso,
    ];

    /// Button label.
    pub fn name(&self) -> &'static str {
        match self {
            PresetView::Top => "Top",
            PresetView::Front => "Front",
            PresetView::Side => "Side",
            PresetView::Iso => "Iso",
        }
    }

    /// `(yaw, pitch)` in radians of [`OrbitCamera`] for this view.
    pub fn yaw_pitch_rad(&self) -> (f32, f32) {
        use std::f32::consts::FRAC_PI_2;
        match self {
            PresetView::Top => (-FRAC_PI_2, FRAC_PI_2),
            PresetView::Front => (-FRAC_PI_2, 0.0),
            PresetView::Side => (0.0, 0.0),
            PresetView::Iso => (-60f32.to_radians(), 30f32.to_radians()),
        }
    }
}

/// A camera orbiting a target point at a distance, with a perspective projection.
///
/// The eye sits at `target + distance · b`, with `b = (cos p cos y, cos p sin y, sin p)` for
/// yaw `y` (azimuth from +x towards +y) and pitch `p` (elevation, clamped to [−90°, 90°]). The
/// basis is built directly from yaw and pitch (never from a `look_at` with a fixed up vector),
/// so straight-down views (p = ±90°) are well defined: right = (−sin y, cos y, 0),
/// up = b × right.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    /// The point the camera orbits and looks at (m).
    pub target_m: Vec3,
    /// Eye–target distance (m), kept within [`OrbitCamera::MIN_DISTANCE_M`, `MAX_DISTANCE_M`].
    pub distance_m: f32,
    /// Azimuth of the eye around the target, from +x towards +y (rad).
    pub yaw_rad: f32,
    /// Elevation of the eye above the target's horizontal plane (rad), in [−π/2, π/2].
    pub pitch_rad: f32,
    /// Vertical field of view (rad).
    pub fov_y_rad: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        let (yaw_rad, pitch_rad) = PresetView::Iso.yaw_pitch_rad();
        Self {
            target_m: Vec3::new(0.0, 0.0, 0.25),
            distance_m: 1.6,
            yaw_rad,
            pitch_rad,
            fov_y_rad: 40f32.to_radians(),
        }
    }
}

impl OrbitCamera {
    /// Closest the eye may come to the target (m).
    pub const MIN_DISTANCE_M: f32 = 0.005;
    /// Farthest the eye may go from the target (m).
    pub const MAX_DISTANCE_M: f32 = 100.0;
    /// Orbit speed (rad per point of pointer motion).
    pub const ORBIT_RAD_PER_POINT: f32 = 0.008;

    /// Unit vector from the target towards the eye (the camera's +z axis, "back").
    pub fn back(&self) -> Vec3 {
        let (sy, cy) = self.yaw_rad.sin_cos();
        let (sp, cp) = self.pitch_rad.sin_cos();
        Vec3::new(cp * cy, cp * sy, sp)
    }

    /// Unit vector along the screen's +x (to the right), horizontal in the world.
    pub fn right(&self) -> Vec3 {
        let (sy, cy) = self.yaw_rad.sin_cos();
        Vec3::new(-sy, cy, 0.0)
    }

    /// Unit vector along the screen's +y (up the screen).
    pub fn up(&self) -> Vec3 {
        self.back().cross(self.right())
    }

    /// Unit viewing direction (−back).
    pub fn forward(&self) -> Vec3 {
        -self.back()
    }

    /// Position of the eye (m).
    pub fn eye_m(&self) -> Vec3 {
        self.target_m + self.distance_m * self.back()
    }

    /// Rigid transform taking camera-frame coordinates to world coordinates (columns: right,
    /// up, back, eye).
    pub fn world_from_camera(&self) -> Mat4 {
        Mat4::from_cols(
            self.right().extend(0.0),
            self.up().extend(0.0),
            self.back().extend(0.0),
            self.eye_m().extend(1.0),
        )
    }

    /// Inverse of [`OrbitCamera::world_from_camera`] (the view matrix), computed as the
    /// transpose of the rotation and the rotated, negated eye.
    pub fn camera_from_world(&self) -> Mat4 {
        let (r, u, b, e) = (self.right(), self.up(), self.back(), self.eye_m());
        Mat4::from_cols(
            Vec4::new(r.x, u.x, b.x, 0.0),
            Vec4::new(r.y, u.y, b.y, 0.0),
            Vec4::new(r.z, u.z, b.z, 0.0),
            Vec4::new(-r.dot(e), -u.dot(e), -b.dot(e), 1.0),
        )
    }

    /// Near and far clip distances (m): 1/100 and 100 × the orbit distance, a depth ratio that
    /// a 24-bit depth buffer resolves to better than 0.1 mm at the target.
    pub fn near_far_m(&self) -> (f32, f32) {
        (self.distance_m * 0.01, self.distance_m * 100.0 + 1.0)
    }

    /// Perspective projection (right-handed, wgpu depth range 0…1) for a viewport of
    /// `aspect` = width / height.
    pub fn clip_from_camera(&self, aspect: f32) -> Mat4 {
        let (near, far) = self.near_far_m();
        glam::camera::rh::proj::directx::perspective(self.fov_y_rad, aspect.max(1e-3), near, far)
    }

    /// World size (m) of one screen point at the target's depth, for a viewport `height_pt`
    /// points tall: `2 d tan(fov/2) / height`.
    pub fn metres_per_point_at_target(&self, height_pt: f32) -> f32 {
        2.0 * self.distance_m * (0.5 * self.fov_y_rad).tan() / height_pt.max(1.0)
    }

    /// Looks from one of the preset directions (keeps target and distance).
    pub fn set_preset(&mut self, view: PresetView) {
        let (yaw, pitch) = view.yaw_pitch_rad();
        self.yaw_rad = yaw;
        self.pitch_rad = pitch;
    }

    /// Orbits by a pointer motion of `delta_pt` points: right → the scene turns right (the
    /// eye moves left), down → the eye rises.
    pub fn orbit(&mut self, delta_pt: Vec2) {
        use std::f32::consts::{FRAC_PI_2, TAU};
        self.yaw_rad = (self.yaw_rad - delta_pt.x * Self::ORBIT_RAD_PER_POINT).rem_euclid(TAU);
        self.pitch_rad =
            (self.pitch_rad + delta_pt.y * Self::ORBIT_RAD_PER_POINT).clamp(-FRAC_PI_2, FRAC_PI_2);
    }

    /// Pans so that the scene follows a pointer motion of `delta_pt` points at the target's
    /// depth, for a viewport `height_pt` points tall.
    pub fn pan(&mut self, delta_pt: Vec2, height_pt: f32) {
        let s = self.metres_per_point_at_target(height_pt);
        self.target_m += (-delta_pt.x * self.right() + delta_pt.y * self.up()) * s;
    }

    /// Multiplies the distance by `factor` (< 1 zooms in), keeping the world point `anchor_m`
    /// on the target's focal plane where it is on the screen ("zoom towards the cursor").
    /// The target moves by `(1 − f')·(anchor − target)` where `f'` is the clamped factor.
    pub fn zoom_towards(&mut self, factor: f32, anchor_m: Vec3) {
        let new_distance =
            (self.distance_m * factor).clamp(Self::MIN_DISTANCE_M, Self::MAX_DISTANCE_M);
        let f = new_distance / self.distance_m;
        self.target_m += (anchor_m - self.target_m) * (1.0 - f);
        self.distance_m = new_distance;
    }

    /// Centres the axis-aligned box `min..max` and backs off, keeping the viewing direction,
    /// until all eight corners lie inside the view frustum of a viewport of `aspect` =
    /// width / height, with [`Self::FIT_MARGIN`] to spare (room for the toolbar and the legend).
    /// A corner at camera-frame offset `(x, y, z)` from the box centre (z towards the eye) is
    /// inside when `|x| ≤ (d − z) tan(fov_x/2)` and `|y| ≤ (d − z) tan(fov_y/2)`, so
    /// `d = max over corners of max(z + |x|/tan_x, z + |y|/tan_y)`. (The bounding sphere this
    /// replaced left the box at about half the view's height in the top view.)
    pub fn fit(&mut self, min_m: Vec3, max_m: Vec3, aspect: f32) {
        let tan_y = (0.5 * self.fov_y_rad).tan() / Self::FIT_MARGIN;
        self.fit_tangents(min_m, max_m, tan_y * aspect.max(1e-3), tan_y);
    }

    /// Like [`Self::fit`], into the part `into` of a viewport `view` (points): the box fits a
    /// frustum whose half-width and half-height are those of `into` (with the same margin), and
    /// the camera pans so that the box's centre is at the centre of `into`. The centre lands
    /// there exactly; corners nearer or farther than it move by a little more or less
    /// (perspective), which the margin absorbs.
    pub fn fit_into(&mut self, min_m: Vec3, max_m: Vec3, view: egui::Rect, into: egui::Rect) {
        let h = view.height().max(1.0);
        let tan = (0.5 * self.fov_y_rad).tan() / Self::FIT_MARGIN;
        self.fit_tangents(
            min_m,
            max_m,
            tan * into.width().max(1.0) / h,
            tan * into.height().max(1.0) / h,
        );
        let shift = into.center() - view.center();
        self.pan(Vec2::new(shift.x, shift.y), h);
    }

    /// [`Self::fit`] for a frustum of half-width `tan_x` and half-height `tan_y` (tangents of
    /// the half-angles, margin included).
    fn fit_tangents(&mut self, min_m: Vec3, max_m: Vec3, tan_x: f32, tan_y: f32) {
        self.target_m = 0.5 * (min_m + max_m);
        let (r, u, b) = (self.right(), self.up(), self.back());
        let mut d: f32 = 0.01;
        for corner in box_corners(min_m, max_m) {
            let corner = corner - self.target_m;
            let (x, y, z) = (corner.dot(r), corner.dot(u), corner.dot(b));
            d = d.max(z + x.abs() / tan_x).max(z + y.abs() / tan_y);
        }
        self.distance_m = d.clamp(Self::MIN_DISTANCE_M, Self::MAX_DISTANCE_M);
    }

    /// How much wider than the fitted box the view is after [`Self::fit`] (1.15: the outermost
    /// corner at 1/1.15 of the half-width or half-height).
    pub const FIT_MARGIN: f32 = 1.15;

    /// The mapping between world and screen for a viewport `rect` (in egui points).
    pub fn projector(&self, rect: egui::Rect) -> Projector {
        let aspect = rect.width() / rect.height().max(1.0);
        let clip_from_world = self.clip_from_camera(aspect) * self.camera_from_world();
        Projector {
            clip_from_world,
            world_from_clip: clip_from_world.inverse(),
            eye_m: self.eye_m(),
            forward: self.forward(),
            rect,
        }
    }
}

/// The eight corners of the axis-aligned box from `min_m` to `max_m` (m): bit 0 of the index
/// picks x, bit 1 y, bit 2 z (0 the minimum, 1 the maximum).
pub fn box_corners(min_m: Vec3, max_m: Vec3) -> [Vec3; 8] {
    std::array::from_fn(|i| {
        Vec3::new(
            if i & 1 == 0 { min_m.x } else { max_m.x },
            if i & 2 == 0 { min_m.y } else { max_m.y },
            if i & 4 == 0 { min_m.z } else { max_m.z },
        )
    })
}

/// World ↔ screen mapping for one frame: the camera's matrices and the viewport rectangle
/// (egui points; y grows downwards).
#[derive(Clone, Copy, Debug)]
pub struct Projector {
    /// Projection × view.
    pub clip_from_world: Mat4,
    /// Its inverse.
    pub world_from_clip: Mat4,
    /// Eye position (m).
    pub eye_m: Vec3,
    /// Unit viewing direction.
    pub forward: Vec3,
    /// Viewport (points).
    pub rect: egui::Rect,
}

impl Projector {
    /// Screen position (points) and depth (wgpu NDC, 0 = near … 1 = far) of a world point;
    /// `None` behind the eye (clip w ≤ 0), where a perspective projection is singular.
    pub fn project(&self, world_m: Vec3) -> Option<(egui::Pos2, f32)> {
        let clip = self.clip_from_world * world_m.extend(1.0);
        if clip.w <= 1e-9 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        Some((self.screen_from_ndc(Vec2::new(ndc.x, ndc.y)), ndc.z))
    }

    /// Screen point (points) of NDC x, y ∈ [−1, 1] (y up).
    pub fn screen_from_ndc(&self, ndc: Vec2) -> egui::Pos2 {
        let r = self.rect;
        egui::pos2(
            r.left() + 0.5 * (ndc.x + 1.0) * r.width(),
            r.top() + 0.5 * (1.0 - ndc.y) * r.height(),
        )
    }

    /// NDC x, y of a screen point (points).
    pub fn ndc_from_screen(&self, pos: egui::Pos2) -> Vec2 {
        let r = self.rect;
        Vec2::new(
            2.0 * (pos.x - r.left()) / r.width().max(1.0) - 1.0,
            1.0 - 2.0 * (pos.y - r.top()) / r.height().max(1.0),
        )
    }

    /// The world point at screen position `pos` (points) and NDC depth `depth` (0…1); the
    /// inverse of [`Projector::project`].
    pub fn unproject(&self, pos: egui::Pos2, depth: f32) -> Vec3 {
        let ndc = self.ndc_from_screen(pos);
        let p = self.world_from_clip * Vec4::new(ndc.x, ndc.y, depth, 1.0);
        p.truncate() / p.w
    }

    /// The ray from the eye through screen position `pos` (points).
    pub fn ray(&self, pos: egui::Pos2) -> Ray {
        let far = self.unproject(pos, 0.5);
        Ray::new(self.eye_m, far - self.eye_m)
    }

    /// Screen length (points) of a world length `len_m` lying in the plane through `at_m`
    /// perpendicular to the viewing direction.
    pub fn points_per_metre_at(&self, at_m: Vec3) -> f32 {
        let depth = (at_m - self.eye_m).dot(self.forward).max(1e-6);
        // Projection of a unit offset along the camera's x at that depth.
        let m = self.clip_from_world;
        let sx = m.x_axis.x.hypot(m.y_axis.x).hypot(m.z_axis.x);
        0.5 * self.rect.width() * sx / depth
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect() -> egui::Rect {
        egui::Rect::from_min_size(egui::pos2(10.0, 20.0), egui::vec2(800.0, 500.0))
    }

    fn cam() -> OrbitCamera {
        OrbitCamera {
            target_m: Vec3::new(0.05, -0.02, 0.3),
            distance_m: 1.2,
            yaw_rad: 0.7,
            pitch_rad: 0.4,
            fov_y_rad: 0.7,
        }
    }

    #[test]
    fn project_unproject_round_trip() {
        let p = cam().projector(rect());
        for w in [
            Vec3::new(0.0, 0.0, 0.3),
            Vec3::new(0.25, -0.25, 0.05),
            Vec3::new(-0.25, 0.25, 0.55),
            Vec3::new(0.1, 0.2, 0.0),
        ] {
            let (s, d) = p.project(w).expect("in front of the camera");
            let back = p.unproject(s, d);
            // NDC depth is near 1 here (≈ 0.99): one f32 step of it (6e-8) spans about
            // z²/near · 6e-8 ≈ 7 µm of depth at 1.2 m, so the round trip holds to ~20 µm.
            assert!((back - w).length() < 3e-5, "{w} -> {s:?},{d} -> {back}");
        }
        // and screen -> world -> screen
        let s = egui::pos2(123.0, 456.0);
        let w = p.unproject(s, 0.9);
        let (s2, d2) = p.project(w).unwrap();
        assert!((s2 - s).length() < 1e-2 && (d2 - 0.9).abs() < 1e-4);
    }

    #[test]
    fn target_projects_to_centre_and_ray_hits_it() {
        let c = cam();
        let p = c.projector(rect());
        let (s, _) = p.project(c.target_m).unwrap();
        assert!((s - rect().center()).length() < 1e-3);
        let ray = p.ray(rect().center());
        let closest = ray.origin + ray.dir * (c.target_m - ray.origin).dot(ray.dir);
        assert!((closest - c.target_m).length() < 1e-5);
        assert!((ray.dir - c.forward()).length() < 1e-5);
    }

    #[test]
    fn world_from_camera_is_rigid_inverse_of_view() {
        let c = cam();
        let prod = c.world_from_camera() * c.camera_from_world();
        assert!(prod.abs_diff_eq(Mat4::IDENTITY, 1e-5));
        // The eye maps to the camera origin; the target lies on the camera's −z axis.
        let t = c.camera_from_world().transform_point3(c.target_m);
        assert!((t - Vec3::new(0.0, 0.0, -c.distance_m)).length() < 1e-5);
    }

    fn screen_dir(p: &Projector, from: Vec3, dir: Vec3) -> egui::Vec2 {
        let (a, _) = p.project(from).unwrap();
        let (b, _) = p.project(from + 0.01 * dir).unwrap();
        (b - a).normalized()
    }

    #[test]
    fn preset_views_look_along_the_stated_axes() {
        let mut c = cam();
        let cases = [
            (PresetView::Top, -Vec3::Z, Vec3::X, Vec3::Y),
            (PresetView::Front, Vec3::Y, Vec3::X, Vec3::Z),
            (PresetView::Side, -Vec3::X, Vec3::Y, Vec3::Z),
        ];
        for (view, forward, screen_right, screen_up) in cases {
            c.set_preset(view);
            assert!(
                (c.forward() - forward).length() < 1e-6,
                "{view:?}: {}",
                c.forward()
            );
            let p = c.projector(rect());
            let r = screen_dir(&p, c.target_m, screen_right);
            let u = screen_dir(&p, c.target_m, screen_up);
            assert!(
                (r - egui::vec2(1.0, 0.0)).length() < 1e-4,
                "{view:?} right {r:?}"
            );
            // Screen y grows downwards.
            assert!(
                (u - egui::vec2(0.0, -1.0)).length() < 1e-4,
                "{view:?} up {u:?}"
            );
        }
    }

    #[test]
    fn pan_moves_the_target_plane_with_the_pointer() {
        let r = rect();
        let mut c = cam();
        let target = c.target_m;
        let (t0, _) = c.projector(r).project(target).unwrap();
        c.pan(Vec2::new(30.0, -12.0), r.height());
        // A point at the (old) target's depth moves exactly with the pointer.
        let (t1, _) = c.projector(r).project(target).unwrap();
        assert!(
            ((t1 - t0) - egui::vec2(30.0, -12.0)).length() < 1e-2,
            "{:?}",
            t1 - t0
        );
    }

    #[test]
    fn zoom_keeps_anchor_on_screen() {
        let mut c = cam();
        let r = rect();
        let p = c.projector(r);
        let cursor = egui::pos2(600.0, 150.0);
        // Anchor on the target's focal plane under the cursor.
        let ray = p.ray(cursor);
        let t = (c.target_m - ray.origin).dot(c.forward()) / ray.dir.dot(c.forward());
        let anchor = ray.at(t);
        c.zoom_towards(0.5, anchor);
        assert!((c.distance_m - 0.6).abs() < 1e-6);
        let (s, _) = c.projector(r).project(anchor).unwrap();
        assert!((s - cursor).length() < 1e-2, "{s:?}");
    }

    #[test]
    fn fit_contains_the_box_and_is_tight() {
        let mut c = cam();
        let (lo, hi) = (Vec3::new(-0.25, -0.25, 0.0), Vec3::new(0.25, 0.25, 0.55));
        c.fit(lo, hi, 1.6);
        let p = c.projector(rect());
        let mut widest = 0.0f32;
        for i in 0..8 {
            let corner = Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            let (s, d) = p.project(corner).unwrap();
            assert!(
                rect().contains(s) && (0.0..1.0).contains(&d),
                "{corner} -> {s:?}"
            );
            let ndc = p.ndc_from_screen(s);
            widest = widest.max(ndc.x.abs()).max(ndc.y.abs());
        }
        // Tight: the outermost corner sits on the margin.
        assert!(
            (widest - 1.0 / OrbitCamera::FIT_MARGIN).abs() < 1e-3,
            "{widest}"
        );
    }

    #[test]
    fn scale_at_target_matches_metres_per_point() {
        let c = cam();
        let r = rect();
        let p = c.projector(r);
        let ppm = p.points_per_metre_at(c.target_m);
        assert!((ppm * c.metres_per_point_at_target(r.height()) - 1.0).abs() < 1e-4);
        let (a, _) = p.project(c.target_m).unwrap();
        let (b, _) = p.project(c.target_m + 0.1 * c.right()).unwrap();
        assert!(((b - a).length() - 0.1 * ppm).abs() < 1e-2);
    }
}
