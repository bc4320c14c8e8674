//! Files are written whole or not at all: into a temporary file beside the target, then renamed.
//!
//! - A regular file (or a new one) is written to a temporary file in the same folder and renamed
//!   over the target only when everything was written and synced. A symlink is followed first
//!   (its target is replaced, the link stays a link); a replaced file keeps its permission bits;
//!   a new file gets `0666` less the umask, as any program's output would.
//! - Anything else that exists at the path — a character device such as `/dev/null`, a FIFO, a
//!   socket — is written in place (a rename would replace the device node), and every write
//!   error (`ENOSPC` on `/dev/full`, `EPIPE` on a FIFO whose reader left) is an error.
//! - A folder is an error.
//!
//! Temporary files (and the report's temporary folder) are recorded while they exist, so that
//! the signal handler of the binary can remove them on SIGINT or SIGTERM
//! ([`remove_temporaries`]).

use super::error::{Result, SimError};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// The temporary paths alive now: `(path, is_folder)`.
static TEMPORARIES: Mutex<Vec<(PathBuf, bool)>> = Mutex::new(Vec::new());

/// A temporary path recorded for [`remove_temporaries`] until this guard is dropped.
#[derive(Debug)]
pub struct TrackedTemporary {
    path: PathBuf,
}

impl TrackedTemporary {
    /// Records `path` (a file, or a folder when `is_folder`) until the guard is dropped.
    pub fn new(path: &Path, is_folder: bool) -> Self {
        if let Ok(mut t) = TEMPORARIES.lock() {
            t.push((path.to_path_buf(), is_folder));
        }
        Self {
            path: path.to_path_buf(),
        }
    }
}

impl Drop for TrackedTemporary {
    fn drop(&mut self) {
        if let Ok(mut t) = TEMPORARIES.lock()
            && let Some(i) = t.iter().rposition(|(p, _)| *p == self.path)
        {
            t.remove(i);
        }
    }
}

/// Removes every temporary file and folder that a write in progress holds; the binary calls it
/// from its SIGINT/SIGTERM handler just before it exits. Returns how many were removed.
pub fn remove_temporaries() -> usize {
    remove_temporaries_where(|_| true)
}

/// [`remove_temporaries`] of the temporaries whose path satisfies `select` (tests select their
/// own folder, so that tests running beside them keep theirs).
pub fn remove_temporaries_where(select: impl Fn(&Path) -> bool) -> usize {
    let list = match TEMPORARIES.lock() {
        Ok(t) => t.clone(),
        Err(poisoned) => poisoned.into_inner().clone(),
    };
    let mut removed = 0;
    for (path, is_folder) in list.iter().rev().filter(|(p, _)| select(p)) {
        let r = if *is_folder {
            std::fs::remove_dir_all(path)
        } else {
            std::fs::remove_file(path)
        };
        removed += usize::from(r.is_ok());
    }
    removed
}

/// Where a write to `path` really goes: the final target of a chain of symlinks (at most 40, as
/// the kernel allows), which need not exist yet (a dangling link creates its target).
pub fn resolve_symlinks(path: &Path) -> std::io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&p)?;
                p = if link.is_absolute() {
                    link
                } else {
                    p.parent().unwrap_or(Path::new("")).join(link)
                };
            }
            _ => return Ok(p),
        }
    }
    Err(std::io::Error::other("too many levels of symbolic links"))
}

/// What a write to a path does, decided before any work (see the module documentation).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum WriteTarget {
    /// A regular file, new or existing, at this (symlink-resolved) path: temporary and rename.
    Replace(PathBuf),
    /// A device, FIFO or socket at this path: written in place.
    InPlace(PathBuf),
}

/// How a write to `path` will go, or why it cannot: a folder, a missing parent folder, a parent
/// that is not a folder.
pub fn write_target(path: &Path) -> std::io::Result<WriteTarget> {
    use std::io::{Error, ErrorKind};
    if path.as_os_str().is_empty() {
        return Err(Error::new(ErrorKind::InvalidInput, "empty path"));
    }
    let target = resolve_symlinks(path)?;
    match std::fs::metadata(&target) {
        Ok(m) if m.is_dir() => Err(Error::new(ErrorKind::IsADirectory, "is a folder")),
        Ok(m) if m.is_file() => Ok(WriteTarget::Replace(target)),
        Ok(_) => Ok(WriteTarget::InPlace(target)),
        Err(e) if e.kind() == ErrorKind::NotFound => {
            let dir = parent_dir(&target);
            match std::fs::metadata(dir) {
                Ok(m) if m.is_dir() => Ok(WriteTarget::Replace(target)),
                Ok(_) => Err(Error::new(
                    ErrorKind::NotADirectory,
                    format!("{} is not a folder", dir.display()),
                )),
                Err(_) => Err(Error::new(
                    ErrorKind::NotFound,
                    format!("the folder {} does not exist", dir.display()),
                )),
            }
        }
        Err(e) => Err(e),
    }
}

fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Writes `path` by calling `fill` (see the module documentation): a regular file through a
/// temporary file renamed over it only when `fill`, the flush and the sync succeeded (an
/// existing file is untouched on any error); a device or FIFO in place. Errors name `path`.
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let io_err = |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    };
    match write_target(path).map_err(io_err)? {
        WriteTarget::InPlace(target) => write_in_place(&target, fill).map_err(io_err),
        WriteTarget::Replace(target) => write_replacing(&target, fill).map_err(io_err),
    }
}

fn write_in_place<F>(target: &Path, fill: F) -> std::io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let file = std::fs::OpenOptions::new()
        .write(true)
        .truncate(true)
        .open(target)?;
    let mut w = std::io::BufWriter::new(file);
    fill(&mut w)?;
    w.flush()?;
    // `into_inner` cannot fail after a successful flush; a device cannot be synced.
    Ok(())
}

fn write_replacing<F>(target: &Path, fill: F) -> std::io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let existing_mode = existing_mode(target);
    let mut builder = tempfile::Builder::new();
    builder.prefix(".emtsim-").suffix(".tmp");
    #[cfg(unix)]
    {
        // Created as 0666 less the umask (the kernel applies it), as a new file should be.
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let tmp = builder.tempfile_in(parent_dir(target))?;
    let _tracked = TrackedTemporary::new(tmp.path(), false);
    {
        let mut w =
            std::io::BufWriter::new(super::early_writeback::EarlyWriteback::new(tmp.as_file()));
        fill(&mut w)?;
        w.flush()?;
    }
    tmp.as_file().sync_all()?;
    if let Some(mode) = existing_mode {
        set_mode(tmp.as_file(), mode)?;
    }
    tmp.persist(target).map_err(|e| e.error)?;
    Ok(())
}

/// The permission bits of an existing file.
fn existing_mode(path: &Path) -> Option<u32> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::metadata(path)
            .ok()
            .map(|m| m.permissions().mode() & 0o7777)
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        None
    }
}

fn set_mode(file: &std::fs::File, mode: u32) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        file.set_permissions(std::fs::Permissions::from_mode(mode))
    }
    #[cfg(not(unix))]
    {
        let _ = (file, mode);
        Ok(())
    }
}

/// [`write_atomic`] for a string.
pub fn write_string_atomic(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |w| w.write_all(text.as_bytes()))
}
