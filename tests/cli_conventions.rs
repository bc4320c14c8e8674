//! The command line keeps the conventions of its kind: every command that takes a layout takes
//! `--preset` and `--layout` through the shared group; shell completions and man pages cover
//! every subcommand.

mod common;

use assert_cmd::Command;
use clap::CommandFactory;
use emtsim::cli::Cli;
use emtsim::sim::Pose;
use emtsim::sim::csv_io::write_poses;

fn emtsim() -> Command {
    Command::cargo_bin("emtsim").unwrap()
}

/// Every subcommand as (path, command), depth first: `accuracy`, …, `experiment kalman`.
fn subcommands() -> Vec<(String, clap::Command)> {
    fn walk(cmd: &clap::Command, prefix: &str, out: &mut Vec<(String, clap::Command)>) {
        for sub in cmd.get_subcommands() {
            if sub.get_name() == "help" {
                continue;
            }
            let path = format!("{prefix}{}", sub.get_name()).trim().to_string();
            out.push((path.clone(), sub.clone()));
            walk(sub, &format!("{path} "), out);
        }
    }
    let mut out = Vec::new();
    walk(&Cli::command(), "", &mut out);
    out
}

/// The commands known to take a layout; the walk must find at least these.
const TAKE_A_LAYOUT: [&str; 17] = [
    "accuracy",
    "experiment calibration",
    "coil-geometry",
    "stream",
    "experiment model-mismatch",
    "experiment roll",
    "experiment protocol",
    "experiment distortion",
    "forward",
    "solve",
    "calibrate",
    "experiment kalman",
    "optimize",
    "evaluate-objective",
    "crlb",
    "report",
    "layout check",
];

/// The ids of the shared layout-source groups of `src/cli/common.rs`.
const SHARED_GROUPS: [&str; 2] = ["layout_source", "optional_layout_source"];

#[test]
fn every_command_that_takes_a_layout_has_preset_and_layout_in_the_shared_group() {
    let mut found = Vec::new();
    for (path, cmd) in subcommands() {
        let ids: Vec<&str> = cmd.get_arguments().map(|a| a.get_id().as_str()).collect();
        if !(ids.contains(&"preset") || ids.contains(&"layout")) {
            continue;
        }
        assert!(
            ids.contains(&"preset") && ids.contains(&"layout"),
            "{path}: takes a layout but not both --preset and --layout"
        );
        let group = cmd
            .get_groups()
            .find(|g| SHARED_GROUPS.contains(&g.get_id().as_str()))
            .unwrap_or_else(|| panic!("{path}: --preset/--layout not from the shared group"));
        let members: Vec<&str> = group.get_args().map(|a| a.as_str()).collect();
        assert!(
            members.contains(&"preset") && members.contains(&"layout"),
            "{path}: group {} holds {members:?}",
            group.get_id()
        );
        found.push(path);
    }
    for expected in TAKE_A_LAYOUT {
        assert!(
            found.iter().any(|p| p == expected),
            "{expected} does not take a layout; found {found:?}"
        );
    }
}

#[test]
fn every_subcommand_help_that_mentions_a_layout_option_offers_both() {
    // Through the binary: the help text of every subcommand, as a user reads it.
    let mut offering = Vec::new();
    for (path, _) in subcommands() {
        let mut args: Vec<&str> = path.split(' ').collect();
        args.push("--help");
        let out = emtsim().args(&args).assert().success().get_output().clone();
        let help = String::from_utf8_lossy(&out.stdout).to_string();
        let preset = help.contains("--preset <X>");
        let layout = help.contains("--layout <FILE>");
        assert_eq!(preset, layout, "{path} --help:\n{help}");
        if preset {
            offering.push(path);
        }
    }
    assert_eq!(offering.len(), TAKE_A_LAYOUT.len(), "{offering:?}");
}

#[test]
fn forward_with_a_preset_gives_the_voltages_of_its_file() {
    // `forward --preset b` (once "unexpected argument") gives what `--layout presets/b.toml` gives.
    let dir = common::tempdir();
    let poses: Vec<Pose> = (0..7)
        .map(|i| Pose::from_mm_deg(-90.0 + 30.0 * i as f64, 20.0, 250.0, 15.0 * i as f64, 40.0))
        .collect();
    let poses_path = dir.path().join("p.csv");
    write_poses(&poses_path, &poses).unwrap();
    let out = |source: &[&str], name: &str| {
        let path = dir.path().join(name);
        emtsim()
            .arg("forward")
            .args(source)
            .arg("--poses")
            .arg(&poses_path)
            .args(["--noise-dbw", "-90", "--seed", "5", "--out"])
            .arg(&path)
            .assert()
            .success();
        std::fs::read_to_string(path).unwrap()
    };
    let by_preset = out(&["--preset", "b"], "preset.csv");
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b.toml");
    let by_file = out(&["--layout", file], "file.csv");
    assert_eq!(by_preset.lines().count(), 8);
    assert_eq!(by_preset, by_file);
    // Both at once is a usage error.
    emtsim()
        .args(["forward", "--preset", "b", "--layout", file, "--poses"])
        .arg(&poses_path)
        .args(["--out", "never.csv"])
        .assert()
        .code(2);
}

