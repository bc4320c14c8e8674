//! `emtsim optimize`: layout optimisation by generalised pattern search (paper section 3.3).

use super::common::{LayoutSource, json_num, print_json};
use super::evaluate_objective::{OBJECTIVE_HELP, noise_model, weighted_objective};
use crate::experiments::layout_constraints::Region;
use crate::experiments::layout_objective::{
    DEFAULT_OBJECTIVE_SEED, HeldOut, Objective, ObjectiveWeights,
};
use crate::experiments::layout_optimizer::{LayoutOptimizer, OptimizerOptions, OptimizerRecord};
use crate::experiments::pattern_search::StopReason;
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
    /// max-voltage (F1, eq. 9), min-rmse (F2, eq. 12), min-axis-rmse, min-combined,
    /// expected-rmse, expected-axis or combined; see below.
    #[arg(long, value_name = "OBJECTIVE")]
    pub objective: Objective,
    /// Weights of combined and min-combined: position per mm, axis per degree
    /// [default: position=1,axis=0.5].
    #[arg(long, value_name = "position=W,axis=W")]
    pub weights: Option<ObjectiveWeights>,
    /// Noise per channel in dBW: the Monte-Carlo forms' noise, the CRLB forms' sigma.
    #[arg(long, default_value_t = crate::sim::constants::PAPER_NOISE_DBW, value_name = "DB",
        allow_hyphen_values = true)]
    pub noise_dbw: f64,
    /// box (planar field generator, z in [0, 70] mm) or volume (around the test volume).
    #[arg(long, value_name = "REGION")]
    pub region: Region,
    /// Most objective evaluations, at most 100 000 000 [default: 600000 for max-voltage, 20000 for
    /// the Monte-Carlo forms, 100000 for the Cramer-Rao forms].
    #[arg(long, value_name = "N")]
    pub max_evals: Option<usize>,
    /// Seed of the Monte-Carlo forms' noise and of the random poll order and search points; the
    /// held-out figures use seeds SEED+1 ... SEED+5.
    #[arg(long, default_value_t = DEFAULT_OBJECTIVE_SEED)]
    pub seed: u64,
    /// Initial mesh size (mm for positions, degrees for angles; valid 1e-9 to 1000).
    #[arg(long, default_value_t = 16.0, value_name = "MM_DEG")]
    pub initial_mesh: f64,
    /// Stop when the mesh falls below this (mm and degrees).
    #[arg(long, default_value_t = 1e-3, value_name = "MM_DEG")]
    pub min_mesh: f64,
    /// The factor on the mesh after an iteration that improved, 1 to 16 (1: the mesh never
    /// grows) [default: 2].
    #[arg(long, value_name = "F")]
    pub mesh_expansion: Option<f64>,
    /// Poll points evaluated together: the poll stops after the first batch that improves
    /// (opportunistic), 0 evaluates every point (complete) [default: 32 for the Monte-Carlo
    /// forms, 0 for the others].
    #[arg(long, value_name = "N")]
    pub poll_batch: Option<usize>,
    /// Sufficient decrease: a step counts as a success only when it gains this share of the
    /// value, 0 to 0.5 [default: 3e-4 for the Monte-Carlo forms, 0 for max-voltage, 1e-6 for the
    /// Cramer-Rao forms].
    #[arg(long, value_name = "SHARE")]
    pub min_rel_decrease: Option<f64>,
    /// Restarts after the first search converges (budget permitting): each moves
    /// --restart-coils random coils of the best layout so far and searches again, keeping the
    /// result if it is better [default: 40].
    #[arg(long, value_name = "N")]
    pub restarts: Option<usize>,
    /// Coils moved per restart, 1 to the number of coils [default: 1].
    #[arg(long, value_name = "K")]
    pub restart_coils: Option<usize>,
    /// Stop restarting after this many restarts in a row that each gained less than 1e-4 of the
    /// best value (0: use every restart) [default: 5].
    #[arg(long, value_name = "N")]
    pub restart_patience: Option<usize>,
    /// How far a restart moves a coil: up to +- this per axis (uniform), mm; its angles up to
    /// +-180 deg [default: 300].
    #[arg(long, value_name = "MM")]
    pub restart_radius_mm: Option<f64>,
    /// The optimised layout (TOML, loadable with --layout).
    #[arg(long, value_name = "OPT.toml")]
    pub out: PathBuf,
    /// Per-iteration history CSV, columns iteration, evaluations, best_value, mesh_size, improved,
    /// held_out_mean, held_out_min, held_out_max (the held-out columns only on the last row).
    #[arg(long, value_name = "H.csv")]
    pub history: Option<PathBuf>,
    /// Print one JSON object {"objective", "region", "noise_dbw", "seed", "evaluations",
    /// "iterations", "restarts", "stop_reason" ("mesh" or "budget": how the last search ended),
    /// "converged", "first_search_converged_at" (evaluations, or null), "start_value",
    /// "best_value", "held_out": {"mean", "min", "max", "seeds"}, "constraints_satisfied",
    /// "elapsed_s"} (F1 in 1/V, positions in mm, axes in degrees); the Cramer-Rao forms add
    /// "monte_carlo_held_out": {"objective", "mean", "min", "max", "seeds"}, their Monte-Carlo
    /// counterpart on the held-out seeds, and the combined ones "weights".
    #[arg(long)]
    pub json: bool,
}

