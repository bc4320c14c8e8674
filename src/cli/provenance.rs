//! Provenance of the `--json` objects: which emtsim and which arguments made a result.
//!
//! Every JSON object a command prints goes through [`super::common::print_json`], which calls
//! [`stamp`]. It adds, where the object has no such key yet:
//!
//! - `"emtsim_version"`: the crate version (`CARGO_PKG_VERSION`);
//! - `"command"`: the subcommand path, e.g. `"accuracy"` or `"experiment kalman"`;
//! - `"args"`: every option of that subcommand as it was in effect — given on the command line or
//!   left at its default — keyed by its long name with `_` for `-` (`noise_dbw`, `search_mm`):
//!   numbers as numbers, flags as booleans, lists (`--grid`) as arrays, everything else (paths,
//!   presets, objectives) as the text given; an option without a value and without a default is
//!   absent. `--json` itself is left out;
//! - what the shared option groups resolved ([`note`]): `"layout"`, the name of the layout loaded
//!   through `--preset`/`--layout`, and `"noise_dbw"`, the noise level in effect after defaults
//!   (`null`: no noise).
//!
//! The arguments are taken from clap's matches, which the binary records once with [`record`]
//! right after parsing, so an option that a command gains later is traced without more code.
//! Used in-process without [`record`] (a test calling a command's `run`), `"command"` and
//! `"args"` are `null`.

use serde_json::{Map, Value};
use std::sync::{Mutex, OnceLock};

/// The subcommand path and its arguments, recorded by [`record`].
static INVOCATION: OnceLock<(String, Map<String, Value>)> = OnceLock::new();

/// Values the shared option groups resolved (layout name, noise level), see [`note`].
static NOTES: Mutex<Option<Map<String, Value>>> = Mutex::new(None);

/// The version written into every JSON object.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Records the subcommand path and its arguments from the parsed command line. `cmd` is the
/// command definition the matches came from. Only the first call counts.
pub fn record(cmd: &clap::Command, matches: &clap::ArgMatches) {
    let _ = INVOCATION.set(invocation(cmd, matches));
}

/// The subcommand path (`"experiment kalman"`) and the arguments of the innermost subcommand.
pub fn invocation(cmd: &clap::Command, matches: &clap::ArgMatches) -> (String, Map<String, Value>) {
    let mut path = Vec::new();
    let (mut cmd, mut m) = (cmd, matches);
    while let Some((name, sub_m)) = m.subcommand() {
        let Some(sub) = cmd.find_subcommand(name) else {
            break;
        };
        path.push(name.to_string());
        (cmd, m) = (sub, sub_m);
    }
    (path.join(" "), arguments(cmd, m))
}

/// Every argument of `cmd` that has a value in `m`, as JSON (see the module documentation).
fn arguments(cmd: &clap::Command, m: &clap::ArgMatches) -> Map<String, Value> {
    use clap::ArgAction;
    let mut out = Map::new();
    for arg in cmd.get_arguments() {
        let id = arg.get_id().as_str();
        if id == "json" {
            continue;
        }
        let multiple = match arg.get_action() {
            ArgAction::Help | ArgAction::HelpShort | ArgAction::HelpLong | ArgAction::Version => {
                continue;
            }
            ArgAction::Append => true,
            _ => false,
        };
        let Some(values) = typed_values(m, id) else {
            continue;
        };
        let value = if multiple {
            Value::Array(values)
        } else {
            match values.into_iter().next() {
                Some(v) => v,
                None => continue,
            }
        };
        out.insert(id.to_string(), value);
    }
    out
}

/// The values of argument `id` as JSON: numbers and booleans by their parsed type, anything
/// else as the text given. `None` when the argument has no value (not given, no default).
fn typed_values(m: &clap::ArgMatches, id: &str) -> Option<Vec<Value>> {
    macro_rules! try_type {
        ($($t:ty),*) => {$(
            if let Ok(v) = m.try_get_many::<$t>(id) {
                return v.map(|vals| vals.map(|x| number_or_null(*x as f64, serde_json::json!(*x))).collect());
            }
        )*};
    }
    if let Ok(v) = m.try_get_many::<bool>(id) {
        return v.map(|vals| vals.map(|b| Value::Bool(*b)).collect());
    }
    try_type!(f64, f32, u64, i64, usize, u32, i32, u16, u8);
    match m.try_get_raw(id) {
        Ok(Some(raw)) => Some(
            raw.map(|s| Value::String(s.to_string_lossy().into_owned()))
                .collect(),
        ),
        _ => None,
    }
}