#[test]
fn solve_and_calibrate_accept_a_preset() {
    for path in ["solve", "calibrate"] {
        // A missing --voltages file is reached only after the layout source was accepted.
        let out = emtsim()
            .args([
                path,
                "--preset",
                "c",
                "--voltages",
                "missing.csv",
                "--out",
                "x",
            ])
            .args(if path == "calibrate" {
                vec!["--poses", "missing.csv"]
            } else {
                vec![]
            })
            .assert()
            .code(2)
            .get_output()
            .clone();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("missing.csv"), "{path}: {err}");
        assert!(!err.contains("unexpected argument"), "{path}: {err}");
    }
}

/// The subcommand names a completion script or man page must contain.
fn names() -> Vec<String> {
    subcommands()
        .into_iter()
        .map(|(p, _)| p.rsplit(' ').next().unwrap().to_string())
        .collect()
}

#[test]
fn completion_scripts_name_every_subcommand_and_bash_parses_its_own() {
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let out = emtsim()
            .args(["completions", shell])
            .assert()
            .success()
            .get_output()
            .stdout
            .clone();
        let script = String::from_utf8(out).unwrap();
        for name in names() {
            assert!(script.contains(&name), "{shell}: no {name}");
        }
        // Options of a nested subcommand are completed too.
        assert!(script.contains("process-accel-mm-s2"), "{shell}");
        let checker = match shell {
            "bash" => Some(("bash", "-n")),
            "zsh" => Some(("zsh", "-n")),
            "fish" => Some(("fish", "--no-execute")),
            _ => None,
        };
        let Some((prog, flag)) = checker else {
            continue;
        };
        let dir = common::tempdir();
        let file = dir.path().join("completion");
        std::fs::write(&file, &script).unwrap();
        match std::process::Command::new(prog)
            .arg(flag)
            .arg(&file)
            .output()
        {
            Ok(o) => assert!(
                o.status.success(),
                "{prog} {flag}: {}",
                String::from_utf8_lossy(&o.stderr)
            ),
            // zsh and fish are not installed everywhere; bash is.
            Err(_) => assert_ne!(prog, "bash", "bash is needed to check the bash script"),
        }
    }
    emtsim().args(["completions", "tcsh"]).assert().code(2);
}

/// The roff requests clap_mangen uses; anything else on a line starting with `.` is a typo.
const ROFF_REQUESTS: [&str; 12] = [
    ".TH", ".SH", ".SS", ".TP", ".IP", ".PP", ".RS", ".RE", ".br", ".sp", ".ie", ".el",
];

fn check_roff(name: &str, text: &str) {
    // clap_mangen opens with the conditional `.ie`/`.el` pair that defines the quote string.
    let th = text
        .lines()
        .find(|l| !l.starts_with(".ie ") && !l.starts_with(".el "))
        .unwrap_or_default();
    assert!(th.starts_with(".TH "), "{name}: starts with {th:?}");
    assert!(text.contains("\n.SH NAME\n"), "{name}: no NAME section");
    assert!(
        text.contains("\n.SH SYNOPSIS\n"),
        "{name}: no SYNOPSIS section"
    );
    for l in text
        .lines()
        .filter(|l| l.starts_with('.') && !l.starts_with(".\\"))
    {
        let req = l.split_whitespace().next().unwrap();
        assert!(
            ROFF_REQUESTS.contains(&req)
                || req == ".B"
                || req == ".I"
                || req == ".nf"
                || req == ".fi",
            "{name}: unknown request {l:?}"
        );
    }
}

#[test]
fn the_man_page_lists_every_subcommand_and_the_folder_has_one_page_each() {
    let out = emtsim()
        .arg("man")
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let page = String::from_utf8(out).unwrap();
    check_roff("emtsim.1", &page);
    assert!(
        page.contains("\n.TH emtsim 1 "),
        "{}",
        &page[..200.min(page.len())]
    );
    for (path, _) in subcommands().iter().filter(|(p, _)| !p.contains(' ')) {
        assert!(
            page.contains(&format!("emtsim\\-{}", path.replace('-', "\\-"))),
            "no {path}"
        );
    }

    let dir = common::tempdir();
    let out_dir = dir.path().join("man");
    emtsim()
        .args(["man", "--out"])
        .arg(&out_dir)
        .assert()
        .success();
    let mut files: Vec<String> = std::fs::read_dir(&out_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut expected: Vec<String> = subcommands()
        .iter()
        .map(|(p, _)| format!("emtsim-{}.1", p.replace(' ', "-")))
        .chain(["emtsim.1".to_string()])
        .collect();
    expected.sort();
    assert_eq!(files, expected);
    for f in &files {
        let text = std::fs::read_to_string(out_dir.join(f)).unwrap();
        check_roff(f, &text);
        let title = f.trim_end_matches(".1");
        let version = env!("CARGO_PKG_VERSION");
        assert!(
            text.contains(&format!(
                "\n.TH {title} 1  \"emtsim {version}\" \"emtsim manual\""
            )),
            "{f}"
        );
        // groff, where installed, formats it without a warning.
        if let Ok(o) = std::process::Command::new("groff")
            .args(["-k", "-man", "-Tutf8", "-ww", "-z"])
            .arg(out_dir.join(f))
            .output()
        {
            assert!(
                o.status.success() && o.stderr.is_empty(),
                "groff {f}: {}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
    }
    // The page of the accuracy command lists its options.
    let acc = std::fs::read_to_string(out_dir.join("emtsim-accuracy.1")).unwrap();
    for opt in ["preset", "layout", "noise\\-dbw", "grid", "json"] {
        assert!(
            acc.contains(&format!("\\-\\-{opt}")),
            "accuracy page: no --{opt}"
        );
    }
}
