//! Side-by-side measurements of the frame budget (`emtsim bench --gui --gui-compare NAME`): one
//! window, one run, and the frames alternate in blocks of [`BLOCK_FRAMES`] between the
//! workbench as it is (A) and with one drawing setting switched (B), so that the load of a shared
//! machine weighs on both alike. Each [`Variant`] names one thing a frame spends its
//! rasterisation time on; its figures say what it costs (or what switching it buys).

use super::app::WorkbenchApp;
use super::plots::PlotGrid;

/// Frames per block of the A/B alternation.
pub const BLOCK_FRAMES: usize = 20;

/// What the B frames switch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// egui's anti-aliasing feathering off (every shape edge tessellated without the 1-pixel
    /// translucent fringe: fewer triangles, no blended fringe pixels).
    NoFeathering,
    /// The 3D view's ground grid (translucent lines, 50 mm squares) hidden.
    NoGroundGrid,
    /// The 3D view's grid points hidden (the map).
    NoMap,
    /// The 3D view's coil numbers and axis labels hidden (text over the view).
    NoViewText,
    /// The 3D view's coils and points drawn without blending (they are opaque; the blend reads
    /// the destination for nothing).
    OpaqueView,
    /// No text anywhere (every text shape dropped before tessellation).
    NoText,
    /// Widgets at rest (the layout table's number fields, buttons) without their background
    /// fill: what the many small widget rectangles cost.
    NoWidgetFill,
    /// The layout panel (left of the 3D view) not painted (its shapes dropped).
    NoLayoutPanel,
    /// The plots panel (right of the 3D view) not painted.
    NoPlotsPanel,
    /// The 3D view and its overlays not painted.
    NoView,
    /// Meshes with a texture of their own (the slice's map image) not painted: what sampling
    /// an image costs beside the font atlas's shapes.
    NoImages,
    /// The plots with egui_plot's default grid (lines down to 8 px apart) instead of the
    /// workbench's coarse one: what the coarse grid buys.
    FinePlotGrid,
    /// The plots without grid lines.
    NoPlotGrid,
    /// Nothing drawn at all (an empty window cleared to the panel colour): the floor of a frame
    /// (clear, present, egui's pass).
    Blank,
}

impl Variant {
    /// Every variant, in the order `emtsim bench --gui-compare`'s help lists them.
    pub const ALL: [Variant; 14] = [
        Variant::NoFeathering,
        Variant::NoGroundGrid,
        Variant::NoMap,
        Variant::NoViewText,
        Variant::OpaqueView,
        Variant::NoText,
        Variant::NoWidgetFill,
        Variant::NoLayoutPanel,
        Variant::NoPlotsPanel,
        Variant::NoView,
        Variant::NoImages,
        Variant::FinePlotGrid,
        Variant::NoPlotGrid,
        Variant::Blank,
    ];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Variant::NoFeathering => "no-feathering",
            Variant::NoGroundGrid => "no-ground-grid",
            Variant::NoMap => "no-map",
            Variant::NoViewText => "no-view-text",
            Variant::OpaqueView => "opaque-view",
            Variant::NoText => "no-text",
            Variant::NoWidgetFill => "no-widget-fill",
            Variant::NoLayoutPanel => "no-layout-panel",
            Variant::NoPlotsPanel => "no-plots-panel",
            Variant::NoView => "no-view",
            Variant::NoImages => "no-images",
            Variant::FinePlotGrid => "fine-plot-grid",
            Variant::NoPlotGrid => "no-plot-grid",
            Variant::Blank => "blank",
        }
    }

    /// The variant called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.name() == name)
    }

    /// Switches the variant on (`on`) or back to the workbench's setting.
    pub fn apply(self, app: &mut WorkbenchApp, ctx: &egui::Context, on: bool, base: &Baseline) {
        match self {
            Variant::NoFeathering => {
                ctx.tessellation_options_mut(|o| o.feathering = !on && base.feathering)
            }
            Variant::NoGroundGrid => {
                app.view.options.show_ground_grid = !on && base.ground_grid;
            }
            Variant::NoMap => {
                app.view.options.point_radius_m = if on { 0.0 } else { base.point_radius_m };
            }
            Variant::NoViewText => {
                app.view.options.show_coil_numbers = !on && base.coil_numbers;
                app.view.options.show_axes = !on && base.axes;
            }
            Variant::OpaqueView => {
                super::view3d::renderer::set_opaque_pipelines(on || base.opaque);
            }
            Variant::NoWidgetFill => ctx.all_styles_mut(|s| {
                s.visuals.widgets.inactive.weak_bg_fill = if on {
                    egui::Color32::TRANSPARENT
                } else {
                    base.widget_fill
                };
            }),
            Variant::FinePlotGrid | Variant::NoPlotGrid => {
                app.ui_state.plots.grid = match (on, self) {
                    (false, _) => base.plot_grid,
                    (true, Variant::FinePlotGrid) => PlotGrid::Fine,
                    (true, _) => PlotGrid::Off,
                };
            }
            // The driver skips the app's UI on the B frames, or drops shapes after it
            // ([`Variant::strip`]).
            Variant::Blank
            | Variant::NoText
            | Variant::NoLayoutPanel
            | Variant::NoPlotsPanel
            | Variant::NoView
            | Variant::NoImages => {}
        }
    }
}

