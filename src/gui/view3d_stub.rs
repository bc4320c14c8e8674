//! Stand-in for `crate::gui::view3d` (built on the gui-view3d branch) with the same interface, so
//! the workbench compiles and runs before the wgpu view is merged. It draws a flat top view of the
//! coils and grid points with egui's painter. Removed when the real view lands.

use egui::{Color32, Rgba, Sense, Stroke};
use glam::{DVec3, Vec3};

/// Everything the view draws.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Transmitter coils.
    pub coils: Vec<CoilInstance>,
    /// Volume of interest, metres.
    pub volume_box_m: Option<(Vec3, Vec3)>,
    /// Grid points.
    pub points: Vec<PointInstance>,
    /// Paths.
    pub paths: Vec<Polyline>,
    /// Selected coil.
    pub selected_coil: Option<usize>,
    /// Colour legend.
    pub legend: Option<ColorLegend>,
}

/// A coil.
#[derive(Clone, Debug)]
pub struct CoilInstance {
    /// Centre, m.
    pub centre_m: Vec3,
    /// Unit axis.
    pub axis: Vec3,
    /// Radius, m.
    pub radius_m: f32,
    /// Height, m.
    pub height_m: f32,
    /// Colour.
    pub color: Rgba,
    /// Hover text.
    pub hover_text: String,
}

/// A grid point.
#[derive(Clone, Debug)]
pub struct PointInstance {
    /// Position, m.
    pub position_m: Vec3,
    /// Colour.
    pub color: Rgba,
    /// Hover text.
    pub hover_text: String,
}

/// A path.
#[derive(Clone, Debug)]
pub struct Polyline {
    /// Points, m.
    pub points_m: Vec<Vec3>,
    /// Colour.
    pub color: Rgba,
    /// Label.
    pub label: String,
}

/// The legend of the point colours.
#[derive(Clone, Debug)]
pub struct ColorLegend {
    /// Title.
    pub title: String,
    /// Value at the low end.
    pub min: f32,
    /// Value at the high end.
    pub max: f32,
    /// Colour map.
    pub colormap: Colormap,
}

/// Colour maps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Colormap {
    /// matplotlib viridis.
    #[default]
    Viridis,
}

impl Colormap {
    /// The colour at `t` in 0..=1.
    pub fn sample(&self, t: f32) -> Rgba {
        const V: [[u8; 3]; 5] = [[0x44, 0x01, 0x54], [0x3b, 0x52, 0x8b], [0x21, 0x91, 0x8c], [0x5e, 0xc9, 0x62], [0xfd, 0xe7, 0x25]];
        if !t.is_finite() {
            return Rgba::from(Color32::GRAY);
        }
        let x = t.clamp(0.0, 1.0) * (V.len() - 1) as f32;
        let i = (x.floor() as usize).min(V.len() - 2);
        let f = x - i as f32;
        let c = |k: usize| V[i][k] as f32 + f * (V[i + 1][k] as f32 - V[i][k] as f32);
        Rgba::from(Color32::from_rgb(c(0) as u8, c(1) as u8, c(2) as u8))
    }
}

/// Preset camera directions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PresetView {
    /// From +z.
    Top,
    /// From −y.
    Front,
    /// From +x.
    Side,
    /// Isometric.
    Iso,
}

/// What the user did in the view.
#[derive(Clone, Debug, PartialEq)]
pub enum ViewEvent {
    /// Selected a coil (or none).
    SelectCoil(Option<usize>),
    /// Dragged a coil to a new centre, m.
    MoveCoil {
        /// Coil.
        index: usize,
        /// New centre.
        centre_m: DVec3,
    },
    /// Rotated a coil.
    RotateCoil {
        /// Coil.
        index: usize,
        /// New yaw.
        phi_rad: f64,
        /// New pitch.
        theta_rad: f64,
    },
    /// A drag ended.
    DragFinished {
        /// Coil.
        index: usize,
    },
}

/// The stand-in view.
#[derive(Debug, Default)]
pub struct View3d {
    rect: Option<egui::Rect>,
}

impl View3d {
    /// A view; the stand-in ignores the render state.
    pub fn new(_render_state: Option<&egui_wgpu::RenderState>) -> Self {
        Self::default()
    }

    /// Draws a top view of `scene`.
    pub fn ui(&mut self, ui: &mut egui::Ui, scene: &Scene) -> Vec<ViewEvent> {
        let (rect, response) = ui.allocate_exact_size(ui.available_size(), Sense::click());
        self.rect = Some(rect);
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::from_gray(20));
        let scale = rect.width().min(rect.height()) / 0.8;
        let to_screen = |p: Vec3| rect.center() + egui::vec2(p.x * scale, -p.y * scale);
        for p in &scene.points {
            painter.circle_filled(to_screen(p.position_m), 3.0, Color32::from(p.color));
        }
        let mut events = Vec::new();
        for (i, c) in scene.coils.iter().enumerate() {
            let stroke = if scene.selected_coil == Some(i) { Stroke::new(2.0, Color32::WHITE) } else { Stroke::NONE };
            painter.circle(to_screen(c.centre_m), c.radius_m * scale, Color32::from(c.color), stroke);
            if response.clicked() && response.interact_pointer_pos().is_some_and(|q| q.distance(to_screen(c.centre_m)) < c.radius_m * scale) {
                events.push(ViewEvent::SelectCoil(Some(i)));
            }
        }
        painter.text(rect.left_top() + egui::vec2(8.0, 8.0), egui::Align2::LEFT_TOP, "top view (stand-in for the 3D view)", egui::FontId::proportional(13.0), Color32::LIGHT_GRAY);
        events
    }

    /// Sets a preset view (ignored by the stand-in).
    pub fn set_view(&mut self, _v: PresetView) {}

    /// Resets the camera (ignored by the stand-in).
    pub fn reset_view(&mut self, _scene: &Scene) {}

    /// Where the view was drawn last.
    pub fn last_rect(&self) -> Option<egui::Rect> {
        self.rect
    }
}
