//! The CSV writers' float formatting (`sim::float_format`, Ryū digits laid out as `Display`) gives
//! the bytes of `format!("{v}")` for every value, and the fast CSV reader the values of
//! `str::parse` (issue 12: CSV faster with the same bytes).

use emtsim::sim::csv_fast_path::parse_numeric;
use emtsim::sim::float_format::{push_f64, push_usize};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn check(v: f64, buf: &mut Vec<u8>) {
    buf.clear();
    push_f64(buf, v);
    assert_eq!(
        std::str::from_utf8(buf).unwrap(),
        format!("{v}"),
        "bits {:#018x}",
        v.to_bits()
    );
}

#[test]
fn push_f64_writes_the_bytes_of_display_for_random_bit_patterns() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut buf = Vec::new();
    for _ in 0..300_000 {
        check(f64::from_bits(rng.random()), &mut buf);
    }
}

#[test]
fn push_f64_writes_the_bytes_of_display_for_the_values_emtsim_writes() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut buf = Vec::new();
    // Millimetres, degrees, volts and errors of every magnitude, and rounded decimals.
    for _ in 0..200_000 {
        let mag = 10f64.powi(rng.random_range(-20..20));
        check(rng.random_range(-1.0..1.0) * mag, &mut buf);
        let decimals = rng.random_range(0..8);
        let v: f64 =
            (rng.random_range(-1e6..1e6f64) * 10f64.powi(decimals)).round() / 10f64.powi(decimals);
        check(v, &mut buf);
    }
}

