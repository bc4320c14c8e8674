//! Row-by-row transforms of a numeric CSV into another, streamed: `emtsim forward` reads poses
//! and writes voltages, `emtsim solve` reads voltages (and with `--init` the initial poses row
//! for row beside them) and writes solves, without holding any of the files, and reading,
//! parsing, computing, formatting, writing and the disk's writeback all overlap.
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

impl<R: Read> LineBlocks<R> {
    /// The next `rows` lines of the body (each with its `\n`; the file's last line may lack it),
    /// for a second file whose rows pair with another's; `None` on a read error or where the
    /// body ends before.
    fn take_lines(&mut self, rows: usize) -> Option<Vec<u8>> {
        let mut buf = std::mem::take(&mut self.carry);
        let (mut found, mut scanned) = (0, 0);
        loop {
            for (i, &c) in buf[scanned..].iter().enumerate() {
                if c == b'\n' {
                    found += 1;
                    if found == rows {
                        self.carry = buf.split_off(scanned + i + 1);
                        return Some(buf);
                    }
                }
            }
            scanned = buf.len();
            if self.done {
                // The file's last line, without its line end.
                let unterminated = buf.last().is_some_and(|&c| c != b'\n');
                return (found + 1 == rows && unterminated).then_some(buf);
            }
            let want = self.block_bytes as u64;
            let got = (&mut self.reader).take(want).read_to_end(&mut buf).ok()?;
            self.done = (got as u64) < want;
        }
    }

    /// Whether the body has no bytes left after the lines taken.
    fn at_end(&mut self) -> bool {
        if !self.carry.is_empty() {
            return false;
        }
        let mut byte = [0u8; 1];
        self.done || matches!(self.reader.read(&mut byte), Ok(0))
    }
}

/// The blocks of one file, each with the same rows of a second file ([`stream_rows`]):
/// `(first_row, block, companion's lines)`; `None` where the stream gives up (either file
/// unreadable, too many rows, the second file shorter or longer than the first).
struct PairedBlocks<R> {
    main: LineBlocks<R>,
    companion: Option<LineBlocks<R>>,
    ended: bool,
}

impl<R: Read> PairedBlocks<R> {
    fn new(main: LineBlocks<R>, companion: Option<LineBlocks<R>>) -> Self {
        Self {
            main,
            companion,
            ended: false,
        }
    }
}

