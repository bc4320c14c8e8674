//! What the 3D view draws, built from the document and the results: coils, the volume box, the
//! grid points coloured by the selected error measure, the Kalman paths.
//!
//! The grid points are rebuilt only when their inputs change (a new result, another measure).

use super::accuracy_view::{color_range, pose_values, values_caption};
use super::app::WorkbenchApp;
use super::document::{ErrorMeasure, MapMode};
use super::layout_panel::layout_issue;
use super::view3d::{CoilInstance, ColorLegend, Colormap, PointInstance, Polyline, Scene};
use super::worker::JobId;
use egui::{Color32, Rgba};
use glam::Vec3;

/// Colour of the coils.
pub const COIL_COLOR: Color32 = Color32::from_rgb(196, 120, 62);
/// Colour of a coil named in a layout error.
pub const COIL_ERROR_COLOR: Color32 = Color32::from_rgb(230, 40, 40);
/// Colours of the Kalman paths: true, raw, filtered.
pub const PATH_COLORS: [Color32; 3] = [
    Color32::from_rgb(240, 240, 240),
    Color32::from_rgb(230, 90, 70),
    Color32::from_rgb(80, 200, 255),
];

/// The cached grid points.
#[derive(Default)]
pub struct PointCache {
    key: Option<(JobId, ErrorMeasure, MapMode)>,
    points: Vec<PointInstance>,
    legend: Option<ColorLegend>,
}

impl PointCache {
    /// Rebuilds the points when the shown result or the measure changed.
    pub fn refresh(&mut self, app: &WorkbenchApp) {
        let Some(result) = &app.accuracy.shown else {
            self.key = None;
            self.points.clear();
            self.legend = None;
            return;
        };
        let s = &app.doc.settings;
        let key = (app.accuracy.shown_job, s.measure, s.map_mode);
        if self.key == Some(key) {
            return;
        }
        self.key = Some(key);
        let values = pose_values(result, s.measure, s.map_mode);
        let (lo, hi) = color_range(&values);
        let cmap = Colormap::Viridis;
        let unit = s.measure.unit();
        self.points = result
            .sweep
            .poses
            .iter()
            .zip(&values)
            .map(|(p, &v)| {
                let [x, y, z, phi, theta] = p.truth.to_mm_deg();
                let t = ((v - lo) / (hi - lo)) as f32;
                PointInstance {
                    position_m: p.truth.position.as_vec3(),
                    color: if v.is_finite() { cmap.sample(t) } else { Rgba::from(Color32::GRAY) },
                    hover_text: format!(
                        "({x:.0}, {y:.0}, {z:.0}) mm, φ {phi:.1}°, θ {theta:.1}°\nposition error {:.3} mm, axis error {:.3}°, |Δφ|+|Δθ| {:.3}°{}\n{}: {}",
                        p.errors.position_m * 1e3,
                        p.errors.axis_rad.to_degrees(),
                        p.errors.orientation_rad.to_degrees(),
                        if p.solve.converged { "" } else { " (solve failed)" },
                        values_caption(s.measure, s.map_mode),
                        if v.is_finite() { format!("{v:.3} {unit}") } else { "—".into() },
                    ),
                }
            })
            .collect();
        self.legend = Some(ColorLegend {
            title: values_caption(s.measure, s.map_mode),
            min: lo as f32,
            max: hi as f32,
            colormap: cmap,
        });
    }
}

/// The scene of the current state (the grid points from `cache`).
pub fn scene_with(app: &WorkbenchApp, cache: &PointCache) -> Scene {
    let layout = &app.doc.layout;
    let bad: Vec<usize> = layout_issue(layout).map(|i| i.coils).unwrap_or_default();
    let coils = layout
        .coils
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let [x, y, z] = (c.position * 1e3).to_array();
            CoilInstance {
                centre_m: c.position.as_vec3(),
                axis: c.axis().as_vec3(),
                radius_m: c.radius_m as f32,
                height_m: c.height_m as f32,
                color: Rgba::from(if bad.contains(&i) { COIL_ERROR_COLOR } else { COIL_COLOR }),
                hover_text: format!(
                    "coil {}: ({x:.1}, {y:.1}, {z:.1}) mm, φ {:.1}°, θ {:.1}°\nR {:.1} mm, {} turns, {:.4} A",
                    i + 1,
                    c.phi.to_degrees(),
                    c.theta.to_degrees(),
                    c.radius_m * 1e3,
                    c.turns,
                    c.current_a
                ),
            }
        })
        .collect();
    let volume_box_m = app.doc.settings.grid().ok().map(|g| {
        let (lo, hi) = g.bounds_m();
        (lo.as_vec3(), hi.as_vec3())
    });
    let mut paths = Vec::new();
    let k = &app.runs.kalman.kalman;
    if !k.is_empty() {
        let names = ["true path", "raw (solved)", "filtered"];
        for (j, name) in names.iter().enumerate() {
            let points_m: Vec<Vec3> = k
                .iter()
                .map(|p| match j {
                    0 => p.truth.position,
                    1 => p.raw.position,
                    _ => p.filtered.position,
                })
                .map(|v| v.as_vec3())
                .collect();
            paths.push(Polyline {
                points_m,
                color: Rgba::from(PATH_COLORS[j]),
                label: name.to_string(),
            });
        }
    }
    Scene {
        coils,
        volume_box_m,
        points: cache.points.clone(),
        paths,
        selected_coil: app.ui_state.selected_coil,
        legend: cache.legend.clone(),
    }
}

/// The scene of the current state, building the grid points afresh.
pub fn build_scene(app: &WorkbenchApp) -> Scene {
    let mut cache = PointCache::default();
    cache.refresh(app);
    scene_with(app, &cache)
}