const OPTIMIZE_HELP: &str = "\
Search: generalised pattern search over the 8x5 coil shifts (eq. 10), positions in mm and angles
in degrees under one mesh size (angle shifts bounded by +-360 deg). Each iteration polls +- every
coordinate (80 points, in parallel) plus 20 seeded two-coordinate search points, in a seeded
order, tries the combined step of all improving coordinates, then doubles the mesh on success and
halves it on failure (at most 256). The Monte-Carlo forms poll in batches of 32 and stop at the
first batch that improves (--poll-batch), need a gain of 3e-4 of the value (--min-rel-decrease)
and do not restart (--restarts): from preset b, F2 converges after about 10^4 evaluations. Points outside the bounds are clipped to them; points that break a
constraint are rejected unevaluated. A search stops when the mesh falls below --min-mesh; then,
while evaluations are left, up to --restarts new searches start from the best layout with one coil
moved at random (seeded), and a better result replaces the best. It all stops after --max-evals
evaluations, or when --restart-patience restarts in a row gained less than 1e-4 of the best
value (restarts that stopped paying).
Held-out figures: after the search, the best layout's objective under 5 fresh noise seeds
(SEED+1 ... SEED+5): a Monte-Carlo optimum partly fits its seed's noise, and the held-out mean is
what it is worth on new noise. A deterministic objective reports its value for each.
6-DOF sensors (a layout with [[sensor.coil]] tables): every objective but max-voltage uses the
6-DOF sensor over the 726 test poses with roll = yaw, and the orientation terms add the roll:
expected-axis is sqrt(mean tr S_w), S_w the CRLB covariance of the rotation vector (the mean
coil axis's angular variance plus the roll's), min-axis-rmse the RMS rotation angle of the 6-DOF
solves (axis and roll error together), and combined / min-combined weigh those in degrees.

";

/// The options' limits and ranges, checked before the work (README "Limits", "Valid ranges").
fn check_options(args: &Args, n_coils: usize) -> Result<()> {
    use crate::sim::size_limits::{EVALUATIONS, POLL_BATCH, RESTARTS};
    use crate::sim::valid_range::{
        MESH_EXPANSION, MESH_MM_DEG, MIN_REL_DECREASE, RESTART_RADIUS_MM,
    };
    if let Some(n) = args.max_evals {
        EVALUATIONS.check(n as u64)?;
        if n == 0 {
            anyhow::bail!("--max-evals: must be at least 1");
        }
    }
    if let Some(n) = args.restarts {
        RESTARTS.check(n as u64)?;
    }
    if let Some(k) = args.restart_coils
        && !(1..=n_coils).contains(&k)
    {
        anyhow::bail!("--restart-coils: {k} is outside 1 to {n_coils} (the coils of the layout)");
    }
    if let Some(r) = args.restart_radius_mm {
        RESTART_RADIUS_MM.check_field("--restart-radius-mm", r)?;
    }
    MESH_MM_DEG.check_field("--initial-mesh", args.initial_mesh)?;
    MESH_MM_DEG.check_field("--min-mesh", args.min_mesh)?;
    if let Some(f) = args.mesh_expansion {
        MESH_EXPANSION.check_field("--mesh-expansion", f)?;
    }
    if let Some(d) = args.min_rel_decrease {
        MIN_REL_DECREASE.check_field("--min-rel-decrease", d)?;
    }
    if let Some(b) = args.poll_batch {
        POLL_BATCH.check(b as u64)?;
    }
    if args.min_mesh > args.initial_mesh {
        anyhow::bail!(
            "--min-mesh: {} is larger than --initial-mesh {}",
            args.min_mesh,
            args.initial_mesh
        );
    }
    Ok(())
}

fn history_rows(
    history: &[OptimizerRecord],
    objective: Objective,
    held_out: &HeldOut,
) -> Vec<Vec<String>> {
    let last = history.len().saturating_sub(1);
    history
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut row = vec![
                r.iteration.to_string(),
                r.evaluations.to_string(),
                objective.display_value(r.best_value).to_string(),
                r.mesh_size.to_string(),
                r.improved.to_string(),
            ];
            for v in [held_out.mean(), held_out.min(), held_out.max()] {
                row.push(if i == last {
                    objective.display_value(v).to_string()
                } else {
                    String::new()
                });
            }
            row
        })
        .collect()
}

fn held_out_json(objective: Objective, h: &HeldOut) -> serde_json::Value {
    serde_json::json!({
        "mean": json_num(objective.display_value(h.mean())),
        "min": json_num(objective.display_value(h.min())),
        "max": json_num(objective.display_value(h.max())),
        "seeds": h.seeds,
    })
}

