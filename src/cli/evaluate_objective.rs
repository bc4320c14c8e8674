//! `emtsim evaluate-objective`: the layout-optimisation objective of one layout (paper eqs. 9,
//! 12), so any two layouts compare on it, and whether it satisfies each region's constraints.

use super::common::{LayoutSource, json_num, print_json};
use crate::experiments::layout_constraints::{LayoutConstraints, Region};
use crate::experiments::layout_objective::{DEFAULT_OBJECTIVE_SEED, Objective, evaluate_objective};
use anyhow::Result;

/// Options of `emtsim evaluate-objective`.
#[derive(clap::Args, Debug)]
#[command(after_help = OBJECTIVE_HELP)]
pub struct Args {
    #[command(flatten)]
    pub layout: LayoutSource,
    /// max-voltage: F1 = 1/mean|U| over the 2178 poses (eq. 9, 1/V); min-rmse: F2 = position
    /// RMSE over the 726 test poses at -100 dBW with noise from --seed (eq. 12, mm).
    #[arg(long, value_name = "OBJECTIVE")]
    pub objective: Objective,
    /// Seed of F2's noise (one stream per pose, as `emtsim accuracy`).
    #[arg(long, default_value_t = DEFAULT_OBJECTIVE_SEED)]
    pub seed: u64,
    /// Print one JSON object {"objective", "value"} (F1 in 1/V, F2 in mm).
    #[arg(long)]
    pub json: bool,
}

/// The help text on objectives and constraints shared by `optimize` and `evaluate-objective`.
pub const OBJECTIVE_HELP: &str = "\
Objectives (paper section 3.3):
  max-voltage  F1 = 1 / mean|U|, the mean over the 726 test positions x 3 sensor axes (z, x, y)
               = 2178 poses and over all channels of the absolute voltage (eq. 9), in 1/V.
  min-rmse     F2 = sqrt(mean E_p^2), the position RMSE over the 726 test poses (eq. 12), in mm;
               -100 dBW noise drawn once from --seed (pose j: stream j), each pose solved from the
               truth with the SPEC retries -- the RMS that `emtsim accuracy --seed S` reports.
Constraints (eq. 11; distances with 0.05 mm tolerance, half Table 1's 0.1 mm resolution):
  coil centres at least L_min = sqrt(R_t^2 + (D_t/2)^2) = 21.2 mm apart; each coil centre at least
  L_min from the test-volume box [-250,250] x [-250,250] x [50,550] mm;
  region box:    x, y in [-500, 500] mm, z in [0, 70] mm (a planar field generator);
  region volume: x, y in [-600, 600] mm, z in [-100, 700] mm.";

/// Runs `emtsim evaluate-objective`.
pub fn run(args: &Args) -> Result<()> {
    let layout = args.layout.load()?;
    let value = evaluate_objective(&layout, args.objective, args.seed)?;
    let shown = args.objective.display_value(value);
    if args.json {
        return print_json(&serde_json::json!({
            "objective": args.objective.name(), "value": json_num(shown),
            "model": layout.model_name(),
        }));
    }
    println!(
        "layout {}: {} = {shown:.6} {}",
        layout.name,
        args.objective,
        args.objective.display_unit()
    );
    if args.objective == Objective::MinRmse {
        println!("(-100 dBW noise, seed {})", args.seed);
    }
    for region in Region::ALL {
        let violations = LayoutConstraints::for_region(region, &layout).violations(&layout);
        if violations.is_empty() {
            println!("region {region}: all constraints satisfied");
        } else {
            println!(
                "region {region}: {} constraint(s) violated",
                violations.len()
            );
            for v in violations {
                println!("  {v}");
            }
        }
    }
    Ok(())
}
