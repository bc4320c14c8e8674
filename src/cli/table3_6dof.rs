//! `emtsim table3 --sixdof`: the Table 3 layout of figures for a 6-DOF sensor (the two-coil
//! sensor of presets/b-6dof.toml on every preset's transmitters).

use super::common::{json_num, print_json};
use super::table3::Args;
use crate::experiments::sixdof_accuracy::{Accuracy6Summary, reference_sensor_coils, table3_6dof};
use crate::sim::Stats;
use crate::sim::csv_io::write_rows;
use anyhow::Result;

/// A measure of the table: JSON/CSV key, title, and the statistics it picks.
type Measure = (&'static str, &'static str, fn(&Accuracy6Summary) -> Stats);

fn stat(s: &Stats, k: usize) -> f64 {
    [s.mean, s.rms, s.max, s.p95][k]
}

/// Runs `emtsim table3 --sixdof` (table, `--json` or `--csv` as `table3`).
pub fn run(args: &Args) -> Result<()> {
    let rows = table3_6dof(&reference_sensor_coils()?, args.seed)?;
    let names = ["Mean", "RMS", "Max", "95th Percentile"];
    let measures: [Measure; 3] = [
        ("position_mm", "Position error (mm)", |s| s.position_mm),
        ("rotation_deg", "Rotation error (deg)", |s| s.rotation_deg),
        (
            "roll_deg",
            "|Roll error| about the mean coil axis (deg)",
            |s| s.roll_deg,
        ),
    ];
    if let Some(path) = &args.csv {
        let header: Vec<String> = ["layout", "measure", "statistic", "emtsim"]
            .map(String::from)
            .to_vec();
        let mut lines = Vec::new();
        for (id, s) in &rows {
            for (key, _, pick) in &measures {
                for (k, name) in names.iter().enumerate() {
                    lines.push(vec![
                        id.clone(),
                        key.to_string(),
                        name.to_string(),
                        stat(&pick(s), k).to_string(),
                    ]);
                }
            }
        }
        write_rows(path, &header, lines)?;
    }
    if args.json {
        let mut layouts = serde_json::Map::new();
        for (id, s) in &rows {
            let mut o = serde_json::Map::new();
            for (key, _, pick) in &measures {
                let st = pick(s);
                o.insert(
                    key.to_string(),
                    serde_json::json!({"mean": json_num(st.mean), "rms": json_num(st.rms),
                        "max": json_num(st.max), "p95": json_num(st.p95)}),
                );
            }
            o.insert("failed".into(), serde_json::json!(s.failed));
            layouts.insert(id.clone(), serde_json::Value::Object(o));
        }
        return print_json(&serde_json::json!({
            "sensor": "presets/b-6dof.toml (two coils, axes 10 deg apart)",
            "poses": 726, "noise_dbw": -100.0, "seed": args.seed, "layouts": layouts }));
    }
    println!(
        "Table 3 for a 6-DOF sensor (two coils 10 deg apart, presets/b-6dof.toml) — 726 test poses with roll = yaw, -100 dBW, seed {}",
        args.seed
    );
    let mut head = format!("{:<22}", "Coil arrangement");
    for (id, _) in &rows {
        head += &format!("{id:>10}");
    }
    println!("{head}");
    for (_, title, pick) in &measures {
        println!("{title}");
        for (k, name) in names.iter().enumerate() {
            let mut line = format!("  {name:<20}");
            for (_, s) in &rows {
                line += &format!("{:>10.3}", stat(&pick(s), k));
            }
            println!("{line}");
        }
    }
    let failed: Vec<String> = rows
        .iter()
        .map(|(id, s)| format!("{id} {}", s.failed))
        .collect();
    println!("Failed solves: {}", failed.join(", "));
    Ok(())
}
