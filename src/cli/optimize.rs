//! `emtsim optimize`: layout optimisation by generalised pattern search (paper section 3.3).

use super::common::{LayoutSource, json_num, print_json};
use super::evaluate_objective::OBJECTIVE_HELP;
use crate::experiments::layout_constraints::Region;
use crate::experiments::layout_objective::{DEFAULT_OBJECTIVE_SEED, Objective};
use crate::experiments::layout_optimizer::{LayoutOptimizer, OptimizerOptions, OptimizerRecord};
use crate::sim::csv_io::write_rows;
use crate::sim::layout_file::save_layout;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

/// Options of `emtsim optimize`.
#[derive(clap::Args, Debug)]
#[command(after_help = format!("{OPTIMIZE_HELP}{OBJECTIVE_HELP}"))]
pub struct Args {
    /// The start layout; it must satisfy the region's constraints (violations are listed).
    #[command(flatten)]
    pub layout: LayoutSource,
    /// max-voltage (F1, eq. 9) or min-rmse (F2, eq. 12); see below.
    #[arg(long, value_name = "OBJECTIVE")]
    pub objective: Objective,
    /// box (planar field generator, z in [0, 70] mm) or volume (around the test volume).
    #[arg(long, value_name = "REGION")]
    pub region: Region,
    /// Most objective evaluations [default: 600000 for max-voltage, 20000 for min-rmse].
    #[arg(long, value_name = "N")]
    pub max_evals: Option<usize>,
    /// Seed of F2's noise and of the random poll order and search points.
    #[arg(long, default_value_t = DEFAULT_OBJECTIVE_SEED)]
    pub seed: u64,
    /// Initial mesh size (mm for positions, degrees for angles).
    #[arg(long, default_value_t = 16.0, value_name = "MM_DEG")]
    pub initial_mesh: f64,
    /// Stop when the mesh falls below this (mm and degrees).
    #[arg(long, default_value_t = 1e-3, value_name = "MM_DEG")]
    pub min_mesh: f64,
    /// Restarts after the first search converges (budget permitting): each moves
    /// --restart-coils random coils of the best layout so far and searches again, keeping the
    /// result if it is better [default: 40].
    #[arg(long, value_name = "N")]
    pub restarts: Option<usize>,
    /// Coils moved per restart [default: 1].
    #[arg(long, value_name = "K")]
    pub restart_coils: Option<usize>,
    /// How far a restart moves a coil: up to +- this per axis (uniform), mm; its angles up to
    /// +-180 deg [default: 300].
    #[arg(long, value_name = "MM")]
    pub restart_radius_mm: Option<f64>,
    /// The optimised layout (TOML, loadable with --layout).
    #[arg(long, value_name = "OPT.toml")]
    pub out: PathBuf,
    /// Per-iteration history CSV: iteration,evaluations,best_value,mesh_size,improved.
    #[arg(long, value_name = "H.csv")]
    pub history: Option<PathBuf>,
    /// Print one JSON object {"objective", "region", "evaluations", "start_value", "best_value",
    /// "constraints_satisfied", "elapsed_s"} (values F1 in 1/V, F2 in mm).
    #[arg(long)]
    pub json: bool,
}

const OPTIMIZE_HELP: &str = "\
Search: generalised pattern search over the 8x5 coil shifts (eq. 10), positions in mm and angles
in degrees under one mesh size (angle shifts bounded by +-360 deg). Each iteration polls +- every
coordinate (80 points, in parallel) plus 20 seeded two-coordinate search points, tries the
combined step of all improving coordinates, then doubles the mesh on success and halves it on
failure (at most 256). Points outside the bounds are clipped to them; points that break a
constraint are rejected unevaluated. A search stops when the mesh falls below --min-mesh; then,
while evaluations are left, up to --restarts new searches start from the best layout with one coil
moved at random (seeded), and a better result replaces the best. It all stops after --max-evals
evaluations.

";

fn history_rows(history: &[OptimizerRecord], objective: Objective) -> Vec<Vec<String>> {
    history
        .iter()
        .map(|r| {
            vec![
                r.iteration.to_string(),
                r.evaluations.to_string(),
                objective.display_value(r.best_value).to_string(),
                r.mesh_size.to_string(),
                r.improved.to_string(),
            ]
        })
        .collect()
}

/// Runs `emtsim optimize`.
pub fn run(args: &Args) -> Result<()> {
    let start_time = Instant::now();
    let start = args.layout.load()?;
    let mut options = OptimizerOptions::for_objective(args.objective);
    if let Some(n) = args.max_evals {
        options.max_evals = n;
    }
    options.seed = args.seed;
    options.initial_mesh = args.initial_mesh;
    options.min_mesh = args.min_mesh;
    options.max_mesh = options.max_mesh.max(args.initial_mesh);
    if let Some(n) = args.restarts {
        options.restarts = n;
    }
    if let Some(k) = args.restart_coils {
        options.restart_coils = k;
    }
    if let Some(r) = args.restart_radius_mm {
        options.restart_radius_mm = r;
    }
    let mut optimizer = LayoutOptimizer::new(&start, args.objective, args.region, options)
        .with_context(|| format!("cannot optimise layout {}", start.name))?;
    let unit = args.objective.display_unit();
    let bar = ProgressBar::with_draw_target(
        Some(options.max_evals as u64),
        indicatif::ProgressDrawTarget::hidden(),
    );
    if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    }
    bar.set_style(
        ProgressStyle::with_template("optimize [{bar:30}] {pos}/{len} evals {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    optimizer.run_with_progress(|r| {
        bar.set_position(r.evaluations as u64);
        bar.set_message(format!(
            "best {:.6} {unit}, mesh {:.4}",
            args.objective.display_value(r.best_value),
            r.mesh_size
        ));
        true
    })?;
    bar.finish_and_clear();
    let best = optimizer.best_layout();
    save_layout(&best, &args.out)?;
    if let Some(path) = &args.history {
        let header: Vec<String> = [
            "iteration",
            "evaluations",
            "best_value",
            "mesh_size",
            "improved",
        ]
        .map(String::from)
        .to_vec();
        write_rows(
            path,
            &header,
            history_rows(optimizer.history(), args.objective),
        )?;
    }
    let violations = optimizer.constraints().violations(&best);
    let elapsed = start_time.elapsed().as_secs_f64();
    let shown = |v: f64| args.objective.display_value(v);
    if args.json {
        print_json(&super::common::with_model(
            serde_json::json!({
                "objective": args.objective.name(),
                "region": args.region.name(),
                "evaluations": optimizer.evaluations(),
                "start_value": json_num(shown(optimizer.start_value())),
                "best_value": json_num(shown(optimizer.best_value())),
                "constraints_satisfied": violations.is_empty(),
                "elapsed_s": elapsed,
            }),
            &start,
        ))?;
    } else {
        println!(
            "layout {} -> {}: objective {}, region {}",
            start.name,
            args.out.display(),
            args.objective,
            args.region
        );
        println!("start value {:.6} {unit}", shown(optimizer.start_value()));
        println!("best value  {:.6} {unit}", shown(optimizer.best_value()));
        println!(
            "{} evaluations in {} iterations ({:?}), {elapsed:.1} s",
            optimizer.evaluations(),
            optimizer.history().len() - 1,
            optimizer.stop_reason()
        );
        if violations.is_empty() {
            println!("all {} constraints satisfied", args.region);
        } else {
            for v in &violations {
                println!("constraint violated: {v}");
            }
        }
    }
    Ok(())
}
