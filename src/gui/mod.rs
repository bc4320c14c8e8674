//! The workbench (eframe + wgpu + egui_plot). Drives the core from a worker thread and never
//! computes physics itself.

pub mod view3d;

/// Opens the workbench window. Until the workbench exists, prints the CLI help.
pub fn run_app() -> anyhow::Result<()> {
    use clap::CommandFactory;
    crate::cli::Cli::command().print_help()?;
    Ok(())
}
