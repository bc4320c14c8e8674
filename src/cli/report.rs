//! `emtsim report`: every experiment of the paper for one layout, as CSV files, PNG figures and
//! an index page (`index.html`, `index.md`) listing them.
//!
//! All experiments run and all figures are rendered in memory first; only then are the files
//! written, into a temporary folder beside the output folder that is renamed into place
//! (`report_folder`). A failure or a signal at any point leaves the output folder as it was.

mod accuracy_section;
mod calibration_section;
mod crlb_section;
mod index;
mod kalman_section;
mod model_section;
mod report_folder;
mod sixdof_section;

use super::common::{LayoutSource, NoiseArgs};
use crate::sim::{ErrorSummary, Layout, NoiseModel, Stats};
use anyhow::{Result, bail};
pub use index::{Contents, Report, ReportFile, Section};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of `emtsim report`.
#[derive(clap::Args, Debug)]
#[command(after_help = REPORT_HELP)]
pub struct Args {
    #[command(flatten)]
    pub layout: LayoutSource,
    /// The output folder: new, empty, or an earlier report's, which is replaced as a whole.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// Seed of all noise draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

const REPORT_HELP: &str = "\
Writes into DIR, for the layout: layout.toml and layout_3d.png; the accuracy over the paper's 726
poses (accuracy.csv, accuracy_summary.csv/.json, per-layer error maps, histograms, errors by pose);
the Cramer-Rao bounds at the same poses (crlb.csv, maps, error against bound); the calibration
experiment (Table 2 shifts x1/x10/x100; no noise, -100 and -80 dBW: calibration_history.csv,
calibration_summary.json, calibration_convergence.png); the Kalman experiment (kalman.csv,
kalman_summary.json, traces, errors, 3D); with a 6-DOF sensor ([[sensor.coil]] tables) its own
accuracy and bounds (sixdof_accuracy.csv, sixdof_summary.csv, sixdof_crlb.csv, map, histograms;
the calibration uses its coils too; the other parts model one coil); and index.html / index.md
listing every file.
--noise-dbw applies to the accuracy, bounds and Kalman parts (default -100 dBW); with [electronics]
the layout's measurement chain sets their noise and the bounds are of its white noise.";

/// Header of the accuracy summary CSV.
pub const SUMMARY_HEADER: [&str; 7] = ["measure", "unit", "mean", "rms", "max", "p95", "median"];

/// Runs `emtsim report`.
pub fn run(args: &Args) -> Result<()> {
    let start = Instant::now();
    check_out_dir(&args.out)?;
    report_folder::check_replaceable(&args.out)?;
    let layout = args.layout.load()?;
    if !layout.sensor_coils.is_empty() {
        eprintln!(
            "emtsim: note: report solves the layout's {}-coil 6-DOF sensor in its section \
             \"The 6-DOF sensor\" and calibrates from its coils; its other sections treat the \
             sensor as one coil (5-DOF) with the layout's sensor parameters",
            layout.sensor_coils.len()
        );
    }
    // With `[electronics]` the chain sets the noise (`--noise-dbw` beside it is refused).
    let noise = args.noise.model_for(&layout)?;
    let stages = [
        "accuracy",
        "bounds",
        "kalman",
        "calibration",
        "figures",
        "writing",
    ];
    let bar = super::common::progress_bar(stages.len() as u64, "report");
    let mut stage = |k: usize| {
        bar.set_position(k as u64);
        bar.set_message(format!("report: {}", stages[k.min(stages.len() - 1)]));
    };
    let mut report = build_report_with_progress(&layout, noise, args.seed, &mut stage)?;
    let computed = start.elapsed().as_secs_f64();
    stage(4);
    report.render()?;
    let rendered = start.elapsed().as_secs_f64();
    stage(5);
    report_folder::write_into_place(&args.out, |dir| report.write(dir))?;
    bar.finish_and_clear();
    let n = report.files().count() + 2;
    let total = start.elapsed().as_secs_f64();
    println!(
        "wrote {n} files to {} in {total:.2} s (experiments {computed:.2} s, figures {:.2} s, \
         writing {:.2} s); open {}",
        args.out.display(),
        rendered - computed,
        total - rendered,
        args.out.join("index.html").display()
    );
    Ok(())
}

/// Fails early, before any work, when `dir` cannot be a report folder.
fn check_out_dir(dir: &Path) -> Result<()> {
    if dir.as_os_str().is_empty() {
        bail!("--out: empty path");
    }
    if dir.exists() && !dir.is_dir() {
        bail!("--out {}: exists and is not a folder", dir.display());
    }
    // The nearest existing ancestor must be a folder, or create_dir_all would fail late.
    let mut probe = dir.parent();
    while let Some(p) = probe {
        if p.as_os_str().is_empty() || p.exists() {
            if !p.as_os_str().is_empty() && !p.is_dir() {
                bail!("--out {}: {} is not a folder", dir.display(), p.display());
            }
            break;
        }
        probe = p.parent();
    }
    Ok(())
}

/// Runs the experiments for `layout` and describes every file of the report (nothing rendered or
/// written yet).
pub fn build_report(layout: &Layout, noise: NoiseModel, seed: u64) -> Result<Report> {
    build_report_with_progress(layout, noise, seed, &mut |_| {})
}

/// [`build_report`], calling `stage(k)` before each of its four experiments (k = 0…3: accuracy,
/// bounds, Kalman, calibration).
pub fn build_report_with_progress(
    layout: &Layout,
    noise: NoiseModel,
    seed: u64,
    stage: &mut dyn FnMut(usize),
) -> Result<Report> {
    // With `[electronics]` the chain measures every sample (noise is then the chain's, any
    // level but none meaning "on"), and the bounds are of its white-noise amplitude σ, as in
    // `crlb` and the workbench: `bound_noise` is that level (the noise itself without a chain).
    let sim = crate::sim::measurement_simulator::MeasurementSimulator::new(layout, noise, seed)?;
    let bound_noise = sim.noise_dbw().map_or(NoiseModel::None, NoiseModel::Dbw);
    let what = format!(
        "layout {}, {}{}",
        layout.name,
        short_noise(bound_noise),
        if sim.chain().is_some() {
            " (chain)"
        } else {
            ""
        }
    );
    stage(0);
    let (accuracy, errors_mm) = accuracy_section::section(layout, noise, seed, &what)?;
    stage(1);
    let crlb = crlb_section::section(layout, bound_noise, &errors_mm, &what)?;
    stage(2);
    let kalman = kalman_section::section(layout, noise, seed, &what)?;
    stage(3);
    let calibration =
        calibration_section::section(layout, seed, &format!("layout {}", layout.name))?;
    let model = model_section::section(layout)?;
    let sixdof = sixdof_section::section(layout, noise, bound_noise, seed, &what)?;
    let mut sections = vec![layout_section(layout), accuracy, crlb];
    sections.extend(sixdof);
    sections.extend([calibration, kalman, model]);
    // The measured errors and their bounds on one colour scale, so that the maps compare.
    share_colour_range(
        &mut sections,
        &["accuracy_position_map.png", "crlb_position_map.png"],
    );
    share_colour_range(
        &mut sections,
        &["accuracy_axis_map.png", "crlb_axis_map.png"],
    );
    sections.retain(|s| !s.files.is_empty());
    Ok(Report {
        title: format!("emtsim report — layout {}", layout.name),
        intro: format!(
            "Layout {}{}; noise {}; seed {}. Generated by emtsim {} (paper: Li, Hansen, Rose, \
             5-DOF EMTS simulator). Lengths in mm, angles in degrees.",
            layout.name,
            if layout.description.is_empty() {
                String::new()
            } else {
                format!(" ({})", layout.description)
            },
            super::experiment_protocol::simulator_noise_label(&sim),
            seed,
            env!("CARGO_PKG_VERSION"),
        ),
        sections,
    })
}

/// The layout itself: its file and a 3D picture.
fn layout_section(layout: &Layout) -> Section {
    let grid = crate::sim::test_volume::GridSpec::PAPER;
    let numbers = layout
        .coils
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let p = c.position * 1e3;
            (
                format!("coil {} x, y, z (mm); φ, θ (°)", i + 1),
                format!(
                    "{:.2}, {:.2}, {:.2}; {:.2}, {:.2}",
                    p.x,
                    p.y,
                    p.z,
                    c.phi.to_degrees(),
                    c.theta.to_degrees()
                ),
            )
        })
        .collect();
    Section {
        title: "Layout".into(),
        note: format!(
            "{} transmitter coils, {} Hz; the test volume is the paper's grid (x, y −250…250 mm, \
             z 50…550 mm).",
            layout.coils.len(),
            layout.frequency_hz
        ),
        numbers,
        files: vec![
            ReportFile::text(
                "layout.toml",
                "the layout of this report (reload with `--layout layout.toml`)",
                crate::sim::layout_file::layout_to_toml(layout),
            ),
            ReportFile::png(
                "layout_3d.png",
                "coil centres and axes with the test volume (Fig. 4)",
                crate::figures::layout_figures::layout_3d(layout, &grid),
            ),
        ],
    }
}

