//! The `emtsim` binary: the CLI, and the workbench when no subcommand is given.

use clap::{CommandFactory, FromArgMatches};
use emtsim::cli::{Cli, run};
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = match parse_args() {
        Ok(cli) => cli,
        Err(e) => return e,
    };
    let result = match cli.command {
        Some(command) => run(command),
        None => open_workbench(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("emtsim: error: {}", one_line(&e));
            ExitCode::from(2)
        }
    }
}

/// The whole chain of causes on one line, joined by ": ", leaving out a cause that the message
/// before it already ends with (an error that prints its source, as `SimError::Io` does).
fn one_line(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if msg.ends_with(&text) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&text);
    }
    msg.replace('\n', " ")
}

/// Parses the command line. Negative numbers are values everywhere (`--seed -1` is then an
/// invalid seed, not an unknown option); a usage error prints one line on stderr and gives exit
/// code 2; help and version print as usual.
fn parse_args() -> Result<Cli, ExitCode> {
    fn negatives(cmd: clap::Command) -> clap::Command {
        cmd.mut_args(|a| {
            if a.get_action().takes_values() {
                a.allow_negative_numbers(true)
            } else {
                a
            }
        })
        .mut_subcommands(negatives)
    }
    let matches = negatives(Cli::command()).try_get_matches();
    let result = matches.and_then(|m| {
        // The arguments, for the provenance of every --json object.
        emtsim::cli::provenance::record(&Cli::command(), &m);
        Cli::from_arg_matches(&m)
    });
    result.map_err(|e| {
        use clap::error::ErrorKind;
        match e.kind() {
            ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => e.exit(),
            _ => {
                eprintln!(
                    "emtsim: error: {} (see '{} --help')",
                    usage_error_message(&e.render().to_string()),
                    command_path()
                );
                ExitCode::from(2)
            }
        }
    })
}

/// clap's rendered usage error as one line: the message up to its first blank line, without the
/// `error: ` prefix (the usage and tips that follow are left out).
fn usage_error_message(rendered: &str) -> String {
    let message: Vec<&str> = rendered
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    let message = message.join(" ");
    message
        .strip_prefix("error: ")
        .unwrap_or(&message)
        .to_string()
}

/// `emtsim` and the subcommands named on the command line, e.g. `emtsim experiment kalman`.
fn command_path() -> String {
    let mut cmd = Cli::command();
    let mut path = vec!["emtsim".to_string()];
    for arg in std::env::args().skip(1) {
        match cmd.find_subcommand(&arg) {
            Some(sub) => {
                path.push(sub.get_name().to_string());
                cmd = sub.clone();
            }
            None if arg.starts_with('-') => continue,
            None => break,
        }
    }
    path.join(" ")
}

#[cfg(feature = "gui")]
fn open_workbench() -> anyhow::Result<()> {
    emtsim::gui::run_app()
}

#[cfg(not(feature = "gui"))]
fn open_workbench() -> anyhow::Result<()> {
    Cli::command().print_help()?;
    println!("\n(this build has no workbench: it was built without the `gui` feature)");
    Ok(())
}
