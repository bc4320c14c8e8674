//! The shipped presets equal the paper's Table 1 (transcribed here independently of the TOML).

use emtsim::sim::layout_file::{layout_to_toml, parse_layout};
use emtsim::sim::presets::{preset, preset_ids};
use std::path::Path;

type Rows = [[f64; 8]; 5];

fn table1(id: &str) -> Rows {
    let sp = [
        [-60., -20., 20., 60., -60., -20., 20., 60.],
        [50., 50., 50., 50., -50., -50., -50., -50.],
        [0.; 8],
    ];
    let av = [
        [-300., -300., 300., 300., -300., -300., 300., 300.],
        [-300., -300., 300., 300., 300., 300., -300., -300.],
        [600., 0., 600., 0., 600., 0., 600., 0.],
    ];
    let mo = [
        [0., 20., 40., 60., 80., 100., 120., 140.],
        [0., 30., 60., 90., 120., 150., 180., 210.],
    ];
    let so = [[0.; 8], [0.; 8]];
    match id {
        "a" => [sp[0], sp[1], sp[2], so[0], so[1]],
        "b" => [sp[0], sp[1], sp[2], mo[0], mo[1]],
        "e" => [av[0], av[1], av[2], so[0], so[1]],
        "f" => [av[0], av[1], av[2], mo[0], mo[1]],
        "c" => [
            [74., 112.90, -114., -72.90, 74., 112.90, -114., -72.90],
            [184., 182.90, -84., -82.90, -184., -182.90, 84., 82.90],
            [0., 8.80, 0., 8.80, 0., 8.80, 0., 8.80],
            [45., 225., 45., 45., 135., 315., 315., 135.],
            [
                153.65, 162.47, 206.35, 342.47, 206.35, 17.53, 206.35, 197.53,
            ],
        ],
        "d" => [
            [-310., -270., 20., 60., -60., 480., 20., 60.],
            [50., 50., 50., 50., -300., -50., -50., 450.],
            [0.; 8],
            [1., 257., 31., 0., 6., 256.50, 251., 0.],
            [125.50, 110., 0., 256., 128., 255.50, 78.25, 63.50],
        ],
        "g" => [
            [97.20, 97.20, -97.20, -97.20, 97.20, 97.20, -97.20, -97.20],
            [97.20, 97.20, -97.20, -97.20, -97.20, -97.20, 97.20, 97.20],
            [571.20, 28.80, 571.20, 28.80, 571.20, 28.80, 571.20, 28.80],
            [45., 225., 45., 45., 135., 315., 315., 135.],
            [
                197.75, 197.75, 162.25, 17.75, 162.25, 134.25, 162.25, 162.25,
            ],
        ],
        "h" => [
            [-280., -280., 280., 280., -280., -30., -220., 280.],
            [220., -280., 30., 30., 280., 30., -280., 220.],
            [330., 520., 330., 270., 455., 20., 80., 20.],
            [258., 0., 255., 0.25, 0., 1., 273., 257.50],
            [256., 251.50, 129., 132., 71., 30., 0., 257.50],
        ],
        _ => unreachable!(),
    }
}

#[test]
fn presets_equal_table_1() {
    for id in preset_ids() {
        let layout = preset(id).unwrap();
        let t = table1(id);
        assert_eq!(layout.coils.len(), 8);
        assert!(
            !layout.description.is_empty(),
            "preset {id} has no description"
        );
        for (i, c) in layout.coils.iter().enumerate() {
            let got = [
                c.position.x * 1e3,
                c.position.y * 1e3,
                c.position.z * 1e3,
                c.phi.to_degrees(),
                c.theta.to_degrees(),
            ];
            for k in 0..5 {
                assert!(
                    (got[k] - t[k][i]).abs() < 1e-9,
                    "preset {id} coil {} field {k}: {} vs {}",
                    i + 1,
                    got[k],
                    t[k][i]
                );
            }
            assert!((c.radius_m - 0.015).abs() < 1e-15 && (c.turns - 207.0).abs() < 1e-12);
        }
    }
}

#[test]
fn layout_toml_round_trips() {
    for id in preset_ids() {
        let layout = preset(id).unwrap();
        let mut modified = layout.clone();
        modified.coils[2].turns = 150.0; // a per-coil override must survive too
        modified.coils[4].radius_m = 0.012;
        let back = parse_layout(&layout_to_toml(&modified), Path::new("round-trip.toml")).unwrap();
        assert_eq!(back.coils.len(), modified.coils.len());
        for (a, b) in back.coils.iter().zip(&modified.coils) {
            assert!(a.position.distance(b.position) < 1e-15);
            assert!((a.phi - b.phi).abs() < 1e-15 && (a.theta - b.theta).abs() < 1e-15);
            assert!((a.turns - b.turns).abs() < 1e-12 && (a.radius_m - b.radius_m).abs() < 1e-15);
        }
        assert_eq!(back.name, modified.name);
    }
}
