//! Scripted runs of the real workbench window under the current display: the frame-time benchmark
//! (`emtsim bench --gui`) and the screenshot tool (`emtsim screenshot`).
//!
//! A [`Script`] sees the app before and after every frame and pushes the same [`AppCommand`]s the
//! widgets push, so the benchmark drags a coil exactly as a drag in the 3D view does (merged undo
//! step, one accuracy request per frame, coalesced by the worker). Scripted runs start from the
//! defaults and never touch the saved state.

use super::app::WorkbenchApp;
use super::commands::AppCommand;
use super::document::Document;
use super::frame_budget::{Baseline, ThreadCpu, Variant, is_b_frame};
use super::plots::PlotTab;
use super::view_panel::view_drag_key;
use super::worker::JobId;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What a script wants after a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScriptStep {
    /// Keep drawing.
    Continue,
    /// Close the window.
    Done,
}

/// A scripted session.
pub trait Script {
    /// Before the frame's UI: may push commands.
    fn before_frame(&mut self, app: &mut WorkbenchApp, ctx: &egui::Context);
    /// After the frame's UI.
    fn after_frame(&mut self, app: &mut WorkbenchApp, ctx: &egui::Context) -> ScriptStep;
    /// eframe's CPU time of the previous frame (UI, tessellation and painting, without the wait
    /// for presentation), seconds.
    fn previous_frame_cpu(&mut self, _seconds: f32) {}
    /// Whether this frame draws the app (false: an empty window, to measure the floor).
    fn draws_app(&self) -> bool {
        true
    }
}

/// Runs `script` in a real window until it says done; returns the script and a description of the
/// graphics adapter.
pub fn run_script<S: Script + 'static>(script: S, title: &str) -> anyhow::Result<(S, String)> {
    let out: Arc<Mutex<Option<S>>> = Arc::new(Mutex::new(None));
    let adapter = Arc::new(Mutex::new(String::from("unknown")));
    let mut options = super::native_options();
    options.viewport = options
        .viewport
        .with_title(title)
        .with_inner_size([1560.0, 960.0]);
    options.persist_window = false;
    options.run_and_return = true;
    // No vsync: the benchmark measures how long a frame takes, not the display's refresh.
    options.wgpu_options.surface.present_mode = eframe::wgpu::PresentMode::AutoNoVsync;
    let slot = ScriptSlot {
        script: Some(script),
        out: out.clone(),
    };
    let adapter_c = adapter.clone();
    eframe::run_native(
        title,
        options,
        Box::new(move |cc| {
            if let Some(rs) = &cc.wgpu_render_state {
                let info = rs.adapter.get_info();
                if let Ok(mut a) = adapter_c.lock() {
                    *a = format!(
                        "{} ({:?}, driver {} {})",
                        info.name, info.backend, info.driver, info.driver_info
                    );
                }
            }
            let app =
                WorkbenchApp::with_document(Document::default(), cc.wgpu_render_state.as_ref());
            Ok(Box::new(SlotApp {
                app,
                slot,
                closing: false,
            }))
        }),
    )
    .map_err(|e| anyhow::anyhow!("the window could not open: {e}"))?;
    let script = out
        .lock()
        .ok()
        .and_then(|mut g| g.take())
        .ok_or_else(|| anyhow::anyhow!("the window closed before the script finished"))?;
    let adapter = adapter.lock().map(|a| a.clone()).unwrap_or_default();
    Ok((script, adapter))
}

struct ScriptSlot<S> {
    script: Option<S>,
    out: Arc<Mutex<Option<S>>>,
}

struct SlotApp<S: Script> {
    app: WorkbenchApp,
    slot: ScriptSlot<S>,
    closing: bool,
}

impl<S: Script> eframe::App for SlotApp<S> {
    fn clear_color(&self, _visuals: &egui::Visuals) -> [f32; 4] {
        super::theme::clear_color()
    }

