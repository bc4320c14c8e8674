//! The CSV files of 6-DOF sensors (README "6-DOF sensors"): poses `x_mm,y_mm,z_mm,qw,qx,qy,qz`,
//! voltages with one column per sensor coil and transmitter, `u<c>_<i>_v` (sensor coil c,
//! transmitter i, both 1-based, coil-major), and the solve output.

use super::csv_io::{read_numeric_csv, write_rows};
use super::error::{Result, SimError};
use super::pose6::{POSE6_HEADER, Pose6};
use super::pose6_solver::Solve6Report;
use std::path::Path;

/// Header of a 6-DOF solve output file.
pub const SOLVE6_HEADER: [&str; 10] = [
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
];

/// The voltage header of a 6-DOF sensor: `u1_1_v … u1_N_v, u2_1_v …`.
pub fn voltage6_header(sensor_coils: usize, transmitters: usize) -> Vec<String> {
    (1..=sensor_coils)
        .flat_map(|c| (1..=transmitters).map(move |i| format!("u{c}_{i}_v")))
        .collect()
}

/// Reads a 6-DOF poses file. Errors name the file, line and column.
pub fn read_poses6(path: &Path) -> Result<Vec<Pose6>> {
    let header: Vec<String> = POSE6_HEADER.iter().map(|s| s.to_string()).collect();
    read_numeric_csv(path, &header)?
        .into_iter()
        .enumerate()
        .map(|(k, r)| {
            Pose6::from_mm_quat(r.try_into().expect("7 columns")).map_err(|e| SimError::File {
                path: path.to_path_buf(),
                line: k + 2,
                field: "qw".into(),
                reason: e.to_string(),
            })
        })
        .collect()
}

/// Writes a 6-DOF poses file (atomically).
pub fn write_poses6(path: &Path, poses: &[Pose6]) -> Result<()> {
    let header: Vec<String> = POSE6_HEADER.iter().map(|s| s.to_string()).collect();
    write_rows(
        path,
        &header,
        poses.iter().map(|p| p.to_mm_quat().map(|v| format!("{v}"))),
    )
}

/// Reads 6-DOF voltages (`u<c>_<i>_v` columns).
pub fn read_voltages6(
    path: &Path,
    sensor_coils: usize,
    transmitters: usize,
) -> Result<Vec<Vec<f64>>> {
    read_numeric_csv(path, &voltage6_header(sensor_coils, transmitters))
}

/// Writes 6-DOF voltages (atomically).
pub fn write_voltages6(
    path: &Path,
    sensor_coils: usize,
    transmitters: usize,
    voltages: &[Vec<f64>],
) -> Result<()> {
    write_rows(
        path,
        &voltage6_header(sensor_coils, transmitters),
        voltages
            .iter()
            .map(|r| r.iter().map(|v| format!("{v}")).collect::<Vec<_>>()),
    )
}

/// Writes 6-DOF solves (atomically).
pub fn write_solves6(path: &Path, solves: &[Solve6Report]) -> Result<()> {
    let header: Vec<String> = SOLVE6_HEADER.iter().map(|s| s.to_string()).collect();
    write_rows(
        path,
        &header,
        solves.iter().map(|s| {
            let mut r: Vec<String> = s.pose.to_mm_quat().map(|v| format!("{v}")).to_vec();
            r.push(format!("{}", s.residual_v));
            r.push(s.iterations.to_string());
            r.push(s.converged.to_string());
            r
        }),
    )
}

/// Appends a row of a 6-DOF solves file ([`SOLVE6_HEADER`]) with its line end: the bytes of
/// [`write_solves6`]'s row (numbers in their shortest round-trip form), for the streamed
/// `emtsim solve`. `false`, with nothing appended, where a number is not finite (a file holds
/// none; the whole-file writer then reports it).
pub fn push_solve6_row(buf: &mut Vec<u8>, s: &Solve6Report) -> bool {
    let pose = s.pose.to_mm_quat();
    if !(pose.iter().all(|v| v.is_finite()) && s.residual_v.is_finite()) {
        return false;
    }
    super::csv_io::push_fields(buf, &pose);
    buf.push(b',');
    super::float_format::push_f64(buf, s.residual_v);
    buf.push(b',');
    super::float_format::push_usize(buf, s.iterations);
    buf.push(b',');
    super::float_format::push_bool(buf, s.converged);
    buf.push(b'\n');
    true
}
