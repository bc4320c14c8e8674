//! `emtsim stream` from the outside: an OpenIGTLink client written here from the protocol's
//! definition alone (58-byte big-endian header, CRC-64 ECMA-182 computed bit by bit, the
//! TRANSFORM body), the record file, disconnects, signals and bad input. Loopback only; every
//! wait is bounded.

use std::io::{BufRead, BufReader, Read};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, ChildStderr, Command, Stdio};
use std::time::{Duration, Instant};

/// CRC-64 ECMA-182, MSB first: polynomial 0x42F0E1EBA9EA3693, initial value 0, no reflection,
/// no final xor; bit by bit, independent of the `crc` crate the program uses.
fn crc64_bitwise(bytes: &[u8]) -> u64 {
    const POLY: u64 = 0x42F0_E1EB_A9EA_3693;
    let mut crc = 0u64;
    for &b in bytes {
        crc ^= (b as u64) << 56;
        for _ in 0..8 {
            crc = if crc & (1 << 63) != 0 {
                (crc << 1) ^ POLY
            } else {
                crc << 1
            };
        }
    }
    crc
}

#[test]
fn bitwise_crc_matches_the_published_check_value() {
    assert_eq!(crc64_bitwise(b"123456789"), 0x6C40_DF5F_0B49_7347);
}

/// One parsed message.
#[derive(Debug, Clone)]
struct Message {
    device: String,
    t_s: f64,
    /// Column-major 3×3 rotation then translation (mm).
    values: [f32; 12],
}

/// Reads one message, checking every header field.
fn read_message(stream: &mut TcpStream) -> std::io::Result<Message> {
    let mut header = [0u8; 58];
    stream.read_exact(&mut header)?;
    let version = u16::from_be_bytes([header[0], header[1]]);
    assert_eq!(version, 1, "version");
    assert_eq!(&header[2..14], b"TRANSFORM\0\0\0", "type");
    let name = &header[14..34];
    let end = name.iter().position(|&b| b == 0).unwrap_or(20);
    assert!(name[end..].iter().all(|&b| b == 0), "device name padding");
    let device = String::from_utf8(name[..end].to_vec()).expect("ASCII device name");
    let stamp = u64::from_be_bytes(header[34..42].try_into().unwrap());
    let body_size = u64::from_be_bytes(header[42..50].try_into().unwrap());
    assert_eq!(body_size, 48, "body size");
    let crc = u64::from_be_bytes(header[50..58].try_into().unwrap());
    let mut body = [0u8; 48];
    stream.read_exact(&mut body)?;
    assert_eq!(crc, crc64_bitwise(&body), "CRC-64 of the body");
    let mut values = [0f32; 12];
    for (v, c) in values.iter_mut().zip(body.chunks_exact(4)) {
        *v = f32::from_be_bytes(c.try_into().unwrap());
    }
    let t_s = (stamp >> 32) as f64 + (stamp & 0xFFFF_FFFF) as f64 / 4_294_967_296.0;
    Ok(Message {
        device,
        t_s,
        values,
    })
}

/// A running `emtsim stream` and the port it serves.
struct Stream {
    child: Child,
    /// Just before the process was started.
    spawned: Instant,
    port: u16,
    _stderr: BufReader<ChildStderr>,
}