/// Gives the heat maps `names` one colour range: the union of their own.
fn share_colour_range(sections: &mut [Section], names: &[&str]) {
    let mut maps: Vec<&mut crate::figures::LayerMaps> = sections
        .iter_mut()
        .flat_map(|s| s.files.iter_mut())
        .filter(|f| names.contains(&f.name.as_str()))
        .filter_map(|f| match &mut f.contents {
            Contents::Png {
                figure: crate::figures::Figure::Maps(m),
                ..
            } => Some(m),
            _ => None,
        })
        .collect();
    let ranges: Vec<(f64, f64)> = maps.iter().filter_map(|m| m.colour_range().ok()).collect();
    if ranges.len() < 2 || maps.iter().any(|m| m.scale != maps[0].scale) {
        return;
    }
    let lo = ranges.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
    let hi = ranges.iter().map(|r| r.1).fold(f64::NEG_INFINITY, f64::max);
    let range = match maps[0].scale {
        crate::figures::ColourScale::Log => (10f64.powf(lo), 10f64.powf(hi)),
        crate::figures::ColourScale::Linear => (lo, hi),
    };
    for m in &mut maps {
        m.range = Some(range);
    }
}

/// `−100 dBW` or `no noise`, for figure titles.
fn short_noise(noise: NoiseModel) -> String {
    match noise.dbw() {
        Some(db) => format!("{} dBW", fmt_signed(db)),
        None => "no noise".into(),
    }
}