impl Variant {
    /// After a B frame's UI: drops the shapes this variant leaves out (text, or everything
    /// whose bounding box is centred in one panel), before eframe tessellates them. The 3D
    /// view's rectangle `view` splits the window into the three panels.
    pub fn strip(self, ctx: &egui::Context, view: Option<egui::Rect>) {
        use egui::Shape;
        let Some(view) = view else { return };
        let drop_region = |r: egui::Rect| -> bool {
            let x = r.center().x;
            match self {
                Variant::NoLayoutPanel => x < view.left(),
                Variant::NoPlotsPanel => x > view.right(),
                Variant::NoView => view.contains(r.center()),
                _ => false,
            }
        };
        let drop = |s: &Shape| -> bool {
            match self {
                Variant::NoText => matches!(s, Shape::Text(_)),
                Variant::NoImages => {
                    matches!(s, Shape::Mesh(m) if m.texture_id != egui::TextureId::default())
                }
                Variant::NoLayoutPanel | Variant::NoPlotsPanel | Variant::NoView => {
                    drop_region(s.visual_bounding_rect())
                }
                _ => false,
            }
        };
        if !matches!(
            self,
            Variant::NoText
                | Variant::NoLayoutPanel
                | Variant::NoPlotsPanel
                | Variant::NoView
                | Variant::NoImages
        ) {
            return;
        }
        let layers: Vec<egui::LayerId> = ctx.memory(|m| m.layer_ids().collect());
        ctx.graphics_mut(|g| {
            for id in layers {
                let Some(list) = g.get_mut(id) else { continue };
                for i in 0..list.next_idx().0 {
                    list.mutate_shape(egui::layers::ShapeIdx(i), |c| {
                        if let Shape::Vec(v) = &mut c.shape {
                            v.retain(|s| !drop(s));
                        } else if drop(&c.shape) {
                            c.shape = Shape::Noop;
                        }
                    });
                }
            }
        });
    }
}

/// The workbench's own settings, restored on the A frames.
#[derive(Clone, Copy, Debug)]
pub struct Baseline {
    feathering: bool,
    ground_grid: bool,
    point_radius_m: f32,
    coil_numbers: bool,
    axes: bool,
    opaque: bool,
    widget_fill: egui::Color32,
    plot_grid: PlotGrid,
}

impl Baseline {
    /// The settings of `app` and `ctx` now.
    pub fn of(app: &WorkbenchApp, ctx: &egui::Context) -> Self {
        let o = &app.view.options;
        Self {
            feathering: ctx.tessellation_options(|t| t.feathering),
            ground_grid: o.show_ground_grid,
            point_radius_m: o.point_radius_m,
            coil_numbers: o.show_coil_numbers,
            axes: o.show_axes,
            opaque: super::view3d::renderer::opaque_pipelines(),
            widget_fill: ctx
                .style_of(ctx.theme())
                .visuals
                .widgets
                .inactive
                .weak_bg_fill,
            plot_grid: app.ui_state.plots.grid,
        }
    }
}

/// Whether drag frame `k` (0-based) is a B frame: odd blocks of [`BLOCK_FRAMES`].
pub fn is_b_frame(k: usize) -> bool {
    (k / BLOCK_FRAMES) % 2 == 1
}

/// The groups of threads whose CPU time [`ThreadCpu`] sums.
pub const THREAD_GROUPS: [&str; 4] = [
    "UI thread",
    "rasteriser (llvmpipe)",
    "emtsim workers",
    "other",
];

