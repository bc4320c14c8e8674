//! `emtsim man [--out DIR]`: manual pages in roff, generated from the clap definitions
//! (clap_mangen).
//!
//! Without `--out`, the page `emtsim(1)` goes to stdout: the synopsis, the options and the list of
//! subcommands. With `--out DIR`, one page per command and subcommand is written into DIR:
//! `emtsim.1`, `emtsim-accuracy.1`, …, `emtsim-experiment-kalman.1` (nested subcommands get their
//! own page too), each atomically.

use crate::sim::atomic_write::write_atomic;
use anyhow::{Context, Result, bail};
use clap::CommandFactory;
use std::io::Write;
use std::path::PathBuf;

/// Options of `emtsim man`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Write one page per command and subcommand into this folder (created if missing) instead
    /// of the page emtsim(1) to stdout. Read one with `man -l DIR/emtsim-accuracy.1`.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Every page as `(file name, roff text)`: `emtsim.1` first, then each subcommand's, depth first
/// in the order of `emtsim --help`. Hidden subcommands and clap's `help` get none.
pub fn pages() -> Result<Vec<(String, Vec<u8>)>> {
    fn walk(cmd: &clap::Command, out: &mut Vec<(String, Vec<u8>)>) -> Result<()> {
        // Every page names the program and its version (clap_mangen would give a subcommand's
        // own name without a version).
        let man = clap_mangen::Man::new(cmd.clone())
            .source(format!("emtsim {}", env!("CARGO_PKG_VERSION")))
            .manual("emtsim manual");
        let mut text = Vec::new();
        man.render(&mut text).context("rendering a man page")?;
        out.push((man.get_filename(), text));
        for sub in cmd.get_subcommands().filter(|s| !s.is_hide_set()) {
            walk(sub, out)?;
        }
        Ok(())
    }
    let mut cmd = super::Cli::command().disable_help_subcommand(true);
    cmd.build();
    let mut out = Vec::new();
    walk(&cmd, &mut out)?;
    Ok(out)
}

/// Runs `emtsim man`.
pub fn run(args: &Args) -> Result<()> {
    let pages = pages()?;
    let Some(dir) = &args.out else {
        return std::io::stdout()
            .write_all(&pages[0].1)
            .context("writing the man page");
    };
    if dir.as_os_str().is_empty() {
        bail!("--out: empty path");
    }
    if dir.exists() && !dir.is_dir() {
        bail!("--out {}: exists and is not a folder", dir.display());
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--out {}: cannot create the folder", dir.display()))?;
    for (name, text) in &pages {
        write_atomic(&dir.join(name), |w| w.write_all(text))?;
    }
    eprintln!("wrote {} man pages to {}", pages.len(), dir.display());
    Ok(())
}