/// A number with a typographic minus.
fn fmt_signed(v: f64) -> String {
    format!("{v}").replace('-', "−")
}

fn stats_row(name: &str, unit: &str, s: &Stats) -> Vec<String> {
    let mut r = vec![name.to_string(), unit.to_string()];
    r.extend([s.mean, s.rms, s.max, s.p95, s.median].map(|v| format!("{v}")));
    r
}

/// The accuracy summary as CSV.
pub fn summary_csv(summary: &ErrorSummary) -> String {
    csv_text(
        &SUMMARY_HEADER,
        [
            stats_row("position", "mm", &summary.position_mm),
            stats_row("orientation_dphi_dtheta", "deg", &summary.orientation_deg),
            stats_row("axis_angle", "deg", &summary.axis_deg),
        ],
    )
}

/// A number with 3 decimals, `–` when not finite (for the index tables).
fn f3(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3}")
    } else {
        "–".into()
    }
}

/// A number for a CSV cell: Rust's shortest round-trip form, empty when not finite.
fn cell(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// CSV text of `header` and `rows`.
fn csv_text(header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) -> String {
    let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
    w.write_record(header).expect("writing CSV to memory");
    for r in rows {
        w.write_record(&r).expect("writing CSV to memory");
    }
    String::from_utf8(w.into_inner().expect("CSV in memory")).expect("CSV is UTF-8")
}
