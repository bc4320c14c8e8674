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

/// The 1-based line on which the record at `pos` of `bytes` begins. The `csv` crate gives the
/// first record after empty lines the position of the first of them (BurntSushi/rust-csv#208:
/// a bad value on line 6 after three empty lines was reported on line 3), so its line is found
/// by stepping over the line ends from there.
fn record_line(bytes: &[u8], pos: &csv::Position) -> usize {
    let mut line = pos.line() as usize;
    let mut at = pos.byte() as usize;
    while let Some(&b) = bytes.get(at) {
        match b {
            b'\n' => line += 1,
            // `\r\n` is one line end, counted at its `\n`; a lone `\r` ends a line too.
            b'\r' if bytes.get(at + 1) != Some(&b'\n') => line += 1,
            b'\r' => {}
            _ => break,
        }
        at += 1;
    }
    line
}

/// Reads a CSV of finite numbers with exactly the header `expected`; rows of f64.
pub fn read_numeric_csv(path: &Path, expected: &[String]) -> Result<Vec<Vec<f64>>> {
    Ok(read_numeric_rows(path, expected, &[])?.to_rows())
}

/// The rows of a numeric CSV file: values row-major, `width` per row, and the 1-based line of
/// each row.
#[derive(Clone, Debug)]
pub struct NumericRows {
    /// The values, row-major.
    pub values: Vec<f64>,
    /// Values per row (the header's length).
    pub width: usize,
    /// The line of each row; `None` when row `j` is on line `j + 2` (a plain file).
    lines: Option<Vec<usize>>,
}

impl NumericRows {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.values.len() / self.width.max(1)
    }

    /// Whether there are no rows (never, for a file that was read: it is an error).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Row `j`.
    pub fn row(&self, j: usize) -> &[f64] {
        &self.values[j * self.width..(j + 1) * self.width]
    }

    /// The 1-based line of row `j` in its file.
    pub fn line(&self, j: usize) -> usize {
        self.lines.as_ref().map_or(j + 2, |l| l[j])
    }

    /// The rows as vectors.
    pub fn to_rows(&self) -> Vec<Vec<f64>> {
        self.values
            .chunks(self.width.max(1))
            .map(<[f64]>::to_vec)
            .collect()
    }
}

