//! Row-by-row transforms of a numeric CSV into another, streamed: `emtsim forward` reads poses
//! and writes voltages without holding either file, and reading, parsing, computing,
//! formatting, writing and the disk's writeback all overlap.
//!
//! The input is read in blocks of whole lines (`LineBlocks`, about
//! [`PARSE_CHUNK_BYTES`] each); each block is parsed, checked, mapped and formatted on a worker
//! thread, and the calling thread writes the finished blocks in order into the temporary file of
//! an atomic write ([`super::ordered_pipeline`], [`super::early_writeback`]). This is a fast
//! path only: a file not in the plain form emtsim writes ([`super::csv_fast_path`]), a value out
//! of its range, too many rows, a row the map refuses (a pose on a coil) or an output that is not
//! a regular file (a FIFO or device is written in place, and a refused block would leave half a
//! file there) makes it give up before anything is renamed into place, and the caller takes its
//! whole-file path, whose checks name the file, line and field of the error, in the order they
//! have always been reported. The bytes written are those of the whole-file path
//! ([`super::csv_io`]) for the same rows.
//!
//! Measured on `emtsim forward --preset b` over 10⁶ poses (README "Speed").

use super::atomic_write::{WriteTarget, write_atomic, write_target};
use super::csv_fast_path::{PARSE_CHUNK_BYTES, is_plain_header, parse_chunk, rows_in};
use super::error::{Result, SimError};
use super::valid_range::ValidRange;
use std::io::Read;
use std::path::Path;

/// Why a stream gave up (the caller's whole-file path takes over).
#[derive(Debug)]
struct GaveUp;

impl std::fmt::Display for GaveUp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the streamed path gave up")
    }
}

impl std::error::Error for GaveUp {}

/// A block of whole lines of the body and the 0-based index of its first row; `None` where the
/// stream gives up (a read error, too many rows).
type Block = Option<(usize, Vec<u8>)>;

/// The body of a file after its header line, as blocks of whole lines of about `block_bytes`
/// (the last one possibly without its `\n`), each with the index of its first row. Every line is
/// counted as a row (a blank one makes its block fail to parse later).
struct LineBlocks<R> {
    reader: R,
    block_bytes: usize,
    /// What was read after the last line end of the block before.
    carry: Vec<u8>,
    rows: usize,
    done: bool,
}

impl<R: Read> LineBlocks<R> {
    /// Reads the header line of `reader`; `None` when the file has no line end or cannot be
    /// read. Returns the header (without its `\n`) and the blocks that follow it.
    fn open(reader: R, block_bytes: usize) -> Option<(Vec<u8>, Self)> {
        let mut blocks = Self {
            reader,
            block_bytes,
            carry: Vec::new(),
            rows: 0,
            done: false,
        };
        let mut first = blocks.read_block().ok()?;
        let end = first.iter().position(|&c| c == b'\n')?;
        // The rest of the first block, then what it carried, comes first in the body.
        let mut body = first.split_off(end + 1);
        body.append(&mut blocks.carry);
        blocks.carry = body;
        first.truncate(end);
        Some((first, blocks))
    }

    /// The carried bytes and at least `block_bytes` more (less at the end of the file), cut
    /// after the last line end among them; everything to the end at the end of the file.
    fn read_block(&mut self) -> std::io::Result<Vec<u8>> {
        let mut buf = std::mem::take(&mut self.carry);
        let mut scanned = 0;
        loop {
            // `read_to_end` fills the spare capacity without zeroing it first.
            let want = self.block_bytes as u64;
            let got = (&mut self.reader).take(want).read_to_end(&mut buf)?;
            if (got as u64) < want {
                self.done = true;
                return Ok(buf);
            }
            if let Some(last) = buf[scanned..].iter().rposition(|&c| c == b'\n') {
                self.carry = buf.split_off(scanned + last + 1);
                return Ok(buf);
            }
            // A line longer than a block: read on.
            scanned = buf.len();
        }
    }
}

impl<R: Read> Iterator for LineBlocks<R> {
    type Item = Block;

    fn next(&mut self) -> Option<Block> {
        let block = if self.done {
            std::mem::take(&mut self.carry)
        } else {
            match self.read_block() {
                Ok(b) => b,
                Err(_) => {
                    self.done = true;
                    self.carry.clear();
                    return Some(None);
                }
            }
        };
        if block.is_empty() {
            return None;
        }
        let first = self.rows;
        self.rows += rows_in(&block);
        if super::size_limits::CSV_ROWS
            .check(self.rows as u64)
            .is_err()
        {
            self.done = true;
            self.carry.clear();
            return Some(None);
        }
        Some(Some((first, block)))
    }
}

