//! Option groups and output helpers shared by the commands.

use crate::sim::layout_file::load_layout;
use crate::sim::presets::preset;
use crate::sim::{Layout, NoiseModel};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// `--preset X | --layout FILE`: the layout source of every command that takes a layout (one of
/// the two is required; [`OptionalLayoutSource`] is the variant with a default preset).
#[derive(clap::Args, Debug, Clone)]
#[group(id = "layout_source", required = true, multiple = false)]
pub struct LayoutSource {
    /// One of the paper's layouts a–h (Table 1).
    #[arg(long, value_name = "X")]
    pub preset: Option<String>,
    /// A layout TOML file (`emtsim layout new` writes a template, `emtsim layout check` checks
    /// one).
    #[arg(long, value_name = "FILE")]
    pub layout: Option<PathBuf>,
}

impl LayoutSource {
    /// Loads the chosen layout.
    pub fn load(&self) -> Result<Layout> {
        load_source(self.preset.as_deref(), self.layout.as_deref(), None)
    }

    /// The source for people: `preset b` or the file's path.
    pub fn describe(&self) -> String {
        describe_source(self.preset.as_deref(), self.layout.as_deref(), None)
    }
}

/// `--preset X | --layout FILE`, both optional: a default preset when neither is given.
#[derive(clap::Args, Debug, Clone)]
#[group(id = "optional_layout_source", required = false, multiple = false)]
pub struct OptionalLayoutSource {
    /// One of the paper's layouts a–h (Table 1) [default: b].
    #[arg(long, value_name = "X")]
    pub preset: Option<String>,
    /// A layout TOML file (`emtsim layout new` writes a template, `emtsim layout check` checks
    /// one).
    #[arg(long, value_name = "FILE")]
    pub layout: Option<PathBuf>,
}

impl OptionalLayoutSource {
    /// Loads the chosen layout, or the preset `default` when neither option is given.
    pub fn load_or(&self, default: &str) -> Result<Layout> {
        load_source(
            self.preset.as_deref(),
            self.layout.as_deref(),
            Some(default),
        )
    }

    /// The source for people: `preset b` or the file's path.
    pub fn describe_or(&self, default: &str) -> String {
        describe_source(
            self.preset.as_deref(),
            self.layout.as_deref(),
            Some(default),
        )
    }
}

/// Loads a preset or a layout file and notes its name for the JSON provenance.
fn load_source(
    preset_id: Option<&str>,
    file: Option<&Path>,
    default: Option<&str>,
) -> Result<Layout> {
    let layout = match (preset_id, file, default) {
        (Some(p), _, _) => preset(p)?,
        (None, Some(path), _) => load_layout(path)?,
        (None, None, Some(p)) => preset(p)?,
        (None, None, None) => bail!("give --preset X or --layout FILE"),
    };
    super::provenance::note("layout", serde_json::json!(layout.name));
    Ok(layout)
}

fn describe_source(preset_id: Option<&str>, file: Option<&Path>, default: Option<&str>) -> String {
    match (
        preset_id.or(if file.is_none() { default } else { None }),
        file,
    ) {
        (Some(p), _) => format!("preset {p}"),
        (None, Some(path)) => path.display().to_string(),
        (None, None) => "no layout".into(),
    }
}

