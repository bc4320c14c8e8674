//! `emtsim table3`: the paper's Table 3 — accuracy of the eight presets, beside the paper.

use super::common::{print_json, summary_json};
use crate::sim::csv_io::write_rows;
use crate::sim::presets::{paper_table3, preset, preset_ids};
use crate::sim::{AccuracySweep, ErrorSummary, NoiseModel, Stats, TestVolume};
use anyhow::Result;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `emtsim table3`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Seed of the noise (−100 dBW, one stream per pose).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the table as CSV (layout, measure, statistic, emtsim, paper).
    #[arg(long, value_name = "OUT")]
    pub csv: Option<PathBuf>,
    /// Print one JSON object `{"layouts": {"a": summary, …}}`.
    #[arg(long)]
    pub json: bool,
    /// The table for a 6-DOF sensor: every preset's transmitters with the two-coil sensor of
    /// presets/b-6dof.toml (axes 10° apart), the 726 poses with a roll equal to the yaw;
    /// position, rotation angle and |roll| errors (no paper figures: the paper is 5-DOF).
    #[arg(long)]
    pub sixdof: bool,
}

/// The summaries of all eight presets at −100 dBW, in the paper's order.
pub fn table3(seed: u64) -> Result<Vec<(String, ErrorSummary, f64)>> {
    let mut out = Vec::new();
    for id in preset_ids() {
        let start = Instant::now();
        let sweep = AccuracySweep::new(
            &preset(id)?,
            TestVolume::paper(),
            NoiseModel::Dbw(-100.0),
            seed,
        )?;
        let summary = sweep.run_summary_with_progress(|_, _| true)?;
        out.push((id.to_string(), summary, start.elapsed().as_secs_f64()));
    }
    Ok(out)
}

/// The paper's four figures (mean, RMS, max, p95) of one measure for a preset id.
type PaperFigures = dyn Fn(&str) -> [f64; 4];

fn stat(s: &Stats, k: usize) -> f64 {
    [s.mean, s.rms, s.max, s.p95][k]
}

/// Runs `emtsim table3`.
pub fn run(args: &Args) -> Result<()> {
    super::output_path::check_optional_output("--csv", args.csv.as_deref())?;
    if args.sixdof {
        return super::table3_6dof::run(args);
    }
    let rows = table3(args.seed)?;
    let names = ["Mean", "RMS", "Max", "95th Percentile"];
    if let Some(path) = &args.csv {
        let header: Vec<String> = ["layout", "measure", "statistic", "emtsim", "paper"]
            .map(String::from)
            .to_vec();
        let mut lines = Vec::new();
        for (id, s, _) in &rows {
            let (pp, po) = paper_table3(id).unwrap_or(([f64::NAN; 4], [f64::NAN; 4]));
            for k in 0..4 {
                lines.push(vec![
                    id.clone(),
                    "position_mm".into(),
                    names[k].into(),
                    stat(&s.position_mm, k).to_string(),
                    pp[k].to_string(),
                ]);
            }
            for k in 0..4 {
                lines.push(vec![
                    id.clone(),
                    "orientation_deg".into(),
                    names[k].into(),
                    stat(&s.orientation_deg, k).to_string(),
                    po[k].to_string(),
                ]);
            }
            for k in 0..4 {
                lines.push(vec![
                    id.clone(),
                    "axis_deg".into(),
                    names[k].into(),
                    stat(&s.axis_deg, k).to_string(),
                    String::new(),
                ]);
            }
        }
        write_rows(path, &header, lines)?;
    }
    if args.json {
        let mut layouts = serde_json::Map::new();
        for (id, s, t) in &rows {
            layouts.insert(
                id.clone(),
                super::common::with_model(
                    summary_json(id, 726, NoiseModel::Dbw(-100.0), args.seed, s, *t),
                    &crate::sim::presets::preset(id)?,
                ),
            );
        }
        return print_json(&serde_json::json!({ "layouts": layouts }));
    }
    println!(
        "Table 3 — tracking errors of the 726 test poses, -100 dBW, seed {}: emtsim (paper)",
        args.seed
    );
    let mut head = format!("{:<22}", "Coil arrangement");
    for (id, _, _) in &rows {
        head += &format!("{id:>16}");
    }
    println!("{head}");
    let block = |title: &str,
                 pick: &dyn Fn(&ErrorSummary) -> Stats,
                 paper: Option<&PaperFigures>| {
        println!("{title}");
        for (k, name) in names.iter().enumerate() {
            let mut line = format!("  {name:<20}");
            for (id, s, _) in &rows {
                let ours = stat(&pick(s), k);
                match &paper {
                    Some(p) => line += &format!("{:>16}", format!("{ours:.2} ({:.2})", p(id)[k])),
                    None => line += &format!("{ours:>16.2}"),
                }
            }
            println!("{line}");
        }
    };
    let pos = |id: &str| paper_table3(id).map(|t| t.0).unwrap_or([f64::NAN; 4]);
    let ori = |id: &str| paper_table3(id).map(|t| t.1).unwrap_or([f64::NAN; 4]);
    block("Position error (mm)", &|s| s.position_mm, Some(&pos));
    block(
        "Orientation error |dphi|+|dtheta| (deg)",
        &|s| s.orientation_deg,
        Some(&ori),
    );
    block("Axis angle error (deg)", &|s| s.axis_deg, None);
    let failed: Vec<String> = rows
        .iter()
        .map(|(id, s, _)| format!("{id} {}", s.failed))
        .collect();
    println!("Failed solves: {}", failed.join(", "));
    println!(
        "The paper's orientation figures come from unwrapped angle differences; emtsim wraps them (docs/MODEL.md)."
    );
    Ok(())
}