impl Drop for Stream {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start(args: &[&str]) -> Stream {
    let spawned = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_emtsim"))
        .arg("stream")
        .args(["--port", "0"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn emtsim stream");
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    stderr.read_line(&mut line).expect("start line");
    let port = line
        .split("127.0.0.1:")
        .nth(1)
        .and_then(|s| s.split(',').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line:?}"));
    Stream {
        child,
        spawned,
        port,
        _stderr: stderr,
    }
}

fn connect(port: u16) -> TcpStream {
    let s = TcpStream::connect(("127.0.0.1", port)).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s
}

/// Waits (at most 20 s) for the process to end; its exit code and stdout.
fn finish(mut s: Stream) -> (i32, String) {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        if let Some(status) = s.child.try_wait().unwrap() {
            let mut out = String::new();
            s.child
                .stdout
                .take()
                .unwrap()
                .read_to_string(&mut out)
                .unwrap();
            return (status.code().unwrap_or(-1), out);
        }
        assert!(Instant::now() < deadline, "emtsim stream did not end");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn json(out: &str) -> serde_json::Value {
    serde_json::from_str(out.lines().last().expect("a JSON line")).expect("JSON")
}

/// `(t_s, device, [x, y, z, qw, qx, qy, qz])` rows of a record file.
fn read_record(path: &Path) -> Vec<(f64, String, [f64; 7])> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t_s,device,x_mm,y_mm,z_mm,qw,qx,qy,qz"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 9, "{l}");
            let v: Vec<f64> = f[2..].iter().map(|s| s.parse().unwrap()).collect();
            (
                f[0].parse().unwrap(),
                f[1].to_string(),
                v.try_into().unwrap(),
            )
        })
        .collect()
}

/// The quaternion (w, x, y, z), w ≥ 0, of a column-major rotation (Shepperd's method).
fn quaternion(r: &[[f64; 3]; 3]) -> [f64; 4] {
    // r[c][row]
    let m = |row: usize, col: usize| r[col][row];
    let tr = m(0, 0) + m(1, 1) + m(2, 2);
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            0.25 * s,
            (m(2, 1) - m(1, 2)) / s,
            (m(0, 2) - m(2, 0)) / s,
            (m(1, 0) - m(0, 1)) / s,
        ]
    } else if m(0, 0) > m(1, 1) && m(0, 0) > m(2, 2) {
        let s = (1.0 + m(0, 0) - m(1, 1) - m(2, 2)).sqrt() * 2.0;
        [
            (m(2, 1) - m(1, 2)) / s,
            0.25 * s,
            (m(0, 1) + m(1, 0)) / s,
            (m(0, 2) + m(2, 0)) / s,
        ]
    } else if m(1, 1) > m(2, 2) {
        let s = (1.0 + m(1, 1) - m(0, 0) - m(2, 2)).sqrt() * 2.0;
        [
            (m(0, 2) - m(2, 0)) / s,
            (m(0, 1) + m(1, 0)) / s,
            0.25 * s,
            (m(1, 2) + m(2, 1)) / s,
        ]
    } else {
        let s = (1.0 + m(2, 2) - m(0, 0) - m(1, 1)).sqrt() * 2.0;
        [
            (m(1, 0) - m(0, 1)) / s,
            (m(0, 2) + m(2, 0)) / s,
            (m(1, 2) + m(2, 1)) / s,
            0.25 * s,
        ]
    };
    if q[0] < 0.0 { q.map(|v| -v) } else { q }
}

#[test]
fn messages_read_by_an_independent_client_match_the_record_and_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let record = dir.path().join("sent.csv");
    let rate = 100.0;
    let s = start(&[
        "--preset",
        "b",
        "--rate-hz",
        "100",
        "--duration-s",
        "1.5",
        "--seed",
        "5",
        "--filter",
        "kalman",
        "--record",
        record.to_str().unwrap(),
    ]);
    let mut client = connect(s.port);
    let mut got = Vec::new();
    while let Ok(m) = read_message(&mut client) {
        got.push(m);
    }
    let (code, out) = finish(s);
    assert_eq!(code, 0, "{out}");
    let summary = json(&out);
    assert_eq!(summary["samples"], 150);
    assert!(got.len() >= 200, "{} messages", got.len());
    let rows = read_record(&record);
    assert_eq!(rows.len() as u64, summary["messages"].as_u64().unwrap());
    let mut last_sensor_t = None;
    for m in &got {
        assert!(
            m.device == "Sensor" || m.device == "SensorRaw",
            "{}",
            m.device
        );
        let v = m.values.map(f64::from);
        let r = [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]];
        // A proper rotation: orthonormal columns, determinant +1.
        for a in 0..3 {
            for b in 0..3 {
                let dot: f64 = (0..3).map(|i| r[a][i] * r[b][i]).sum();
                let expected = if a == b { 1.0 } else { 0.0 };
                assert!((dot - expected).abs() < 1e-6, "columns {a},{b}: {dot}");
            }
        }
        let c = &r;
        let det = c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1])
            - c[1][0] * (c[0][1] * c[2][2] - c[0][2] * c[2][1])
            + c[2][0] * (c[0][1] * c[1][2] - c[0][2] * c[1][1]);
        assert!((det - 1.0).abs() < 1e-6);
        // No roll: the rotation is the shortest one from z to its third column n, i.e. its
        // rotation axis u is ⟂ z (R − Rᵀ = 2 sin β [u]×, so R01 = R10) and its angle β is the
        // angle between z and n (trace R = 1 + 2 cos β with cos β = R22). r[col][row].
        assert!(
            (r[1][0] - r[0][1]).abs() < 1e-6,
            "roll: R01 {} R10 {}",
            r[1][0],
            r[0][1]
        );
        assert!(
            (r[0][0] + r[1][1] - 1.0 - r[2][2]).abs() < 1e-6,
            "rotation angle"
        );
        // The paper's track: (0, 0, 350) mm + (1, 2, 3) mm/s · t; noise of a few tenths of a mm.
        let truth = [1.0 * m.t_s, 2.0 * m.t_s, 350.0 + 3.0 * m.t_s];
        for i in 0..3 {
            assert!((v[9 + i] - truth[i]).abs() < 5.0, "{m:?}");
        }
        // The same pose in the record.
        let row = rows
            .iter()
            .find(|(t, d, _)| (t - m.t_s).abs() < 1e-9 && *d == m.device)
            .unwrap_or_else(|| panic!("{} at {} not recorded", m.device, m.t_s));
        for i in 0..3 {
            assert!((row.2[i] - v[9 + i]).abs() < 1e-4, "translation {i}");
        }
        let q = quaternion(&r);
        for (i, (recorded, sent)) in row.2[3..].iter().zip(q).enumerate() {
            assert!((recorded - sent).abs() < 1e-5, "q{i}: {recorded} vs {sent}");
        }
        if m.device == "Sensor" {
            if let Some(prev) = last_sensor_t {
                let dt: f64 = m.t_s - prev;
                assert!((dt - 1.0 / rate).abs() < 1e-9, "time step {dt}");
            }
            last_sensor_t = Some(m.t_s);
        }
    }
}

