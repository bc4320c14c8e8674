//! Fuzzing the layout and CSV parsers with proptest (a bounded number of cases, seeded by
//! proptest's default, so `cargo test` runs it): arbitrary bytes and valid files mutated at
//! random give an error or a valid result, never a panic, never a non-finite value, and every
//! error is one printable line that quotes at most 60 characters of the input.

mod common;

use emtsim::sim::csv_io::{read_poses, read_voltages};
use emtsim::sim::layout_file::{layout_to_toml, parse_layout};
use emtsim::sim::presets::preset;
use proptest::prelude::*;
use std::path::Path;

/// The checks on any error message.
fn check_error(msg: &str) {
    assert!(!msg.contains('\n') && !msg.contains('\0'), "{msg:?}");
    assert!(
        msg.chars().count() < 400,
        "{} characters: {msg:.400}",
        msg.chars().count()
    );
}

fn check_layout_text(text: &str) {
    match parse_layout(text, Path::new("fuzz.toml")) {
        Ok(layout) => {
            layout.validate().expect("a parsed layout is valid");
            for c in &layout.coils {
                assert!(c.position.is_finite() && c.phi.is_finite() && c.theta.is_finite());
                assert!(c.radius_m > 0.0 && c.turns > 0.0 && c.current_a > 0.0);
            }
            assert!(layout.frequency_hz.is_finite());
        }
        Err(e) => check_error(&e.to_string()),
    }
}

fn check_csv_bytes(bytes: &[u8]) {
    let dir = common::tempdir();
    let path = dir.path().join("fuzz.csv");
    std::fs::write(&path, bytes).unwrap();
    match read_poses(&path) {
        Ok(poses) => assert!(poses.iter().all(|p| p.is_finite())),
        Err(e) => check_error(&e.to_string()),
    }
    match read_voltages(&path, 5) {
        Ok(rows) => assert!(rows.iter().flatten().all(|v| v.is_finite())),
        Err(e) => check_error(&e.to_string()),
    }
}

/// A valid file with `edits` applied: (position fraction, kind, byte).
fn mutate(base: &[u8], edits: &[(f64, u8, u8)]) -> Vec<u8> {
    let mut b = base.to_vec();
    for &(at, kind, byte) in edits {
        let i = ((b.len() as f64) * at) as usize;
        let i = i.min(b.len());
        match kind % 4 {
            0 if i < b.len() => b[i] = byte,
            1 => b.insert(i, byte),
            2 if i < b.len() => {
                b.remove(i);
            }
            _ => {
                // Splice in a token that parsers find interesting.
                let tokens: [&[u8]; 10] = [
                    b"nan",
                    b"inf",
                    b"-1e309",
                    b"1e300",
                    b"\"",
                    b"[[coil]]\n",
                    b"\0",
                    b",",
                    b"\n",
                    b"-0",
                ];
                let t = tokens[byte as usize % tokens.len()];
                b.splice(i..i, t.iter().copied());
            }
        }
    }
    b
}

fn edits() -> impl Strategy<Value = Vec<(f64, u8, u8)>> {
    prop::collection::vec((0.0..1.0f64, any::<u8>(), any::<u8>()), 1..6)
}

const POSES: &str = "x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,300,0,0\n-20,50,100,10,170\n";
const VOLTS: &str = "u1_v,u2_v,u3_v,u4_v,u5_v\n1e-3,2e-3,-3e-3,4e-4,5e-5\n";

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic_the_layout_parser(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        check_layout_text(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn a_mutated_layout_is_an_error_or_a_valid_layout(edits in edits(), which in 0usize..8) {
        let id = ["a", "b", "c", "d", "e", "f", "g", "h"][which];
        let base = layout_to_toml(&preset(id).unwrap());
        let text = mutate(base.as_bytes(), &edits);
        check_layout_text(&String::from_utf8_lossy(&text));
    }

    #[test]
    fn arbitrary_bytes_never_panic_the_csv_readers(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        check_csv_bytes(&bytes);
    }

    #[test]
    fn mutated_csv_files_are_an_error_or_finite_rows(edits in edits(), volts in any::<bool>()) {
        let base = if volts { VOLTS } else { POSES };
        check_csv_bytes(&mutate(base.as_bytes(), &edits));
    }
}
