//! The accuracy experiment with a 6-DOF sensor (docs/MODEL.md "Beyond the paper"): every pose solved from the
//! truth (as the paper's Table 3 sweeps do), errors in position, rotation angle and roll.
//!
//! The 6-DOF test poses of a 5-DOF test volume ([`poses6_of`]) keep each pose's position and
//! axis and add a roll equal to its yaw: `R = Rz(φ) Ry(θ) Rz(φ)`, so the paper's 726 poses sweep
//! the roll through the full circle as they sweep the axis.

use crate::sim::csv_io::write_numbers_and_flag;
use crate::sim::error_metrics::Stats;
use crate::sim::measurement_simulator::MeasurementSimulator;
use crate::sim::pose_solver::SolverOptions;
use crate::sim::pose6::{Pose6, Pose6Errors};
use crate::sim::pose6_solver::{Solve6Report, solve6};
use crate::sim::sensor_coils::SensorCoilPlacement;
use crate::sim::{ForwardModel, Layout, NoiseModel, SimError, TestVolume};
use rayon::prelude::*;

/// The 6-DOF poses of a test volume (module documentation).
pub fn poses6_of(volume: &TestVolume) -> Vec<Pose6> {
    volume
        .poses
        .iter()
        .map(|p| Pose6::from_zyz(p.position, p.phi, p.theta, p.phi))
        .collect()
}

/// One pose of the sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose6Result {
    /// The true pose.
    pub truth: Pose6,
    /// The solve.
    pub solve: Solve6Report,
    /// Its errors.
    pub errors: Pose6Errors,
}

/// Statistics of a 6-DOF sweep in display units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accuracy6Summary {
    /// Position error, mm.
    pub position_mm: Stats,
    /// Rotation angle of `R_est R_trueᵀ`, degrees.
    pub rotation_deg: Stats,
    /// |roll error| about the mean coil axis, degrees.
    pub roll_deg: Stats,
    /// Solves that did not converge (included in the statistics).
    pub failed: usize,
}

impl Accuracy6Summary {
    /// The summary of `results`.
    pub fn of(results: &[Pose6Result]) -> Self {
        let pick =
            |f: &dyn Fn(&Pose6Result) -> f64| Stats::of(&results.iter().map(f).collect::<Vec<_>>());
        Self {
            position_mm: pick(&|r| r.errors.position_m * 1e3),
            rotation_deg: pick(&|r| r.errors.rotation_rad.to_degrees()),
            roll_deg: pick(&|r| r.errors.roll_rad.abs().to_degrees()),
            failed: results.iter().filter(|r| !r.solve.converged).count(),
        }
    }
}

/// Solves every pose of `poses` from the truth with the noise of pose j (seed, stream j), in
/// parallel (the result does not depend on the number of threads). The measurement is the
/// layout's true system ([`MeasurementSimulator::measure6_in_phase`]: its distorters, and its
/// `[electronics]` chain where `noise` is not `None`), the solve the tracker's undistorted model
/// with the convergence test of the noise in use. Errors for a layout without a 6-DOF sensor or
/// a sensor coil on a transmitter centre.
pub fn accuracy6(
    layout: &Layout,
    poses: &[Pose6],
    noise: NoiseModel,
    seed: u64,
) -> Result<Vec<Pose6Result>, SimError> {
    let sim = MeasurementSimulator::new(layout, noise, seed)?;
    accuracy6_with(layout, &sim, poses)
}

/// [`accuracy6`] with the measurement `sim` of `layout` (its noise and seed).
pub fn accuracy6_with(
    layout: &Layout,
    sim: &MeasurementSimulator,
    poses: &[Pose6],
) -> Result<Vec<Pose6Result>, SimError> {
    accuracy6_with_progress(layout, sim, poses, |_, _| true)
}

/// [`accuracy6_with`] in chunks of 128 poses (each in parallel, pose j on noise stream j as
/// before), calling `progress(done, total)` after each; false cancels with
/// [`SimError::Cancelled`]. The same results.
pub fn accuracy6_with_progress(
    layout: &Layout,
    sim: &MeasurementSimulator,
    poses: &[Pose6],
    mut progress: impl FnMut(usize, usize) -> bool,
) -> Result<Vec<Pose6Result>, SimError> {
    let mut out = Vec::with_capacity(poses.len());
    for (c, chunk) in poses.chunks(128).enumerate() {
        out.extend(accuracy6_chunk(layout, sim, chunk, c * 128)?);
        if !progress(out.len(), poses.len()) {
            return Err(SimError::Cancelled);
        }
    }
    Ok(out)
}