/// CPU time per thread group of this process, nanoseconds, from Linux's
/// `/proc/self/task/*/schedstat` (time on a CPU, independent of how loaded the machine is):
/// `[UI thread, llvmpipe's rasteriser threads, the emtsim worker threads, others]`. Zero where
/// `/proc` cannot be read.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ThreadCpu(pub [u64; 4]);

impl ThreadCpu {
    /// The times now.
    pub fn sample() -> Self {
        let mut out = [0_u64; 4];
        let pid = std::process::id().to_string();
        let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
            return Self(out);
        };
        for t in tasks.flatten() {
            let dir = t.path();
            let (Ok(comm), Ok(stat)) = (
                std::fs::read_to_string(dir.join("comm")),
                std::fs::read_to_string(dir.join("schedstat")),
            ) else {
                continue;
            };
            let Some(ns) = stat
                .split_whitespace()
                .next()
                .and_then(|v| v.parse::<u64>().ok())
            else {
                continue;
            };
            let comm = comm.trim();
            let group = if t.file_name().to_str() == Some(pid.as_str()) {
                0
            } else if comm.starts_with("llvmpipe") || comm.starts_with("lp") {
                1
            } else if comm.starts_with("emtsim-") {
                2
            } else {
                3
            };
            out[group] += ns;
        }
        Self(out)
    }

    /// `self − earlier`, per group (threads that ended are lost, so never below zero).
    pub fn since(&self, earlier: &ThreadCpu) -> ThreadCpu {
        let mut d = [0; 4];
        for (i, v) in d.iter_mut().enumerate() {
            *v = self.0[i].saturating_sub(earlier.0[i]);
        }
        ThreadCpu(d)
    }

    /// Adds `other`.
    pub fn add(&mut self, other: &ThreadCpu) {
        for i in 0..4 {
            self.0[i] += other.0[i];
        }
    }
}

