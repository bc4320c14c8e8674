//! `emtsim completions SHELL`: a shell completion script generated from the clap definitions
//! (clap_complete), printed on stdout.

use anyhow::{Context, Result};
use clap::CommandFactory;
use clap_complete::Shell;
use std::io::Write;

/// Options of `emtsim completions`.
#[derive(clap::Args, Debug)]
#[command(after_help = COMPLETIONS_HELP)]
pub struct Args {
    /// The shell: bash, zsh, fish, elvish or powershell.
    #[arg(value_name = "SHELL")]
    pub shell: Shell,
}

const COMPLETIONS_HELP: &str = "\
Install, for example:
  bash  emtsim completions bash > ~/.local/share/bash-completion/completions/emtsim
  zsh   emtsim completions zsh > ~/.zfunc/_emtsim   (with fpath+=~/.zfunc before compinit)
  fish  emtsim completions fish > ~/.config/fish/completions/emtsim.fish";

/// The completion script for `shell`.
pub fn script(shell: Shell) -> Vec<u8> {
    let mut cmd = super::Cli::command();
    let mut out = Vec::new();
    clap_complete::generate(shell, &mut cmd, "emtsim", &mut out);
    out
}

/// Runs `emtsim completions`.
pub fn run(args: &Args) -> Result<()> {
    std::io::stdout()
        .write_all(&script(args.shell))
        .context("writing the completion script")
}
