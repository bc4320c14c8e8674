//! `emtsim stream`: a virtual tracker that serves OpenIGTLink `TRANSFORM` messages on TCP, so
//! that navigation software (3D Slicer, PLUS, pyigtl) can be tested without the hardware.
//!
//! Sample k is taken at wall time `start + k/rate` (simulated time `t_first + k/rate`, which the
//! message carries as its time stamp), passes through the simulated tracker
//! ([`TrackerSimulation`]), and its messages are sent `--latency-ms` later. Lost samples
//! (`--dropout-rate`, failed solves) are not sent. SIGINT or SIGTERM ends the stream cleanly
//! (exit 0). At the end one JSON line on stdout summarises the session, including how late the
//! messages were handed to the clients' queues against their schedule.
//!
//! A 5-DOF sensor is sent with the shortest rotation from z to its axis; a 6-DOF sensor (a
//! layout with `[[sensor.coil]]` tables) with its solved rotation, from a trajectory CSV with
//! quaternions (`t_s,x_mm,y_mm,z_mm,qw,qx,qy,qz`) or the shortest rotations of a 5-DOF one.

use super::common::{LayoutSource, NoiseArgs, json_num, print_json};
use crate::igtl::client_queue::Frame;
use crate::igtl::message::{TransformMessage, check_device_name};
use crate::igtl::server::Server;
use crate::igtl::shortest_rotation::quaternion_from_matrix;
use crate::igtl::tracker_simulation::{StreamFilter, TrackerSimulation};
use crate::igtl::trajectory::TimedTrajectory;
use crate::sim::error_metrics::quantile_sorted;
use anyhow::{Context, Result, bail};
use glam::{DMat3, DQuat, DVec3};
use std::collections::VecDeque;
use std::io::Write;
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The filter applied before sending.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterKind {
    /// Send the raw solves.
    None,
    /// A constant-velocity Kalman filter; the raw solves go out too, as `<device>Raw`.
    Kalman,
}

/// Options of `emtsim stream`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub layout: LayoutSource,
    #[command(flatten)]
    pub noise: NoiseArgs,
    /// TCP port (18944 is OpenIGTLink's registered port; 0: any free port, printed at start).
    #[arg(long, default_value_t = 18944)]
    pub port: u16,
    /// Address to listen on (0.0.0.0 for every interface).
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// Updates per second (an NDI Aurora: 40).
    #[arg(long, default_value_t = 40.0)]
    pub rate_hz: f64,
    /// Device name of the sent poses (1–20 ASCII characters; with --filter kalman the raw
    /// solves are sent as NAME + "Raw").
    #[arg(long, default_value = "Sensor")]
    pub device: String,
    /// Filter of the sent poses.
    #[arg(long, value_enum, default_value = "none")]
    pub filter: FilterKind,
    /// `kalman` (the paper's Kalman track, 100 s) or a CSV of timed poses
    /// (t_s,x_mm,y_mm,z_mm,phi_deg,theta_deg or t_s,x_mm,y_mm,z_mm,qw,qx,qy,qz).
    #[arg(long, value_name = "kalman|FILE", default_value = "kalman")]
    pub trajectory: String,
    /// Start the trajectory over at its end (the time stamps keep increasing).
    #[arg(long = "loop")]
    pub repeat: bool,
    /// Delay between a sample's time and its sending, ms.
    #[arg(long, default_value_t = 0.0)]
    pub latency_ms: f64,
    /// Probability that a sample's solve is lost (not sent), in [0, 1).
    #[arg(long, default_value_t = 0.0)]
    pub dropout_rate: f64,
    /// Write every sent message here as CSV (t_s,device,x_mm,y_mm,z_mm,qw,qx,qy,qz), flushed as
    /// it goes.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Seed of the noise and the dropouts.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop after this many seconds.
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
}

/// Header of the `--record` file.
pub const RECORD_HEADER: &str = "t_s,device,x_mm,y_mm,z_mm,qw,qx,qy,qz";

/// Messages of one sample waiting for their sending time.
struct Pending {
    due: Instant,
    frames: Vec<Frame>,
    rows: Vec<String>,
}

/// One record row of a message (the quaternion of the sent rotation, `qw ≥ 0`).
fn record_row(m: &TransformMessage) -> String {
    let q = quaternion_from_matrix(m.rotation);
    let t = m.translation_mm;
    format!(
        "{},{},{},{},{},{},{},{},{}",
        m.t_s, m.device, t.x, t.y, t.z, q.w, q.x, q.y, q.z
    )
}