/// The poses of `poses`, the first on noise stream `first`.
fn accuracy6_chunk(
    layout: &Layout,
    sim: &MeasurementSimulator,
    poses: &[Pose6],
    first: usize,
) -> Result<Vec<Pose6Result>, SimError> {
    let coils = &layout.sensor_coils;
    let mean_axis = SensorCoilPlacement::sensor_mean_axis(coils, "a 6-DOF sweep")?;
    let model = ForwardModel::new(layout)?;
    let options = SolverOptions::for_noise_sigma(sim.solver_sigma_v());
    let m = model.n_coils() * coils.len();
    poses
        .par_iter()
        .enumerate()
        .map(|(k, truth)| {
            let j = first + k;
            let mut u = vec![0.0; m];
            sim.measure6_in_phase(sim.noise, sim.seed, coils, truth, j as u64, &mut u)?;
            let solve = solve6(&model, coils, &u, truth, options)?;
            Ok(Pose6Result {
                truth: *truth,
                solve,
                errors: Pose6Errors::between(truth, &solve.pose, mean_axis),
            })
        })
        .collect()
}

/// Header of the 6-DOF accuracy report: the true pose, the estimate, the errors and
/// `converged`.
pub const ACCURACY6_HEADER: [&str; 18] = [
    "x_mm",
    "y_mm",
    "z_mm",
    "qw",
    "qx",
    "qy",
    "qz",
    "est_x_mm",
    "est_y_mm",
    "est_z_mm",
    "est_qw",
    "est_qx",
    "est_qy",
    "est_qz",
    "pos_err_mm",
    "rot_err_deg",
    "roll_err_deg",
    "converged",
];

/// Writes the 6-DOF accuracy report ([`ACCURACY6_HEADER`]) of a sweep (atomically, formatted in
/// parallel).
pub fn write_accuracy6(path: &std::path::Path, results: &[Pose6Result]) -> Result<(), SimError> {
    let header: Vec<String> = ACCURACY6_HEADER.iter().map(|s| s.to_string()).collect();
    let numbers = |j: usize| {
        let r = &results[j];
        let (t, e) = (r.truth.to_mm_quat(), r.solve.pose.to_mm_quat());
        let mut row = [0.0; 17];
        row[..7].copy_from_slice(&t);
        row[7..14].copy_from_slice(&e);
        row[14] = r.errors.position_m * 1e3;
        row[15] = r.errors.rotation_rad.to_degrees();
        row[16] = r.errors.roll_rad.to_degrees();
        row
    };
    write_numbers_and_flag(path, &header, results.len(), numbers, |j| {
        results[j].solve.converged
    })
}

/// The two-coil sensor of `presets/b-6dof.toml` (axes ±5° from the sensor z axis, 4 mm apart).
pub fn reference_sensor_coils() -> Result<Vec<SensorCoilPlacement>, SimError> {
    let layout = crate::sim::layout_file::parse_layout(
        include_str!("../../presets/b-6dof.toml"),
        std::path::Path::new("presets/b-6dof.toml"),
    )?;
    Ok(layout.sensor_coils)
}

/// Table 3 for a 6-DOF sensor: every preset a–h with the sensor `coils`, the paper's 726 test
/// poses with roll ([`poses6_of`]), −100 dBW, noise `seed`. Returns `(preset id, summary)` in
/// the paper's order.
pub fn table3_6dof(
    coils: &[SensorCoilPlacement],
    seed: u64,
) -> Result<Vec<(String, Accuracy6Summary)>, SimError> {
    let poses = poses6_of(&TestVolume::paper());
    crate::sim::presets::preset_ids()
        .map(|id| {
            let layout = Layout {
                sensor_coils: coils.to_vec(),
                ..crate::sim::presets::preset(id)?
            };
            let results = accuracy6(&layout, &poses, NoiseModel::Dbw(-100.0), seed)?;
            Ok((id.to_string(), Accuracy6Summary::of(&results)))
        })
        .collect()
}