/// `--noise-dbw DB | --no-noise`, defaulting to the paper's −100 dBW.
#[derive(clap::Args, Debug, Clone)]
pub struct NoiseArgs {
    /// White Gaussian noise per channel in dBW (−100 dBW: σ = 10 µV); valid −300 to −20 dBW.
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
        let noise = crate::sim::measurement_simulator::noise_for_layout(
            layout,
            self.requested()?,
            self.model()?,
        )?;
        // The JSON's `noise_dbw`: with a chain in use, the AWGN level of its white-noise
        // amplitude σ (not the default level, which the chain replaces).
        if noise != NoiseModel::None
            && let Some(chain) = crate::sim::measurement_chain::MeasurementChain::new(layout)?
        {
            let sigma = chain.amplitude_sigma_v();
            let dbw = (sigma > 0.0).then(|| 20.0 * sigma.log10());
            super::provenance::note("noise_dbw", serde_json::json!(dbw));
        }
        Ok(noise)
    }

    /// The noise model with `default` when neither option is given.
    pub fn model_or(&self, default: Option<f64>) -> Result<NoiseModel> {
        let model = if self.no_noise {
            NoiseModel::None
        } else {
            let level = self.noise_dbw.or(default);
            if let Some(db) = level {
                crate::sim::valid_range::NOISE_DBW.check_field("--noise-dbw", db)?;
            }
            NoiseModel::from_dbw(level)
        };
        super::provenance::note("noise_dbw", serde_json::json!(model.dbw()));
        Ok(model)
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
    for v in [0, 1, 3, 4, 6, 7].map(|k| values[k]) {
        crate::sim::valid_range::POSITION_MM.check_field("--grid", v)?;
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
    shown_after_a_second(bar, what)
}

/// A progress bar over the bytes of an input file, for a stream whose rows are not counted before
/// its end (`emtsim solve` reading its files block by block): shown as [`progress_bar`] is.
pub fn progress_bar_bytes(total_bytes: u64, what: &str) -> ProgressBar {
    let bar =
        ProgressBar::with_draw_target(Some(total_bytes), indicatif::ProgressDrawTarget::hidden());
    bar.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {binary_bytes}/{binary_total_bytes} of the input ({eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    shown_after_a_second(bar, what)
}

/// `bar` labelled `what`, drawn on stderr after a second if it is a terminal.
fn shown_after_a_second(bar: ProgressBar, what: &str) -> ProgressBar {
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

/// Tells the user on stderr that `command` models the coils of `layout` alone, for `reason`,
/// when the layout has distorters or an `[electronics]` chain that the command leaves out
/// ([`crate::experiments::calibration_experiment::leaves_out_anything`]).
pub fn note_coils_only(layout: &Layout, command: &str, reason: &str) {
    if crate::experiments::calibration_experiment::leaves_out_anything(layout) {
        note_left_out(command, reason, "distorters and [electronics] are");
    }
}

/// Tells the user on stderr that `command` leaves the distorters of `layout` out, for `reason`
/// (a command that uses the layout's chain but not its metal).
pub fn note_metal_left_out(layout: &Layout, command: &str, reason: &str) {
    if !layout.distorters.is_empty() {
        note_left_out(command, reason, "distorters are");
    }
}

fn note_left_out(command: &str, reason: &str, what: &str) {
    eprintln!(
        "emtsim: note: {command} models the coils alone ({reason}): the layout's {what} left out"
    );
}

/// Prints a JSON value as one line on stdout, with the provenance keys (`emtsim_version`,
/// `command`, `args`, …) added to an object (see [`super::provenance`]).
pub fn print_json(value: &serde_json::Value) -> Result<()> {
    println!(
        "{}",
        serde_json::to_string(&super::provenance::stamp(value)).context("serialising JSON")?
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

/// The text table of one accuracy summary: [`stats_table`] of its three error measures and the
/// count of failed solves.
pub fn summary_table(summary: &crate::sim::ErrorSummary) -> String {
    let mut out = stats_table(
        &[
            ("position error (mm)", &summary.position_mm),
            ("|dphi|+|dtheta| (deg)", &summary.orientation_deg),
            ("axis angle error (deg)", &summary.axis_deg),
        ],
        3,
    );
    out += &format!("failed solves: {}\n", summary.failed);
    out
}

/// The text table of a 6-DOF accuracy summary: [`stats_table`] of its position, rotation and
/// roll errors with four decimals.
pub fn summary6_table(s: &crate::experiments::sixdof_accuracy::Accuracy6Summary) -> String {
    stats_table(
        &[
            ("position error (mm)", &s.position_mm),
            ("rotation error (deg)", &s.rotation_deg),
            ("|roll error| (deg)", &s.roll_deg),
        ],
        4,
    )
}

/// A table of statistics, a row per `(name, stats)`: mean, RMS, max, p95 and median with
/// `decimals` decimals. Columns stay apart however large a value is (scientific notation from
/// 1e6 on); a statistic that does not exist (every solve failed: NaN) is a dash.
pub fn stats_table(rows: &[(&str, &crate::sim::error_metrics::Stats)], decimals: usize) -> String {
    let mut out = format!(
        "{:<26}{:>10}{:>10}{:>10}{:>10}{:>10}\n",
        "", "mean", "rms", "max", "p95", "median"
    );
    let cell = |v: f64| stat_cell(v, 10, decimals);
    for (name, s) in rows {
        out += &format!(
            "{name:<26}{}{}{}{}{}\n",
            cell(s.mean),
            cell(s.rms),
            cell(s.max),
            cell(s.p95),
            cell(s.median)
        );
    }
    out
}

/// One statistic right-aligned in `width` columns with `decimals` decimals (scientific notation
/// from 1e6 on, so that columns stay apart); a dash where it does not exist (NaN: every solve
/// failed).
pub fn stat_cell(v: f64, width: usize, decimals: usize) -> String {
    if v.is_nan() {
        format!("{:>width$}", "-")
    } else if v.abs() < 1e6 || !v.is_finite() {
        format!("{v:>width$.decimals$}")
    } else {
        format!("{v:>width$.3e}")
    }
}

/// A description of a noise level for people.
pub fn noise_label(noise: NoiseModel) -> String {
    match noise.dbw() {
        Some(db) => format!("{db} dBW (sigma {:.3e} V)", noise.sigma_v()),
        None => "no noise".into(),
    }
}