/// Runs `emtsim stream`.
pub fn run(args: &Args) -> Result<()> {
    if !(args.rate_hz > 0.0 && args.rate_hz <= 100_000.0) {
        bail!("--rate-hz: {} must be in (0, 100000]", args.rate_hz);
    }
    if !(args.latency_ms >= 0.0 && args.latency_ms.is_finite()) {
        bail!(
            "--latency-ms: {} must be a finite number ≥ 0",
            args.latency_ms
        );
    }
    if let Some(d) = args.duration_s
        && !(d > 0.0 && d.is_finite())
    {
        bail!("--duration-s: {d} must be a positive number");
    }
    check_device_name(&args.device).context("--device")?;
    let raw_device = format!("{}Raw", args.device);
    if args.filter == FilterKind::Kalman {
        check_device_name(&raw_device).context("--device (with the suffix Raw)")?;
    }
    let layout = args.layout.load()?;
    let noise = args.noise.model()?;
    let trajectory = if args.trajectory == "kalman" {
        TimedTrajectory::paper()
    } else {
        TimedTrajectory::read_csv(std::path::Path::new(&args.trajectory))?
    };
    let dt = 1.0 / args.rate_hz;
    let filter = (args.filter == FilterKind::Kalman).then(StreamFilter::default);
    let mut tracker =
        TrackerSimulation::new(&layout, noise, args.seed, args.dropout_rate, dt, filter)
            .context("--dropout-rate")?;
    let mut record = match &args.record {
        Some(path) => {
            let f = std::fs::File::create(path)
                .with_context(|| format!("--record {}", path.display()))?;
            let mut w = std::io::BufWriter::new(f);
            writeln!(w, "{RECORD_HEADER}")?;
            w.flush()?;
            Some((path.clone(), w))
        }
        None => None,
    };
    let addr = SocketAddr::new(args.bind, args.port);
    let mut server =
        Server::bind(addr).with_context(|| format!("--bind {} --port {}", args.bind, args.port))?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing the signal handler")?;
    }
    let bound = server.local_addr()?;
    let mut devices = args.device.clone();
    if filter.is_some() {
        devices += &format!(", {raw_device}");
    }
    eprintln!(
        "emtsim stream: OpenIGTLink on {bound}, devices {devices}, {} Hz, layout {} (Ctrl+C ends)",
        args.rate_hz, layout.name
    );

    let t_first = trajectory.start_s();
    let span = trajectory.end_s() - t_first;
    let per_pass = (span / dt + 1e-9).floor() as u64 + 1;
    let max_samples = args
        .duration_s
        .map(|d| (d / dt - 1e-9).ceil().max(1.0) as u64);
    let latency = Duration::from_secs_f64(args.latency_ms * 1e-3);
    let start = Instant::now();
    let mut pending: VecDeque<Pending> = VecDeque::new();
    let mut lateness_s: Vec<f64> = Vec::new();
    let (mut k, mut lost, mut messages) = (0u64, 0u64, 0u64);
    let mut interrupted = false;
    loop {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let samples_done = max_samples.is_some_and(|m| k >= m) || (!args.repeat && k >= per_pass);
        if samples_done && pending.is_empty() {
            break;
        }
        server.accept_pending();
        server.remove_dead();
        let now = Instant::now();
        // Send what is due, in order.
        while pending.front().is_some_and(|p| p.due <= now) {
            let p = pending.pop_front().expect("front exists");
            lateness_s.push(Instant::now().duration_since(p.due).as_secs_f64());
            server.broadcast(&p.frames);
            messages += p.frames.len() as u64;
            if let Some((path, w)) = &mut record {
                for row in &p.rows {
                    writeln!(w, "{row}").with_context(|| format!("--record {}", path.display()))?;
                }
                w.flush()
                    .with_context(|| format!("--record {}", path.display()))?;
            }
        }
        let scheduled = start + Duration::from_secs_f64(k as f64 * dt);
        if !samples_done && scheduled <= now {
            let j = k % per_pass;
            if j == 0 && k > 0 {
                tracker.reset();
            }
            let t_s = t_first + k as f64 * dt;
            let truth = trajectory.at(t_first + j as f64 * dt);
            let sample = tracker
                .sample(k, truth.position, truth.rotation)
                .with_context(|| format!("trajectory at {:.3} s", t_first + j as f64 * dt))?;
            match sample {
                None => lost += 1,
                Some(s) => {
                    let message = |device: &str, (p, q): (DVec3, DQuat)| TransformMessage {
                        device: device.to_string(),
                        t_s,
                        rotation: DMat3::from_quat(q),
                        translation_mm: p * 1e3,
                    };
                    let mut sent = Vec::new();
                    match s.filtered {
                        Some(f) => {
                            sent.push(message(&args.device, f));
                            sent.push(message(&raw_device, s.raw));
                        }
                        None => sent.push(message(&args.device, s.raw)),
                    }
                    let mut frames = Vec::with_capacity(sent.len());
                    for m in &sent {
                        frames.push(Frame::from(m.encode()?));
                    }
                    pending.push_back(Pending {
                        due: scheduled + latency,
                        frames,
                        rows: sent.iter().map(record_row).collect(),
                    });
                }
            }
            k += 1;
            continue;
        }
        // Sleep until the next sample or the next sending, at most 20 ms (to see signals and
        // new clients).
        let mut next = now + Duration::from_millis(20);
        if !samples_done {
            next = next.min(scheduled);
        }
        if let Some(p) = pending.front() {
            next = next.min(p.due);
        }
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    let wall_s = start.elapsed().as_secs_f64();
    let stats = server.shutdown(Duration::from_millis(200));
    if let Some((_, w)) = &mut record {
        w.flush()?;
    }
    lateness_s.sort_by(f64::total_cmp);
    let ms = |v: f64| json_num(v * 1e3);
    let mean = if lateness_s.is_empty() {
        f64::NAN
    } else {
        lateness_s.iter().sum::<f64>() / lateness_s.len() as f64
    };
    let q = |p: f64| {
        if lateness_s.is_empty() {
            f64::NAN
        } else {
            quantile_sorted(&lateness_s, p)
        }
    };
    print_json(&serde_json::json!({
        "samples": k,
        "lost": lost,
        "messages": messages,
        "interrupted": interrupted,
        "wall_s": wall_s,
        "clients_accepted": stats.accepted,
        "clients_disconnected": stats.disconnected,
        "dropped_frames": stats.dropped_frames,
        "send_lateness_ms": {
            "mean": ms(mean), "median": ms(q(0.5)), "p99": ms(q(0.99)),
            "max": ms(lateness_s.last().copied().unwrap_or(f64::NAN)),
        },
    }))?;
    Ok(())
}
