//! Every output path is checked before the work starts, so that a long run never fails at its
//! end on a path it could have refused at once (`optimize --out nodir/o.toml`).

use crate::sim::atomic_write::{WriteTarget, write_target};
use anyhow::{Result, anyhow};
use std::path::Path;

/// Checks that `path`, given with option `flag`, can be written: not a folder, its folder exists
/// and takes new files (probed with a temporary file, removed at once). A device or FIFO is
/// accepted (it is written in place).
pub fn check_output(flag: &str, path: &Path) -> Result<()> {
    let fail = |reason: String| anyhow!("{flag} {}: {reason}", path.display());
    match write_target(path).map_err(|e| fail(e.to_string()))? {
        WriteTarget::InPlace(_) => Ok(()),
        WriteTarget::Replace(target) => {
            let dir = match target.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            tempfile::Builder::new()
                .prefix(".emtsim-probe-")
                .tempfile_in(dir)
                .map(drop)
                .map_err(|e| fail(format!("cannot write in {}: {e}", dir.display())))
        }
    }
}

/// [`check_output`] of an optional path.
pub fn check_optional_output(flag: &str, path: Option<&Path>) -> Result<()> {
    path.map_or(Ok(()), |p| check_output(flag, p))
}