#[test]
fn push_f64_writes_the_bytes_of_display_for_edge_cases() {
    let mut buf = Vec::new();
    let mut values = vec![
        0.0,
        -0.0,
        1.0,
        -1.0,
        0.1,
        0.2 + 0.1,
        1e15,
        1e16,
        1e17,
        1.5e16,
        123456789012345680.0,
        1e-5,
        1e-6,
        1e-7,
        1e22,
        1e23,
        f64::MAX,
        f64::MIN,
        f64::MIN_POSITIVE,
        f64::EPSILON,
        5e-324,
        -5e-324,
        f64::from_bits(0x000f_ffff_ffff_ffff), // the largest subnormal
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for e in -324..=308 {
        values.push(10f64.powi(e));
        values.push(-(2f64.powi(e.clamp(-1074, 1023))));
    }
    for i in 0..100_000u64 {
        values.push(i as f64);
        values.push(i as f64 / 1000.0);
        values.push((1u64 << 53) as f64 - i as f64);
    }
    for v in values {
        check(v, &mut buf);
    }
}

#[test]
fn push_usize_writes_the_bytes_of_display() {
    let mut buf = Vec::new();
    for v in [0usize, 1, 9, 10, 99, 100, 12345, usize::MAX] {
        buf.clear();
        push_usize(&mut buf, v);
        assert_eq!(std::str::from_utf8(&buf).unwrap(), v.to_string());
    }
}

fn header(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

#[test]
fn the_fast_reader_gives_the_values_of_str_parse_for_plain_files() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let h = header(&["a", "b", "c"]);
    let mut text = String::from("a,b,c\n");
    let mut expected = Vec::new();
    // Enough rows for several parallel chunks, in the forms emtsim and others write.
    for i in 0..60_000 {
        let row: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1e3..1e3));
        let fields: Vec<String> = match i % 3 {
            0 => row.iter().map(|v| format!("{v}")).collect(),
            1 => row.iter().map(|v| format!("{v:e}")).collect(),
            _ => row.iter().map(|v| format!("{v:.3}")).collect(),
        };
        expected.extend(fields.iter().map(|f| f.parse::<f64>().unwrap()));
        text += &fields.join(",");
        text += if i % 7 == 0 { "\r\n" } else { "\n" };
    }
    let got = parse_numeric(text.as_bytes(), &h).expect("a plain file takes the fast path");
    assert_eq!(got.len(), expected.len());
    assert!(
        got.iter()
            .zip(&expected)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
    // The last line without its line end.
    let got = parse_numeric(b"a,b,c\n1,2,3\n4,5,6", &h).unwrap();
    assert_eq!(got, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
}

#[test]
fn the_fast_reader_leaves_every_unusual_file_to_the_csv_crate() {
    let h = header(&["a", "b"]);
    for text in [
        "a,b\n",              // no rows
        "a,b",                // no line end, no rows
        "a, b\n1,2\n",        // header with a space
        "a,c\n1,2\n",         // other header
        "a,b\n1, 2\n",        // a space in a field
        "a,b\n\"1\",2\n",     // quotes
        "a,b\n1,2\n\n3,4\n",  // a blank line
        "a,b\n1\n",           // a short row
        "a,b\n1,2,3\n",       // a long row
        "a,b\n1,x\n",         // not a number
        "a,b\n1,1e999\n",     // not finite
        "a,b\n1,inf\n",       // not finite
        "a,b\n1,2\r3,4\n",    // a lone carriage return
        "\u{feff}a,b\n1,2\n", // a byte-order mark
        "a,b\n1,\n",          // an empty field
        "a,b\n1,NaN\n",       // not a number that is finite
        "a,b\n1,2 \n",        // a space at the end of a line
        "a,b\n1,2\r\r\n",     // two carriage returns
        "a,b\n1,+\n",         // a sign alone
        "a,b\n1,\u{ff12}\n",  // a full-width digit
        "a,b\n1,2\n,\n",      // two empty fields
    ] {
        assert_eq!(parse_numeric(text.as_bytes(), &h), None, "{text:?}");
    }
    // Bytes that are not UTF-8.
    assert_eq!(parse_numeric(b"a,b\n1,\xff\n", &h), None);
    // A carriage return ending the last line, which has no line end, as the csv crate reads it.
    assert_eq!(
        parse_numeric(b"a,b\n1,2\n3,4\r", &h),
        Some(vec![1.0, 2.0, 3.0, 4.0])
    );
}

/// The 6-DOF accuracy report and poses file (now written by the parallel fast path) hold the
/// bytes of the `csv` crate's writer with `format!` for the same values, and a non-finite value
/// is refused with nothing written.
#[test]
fn the_6dof_accuracy_and_poses_writers_give_the_bytes_of_the_csv_crate_path() {
    use emtsim::experiments::sixdof_accuracy::{
        ACCURACY6_HEADER, accuracy6, poses6_of, write_accuracy6,
    };
    use emtsim::sim::csv_io::write_rows;
    use emtsim::sim::pose6::POSE6_HEADER;
    use emtsim::sim::pose6_csv::write_poses6;
    use emtsim::sim::{NoiseModel, TestVolume};
    let layout = emtsim::sim::layout_file::load_layout(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/presets/b-6dof.toml"
    )))
    .unwrap();
    let poses = poses6_of(&TestVolume::paper());
    let results = accuracy6(&layout, &poses, NoiseModel::Dbw(-100.0), 3).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (fast, slow) = (dir.path().join("fast.csv"), dir.path().join("slow.csv"));
    write_accuracy6(&fast, &results).unwrap();
    let header: Vec<String> = ACCURACY6_HEADER.map(String::from).to_vec();
    write_rows(
        &slow,
        &header,
        results.iter().map(|r| {
            let mut row: Vec<String> = r.truth.to_mm_quat().map(|v| format!("{v}")).to_vec();
            row.extend(r.solve.pose.to_mm_quat().map(|v| format!("{v}")));
            row.push(format!("{}", r.errors.position_m * 1e3));
            row.push(format!("{}", r.errors.rotation_rad.to_degrees()));
            row.push(format!("{}", r.errors.roll_rad.to_degrees()));
            row.push(r.solve.converged.to_string());
            row
        }),
    )
    .unwrap();
    assert_eq!(std::fs::read(&fast).unwrap(), std::fs::read(&slow).unwrap());
    write_poses6(&fast, &poses).unwrap();
    let header: Vec<String> = POSE6_HEADER.map(String::from).to_vec();
    write_rows(
        &slow,
        &header,
        poses.iter().map(|p| p.to_mm_quat().map(|v| format!("{v}"))),
    )
    .unwrap();
    let written = std::fs::read(&fast).unwrap();
    assert_eq!(written, std::fs::read(&slow).unwrap());
    let mut bad = results.clone();
    bad[3].errors.rotation_rad = f64::NAN;
    let err = write_accuracy6(&fast, &bad).unwrap_err().to_string();
    assert!(err.contains("line 5, column rot_err_deg"), "{err}");
    assert_eq!(std::fs::read(&fast).unwrap(), written);
}
