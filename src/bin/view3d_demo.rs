//! `view3d_demo`: the workbench's 3D view alone, on preset (b) with its Monte-Carlo position
//! error map, for looking at the view and timing it.
//!
//! ```text
//! cargo run --bin view3d_demo                      # interactive
//! cargo run --release --bin view3d_demo -- --bench-frames 300
//! ```
//! `--bench-frames N` moves coil 1 on a circle every frame (as a drag would, through the same
//! scene rebuild) with continuous repainting, prints the frame-interval statistics after N
//! frames and exits. For finding where a frame's time goes: `--empty` draws an empty scene,
//! `--blank 1` no view at all (an unfilled panel), `--blank 2` a filled panel instead of the view;
//! `--no-vsync` presents without waiting for the display; `--msaa N` sets the sample count.

use std::time::Instant;

use emtsim::gui::view3d::{self, Scene, View3d, ViewEvent};
use emtsim::sim::{AccuracySweep, Layout, NoiseModel, TestVolume, presets};

struct Demo {
    view: View3d,
    layout: Layout,
    volume: TestVolume,
    values_mm: Vec<f64>,
    selected: Option<usize>,
    scene: Scene,
    bench: Option<Bench>,
    log: Vec<String>,
    /// `--empty`: show an empty scene (to time the window without the 3D content).
    empty: bool,
    /// `--blank N`: no 3D view at all: 1 = nothing, 2 = a filled central panel (timing floor).
    blank: u8,
}

struct Bench {
    frames: usize,
    intervals_ms: Vec<f64>,
    ui_ms: Vec<f64>,
    last: Option<Instant>,
    start_position: glam::DVec3,
    reported: bool,
}

impl Demo {
    fn sweep(&mut self) {
        let t = Instant::now();
        match AccuracySweep::new(
            &self.layout,
            self.volume.clone(),
            NoiseModel::Dbw(-100.0),
            1,
        )
        .and_then(|s| s.run())
        {
            Ok(r) => {
                self.values_mm = r.poses.iter().map(|p| p.errors.position_m * 1e3).collect();
                self.log.push(format!(
                    "sweep: mean position error {:.3} mm ({:.0} ms)",
                    r.summary.position_mm.mean,
                    t.elapsed().as_secs_f64() * 1e3
                ));
            }
            Err(e) => self.log.push(format!("sweep failed: {e}")),
        }
    }

    fn rebuild(&mut self) {
        let poses: Vec<_> = self.volume.poses.clone();
        self.scene = view3d::demo::demo_scene(
            &self.layout,
            &poses,
            &self.values_mm,
            "position error (mm)",
            self.selected,
        );
    }

    fn apply(&mut self, events: Vec<ViewEvent>) {
        let mut finished = false;
        for e in events {
            match e {
                ViewEvent::SelectCoil(i) => self.selected = i,
                ViewEvent::MoveCoil { index, centre_m } => {
                    self.layout.coils[index].position = centre_m;
                }
                ViewEvent::RotateCoil {
                    index,
                    phi_rad,
                    theta_rad,
                } => {
                    let c = &mut self.layout.coils[index];
                    let (p, t) = emtsim::sim::direction::closest_equivalent(
                        phi_rad, theta_rad, c.phi, c.theta,
                    );
                    c.phi = p;
                    c.theta = t;
                }
                ViewEvent::DragFinished { .. } => finished = true,
                // The demo has no distorters.
                ViewEvent::MoveDistorter { .. } | ViewEvent::DistorterDragFinished { .. } => {}
            }
            self.log.push(format!("{e:?}"));
        }
        if finished {
            self.sweep();
        }
        if self.log.len() > 8 {
            let n = self.log.len() - 8;
            self.log.drain(..n);
        }
    }
}

