//! What the 3D view draws, built from the document and the results: coils, the volume box, the
//! grid points coloured by the selected error measure, the Kalman paths.
//!
//! The grid points are rebuilt only when their inputs change (a new result, another measure).

use super::accuracy_view::{AccuracyState, color_scale, pose_value, pose_values, values_caption};
use super::document::{ErrorMeasure, MapMode};
use super::layout_panel::layout_issue;
use super::panel_context::PanelContext;
use super::state::DisplaySettings;
use super::view3d::{CoilInstance, ColorLegend, PointInstance, Polyline, Scene};
use super::worker::JobId;
use crate::figures::figure_style::SERIES;
use crate::figures::kalman_figures;
use egui::{Color32, Rgba};
use glam::Vec3;
use plotters::style::RGBColor;

/// Colour of the coils.
pub const COIL_COLOR: Color32 = Color32::from_rgb(196, 120, 62);
/// Colour of a coil named in a layout error.
pub const COIL_ERROR_COLOR: Color32 = Color32::from_rgb(230, 40, 40);
/// Colour of the ghost coils (optimiser's best so far, calibration estimate).
pub const GHOST_COLOR: Color32 = Color32::from_rgb(120, 220, 255);
/// Colour of the calibration's coil-error arrows.
pub const ERROR_ARROW_COLOR: Color32 = Color32::from_rgb(255, 90, 200);
/// How much the calibration's coil-error arrows magnify the position error (a Table 2 shift of
/// 0.5 mm is drawn 10 mm long), and the longest arrow drawn (m).
pub const ERROR_ARROW_GAIN: f64 = 20.0;
/// The longest error arrow (m); longer errors are drawn this long, in their direction.
pub const ERROR_ARROW_MAX_M: f64 = 0.06;

/// The opacity of Kalman paths, ghost coils and error arrows of a run on an earlier layout than
/// the one shown.
pub const STALE_PATH_OPACITY: f32 = 0.35;

/// Colours of the Kalman paths and plots: true, raw, filtered, smoothed. The hues of the report's
/// figures ([`kalman_figures`]'s Okabe–Ito series: vermillion, blue, bluish green), with the
/// truth light grey instead of black and the filter's blue the palette's lighter one, so that
/// both read on the dark background.
pub const PATH_COLORS: [Color32; 4] = [
    Color32::from_rgb(240, 240, 240),
    series_color32(kalman_figures::RAW_SERIES),
    series_color32(kalman_figures::FILTERED_ON_DARK_SERIES),
    series_color32(kalman_figures::SMOOTHED_SERIES),
];

/// Series `i` of the report's palette ([`SERIES`]) as an egui colour.
const fn series_color32(i: usize) -> Color32 {
    let RGBColor(r, g, b) = SERIES[i];
    Color32::from_rgb(r, g, b)
}

/// The cached grid points.
#[derive(Default)]
pub struct PointCache {
    key: Option<(JobId, ErrorMeasure, MapMode)>,
    /// The result the points were built from (job ids of the document's and the candidate's
    /// workers may coincide, so the result itself is compared).
    source: Option<std::sync::Arc<super::worker::AccuracyResult>>,
    points: Vec<PointInstance>,
    legend: Option<ColorLegend>,
    /// Flagged poses ringed in the distortion map mode.
    rings: Vec<usize>,
}

impl PointCache {
    /// Rebuilds the points when the shown result or the measure changed.
    pub fn refresh(&mut self, app: &PanelContext<'_>) {
        let Some(result) = &app.map_accuracy.shown else {
            self.key = None;
            self.source = None;
            self.points.clear();
            self.legend = None;
            self.rings.clear();
            return;
        };
        let s = app.ui_state.display;
        let key = (app.map_accuracy.shown_job, s.measure, s.map_mode);
        let same_source = self
            .source
            .as_ref()
            .is_some_and(|r| std::sync::Arc::ptr_eq(r, result));
        if self.key == Some(key) && same_source {
            return;
        }
        self.key = Some(key);
        self.source = Some(result.clone());
        let values = pose_values(result, s.measure, s.map_mode);
        let (lo, hi, cmap) = color_scale(&values, s.map_mode);
        self.points = result
            .sweep
            .poses
            .iter()
            .zip(&values)
            .map(|(p, &v)| {
                let t = ((v - lo) / (hi - lo)) as f32;
                PointInstance {
                    position_m: p.truth.position.as_vec3(),
                    color: if v.is_finite() {
                        cmap.sample(t)
                    } else {
                        Rgba::from(Color32::GRAY)
                    },
                    // Built on hover only (`point_hover_text`).
                    hover_text: String::new(),
                }
            })
            .collect();
        self.rings = match (&result.distortion, s.map_mode) {
            (Some(m), MapMode::Distortion) => m.flagged(),
            _ => Vec::new(),
        };
        self.legend = Some(ColorLegend {
            title: values_caption(result, s.measure, s.map_mode),
            min: lo as f32,
            max: hi as f32,
            colormap: cmap,
        });
    }
}

