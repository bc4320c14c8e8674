//! The CSV of an accuracy protocol run ([`super::accuracy_protocol::ProtocolResult`]): one row per
//! grid position, per neighbour pair and per rotation step, under one header
//! ([`PROTOCOL_HEADER`]); the columns a row's kind does not use are empty. Written atomically
//! (`sim::csv_io::write_rows`), numbers in Rust's shortest round-trip form, millimetres and
//! degrees.
//!
//! - `position` rows: `index` (1-based), the true position (`x_mm`, `y_mm`, `z_mm`), its
//!   `jitter_mm`, `precision_mm`, `trueness_mm` and `failed` solves.
//! - `distance` rows: `index` (1-based pair), the two positions `pair_a`, `pair_b` (1-based) and
//!   `distance_error_mm` (measured distance of their means minus the grid step).
//! - `rotation` rows: `index` k (1-based step) and `rotation_error_deg` (measured step minus the
//!   nominal step).

use super::accuracy_protocol::ProtocolResult;
use crate::sim::error::Result;
use std::path::Path;

/// The header of the protocol CSV.
pub const PROTOCOL_HEADER: [&str; 13] = [
    "kind",
    "index",
    "x_mm",
    "y_mm",
    "z_mm",
    "jitter_mm",
    "precision_mm",
    "trueness_mm",
    "failed",
    "pair_a",
    "pair_b",
    "distance_error_mm",
    "rotation_error_deg",
];

/// The rows of `r`, in the order of the module documentation.
pub fn protocol_csv_rows(r: &ProtocolResult) -> Vec<Vec<String>> {
    let n = PROTOCOL_HEADER.len();
    let row = |kind: &str, index: usize, cells: &[(usize, String)]| {
        let mut v = vec![String::new(); n];
        v[0] = kind.to_string();
        v[1] = index.to_string();
        for (k, c) in cells {
            v[*k] = c.clone();
        }
        v
    };
    let mm = |m: f64| format!("{}", m * 1e3);
    let mut out = Vec::new();
    for (j, p) in r.positions.iter().enumerate() {
        out.push(row(
            "position",
            j + 1,
            &[
                (2, mm(p.truth.x)),
                (3, mm(p.truth.y)),
                (4, mm(p.truth.z)),
                (5, mm(p.jitter_m)),
                (6, mm(p.precision_m)),
                (7, mm(p.trueness_m)),
                (8, p.failed.to_string()),
            ],
        ));
    }
    for (k, (&(a, b), e)) in r
        .config
        .neighbour_pairs()
        .iter()
        .zip(&r.distance_errors_m)
        .enumerate()
    {
        out.push(row(
            "distance",
            k + 1,
            &[
                (9, (a + 1).to_string()),
                (10, (b + 1).to_string()),
                (11, mm(*e)),
            ],
        ));
    }
    for (k, e) in r.rotation_errors_rad.iter().enumerate() {
        out.push(row(
            "rotation",
            k + 1,
            &[(12, format!("{}", e.to_degrees()))],
        ));
    }
    out
}

/// Writes the protocol CSV of `r` to `path`, atomically.
pub fn write_protocol_csv(path: &Path, r: &ProtocolResult) -> Result<()> {
    let header: Vec<String> = PROTOCOL_HEADER.iter().map(|s| s.to_string()).collect();
    crate::sim::csv_io::write_rows(path, &header, protocol_csv_rows(r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::accuracy_protocol::{AccuracyProtocol, ProtocolConfig};
    use crate::sim::NoiseModel;
    use crate::sim::presets::preset;

    #[test]
    fn the_csv_round_trips_the_figures_of_the_run() {
        let r = AccuracyProtocol::with_noise(
            &preset("b").unwrap(),
            NoiseModel::Dbw(-100.0),
            2,
            ProtocolConfig {
                samples: 3,
                ..ProtocolConfig::standard()
            },
        )
        .unwrap()
        .finish()
        .unwrap();
        let dir = std::env::temp_dir().join(format!("emtsim-protocol-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("protocol.csv");
        write_protocol_csv(&path, &r).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), PROTOCOL_HEADER.join(","));
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        let c = &r.config;
        assert_eq!(
            rows.len(),
            c.positions() + c.neighbour_pairs().len() + c.rotation_steps
        );
        // Read back, the numbers are the run's (shortest round-trip form: exact).
        let num = |s: &str| s.parse::<f64>().unwrap();
        let p = &r.positions[7];
        let row = &rows[7];
        assert_eq!((row[0], row[1]), ("position", "8"));
        assert_eq!(num(row[5]), p.jitter_m * 1e3);
        assert_eq!(num(row[7]), p.trueness_m * 1e3);
        assert_eq!(num(row[2]), p.truth.x * 1e3);
        let d0 = &rows[c.positions()];
        assert_eq!(d0[0], "distance");
        let (a, b) = c.neighbour_pairs()[0];
        assert_eq!((num(d0[9]), num(d0[10])), ((a + 1) as f64, (b + 1) as f64));
        assert_eq!(num(d0[11]), r.distance_errors_m[0] * 1e3);
        let last = rows.last().unwrap();
        assert_eq!(last[0], "rotation");
        assert_eq!(
            num(last[12]),
            r.rotation_errors_rad.last().unwrap().to_degrees()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
