//! The 3D view of the workbench: transmitter coils, the volume of interest, the test grid
//! coloured by an error measure, sensor paths and Kalman traces, drawn with wgpu inside egui
//! (see [`renderer`]) and driven with the mouse.
//!
//! The view is plain data in, events out: the app builds a [`Scene`] from its layout and
//! results whenever they change and passes it to [`View3d::ui`] every frame; the view returns
//! [`ViewEvent`]s (select, move, rotate, drag finished) that the app applies to its layout.
//! The view never computes physics and never edits the layout itself. Everything inside is in
//! metres (world frame: z up, field-generator plane z = 0); text shows millimetres.
//!
//! Controls: see [`overlay::HELP_TEXT`] (also shown on the toolbar's "?").

pub mod camera;
pub mod coil_drag;
pub mod colormap;
pub mod demo;
pub mod distorters;
mod frame;
pub mod legend;
pub mod mesh;
pub mod overlay;
pub mod picking;
pub mod renderer;
#[cfg(feature = "snapshots")]
pub mod snapshot_renderer;

use std::sync::atomic::{AtomicU64, Ordering};

use glam::{DVec3, Vec2, Vec3};

pub use camera::{OrbitCamera, PresetView, Projector, box_corners};
pub use coil_drag::{DragConstraint, WorldAxis};
pub use colormap::Colormap;
pub use distorters::{DistorterInstance, DistorterShape};
pub use legend::ColorLegend;
pub use picking::PickTarget;
pub use renderer::{
    DEPTH_BUFFER_BITS, MULTISAMPLING, RenderTarget, View3dResources, configure_native_options,
};

use coil_drag::{CoilDrag, RotateDrag, WheelRotation, angles_from_axis, round_to_micrometre};
use picking::{HandleSphere, pick};

/// Everything the view shows: rebuilt by the app when the layout or the results change.
/// Plain data; the view keeps no reference to it between frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    /// Transmitter coils.
    pub coils: Vec<CoilInstance>,
    /// Min and max corners of the volume of interest (m), drawn as a wireframe box.
    pub volume_box_m: Option<(Vec3, Vec3)>,
    /// Test-grid points, coloured by the selected error measure.
    pub points: Vec<PointInstance>,
    /// Sensor path and Kalman traces (true, raw, filtered).
    pub paths: Vec<Polyline>,
    /// The coil the app considers selected (highlighted, with a rotation handle).
    pub selected_coil: Option<usize>,
    /// Legend of the points' colours.
    pub legend: Option<ColorLegend>,
    /// Ghost coils: another layout drawn as outlines beside the real one (the optimiser's best
    /// layout so far, the calibration's current estimate). Not picked.
    pub ghost_coils: Vec<CoilInstance>,
    /// Distorters (metal spheres, planes): drawn, picked and dragged like coils.
    pub distorters: Vec<DistorterInstance>,
    /// Grid points (indices into [`Scene::points`]) drawn with a ring: the distortion flag.
    pub point_rings: Vec<usize>,
    /// How each coil's body is drawn, parallel to `coils` (a missing entry: a cylinder).
    pub coil_shapes: Vec<CoilShape>,
}

/// How a coil's body is drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum CoilShape {
    /// A closed cylinder of the instance's radius and height.
    #[default]
    Cylinder,
    /// A flat square prism (a printed spiral): half its side is the instance's radius, its height
    /// the instance's height, `side_dir` (unit, perpendicular to the axis) the direction of its
    /// first side.
    Square {
        /// Direction of the first side.
        side_dir: Vec3,
    },
}

/// One transmitter coil, drawn as a closed cylinder of its real size.
#[derive(Clone, Debug, PartialEq)]
pub struct CoilInstance {
    /// Centre (m).
    pub centre_m: Vec3,
    /// Unit axis (the direction of the coil's moment).
    pub axis: Vec3,
    /// Radius (m).
    pub radius_m: f32,
    /// Height along the axis (m).
    pub height_m: f32,
    /// Fill colour (linear, premultiplied).
    pub color: egui::Rgba,
    /// Tooltip shown when hovered (the app fills in position in mm, angles in degrees, …).
    pub hover_text: String,
}

/// One test-grid point.
#[derive(Clone, Debug, PartialEq)]
pub struct PointInstance {
    /// Position (m).
    pub position_m: Vec3,
    /// Colour (linear, premultiplied), usually `legend.colormap.sample(t)`.
    pub color: egui::Rgba,
    /// Tooltip shown when hovered (empty where the app builds it on hover, see
    /// [`View3d::ui_with_hover`]).
    pub hover_text: String,
}

/// A polyline (sensor path, Kalman trace).
#[derive(Clone, Debug, PartialEq)]
pub struct Polyline {
    /// Vertices (m).
    pub points_m: Vec<Vec3>,
    /// Colour (linear, premultiplied).
    pub color: egui::Rgba,
    /// Name, listed in the view's path legend.
    pub label: String,
}

