//! `emtsim screenshot --out DIR`: opens the workbench under the current display, walks it through
//! the README's scenes and saves a PNG of each (the project's own screenshot tool).

use anyhow::Result;
use std::path::PathBuf;

/// Options of `emtsim screenshot`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Folder for the PNG files (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Runs `emtsim screenshot`.
#[cfg(feature = "gui")]
pub fn run(args: &Args) -> Result<()> {
    use crate::gui::driver::run_script;
    use crate::gui::screenshot_tour::{Tour, readme_tour};
    std::fs::create_dir_all(&args.out)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.out.display()))?;
    let out = args.out.canonicalize().unwrap_or_else(|_| args.out.clone());
    let (tour, adapter) = run_script(
        Tour::new(readme_tour(), out),
        "emtsim workbench (screenshots)",
    )?;
    println!("adapter: {adapter}");
    for p in &tour.written {
        let state = if p.is_file() { "written" } else { "MISSING" };
        println!("{state}: {}", p.display());
    }
    for p in &tour.problems {
        eprintln!("problem: {p}");
    }
    if tour.written.iter().any(|p| !p.is_file()) {
        anyhow::bail!("some screenshots were not written");
    }
    Ok(())
}

/// Runs `emtsim screenshot` (this build has no workbench).
#[cfg(not(feature = "gui"))]
pub fn run(_args: &Args) -> Result<()> {
    anyhow::bail!("this build has no workbench (built without the `gui` feature)")
}
