//! The fast path of the numeric CSV files: parsing and formatting in parallel chunks of lines.
//!
//! Reading: the whole file is read once and split at line ends into chunks parsed on all threads.
//! The fast path accepts only the plain form emtsim itself writes — the exact header, `\n` or
//! `\r\n` line ends, fields of `0-9 + - . e E` only, the expected number of fields, finite values
//! — and then gives exactly what the `csv` crate path gives (the same `str::parse::<f64>` on the
//! same bytes). Anything else (quotes, spaces, blank lines, bad numbers, a short row, no rows)
//! returns `None`, and the caller re-reads the file with the `csv` crate, whose path produces every
//! error message; so errors are unchanged and bad files cost nothing extra to get right.
//!
//! Writing: rows are formatted into one byte buffer per chunk on all threads
//! ([`super::float_format`], the bytes of `Display`), and the chunks are written in order.
//! Measured in `benches/core.rs` (`csv`) and `emtsim bench`.

use rayon::prelude::*;

/// Rows per parallel chunk when formatting.
const FORMAT_CHUNK_ROWS: usize = 4096;

/// Bytes per parallel chunk when parsing (cut at the next line end).
const PARSE_CHUNK_BYTES: usize = 1 << 18;

/// Parses `bytes` (a whole file) as a header equal to `expected` joined by commas and rows of
/// `expected.len()` finite numbers. Returns the values row-major, or `None` when the file is not in
/// the plain form described in the module documentation.
pub fn parse_numeric(bytes: &[u8], expected: &[String]) -> Option<Vec<f64>> {
    let ncols = expected.len();
    let header_end = bytes.iter().position(|&c| c == b'\n')?;
    let header = strip_cr(&bytes[..header_end])?;
    if header.is_empty() || !header_matches(header, expected) {
        return None;
    }
    let body = &bytes[header_end + 1..];
    if body.is_empty() {
        return None;
    }
    // Chunk boundaries just after a '\n'.
    let mut bounds = vec![0usize];
    let mut at = 0;
    while at < body.len() {
        let target = (at + PARSE_CHUNK_BYTES).min(body.len());
        let end = match body[target..].iter().position(|&c| c == b'\n') {
            Some(i) => target + i + 1,
            None => body.len(),
        };
        bounds.push(end);
        at = end;
    }
    let chunks: Vec<Option<Vec<f64>>> = bounds
        .par_windows(2)
        .map(|w| parse_chunk(&body[w[0]..w[1]], ncols))
        .collect();
    let mut out = Vec::with_capacity(chunks.iter().map(|c| c.as_ref().map_or(0, Vec::len)).sum());
    for c in chunks {
        out.extend_from_slice(&c?);
    }
    (!out.is_empty()).then_some(out)
}

fn header_matches(header: &[u8], expected: &[String]) -> bool {
    let mut fields = header.split(|&c| c == b',');
    expected.iter().all(|e| fields.next() == Some(e.as_bytes())) && fields.next().is_none()
}

/// A line without its `\r` (for `\r\n` ends); `None` when a `\r` appears anywhere else.
fn strip_cr(line: &[u8]) -> Option<&[u8]> {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    (!line.contains(&b'\r')).then_some(line)
}

fn parse_chunk(chunk: &[u8], ncols: usize) -> Option<Vec<f64>> {
    let mut out = Vec::with_capacity(chunk.len() / 8);
    for line in chunk.split_inclusive(|&c| c == b'\n') {
        let line = line.strip_suffix(b"\n").unwrap_or(line);
        let line = strip_cr(line)?;
        if line.is_empty() {
            return None;
        }
        let mut count = 0;
        for field in line.split(|&c| c == b',') {
            if field.is_empty()
                || !field
                    .iter()
                    .all(|&c| c.is_ascii_digit() || matches!(c, b'+' | b'-' | b'.' | b'e' | b'E'))
            {
                return None;
            }
            // Only ASCII bytes were accepted above, so this is valid UTF-8.
            let text = std::str::from_utf8(field).ok()?;
            let v: f64 = text.parse().ok()?;
            if !v.is_finite() {
                return None;
            }
            out.push(v);
            count += 1;
        }
        if count != ncols {
            return None;
        }
    }
    Some(out)
}

/// Formats `n_rows` rows in parallel: `row(j, buf)` appends row `j` without its line end. Returns
/// the chunks' bytes in row order, each row ended by `\n` (the `csv` crate's terminator).
pub fn format_rows<F>(n_rows: usize, row: F) -> Vec<Vec<u8>>
where
    F: Fn(usize, &mut Vec<u8>) + Sync,
{
    let n_chunks = n_rows.div_ceil(FORMAT_CHUNK_ROWS);
    (0..n_chunks)
        .into_par_iter()
        .map(|c| {
            let rows = c * FORMAT_CHUNK_ROWS..((c + 1) * FORMAT_CHUNK_ROWS).min(n_rows);
            let mut buf = Vec::with_capacity(rows.len() * 64);
            for j in rows {
                row(j, &mut buf);
                buf.push(b'\n');
            }
            buf
        })
        .collect()
}
