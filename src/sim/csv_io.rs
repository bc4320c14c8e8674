//! The CSV formats (README "File formats"): poses, voltages, solve output and accuracy reports.
//! Lengths in mm, angles in degrees, voltages in volts. Readers check the header exactly and name
//! the file, line and column of any bad value; writers write whole files atomically.

use super::accuracy_sweep::PoseResult;
use super::atomic_write::write_atomic;
use super::error::{Result, SimError};
use super::pose::Pose;
use super::pose_solver::SolveReport;
use std::io::Write;
use std::path::Path;

/// Header of a poses file.
pub const POSES_HEADER: [&str; 5] = ["x_mm", "y_mm", "z_mm", "phi_deg", "theta_deg"];
/// Header of a solve output file.
pub const SOLVE_HEADER: [&str; 9] = [
    "x_mm",
    "y_mm",
    "z_mm",
    "phi_deg",
    "theta_deg",
    "residual_v",
    "iterations",
    "converged",
    "reason",
];
/// Header of an accuracy report.
pub const ACCURACY_HEADER: [&str; 14] = [
    "x_mm",
    "y_mm",
    "z_mm",
    "phi_deg",
    "theta_deg",
    "est_x_mm",
    "est_y_mm",
    "est_z_mm",
    "est_phi_deg",
    "est_theta_deg",
    "pos_err_mm",
    "ori_err_deg",
    "axis_err_deg",
    "converged",
];

/// The voltage header `u1_v, …, u{n}_v`.
pub fn voltage_header(n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("u{i}_v")).collect()
}

fn file_err(path: &Path, line: usize, field: &str, reason: impl Into<String>) -> SimError {
    SimError::File {
        path: path.to_path_buf(),
        line,
        field: field.into(),
        reason: reason.into(),
    }
}

/// Reads a CSV of finite numbers with exactly the header `expected`; rows of f64.
pub fn read_numeric_csv(path: &Path, expected: &[String]) -> Result<Vec<Vec<f64>>> {
    Ok(read_csv_lines(path, expected, &[])?
        .into_iter()
        .map(|(_, r)| r)
        .collect())
}

/// [`read_numeric_csv`] with each row's 1-based line, and column `k` checked against
/// `ranges[k]` where given (the error names the file, line and column, in the file's units).
pub fn read_csv_lines(
    path: &Path,
    expected: &[String],
    ranges: &[&super::valid_range::ValidRange],
) -> Result<Vec<(usize, Vec<f64>)>> {
    let file = std::fs::File::open(path).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(file);
    let header = reader
        .headers()
        .map_err(|e| file_err(path, 1, "header", e.to_string()))?
        .clone();
    let got: Vec<&str> = header.iter().collect();
    if got != expected.iter().map(String::as_str).collect::<Vec<_>>() {
        return Err(file_err(
            path,
            1,
            "header",
            format!(
                "expected '{}', found {}",
                expected.join(","),
                super::error::quote(&got.join(","))
            ),
        ));
    }
    let mut rows = Vec::new();
    for (i, rec) in reader.records().enumerate() {
        let line = match &rec {
            Ok(r) => r.position().map_or(i + 2, |p| p.line() as usize),
            Err(e) => e.position().map_or(i + 2, |p| p.line() as usize),
        };
        let rec = rec.map_err(|e| {
            file_err(
                path,
                line,
                "row",
                super::error::shorten_quotes(&e.to_string()),
            )
        })?;
        super::size_limits::CSV_ROWS
            .check(i as u64 + 1)
            .map_err(|e| file_err(path, line, "row", e.to_string()))?;
        if rec.len() != expected.len() {
            return Err(file_err(
                path,
                line,
                "row",
                format!("{} fields, expected {}", rec.len(), expected.len()),
            ));
        }
        let mut row = Vec::with_capacity(rec.len());
        for (k, (field, name)) in rec.iter().zip(expected).enumerate() {
            let v: f64 = field.parse().map_err(|_| {
                file_err(
                    path,
                    line,
                    name,
                    format!("{} is not a number", super::error::quote(field)),
                )
            })?;
            if !v.is_finite() {
                return Err(file_err(
                    path,
                    line,
                    name,
                    format!("{} is not a finite number", super::error::quote(field)),
                ));
            }
            if let Some(r) = ranges.get(k) {
                r.check(v)
                    .map_err(|reason| file_err(path, line, name, reason))?;
            }
            row.push(v);
        }
        rows.push((line, row));
    }
    if rows.is_empty() {
        return Err(file_err(
            path,
            2,
            "row",
            "the file has a header but no data rows",
        ));
    }
    Ok(rows)
}

/// Reads a poses file (`x_mm,y_mm,z_mm,phi_deg,theta_deg`); every value within its range of
/// [`super::valid_range`].
pub fn read_poses(path: &Path) -> Result<Vec<Pose>> {
    Ok(read_poses_with_lines(path)?
        .into_iter()
        .map(|(_, p)| p)
        .collect())
}