/// The tooltip of grid point `i` of the shown result: its pose, its three errors and the value
/// the map shows. Built only while the pointer rests on the point.
pub fn point_hover_text(accuracy: &AccuracyState, s: DisplaySettings, i: usize) -> Option<String> {
    let result = accuracy.shown.as_ref()?;
    let p = result.sweep.poses.get(i)?;
    let v = pose_value(result, s.measure, s.map_mode, i);
    let [x, y, z, phi, theta] = p.truth.to_mm_deg();
    let one_coil = if result.is_six_dof() {
        "one coil: "
    } else {
        ""
    };
    let metal = super::distortion_map::distortion_hover_line(result, i)
        .map_or(String::new(), |l| format!("\n{l}"));
    let six = result
        .sixdof
        .as_ref()
        .and_then(|m| m.hover_line(i))
        .map_or(String::new(), |l| format!("\n{l}"));
    Some(format!(
        "({x:.0}, {y:.0}, {z:.0}) mm, φ {phi:.1}°, θ {theta:.1}°\n{one_coil}position error {:.3} mm, axis error {:.3}°, |Δφ|+|Δθ| {:.3}°{}{six}\n{}: {}{metal}",
        p.errors.position_m * 1e3,
        p.errors.axis_rad.to_degrees(),
        p.errors.orientation_rad.to_degrees(),
        if p.solve.converged {
            ""
        } else {
            " (solve failed)"
        },
        values_caption(result, s.measure, s.map_mode),
        if v.is_finite() {
            format!("{v:.3} {}", s.measure.unit())
        } else {
            "—".into()
        },
    ))
}

/// The ghost coils and error arrows of the runs that hold a layout (calibration, optimisation):
/// shown while the run computes and while its tab is open. A run of an earlier layout than the
/// document's ([`super::run_state::RunState::is_stale_for`]) is drawn at
/// [`STALE_PATH_OPACITY`] and its arrows say so; a ghost that is the layout shown (the result
/// loaded) is not drawn over its coils.
fn run_overlays(app: &PanelContext<'_>) -> (Vec<CoilInstance>, Vec<Polyline>) {
    use super::plots::PlotTab;
    use super::run_events::ExperimentKind;
    let mut ghosts = Vec::new();
    let mut arrows = Vec::new();
    let current = &app.doc.layout;
    for (kind, tab) in [
        (ExperimentKind::Calibration, PlotTab::Calibration),
        (ExperimentKind::Optimisation, PlotTab::Optimisation),
    ] {
        let st = app.runs.get(kind);
        if !(st.is_running() || app.ui_state.plots.tab == tab) {
            continue;
        }
        let Some(ghost) = &st.ghost else { continue };
        let stale = st.is_stale_for(current);
        let faint = |c: Color32| {
            Rgba::from(if stale {
                c.gamma_multiply(STALE_PATH_OPACITY)
            } else {
                c
            })
        };
        let color = faint(GHOST_COLOR);
        let shown = (ghost != current).then_some(ghost.coils.as_slice());
        ghosts.extend(shown.unwrap_or_default().iter().map(|c| CoilInstance {
            centre_m: c.position.as_vec3(),
            axis: c.axis().as_vec3(),
            radius_m: c.radius_m as f32,
            height_m: c.height_m as f32,
            color,
            hover_text: String::new(),
        }));
        if let Some(target) = &st.target {
            for (k, (g, t)) in ghost.coils.iter().zip(&target.coils).enumerate() {
                let label = match (k, stale) {
                    (0, false) => format!("coil position error ×{ERROR_ARROW_GAIN:.0}"),
                    (0, true) => {
                        format!("coil position error ×{ERROR_ARROW_GAIN:.0} (earlier layout)")
                    }
                    _ => String::new(),
                };
                arrows.extend(error_arrow(
                    g.position,
                    t.position,
                    faint(ERROR_ARROW_COLOR),
                    label,
                ));
            }
        }
    }
    (ghosts, arrows)
}