/// `value`, or `null` when `x` is not finite (JSON has no NaN or infinity).
fn number_or_null(x: f64, value: Value) -> Value {
    if x.is_finite() { value } else { Value::Null }
}

/// Notes a value that a shared option group resolved (`"layout"`: the loaded layout's name,
/// `"noise_dbw"`: the noise level in effect), for [`stamp`].
pub fn note(key: &str, value: Value) {
    let mut notes = NOTES.lock().unwrap_or_else(|e| e.into_inner());
    notes.get_or_insert_with(Map::new).insert(key.into(), value);
}

/// `value` with the provenance keys added where it has none of that name (module
/// documentation). A value that is not an object is returned unchanged.
pub fn stamp(value: &Value) -> Value {
    stamp_with(value, true)
}

/// [`stamp`] without the resolved values of the shared groups (`layout`, `noise_dbw`): for an
/// object that the command's layout and noise options did not shape (the calibration part of
/// `emtsim report`, which uses its own layout and noise levels).
pub fn stamp_made_by(value: &Value) -> Value {
    stamp_with(value, false)
}

fn stamp_with(value: &Value, with_notes: bool) -> Value {
    let mut out = value.clone();
    let Some(obj) = out.as_object_mut() else {
        return out;
    };
    let mut add = |key: &str, v: Value| {
        obj.entry(key.to_string()).or_insert(v);
    };
    add("emtsim_version", Value::String(VERSION.into()));
    match INVOCATION.get() {
        Some((command, args)) => {
            add("command", Value::String(command.clone()));
            add("args", Value::Object(args.clone()));
        }
        None => {
            add("command", Value::Null);
            add("args", Value::Null);
        }
    }
    if with_notes {
        let notes = NOTES.lock().unwrap_or_else(|e| e.into_inner());
        for (k, v) in notes.iter().flatten() {
            add(k, v.clone());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{Arg, ArgAction, Command};

    fn cmd() -> Command {
        Command::new("emtsim").subcommand(
            Command::new("experiment").subcommand(
                Command::new("kalman")
                    .arg(
                        Arg::new("seed")
                            .long("seed")
                            .value_parser(clap::value_parser!(u64))
                            .default_value("1"),
                    )
                    .arg(
                        Arg::new("noise_dbw")
                            .long("noise-dbw")
                            .value_parser(clap::value_parser!(f64))
                            .allow_negative_numbers(true),
                    )
                    .arg(
                        Arg::new("grid")
                            .long("grid")
                            .value_parser(clap::value_parser!(f64))
                            .value_delimiter(',')
                            .action(ArgAction::Append),
                    )
                    .arg(Arg::new("preset").long("preset"))
                    .arg(Arg::new("csv").long("csv"))
                    .arg(
                        Arg::new("no_noise")
                            .long("no-noise")
                            .action(ArgAction::SetTrue),
                    )
                    .arg(Arg::new("json").long("json").action(ArgAction::SetTrue)),
            ),
        )
    }

    #[test]
    fn the_invocation_holds_typed_values_defaults_and_the_path() {
        let c = cmd();
        let m = c.clone().get_matches_from([
            "emtsim",
            "experiment",
            "kalman",
            "--noise-dbw",
            "-80.5",
            "--grid",
            "1,2,3",
            "--preset",
            "h",
            "--json",
        ]);
        let (path, args) = invocation(&c, &m);
        assert_eq!(path, "experiment kalman");
        assert_eq!(args["seed"], serde_json::json!(1)); // the default
        assert_eq!(args["noise_dbw"], serde_json::json!(-80.5));
        assert_eq!(args["grid"], serde_json::json!([1.0, 2.0, 3.0]));
        assert_eq!(args["preset"], serde_json::json!("h"));
        assert_eq!(args["no_noise"], serde_json::json!(false));
        assert!(!args.contains_key("csv"), "not given, no default");
        assert!(!args.contains_key("json"));
    }

    #[test]
    fn stamp_adds_the_version_and_keeps_existing_keys() {
        note("layout", serde_json::json!("noted"));
        let v = stamp(&serde_json::json!({"layout": "b", "value": 3}));
        assert_eq!(v["emtsim_version"], VERSION);
        assert_eq!(v["layout"], "b", "an existing key wins over a note");
        assert_eq!(v["value"], 3);
        let v = stamp(&serde_json::json!({"value": 3}));
        assert_eq!(v["layout"], "noted");
        assert_eq!(stamp(&serde_json::json!([1])), serde_json::json!([1]));
    }
}
