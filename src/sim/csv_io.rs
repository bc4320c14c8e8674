//! The CSV formats (README "File formats"): poses, voltages, solve output and accuracy reports.
//! Lengths in mm, angles in degrees, voltages in volts. Readers check the header exactly and name
//! the file, line and column of any bad value; writers write whole files atomically.

use super::accuracy_sweep::PoseResult;
use super::atomic_write::write_atomic;
use super::error::{Result, SimError};
use super::float_format::{push_bool, push_f64, push_usize};
use super::pose::Pose;
use super::pose_solver::SolveReport;
use std::io::Write;
use std::path::Path;

/// Header of a poses file.
pub const POSES_HEADER: [&str; 5] = ["x_mm", "y_mm", "z_mm", "phi_deg", "theta_deg"];
/// Header of a solve output file.
pub const SOLVE_HEADER: [&str; 8] = [
    "x_mm",
    "y_mm",
    "z_mm",
    "phi_deg",
    "theta_deg",
    "residual_v",
    "iterations",
    "converged",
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
    let flat = read_numeric_csv_flat(path, expected)?;
    Ok(flat
        .chunks(expected.len().max(1))
        .map(<[f64]>::to_vec)
        .collect())
}

/// [`read_numeric_csv`] with the values row-major in one vector (`expected.len()` per row).
///
/// A file in the plain form emtsim writes is parsed in parallel chunks
/// ([`super::csv_fast_path::parse_numeric`]); any other file, and every bad one, goes through the
/// `csv` crate, which names the line and field of an error.
pub fn read_numeric_csv_flat(path: &Path, expected: &[String]) -> Result<Vec<f64>> {
    if let Ok(bytes) = std::fs::read(path)
        && let Some(values) = super::csv_fast_path::parse_numeric(&bytes, expected)
    {
        return Ok(values);
    }
    Ok(read_numeric_csv_checked(path, expected)?
        .into_iter()
        .flatten()
        .collect())
}

/// The `csv` crate path of [`read_numeric_csv`]: every error message comes from here.
fn read_numeric_csv_checked(path: &Path, expected: &[String]) -> Result<Vec<Vec<f64>>> {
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
                "expected '{}', found '{}'",
                expected.join(","),
                got.join(",")
            ),
        ));
    }
    let mut rows = Vec::new();
    for (i, rec) in reader.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| file_err(path, line, "row", e.to_string()))?;
        if rec.len() != expected.len() {
            return Err(file_err(
                path,
                line,
                "row",
                format!("{} fields, expected {}", rec.len(), expected.len()),
            ));
        }
        let mut row = Vec::with_capacity(rec.len());
        for (field, name) in rec.iter().zip(expected) {
            let v: f64 = field
                .parse()
                .map_err(|_| file_err(path, line, name, format!("'{field}' is not a number")))?;
            if !v.is_finite() {
                return Err(file_err(
                    path,
                    line,
                    name,
                    format!("{field} is not a finite number"),
                ));
            }
            row.push(v);
        }
        rows.push(row);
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

/// Reads a poses file (`x_mm,y_mm,z_mm,phi_deg,theta_deg`).
pub fn read_poses(path: &Path) -> Result<Vec<Pose>> {
    let header: Vec<String> = POSES_HEADER.iter().map(|s| s.to_string()).collect();
    Ok(read_numeric_csv_flat(path, &header)?
        .chunks_exact(5)
        .map(|r| Pose::from_mm_deg(r[0], r[1], r[2], r[3], r[4]))
        .collect())
}

/// Reads a voltages file with one column per coil (`u1_v,…`).
pub fn read_voltages(path: &Path, n_coils: usize) -> Result<Vec<Vec<f64>>> {
    read_numeric_csv(path, &voltage_header(n_coils))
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
        for r in rows {
            wr.write_record(r).map_err(to_io)?;
        }
        wr.flush()
    })
}

fn num(v: f64) -> String {
    format!("{v}")
}

