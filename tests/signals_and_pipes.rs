//! Signals and closed pipes end emtsim quietly and leave nothing behind (issue 11, items 2, 5).

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

fn bin() -> std::path::PathBuf {
    assert_cmd::cargo::cargo_bin("emtsim")
}

#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_quietly_with_141_not_a_panic() {
    for args in [
        &[
            "evaluate-objective",
            "--preset",
            "b",
            "--objective",
            "max-voltage",
        ][..],
        &["experiment", "kalman"][..],
        &["table3"][..],
    ] {
        // The reading end is closed before the program starts, as `| head -0` would close it:
        // every write gets EPIPE. (Closing it after the spawn raced with a quick command that
        // wrote its few lines into the pipe's buffer first and exited 0.)
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let child = Command::new(bin())
            .args(args)
            .stdout(writer)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(141), "{args:?}: {err}");
        assert!(err.is_empty(), "{args:?}: {err}");
    }
}

/// Starts a long optimisation writing `--out` and `--history` into `dir`, sends `signal` once it
/// runs, and returns its exit code.
#[cfg(unix)]
fn interrupted_optimisation(dir: &std::path::Path, signal: &str) -> Option<i32> {
    let child = Command::new(bin())
        .args([
            "optimize",
            "--preset",
            "b",
            "--objective",
            "max-voltage",
            "--region",
            "box",
            "--max-evals",
            "100000000",
            "--out",
        ])
        .arg(dir.join("o.toml"))
        .arg("--history")
        .arg(dir.join("h.csv"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Long enough for the handler to be installed (it is, before any work).
    std::thread::sleep(Duration::from_millis(700));
    let sent = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("panicked"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.status.code()
}

#[cfg(unix)]
#[test]
fn sigint_and_sigterm_exit_130_and_143_leaving_nothing_behind() {
    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let dir = common::tempdir();
        assert_eq!(
            interrupted_optimisation(dir.path(), signal),
            Some(code),
            "SIG{signal}"
        );
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert!(left.is_empty(), "SIG{signal} left {left:?}");
    }
}