/// Streams the rows of `input` (header `expected`, column `k` within `ranges[k]`) through
/// `map_rows(first_row, values, out)` into `output` under `out_header`: `values` holds a block's
/// rows row-major (`expected.len()` a row), `first_row` the 0-based index of its first row in the
/// file, and `map_rows` appends the block's output lines (each ended by `\n`) to `out` or returns
/// `false` to give up. Returns `Ok(true)` when `output` was written, `Ok(false)` when the stream
/// gave up (see the module documentation; nothing was written then), and an error only for a
/// failed write of `output`.
pub fn stream_numeric_rows<F>(
    input: &Path,
    expected: &[String],
    ranges: &[&ValidRange],
    output: &Path,
    out_header: &[String],
    map_rows: F,
) -> Result<bool>
where
    F: Fn(usize, &[f64], &mut Vec<u8>) -> bool + Sync,
{
    let width = expected.len();
    if width == 0 || !matches!(write_target(output), Ok(WriteTarget::Replace(_))) {
        return Ok(false);
    }
    let Ok(file) = std::fs::File::open(input) else {
        return Ok(false);
    };
    let Some((header, blocks)) = LineBlocks::open(file, PARSE_CHUNK_BYTES) else {
        return Ok(false);
    };
    if !is_plain_header(&header, expected) {
        return Ok(false);
    }
    let mut blocks = blocks.peekable();
    if blocks.peek().is_none() {
        // A header and no rows: the whole-file path's error.
        return Ok(false);
    }
    let work = |_: usize, block: Block| -> Option<Vec<u8>> {
        let (first_row, bytes) = block?;
        let values = parse_chunk(&bytes, width)?;
        let in_range = values
            .chunks_exact(width)
            .all(|row| row.iter().zip(ranges).all(|(&v, r)| r.check(v).is_ok()));
        if !in_range {
            return None;
        }
        let mut out = Vec::with_capacity(bytes.len() * 2);
        map_rows(first_row, &values, &mut out).then_some(out)
    };
    let written = write_atomic(output, |w| {
        w.write_all(out_header.join(",").as_bytes())?;
        w.write_all(b"\n")?;
        super::ordered_pipeline::run_ordered_from(blocks, work, |_, out| match out {
            Some(bytes) => w.write_all(&bytes),
            None => Err(std::io::Error::other(GaveUp)),
        })
    });
    match written {
        Ok(()) => Ok(true),
        Err(SimError::Io { source, .. }) if source.get_ref().is_some_and(|e| e.is::<GaveUp>()) => {
            Ok(false)
        }
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The blocks hold every byte of the body once, in order, each cut after a line end (but
    /// the last), with the right first rows: for block sizes below, at and above the line
    /// length, lines longer than a block, and files with and without a final line end.
    #[test]
    fn line_blocks_cut_the_body_after_line_ends_and_count_its_rows() {
        for body in [
            "1,2\n33,44\n555,666\n7,8\n".to_string(),
            "1,2\n33,44\n555,666\n7,8".to_string(),
            (0..500)
                .map(|i| format!("{},{}\n", i, "9".repeat(i % 37)))
                .collect::<String>(),
        ] {
            let file = format!("a,b\n{body}");
            for block_bytes in [1, 2, 3, 5, 8, 64, 4096] {
                let (header, blocks) = LineBlocks::open(file.as_bytes(), block_bytes).unwrap();
                assert_eq!(header, b"a,b");
                let mut joined = Vec::new();
                let mut rows = 0;
                let blocks: Vec<_> = blocks.map(Option::unwrap).collect();
                for (k, (first, bytes)) in blocks.iter().enumerate() {
                    assert_eq!(*first, rows, "block size {block_bytes}");
                    assert!(!bytes.is_empty());
                    if k + 1 < blocks.len() {
                        assert!(bytes.ends_with(b"\n"), "block size {block_bytes}");
                    }
                    rows += bytes
                        .split(|&c| c == b'\n')
                        .filter(|l| !l.is_empty())
                        .count();
                    joined.extend_from_slice(bytes);
                }
                assert_eq!(joined, body.as_bytes(), "block size {block_bytes}");
                assert_eq!(rows, body.lines().count());
            }
        }
        // No line end at all: no header.
        assert!(LineBlocks::open(&b"a,b"[..], 8).is_none());
        // A header and nothing after it: no blocks.
        let (_, mut blocks) = LineBlocks::open(&b"a,b\n"[..], 8).unwrap();
        assert!(blocks.next().is_none());
    }
}
