//! Export: PNG pictures of the window, the 3D view and each plot (cropped from a screenshot of the
//! window), and CSV reports. Every file is written whole or not at all (`sim::atomic_write`).

use super::run_events::OptimisationPoint;
use super::worker::AccuracyResult;
use crate::sim::atomic_write::write_atomic;
use crate::sim::csv_io::{write_accuracy, write_rows};
use crate::sim::{ErrorSummary, Stats};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, channel};

/// A plot that can be exported on its own.
pub type PlotId = &'static str;

/// What to export.
#[derive(Clone, Debug, PartialEq)]
pub enum ExportKind {
    /// The whole window.
    WindowPng,
    /// The 3D view alone.
    ViewPng,
    /// One plot.
    PlotPng(PlotId),
    /// Per-pose errors of the accuracy sweep.
    PosesCsv,
    /// The summary table.
    SummaryCsv,
    /// The calibration history.
    CalibrationCsv,
    /// The Kalman traces.
    KalmanCsv,
    /// The optimisation history.
    OptimisationCsv,
    /// The accuracy protocol's per-position, per-pair and per-step figures.
    ProtocolCsv,
}

impl ExportKind {
    /// A short description for menus and titles.
    pub fn label(&self) -> String {
        match self {
            ExportKind::WindowPng => "window as PNG".into(),
            ExportKind::ViewPng => "3D view as PNG".into(),
            ExportKind::PlotPng(id) => format!("plot '{id}' as PNG"),
            ExportKind::PosesCsv => "per-pose errors (CSV)".into(),
            ExportKind::SummaryCsv => "summary table (CSV)".into(),
            ExportKind::CalibrationCsv => "calibration history (CSV)".into(),
            ExportKind::KalmanCsv => "Kalman traces (CSV)".into(),
            ExportKind::OptimisationCsv => "optimisation history (CSV)".into(),
            ExportKind::ProtocolCsv => "accuracy protocol (CSV)".into(),
        }
    }

    /// The file name suggested.
    pub fn default_file_name(&self) -> String {
        match self {
            ExportKind::WindowPng => "workbench.png".into(),
            ExportKind::ViewPng => "view3d.png".into(),
            ExportKind::PlotPng(id) => format!("plot-{id}.png"),
            ExportKind::PosesCsv => "accuracy.csv".into(),
            ExportKind::SummaryCsv => "summary.csv".into(),
            ExportKind::CalibrationCsv => "calibration-history.csv".into(),
            ExportKind::KalmanCsv => "kalman-traces.csv".into(),
            ExportKind::OptimisationCsv => "optimisation-history.csv".into(),
            ExportKind::ProtocolCsv => "protocol.csv".into(),
        }
    }

    /// True for pictures.
    pub fn is_png(&self) -> bool {
        matches!(
            self,
            ExportKind::WindowPng | ExportKind::ViewPng | ExportKind::PlotPng(_)
        )
    }
}

/// Header of the summary CSV.
pub const SUMMARY_HEADER: [&str; 12] = [
    "quantity",
    "unit",
    "mean",
    "rms",
    "max",
    "p95",
    "median",
    "paper_mean",
    "paper_rms",
    "paper_max",
    "paper_p95",
    "failed_solves",
];

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// Writes the summary table: one row per error measure, the paper's figures beside when given.
pub fn write_summary(
    path: &Path,
    summary: &ErrorSummary,
    paper: Option<([f64; 4], [f64; 4])>,
) -> crate::sim::error::Result<()> {
    let header: Vec<String> = SUMMARY_HEADER.iter().map(|s| s.to_string()).collect();
    let row = |name: &str, unit: &str, s: &Stats, p: Option<[f64; 4]>| -> Vec<String> {
        let mut r = vec![
            name.to_string(),
            unit.to_string(),
            num(s.mean),
            num(s.rms),
            num(s.max),
            num(s.p95),
            num(s.median),
        ];
        match p {
            Some(p) => r.extend(p.iter().map(|&v| num(v))),
            None => r.extend(std::iter::repeat_n(String::new(), 4)),
        }
        r.push(summary.failed.to_string());
        r
    };
    let rows = vec![
        row("position", "mm", &summary.position_mm, paper.map(|p| p.0)),
        row(
            "orientation_abs_dphi_plus_abs_dtheta",
            "deg",
            &summary.orientation_deg,
            paper.map(|p| p.1),
        ),
        row("axis_angle", "deg", &summary.axis_deg, None),
    ];
    write_rows(path, &header, rows)
}

