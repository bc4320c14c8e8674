//! `emtsim coil-geometry`: the filaments of every transmitter coil as CSV, so that the geometry
//! the field models use can be checked and drawn elsewhere.

use super::common::LayoutSource;
use crate::sim::atomic_write::write_string_atomic;
use crate::sim::coil_field::CoilField;
use anyhow::Result;
use std::fmt::Write as _;
use std::path::PathBuf;

/// How many vertices sample one circular filament (a `loop` or a `solenoid` turn).
pub const CIRCLE_VERTICES: usize = 360;

/// Options of `emtsim coil-geometry`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "CSV columns: coil,filament,x_mm,y_mm,z_mm: one row per vertex of each polyline, \
in order (coil and filament 1-based). A `spiral` is its closed track: the straight filaments the \
model integrates exactly, the first vertex repeated at the end. A `loop` and each turn of a \
`solenoid` are circles, which the model treats exactly; they are written sampled at 360 vertices \
(closed: 361 rows each), for drawing only. A `dipole` coil has no filament and writes no row."
)]
pub struct Args {
    #[command(flatten)]
    pub layout: LayoutSource,
    /// Write the vertices here.
    #[arg(long, value_name = "OUT.csv")]
    pub csv: PathBuf,
}

/// Runs `emtsim coil-geometry`.
pub fn run(args: &Args) -> Result<()> {
    let layout = args.layout.load()?;
    let mut out = String::from("coil,filament,x_mm,y_mm,z_mm\n");
    let mut rows = 0usize;
    for (i, c) in layout.coils.iter().enumerate() {
        for (f, line) in CoilField::new(c)
            .filaments(CIRCLE_VERTICES)
            .iter()
            .enumerate()
        {
            for p in line {
                let p = *p * 1e3;
                writeln!(out, "{},{},{},{},{}", i + 1, f + 1, p.x, p.y, p.z)?;
                rows += 1;
            }
        }
    }
    write_string_atomic(&args.csv, &out)?;
    eprintln!(
        "wrote {} vertices of {} coils ({}) to {}",
        rows,
        layout.coils.len(),
        layout.model_name(),
        args.csv.display()
    );
    Ok(())
}
