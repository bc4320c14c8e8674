//! The command line: every experiment headless, for scripts and batch work.
//!
//! One file per command (`accuracy.rs` holds `emtsim accuracy`), each with an `Args` struct and a
//! `run` function. Shared option groups (layout source, noise) and output helpers live in
//! [`common`]. Errors reach `main` as `anyhow::Error` and are printed on one line with exit code 2.

pub mod accuracy;
pub mod bench;
pub mod bench_compare;
mod bench_f2;
pub mod calibrate;
pub mod coil_geometry;
pub mod common;
pub mod completions;
pub mod crlb;
pub mod evaluate_objective;
pub mod experiment;
pub mod experiment_distortion;
pub mod experiment_protocol;
pub mod forward;
pub mod kalman6;
pub mod layout;
pub mod layout_check;
pub mod layout_template;
pub mod layout_warnings;
pub mod man;
pub mod model_mismatch;
pub mod optimize;
pub mod output_path;
pub mod provenance;
pub mod report;
pub mod screenshot;
pub mod sixdof;
pub mod solve;
pub mod stream;
pub mod table3;
pub mod table3_6dof;

use clap::{Parser, Subcommand};

/// emtsim — simulator and workbench for 5-DOF electromagnetic tracking systems.
#[derive(Parser, Debug)]
#[command(name = "emtsim", version, about, long_about = None)]
pub struct Cli {
    /// The command; without one, emtsim opens the workbench.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Accuracy over a test volume (paper section 3.2): solve every pose, summarise the errors.
    Accuracy(accuracy::Args),
    /// The paper's Table 3: the accuracy of all eight presets beside the paper's figures.
    Table3(table3::Args),
    /// Simulated voltages for poses (paper eqs. 1–3), optionally with noise.
    Forward(forward::Args),
    /// Poses from measured voltages (paper eq. 4).
    Solve(solve::Args),
    /// Every experiment for one layout as CSV files, PNG figures and an index page.
    Report(report::Args),
    /// Timings: one solve, field evaluations per second, table3 wall time, one F2 evaluation
    /// (`--optimize`: a whole F2 search); `--gui`: frame times of the workbench while a coil is
    /// dragged.
    Bench(bench::Args),
    /// Screenshots of the workbench for the README (needs a display, e.g. Xvfb).
    Screenshot(screenshot::Args),
    /// Calibrate the transmitter poses from measured voltages at known poses (paper section 2.2).
    Calibrate(calibrate::Args),
    /// The experiments: the paper's calibration (section 4.2) and Kalman filtering (section 4.3),
    /// and the model mismatch, the roll of a 6-DOF sensor, the standard accuracy protocol and
    /// metal distortion.
    Experiment(experiment::Args),
    /// Layout optimisation by generalised pattern search (paper section 3.3): F1 or F2.
    Optimize(optimize::Args),
    /// The layout-optimisation objective of one layout (F1, eq. 9, or F2, eq. 12).
    EvaluateObjective(evaluate_objective::Args),
    /// Cramér–Rao lower bounds of position and axis over a grid of poses (CSV).
    Crlb(crlb::Args),
    /// Check a layout file and show what it holds, or write a commented template.
    Layout(layout::Args),
    /// A shell completion script (bash, zsh, fish, elvish, powershell) on stdout.
    Completions(completions::Args),
    /// Manual pages (roff): emtsim(1) on stdout, or one page per subcommand with --out DIR.
    Man(man::Args),
    /// The filaments of every transmitter coil's field model as CSV polylines.
    CoilGeometry(coil_geometry::Args),
    /// A virtual tracker: simulated poses streamed as OpenIGTLink TRANSFORM messages on TCP.
    Stream(stream::Args),
}

/// Runs a parsed command line.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Accuracy(a) => accuracy::run(&a),
        Command::Table3(a) => table3::run(&a),
        Command::Forward(a) => forward::run(&a),
        Command::Solve(a) => solve::run(&a),
        Command::Report(a) => report::run(&a),
        Command::Bench(a) => bench::run(&a),
        Command::Screenshot(a) => screenshot::run(&a),
        Command::Calibrate(a) => calibrate::run(&a),
        Command::Experiment(a) => experiment::run(&a),
        Command::Optimize(a) => optimize::run(&a),
        Command::EvaluateObjective(a) => evaluate_objective::run(&a),
        Command::Crlb(a) => crlb::run(&a),
        Command::Layout(a) => layout::run(&a),
        Command::Completions(a) => completions::run(&a),
        Command::Man(a) => man::run(&a),
        Command::CoilGeometry(a) => coil_geometry::run(&a),
        Command::Stream(a) => stream::run(&a),
    }
}