/// [`read_poses`] with the 1-based line of each pose, for errors that concern one pose.
pub fn read_poses_with_lines(path: &Path) -> Result<Vec<(usize, Pose)>> {
    use super::valid_range::{ANGLE_DEG, POSITION_MM};
    let header: Vec<String> = POSES_HEADER.iter().map(|s| s.to_string()).collect();
    let ranges = [
        &POSITION_MM,
        &POSITION_MM,
        &POSITION_MM,
        &ANGLE_DEG,
        &ANGLE_DEG,
    ];
    Ok(read_csv_lines(path, &header, &ranges)?
        .into_iter()
        .map(|(line, r)| (line, Pose::from_mm_deg(r[0], r[1], r[2], r[3], r[4])))
        .collect())
}

/// Reads a voltages file with one column per coil (`u1_v,…`), each within
/// [`super::valid_range::VOLTAGE_V`].
pub fn read_voltages(path: &Path, n_coils: usize) -> Result<Vec<Vec<f64>>> {
    let ranges = vec![&super::valid_range::VOLTAGE_V; n_coils];
    Ok(read_csv_lines(path, &voltage_header(n_coils), &ranges)?
        .into_iter()
        .map(|(_, r)| r)
        .collect())
}

fn csv_writer(w: &mut dyn Write) -> csv::Writer<&mut dyn Write> {
    csv::WriterBuilder::new().from_writer(w)
}

fn to_io(e: csv::Error) -> std::io::Error {
    std::io::Error::other(e)
}

/// Writes rows of numbers under a header, atomically. Numbers use Rust's shortest round-trip form.
pub fn write_rows<I, R>(path: &Path, header: &[String], rows: I) -> Result<()>
where
    I: IntoIterator<Item = R>,
    R: IntoIterator<Item = String>,
{
    write_atomic(path, |w| {
        let mut wr = csv_writer(w);
        wr.write_record(header).map_err(to_io)?;
        for (i, r) in rows.into_iter().enumerate() {
            for (k, cell) in r.into_iter().enumerate() {
                // No file holds NaN or inf: a non-finite number is a bug upstream, and the
                // file is not written (the write fails, the old file stays).
                if matches!(cell.as_str(), "NaN" | "inf" | "-inf") {
                    return Err(std::io::Error::other(format!(
                        "line {}, column {}: {cell} is not a finite number; nothing was written",
                        i + 2,
                        header.get(k).map_or("?", String::as_str)
                    )));
                }
                wr.write_field(&cell).map_err(to_io)?;
            }
            wr.write_record(None::<&[u8]>).map_err(to_io)?;
        }
        wr.flush()
    })
}

fn num(v: f64) -> String {
    format!("{v}")
}

/// Writes a poses file.
pub fn write_poses(path: &Path, poses: &[Pose]) -> Result<()> {
    let header: Vec<String> = POSES_HEADER.iter().map(|s| s.to_string()).collect();
    write_rows(path, &header, poses.iter().map(|p| p.to_mm_deg().map(num)))
}

/// Writes a voltages file.
pub fn write_voltages(path: &Path, voltages: &[Vec<f64>]) -> Result<()> {
    let n = voltages.first().map_or(0, Vec::len);
    write_rows(
        path,
        &voltage_header(n),
        voltages
            .iter()
            .map(|r| r.iter().map(|&v| num(v)).collect::<Vec<_>>()),
    )
}

/// Writes the solve output (`x_mm,…,residual_v,iterations,converged,reason`): a solved row with
/// an empty reason; a row that could not be solved (`Err(reason)`) with empty pose and residual,
/// 0 iterations, `false` and the reason.
pub fn write_solves(
    path: &Path,
    solves: &[std::result::Result<SolveReport, String>],
) -> Result<()> {
    let header: Vec<String> = SOLVE_HEADER.iter().map(|s| s.to_string()).collect();
    write_rows(
        path,
        &header,
        solves.iter().map(|s| match s {
            Ok(s) => {
                let mut r: Vec<String> = s.pose.to_mm_deg().map(num).to_vec();
                r.push(num(s.residual_v));
                r.push(s.iterations.to_string());
                r.push(s.converged.to_string());
                r.push(String::new());
                r
            }
            Err(reason) => {
                let mut r = vec![String::new(); 6];
                r.push("0".into());
                r.push("false".into());
                r.push(reason.replace(['\n', '\r'], " "));
                r
            }
        }),
    )
}

/// One accuracy-report row: true pose, estimate, errors (mm, degrees), converged.
pub fn accuracy_row(p: &PoseResult) -> Vec<String> {
    let mut r: Vec<String> = p.truth.to_mm_deg().map(num).to_vec();
    r.extend(p.solve.pose.to_mm_deg().map(num));
    r.push(num(p.errors.position_m * 1e3));
    r.push(num(p.errors.orientation_rad.to_degrees()));
    r.push(num(p.errors.axis_rad.to_degrees()));
    r.push(p.solve.converged.to_string());
    r
}

/// Writes the accuracy report of a sweep.
pub fn write_accuracy(path: &Path, results: &[PoseResult]) -> Result<()> {
    let header: Vec<String> = ACCURACY_HEADER.iter().map(|s| s.to_string()).collect();
    write_rows(path, &header, results.iter().map(accuracy_row))
}
