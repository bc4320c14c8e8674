//! Option groups and output helpers shared by the commands.

use crate::sim::layout_file::load_layout;
use crate::sim::presets::preset;
use crate::sim::{Layout, NoiseModel};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Duration;

/// `--preset X | --layout FILE`.
#[derive(clap::Args, Debug, Clone)]
#[group(required = true, multiple = false)]
pub struct LayoutSource {
    /// One of the paper's layouts a–h (Table 1).
    #[arg(long, value_name = "X")]
    pub preset: Option<String>,
    /// A layout TOML file.
    #[arg(long, value_name = "FILE")]
    pub layout: Option<PathBuf>,
}

impl LayoutSource {
    /// Loads the chosen layout.
    pub fn load(&self) -> Result<Layout> {
        match (&self.preset, &self.layout) {
            (Some(p), _) => Ok(preset(p)?),
            (None, Some(path)) => Ok(load_layout(path)?),
            (None, None) => bail!("give --preset X or --layout FILE"),
        }
    }
}

/// `--noise-dbw DB | --no-noise`, defaulting to the paper's −100 dBW.
#[derive(clap::Args, Debug, Clone)]
pub struct NoiseArgs {
    /// White Gaussian noise per channel in dBW (−100 dBW: σ = 10 µV).
    #[arg(
        long,
        value_name = "DB",
        allow_hyphen_values = true,
        conflicts_with = "no_noise"
    )]
    pub noise_dbw: Option<f64>,
    /// Noise-free voltages.
    #[arg(long)]
    pub no_noise: bool,
}

impl NoiseArgs {
    /// The noise model (−100 dBW unless told otherwise).
    pub fn model(&self) -> Result<NoiseModel> {
        self.model_or(Some(crate::sim::constants::PAPER_NOISE_DBW))
    }

    /// The explicit choice: `Some(None)` for --no-noise, `Some(level)` for --noise-dbw, `None`
    /// when neither is given.
    pub fn requested(&self) -> Result<Option<NoiseModel>> {
        if self.no_noise || self.noise_dbw.is_some() {
            Ok(Some(self.model_or(None)?))
        } else {
            Ok(None)
        }
    }

    /// The noise of a run on `layout`: with a measurement chain (`[electronics]`) the chain's
    /// noise unless --no-noise (an explicit --noise-dbw is an error), else [`Self::model`].
    pub fn model_for(&self, layout: &Layout) -> Result<NoiseModel> {
        Ok(crate::sim::measurement_simulator::noise_for_layout(
            layout,
            self.requested()?,
            self.model()?,
        )?)
    }

    /// The noise model with `default` when neither option is given.
    pub fn model_or(&self, default: Option<f64>) -> Result<NoiseModel> {
        if self.no_noise {
            return Ok(NoiseModel::None);
        }
        match self.noise_dbw.or(default) {
            Some(db) if !db.is_finite() => bail!("--noise-dbw: {db} is not a finite number"),
            level => Ok(NoiseModel::from_dbw(level)),
        }
    }
}

/// Parses `xmin,xmax,xstep,ymin,ymax,ystep,zmin,zmax,zstep` (mm) into a grid.
pub fn parse_grid(values: &[f64]) -> Result<crate::sim::test_volume::GridSpec> {
    if values.len() != 9 {
        bail!(
            "--grid: expected 9 numbers xmin,xmax,xstep,ymin,ymax,ystep,zmin,zmax,zstep (mm), got {}",
            values.len()
        );
    }
    let min = [values[0], values[3], values[6]];
    let max = [values[1], values[4], values[7]];
    let step = [values[2], values[5], values[8]];
    match crate::sim::test_volume::GridSpec::from_ranges(min, max, step) {
        Some(g) if g.len() <= 1_000_000 => Ok(g),
        Some(g) => bail!(
            "--grid: {} points is more than the limit of 1 000 000",
            g.len()
        ),
        None => bail!("--grid: each axis needs min <= max and a positive step, all finite"),
    }
}

/// A progress bar on stderr that shows itself only for runs over a second and only when stderr
/// is a terminal.
pub fn progress_bar(total: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(total), indicatif::ProgressDrawTarget::hidden());
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    let shown = bar.clone();
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs(1));
        if !shown.is_finished() && std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            shown.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
    });
    bar
}

/// Prints a JSON value as one line on stdout.
pub fn print_json(value: &serde_json::Value) -> Result<()> {
    println!(
        "{}",
        serde_json::to_string(value).context("serialising JSON")?
    );
    Ok(())
}

/// A number for JSON: non-finite values become `null`.
pub fn json_num(v: f64) -> serde_json::Value {
    if v.is_finite() {
        serde_json::json!(v)
    } else {
        serde_json::Value::Null
    }
}

/// The JSON of one accuracy summary (README "JSON summary").
pub fn summary_json(
    layout: &str,
    poses: usize,
    noise: NoiseModel,
    seed: u64,
    summary: &crate::sim::ErrorSummary,
    elapsed_s: f64,
) -> serde_json::Value {
    let stats = |s: &crate::sim::Stats| {
        serde_json::json!({
            "mean": json_num(s.mean), "rms": json_num(s.rms), "max": json_num(s.max),
            "p95": json_num(s.p95), "median": json_num(s.median),
        })
    };
    serde_json::json!({
        "layout": layout,
        "poses": poses,
        "noise_dbw": noise.dbw(),
        "seed": seed,
        "position_mm": stats(&summary.position_mm),
        "orientation_deg": stats(&summary.orientation_deg),
        "axis_deg": stats(&summary.axis_deg),
        "failed": summary.failed,
        "elapsed_s": elapsed_s,
    })
}

/// `value` (a JSON object) with `"model"`: the layout's field model (`dipole`, `loop`,
/// `solenoid`, `spiral`, or `mixed`).
pub fn with_model(mut value: serde_json::Value, layout: &Layout) -> serde_json::Value {
    if let Some(o) = value.as_object_mut() {
        o.insert("model".into(), serde_json::json!(layout.model_name()));
    }
    value
}

/// The text table of one accuracy summary.
pub fn summary_table(summary: &crate::sim::ErrorSummary) -> String {
    let mut out = format!(
        "{:<26}{:>10}{:>10}{:>10}{:>10}{:>10}\n",
        "", "mean", "rms", "max", "p95", "median"
    );
    for (name, s) in [
        ("position error (mm)", &summary.position_mm),
        ("|dphi|+|dtheta| (deg)", &summary.orientation_deg),
        ("axis angle error (deg)", &summary.axis_deg),
    ] {
        out += &format!(
            "{name:<26}{:>10.3}{:>10.3}{:>10.3}{:>10.3}{:>10.3}\n",
            s.mean, s.rms, s.max, s.p95, s.median
        );
    }
    out += &format!("failed solves: {}\n", summary.failed);
    out
}

/// A description of a noise level for people.
pub fn noise_label(noise: NoiseModel) -> String {
    match noise.dbw() {
        Some(db) => format!("{db} dBW (sigma {:.3e} V)", noise.sigma_v()),
        None => "no noise".into(),
    }
}