/// Reads a CSV of finite numbers with the header `expected`, column `k` checked against
/// `ranges[k]` where given.
///
/// A file in the plain form emtsim writes is parsed in parallel chunks
/// ([`super::csv_fast_path::parse_numeric`]) and its values checked against the size limit and
/// the ranges; any other file, and every bad one, is read again by the `csv` crate path
/// (`read_csv_lines`), which names the line and field of an error. Both give the same values.
pub fn read_numeric_rows(
    path: &Path,
    expected: &[String],
    ranges: &[&super::valid_range::ValidRange],
) -> Result<NumericRows> {
    let width = expected.len();
    let bytes = std::fs::read(path).map_err(|source| SimError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if width > 0
        && let Some(values) = super::csv_fast_path::parse_numeric(&bytes, expected)
        && super::size_limits::CSV_ROWS
            .check((values.len() / width) as u64)
            .is_ok()
        && values
            .chunks_exact(width)
            .all(|row| row.iter().zip(ranges).all(|(&v, r)| r.check(v).is_ok()))
    {
        return Ok(NumericRows {
            values,
            width,
            lines: None,
        });
    }
    let rows = read_csv_lines(path, &bytes, expected, ranges)?;
    let lines = rows.iter().map(|(l, _)| *l).collect();
    Ok(NumericRows {
        values: rows.into_iter().flat_map(|(_, r)| r).collect(),
        width,
        lines: Some(lines),
    })
}

/// The rows of `bytes`, the contents of the file `path`, as [`read_numeric_csv`] gives them,
/// with each row's 1-based line, and column `k` checked against `ranges[k]` where given (the
/// error names the file, line and column, in the file's units). This is the `csv` crate path:
/// every error message of the numeric files comes from here.
fn read_csv_lines(
    path: &Path,
    bytes: &[u8],
    expected: &[String],
    ranges: &[&super::valid_range::ValidRange],
) -> Result<Vec<(usize, Vec<f64>)>> {
    // Flexible: a row of another width reaches the check below, whose message names the
    // columns, instead of the crate's "found record with 4 fields, but the previous record…".
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(bytes);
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
            Ok(r) => r.position().map_or(i + 2, |p| record_line(bytes, p)),
            Err(e) => e.position().map_or(i + 2, |p| record_line(bytes, p)),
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
                format!(
                    "{} fields, expected {} ({})",
                    rec.len(),
                    expected.len(),
                    expected.join(",")
                ),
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
    let rows = read_pose_rows(path)?;
    Ok(rows
        .values
        .chunks_exact(5)
        .map(|r| Pose::from_mm_deg(r[0], r[1], r[2], r[3], r[4]))
        .collect())
}

/// The header of a poses file and the range of each of its columns ([`super::valid_range`]).
pub fn pose_columns() -> (Vec<String>, [&'static super::valid_range::ValidRange; 5]) {
    use super::valid_range::{ANGLE_DEG, POSITION_MM};
    let header = POSES_HEADER.iter().map(|s| s.to_string()).collect();
    let ranges = [
        &POSITION_MM,
        &POSITION_MM,
        &POSITION_MM,
        &ANGLE_DEG,
        &ANGLE_DEG,
    ];
    (header, ranges)
}

/// The rows of a poses file (mm, degrees) with their lines, every value within its range.
fn read_pose_rows(path: &Path) -> Result<NumericRows> {
    let (header, ranges) = pose_columns();
    read_numeric_rows(path, &header, &ranges)
}

/// [`read_poses`] with the 1-based line of each pose, for errors that concern one pose.
pub fn read_poses_with_lines(path: &Path) -> Result<Vec<(usize, Pose)>> {
    let rows = read_pose_rows(path)?;
    Ok((0..rows.len())
        .map(|j| {
            let r = rows.row(j);
            (
                rows.line(j),
                Pose::from_mm_deg(r[0], r[1], r[2], r[3], r[4]),
            )
        })
        .collect())
}

/// Reads a voltages file with one column per coil (`u1_v,…`), each within
/// [`super::valid_range::VOLTAGE_V`].
pub fn read_voltages(path: &Path, n_coils: usize) -> Result<Vec<Vec<f64>>> {
    Ok(read_voltage_rows(path, n_coils)?.to_rows())
}

/// [`read_voltages`] as [`NumericRows`] (row-major, with lines).
pub fn read_voltage_rows(path: &Path, n_coils: usize) -> Result<NumericRows> {
    let ranges = vec![&super::valid_range::VOLTAGE_V; n_coils];
    read_numeric_rows(path, &voltage_header(n_coils), &ranges)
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

/// The error of a file that would hold a non-finite number (the same text as [`write_rows`]'s).
fn non_finite_error(line: usize, column: &str, v: f64) -> std::io::Error {
    std::io::Error::other(format!(
        "line {line}, column {column}: {v} is not a finite number; nothing was written"
    ))
}

/// The first non-finite value of `n_rows` rows (`row(j)` gives row `j`'s numbers as (header
/// index, value)): the error naming its line and column, in the lowest row.
fn first_non_finite<F, I>(header: &[String], n_rows: usize, row: F) -> Option<std::io::Error>
where
    F: Fn(usize) -> I + Sync + Send,
    I: IntoIterator<Item = (usize, f64)>,
{
    use rayon::prelude::*;
    (0..n_rows)
        .into_par_iter()
        .find_first(|&j| row(j).into_iter().any(|(_, v)| !v.is_finite()))
        .and_then(|j| {
            row(j)
                .into_iter()
                .find(|(_, v)| !v.is_finite())
                .map(|(k, v)| non_finite_error(j + 2, header.get(k).map_or("?", String::as_str), v))
        })
}

/// Writes `n_rows` rows under `header`, atomically, formatting in parallel chunks while the
/// finished ones are written ([`super::csv_fast_path::format_chunk`],
/// [`super::ordered_pipeline`]): `row(j, buf)` appends row `j` (comma-separated, no
/// line end). The bytes are those of [`write_rows`] for the same fields; the caller quotes text
/// fields as the `csv` crate would ([`push_text`]) and checks that every number is finite first.
fn write_rows_fast<F>(path: &Path, header: &[String], n_rows: usize, row: F) -> Result<()>
where
    F: Fn(usize, &mut Vec<u8>) + Sync,
{
    use super::csv_fast_path::{format_chunk, format_chunks};
    // Chunks formatted on the worker threads while this one writes the finished ones in order.
    write_atomic(path, |w| {
        w.write_all(header.join(",").as_bytes())?;
        w.write_all(b"\n")?;
        super::ordered_pipeline::run_ordered(
            format_chunks(n_rows),
            |c| format_chunk(c, n_rows, &row),
            |_, chunk| w.write_all(&chunk),
        )
    })
}

/// Appends `values` comma-separated, as the writers of this module format a row of numbers.
pub fn push_fields(buf: &mut Vec<u8>, values: &[f64]) {
    for (i, &v) in values.iter().enumerate() {
        if i > 0 {
            buf.push(b',');
        }
        push_f64(buf, v);
    }
}

/// Appends a text field as the `csv` crate writes it: in double quotes (with inner quotes
/// doubled) when it holds a comma, a quote or a line end, as it is otherwise.
fn push_text(buf: &mut Vec<u8>, text: &str) {
    if text.contains([',', '"', '\n', '\r']) {
        buf.push(b'"');
        buf.extend_from_slice(text.replace('"', "\"\"").as_bytes());
        buf.push(b'"');
    } else {
        buf.extend_from_slice(text.as_bytes());
    }
}

/// Writes a poses file.
pub fn write_poses(path: &Path, poses: &[Pose]) -> Result<()> {
    let header: Vec<String> = POSES_HEADER.iter().map(|s| s.to_string()).collect();
    if let Some(e) = first_non_finite(&header, poses.len(), |j| {
        poses[j].to_mm_deg().into_iter().enumerate()
    }) {
        return write_atomic(path, |_| Err(e));
    }
    write_rows_fast(path, &header, poses.len(), |j, buf| {
        push_fields(buf, &poses[j].to_mm_deg());
    })
}

/// Writes a voltages file.
pub fn write_voltages(path: &Path, voltages: &[Vec<f64>]) -> Result<()> {
    let n = voltages.first().map_or(0, Vec::len);
    if n == 0 || voltages.iter().any(|r| r.len() != n) {
        return write_rows(
            path,
            &voltage_header(n),
            voltages
                .iter()
                .map(|r| r.iter().map(|&v| num(v)).collect::<Vec<_>>()),
        );
    }
    let header = voltage_header(n);
    if let Some(e) = first_non_finite(&header, voltages.len(), |j| {
        voltages[j].iter().copied().enumerate()
    }) {
        return write_atomic(path, |_| Err(e));
    }
    write_rows_fast(path, &header, voltages.len(), |j, buf| {
        push_fields(buf, &voltages[j]);
    })
}

/// Writes rows of `width` numbers from row-major `values` under `header` (`header.len() ==
/// width`), formatted in parallel; a non-finite value is an error and nothing is written.
pub fn write_numeric_flat(path: &Path, header: &[String], values: &[f64]) -> Result<()> {
    let width = header.len();
    if width == 0 || !values.len().is_multiple_of(width) {
        return Err(SimError::invalid(
            "rows",
            format!(
                "{} values do not fill rows of {width} columns",
                values.len()
            ),
        ));
    }
    let n_rows = values.len() / width;
    if let Some(e) = first_non_finite(header, n_rows, |j| {
        values[j * width..(j + 1) * width]
            .iter()
            .copied()
            .enumerate()
    }) {
        return write_atomic(path, |_| Err(e));
    }
    write_rows_fast(path, header, n_rows, |j, buf| {
        push_fields(buf, &values[j * width..(j + 1) * width])
    })
}

/// Writes a voltages file from row-major values, `n_coils` per row.
pub fn write_voltages_flat(path: &Path, n_coils: usize, voltages: &[f64]) -> Result<()> {
    if n_coils == 0 {
        return write_voltages(path, &[]);
    }
    write_numeric_flat(path, &voltage_header(n_coils), voltages)
}

/// The fields of a solved row of a solves file: its numbers (the pose, then the residual, in
/// the header's order), its iterations and whether it converged.
pub type SolvedFields<const N: usize> = ([f64; N], usize, bool);

/// [`SolvedFields`] of a 5-DOF solve ([`SOLVE_HEADER`]).
pub fn solve_fields(s: &SolveReport) -> SolvedFields<6> {
    let p = s.pose.to_mm_deg();
    (
        [p[0], p[1], p[2], p[3], p[4], s.residual_v],
        s.iterations,
        s.converged,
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
    write_solve_rows(path, &header, solves, solve_fields)
}

/// Writes a solves file under `header` (the numbers of [`SolvedFields`], then `iterations`,
/// `converged`, `reason`), atomically, for 5- and 6-DOF solves alike: a solved row (`fields`)
/// with an empty reason, a row that could not be solved (`Err(reason)`) with empty numbers, 0
/// iterations, `false` and the reason. A non-finite number writes nothing; the error names its
/// line and column.
pub fn write_solve_rows<T: Sync, const N: usize>(
    path: &Path,
    header: &[String],
    solves: &[std::result::Result<T, String>],
    fields: impl Fn(&T) -> SolvedFields<N> + Sync,
) -> Result<()> {
    if let Some(e) = first_non_finite(header, solves.len(), |j| {
        let values: Vec<(usize, f64)> = match &solves[j] {
            Ok(s) => fields(s).0.into_iter().enumerate().collect(),
            Err(_) => Vec::new(),
        };
        values
    }) {
        return write_atomic(path, |_| Err(e));
    }
    write_rows_fast(path, header, solves.len(), |j, buf| match &solves[j] {
        Ok(s) => push_solved_fields(buf, &fields(s)),
        Err(reason) => push_unsolved_fields(buf, N, reason),
    })
}

/// The fields of a row of a solves file that could not be solved: `numbers` empty numbers (the
/// pose and the residual), 0 iterations, not converged, and `reason` (on one line), without its
/// line end.
pub fn push_unsolved_fields(buf: &mut Vec<u8>, numbers: usize, reason: &str) {
    buf.extend(std::iter::repeat_n(b',', numbers));
    buf.extend_from_slice(b"0,false,");
    push_text(buf, &reason.replace(['\n', '\r'], " "));
}

/// The fields of a solved row of a solves file (the reason empty), without its line end:
/// [`write_solve_rows`]'s and the streamed `emtsim solve`'s. The caller sees that every number
/// is finite ([`solved_is_finite`]).
pub fn push_solved_fields<const N: usize>(buf: &mut Vec<u8>, f: &SolvedFields<N>) {
    push_fields(buf, &f.0);
    buf.push(b',');
    push_usize(buf, f.1);
    buf.push(b',');
    push_bool(buf, f.2);
    buf.push(b',');
}

/// Whether every number of a solved row is finite (a file holds no NaN or inf).
pub fn solved_is_finite<const N: usize>(f: &SolvedFields<N>) -> bool {
    f.0.iter().all(|v| v.is_finite())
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

/// [`accuracy_row`]'s numbers in column order (the last column, `converged`, is not a number).
fn accuracy_numbers(p: &PoseResult) -> [f64; 13] {
    let t = p.truth.to_mm_deg();
    let e = p.solve.pose.to_mm_deg();
    [
        t[0],
        t[1],
        t[2],
        t[3],
        t[4],
        e[0],
        e[1],
        e[2],
        e[3],
        e[4],
        p.errors.position_m * 1e3,
        p.errors.orientation_rad.to_degrees(),
        p.errors.axis_rad.to_degrees(),
    ]
}

/// Writes the accuracy report of a sweep.
pub fn write_accuracy(path: &Path, results: &[PoseResult]) -> Result<()> {
    let header: Vec<String> = ACCURACY_HEADER.iter().map(|s| s.to_string()).collect();
    write_numbers_and_flag(
        path,
        &header,
        results.len(),
        |j| accuracy_numbers(&results[j]),
        |j| results[j].solve.converged,
    )
}

/// Writes `n_rows` rows of `N` numbers (`numbers(j)`) and a last boolean column (`flag(j)`)
/// under `header`, atomically, formatted in parallel: the bytes of [`write_rows`] for the same
/// fields. A non-finite number is an error naming its line and column, and nothing is written.
pub fn write_numbers_and_flag<const N: usize>(
    path: &Path,
    header: &[String],
    n_rows: usize,
    numbers: impl Fn(usize) -> [f64; N] + Sync + Send,
    flag: impl Fn(usize) -> bool + Sync,
) -> Result<()> {
    if let Some(e) = first_non_finite(header, n_rows, |j| numbers(j).into_iter().enumerate()) {
        return write_atomic(path, |_| Err(e));
    }
    write_rows_fast(path, header, n_rows, |j, buf| {
        push_fields(buf, &numbers(j));
        buf.push(b',');
        push_bool(buf, flag(j));
    })
}
