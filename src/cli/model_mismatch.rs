//! `emtsim experiment model-mismatch`: the error of a field model against a truth model.

use super::common::OptionalLayoutSource;
use super::common::{NoiseArgs, json_num, noise_label, parse_grid, print_json, progress_bar};
use crate::experiments::model_mismatch::{LayerError, ModelMismatch, errors_by_layer};
use crate::experiments::model_mismatch6::{ModelMismatch6, converged_summary, errors_by_layer6};
use crate::sim::csv_io::write_accuracy;
use crate::sim::field_model::FieldModel;
use crate::sim::test_volume::{GridSpec, TestVolume};
use anyhow::{Result, anyhow, bail};
use std::path::PathBuf;
use std::time::Instant;

const AFTER_HELP: &str = "Models: dipole, loop, solenoid, spiral (README \"Field models\"). The \
model under test carries the truth's moment, so only the shape of the field differs. Each pose is \
one Levenberg-Marquardt solve from the true pose to its minimum; noise-free (the default) the \
position error is the model's own error. The statistics cover the converged solves; \
\"failed\" counts the others (solves that hit the iteration limit or left z >= 0, e.g. inside a \
coil).

--json prints {\"truth\", \"model\", \"layout\", \"poses\", \"noise_dbw\", \"seed\", \
\"position_mm\": {mean, rms, max, p95, median}, \"orientation_deg\": {...}, \"axis_deg\": {...}, \
\"by_layer\": [{\"z_mm\", \"mean_mm\", \"p95_mm\", \"max_mm\"}], \"failed\", \"elapsed_s\"}.
--csv writes the per-pose errors in the accuracy report format.

With a 6-DOF layout ([[sensor.coil]] tables) every sensor coil is simulated with the truth and the
6-DOF sensor solved with the model (each pose's roll equal to its yaw); --json then has
\"sensor_coils\", \"rotation_deg\" and \"roll_deg\" instead of \"orientation_deg\" and \"axis_deg\",
and --csv is the 6-DOF accuracy report.";

/// Options of `emtsim experiment model-mismatch`.
#[derive(clap::Args, Debug)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    #[command(flatten)]
    pub layout: OptionalLayoutSource,
    /// The model that makes the voltages.
    #[arg(long, default_value = "solenoid", value_name = "MODEL")]
    pub truth: String,
    /// The model the solver uses.
    #[arg(long, default_value = "dipole", value_name = "MODEL")]
    pub model: String,
    /// The test volume: `paper` (726 poses), `anser` (its 7 x 7 grid, 31.75 mm pitch, z = 50 to
    /// 250 mm in 50 mm steps) or xmin,xmax,xstep,ymin,ymax,ystep,zmin,zmax,zstep (mm; z may start
    /// close to the coils, e.g. 10 mm). Default: paper.
    #[arg(long, value_name = "GRID", allow_hyphen_values = true)]
    pub grid: Option<String>,
    /// Noise on the voltages (default none).
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// Seed of the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the per-pose errors here.
    #[arg(long, value_name = "OUT.csv")]
    pub csv: Option<PathBuf>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The test volume of a `--grid` value.
pub fn parse_volume(grid: Option<&str>) -> Result<TestVolume> {
    match grid.map(str::trim) {
        None | Some("paper") => Ok(TestVolume::paper()),
        Some("anser") => Ok(TestVolume::grid_with_sweep("anser 7x7", GridSpec::ANSER)),
        Some(text) => {
            let values: Vec<f64> = text
                .split(',')
                .map(|v| {
                    v.trim().parse::<f64>().map_err(|_| {
                        anyhow!("--grid: '{v}' is not a number (or give paper, anser)")
                    })
                })
                .collect::<Result<_>>()?;
            Ok(TestVolume::grid_with_sweep(
                "user grid",
                parse_grid(&values)?,
            ))
        }
    }
}

fn parse_model(flag: &str, name: &str) -> Result<FieldModel> {
    FieldModel::from_name(name).ok_or_else(|| {
        anyhow!("{flag}: unknown model '{name}'; the models are dipole, loop, solenoid, spiral")
    })
}

/// Runs `emtsim experiment model-mismatch`.
pub fn run(args: &Args) -> Result<()> {
    let start = Instant::now();
    let truth = parse_model("--truth", &args.truth)?;
    let model = parse_model("--model", &args.model)?;
    let layout = args.layout.load_or("b")?;
    super::common::note_coils_only(
        &layout,
        "experiment model-mismatch",
        "it compares the field models themselves",
    );
    let volume = parse_volume(args.grid.as_deref())?;
    if volume.is_empty() {
        bail!("--grid: no poses");
    }
    let noise = args.noise.model_or(None)?;
    if !layout.sensor_coils.is_empty() {
        return run6(args, &layout, truth, model, volume, noise, start);
    }
    let exp = ModelMismatch::new(&layout, truth, model, volume, noise, args.seed)?;
    let bar = progress_bar(exp.volume.len() as u64, "model mismatch");
    let result = exp.run_with_progress(|done, _| {
        bar.set_position(done as u64);
        true
    })?;
    bar.finish_and_clear();
    let layers = errors_by_layer(&result.poses);
    if let Some(path) = &args.csv {
        write_accuracy(path, &result.poses)?;
    }
    let elapsed = start.elapsed().as_secs_f64();
    let s = &result.summary;
    if args.json {
        let by_layer = layers_json(&layers);
        return print_json(&serde_json::json!({
            "truth": truth.name(),
            "model": model.name(),
            "layout": layout.name,
            "poses": result.poses.len(),
            "noise_dbw": noise.dbw(),
            "seed": args.seed,
            "position_mm": stats(&s.position_mm),
            "orientation_deg": stats(&s.orientation_deg),
            "axis_deg": stats(&s.axis_deg),
            "by_layer": by_layer,
            "failed": s.failed,
            "elapsed_s": elapsed,
        }));
    }
    println!(
        "Model mismatch: layout {}, truth {}, solved with {}, {} poses ({}), {}",
        layout.name,
        truth,
        model,
        result.poses.len(),
        exp.volume.name,
        noise_label(noise)
    );
    print!("{}", super::common::summary_table(s));
    print_layers(&layers);
    if let Some(path) = &args.csv {
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// A column's statistics in the JSON summary.
fn stats(s: &crate::sim::Stats) -> serde_json::Value {
    serde_json::json!({
        "mean": json_num(s.mean), "rms": json_num(s.rms), "max": json_num(s.max),
        "p95": json_num(s.p95), "median": json_num(s.median),
    })
}

/// The position error per layer in the JSON summary.
fn layers_json(layers: &[LayerError]) -> Vec<serde_json::Value> {
    layers
        .iter()
        .map(|l| {
            serde_json::json!({
                "z_mm": json_num(l.z_mm), "mean_mm": json_num(l.mean_mm),
                "p95_mm": json_num(l.p95_mm), "max_mm": json_num(l.max_mm),
            })
        })
        .collect()
}

/// The position error per layer as a table.
fn print_layers(layers: &[LayerError]) {
    println!(
        "{:>10}{:>12}{:>12}{:>12}",
        "z (mm)", "mean (mm)", "p95 (mm)", "max (mm)"
    );
    for l in layers {
        let cell = |v: f64| super::common::stat_cell(v, 12, 3);
        println!(
            "{:>10.1}{}{}{}",
            l.z_mm,
            cell(l.mean_mm),
            cell(l.p95_mm),
            cell(l.max_mm)
        );
    }
}

/// The experiment with a 6-DOF sensor ([`ModelMismatch6`]): position, rotation-angle and |roll|
/// errors of the converged solves; the per-pose CSV is the 6-DOF accuracy report.
fn run6(
    args: &Args,
    layout: &crate::sim::Layout,
    truth: FieldModel,
    model: FieldModel,
    volume: crate::sim::TestVolume,
    noise: crate::sim::NoiseModel,
    start: Instant,
) -> Result<()> {
    let exp = ModelMismatch6::new(layout, truth, model, volume, noise, args.seed)?;
    let bar = progress_bar(exp.poses.len() as u64, "model mismatch");
    let results = exp.run_with_progress(|done, _| {
        bar.set_position(done as u64);
        true
    })?;
    bar.finish_and_clear();
    let layers = errors_by_layer6(&results);
    if let Some(path) = &args.csv {
        crate::experiments::sixdof_accuracy::write_accuracy6(path, &results)?;
    }
    let s = converged_summary(&results);
    if args.json {
        return print_json(&serde_json::json!({
            "truth": truth.name(),
            "model": model.name(),
            "layout": layout.name,
            "sensor_coils": layout.sensor_coils.len(),
            "poses": results.len(),
            "noise_dbw": noise.dbw(),
            "seed": args.seed,
            "position_mm": stats(&s.position_mm),
            "rotation_deg": stats(&s.rotation_deg),
            "roll_deg": stats(&s.roll_deg),
            "by_layer": layers_json(&layers),
            "failed": s.failed,
            "elapsed_s": start.elapsed().as_secs_f64(),
        }));
    }
    println!(
        "Model mismatch: layout {}, 6-DOF sensor of {} coils, truth {}, solved with {}, {} poses ({}), {}",
        layout.name,
        layout.sensor_coils.len(),
        truth,
        model,
        results.len(),
        exp.volume().name,
        noise_label(noise)
    );
    print!("{}", super::common::summary6_table(&s));
    println!("failed solves: {} (left out of the statistics)", s.failed);
    print_layers(&layers);
    if let Some(path) = &args.csv {
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