    /// A script drives the app by commands alone: the display's pointer, wherever it rests (the
    /// screen's centre under a fresh Xvfb, over the 3D view), would hover a grid point, put its
    /// tooltip into the screenshots and its text into the benchmark's frames.
    fn raw_input_hook(&mut self, _ctx: &egui::Context, raw_input: &mut egui::RawInput) {
        if self.slot.script.is_some() {
            raw_input.events.retain(|e| !is_pointer_event(e));
        }
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        let cpu = frame.info().cpu_usage;
        let Some(script) = self.slot.script.as_mut() else {
            self.app.workbench_ui(ui);
            return;
        };
        if !self.closing {
            if let Some(c) = cpu {
                script.previous_frame_cpu(c);
            }
            script.before_frame(&mut self.app, &ctx);
        }
        if self.closing || script.draws_app() {
            self.app.workbench_ui(ui);
        }
        if !self.closing && script.after_frame(&mut self.app, &ctx) == ScriptStep::Done {
            self.closing = true;
            if let (Some(s), Ok(mut g)) = (self.slot.script.take(), self.slot.out.lock()) {
                *g = Some(s);
            }
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        ctx.request_repaint();
    }
}

/// Whether `e` comes from the pointer (motion, buttons, the wheel).
fn is_pointer_event(e: &egui::Event) -> bool {
    matches!(
        e,
        egui::Event::PointerMoved(_)
            | egui::Event::MouseMoved(_)
            | egui::Event::PointerButton { .. }
            | egui::Event::PointerGone
            | egui::Event::MouseWheel { .. }
            | egui::Event::Touch { .. }
    )
}

/// Median and 95th percentile of a sample (nearest rank), and its maximum.
pub fn median_p95_max(v: &[f64]) -> (f64, f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let at = |q: f64| s[((s.len() as f64 - 1.0) * q).round() as usize];
    (at(0.5), at(0.95), s[s.len() - 1])
}

/// The frame-time benchmark: waits for the first result, then drags coil 1 around a circle for
/// `drag_frames` frames (one edit per frame, as a mouse drag in the 3D view sends), then waits for
/// the last edit's result.
pub struct DragBench {
    /// Frames of dragging.
    pub drag_frames: usize,
    phase: Phase,
    frame_start: Option<Instant>,
    last_frame_start: Option<Instant>,
    /// Interval between consecutive frame starts while dragging, seconds.
    pub frame_intervals_s: Vec<f64>,
    /// CPU time of the app's UI function while dragging, seconds.
    pub ui_times_s: Vec<f64>,
    /// eframe's CPU time per frame while dragging (UI, tessellation, painting), seconds.
    pub frame_cpu_s: Vec<f64>,
    /// Time from each edit to the first frame that shows its (or a newer) result, seconds.
    pub latencies_s: Vec<f64>,
    /// Wall time of the sweeps on the worker, seconds.
    pub sweep_times_s: Vec<f64>,
    pending: Vec<(JobId, Instant)>,
    seen_job: JobId,
    started: Instant,
    dragged: usize,
    origin: glam::DVec3,
    /// Set when the first result never came.
    pub timed_out: bool,
    /// The plots tab shown while dragging (the app's default when `None`).
    tab: Option<PlotTab>,
    /// The A/B comparison: the variant switched on in the B blocks
    /// ([`super::frame_budget`]), and the settings of the A frames.
    compare: Option<(Variant, Option<Baseline>)>,
    /// Per entry of `frame_intervals_s`: whether its frame was a B frame.
    pub interval_is_b: Vec<bool>,
    /// Per entry of `frame_cpu_s`: whether its frame was a B frame.
    pub cpu_is_b: Vec<bool>,
    /// CPU time of the process's threads during the A and the B frames ([`ThreadCpu`]).
    pub thread_cpu: [ThreadCpu; 2],
    last_thread_cpu: Option<ThreadCpu>,
    last_b: bool,
    census: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Warmup,
    Drag,
    Drain,
}

impl DragBench {
    /// A benchmark of `drag_frames` frames of dragging.
    pub fn new(drag_frames: usize) -> Self {
        Self {
            drag_frames,
            phase: Phase::Warmup,
            frame_start: None,
            last_frame_start: None,
            frame_intervals_s: Vec::new(),
            ui_times_s: Vec::new(),
            frame_cpu_s: Vec::new(),
            latencies_s: Vec::new(),
            sweep_times_s: Vec::new(),
            pending: Vec::new(),
            seen_job: 0,
            started: Instant::now(),
            dragged: 0,
            origin: glam::DVec3::ZERO,
            timed_out: false,
            tab: None,
            compare: None,
            interval_is_b: Vec::new(),
            cpu_is_b: Vec::new(),
            thread_cpu: [ThreadCpu::default(); 2],
            last_thread_cpu: None,
            last_b: false,
            census: false,
        }
    }

    /// Alternates blocks of frames with `variant` off (A) and on (B).
    pub fn comparing(mut self, variant: Variant) -> Self {
        self.compare = Some((variant, None));
        self
    }

    /// Prints what egui hands the rasteriser per panel at drag frame 50
    /// ([`super::frame_budget::census`]).
    pub fn with_census(mut self) -> Self {
        self.census = true;
        self
    }

    /// The compared variant.
    pub fn variant(&self) -> Option<Variant> {
        self.compare.map(|(v, _)| v)
    }

    /// Shows `tab` in the plots panel during the benchmark.
    pub fn with_tab(mut self, tab: PlotTab) -> Self {
        self.tab = Some(tab);
        self
    }