#[test]
fn the_stream_keeps_going_when_a_client_disconnects_mid_message() {
    let s = start(&["--preset", "b", "--rate-hz", "200", "--duration-s", "2"]);
    let mut steady = connect(s.port);
    let mut leaving = connect(s.port);
    let mut partial = [0u8; 30];
    leaving.read_exact(&mut partial).unwrap();
    drop(leaving); // closes with the rest of a message unread
    let closed_at = Instant::now();
    let mut after = 0;
    let mut stamps = Vec::new();
    while let Ok(m) = read_message(&mut steady) {
        stamps.push(m.t_s);
        if closed_at.elapsed() > Duration::from_millis(200) {
            after += 1;
        }
    }
    let (code, out) = finish(s);
    assert_eq!(code, 0, "{out}");
    assert_eq!(json(&out)["clients_disconnected"], 1, "{out}");
    assert!(
        after > 100,
        "only {after} messages after the other client left"
    );
    for w in stamps.windows(2) {
        assert!((w[1] - w[0] - 0.005).abs() < 1e-9, "a gap at {}", w[0]);
    }
}

fn signal_ends_the_stream_cleanly(signal: &str) {
    let s = start(&["--preset", "b", "--loop"]);
    let mut client = connect(s.port);
    read_message(&mut client).expect("a first message");
    let status = Command::new("kill")
        .args([signal, &s.child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let (code, out) = finish(s);
    assert_eq!(code, 0, "{out}");
    assert_eq!(json(&out)["interrupted"], true);
}

#[test]
fn sigint_ends_the_stream_with_exit_0() {
    signal_ends_the_stream_cleanly("-INT");
}

#[test]
fn sigterm_ends_the_stream_with_exit_0() {
    signal_ends_the_stream_cleanly("-TERM");
}

#[test]
fn a_port_in_use_is_a_one_line_error_with_exit_2() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let out = Command::new(env!("CARGO_BIN_EXE_emtsim"))
        .args([
            "stream",
            "--preset",
            "b",
            "--duration-s",
            "1",
            "--port",
            &port,
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains(&format!("--port {port}")) && err.contains("in use"),
        "{err}"
    );
}

#[test]
fn a_trajectory_with_non_increasing_time_is_an_error_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("track.csv");
    std::fs::write(
        &path,
        "t_s,x_mm,y_mm,z_mm,phi_deg,theta_deg\n0,0,0,300,0,0\n0.5,0,0,300,0,0\n0.4,0,0,300,0,0\n",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_emtsim"))
        .args(["stream", "--preset", "b", "--port", "0", "--trajectory"])
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("track.csv:4: t_s:"), "{err}");
}

#[test]
fn latency_and_dropouts_are_applied() {
    // 20 % dropouts: about 80 of 100 samples sent; every sent one at least 1 s after its time
    // (counted from before the process started, so the start-up cannot make up for it).
    let s = start(&[
        "--preset",
        "b",
        "--rate-hz",
        "50",
        "--duration-s",
        "2",
        "--dropout-rate",
        "0.2",
        "--latency-ms",
        "1000",
    ]);
    let mut client = connect(s.port);
    let mut got = 0;
    let mut min_delay_s = f64::INFINITY;
    while let Ok(m) = read_message(&mut client) {
        got += 1;
        min_delay_s = min_delay_s.min(s.spawned.elapsed().as_secs_f64() - m.t_s);
    }
    let (code, out) = finish(s);
    assert_eq!(code, 0);
    let summary = json(&out);
    let lost = summary["lost"].as_u64().unwrap();
    // Binomial(100, 0.2): std 4; ±4.5 std.
    assert!((2..=38).contains(&lost), "{lost}");
    assert_eq!(summary["messages"].as_u64().unwrap(), 100 - lost);
    assert!(got > 0 && got as u64 <= 100 - lost, "{got}");
    assert!(
        min_delay_s >= 1.0,
        "a message came {min_delay_s} s after its time"
    );
}

#[test]
fn a_six_dof_sensor_streams_its_rotation_with_roll() {
    // A fixed pose with roll, noise-free: every message carries exactly it (to float32).
    let dir = tempfile::tempdir().unwrap();
    let track = dir.path().join("track.csv");
    // q = rotation by 60° about (1, 1, 1)/√3 (qw = cos 30°).
    let (c, s3) = (
        30f64.to_radians().cos(),
        30f64.to_radians().sin() / 3f64.sqrt(),
    );
    std::fs::write(
        &track,
        format!("t_s,x_mm,y_mm,z_mm,qw,qx,qy,qz\n0,10,-20,250,{c},{s3},{s3},{s3}\n1,10,-20,250,{c},{s3},{s3},{s3}\n"),
    )
    .unwrap();
    let layout = concat!(env!("CARGO_MANIFEST_DIR"), "/presets/b-6dof.toml");
    let s = start(&[
        "--layout",
        layout,
        "--no-noise",
        "--rate-hz",
        "50",
        "--trajectory",
        track.to_str().unwrap(),
    ]);
    let mut client = connect(s.port);
    let mut got = 0;
    while let Ok(m) = read_message(&mut client) {
        got += 1;
        let v = m.values.map(f64::from);
        let r = [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]];
        let q = quaternion(&r);
        for (a, b) in q.iter().zip([c, s3, s3, s3]) {
            assert!((a - b).abs() < 1e-6, "{q:?}");
        }
        for (a, b) in v[9..].iter().zip([10.0, -20.0, 250.0]) {
            assert!((a - b).abs() < 1e-4, "{v:?}");
        }
    }
    let (code, out) = finish(s);
    assert_eq!(code, 0, "{out}");
    assert!(got > 0);
    assert_eq!(json(&out)["samples"], 51);
}

