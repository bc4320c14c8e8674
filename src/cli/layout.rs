//! `emtsim layout check|new`: check a hand-edited layout and show what it holds; write a
//! commented template to start from.

use super::common::{LayoutSource, print_json};
use super::layout_check::{report_json, report_text};
use super::layout_template::template_toml;
use crate::sim::atomic_write::write_string_atomic;
use anyhow::{Result, bail};
use std::path::PathBuf;

/// Options of `emtsim layout`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub which: Which,
}

/// The layout subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum Which {
    /// Check a layout and show what it holds: the coils (position, axis, size, current), the
    /// transmitter and sensor parameters, the spacing rule of eq. 11 (the pairs closer than
    /// L_min), the optimiser's region constraints, and warnings (coils in or next to the test
    /// volume, below z = 0 facing away, in one plane with parallel axes). An invalid file gives one line naming
    /// its line and field, and exit code 2; warnings leave the exit code 0.
    Check(CheckArgs),
    /// Write a commented template layout: every key with its default and unit, the coils of the
    /// paper's layout (b). To stdout, or atomically to --out.
    New(NewArgs),
}

/// Options of `emtsim layout check`.
#[derive(clap::Args, Debug)]
pub struct CheckArgs {
    #[command(flatten)]
    pub layout: LayoutSource,
    /// The layout file to check: the same as `--layout FILE`.
    #[arg(value_name = "FILE", group = "layout_source")]
    pub file: Option<PathBuf>,
    /// Print one JSON object: {"valid", "name", "description", "source", "coils", "transmitter",
    /// "sensor", "spacing", "regions", "warnings"} (lengths mm, angles degrees).
    #[arg(long)]
    pub json: bool,
}

/// Options of `emtsim layout new`.
#[derive(clap::Args, Debug)]
pub struct NewArgs {
    /// Write the template here (atomically) instead of to stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Replace an existing file.
    #[arg(long, requires = "out")]
    pub force: bool,
}

/// Runs `emtsim layout …`.
pub fn run(args: &Args) -> Result<()> {
    match &args.which {
        Which::Check(a) => check(a),
        Which::New(a) => new(a),
    }
}

fn check(args: &CheckArgs) -> Result<()> {
    let chosen = match &args.file {
        Some(file) => LayoutSource {
            preset: None,
            layout: Some(file.clone()),
        },
        None => args.layout.clone(),
    };
    let layout = chosen.load()?;
    let source = chosen.describe();
    if args.json {
        print_json(&report_json(&layout, &source))
    } else {
        print!("{}", report_text(&layout, &source));
        Ok(())
    }
}

fn new(args: &NewArgs) -> Result<()> {
    let text = template_toml();
    match &args.out {
        None => print!("{text}"),
        Some(path) => {
            if path.exists() && !args.force {
                bail!(
                    "{}: the file exists; give --force to replace it",
                    path.display()
                );
            }
            write_string_atomic(path, &text)?;
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}