/// An arrow from `from` towards `to`, magnified by [`ERROR_ARROW_GAIN`] and at most
/// [`ERROR_ARROW_MAX_M`] long, as polylines of `color` (shaft with one barb, the other barb);
/// none for a vanishing error.
pub fn error_arrow(
    from: glam::DVec3,
    to: glam::DVec3,
    color: Rgba,
    label: String,
) -> Vec<Polyline> {
    let err = to - from;
    let len = (err.length() * ERROR_ARROW_GAIN).min(ERROR_ARROW_MAX_M);
    if len < 1e-4 {
        return Vec::new();
    }
    let dir = err.normalize();
    let tip = from + dir * len;
    let side = dir.any_orthonormal_vector();
    let barb = 0.25 * len;
    let v = |p: glam::DVec3| p.as_vec3();
    vec![
        Polyline {
            points_m: vec![v(from), v(tip), v(tip - dir * barb + side * 0.5 * barb)],
            color,
            label,
        },
        Polyline {
            points_m: vec![v(tip), v(tip - dir * barb - side * 0.5 * barb)],
            color,
            label: String::new(),
        },
    ]
}

/// The scene of the current state (the grid points from `cache`).
pub fn scene_with(app: &PanelContext<'_>, cache: &PointCache) -> Scene {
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
    let k = &app.runs.kalman.kalman_points;
    if !k.is_empty() {
        // Traces of a run on the layout as it was before an edit are drawn faint and say so:
        // they are not those of the coils now in the view.
        let stale = app.runs.kalman.is_stale_for(layout);
        let names = if stale {
            [
                "true path (earlier layout)",
                "raw (earlier layout)",
                "filtered (earlier layout)",
                "smoothed (earlier layout)",
            ]
        } else {
            ["true path", "raw (solved)", "filtered", "smoothed"]
        };
        // The smoothed track exists once the run has finished (the smoother runs backwards
        // over every sample).
        let smoothed = app.runs.kalman.smoothed_track();
        for (j, name) in names.iter().enumerate() {
            let points_m: Vec<Vec3> = if j == 3 {
                smoothed
                    .iter()
                    .map(|(_, p, _)| p.position.as_vec3())
                    .collect()
            } else {
                k.iter()
                    .map(|p| match j {
                        0 => p.truth.position,
                        1 => p.raw.position,
                        _ => p.filtered.position,
                    })
                    .map(|v| v.as_vec3())
                    .collect()
            };
            if points_m.is_empty() {
                continue;
            }
            let color = if stale {
                PATH_COLORS[j].gamma_multiply(STALE_PATH_OPACITY)
            } else {
                PATH_COLORS[j]
            };
            paths.push(Polyline {
                points_m,
                color: Rgba::from(color),
                label: name.to_string(),
            });
        }
    }
    let (ghost_coils, arrows) = run_overlays(app);
    paths.extend(arrows);
    let mut scene = Scene {
        coils,
        volume_box_m,
        points: cache.points.clone(),
        paths,
        selected_coil: app.ui_state.selected_coil,
        legend: cache.legend.clone(),
        ghost_coils,
        distorters: super::distorter_panel::distorter_instances(layout),
        point_rings: cache.rings.clone(),
        coil_shapes: Vec::new(),
    };
    super::scene_models::add_model_geometry(app, &mut scene);
    scene
}

/// The scene of the current state, building the grid points afresh.
pub fn build_scene(app: &PanelContext<'_>) -> Scene {
    let mut cache = PointCache::default();
    cache.refresh(app);
    scene_with(app, &cache)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    const RED: Rgba = Rgba::RED;

    #[test]
    fn error_arrows_magnify_the_error_cap_its_length_and_vanish_at_zero() {
        // 0.5 mm error along +x: drawn 20 × 0.5 = 10 mm long, towards the target.
        let from = DVec3::new(0.1, 0.0, 0.0);
        let a = error_arrow(from, from + DVec3::new(0.0005, 0.0, 0.0), RED, "e".into());
        let tip = a[0].points_m[1];
        assert!((tip - Vec3::new(0.11, 0.0, 0.0)).length() < 1e-6, "{tip}");
        assert_eq!(a[0].label, "e");
        assert!(a.iter().all(|line| line.color == RED));
        // 50 mm error: capped at 60 mm, still pointing at the target.
        let b = error_arrow(DVec3::ZERO, DVec3::new(0.0, 0.05, 0.0), RED, String::new());
        let tip = b[0].points_m[1];
        assert!((tip - Vec3::new(0.0, ERROR_ARROW_MAX_M as f32, 0.0)).length() < 1e-6);
        // Converged: no arrow.
        assert!(error_arrow(from, from, RED, String::new()).is_empty());
    }
}
