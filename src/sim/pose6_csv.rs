//! The CSV files of 6-DOF sensors (README "6-DOF sensors"): poses `x_mm,y_mm,z_mm,qw,qx,qy,qz`,
//! voltages with one column per sensor coil and transmitter, `u<c>_<i>_v` (sensor coil c,
//! transmitter i, both 1-based, coil-major), and the solve output.

use super::csv_io::{
    NumericRows, SolvedFields, read_numeric_rows, write_numeric_flat, write_solve_rows,
};
use super::error::{Result, SimError};
use super::pose6::{POSE6_HEADER, Pose6};
use super::pose6_solver::Solve6Report;
use super::valid_range::{POSITION_MM, QUATERNION, VOLTAGE_V, ValidRange};
use std::path::Path;

/// Header of a 6-DOF solve output file (as the 5-DOF one, a row that could not be solved has
/// empty numbers and its reason).
pub const SOLVE6_HEADER: [&str; 11] = [
    "x_mm",
    "y_mm",
    "z_mm",
    "qw",
    "qx",
    "qy",
    "qz",
    "residual_v",
    "iterations",
    "converged",
    "reason",
];

/// The voltage header of a 6-DOF sensor: `u1_1_v … u1_N_v, u2_1_v …`.
pub fn voltage6_header(sensor_coils: usize, transmitters: usize) -> Vec<String> {
    (1..=sensor_coils)
        .flat_map(|c| (1..=transmitters).map(move |i| format!("u{c}_{i}_v")))
        .collect()
}

/// The header of a 6-DOF poses file and the range of each of its columns
/// ([`super::valid_range`]).
pub fn pose6_columns() -> (Vec<String>, [&'static ValidRange; 7]) {
    let header = POSE6_HEADER.iter().map(|s| s.to_string()).collect();
    let q = &QUATERNION;
    (
        header,
        [&POSITION_MM, &POSITION_MM, &POSITION_MM, q, q, q, q],
    )
}

/// Reads a 6-DOF poses file, every value within its range and each quaternion non-zero (it is
/// normalised). Errors name the file, line and column.
pub fn read_poses6(path: &Path) -> Result<Vec<Pose6>> {
    Ok(read_poses6_with_lines(path)?
        .into_iter()
        .map(|(_, p)| p)
        .collect())
}

/// [`read_poses6`] with the 1-based line of each pose, for errors that concern one pose.
pub fn read_poses6_with_lines(path: &Path) -> Result<Vec<(usize, Pose6)>> {
    let (header, ranges) = pose6_columns();
    let rows: NumericRows = read_numeric_rows(path, &header, &ranges)?;
    (0..rows.len())
        .map(|j| {
            let r = rows.row(j);
            let pose = Pose6::from_mm_quat(r.try_into().expect("7 columns")).map_err(|e| {
                let (field, reason) = match e {
                    SimError::InvalidValue { field, reason } => (field, reason),
                    e => ("qw".into(), e.to_string()),
                };
                SimError::File {
                    path: path.to_path_buf(),
                    line: rows.line(j),
                    field,
                    reason,
                }
            })?;
            Ok((rows.line(j), pose))
        })
        .collect()
}

/// Writes a 6-DOF poses file (atomically, formatted in parallel; a non-finite value is an error
/// and nothing is written).
pub fn write_poses6(path: &Path, poses: &[Pose6]) -> Result<()> {
    let header: Vec<String> = POSE6_HEADER.iter().map(|s| s.to_string()).collect();
    let values: Vec<f64> = poses.iter().flat_map(|p| p.to_mm_quat()).collect();
    write_numeric_flat(path, &header, &values)
}

/// Reads 6-DOF voltages (`u<c>_<i>_v` columns), each within [`VOLTAGE_V`], as [`NumericRows`]
/// (row-major, with lines).
pub fn read_voltage6_rows(
    path: &Path,
    sensor_coils: usize,
    transmitters: usize,
) -> Result<NumericRows> {
    let header = voltage6_header(sensor_coils, transmitters);
    read_numeric_rows(path, &header, &vec![&VOLTAGE_V; header.len()])
}

/// [`SolvedFields`] of a 6-DOF solve ([`SOLVE6_HEADER`]).
pub fn solve6_fields(s: &Solve6Report) -> SolvedFields<8> {
    let p = s.pose.to_mm_quat();
    (
        [p[0], p[1], p[2], p[3], p[4], p[5], p[6], s.residual_v],
        s.iterations,
        s.converged,
    )
}

/// Writes 6-DOF solves (atomically): a row that could not be solved (`Err(reason)`) with empty
/// numbers, 0 iterations, `false` and its reason, as the 5-DOF file
/// ([`super::csv_io::write_solves`]).
pub fn write_solves6(
    path: &Path,
    solves: &[std::result::Result<Solve6Report, String>],
) -> Result<()> {
    let header: Vec<String> = SOLVE6_HEADER.iter().map(|s| s.to_string()).collect();
    write_solve_rows(path, &header, solves, solve6_fields)
}