/// What the user did in the view; the app applies it to the layout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ViewEvent {
    /// A coil was clicked (`Some`), or empty space was clicked (`None`).
    SelectCoil(Option<usize>),
    /// A coil is being dragged; `centre_m` is its new absolute centre (m, rounded to 1 µm),
    /// computed from where the drag began, so applying only the latest event is enough.
    MoveCoil {
        /// Coil index in [`Scene::coils`].
        index: usize,
        /// New centre (m).
        centre_m: DVec3,
    },
    /// A coil is being rotated; the new *absolute* axis angles (rad, docs/MODEL.md convention
    /// `n = (sin θ cos φ, sin θ sin φ, cos θ)`). From the handle they are normalised (θ in
    /// [0, π], φ in (−π, π]); from the wheel they accumulate unnormalised within one gesture.
    /// The view only knows the axis, not the layout's own (φ, θ) representation: apply them
    /// through `sim::direction::closest_equivalent(φ, θ, old_φ, old_θ)` to keep the table's
    /// numbers continuous.
    RotateCoil {
        /// Coil index in [`Scene::coils`].
        index: usize,
        /// Yaw φ (rad).
        phi_rad: f64,
        /// Pitch θ (rad).
        theta_rad: f64,
    },
    /// A move or rotate drag (or a wheel-rotation gesture, 0.4 s after its last notch) ended:
    /// the app records one undo step.
    DragFinished {
        /// Coil index in [`Scene::coils`].
        index: usize,
    },
    /// A distorter is being dragged; `centre_m` is the new absolute position of its anchor
    /// (a sphere's centre, a plane's point; m, rounded to 1 µm), from where the drag began.
    MoveDistorter {
        /// Index in [`Scene::distorters`].
        index: usize,
        /// New anchor (m).
        centre_m: DVec3,
    },
    /// A distorter drag ended: the app records one undo step.
    DistorterDragFinished {
        /// Index in [`Scene::distorters`].
        index: usize,
    },
}

/// Display options of the view (not part of the layout).
#[derive(Clone, Debug, PartialEq)]
pub struct View3dOptions {
    /// Radius of the grid-point spheres (m).
    pub point_radius_m: f32,
    /// Draw the z = 0 grid (50 mm squares).
    pub show_ground_grid: bool,
    /// Draw the world axes at the origin.
    pub show_axes: bool,
    /// Number the coils (1-based, as in the layout table).
    pub show_coil_numbers: bool,
    /// Background fill of the view; `None` leaves what is behind the view showing (the
    /// workbench clears the window to [`BACKGROUND`] and sets `None`).
    ///
    /// On a software rasteriser (llvmpipe) each full-size layer that egui shades costs tens of
    /// milliseconds per frame at 1560 × 960, more than all the 3D content together, so a view
    /// sitting on a panel that is already filled should not fill again.
    pub background: Option<egui::Color32>,
}

impl Default for View3dOptions {
    fn default() -> Self {
        Self {
            point_radius_m: 0.006,
            show_ground_grid: true,
            show_axes: true,
            show_coil_numbers: true,
            background: Some(BACKGROUND),
        }
    }
}

/// The default background of the view (a dark blue-grey that the coil, point and line colours
/// are chosen for).
pub const BACKGROUND: egui::Color32 = egui::Color32::from_rgb(28, 31, 38);

/// The least width (points) of the column on the right of the view that a fit keeps the volume
/// out of, above the colour legend's bottom (the legend itself is usually narrower, and its value
/// labels change width as the map changes).
pub const LEGEND_RESERVE_PT: f32 = 180.0;

/// The height (points) at the bottom of the view that a fit moving the volume down leaves to the
/// scale bar ([`overlay::scale_bar_ui`]).
pub const SCALE_BAR_RESERVE_PT: f32 = 44.0;

/// Rotation per wheel notch with Ctrl (Δφ) or Shift (Δθ), and per 50 points of smooth scroll.
pub const WHEEL_ROTATION_STEP_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// How long after the last rotation notch a wheel gesture ends with [`ViewEvent::DragFinished`].
pub const WHEEL_GESTURE_END_S: f64 = 0.4;

/// Whether the view can draw with wgpu.
#[derive(Clone, Debug, PartialEq)]
enum Gpu {
    Ready(RenderTarget),
    Unavailable(String),
}

/// What the primary (or pan) drag in progress does.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Interaction {
    Idle,
    Orbit,
    Pan,
    Move {
        drag: CoilDrag,
        last_centre: Option<Vec3>,
    },
    Rotate(RotateDrag),
    MoveDistorter {
        drag: CoilDrag,
        last_centre: Option<Vec3>,
    },
}

/// The 3D view widget: camera and interaction state. Per-frame widget state only — never saved
/// with the layout.
pub struct View3d {
    /// The camera (public so the app may read or set it; a camera set from outside is fitted
    /// again when the view's size or legend changes, until the user moves it in the view).
    pub camera: OrbitCamera,
    /// Display options.
    pub options: View3dOptions,
    gpu: Gpu,
    view_id: u64,
    interaction: Interaction,
    constraint_shown: Option<DragConstraint>,
    wheel: Option<WheelRotation>,
    hovered: Option<PickTarget>,
    last_rect: Option<egui::Rect>,
    last_bounds: Option<(Vec3, Vec3)>,
    needs_fit: bool,
    /// While the camera is where the last fit put it (the user has not orbited, panned or zoomed
    /// since): the view's size and whether it showed the legend then. A fit for another size or
    /// legend is made again, so that the legend, which arrives with the first results after the
    /// start's fit, and a resized window keep the volume beside it.
    auto_fit: Option<(egui::Vec2, bool)>,
    legend_shown: bool,
    last_legend_rect: Option<egui::Rect>,
}