/// `--unpaced` runs the session on a simulated clock: the same samples, dropouts, latency and
/// record bytes as at the rate, only as fast as it computes (100 s of track end well within
/// `finish`'s 20 s, where a paced stream takes the 100 s); without an end it is refused.
#[test]
fn an_unpaced_stream_records_what_a_paced_one_sends() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let record = dir.path().join(name);
        let out = Command::new(env!("CARGO_BIN_EXE_emtsim"))
            .args(["stream", "--preset", "b", "--port", "0", "--rate-hz", "100"])
            .args(["--seed", "3", "--filter", "kalman", "--dropout-rate", "0.1"])
            .args(["--latency-ms", "20", "--record"])
            .arg(&record)
            .args(extra)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{out:?}");
        let summary = json(&String::from_utf8(out.stdout).unwrap());
        (std::fs::read(&record).unwrap(), summary)
    };
    let (paced, s_paced) = run("paced.csv", &["--duration-s", "1"]);
    let (unpaced, s_unpaced) = run("unpaced.csv", &["--duration-s", "1", "--unpaced"]);
    assert_eq!(paced, unpaced, "the records differ");
    for key in ["samples", "lost", "messages"] {
        assert_eq!(s_paced[key], s_unpaced[key], "{key}");
    }
    assert_eq!(
        (s_paced["paced"].clone(), s_unpaced["paced"].clone()),
        (true.into(), false.into())
    );
    assert!(s_unpaced["lost"].as_u64().unwrap() > 0, "dropouts happened");
    // The whole 100 s track, and nothing left to wait for.
    let long = dir.path().join("long.csv");
    let s = start(&[
        "--preset",
        "b",
        "--rate-hz",
        "100",
        "--unpaced",
        "--record",
        long.to_str().unwrap(),
    ]);
    let (code, out) = finish(s);
    assert_eq!(code, 0, "{out}");
    assert_eq!(json(&out)["samples"], 10_001);
    // Looping for ever without pacing has no end: refused, one line, exit 2.
    let out = Command::new(env!("CARGO_BIN_EXE_emtsim"))
        .args([
            "stream",
            "--preset",
            "b",
            "--port",
            "0",
            "--loop",
            "--unpaced",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("--unpaced"), "{err}");
}