/// What egui hands the rasteriser in one frame, per panel (layout, view, plots, elsewhere):
/// shapes, triangles after tessellation, and the triangles' summed area in pixels (overdraw,
/// before clipping), the layout and plots panels' shapes by kind, and the whole frame in paint
/// order (its draw calls are those the renderer issues). Printed by `emtsim bench --gui
/// --census`.
pub fn census(ctx: &egui::Context, view: Option<egui::Rect>) -> Vec<(String, usize, usize, f64)> {
    let Some(view) = view else {
        return Vec::new();
    };
    let ppp = ctx.pixels_per_point();
    let layers: Vec<egui::LayerId> = ctx.memory(|m| m.layer_ids().collect());
    let mut regions: Vec<(String, Vec<egui::epaint::ClippedShape>)> = [
        "layout panel",
        "3D view",
        "plots panel",
        "menu, status, popups",
    ]
    .iter()
    .map(|n| (n.to_string(), Vec::new()))
    .collect();
    let mut extra: Vec<(usize, &str, egui::epaint::ClippedShape)> = Vec::new();
    // Every shape in paint order: its tessellation is the frame's own draw calls.
    let mut whole: Vec<egui::epaint::ClippedShape> = Vec::new();
    ctx.graphics(|g| {
        for id in &layers {
            let Some(list) = g.get(*id) else { continue };
            for c in list.all_entries() {
                whole.push(c.clone());
                let r = c.shape.visual_bounding_rect();
                let p = r.center();
                let k = if !(view.top()..=view.bottom()).contains(&p.y) {
                    3
                } else if p.x < view.left() {
                    0
                } else if p.x > view.right() {
                    2
                } else {
                    1
                };
                regions[k].1.push(c.clone());
                if k == 0 || k == 2 {
                    let kind = match &c.shape {
                        egui::Shape::Text(_) => "text",
                        egui::Shape::Rect(r) if r.stroke.width > 0.0 => "rect+stroke",
                        egui::Shape::Rect(_) => "rect",
                        egui::Shape::LineSegment { .. } => "line",
                        egui::Shape::Path(_) => "path",
                        egui::Shape::Circle(_) => "circle",
                        egui::Shape::Mesh(_) => "mesh",
                        egui::Shape::Vec(_) => "vec",
                        egui::Shape::Noop => "noop",
                        _ => "other",
                    };
                    extra.push((k, kind, c.clone()));
                }
            }
        }
    });
    let mut kinds: std::collections::BTreeMap<(usize, &str), Vec<egui::epaint::ClippedShape>> =
        Default::default();
    for (region, kind, c) in extra {
        kinds.entry((region, kind)).or_default().push(c);
    }
    for ((region, kind), v) in kinds {
        let name = format!("{}, {kind}", regions[region].0);
        regions.push((name, v));
    }
    regions.push(("whole frame, in paint order".to_string(), whole));
    regions
        .into_iter()
        .map(|(name, shapes)| {
            let n = shapes.len();
            let prims = ctx.tessellate(shapes, ppp);
            let draws = prims.len();
            let (mut tris, mut area) = (0_usize, 0.0_f64);
            for p in prims {
                if let egui::epaint::Primitive::Mesh(m) = p.primitive {
                    for t in m.indices.chunks_exact(3) {
                        let [a, b, c] = [t[0], t[1], t[2]].map(|i| m.vertices[i as usize].pos);
                        let cross = (b - a).x * (c - a).y - (b - a).y * (c - a).x;
                        area += 0.5 * f64::from(cross.abs()) * f64::from(ppp * ppp);
                        tris += 1;
                    }
                }
            }
            (format!("{name} ({draws} draw calls)"), n, tris, area)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_alternate_and_names_round_trip() {
        let b: Vec<bool> = (0..4 * BLOCK_FRAMES).map(is_b_frame).collect();
        assert_eq!(b.iter().filter(|&&x| x).count(), 2 * BLOCK_FRAMES);
        assert!(!b[0] && !b[BLOCK_FRAMES - 1] && b[BLOCK_FRAMES] && !b[2 * BLOCK_FRAMES]);
        for v in Variant::ALL {
            assert_eq!(Variant::from_name(v.name()), Some(v));
        }
        assert_eq!(Variant::from_name("nothing"), None);
    }

    #[test]
    fn no_images_drops_the_textured_mesh_and_keeps_the_font_atlas_shapes() {
        let ctx = egui::Context::default();
        let mut kept = (0, 0);
        let mut out = ctx.run_ui(Default::default(), |ui| {
            let rect = egui::Rect::from_min_size(egui::pos2(10.0, 10.0), egui::vec2(50.0, 50.0));
            let mut image = egui::Mesh::with_texture(egui::TextureId::User(7));
            image.add_rect_with_uv(rect, rect, egui::Color32::WHITE);
            let mut cells = egui::Mesh::default();
            cells.add_colored_rect(rect, egui::Color32::RED);
            ui.painter().add(image);
            ui.painter().add(cells);
            let count = |ctx: &egui::Context| {
                let layers: Vec<egui::LayerId> = ctx.memory(|m| m.layer_ids().collect());
                let mut n = (0, 0);
                ctx.graphics(|g| {
                    for id in layers {
                        let Some(list) = g.get(id) else { continue };
                        for c in list.all_entries() {
                            if let egui::Shape::Mesh(m) = &c.shape {
                                if m.texture_id == egui::TextureId::default() {
                                    n.0 += 1;
                                } else {
                                    n.1 += 1;
                                }
                            }
                        }
                    }
                });
                n
            };
            assert_eq!(count(ui.ctx()), (1, 1));
            Variant::NoImages.strip(ui.ctx(), Some(egui::Rect::EVERYTHING));
            kept = count(ui.ctx());
        });
        // The font atlas's first upload: not rendered here.
        out.textures_delta.clear();
        assert_eq!(kept, (1, 0));
    }

    /// Busy work on this thread (a test thread, so "other") shows in the process's CPU time.
    /// Waits for 30 ms of CPU (within 20 s) rather than spinning for 30 ms of wall time: on a
    /// machine loaded by the other tests, the process had 9 ms of CPU in those 30 ms, and the
    /// test failed on the scheduler, not on the counter.
    #[test]
    fn the_ui_threads_cpu_time_grows_by_the_work_it_does() {
        let a = ThreadCpu::sample();
        if a.0.iter().sum::<u64>() == 0 {
            return; // No per-thread CPU clock on this platform.
        }
        let t = std::time::Instant::now();
        let mut x = 0_u64;
        let mut d = ThreadCpu::sample().since(&a);
        while d.0.iter().sum::<u64>() < 30_000_000
            && t.elapsed() < std::time::Duration::from_secs(20)
        {
            for _ in 0..100_000 {
                x = std::hint::black_box(x.wrapping_add(1));
            }
            d = ThreadCpu::sample().since(&a);
        }
        assert!(
            d.0.iter().sum::<u64>() >= 30_000_000,
            "{d:?} after {:?}",
            t.elapsed()
        );
    }
}
