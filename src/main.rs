//! The `emtsim` binary: the CLI, and the workbench when no subcommand is given.

use clap::Parser;
use emtsim::cli::{Cli, run};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(command) => run(command),
        None => open_workbench(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line: the whole chain of causes, joined.
            let msg: Vec<String> = e.chain().map(|c| c.to_string()).collect();
            eprintln!("emtsim: error: {}", msg.join(": "));
            ExitCode::from(2)
        }
    }
}

#[cfg(feature = "gui")]
fn open_workbench() -> anyhow::Result<()> {
    emtsim::gui::run_app()
}

#[cfg(not(feature = "gui"))]
fn open_workbench() -> anyhow::Result<()> {
    use clap::CommandFactory;
    Cli::command().print_help()?;
    println!("\n(this build has no workbench: it was built without the `gui` feature)");
    Ok(())
}
