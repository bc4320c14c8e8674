//! The layout objectives for a 6-DOF sensor (a layout with `[[sensor.coil]]` tables; issue 14
//! item 3): the orientation terms add the roll.
//!
//! Over the 726 test poses with roll ([`poses6_of`]: the paper's poses, roll equal to the yaw):
//! - the CRLB forms use the 6-DOF bound ([`crlb6_at`]): position variance `tr Σ_p`, orientation
//!   variance `tr Σ_ω` of the rotation vector (world frame), which is the mean coil axis's
//!   angular variance plus the roll's (`tr Σ_ω = (tr Σ_ω − mᵀΣ_ω m) + mᵀΣ_ω m`, `m` the world mean
//!   axis): `expected-axis = √(mean tr Σ_ω)`;
//! - the Monte-Carlo forms solve every pose with the 6-DOF solver from the truth ([`solve6`];
//!   noise of pose j from stream j over all `C·N` channels, as the 6-DOF accuracy sweep): the
//!   orientation error is the rotation angle of `R_est R_trueᵀ`, whose square is, to first order,
//!   the axis angle error's square plus the roll error's. A failed solve counts as 1 m and a right
//!   angle, as in the 5-DOF forms.
//!
//! F1 (`max-voltage`) does not involve the sensor's orientation and is left as it is.

use super::layout_objective::{FAILED_SOLVE_PENALTY_M, Objective};
use super::sixdof_accuracy::poses6_of;
use crate::sim::pose6::Pose6Errors;
use crate::sim::pose6_solver::{crlb6_at, solve6, voltages6};
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{ForwardModel, Layout, NoiseModel, SimError, SolverOptions, TestVolume};
use rayon::prelude::*;

/// The RMS position (m) and orientation (rad) figures of `objective` for the 6-DOF sensor of
/// `layout` (module documentation): `(F2-like, axis-like)` to be combined by the caller.
/// Errors without noise for the CRLB forms, at a singular bound or a pose on a coil.
pub fn figures6(
    objective: Objective,
    layout: &Layout,
    seed: u64,
    noise: NoiseModel,
) -> Result<(f64, f64), SimError> {
    let coils = &layout.sensor_coils;
    SensorCoilPlacement::check_all(coils)?;
    let mean_axis = SensorCoilPlacement::mean_axis(coils)
        .ok_or_else(|| SimError::invalid("sensor", "the coil axes cancel out"))?;
    let model = ForwardModel::new(&Layout {
        sensor_coils: Vec::new(),
        ..layout.clone()
    })?;
    let poses = poses6_of(&TestVolume::paper());
    let sigma = noise.sigma_v();
    let squares: Vec<(f64, f64)> = if objective.is_expected() {
        if !(sigma > 0.0 && sigma.is_finite()) {
            return Err(SimError::invalid(
                "noise",
                format!("{objective} needs noise (σ > 0): without it every bound is 0"),
            ));
        }
        poses
            .par_iter()
            .enumerate()
            .map(|(j, p)| {
                let c = crlb6_at(&model, coils, p, sigma)?.ok_or_else(|| {
                    SimError::invalid(
                        format!("pose {}", j + 1),
                        "no Cramér–Rao bound (singular Fisher matrix)",
                    )
                })?;
                let sq = |v: [f64; 3]| v.iter().map(|s| s * s).sum::<f64>();
                Ok((sq(c.position_m), sq(c.rotation_rad)))
            })
            .collect::<Result<_, SimError>>()?
    } else {
        let options = SolverOptions::for_noise_sigma(sigma);
        let m = model.n_coils() * coils.len();
        poses
            .par_iter()
            .enumerate()
            .map(|(j, truth)| {
                let mut u = vec![0.0; m];
                voltages6(&model, coils, truth, &mut u).map_err(|e| match e {
                    SimError::PoseOnCoil { coil, .. } => SimError::PoseOnCoil { pose: j, coil },
                    other => other,
                })?;
                noise.apply_indexed(&mut u, seed, j as u64);
                let r = solve6(&model, coils, &u, truth, options)?;
                let e = Pose6Errors::between(truth, &r.pose, mean_axis);
                let (p2, o2) = (e.position_m.powi(2), e.rotation_rad.powi(2));
                Ok(if r.converged {
                    (p2, o2)
                } else {
                    (
                        p2.max(FAILED_SOLVE_PENALTY_M.powi(2)),
                        o2.max(std::f64::consts::FRAC_PI_2.powi(2)),
                    )
                })
            })
            .collect::<Result<_, SimError>>()?
    };
    let n = squares.len() as f64;
    Ok((
        (squares.iter().map(|s| s.0).sum::<f64>() / n).sqrt(),
        (squares.iter().map(|s| s.1).sum::<f64>() / n).sqrt(),
    ))
}
