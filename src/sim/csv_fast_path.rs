//! The fast path of the numeric CSV files: parsing and formatting in parallel chunks of lines.
//!
//! Reading: the whole file is read once and split at line ends into chunks parsed on all threads.
//! The fast path accepts only the plain form emtsim itself writes — the exact header, `\n` or
//! `\r\n` line ends, fields that `str::parse::<f64>` reads as they are (sign, digits, point,
//! exponent: no space, no quote), the expected number of fields, finite values — and then gives
//! exactly what the `csv` crate path gives (the same `str::parse::<f64>` on the same bytes). Anything else (quotes, spaces, blank lines, bad numbers, a short row, no rows)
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
pub const PARSE_CHUNK_BYTES: usize = 1 << 18;

/// Parses `bytes` (a whole file) as a header equal to `expected` joined by commas and rows of
/// `expected.len()` finite numbers. Returns the values row-major, or `None` when the file is not in
/// the plain form described in the module documentation.
pub fn parse_numeric(bytes: &[u8], expected: &[String]) -> Option<Vec<f64>> {
    let ncols = expected.len();
    let chunks = plain_chunks(bytes, expected)?;
    // Each chunk parses straight into its part of one buffer (its rows counted first), so the
    // values are neither gathered per chunk nor copied together afterwards.
    let rows: Vec<usize> = chunks.par_iter().map(|c| rows_in(c)).collect();
    let mut out = vec![0.0; rows.iter().sum::<usize>().checked_mul(ncols)?];
    let mut parts = Vec::with_capacity(chunks.len());
    let mut rest = &mut out[..];
    for &r in &rows {
        let (part, tail) = rest.split_at_mut(r * ncols);
        parts.push(part);
        rest = tail;
    }
    let ok = chunks
        .par_iter()
        .zip(parts)
        .all(|(c, part)| parse_chunk_into(c, ncols, part).is_some());
    (ok && !out.is_empty()).then_some(out)
}

/// The lines of a chunk of whole lines (the last one possibly without its `\n`): its rows,
/// once it parses.
pub fn rows_in(chunk: &[u8]) -> usize {
    line_ends_in(chunk) + usize::from(!chunk.ends_with(b"\n"))
}

/// The `\n` bytes of `bytes`, counted in byte-wide sums over 128-byte pieces (a count into a
/// `usize` per byte vectorises four bytes an instruction; a byte-wide sum, sixteen).
fn line_ends_in(bytes: &[u8]) -> usize {
    let mut pieces = bytes.chunks_exact(128);
    let whole: usize = (&mut pieces)
        .map(|p| {
            let in_piece = p
                .iter()
                .fold(0u8, |n, &b| n.wrapping_add(u8::from(b == b'\n')));
            usize::from(in_piece)
        })
        .sum();
    whole + pieces.remainder().iter().filter(|&&b| b == b'\n').count()
}

/// The body of `bytes` (a whole file) after a header equal to `expected` joined by commas, cut
/// into chunks of whole lines of about [`PARSE_CHUNK_BYTES`] each, in order; `None` when the
/// header differs or no byte follows it. The chunks are not checked: [`parse_chunk`] does that.
pub fn plain_chunks<'a>(bytes: &'a [u8], expected: &[String]) -> Option<Vec<&'a [u8]>> {
    let header_end = bytes.iter().position(|&c| c == b'\n')?;
    if !is_plain_header(&bytes[..header_end], expected) {
        return None;
    }
    let body = &bytes[header_end + 1..];
    if body.is_empty() {
        return None;
    }
    // Chunk boundaries just after a '\n'.
    let mut chunks = Vec::new();
    let mut at = 0;
    while at < body.len() {
        let target = (at + PARSE_CHUNK_BYTES).min(body.len());
        let end = match body[target..].iter().position(|&c| c == b'\n') {
            Some(i) => target + i + 1,
            None => body.len(),
        };
        chunks.push(&body[at..end]);
        at = end;
    }
    Some(chunks)
}