/// Writes the per-pose report of a sweep: the core's 5-DOF accuracy report
/// (`sim::csv_io::write_accuracy`) or, for a 6-DOF sensor, its 6-DOF one (the CLI's
/// `accuracy --csv`, `experiments::sixdof_accuracy::write_accuracy6`).
pub fn write_poses(path: &Path, result: &AccuracyResult) -> crate::sim::error::Result<()> {
    match &result.sixdof {
        Some(six) => crate::experiments::sixdof_accuracy::write_accuracy6(path, &six.poses),
        None => write_accuracy(path, &result.sweep.poses),
    }
}

/// Writes the summary of a 6-DOF sensor in the columns of [`write_summary`]: position,
/// rotation angle and |roll| (no paper figures: the paper's sensor is one coil; its failed solves
/// are included in the statistics).
pub fn write_summary6(
    path: &Path,
    summary: &crate::experiments::sixdof_accuracy::Accuracy6Summary,
) -> crate::sim::error::Result<()> {
    let header: Vec<String> = SUMMARY_HEADER.iter().map(|s| s.to_string()).collect();
    let rows = [
        ("position", "mm", &summary.position_mm),
        ("rotation_angle", "deg", &summary.rotation_deg),
        ("abs_roll", "deg", &summary.roll_deg),
    ]
    .map(|(name, unit, s)| {
        let mut r = vec![name.to_string(), unit.to_string()];
        r.extend([s.mean, s.rms, s.max, s.p95, s.median].map(num));
        r.extend(std::iter::repeat_n(String::new(), 4));
        r.push(summary.failed.to_string());
        r
    });
    write_rows(path, &header, rows)
}

/// Header of the optimisation history CSV.
pub const OPTIMISATION_HEADER: [&str; 4] = ["iteration", "evaluations", "best_value", "mesh"];

/// Writes the optimisation history.
pub fn write_optimisation(
    path: &Path,
    points: &[OptimisationPoint],
) -> crate::sim::error::Result<()> {
    let header: Vec<String> = OPTIMISATION_HEADER.iter().map(|s| s.to_string()).collect();
    write_rows(
        path,
        &header,
        points.iter().map(|p| {
            vec![
                p.iteration.to_string(),
                p.evaluations.to_string(),
                num(p.best_value),
                num(p.mesh),
            ]
        }),
    )
}

/// Crops `image` to `rect` (points) at `pixels_per_point`; the whole image when `rect` is `None`.
pub fn crop(
    image: &egui::ColorImage,
    rect: Option<egui::Rect>,
    pixels_per_point: f32,
) -> egui::ColorImage {
    let Some(rect) = rect else {
        return image.clone();
    };
    let [w, h] = image.size;
    let px = |v: f32, max: usize| ((v * pixels_per_point).round().max(0.0) as usize).min(max);
    let (x0, x1) = (px(rect.min.x, w), px(rect.max.x, w));
    let (y0, y1) = (px(rect.min.y, h), px(rect.max.y, h));
    if x1 <= x0 || y1 <= y0 {
        return image.clone();
    }
    let mut pixels = Vec::with_capacity((x1 - x0) * (y1 - y0));
    for y in y0..y1 {
        pixels.extend_from_slice(&image.pixels[y * w + x0..y * w + x1]);
    }
    egui::ColorImage::new([x1 - x0, y1 - y0], pixels)
}