static NEXT_VIEW_ID: AtomicU64 = AtomicU64::new(1);

impl View3d {
    /// A view drawing with `render_state` (`CreationContext::wgpu_render_state`). Creates the
    /// pipelines once and stores them in `render_state.renderer.write().callback_resources`,
    /// for a pass with [`DEPTH_BUFFER_BITS`] depth bits and [`MULTISAMPLING`] samples: the
    /// app must open its window with those ([`configure_native_options`]) or use
    /// [`View3d::new_with_target`]. `None` (no adapter, glow, tests): the view shows a message
    /// and a flat outline drawing instead of crashing.
    pub fn new(render_state: Option<&egui_wgpu::RenderState>) -> Self {
        let target = render_state.map(|rs| RenderTarget::default_for(rs.target_format));
        Self::new_with_target(
            render_state,
            target.unwrap_or(RenderTarget {
                color_format: egui_wgpu::wgpu::TextureFormat::Rgba8Unorm,
                depth_format: None,
                msaa_samples: 1,
            }),
        )
    }

    /// Like [`View3d::new`] with the pass's formats given explicitly (see
    /// [`RenderTarget::for_native_options`]).
    pub fn new_with_target(
        render_state: Option<&egui_wgpu::RenderState>,
        target: RenderTarget,
    ) -> Self {
        let gpu = match render_state {
            Some(rs) => {
                View3dResources::install(rs, target);
                Gpu::Ready(target)
            }
            None => Gpu::Unavailable(
                "No GPU renderer (wgpu adapter) is available: the 3D view is drawn as flat \
                 outlines without lighting or depth."
                    .to_owned(),
            ),
        };
        Self {
            camera: OrbitCamera::default(),
            options: View3dOptions::default(),
            gpu,
            view_id: NEXT_VIEW_ID.fetch_add(1, Ordering::Relaxed),
            interaction: Interaction::Idle,
            constraint_shown: None,
            wheel: None,
            hovered: None,
            last_rect: None,
            last_bounds: None,
            needs_fit: true,
            auto_fit: None,
            legend_shown: false,
            last_legend_rect: None,
        }
    }

    /// Whether the view draws with wgpu (false: the "no GPU" fallback).
    pub fn has_gpu(&self) -> bool {
        matches!(self.gpu, Gpu::Ready(_))
    }

    /// Looks from a preset direction and fits the last scene shown.
    pub fn set_view(&mut self, view: PresetView) {
        self.camera.set_preset(view);
        self.fit_last_bounds();
    }

    /// Back to the oblique view fitting the whole of `scene`.
    pub fn reset_view(&mut self, scene: &Scene) {
        self.camera.set_preset(PresetView::Iso);
        self.last_bounds = scene_bounds(scene);
        self.legend_shown = scene.legend.is_some();
        self.fit_last_bounds();
    }

    /// The rectangle (points) the view covered in the last frame, for exporting it alone.
    pub fn last_rect(&self) -> Option<egui::Rect> {
        self.last_rect
    }

    /// What the pointer was over in the last frame.
    pub fn hovered(&self) -> Option<PickTarget> {
        self.hovered
    }

    fn aspect(&self) -> f32 {
        self.last_rect
            .map_or(1.6, |r| r.width() / r.height().max(1.0))
    }

    /// Fits the last bounds into the view and, when the scene has a colour legend, keeps the
    /// volume clear of it ([`Self::keep_clear_of_legend`]).
    fn fit_last_bounds(&mut self) {
        if let Some((lo, hi)) = self.last_bounds {
            let aspect = self.aspect();
            self.camera.fit(lo, hi, aspect);
            if let (Some(r), Some(legend), true) =
                (self.last_rect, self.last_legend_rect, self.legend_shown)
            {
                self.keep_clear_of_legend(lo, hi, r, legend);
            }
            self.needs_fit = false;
            self.auto_fit = self.last_rect.map(|r| (r.size(), self.legend_shown));
        }
    }

