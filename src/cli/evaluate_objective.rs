//! `emtsim evaluate-objective`: the layout-optimisation objective of one layout (paper eqs. 9,
//! 12), so any two layouts compare on it, and whether it satisfies each region's constraints.

use super::common::{LayoutSource, json_num, print_json};
use crate::experiments::layout_constraints::{LayoutConstraints, Region};
use crate::experiments::layout_objective::{
    DEFAULT_OBJECTIVE_SEED, Objective, ObjectiveWeights, evaluate_objective_with_noise,
};
use crate::sim::NoiseModel;
use anyhow::{Result, bail};

/// Options of `emtsim evaluate-objective`.
#[derive(clap::Args, Debug)]
#[command(after_help = OBJECTIVE_HELP)]
pub struct Args {
    #[command(flatten)]
    pub layout: LayoutSource,
    /// max-voltage (F1, eq. 9), min-rmse (F2, eq. 12), min-axis-rmse, min-combined,
    /// expected-rmse, expected-axis or combined; see below.
    #[arg(long, value_name = "OBJECTIVE")]
    pub objective: Objective,
    /// Weights of combined and min-combined: position per mm, axis per degree.
    #[arg(long, value_name = "position=W,axis=W")]
    pub weights: Option<ObjectiveWeights>,
    /// Noise per channel in dBW: the Monte-Carlo forms' noise, the CRLB forms' sigma.
    #[arg(long, default_value_t = crate::sim::constants::PAPER_NOISE_DBW, value_name = "DB",
        allow_hyphen_values = true)]
    pub noise_dbw: f64,
    /// Seed of the Monte-Carlo forms' noise (one stream per pose, as `emtsim accuracy`).
    #[arg(long, default_value_t = DEFAULT_OBJECTIVE_SEED)]
    pub seed: u64,
    /// Print one JSON object {"objective", "value", "unit"} (F1 in 1/V, positions in mm, axes in
    /// degrees).
    #[arg(long)]
    pub json: bool,
}

/// The help text on objectives and constraints shared by `optimize` and `evaluate-objective`.
pub const OBJECTIVE_HELP: &str = "\
Objectives (paper section 3.3, and beyond it):
  max-voltage    F1 = 1 / mean|U|, the mean over the 726 test positions x 3 sensor axes (z, x, y)
                 = 2178 poses and over all channels of the absolute voltage (eq. 9), in 1/V.
  min-rmse       F2 = sqrt(mean E_p^2), the position RMSE over the 726 test poses (eq. 12), mm;
                 noise at --noise-dbw (-100 dBW) drawn once from --seed (pose j: stream j), each
                 pose solved from the truth with the retries of `emtsim accuracy` -- the RMS that
                 `emtsim accuracy --seed S` reports. One noise realisation: an optimum fits it.
  min-axis-rmse  the RMS angle between true and estimated sensor axes over the same solves, deg.
  min-combined   W_pos * min-rmse (mm) + W_axis * min-axis-rmse (deg), --weights.
  expected-rmse  sqrt(mean over the 726 poses of sigma^2 tr P_pos), P_pos the position block of
                 (J^T J)^-1: the RMS of the Cramer-Rao position std at --noise-dbw, mm (the
                 `emtsim crlb` map's position_std_mm, RMS over the poses). Deterministic, no
                 solves, no seed. For an efficient estimator E[F2^2] = expected-rmse^2: it is
                 what F2 averaged over many seeds gives, valid while errors stay small against
                 the distances to the coils (the bound is first-order in the noise) and no solve
                 fails. Measured: the RMS of F2 over 20 seeds is within 5 % of it on every
                 preset (a: 0.95, though a's per-pose errors of up to 200 mm are far outside the
                 linear regime).
  expected-axis  the same for the axis: RMS of the Cramer-Rao axis std, deg.
  combined       W_pos * expected-rmse (mm) + W_axis * expected-axis (deg); --weights
                 position=1,axis=0.5 (the default): 2 deg of axis error weigh as 1 mm.
Constraints (eq. 11; distances with 0.05 mm tolerance, half Table 1's 0.1 mm resolution):
  coil centres at least L_min = sqrt(R_t^2 + (D_t/2)^2) = 21.2 mm apart; each coil centre at least
  L_min from the test-volume box [-250,250] x [-250,250] x [50,550] mm;
  region box:    x, y in [-500, 500] mm, z in [0, 70] mm (a planar field generator);
  region volume: x, y in [-600, 600] mm, z in [-100, 700] mm.";

/// Runs `emtsim evaluate-objective`.
pub fn run(args: &Args) -> Result<()> {
    let objective = weighted_objective(args.objective, args.weights)?;
    let noise = noise_model(args.noise_dbw)?;
    let layout = args.layout.load()?;
    super::common::note_coils_only(
        &layout,
        "evaluate-objective",
        "its objectives are the paper's, of the coils with white noise",
    );
    let value = evaluate_objective_with_noise(&layout, objective, args.seed, noise)?;
    let shown = objective.display_value(value);
    if args.json {
        let mut v = super::common::with_model(
            serde_json::json!({
                "objective": objective.name(),
                "value": json_num(shown),
                "unit": objective.display_unit(),
                "noise_dbw": args.noise_dbw,
            }),
            &layout,
        );
        if let Some(w) = objective.weights() {
            v["weights"] = serde_json::json!({ "position": w.position, "axis": w.axis });
        }
        if objective.is_monte_carlo() {
            v["seed"] = args.seed.into();
        }
        return print_json(&v);
    }
    println!(
        "layout {}: {} = {shown:.6} {}",
        layout.name,
        objective,
        objective.display_unit()
    );
    if objective.is_monte_carlo() {
        println!("({} dBW noise, seed {})", args.noise_dbw, args.seed);
    } else if objective.is_expected() {
        println!("(Cramer-Rao bound at {} dBW)", args.noise_dbw);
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

/// `objective` with `--weights` applied; an error when weights are given to an objective that
/// has none.
pub fn weighted_objective(
    objective: Objective,
    weights: Option<ObjectiveWeights>,
) -> Result<Objective> {
    match (weights, objective.weights()) {
        (Some(w), Some(_)) => Ok(objective.with_weights(w)),
        (Some(_), None) => bail!(
            "--weights: objective {objective} has no weights (only combined and min-combined)"
        ),
        (None, _) => Ok(objective),
    }
}

/// The noise model of `--noise-dbw` (finite).
pub fn noise_model(noise_dbw: f64) -> Result<NoiseModel> {
    if !noise_dbw.is_finite() {
        bail!("--noise-dbw: {noise_dbw} is not a finite number");
    }
    Ok(NoiseModel::Dbw(noise_dbw))
}