/// Runs `emtsim optimize`.
pub fn run(args: &Args) -> Result<()> {
    let start_time = Instant::now();
    super::output_path::check_output("--out", &args.out)?;
    super::output_path::check_optional_output("--history", args.history.as_deref())?;
    let objective = weighted_objective(args.objective, args.weights)?;
    let noise = noise_model(args.noise_dbw)?;
    let start = args.layout.load()?;
    super::common::note_coils_only(
        &start,
        "optimize",
        "its objectives are the paper's, of the coils with white noise",
    );
    check_options(args, start.coils.len())?;
    let mut options = OptimizerOptions::for_objective(objective);
    options.noise = noise;
    if let Some(n) = args.max_evals {
        options.max_evals = n;
    }
    options.seed = args.seed;
    options.initial_mesh = args.initial_mesh;
    options.min_mesh = args.min_mesh;
    options.max_mesh = options.max_mesh.max(args.initial_mesh);
    if let Some(f) = args.mesh_expansion {
        options.expansion = f;
    }
    if let Some(b) = args.poll_batch {
        options.poll_batch = b;
    }
    if let Some(d) = args.min_rel_decrease {
        options.min_rel_decrease = d;
    }
    if let Some(n) = args.restarts {
        options.restarts = n;
    }
    if let Some(k) = args.restart_coils {
        options.restart_coils = k;
    }
    if let Some(r) = args.restart_radius_mm {
        options.restart_radius_mm = r;
    }
    if let Some(n) = args.restart_patience {
        options.restart_patience = n;
    }
    let mut optimizer = LayoutOptimizer::new(&start, objective, args.region, options)
        .with_context(|| format!("cannot optimise layout {}", start.name))?;
    let unit = objective.display_unit();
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
            objective.display_value(r.best_value),
            r.mesh_size
        ));
        true
    })?;
    bar.finish_and_clear();
    let best = optimizer.best_layout();
    let held_out = optimizer
        .held_out()
        .context("cannot evaluate the best layout on the held-out seeds")?;
    let monte_carlo = optimizer
        .held_out_monte_carlo()
        .transpose()
        .context("cannot evaluate the best layout's Monte-Carlo counterpart")?;
    save_layout(&best, &args.out)?;
    if let Some(path) = &args.history {
        let header: Vec<String> = [
            "iteration",
            "evaluations",
            "best_value",
            "mesh_size",
            "improved",
            "held_out_mean",
            "held_out_min",
            "held_out_max",
        ]
        .map(String::from)
        .to_vec();
        write_rows(
            path,
            &header,
            history_rows(optimizer.history(), objective, &held_out),
        )?;
    }
    let violations = optimizer.constraints().violations(&best);
    let elapsed = start_time.elapsed().as_secs_f64();
    let shown = |v: f64| objective.display_value(v);
    let stop = match optimizer.stop_reason() {
        Some(StopReason::MeshConverged) => "mesh",
        _ => "budget",
    };
    if args.json {
        let mut v = super::common::with_model(
            serde_json::json!({
                "objective": objective.name(),
                "region": args.region.name(),
                "noise_dbw": args.noise_dbw,
                "seed": args.seed,
                "evaluations": optimizer.evaluations(),
                "iterations": optimizer.history().len() - 1,
                "restarts": optimizer.restarts_done(),
                "stop_reason": stop,
                "converged": stop == "mesh",
                "first_search_converged_at": optimizer.first_search_converged_at(),
                "start_value": json_num(shown(optimizer.start_value())),
                "best_value": json_num(shown(optimizer.best_value())),
                "held_out": held_out_json(objective, &held_out),
                "constraints_satisfied": violations.is_empty(),
                "elapsed_s": elapsed,
            }),
            &start,
        );
        if let Some((mc, h)) = &monte_carlo {
            let mut m = held_out_json(*mc, h);
            m["objective"] = mc.name().into();
            v["monte_carlo_held_out"] = m;
        }
        if let Some(w) = objective.weights() {
            v["weights"] = serde_json::json!({ "position": w.position, "axis": w.axis });
        }
        print_json(&v)?;
    } else {
        println!(
            "layout {} -> {}: objective {}, region {}",
            start.name,
            args.out.display(),
            objective,
            args.region
        );
        println!("start value {:.6} {unit}", shown(optimizer.start_value()));
        println!("best value  {:.6} {unit}", shown(optimizer.best_value()));
        println!(
            "held out    {:.6} {unit} mean, {:.6} to {:.6} (seeds {:?})",
            shown(held_out.mean()),
            shown(held_out.min()),
            shown(held_out.max()),
            held_out.seeds
        );
        if let Some((mc, h)) = &monte_carlo {
            println!(
                "{mc} held out {:.6} {} mean, {:.6} to {:.6}",
                mc.display_value(h.mean()),
                mc.display_unit(),
                mc.display_value(h.min()),
                mc.display_value(h.max())
            );
        }
        println!(
            "{} evaluations in {} iterations, {} restarts, stopped on the {}{}, {elapsed:.1} s",
            optimizer.evaluations(),
            optimizer.history().len() - 1,
            optimizer.restarts_done(),
            if stop == "mesh" {
                "mesh"
            } else {
                "evaluation budget"
            },
            if optimizer.restarts_stopped_early() {
                " (restarts stopped paying)"
            } else {
                ""
            }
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
