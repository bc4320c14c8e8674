//! A file writer that has the data it wrote made durable in the background while the program is
//! still producing the rest, so that the final `fsync` of an atomic write
//! ([`super::atomic_write`]) waits for the last few megabytes instead of the whole file.
//!
//! Without it, the `sync_all` before the rename wrote and flushed a whole freshly written file at
//! once: for `emtsim forward` on 10⁶ poses (a 169 MB file) 0.2–0.3 s of wall time with the CPUs
//! idle. Asking the kernel to start writeback early (`sync_file_range(SYNC_FILE_RANGE_WRITE)` on
//! every 8 MiB) did not shorten it here (0.26 → 0.18 s, ext4 on a virtual disk, where the flush
//! of the device's cache is the cost): only a sync does that. So each time [`WRITEBACK_BYTES`]
//! more have been written and no background sync is running, a thread of its own calls
//! `sync_data` on a second handle of the file while the writer goes on; the final `sync_all`
//! then has little left (measured with a 340 MB/s producer: 0.26 s → 0.01 s). At most one such
//! thread runs, and it is joined when the writer is dropped; its errors are left to the final
//! `sync_all`, on which the durability of the file rests as before.

use std::fs::File;
use std::io::Write;
use std::thread::JoinHandle;

/// Bytes written between the starts of two background syncs (8 MiB: the syncs' threads cost
/// nothing measurable at that spacing, and small files never start one).
pub const WRITEBACK_BYTES: u64 = 8 << 20;

/// A [`Write`] over a file that syncs what it has written in the background every
/// [`WRITEBACK_BYTES`] (see the module documentation).
pub struct EarlyWriteback<'a> {
    file: &'a File,
    /// Bytes written through this writer.
    written: u64,
    /// `written` when the last background sync started.
    synced_from: u64,
    /// Background syncs started.
    syncs: usize,
    behind: Option<JoinHandle<()>>,
}

impl<'a> EarlyWriteback<'a> {
    /// A writer at the start of `file` (a freshly created temporary file).
    pub fn new(file: &'a File) -> Self {
        Self {
            file,
            written: 0,
            synced_from: 0,
            syncs: 0,
            behind: None,
        }
    }

    /// Bytes written so far.
    pub fn written(&self) -> u64 {
        self.written
    }

    /// Background syncs started so far.
    pub fn syncs_started(&self) -> usize {
        self.syncs
    }

    /// Starts a background sync unless one is still running (or the file cannot be given a
    /// second handle, when the final sync does all the work as before).
    fn sync_behind(&mut self) {
        if self.behind.as_ref().is_some_and(|h| !h.is_finished()) {
            return;
        }
        if let Some(done) = self.behind.take() {
            let _ = done.join();
        }
        let Ok(second) = self.file.try_clone() else {
            return;
        };
        self.behind = std::thread::Builder::new()
            .name("emtsim-sync".into())
            .spawn(move || {
                let _ = second.sync_data();
            })
            .ok();
        if self.behind.is_some() {
            self.syncs += 1;
            self.synced_from = self.written;
        }
    }
}

impl Write for EarlyWriteback<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = (&*self.file).write(buf)?;
        self.written += n as u64;
        if self.written - self.synced_from >= WRITEBACK_BYTES {
            self.sync_behind();
        }
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        (&*self.file).flush()
    }
}

impl Drop for EarlyWriteback<'_> {
    fn drop(&mut self) {
        if let Some(h) = self.behind.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    /// The writer writes every byte in order, across background syncs and writes of every size,
    /// and counts them.
    #[test]
    fn early_writeback_writes_every_byte_in_order() {
        let mut tmp = tempfile::tempfile().unwrap();
        let total = 2 * WRITEBACK_BYTES as usize + 12_345;
        let data: Vec<u8> = (0..total).map(|i| (i % 251) as u8).collect();
        {
            let mut w = EarlyWriteback::new(&tmp);
            let mut at = 0;
            let mut size = 1;
            while at < total {
                let end = (at + size).min(total);
                w.write_all(&data[at..end]).unwrap();
                at = end;
                size = (size * 3 + 1) % 3_000_017;
            }
            w.flush().unwrap();
            assert_eq!(w.written(), total as u64);
            // At least one background sync, and none before the first WRITEBACK_BYTES.
            assert!(w.syncs_started() >= 1);
            assert!(w.synced_from >= WRITEBACK_BYTES);
        }
        use std::io::Seek;
        tmp.rewind().unwrap();
        let mut back = Vec::new();
        tmp.read_to_end(&mut back).unwrap();
        assert_eq!(back, data);
    }
}