/// Whether `line` (the first line of a file, without its `\n`) is the header `expected` joined
/// by commas, as the plain form requires (a `\r` before the `\n` allowed).
pub fn is_plain_header(line: &[u8], expected: &[String]) -> bool {
    strip_cr(line).is_some_and(|h| !h.is_empty() && header_matches(h, expected))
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

/// The rows of a chunk of [`plain_chunks`]: `ncols` finite numbers a line, row-major, or `None`
/// when a line is not in the plain form of the module documentation.
///
/// One pass over the bytes: the chunk is checked as UTF-8 once, and each field between commas
/// and line ends goes to `str::parse::<f64>` as it is. That parser itself admits only what the
/// plain form allows — an optional sign, digits, one point, an exponent — or a text that reads
/// to a non-finite value (`inf`, `NaN`), refused here; so a space, a quote, a stray `\r` or any
/// other byte in a field makes the parse fail and the chunk `None`, as the byte check before it
/// did (stop 26: the check and a UTF-8 check per field were a third of the parse's time).
pub fn parse_chunk(chunk: &[u8], ncols: usize) -> Option<Vec<f64>> {
    let mut out = Vec::with_capacity(chunk.len() / 8);
    each_value(chunk, ncols, |v| out.push(v))?;
    Some(out)
}

/// [`parse_chunk`] into `out`, which the chunk's values must fill exactly.
fn parse_chunk_into(chunk: &[u8], ncols: usize, out: &mut [f64]) -> Option<()> {
    let mut at = 0;
    let mut room = true;
    each_value(chunk, ncols, |v| match out.get_mut(at) {
        Some(o) => {
            *o = v;
            at += 1;
        }
        None => room = false,
    })?;
    (room && at == out.len()).then_some(())
}

/// Calls `put` with every value of a chunk in order (see [`parse_chunk`]); `None` when a line is
/// not in the plain form.
#[inline]
fn each_value(chunk: &[u8], ncols: usize, mut put: impl FnMut(f64)) -> Option<()> {
    let text = std::str::from_utf8(chunk).ok()?;
    let bytes = text.as_bytes();
    let mut start = 0;
    let mut in_row = 0;
    let mut field = |f: &str, in_row: &mut usize| -> Option<()> {
        let v: f64 = f.parse().ok()?;
        *in_row += 1;
        v.is_finite().then(|| put(v))
    };
    // The delimiters found by `memchr`'s vectorised search (a field is ~20 bytes: a byte loop
    // spent half of this function's time on its compare-and-branch per byte).
    for i in memchr::memchr2_iter(b',', b'\n', bytes) {
        if bytes[i] == b',' {
            field(&text[start..i], &mut in_row)?;
        } else {
            // A `\r\n` line end: the field ends before the `\r`.
            let end = if i > start && bytes[i - 1] == b'\r' {
                i - 1
            } else {
                i
            };
            field(&text[start..end], &mut in_row)?;
            if std::mem::take(&mut in_row) != ncols {
                return None;
            }
        }
        start = i + 1;
    }
    if start < bytes.len() {
        // The last line of the file without its line end.
        let end = bytes.len() - usize::from(bytes.ends_with(b"\r"));
        field(&text[start..end], &mut in_row)?;
        if in_row != ncols {
            return None;
        }
    }
    Some(())
}

/// Formats `n_rows` rows in parallel: `row(j, buf)` appends row `j` without its line end. Returns
/// the chunks' bytes in row order, each row ended by `\n` (the `csv` crate's terminator).
pub fn format_rows<F>(n_rows: usize, row: F) -> Vec<Vec<u8>>
where
    F: Fn(usize, &mut Vec<u8>) + Sync,
{
    (0..format_chunks(n_rows))
        .into_par_iter()
        .map(|c| format_chunk(c, n_rows, &row))
        .collect()
}

/// How many chunks [`format_chunk`] cuts `n_rows` rows into.
pub fn format_chunks(n_rows: usize) -> usize {
    n_rows.div_ceil(FORMAT_CHUNK_ROWS)
}

/// Chunk `c` of [`format_rows`]: its rows formatted by `row`, each ended by `\n`.
pub fn format_chunk<F>(c: usize, n_rows: usize, row: &F) -> Vec<u8>
where
    F: Fn(usize, &mut Vec<u8>),
{
    let rows = c * FORMAT_CHUNK_ROWS..((c + 1) * FORMAT_CHUNK_ROWS).min(n_rows);
    let mut buf = Vec::with_capacity(rows.len() * 64);
    for j in rows {
        row(j, &mut buf);
        buf.push(b'\n');
    }
    buf
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The piecewise count against a plain count, over lengths across the 128-byte pieces and
    /// pieces made only of line ends (a byte-wide sum must not wrap).
    #[test]
    fn line_ends_counted_in_pieces_match_a_plain_count() {
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut byte = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            [b'\n', b',', b'1', b'\r'][(state % 4) as usize]
        };
        for len in (0..600).chain([1000, 4096, 4097]) {
            let bytes: Vec<u8> = (0..len).map(|_| byte()).collect();
            let plain = bytes.iter().filter(|&&b| b == b'\n').count();
            assert_eq!(line_ends_in(&bytes), plain, "length {len}");
        }
        for len in [127, 128, 129, 256, 300] {
            assert_eq!(line_ends_in(&vec![b'\n'; len]), len);
            assert_eq!(rows_in(&vec![b'\n'; len]), len);
        }
        assert_eq!(rows_in(b"1,2\n3,4"), 2);
        assert_eq!(rows_in(b"1,2\n3,4\n"), 2);
    }
}