impl<R: Read> Iterator for PairedBlocks<R> {
    type Item = Option<(usize, Vec<u8>, Vec<u8>)>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.ended {
            return None;
        }
        let Some(block) = self.main.next() else {
            self.ended = true;
            let rows_left = self.companion.as_mut().is_some_and(|c| !c.at_end());
            return rows_left.then_some(None);
        };
        let Some((first, bytes)) = block else {
            self.ended = true;
            return Some(None);
        };
        let lines = match &mut self.companion {
            None => Vec::new(),
            Some(c) => match c.take_lines(rows_in(&bytes)) {
                Some(lines) => lines,
                None => {
                    self.ended = true;
                    return Some(None);
                }
            },
        };
        Some(Some((first, bytes, lines)))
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

/// A numeric CSV to stream: its path, its header, the range of each column.
pub type StreamedInput<'a> = (&'a Path, &'a [String], &'a [&'a ValidRange]);

/// Streams the rows of `input` (its header, each column within its range) and, row for row
/// beside them, those of `companion` (`emtsim solve --init`: the voltages and the initial poses)
/// through `map_rows(first_row, values, companion_values, out)` into `output` under
/// `out_header`: `values` holds a block's rows row-major, `companion_values` the same rows of
/// the companion (empty without one), `first_row` the 0-based index of the block's first row in
/// the file, and `map_rows` appends the block's output lines (each ended by `\n`) to `out` or
/// returns `false` to give up. A companion with fewer or more rows than `input` makes the stream
/// give up, and the whole-file path reports the mismatch. `block_done(bytes)` is called with the
/// size of each block of `input` once it is mapped, in whatever order the workers finish (a
/// progress bar over the input file's bytes; the header line is not counted). Returns
/// `Ok(true)` when `output` was written, `Ok(false)` when the stream gave up (see the module
/// documentation; nothing was written then), and an error only for a failed write of `output`.
pub fn stream_rows<F>(
    input: StreamedInput<'_>,
    companion: Option<StreamedInput<'_>>,
    output: &Path,
    out_header: &[String],
    map_rows: F,
    block_done: &(dyn Fn(u64) + Sync),
) -> Result<bool>
where
    F: Fn(usize, &[f64], &[f64], &mut Vec<u8>) -> bool + Sync,
{
    let (path, expected, ranges) = input;
    let width = expected.len();
    if width == 0 || !matches!(write_target(output), Ok(WriteTarget::Replace(_))) {
        return Ok(false);
    }
    let open = |path: &Path, expected: &[String]| {
        let file = std::fs::File::open(path).ok()?;
        let (header, blocks) = LineBlocks::open(file, PARSE_CHUNK_BYTES)?;
        is_plain_header(&header, expected).then_some(blocks)
    };
    let Some(main) = open(path, expected) else {
        return Ok(false);
    };
    let companion_blocks = match companion {
        None => None,
        Some((path, expected, _)) if !expected.is_empty() => match open(path, expected) {
            Some(blocks) => Some(blocks),
            None => return Ok(false),
        },
        Some(_) => return Ok(false),
    };
    let mut blocks = PairedBlocks::new(main, companion_blocks).peekable();
    if blocks.peek().is_none() {
        // A header and no rows: the whole-file path's error.
        return Ok(false);
    }
    let parse = |bytes: &[u8], width: usize, ranges: &[&ValidRange]| -> Option<Vec<f64>> {
        let values = parse_chunk(bytes, width)?;
        values
            .chunks_exact(width)
            .all(|row| row.iter().zip(ranges).all(|(&v, r)| r.check(v).is_ok()))
            .then_some(values)
    };
    let work = |_: usize, block: Option<(usize, Vec<u8>, Vec<u8>)>| -> Option<Vec<u8>> {
        let (first_row, bytes, lines) = block?;
        let values = parse(&bytes, width, ranges)?;
        let paired = match companion {
            None => Vec::new(),
            Some((_, expected, ranges)) => {
                let paired = parse(&lines, expected.len(), ranges)?;
                if paired.len() / expected.len() != values.len() / width {
                    return None;
                }
                paired
            }
        };
        let mut out = Vec::with_capacity(bytes.len() * 2);
        let mapped = map_rows(first_row, &values, &paired, &mut out);
        block_done(bytes.len() as u64);
        mapped.then_some(out)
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

    /// A second file's blocks hold its rows beside the first's, whatever the two files' line
    /// lengths and block sizes; a second file with a row fewer or a row more gives up.
    #[test]
    fn paired_blocks_hold_the_same_rows_of_both_files_and_give_up_on_a_count_mismatch() {
        let main: String = (0..300)
            .map(|i| format!("{i},{}\n", "7".repeat(i % 29)))
            .collect();
        let main = format!("a,b\n{main}");
        let beside = |rows: usize, last_end: bool| {
            let mut s: String = (0..rows)
                .map(|i| format!("{}\n", i * 1000 + i % 7))
                .collect();
            if !last_end {
                s.pop();
            }
            format!("k\n{s}")
        };
        let paired = |main: &str, companion: &str, block_bytes| {
            let open = |text: &str| {
                LineBlocks::open(std::io::Cursor::new(text.as_bytes().to_vec()), block_bytes)
            };
            PairedBlocks::new(open(main).unwrap().1, Some(open(companion).unwrap().1))
        };
        for block_bytes in [1, 3, 16, 97, 4096] {
            for last_end in [true, false] {
                let companion = beside(300, last_end);
                let blocks = paired(&main, &companion, block_bytes);
                let mut rows = 0;
                for block in blocks {
                    let (first, bytes, lines) = block.expect("the files pair up");
                    assert_eq!(first, rows);
                    let a: Vec<&str> = std::str::from_utf8(&bytes).unwrap().lines().collect();
                    let b: Vec<&str> = std::str::from_utf8(&lines).unwrap().lines().collect();
                    assert_eq!(a.len(), b.len(), "block size {block_bytes}");
                    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                        let i: usize = x.split(',').next().unwrap().parse().unwrap();
                        assert_eq!(i, first + k);
                        assert_eq!(y.parse::<usize>().unwrap(), i * 1000 + i % 7);
                    }
                    rows += a.len();
                }
                assert_eq!(rows, 300);
            }
            for rows in [299, 301] {
                let companion = beside(rows, true);
                let blocks = paired(&main, &companion, block_bytes);
                let all: Vec<_> = blocks.collect();
                assert!(
                    all.last().unwrap().is_none(),
                    "{rows} rows beside 300, block size {block_bytes}"
                );
            }
        }
    }
}