/// Writes `image` as an RGBA PNG, atomically.
pub fn write_png(path: &Path, image: &egui::ColorImage) -> crate::sim::error::Result<()> {
    use image::ImageEncoder as _;
    let [w, h] = image.size;
    let bytes: Vec<u8> = image
        .pixels
        .iter()
        .flat_map(|c| c.to_srgba_unmultiplied())
        .collect();
    write_atomic(path, |out| {
        image::codecs::png::PngEncoder::new(out)
            .write_image(&bytes, w as u32, h as u32, image::ExtendedColorType::Rgba8)
            .map_err(std::io::Error::other)
    })
}

/// A screenshot asked for and what to do with it.
#[derive(Clone, Debug)]
pub struct PngJob {
    /// Where to write.
    pub path: PathBuf,
    /// The part of the window, in points (`None`: all).
    pub rect: Option<egui::Rect>,
    /// What it is (for the message).
    pub kind: ExportKind,
}

/// Screenshots in flight: the job waits a few frames (so dialogs have closed), then the window is
/// captured and the callback hands the image back through a channel.
pub struct Screenshots {
    waiting: Vec<(PngJob, u32)>,
    in_flight: Vec<PngJob>,
    tx: Sender<Arc<egui::ColorImage>>,
    rx: Receiver<Arc<egui::ColorImage>>,
}

impl Default for Screenshots {
    fn default() -> Self {
        let (tx, rx) = channel();
        Self {
            waiting: Vec::new(),
            in_flight: Vec::new(),
            tx,
            rx,
        }
    }
}

/// A finished PNG export.
pub struct PngDone {
    /// The job.
    pub job: PngJob,
    /// Whether the file was written.
    pub result: Result<(), String>,
}

impl Screenshots {
    /// Queues a PNG export; the window is captured after `delay_frames` frames.
    pub fn queue(&mut self, job: PngJob, delay_frames: u32) {
        self.waiting.push((job, delay_frames));
    }

    /// True while a capture is pending.
    pub fn busy(&self) -> bool {
        !self.waiting.is_empty() || !self.in_flight.is_empty()
    }

    /// Once per frame: sends due capture requests and writes the captures that came back.
    pub fn frame(&mut self, ctx: &egui::Context) -> Vec<PngDone> {
        let mut done = Vec::new();
        while let Ok(image) = self.rx.try_recv() {
            if self.in_flight.is_empty() {
                break;
            }
            let job = self.in_flight.remove(0);
            let cropped = crop(&image, job.rect, ctx.pixels_per_point());
            let result = write_png(&job.path, &cropped).map_err(|e| e.to_string());
            done.push(PngDone { job, result });
        }
        let mut due = Vec::new();
        self.waiting.retain_mut(|(job, frames)| {
            if *frames == 0 {
                due.push(job.clone());
                false
            } else {
                *frames -= 1;
                true
            }
        });
        for job in due {
            let tx = self.tx.clone();
            ctx.request_screenshot(move |image| {
                let _ = tx.send(image);
            });
            self.in_flight.push(job);
        }
        if self.busy() {
            ctx.request_repaint();
        }
        done
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_takes_the_scaled_rectangle() {
        let w = 8;
        let pixels = (0..w * 6)
            .map(|i| egui::Color32::from_gray(i as u8))
            .collect();
        let img = egui::ColorImage::new([w, 6], pixels);
        let rect = egui::Rect::from_min_max(egui::pos2(1.0, 1.0), egui::pos2(3.0, 2.0));
        let c = crop(&img, Some(rect), 2.0);
        assert_eq!(c.size, [4, 2]);
        assert_eq!(c.pixels[0], egui::Color32::from_gray((2 * w + 2) as u8));
        assert_eq!(c.pixels[7], egui::Color32::from_gray((3 * w + 5) as u8));
    }

    #[test]
    fn png_round_trips_through_the_image_crate() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.png");
        let img = egui::ColorImage::new([3, 2], vec![egui::Color32::from_rgb(10, 200, 30); 6]);
        write_png(&path, &img).unwrap();
        let back = image::open(&path).unwrap().to_rgba8();
        assert_eq!(back.dimensions(), (3, 2));
        assert_eq!(back.get_pixel(2, 1).0, [10, 200, 30, 255]);
    }
}
