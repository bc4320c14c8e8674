//! Every physical parameter has a stated valid range (issue 11, item 3): the README's tables are
//! the code's, and the ranges are enforced where the values enter.

use emtsim::sim::layout_file::{layout_to_toml, parse_layout};
use emtsim::sim::presets::preset;
use emtsim::sim::{size_limits, valid_range};
use std::path::Path;

fn readme() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap()
}

#[test]
fn the_readme_states_the_valid_ranges_of_the_code() {
    let table = valid_range::markdown_table();
    assert!(
        readme().contains(&table),
        "README.md lacks the current table of valid ranges:\n{table}"
    );
}

#[test]
fn the_readme_states_the_size_limits_of_the_code() {
    let text = readme();
    for l in size_limits::ALL {
        let row = format!("| `{}` | {} {} |", l.name, l.max, l.counts);
        assert!(text.contains(&row), "README.md lacks the limit row {row}");
    }
}

#[test]
fn the_presets_lie_inside_every_range() {
    for id in ["a", "b", "c", "d", "e", "f", "g", "h"] {
        let layout = preset(id).unwrap();
        valid_range::check_layout(&layout).unwrap();
        // And their files parse back.
        parse_layout(&layout_to_toml(&layout), Path::new("p.toml")).unwrap();
    }
}

#[test]
fn each_layout_range_is_enforced_at_both_ends() {
    let base = layout_to_toml(&preset("b").unwrap());
    // The first line of each key: [transmitter] before [sensor].
    for (name, range) in [
        ("radius_mm", &valid_range::TRANSMITTER_RADIUS_MM),
        ("height_mm", &valid_range::TRANSMITTER_HEIGHT_MM),
        ("turns", &valid_range::TRANSMITTER_TURNS),
        ("current_a", &valid_range::CURRENT_A),
        ("frequency_hz", &valid_range::FREQUENCY_HZ),
        ("core_permeability", &valid_range::CORE_PERMEABILITY),
        ("amplifier_gain", &valid_range::AMPLIFIER_GAIN),
    ] {
        let line = base
            .lines()
            .find(|l| l.starts_with(&format!("{name} = ")))
            .unwrap_or_else(|| panic!("{name} not in\n{base}"));
        for (v, ok) in [
            (range.min, true),
            (range.max, true),
            (range.min - range.min.abs().max(1e-3) * 0.5, false),
            (range.max * 2.0, false),
        ] {
            let text = base.replacen(line, &format!("{name} = {v:e}"), 1);
            let r = parse_layout(&text, Path::new("r.toml"));
            assert_eq!(r.is_ok(), ok, "{name} = {v:e}: {r:?}");
            if let Err(e) = r {
                assert!(e.to_string().contains(&range.describe()), "{e}");
            }
        }
    }
}
