//! The `emtsim` binary: the CLI, and the workbench when no subcommand is given.

use clap::{CommandFactory, FromArgMatches};
use emtsim::cli::{Cli, run};
use std::process::ExitCode;

/// The exit status when stdout or stderr is a pipe whose reader has gone (`emtsim table3 | head
/// -1`): 141 = 128 + SIGPIPE, what a shell reports for a tool that the closed pipe ended.
const CLOSED_PIPE_EXIT: i32 = 141;

fn main() -> ExitCode {
    quiet_on_closed_pipe();
    let cli = match parse_args() {
        Ok(cli) => cli,
        Err(e) => return e,
    };
    // `stream` handles SIGINT/SIGTERM itself: it stops serving and exits 0 (its --record file is
    // written as it goes, not through a temporary).
    if !matches!(cli.command, Some(emtsim::cli::Command::Stream(_))) {
        remove_temporaries_on_signals();
    }
    if cli.command.is_some() && !stdout_is_open() {
        eprintln!(
            "emtsim: error: standard output is closed; the results would be lost (redirect it to \
             /dev/null to discard them)"
        );
        return ExitCode::from(2);
    }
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

/// A closed pipe on stdout or stderr ends the program quietly with [`CLOSED_PIPE_EXIT`] after
/// removing temporary files. The Rust runtime ignores SIGPIPE, so a write to a closed pipe is an
/// `EPIPE` error, which `println!` turns into a panic; this hook catches exactly that panic
/// (every other panic goes to the default hook).
fn quiet_on_closed_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        let epipe = std::io::Error::from_raw_os_error(EPIPE).to_string();
        if msg.starts_with("failed printing to std") && msg.ends_with(&epipe) {
            emtsim::sim::atomic_write::remove_temporaries();
            std::process::exit(CLOSED_PIPE_EXIT);
        }
        default(info)
    }));
}

/// `EPIPE` (32 on Linux and the BSDs).
const EPIPE: i32 = 32;

/// On SIGINT or SIGTERM: remove the temporary files of writes in progress (nothing half written
/// is left), then exit with 128 + the signal number (130, 143), as the default action reports.
fn remove_temporaries_on_signals() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return;
    };
    let _ = std::thread::Builder::new()
        .name("emtsim-signals".into())
        .spawn(move || {
            if let Some(sig) = signals.forever().next() {
                emtsim::sim::atomic_write::remove_temporaries();
                std::process::exit(128 + sig);
            }
        });
}

/// Whether file descriptor 1 was open when the process started. Rust's runtime reopens a closed
/// stdout on `/dev/null` before `main`, so the results would be lost without a word (exit 0);
/// a command refuses to start instead. On Linux the check runs before the runtime's, from
/// `.init_array`; elsewhere it sees the runtime's `/dev/null` and cannot tell.
fn stdout_is_open() -> bool {
    #[cfg(target_os = "linux")]
    {
        STDOUT_OPEN_AT_START.load(std::sync::atomic::Ordering::Relaxed)
    }
    #[cfg(not(target_os = "linux"))]
    {
        true
    }
}

#[cfg(target_os = "linux")]
static STDOUT_OPEN_AT_START: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(true);

/// Runs before the Rust runtime sanitises the standard descriptors (glibc and musl call
/// `.init_array` before `main`): duplicating descriptor 1 fails with `EBADF` when it is closed.
#[cfg(target_os = "linux")]
#[used]
#[unsafe(link_section = ".init_array")]
static CHECK_STDOUT_AT_START: extern "C" fn() = {
    extern "C" fn check() {
        // SAFETY: descriptor 1 is only borrowed for the duplication, which fails cleanly when
        // it is not open; the duplicate is closed at once.
        let fd = unsafe { std::os::fd::BorrowedFd::borrow_raw(1) };
        let open = fd.try_clone_to_owned().is_ok();
        STDOUT_OPEN_AT_START.store(open, std::sync::atomic::Ordering::Relaxed);
    }
    check
};

/// The whole chain of causes on one line, joined by ": ", leaving out a cause that the message
/// before it already ends with (an error that prints its source, as `SimError::Io` does).
fn one_line(e: &anyhow::Error) -> String {
    let mut msg = String::new();
    for cause in e.chain() {
        let text = emtsim::sim::error::one_printable_line(&cause.to_string(), MAX_CAUSE_CHARS);
        if msg.ends_with(&text) {
            continue;
        }
        if !msg.is_empty() {
            msg.push_str(": ");
        }
        msg.push_str(&text);
    }
    msg
}

/// The most characters of one cause in an error line (a cause quotes at most 60 characters of a
/// user's value; this guards against any that would quote more).
const MAX_CAUSE_CHARS: usize = 300;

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