    /// After a fit to the whole view `r`: where the box `lo..hi` reaches the column of the
    /// legend `legend` (top right; at least [`LEGEND_RESERVE_PT`] wide, so that its labels may
    /// grow), the box is fitted either into the view's width below the legend (above the scale
    /// bar) or into its height left of that column, whichever shows it larger.
    fn keep_clear_of_legend(&mut self, lo: Vec3, hi: Vec3, r: egui::Rect, legend: egui::Rect) {
        let gap = 8.0;
        let keepout = egui::Rect::from_min_max(
            egui::pos2(legend.left().min(r.right() - LEGEND_RESERVE_PT), r.top()),
            egui::pos2(r.right(), legend.bottom() + gap),
        );
        let on_screen = |camera: &OrbitCamera| {
            let projector = camera.projector(r);
            box_corners(lo, hi)
                .into_iter()
                .map(|c| projector.project(c).map(|(p, _)| p))
                .collect::<Option<Vec<_>>>()
                .map(|points| egui::Rect::from_points(&points))
        };
        if on_screen(&self.camera).is_none_or(|b| !b.intersects(keepout)) {
            return;
        }
        let below = egui::Rect::from_min_max(
            egui::pos2(r.left(), keepout.bottom()),
            egui::pos2(r.right(), r.bottom() - SCALE_BAR_RESERVE_PT),
        );
        let left = egui::Rect::from_min_max(r.min, egui::pos2(keepout.left(), r.bottom()));
        // Each region with the direction that moves the box away from the legend.
        let fitted = [(below, Vec2::Y), (left, -Vec2::X)]
            .into_iter()
            .filter(|(into, _)| into.width() >= 64.0 && into.height() >= 64.0)
            .filter_map(|(into, away)| {
                let mut camera = self.camera;
                camera.fit_into(lo, hi, r, into);
                // The corners nearer or farther than the centre moved by a little more or less
                // than it: a few pans bring the nearest edge out of the legend's column.
                for _ in 0..4 {
                    let b = on_screen(&camera)?;
                    if !b.intersects(keepout) {
                        return Some(camera);
                    }
                    let overlap = if away == Vec2::Y {
                        keepout.bottom() - b.top()
                    } else {
                        b.right() - keepout.left()
                    };
                    camera.pan(away * (overlap + 0.5), r.height());
                }
                on_screen(&camera)
                    .is_some_and(|b| !b.intersects(keepout))
                    .then_some(camera)
            })
            .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m));
        if let Some(camera) = fitted {
            self.camera = camera;
        }
    }

    /// The rectangle the colour legend covered in the last frame (points), if one was drawn.
    pub fn last_legend_rect(&self) -> Option<egui::Rect> {
        self.last_legend_rect
    }

    /// Shows the view in all of the space `ui` has left and returns what the user did.
    pub fn ui(&mut self, ui: &mut egui::Ui, scene: &Scene) -> Vec<ViewEvent> {
        self.ui_with_hover(ui, scene, &|_| None)
    }

    /// Like [`View3d::ui`], with the tooltip of grid point `i` built by `point_hover(i)` only
    /// while the pointer rests on it (`None`: the point's own [`PointInstance::hover_text`]), so
    /// that a scene of thousands of points carries no text.
    pub fn ui_with_hover(
        &mut self,
        ui: &mut egui::Ui,
        scene: &Scene,
        point_hover: &dyn Fn(usize) -> Option<String>,
    ) -> Vec<ViewEvent> {
        let size = ui.available_size().max(egui::vec2(64.0, 64.0));
        let (rect, response) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
        self.last_rect = Some(rect);
        self.last_bounds = scene_bounds(scene).or(self.last_bounds);
        self.legend_shown = scene.legend.is_some();
        if self.needs_fit
            || self
                .auto_fit
                .is_some_and(|fitted| fitted != (rect.size(), self.legend_shown))
        {
            if let Some(legend) = &scene.legend {
                // Where this frame will draw the legend (the last frame's may have had none).
                self.last_legend_rect =
                    Some(legend::legend_rect(&ui.painter_at(rect), rect, legend));
            }
            self.fit_last_bounds();
        }
        let mut events = Vec::new();
        self.pointer_input(ui, &response, scene, &mut events);
        self.wheel_input(ui, &response, scene, &mut events);

        let projector = self.camera.projector(rect);
        let painter = ui.painter_at(rect);
        if let Some(fill) = self.options.background {
            painter.rect_filled(rect, 0.0, fill);
        }
        distorters::draw_planes_ui(&painter, &projector, &scene.distorters);
        let frame = frame::build(self, scene, &projector, ui.ctx().pixels_per_point());
        match &self.gpu {
            Gpu::Ready(_) => {
                painter.add(egui_wgpu::Callback::new_paint_callback(
                    rect,
                    renderer::View3dCallback {
                        view_id: self.view_id,
                        frame,
                    },
                ));
            }
            Gpu::Unavailable(_) => frame::flat_fallback_ui(&painter, &projector, &frame),
        }
        distorters::draw_rings_ui(
            &painter,
            &projector,
            &scene.points,
            &scene.point_rings,
            self.options.point_radius_m,
        );
        let hovered_distorter = match self.hovered {
            Some(PickTarget::Distorter(i)) => Some(i),
            _ => None,
        };
        distorters::draw_distorters_ui(&painter, &projector, &scene.distorters, hovered_distorter);
        self.overlays_ui(ui, &painter, &projector, scene);
        let action = overlay::toolbar_ui(ui, rect);
        if let Some(view) = action.preset {
            self.set_view(view);
        }
        if action.reset {
            self.reset_view(scene);
        }
        self.tooltip(response, scene, point_hover);
        events
    }

    fn overlays_ui(
        &mut self,
        ui: &mut egui::Ui,
        painter: &egui::Painter,
        projector: &Projector,
        scene: &Scene,
    ) {
        let rect = projector.rect;
        if self.options.show_axes {
            overlay::axis_labels_ui(painter, projector);
        }
        if self.options.show_coil_numbers {
            for (i, c) in scene.coils.iter().enumerate() {
                let tip = c.centre_m + c.axis * (0.5 * c.height_m) + Vec3::Z * c.radius_m;
                if let Some((p, d)) = projector.project(tip)
                    && (0.0..=1.0).contains(&d)
                {
                    painter.text(
                        p + egui::vec2(0.0, -4.0),
                        egui::Align2::CENTER_BOTTOM,
                        format!("{}", i + 1),
                        egui::FontId::proportional(12.0),
                        egui::Color32::from_gray(235),
                    );
                }
            }
        }
        overlay::scale_bar_ui(
            painter,
            rect,
            projector.points_per_metre_at(self.camera.target_m),
        );
        let mut below_legend = rect.top() + 8.0;
        self.last_legend_rect = None;
        if let Some(legend) = &scene.legend {
            let r = legend::legend_ui(ui, rect, legend);
            self.last_legend_rect = Some(r);
            below_legend = r.bottom() + 8.0;
        }
        // Path legend under the colour legend, on the same dark backing so that it stays
        // readable over the grid points.
        let galleys: Vec<_> = scene
            .paths
            .iter()
            .filter(|p| !p.label.is_empty())
            .map(|p| {
                let g = painter.layout_no_wrap(
                    p.label.clone(),
                    egui::FontId::proportional(12.0),
                    egui::Color32::from_gray(230),
                );
                (g, p.color)
            })
            .collect();
        if !galleys.is_empty() {
            let width = galleys.iter().map(|(g, _)| g.size().x).fold(0.0, f32::max) + 32.0;
            let height: f32 = galleys.iter().map(|(g, _)| g.size().y + 4.0).sum::<f32>() - 4.0;
            let right = rect.right() - 12.0;
            let backing = egui::Rect::from_min_max(
                egui::pos2(right - width - 6.0, below_legend - 4.0),
                egui::pos2(right + 6.0, below_legend + height + 4.0),
            );
            painter.rect_filled(backing, 4.0, egui::Color32::from_black_alpha(150));
            for (galley, color) in galleys {
                let size = galley.size();
                let text_min = egui::pos2(right - size.x, below_legend);
                let centre_y = below_legend + 0.5 * size.y;
                painter.galley(text_min, galley, egui::Color32::from_gray(230));
                painter.line_segment(
                    [
                        egui::pos2(text_min.x - 26.0, centre_y),
                        egui::pos2(text_min.x - 6.0, centre_y),
                    ],
                    egui::Stroke::new(3.0, egui::Color32::from(color)),
                );
                below_legend += size.y + 4.0;
            }
        }
        // Drag status line and messages, bottom right.
        let mut lines: Vec<String> = Vec::new();
        if let Gpu::Unavailable(msg) = &self.gpu {
            lines.push(msg.clone());
        }
        if let Gpu::Ready(t) = &self.gpu
            && t.depth_format.is_none()
        {
            lines.push("No depth buffer in the render pass: drawn without depth testing.".into());
        }
        match (&self.interaction, self.constraint_shown) {
            (Interaction::Move { drag, last_centre }, constraint) => {
                let c = last_centre.unwrap_or(drag.start_centre_m) * 1000.0;
                let how = match constraint {
                    Some(DragConstraint::Axis(a)) => format!("along {}", a.name()),
                    Some(DragConstraint::DominantAxis) => "along the dominant axis".to_owned(),
                    _ => "in the view plane (hold X/Y/Z or Alt for one axis)".to_owned(),
                };
                lines.push(format!(
                    "Moving coil {} {how}: ({:.1}, {:.1}, {:.1}) mm",
                    drag.index + 1,
                    c.x,
                    c.y,
                    c.z
                ));
            }
            (Interaction::MoveDistorter { drag, last_centre }, _) => {
                let c = last_centre.unwrap_or(drag.start_centre_m) * 1000.0;
                lines.push(format!(
                    "Moving distorter {}: ({:.1}, {:.1}, {:.1}) mm",
                    drag.index + 1,
                    c.x,
                    c.y,
                    c.z
                ));
            }
            (Interaction::Rotate(rot), _) => {
                let (phi, theta) = angles_from_axis(rot.last_axis.as_dvec3());
                lines.push(format!(
                    "Tilting coil {}: φ = {:.1}°, θ = {:.1}°",
                    rot.index + 1,
                    phi.to_degrees(),
                    theta.to_degrees()
                ));
            }
            _ => {}
        }
        if !lines.is_empty() {
            // A real label (not painter text) so that tests and screen readers can find it.
            let area = egui::Rect::from_min_max(
                egui::pos2(
                    rect.left() + 8.0,
                    rect.bottom() - 70.0 - 16.0 * lines.len() as f32,
                ),
                egui::pos2(rect.right() - 8.0, rect.bottom() - 40.0),
            );
            ui.scope_builder(
                egui::UiBuilder::new()
                    .max_rect(area)
                    .layout(egui::Layout::bottom_up(egui::Align::RIGHT)),
                |ui| {
                    for line in lines.iter().rev() {
                        ui.label(egui::RichText::new(line).color(egui::Color32::from_gray(235)));
                    }
                },
            );
        }
    }

    fn tooltip(
        &self,
        response: egui::Response,
        scene: &Scene,
        point_hover: &dyn Fn(usize) -> Option<String>,
    ) {
        if self.interaction != Interaction::Idle {
            return;
        }
        let text = match self.hovered {
            Some(PickTarget::Coil(i)) => scene.coils.get(i).map(|c| c.hover_text.clone()),
            Some(PickTarget::Point(i)) => {
                point_hover(i).or_else(|| scene.points.get(i).map(|p| p.hover_text.clone()))
            }
            Some(PickTarget::RotateHandle(_)) => {
                Some("Drag to tilt the coil's axis (or Ctrl/Shift + wheel)".to_owned())
            }
            Some(PickTarget::Distorter(i)) => scene.distorters.get(i).map(|d| d.hover_text.clone()),
            None => None,
        };
        if let Some(text) = text.filter(|t| !t.is_empty()) {
            response.on_hover_text_at_pointer(text);
        }
    }

    /// The rotation handle of the selected coil: where it is and how big it is picked.
    fn handle(&self, scene: &Scene, projector: &Projector) -> Option<HandleSphere> {
        let (i, dir) = self.handle_direction(scene)?;
        let c = scene.coils.get(i)?;
        let centre_m = c.centre_m + dir * handle_distance_m(c);
        let ppm = projector.points_per_metre_at(centre_m);
        let radius_m = (9.0 / ppm).max(0.4 * c.radius_m);
        Some(HandleSphere {
            coil: i,
            centre_m,
            radius_m,
        })
    }

    /// The selected coil and the direction from its centre to its rotation handle: where the
    /// rotation drag has it, else off the body as [`coil_drag::handle_direction`] places it.
    pub(crate) fn handle_direction(&self, scene: &Scene) -> Option<(usize, Vec3)> {
        if let Interaction::Rotate(rot) = &self.interaction
            && rot.index < scene.coils.len()
        {
            return Some((rot.index, rot.last_handle_dir));
        }
        let i = scene.selected_coil?;
        let c = scene.coils.get(i)?;
        Some((
            i,
            coil_drag::handle_direction(c.axis, self.camera.forward(), self.camera.up()),
        ))
    }

    /// Where the rotation handle of the selected coil is now (m), for tests and tools.
    pub fn handle_position_m(&self, scene: &Scene) -> Option<Vec3> {
        let (i, dir) = self.handle_direction(scene)?;
        let c = scene.coils.get(i)?;
        Some(c.centre_m + dir * handle_distance_m(c))
    }

    fn pick_at(
        &self,
        scene: &Scene,
        projector: &Projector,
        pos: egui::Pos2,
    ) -> Option<picking::Hit> {
        let ray = projector.ray(pos);
        let hit = pick(
            &ray,
            &scene.coils,
            &scene.points,
            self.options.point_radius_m,
            self.handle(scene, projector),
        );
        // A distorter wins over the grid points (like a coil) and over a coil behind it, not
        // over the selected coil's rotation handle.
        let Some((i, t)) = distorters::pick_distorter(&ray, projector, &scene.distorters) else {
            return hit;
        };
        let distorter_wins = match hit {
            None => true,
            Some(h) => match h.target {
                PickTarget::Point(_) => true,
                PickTarget::Coil(_) => t < h.t,
                PickTarget::RotateHandle(_) | PickTarget::Distorter(_) => false,
            },
        };
        if distorter_wins {
            Some(picking::Hit {
                target: PickTarget::Distorter(i),
                t,
            })
        } else {
            hit
        }
    }

    fn pointer_input(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        scene: &Scene,
        events: &mut Vec<ViewEvent>,
    ) {
        let rect = response.rect;
        let projector = self.camera.projector(rect);
        let (modifiers, press_origin, latest) = ui.input(|i| {
            (
                i.modifiers,
                i.pointer.press_origin(),
                i.pointer.latest_pos(),
            )
        });

        // Hover.
        self.hovered = if self.interaction == Interaction::Idle {
            response
                .hover_pos()
                .and_then(|p| self.pick_at(scene, &projector, p))
                .map(|h| h.target)
        } else {
            self.hovered
        };

        // Drag start.
        if response.drag_started() {
            let origin = press_origin.or(latest).unwrap_or(rect.center());
            let primary = response.drag_started_by(egui::PointerButton::Primary);
            self.interaction = if !primary || modifiers.shift {
                Interaction::Pan
            } else {
                match self.pick_at(scene, &projector, origin) {
                    Some(hit) => match hit.target {
                        PickTarget::RotateHandle(i) => {
                            let c = &scene.coils[i];
                            let dir = self.handle_direction(scene).map_or(c.axis, |(_, d)| d);
                            Interaction::Rotate(RotateDrag::begin(
                                i,
                                c.centre_m,
                                c.axis,
                                dir,
                                handle_distance_m(c),
                            ))
                        }
                        PickTarget::Coil(i) => {
                            if scene.selected_coil != Some(i) {
                                events.push(ViewEvent::SelectCoil(Some(i)));
                            }
                            let grab = projector.ray(origin).at(hit.t);
                            Interaction::Move {
                                drag: CoilDrag::begin(i, scene.coils[i].centre_m, grab, origin),
                                last_centre: None,
                            }
                        }
                        PickTarget::Distorter(i) => {
                            let grab = projector.ray(origin).at(hit.t);
                            Interaction::MoveDistorter {
                                drag: CoilDrag::begin(
                                    i,
                                    scene.distorters[i].anchor_m(),
                                    grab,
                                    origin,
                                ),
                                last_centre: None,
                            }
                        }
                        PickTarget::Point(_) => Interaction::Orbit,
                    },
                    None => Interaction::Orbit,
                }
            };
        }

        // Drag in progress.
        if response.dragged() {
            let delta = response.drag_delta();
            let delta = Vec2::new(delta.x, delta.y);
            let pointer = latest.unwrap_or(rect.center());
            let moving_coil = matches!(self.interaction, Interaction::Move { .. });
            match &mut self.interaction {
                Interaction::Orbit => {
                    self.camera.orbit(delta);
                    self.auto_fit = None;
                }
                Interaction::Pan => {
                    self.camera.pan(delta, rect.height());
                    self.auto_fit = None;
                }
                // A coil or a distorter: the same drag, its own event.
                Interaction::Move { drag, last_centre }
                | Interaction::MoveDistorter { drag, last_centre } => {
                    let count = if moving_coil {
                        scene.coils.len()
                    } else {
                        scene.distorters.len()
                    };
                    if drag.index >= count {
                        self.interaction = Interaction::Idle;
                    } else {
                        let constraint = constraint_from_input(ui);
                        self.constraint_shown = Some(constraint);
                        if let Some(c) = drag.next_centre(
                            last_centre,
                            constraint,
                            &projector,
                            pointer,
                            self.camera.forward(),
                        ) {
                            let (index, centre_m) = (drag.index, round_to_micrometre(c));
                            events.push(if moving_coil {
                                ViewEvent::MoveCoil { index, centre_m }
                            } else {
                                ViewEvent::MoveDistorter { index, centre_m }
                            });
                        }
                    }
                }
                Interaction::Rotate(rot) => {
                    if rot.index >= scene.coils.len() {
                        self.interaction = Interaction::Idle;
                    } else {
                        let before = rot.last_axis;
                        let axis = rot.axis_for(&projector.ray(pointer));
                        if axis != before || delta != Vec2::ZERO {
                            let (phi_rad, theta_rad) = angles_from_axis(axis.as_dvec3());
                            events.push(ViewEvent::RotateCoil {
                                index: rot.index,
                                phi_rad,
                                theta_rad,
                            });
                        }
                    }
                }
                Interaction::Idle => {}
            }
        }

        // Drag end.
        if response.drag_stopped() || (!response.dragged() && self.interaction != Interaction::Idle)
        {
            match self.interaction {
                Interaction::Move { drag, .. } => {
                    events.push(ViewEvent::DragFinished { index: drag.index });
                }
                Interaction::Rotate(rot) => {
                    events.push(ViewEvent::DragFinished { index: rot.index });
                }
                Interaction::MoveDistorter { drag, .. } => {
                    events.push(ViewEvent::DistorterDragFinished { index: drag.index });
                }
                _ => {}
            }
            self.interaction = Interaction::Idle;
            self.constraint_shown = None;
        }

        // Clicks.
        if response.clicked() {
            let pos = response.interact_pointer_pos().or(latest);
            let target = pos
                .and_then(|p| self.pick_at(scene, &projector, p))
                .map(|h| h.target);
            match target {
                Some(PickTarget::Coil(i)) => {
                    if scene.selected_coil != Some(i) {
                        events.push(ViewEvent::SelectCoil(Some(i)));
                    }
                }
                Some(PickTarget::RotateHandle(_)) | Some(PickTarget::Distorter(_)) => {}
                Some(PickTarget::Point(_)) | None => {
                    if scene.selected_coil.is_some() {
                        events.push(ViewEvent::SelectCoil(None));
                    }
                }
            }
        }
        if response.double_clicked() && self.hovered.is_none() {
            self.reset_view(scene);
        }
    }

    fn wheel_input(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        scene: &Scene,
        events: &mut Vec<ViewEvent>,
    ) {
        let now = ui.input(|i| i.time);
        // End a wheel-rotation gesture after a pause.
        if let Some(w) = self.wheel {
            if now - w.last_time_s >= WHEEL_GESTURE_END_S {
                events.push(ViewEvent::DragFinished { index: w.index });
                self.wheel = None;
            } else {
                ui.ctx()
                    .request_repaint_after(std::time::Duration::from_secs_f64(
                        WHEEL_GESTURE_END_S - (now - w.last_time_s) + 0.01,
                    ));
            }
        }
        if !response.contains_pointer() {
            return;
        }
        let rect = response.rect;
        let wheel: Vec<(f32, egui::Modifiers)> = ui.input(|i| {
            i.events
                .iter()
                .filter_map(|e| match e {
                    egui::Event::MouseWheel {
                        unit,
                        delta,
                        modifiers,
                        ..
                    } => {
                        let scale = match unit {
                            egui::MouseWheelUnit::Point => 1.0,
                            egui::MouseWheelUnit::Line => 50.0,
                            egui::MouseWheelUnit::Page => rect.height(),
                        };
                        // Shift turns vertical wheels horizontal on some platforms.
                        let d = if delta.y.abs() >= delta.x.abs() {
                            delta.y
                        } else {
                            delta.x
                        };
                        Some((d * scale, *modifiers))
                    }
                    _ => None,
                })
                .collect()
        });
        for (amount_pt, modifiers) in wheel {
            let rotating = modifiers.ctrl || modifiers.command || modifiers.shift;
            let coil = scene.selected_coil.filter(|&i| i < scene.coils.len());
            if rotating && let Some(index) = coil {
                let step = WHEEL_ROTATION_STEP_RAD * f64::from(amount_pt) / 50.0;
                let (dphi, dtheta) = if modifiers.shift {
                    (0.0, step)
                } else {
                    (step, 0.0)
                };
                let (phi_rad, theta_rad) = WheelRotation::step(
                    &mut self.wheel,
                    index,
                    scene.coils[index].axis,
                    dphi,
                    dtheta,
                    now,
                );
                events.push(ViewEvent::RotateCoil {
                    index,
                    phi_rad,
                    theta_rad,
                });
                ui.ctx()
                    .request_repaint_after(std::time::Duration::from_secs_f64(
                        WHEEL_GESTURE_END_S + 0.01,
                    ));
            } else if amount_pt != 0.0 {
                let projector = self.camera.projector(rect);
                let pointer = response.hover_pos().unwrap_or(rect.center());
                let ray = projector.ray(pointer);
                let anchor = match self.pick_at(scene, &projector, pointer) {
                    Some(hit) => ray.at(hit.t),
                    None => picking::ray_plane(&ray, self.camera.target_m, self.camera.back())
                        .map_or(self.camera.target_m, |t| ray.at(t)),
                };
                let factor = (-amount_pt * 0.002).exp();
                self.camera.zoom_towards(factor, anchor);
                self.auto_fit = None;
            }
        }
    }
}