impl eframe::App for Demo {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let frame_start = Instant::now();
        if let Some(b) = &mut self.bench {
            let now = Instant::now();
            if let Some(last) = b.last {
                b.intervals_ms.push((now - last).as_secs_f64() * 1e3);
            }
            b.last = Some(now);
            // Move coil 1 on a 60 mm circle, one degree per frame.
            let k = b.intervals_ms.len() as f64;
            let a = k.to_radians() * 3.0;
            self.layout.coils[0].position =
                b.start_position + glam::DVec3::new(0.06 * a.cos() - 0.06, 0.06 * a.sin(), 0.0);
            self.selected = Some(0);
        }
        self.rebuild();
        if self.empty {
            self.scene = Scene::default();
        }
        egui::Panel::bottom("log").show(ui, |ui| {
            for line in &self.log {
                ui.monospace(line);
            }
        });
        match self.blank {
            0 => {
                egui::CentralPanel::no_frame().show(ui, |ui| {
                    let events = self.view.ui(ui, &self.scene);
                    self.apply(events);
                });
            }
            1 => {
                egui::CentralPanel::no_frame().show(ui, |ui| ui.label("blank"));
            }
            _ => {
                egui::CentralPanel::default().show(ui, |ui| ui.label("blank, panel fill"));
            }
        }
        if let Some(b) = &mut self.bench {
            b.ui_ms.push(frame_start.elapsed().as_secs_f64() * 1e3);
            ui.ctx().request_repaint();
            if b.intervals_ms.len() >= b.frames && !b.reported {
                b.reported = true;
                report(b);
                ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
            }
        }
    }
}

fn stats(v: &[f64]) -> String {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let q = |p: f64| s[((s.len() - 1) as f64 * p).round() as usize];
    format!(
        "mean {:.2} ms, median {:.2} ms, p95 {:.2} ms, max {:.2} ms (n = {})",
        s.iter().sum::<f64>() / s.len() as f64,
        q(0.5),
        q(0.95),
        q(1.0),
        s.len()
    )
}

fn report(b: &Bench) {
    // Skip the first 10 frames (pipeline warm-up, window mapping).
    let skip = 10.min(b.intervals_ms.len().saturating_sub(1));
    println!("frame interval: {}", stats(&b.intervals_ms[skip..]));
    println!("ui + scene build (CPU): {}", stats(&b.ui_ms[skip..]));
}

fn main() -> eframe::Result {
    let args: Vec<String> = std::env::args().collect();
    let bench_frames = args
        .iter()
        .position(|a| a == "--bench-frames")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse::<usize>().ok());
    let multisampling = args
        .iter()
        .position(|a| a == "--msaa")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse::<u16>().ok())
        .unwrap_or(view3d::MULTISAMPLING);
    let vsync = !args.iter().any(|a| a == "--no-vsync");
    let empty = args.iter().any(|a| a == "--empty");
    let blank: u8 = args
        .iter()
        .position(|a| a == "--blank")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let mut options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1400.0, 900.0])
            .with_title("emtsim 3D view demo"),
        ..Default::default()
    };
    if !vsync {
        options.wgpu_options.surface.present_mode = egui_wgpu::wgpu::PresentMode::AutoNoVsync;
    }
    view3d::configure_native_options(&mut options);
    options.multisampling = multisampling;
    eframe::run_native(
        "emtsim view3d demo",
        options,
        Box::new(move |cc| {
            let target = cc.wgpu_render_state.as_ref().map(|rs| {
                let info = rs.adapter.get_info();
                println!(
                    "adapter: {} ({:?}, {:?}), target {:?}, msaa {multisampling}",
                    info.name, info.backend, info.device_type, rs.target_format
                );
                view3d::RenderTarget::for_native_options(
                    rs.target_format,
                    view3d::DEPTH_BUFFER_BITS,
                    0,
                    multisampling,
                )
            });
            let view = match target {
                Some(t) => View3d::new_with_target(cc.wgpu_render_state.as_ref(), t),
                None => View3d::new(None),
            };
            let layout = presets::preset("b").expect("preset b");
            let mut demo = Demo {
                view,
                layout,
                volume: TestVolume::paper(),
                values_mm: Vec::new(),
                selected: None,
                scene: Scene::default(),
                bench: None,
                log: Vec::new(),
                empty,
                blank,
            };
            demo.sweep();
            if let Some(frames) = bench_frames {
                demo.bench = Some(Bench {
                    frames,
                    intervals_ms: Vec::new(),
                    ui_ms: Vec::new(),
                    last: None,
                    reported: false,
                    start_position: demo.layout.coils[0].position,
                });
            }
            Ok(Box::new(demo))
        }),
    )
}
