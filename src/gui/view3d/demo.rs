//! A demo [`Scene`] built from a core layout, for the `view3d_demo` binary and the rendering
//! snapshot tests. The app builds its own scenes; this only shows how the pieces fit.

use glam::Vec3;

use super::{CoilInstance, ColorLegend, Colormap, PointInstance, Polyline, Scene};
use crate::sim::{Layout, Pose};

/// The coils of `layout`, the paper's volume of interest, the test grid `poses` coloured by
/// `values` (one per pose; e.g. position error in mm) on `0..=max_value`, and docs/MODEL.md's
/// Kalman trajectory as a path.
pub fn demo_scene(
    layout: &Layout,
    poses: &[Pose],
    values: &[f64],
    title: &str,
    selected_coil: Option<usize>,
) -> Scene {
    let coil_color = egui::Rgba::from_srgba_unmultiplied(184, 115, 51, 255); // copper
    let coils = layout
        .coils
        .iter()
        .enumerate()
        .map(|(i, c)| CoilInstance {
            centre_m: c.position.as_vec3(),
            axis: c.axis().as_vec3(),
            radius_m: c.radius_m as f32,
            height_m: c.height_m as f32,
            color: coil_color,
            hover_text: format!(
                "coil {}\nx, y, z = {:.1}, {:.1}, {:.1} mm\nφ = {:.1}°, θ = {:.1}°",
                i + 1,
                c.position.x * 1e3,
                c.position.y * 1e3,
                c.position.z * 1e3,
                c.phi.to_degrees(),
                c.theta.to_degrees()
            ),
        })
        .collect();
    let max_value = {
        let mut v: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        v.get(((v.len() as f64) * 0.95) as usize)
            .copied()
            .unwrap_or(1.0)
            .max(1e-9)
    };
    let colormap = Colormap::Viridis;
    let points = poses
        .iter()
        .zip(values)
        .map(|(p, &v)| PointInstance {
            position_m: p.position.as_vec3(),
            color: colormap.sample_value(v as f32, 0.0, max_value as f32),
            hover_text: format!(
                "x, y, z = {:.0}, {:.0}, {:.0} mm\n{title}: {v:.3}",
                p.position.x * 1e3,
                p.position.y * 1e3,
                p.position.z * 1e3
            ),
        })
        .collect();
    // The paper's Kalman run (docs/MODEL.md): from (0, 0, 350) mm at (1, 2, 3) mm/s for 100 s.
    let truth: Vec<Vec3> = (0..=100)
        .map(|k| Vec3::new(0.001, 0.002, 0.003) * k as f32 + Vec3::new(0.0, 0.0, 0.35))
        .collect();
    let wobble: Vec<Vec3> = truth
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let k = k as f32;
            *p + 0.004 * Vec3::new((k * 1.7).sin(), (k * 2.3).cos(), (k * 0.9).sin())
        })
        .collect();
    Scene {
        coils,
        volume_box_m: Some((Vec3::new(-0.25, -0.25, 0.05), Vec3::new(0.25, 0.25, 0.55))),
        points,
        paths: vec![
            Polyline {
                points_m: truth,
                color: egui::Rgba::from_rgb(1.0, 1.0, 1.0),
                label: "true path".into(),
            },
            Polyline {
                points_m: wobble,
                color: egui::Rgba::from_rgb(1.0, 0.25, 0.2),
                label: "raw (demo wobble)".into(),
            },
        ],
        selected_coil,
        legend: Some(ColorLegend {
            title: title.to_owned(),
            min: 0.0,
            max: max_value as f32,
            colormap,
        }),
        ghost_coils: Vec::new(),
        coil_shapes: Vec::new(),
    }
}