/// Distance from a coil's centre to its rotation handle along the axis (m).
fn handle_distance_m(c: &CoilInstance) -> f32 {
    0.5 * c.height_m + (2.5 * c.radius_m).max(0.025)
}

/// The drag constraint the keys held now ask for: X/Y/Z keys → that axis, Alt → the dominant
/// axis, else the view plane.
fn constraint_from_input(ui: &egui::Ui) -> DragConstraint {
    ui.input(|i| {
        if i.key_down(egui::Key::X) {
            DragConstraint::Axis(WorldAxis::X)
        } else if i.key_down(egui::Key::Y) {
            DragConstraint::Axis(WorldAxis::Y)
        } else if i.key_down(egui::Key::Z) {
            DragConstraint::Axis(WorldAxis::Z)
        } else if i.modifiers.alt {
            DragConstraint::DominantAxis
        } else {
            DragConstraint::ViewPlane
        }
    })
}

/// Axis-aligned bounds of everything in the scene (m), or `None` for an empty scene.
pub fn scene_bounds(scene: &Scene) -> Option<(Vec3, Vec3)> {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    let mut add = |p: Vec3, pad: f32| {
        if p.is_finite() {
            lo = lo.min(p - Vec3::splat(pad));
            hi = hi.max(p + Vec3::splat(pad));
        }
    };
    if let Some((a, b)) = scene.volume_box_m {
        add(a, 0.0);
        add(b, 0.0);
    }
    for c in &scene.coils {
        add(c.centre_m, c.radius_m.max(0.5 * c.height_m));
    }
    for d in &scene.distorters {
        if let DistorterShape::Sphere { centre_m, radius_m } = d.shape {
            add(centre_m, radius_m);
        }
    }
    for p in &scene.points {
        add(p.position_m, 0.0);
    }
    for path in &scene.paths {
        for &p in &path.points_m {
            add(p, 0.0);
        }
    }
    lo.cmple(hi).all().then_some((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_cover_coils_and_box() {
        let scene = Scene {
            coils: vec![CoilInstance {
                centre_m: Vec3::new(0.3, 0.0, 0.0),
                axis: Vec3::Z,
                radius_m: 0.015,
                height_m: 0.03,
                color: egui::Rgba::WHITE,
                hover_text: String::new(),
            }],
            volume_box_m: Some((Vec3::new(-0.25, -0.25, 0.05), Vec3::new(0.25, 0.25, 0.55))),
            ..Default::default()
        };
        let (lo, hi) = scene_bounds(&scene).unwrap();
        assert!((lo - Vec3::new(-0.25, -0.25, -0.015)).length() < 1e-6);
        assert!((hi - Vec3::new(0.315, 0.25, 0.55)).length() < 1e-6);
        assert!(scene_bounds(&Scene::default()).is_none());
    }
}
