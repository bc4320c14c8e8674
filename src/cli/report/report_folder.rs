//! The report folder appears whole or not at all: the files are written into a temporary folder
//! beside it, which is then renamed into place. A previous report at the path is replaced as a
//! whole (moved aside, the new folder renamed in, the old one removed), so no folder ever mixes
//! two runs; an interrupted run (SIGINT, SIGTERM) removes its temporary folder.

use crate::sim::atomic_write::TrackedTemporary;
use anyhow::{Context, Result, bail};
use std::path::Path;

/// The file whose presence marks a folder as an emtsim report that may be replaced.
pub const REPORT_MARKER: &str = "index.md";

fn parent_of(dir: &Path) -> &Path {
    match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Fails before any work when `dir` exists and is neither empty nor a previous report (a folder
/// holding [`REPORT_MARKER`]): replacing it would remove files that are not the report's.
pub fn check_replaceable(dir: &Path) -> Result<()> {
    if !dir.is_dir() {
        return Ok(());
    }
    let mut entries = std::fs::read_dir(dir)
        .with_context(|| format!("--out {}: cannot read the folder", dir.display()))?;
    let empty = entries.next().is_none();
    if !empty && !dir.join(REPORT_MARKER).is_file() {
        bail!(
            "--out {}: the folder holds files that are not an emtsim report (no {REPORT_MARKER}); \
             give a new or empty folder, or the folder of an earlier report, which is replaced",
            dir.display()
        );
    }
    Ok(())
}

/// Calls `write` on a new temporary folder beside `dir`, then puts that folder at `dir` (see the
/// module documentation). On any error the temporary folder is removed and `dir` is as before.
pub fn write_into_place(dir: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let parent = parent_of(dir);
    std::fs::create_dir_all(parent)
        .with_context(|| format!("--out {}: cannot create the folder", dir.display()))?;
    let mut builder = tempfile::Builder::new();
    builder.prefix(".emtsim-report-");
    #[cfg(unix)]
    {
        // 0777 less the umask, as `mkdir` makes it (a temporary folder is 0700).
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o777));
    }
    let tmp = builder.tempdir_in(parent).with_context(|| {
        format!(
            "--out {}: cannot create a folder in {}",
            dir.display(),
            parent.display()
        )
    })?;
    let tracked = TrackedTemporary::new(tmp.path(), true);
    write(tmp.path())?;
    if dir.exists() {
        // Move the previous report aside into a fresh empty folder (a rename onto an empty
        // folder is allowed), put the new one in place, then remove the old one.
        let aside = tempfile::Builder::new()
            .prefix(".emtsim-old-report-")
            .tempdir_in(parent)
            .with_context(|| {
                format!("--out {}: cannot move the old report aside", dir.display())
            })?;
        std::fs::rename(dir, aside.path()).with_context(|| {
            format!("--out {}: cannot move the old report aside", dir.display())
        })?;
        if let Err(e) = std::fs::rename(tmp.path(), dir) {
            let _ = std::fs::rename(aside.path(), dir);
            return Err(e).with_context(|| {
                format!(
                    "--out {}: cannot rename the report into place",
                    dir.display()
                )
            });
        }
        drop(aside); // removes the old report
    } else {
        std::fs::rename(tmp.path(), dir).with_context(|| {
            format!(
                "--out {}: cannot rename the report into place",
                dir.display()
            )
        })?;
    }
    drop(tracked);
    // The folder is gone from its temporary path; dropping `tmp` finds nothing to remove.
    drop(tmp);
    Ok(())
}