    fn collect_results(&mut self, app: &WorkbenchApp) {
        let shown = app.accuracy.shown_job;
        if shown > self.seen_job {
            self.seen_job = shown;
            if let Some(r) = &app.accuracy.shown
                && self.phase != Phase::Warmup
            {
                self.sweep_times_s.push(r.elapsed_s);
            }
        }
        let now = Instant::now();
        self.pending.retain(|&(job, t)| {
            if job <= shown {
                self.latencies_s.push((now - t).as_secs_f64());
                false
            } else {
                true
            }
        });
    }
}

impl Script for DragBench {
    fn draws_app(&self) -> bool {
        !(self.last_b && self.variant() == Some(Variant::Blank))
    }

    fn previous_frame_cpu(&mut self, seconds: f32) {
        if self.phase == Phase::Drag && self.dragged > 0 {
            self.frame_cpu_s.push(seconds as f64);
            self.cpu_is_b.push(self.last_b);
        }
    }

    fn before_frame(&mut self, app: &mut WorkbenchApp, ctx: &egui::Context) {
        let now = Instant::now();
        if self.phase == Phase::Warmup
            && let Some(tab) = self.tab.take()
        {
            app.push(AppCommand::ShowTab(tab));
        }
        if self.phase == Phase::Drag {
            if let Some(last) = self.last_frame_start {
                self.frame_intervals_s.push((now - last).as_secs_f64());
                self.interval_is_b.push(self.last_b);
            }
            let cpu = ThreadCpu::sample();
            if let Some(prev) = &self.last_thread_cpu {
                self.thread_cpu[usize::from(self.last_b)].add(&cpu.since(prev));
            }
            self.last_thread_cpu = Some(cpu);
            if let Some((variant, base)) = &mut self.compare {
                let base = *base.get_or_insert_with(|| Baseline::of(app, ctx));
                let b = is_b_frame(self.dragged);
                variant.apply(app, ctx, b, &base);
                self.last_b = b;
            }
            let k = self.dragged as f64;
            let angle = k / 60.0 * std::f64::consts::TAU;
            // Coil 1 circles its place with a 60 mm radius: one turn a second at 60 frames/s.
            let centre = self.origin
                + glam::DVec3::new(0.060 * angle.cos() - 0.060, 0.060 * angle.sin(), 0.0);
            if let Some(c) = app.doc.layout.coils.first() {
                let mut c = c.clone();
                c.position = centre;
                app.push(AppCommand::BeginViewDrag(view_drag_key(0)));
                app.push(AppCommand::EditCoil {
                    index: 0,
                    coil: c,
                    merge: Some(view_drag_key(0)),
                });
            }
            self.dragged += 1;
        }
        self.last_frame_start = Some(now);
        self.frame_start = Some(now);
    }

    fn after_frame(&mut self, app: &mut WorkbenchApp, ctx: &egui::Context) -> ScriptStep {
        let now = Instant::now();
        if self.last_b
            && let Some(v) = self.variant()
        {
            v.strip(ctx, app.view.last_rect());
        }
        if self.census && self.phase == Phase::Drag && self.dragged == 50 {
            for (name, shapes, tris, area) in super::frame_budget::census(ctx, app.view.last_rect())
            {
                println!(
                    "census {name}: {shapes} shapes, {tris} triangles, {area:.0} px² of triangles"
                );
            }
        }
        if self.phase == Phase::Drag {
            if let Some(t) = self.frame_start {
                self.ui_times_s.push((now - t).as_secs_f64());
            }
            if let Some(job) = app.accuracy.requested
                && self.pending.last().is_none_or(|&(j, _)| j < job)
            {
                self.pending.push((job, self.frame_start.unwrap_or(now)));
            }
        }
        self.collect_results(app);
        match self.phase {
            Phase::Warmup => {
                if app.accuracy.shown.is_some() && app.ui_state.frames > 30 {
                    self.phase = Phase::Drag;
                    self.origin = app
                        .doc
                        .layout
                        .coils
                        .first()
                        .map(|c| c.position)
                        .unwrap_or_default();
                    self.last_frame_start = None;
                } else if self.started.elapsed() > Duration::from_secs(60) {
                    self.timed_out = true;
                    return ScriptStep::Done;
                }
            }
            Phase::Drag => {
                if self.dragged >= self.drag_frames {
                    if let Some((variant, Some(base))) = self.compare {
                        variant.apply(app, ctx, false, &base);
                    }
                    app.push(AppCommand::EndEdit);
                    self.phase = Phase::Drain;
                    self.started = Instant::now();
                }
            }
            Phase::Drain => {
                if self.pending.is_empty() || self.started.elapsed() > Duration::from_secs(10) {
                    return ScriptStep::Done;
                }
            }
        }
        ScriptStep::Continue
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_p95_max_of_1_to_100() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let (m, p, x) = median_p95_max(&v);
        assert_eq!((m, p, x), (51.0, 95.0, 100.0));
    }
}