/// Writes `n_rows` rows under `header`, atomically, formatting in parallel chunks:
/// `row(j, buf)` appends row `j` (comma-separated, no line end). The bytes are those of
/// [`write_rows`] for the same fields (no field of these files needs quoting).
fn write_rows_fast<F>(path: &Path, header: &[String], n_rows: usize, row: F) -> Result<()>
where
    F: Fn(usize, &mut Vec<u8>) + Sync,
{
    let chunks = super::csv_fast_path::format_rows(n_rows, row);
    write_atomic(path, |w| {
        w.write_all(header.join(",").as_bytes())?;
        w.write_all(b"\n")?;
        for c in &chunks {
            w.write_all(c)?;
        }
        Ok(())
    })
}

/// Appends `values` comma-separated.
fn push_fields(buf: &mut Vec<u8>, values: &[f64]) {
    for (i, &v) in values.iter().enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        push_f64(buf, v);
    }
}

/// Writes a poses file.
pub fn write_poses(path: &Path, poses: &[Pose]) -> Result<()> {
    let header: Vec<String> = POSES_HEADER.iter().map(|s| s.to_string()).collect();
    write_rows_fast(path, &header, poses.len(), |j, buf| {
        push_fields(buf, &poses[j].to_mm_deg());
    })
}

/// Writes a voltages file.
pub fn write_voltages(path: &Path, voltages: &[Vec<f64>]) -> Result<()> {
    let n = voltages.first().map_or(0, Vec::len);
    if n == 0 {
        return write_rows(
            path,
            &voltage_header(n),
            voltages
                .iter()
                .map(|r| r.iter().map(|&v| num(v)).collect::<Vec<_>>()),
        );
    }
    write_rows_fast(path, &voltage_header(n), voltages.len(), |j, buf| {
        push_fields(buf, &voltages[j]);
    })
}

/// Writes a voltages file from row-major values, `n_coils` per row.
pub fn write_voltages_flat(path: &Path, n_coils: usize, voltages: &[f64]) -> Result<()> {
    if n_coils == 0 {
        return write_voltages(path, &[]);
    }
    write_rows_fast(
        path,
        &voltage_header(n_coils),
        voltages.len() / n_coils,
        |j, buf| push_fields(buf, &voltages[j * n_coils..(j + 1) * n_coils]),
    )
}

/// Writes the solve output (`x_mm,…,residual_v,iterations,converged`).
pub fn write_solves(path: &Path, solves: &[SolveReport]) -> Result<()> {
    let header: Vec<String> = SOLVE_HEADER.iter().map(|s| s.to_string()).collect();
    write_rows_fast(path, &header, solves.len(), |j, buf| {
        let s = &solves[j];
        push_fields(buf, &s.pose.to_mm_deg());
        buf.push(b',');
        push_f64(buf, s.residual_v);
        buf.push(b',');
        push_usize(buf, s.iterations);
        buf.push(b',');
        push_bool(buf, s.converged);
    })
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

/// [`accuracy_row`] appended to a byte buffer, comma-separated.
fn push_accuracy_row(buf: &mut Vec<u8>, p: &PoseResult) {
    push_fields(buf, &p.truth.to_mm_deg());
    buf.push(b',');
    push_fields(buf, &p.solve.pose.to_mm_deg());
    buf.push(b',');
    push_fields(
        buf,
        &[
            p.errors.position_m * 1e3,
            p.errors.orientation_rad.to_degrees(),
            p.errors.axis_rad.to_degrees(),
        ],
    );
    buf.push(b',');
    push_bool(buf, p.solve.converged);
}

/// Writes the accuracy report of a sweep.
pub fn write_accuracy(path: &Path, results: &[PoseResult]) -> Result<()> {
    let header: Vec<String> = ACCURACY_HEADER.iter().map(|s| s.to_string()).collect();
    write_rows_fast(path, &header, results.len(), |j, buf| {
        push_accuracy_row(buf, &results[j]);
    })
}
