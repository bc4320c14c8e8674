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
use crate::igtl::message::{TransformMessage, check_device_name};
use crate::igtl::server::Server;
use crate::igtl::shortest_rotation::quaternion_from_matrix;
use crate::igtl::stream_server::{
    StreamError, StreamLive, StreamOptions, StreamSummary, run_stream,
};
use crate::igtl::tracker_simulation::{StreamFilter, TrackerSimulation};
use crate::igtl::trajectory::TimedTrajectory;
use crate::sim::error_metrics::quantile_sorted;
use anyhow::{Context, Result, bail};
use std::io::Write;
use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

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
    /// Do not ask for real-time scheduling (SCHED_FIFO, granted to root or with CAP_SYS_NICE),
    /// which otherwise keeps the sending times within a fraction of a millisecond when the
    /// machine is busy.
    #[arg(long)]
    pub no_realtime: bool,
    /// Compute and send as fast as possible instead of at the rate: the same samples, time
    /// stamps and `--record`, for scripts (needs an end: `--duration-s`, or no `--loop`).
    #[arg(long)]
    pub unpaced: bool,
}

/// Header of the `--record` file.
pub const RECORD_HEADER: &str = "t_s,device,x_mm,y_mm,z_mm,qw,qx,qy,qz";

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
    if args.unpaced && args.repeat && args.duration_s.is_none() {
        bail!("--unpaced: a stream without pacing needs an end (--duration-s, or no --loop)");
    }
    check_device_name(&args.device).context("--device")?;
    let raw_device = format!("{}Raw", args.device);
    if args.filter == FilterKind::Kalman {
        check_device_name(&raw_device).context("--device (with the suffix Raw)")?;
    }
    let layout = args.layout.load()?;
    // With `[electronics]` the layout's chain sets the noise (as in `accuracy`).
    let noise = args.noise.model_for(&layout)?;
    let trajectory = if args.trajectory == "kalman" {
        TimedTrajectory::paper()
    } else {
        TimedTrajectory::read_csv(std::path::Path::new(&args.trajectory))?
    };
    let dt = 1.0 / args.rate_hz;
    let filter = (args.filter == FilterKind::Kalman).then(StreamFilter::default);
    let tracker = TrackerSimulation::new(&layout, noise, args.seed, args.dropout_rate, dt, filter)
        .context("--dropout-rate")?;
    super::experiment_protocol::print_chain_warnings(tracker.simulator());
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
    let server =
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
        "emtsim stream: OpenIGTLink on {bound}, devices {devices}, {} Hz, layout {}, {} (Ctrl+C ends)",
        args.rate_hz,
        layout.name,
        super::experiment_protocol::simulator_noise_label(tracker.simulator())
    );

    let options = StreamOptions {
        rate_hz: args.rate_hz,
        device: args.device.clone(),
        raw_device: filter.is_some().then(|| raw_device.clone()),
        repeat: args.repeat,
        latency_s: args.latency_ms * 1e-3,
        duration_s: args.duration_s,
        realtime: !args.no_realtime,
        paced: !args.unpaced,
    };
    let live = StreamLive::default();
    let mut on_sent = |sent: &[TransformMessage]| -> std::io::Result<()> {
        if let Some((_, w)) = &mut record {
            for m in sent {
                writeln!(w, "{}", record_row(m))?;
            }
            w.flush()?;
        }
        Ok(())
    };
    let summary = run_stream(
        server,
        tracker,
        &trajectory,
        &options,
        &stop,
        &live,
        &mut on_sent,
    )
    .map_err(|e| match e {
        StreamError::Sample { t_s, source } => {
            anyhow::Error::new(source).context(format!("trajectory at {t_s:.3} s"))
        }
        StreamError::Record(io) => {
            let path = args.record.as_deref().unwrap_or(std::path::Path::new(""));
            anyhow::Error::new(io).context(format!("--record {}", path.display()))
        }
        StreamError::Sim(sim) => anyhow::Error::new(sim),
        other => anyhow::Error::new(other),
    })?;
    if let Some((_, w)) = &mut record {
        w.flush()?;
    }
    let StreamSummary {
        samples: k,
        lost,
        messages,
        interrupted,
        wall_s,
        stats,
        lateness_s,
        realtime,
    } = summary;
    if !realtime && !args.no_realtime && !args.unpaced {
        eprintln!(
            "emtsim stream: note: real-time scheduling (SCHED_FIFO) was not granted (root or \
             CAP_SYS_NICE gives it); on a busy machine messages may leave a few ms late"
        );
    }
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
        "realtime": realtime,
        "paced": !args.unpaced,
        "send_lateness_ms": {
            "mean": ms(mean), "median": ms(q(0.5)), "p99": ms(q(0.99)),
            "max": ms(lateness_s.last().copied().unwrap_or(f64::NAN)),
        },
    }))?;
    Ok(())
}
