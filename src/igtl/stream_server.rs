//! The sending loop of the virtual tracker ([`run_stream`]), shared by `emtsim stream` (which runs
//! it on the main thread until a signal) and the workbench (which runs it on a background thread
//! through [`StreamServer`] until its *Stream* toggle is switched off).
//!
//! Sample k belongs to wall time `start + k/rate` (simulated time `t_first + k/rate`, which the
//! message carries as its time stamp). It is computed half a period ahead, passes through the
//! simulated tracker ([`TrackerSimulation`]), and its messages are handed to the clients' queues
//! at `start + k/rate + latency`.
//! Lost samples (dropouts, failed solves) are not sent. A 5-DOF sensor is sent with the shortest
//! rotation from z to its axis; a 6-DOF sensor with its solved rotation. The loop looks at its stop
//! flag, and accepts new clients, at least every 20 ms. It sleeps until shortly before each
//! deadline and spins the rest (`wait_until`), so that messages leave on time, and asks for
//! real-time scheduling first ([`super::realtime`], where the system grants it).

use super::client_queue::Frame;
use super::message::{TransformMessage, check_device_name};
use super::server::{Server, ServerStats};
use super::tracker_simulation::{StreamFilter, TrackerSimulation};
use super::trajectory::TimedTrajectory;
use crate::sim::{Layout, NoiseModel, SimError};
use glam::{DMat3, DQuat, DVec3};
use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What the loop sends and when.
#[derive(Clone, Debug, PartialEq)]
pub struct StreamOptions {
    /// Updates per second, in (0, 100 000].
    pub rate_hz: f64,
    /// Device name of the sent poses (1–20 ASCII characters).
    pub device: String,
    /// Device name of the raw solves, sent beside the filtered ones when a filter runs.
    pub raw_device: Option<String>,
    /// Start the trajectory over at its end (time stamps keep increasing).
    pub repeat: bool,
    /// Delay between a sample's time and its sending, seconds (≥ 0).
    pub latency_s: f64,
    /// Stop after this many seconds (`None`: at the end of the trajectory, or never with
    /// `repeat`).
    pub duration_s: Option<f64>,
    /// Ask for `SCHED_FIFO` for the sending thread ([`super::realtime`]); refused, the stream
    /// runs in the normal class ([`StreamSummary::realtime`] says which).
    pub realtime: bool,
    /// Send each sample at its time (`start + k/rate + latency`). Without pacing the loop runs
    /// on a simulated clock, as fast as it computes: the same samples, time stamps and order,
    /// for recording a session in a script (a client then gets the messages in a burst); it
    /// needs an end (a duration, or a trajectory that does not repeat) and never asks for
    /// real-time scheduling.
    pub paced: bool,
}

impl Default for StreamOptions {
    /// 40 Hz (an NDI Aurora), device `Sensor`, looping, no latency, no end, real-time scheduling
    /// asked for.
    fn default() -> Self {
        Self {
            rate_hz: 40.0,
            device: "Sensor".into(),
            raw_device: None,
            repeat: true,
            latency_s: 0.0,
            duration_s: None,
            realtime: true,
            paced: true,
        }
    }
}

impl StreamOptions {
    /// Checks the rate, latency, duration and device names; the error names the option.
    pub fn validate(&self) -> Result<(), StreamError> {
        if !(self.rate_hz > 0.0 && self.rate_hz <= 100_000.0) {
            return Err(StreamError::Option(format!(
                "rate: {} Hz must be in (0, 100000]",
                self.rate_hz
            )));
        }
        if !(self.latency_s >= 0.0 && self.latency_s.is_finite()) {
            return Err(StreamError::Option(format!(
                "latency: {} ms must be a finite number ≥ 0",
                self.latency_s * 1e3
            )));
        }
        if let Some(d) = self.duration_s
            && !(d > 0.0 && d.is_finite())
        {
            return Err(StreamError::Option(format!(
                "duration: {d} s must be a positive number"
            )));
        }
        if !self.paced && self.repeat && self.duration_s.is_none() {
            return Err(StreamError::Option(
                "unpaced: a stream without pacing needs an end (a duration, or no repeat)".into(),
            ));
        }
        check_device_name(&self.device).map_err(|e| StreamError::Option(format!("device: {e}")))?;
        if let Some(raw) = &self.raw_device {
            check_device_name(raw).map_err(|e| StreamError::Option(format!("device: {e}")))?;
        }
        Ok(())
    }
}

/// Why the stream could not start or stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum StreamError {
    /// An option out of its range (the message names it).
    #[error("{0}")]
    Option(String),
    /// The port could not be opened (e.g. in use).
    #[error("could not listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The tracker could not be set up or a message not encoded.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The sample at a trajectory time failed (e.g. the true pose on a coil).
    #[error("trajectory at {t_s:.3} s: {source}")]
    Sample {
        /// Trajectory time, s.
        t_s: f64,
        /// The core's error.
        source: SimError,
    },
    /// The callback that records the sent messages failed.
    #[error("recording the sent messages: {0}")]
    Record(std::io::Error),
}

/// Counters of a running stream, readable from another thread (the workbench's status bar).
#[derive(Debug, Default)]
pub struct StreamLive {
    clients: AtomicUsize,
    samples: AtomicU64,
    lost: AtomicU64,
    messages: AtomicU64,
}

impl StreamLive {
    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.clients.load(Ordering::Relaxed)
    }
    /// Samples taken so far.
    pub fn samples(&self) -> u64 {
        self.samples.load(Ordering::Relaxed)
    }
    /// Samples lost so far (dropouts, failed solves).
    pub fn lost(&self) -> u64 {
        self.lost.load(Ordering::Relaxed)
    }
    /// Messages handed to the clients' queues so far.
    pub fn messages(&self) -> u64 {
        self.messages.load(Ordering::Relaxed)
    }
}

/// The figures of a finished stream.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StreamSummary {
    /// Samples taken.
    pub samples: u64,
    /// Samples lost (not sent).
    pub lost: u64,
    /// Messages handed to the clients' queues.
    pub messages: u64,
    /// True when the stop flag ended it.
    pub interrupted: bool,
    /// Wall time, s.
    pub wall_s: f64,
    /// Clients accepted, disconnected, frames dropped.
    pub stats: ServerStats,
    /// How late each sending was against its schedule, s, sorted ascending.
    pub lateness_s: Vec<f64>,
    /// Whether the sending thread ran with real-time scheduling.
    pub realtime: bool,
}

/// Messages of one sample waiting for their sending time.
struct Pending {
    due: Instant,
    frames: Vec<Frame>,
    messages: Vec<TransformMessage>,
}

/// Runs the sending loop (module documentation) on the calling thread until the trajectory or
/// the duration ends or `stop` is set, then shuts the server down. `on_sent` sees every batch of
/// messages as it is handed to the clients (`--record`); its error ends the loop.
pub fn run_stream(
    mut server: Server,
    mut tracker: TrackerSimulation,
    trajectory: &TimedTrajectory,
    options: &StreamOptions,
    stop: &AtomicBool,
    live: &StreamLive,
    on_sent: &mut dyn FnMut(&[TransformMessage]) -> std::io::Result<()>,
) -> Result<StreamSummary, StreamError> {
    options.validate()?;
    let paced = options.paced;
    let realtime = options.realtime
        && paced
        && super::realtime::raise_to_realtime(super::realtime::STREAM_PRIORITY).is_ok();
    let dt = 1.0 / options.rate_hz;
    let t_first = trajectory.start_s();
    let span = trajectory.end_s() - t_first;
    let per_pass = (span / dt + 1e-9).floor() as u64 + 1;
    let max_samples = options
        .duration_s
        .map(|d| (d / dt - 1e-9).ceil().max(1.0) as u64);
    let latency = Duration::from_secs_f64(options.latency_s);
    let lead = Duration::from_secs_f64(dt / 2.0);
    let start = Instant::now();
    // Without pacing, the time the loop acts on: it jumps to the next deadline instead of
    // waiting for it.
    let mut clock = start;
    let mut pending: VecDeque<Pending> = VecDeque::new();
    let mut lateness_s: Vec<f64> = Vec::new();
    let (mut k, mut lost, mut messages) = (0u64, 0u64, 0u64);
    let mut interrupted = false;
    loop {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let samples_done =
            max_samples.is_some_and(|m| k >= m) || (!options.repeat && k >= per_pass);
        if samples_done && pending.is_empty() {
            break;
        }
        server.accept_pending();
        server.remove_dead();
        live.clients.store(server.client_count(), Ordering::Relaxed);
        let now = if paced { Instant::now() } else { clock };
        // Send what is due, in order.
        while pending.front().is_some_and(|p| p.due <= now) {
            let p = pending.pop_front().expect("front exists");
            let sent_at = if paced { Instant::now() } else { clock };
            lateness_s.push(sent_at.duration_since(p.due).as_secs_f64());
            server.broadcast(&p.frames);
            messages += p.frames.len() as u64;
            live.messages.store(messages, Ordering::Relaxed);
            on_sent(&p.messages).map_err(StreamError::Record)?;
        }
        let scheduled = start + Duration::from_secs_f64(k as f64 * dt);
        // A sample is computed up to `lead` before its time, so that a slow solve (one that falls
        // back to the search) does not delay its sending: it waits in `pending` for its time.
        if !samples_done && scheduled <= now + lead {
            let j = k % per_pass;
            if j == 0 && k > 0 {
                tracker.reset();
            }
            let t_s = t_first + k as f64 * dt;
            let t_true = t_first + j as f64 * dt;
            let truth = trajectory.at(t_true);
            let sample = tracker
                .sample(k, truth.position, truth.rotation)
                .map_err(|source| StreamError::Sample {
                    t_s: t_true,
                    source,
                })?;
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
                    match (s.filtered, &options.raw_device) {
                        (Some(f), Some(raw)) => {
                            sent.push(message(&options.device, f));
                            sent.push(message(raw, s.raw));
                        }
                        (Some(f), None) => sent.push(message(&options.device, f)),
                        (None, _) => sent.push(message(&options.device, s.raw)),
                    }
                    let mut frames = Vec::with_capacity(sent.len());
                    for m in &sent {
                        frames.push(Frame::from(m.encode()?));
                    }
                    pending.push_back(Pending {
                        due: scheduled + latency,
                        frames,
                        messages: sent,
                    });
                }
            }
            k += 1;
            live.samples.store(k, Ordering::Relaxed);
            live.lost.store(lost, Ordering::Relaxed);
            continue;
        }
        // Wait until the next sample or the next sending, at most 20 ms (to see the stop flag
        // and new clients).
        // Sending is timed to the spin margin; computing the next sample and polling need not be.
        let mut wake = now + Duration::from_millis(20);
        if !samples_done {
            wake = wake.min(scheduled.checked_sub(lead).unwrap_or(scheduled));
        }
        let (until, margin) = match pending.front() {
            Some(p) if p.due <= wake => (p.due, spin_margin(dt)),
            _ => (wake, Duration::ZERO),
        };
        if paced {
            wait_until(until, margin);
        } else {
            clock = clock.max(until);
        }
    }
    let wall_s = start.elapsed().as_secs_f64();
    let stats = server.shutdown(Duration::from_millis(200));
    live.clients.store(0, Ordering::Relaxed);
    lateness_s.sort_by(f64::total_cmp);
    Ok(StreamSummary {
        samples: k,
        lost,
        messages,
        interrupted,
        wall_s,
        stats,
        lateness_s,
        realtime,
    })
}

/// How long before a deadline [`wait_until`] stops sleeping and spins: 3 ms, at most a quarter
/// of the sample period `dt_s` (so a 1 kHz stream spins at most 25 % of its time). A sleeping
/// thread of a virtual machine can wake up a few ms late (its idle vCPU is halted, or the core
/// runs kernel code that cannot be preempted); a spinning real-time thread is not preempted by
/// the machine's other work at all. Measured on the 2-core development VM (`emtsim stream
/// --preset b --rate-hz 40 --duration-s 10`, no clients, normal class): lateness p99 0.19 ms
/// with the spin and the sample computed half a period ahead, against 2.3 ms before; with
/// four clients and builds on both cores, README "emtsim stream".
fn spin_margin(dt_s: f64) -> Duration {
    Duration::from_secs_f64((dt_s / 4.0).min(3e-3))
}

/// Returns at `deadline` (or at once when it has passed): sleeps until `margin` before it, then
/// spins, yielding the core between looks at the clock.
fn wait_until(deadline: Instant, margin: Duration) {
    if let Some(sleep) = deadline
        .checked_sub(margin)
        .and_then(|t| t.checked_duration_since(Instant::now()))
    {
        std::thread::sleep(sleep);
    }
    while Instant::now() < deadline {
        std::thread::yield_now();
    }
}

/// A virtual tracker serving on a background thread (the workbench's *Stream* toggle). The port
/// is opened in [`StreamServer::start`], so a port in use is an error at once; dropping the value
/// stops the stream and joins its thread.
pub struct StreamServer {
    addr: SocketAddr,
    options: StreamOptions,
    stop: Arc<AtomicBool>,
    live: Arc<StreamLive>,
    thread: Option<JoinHandle<Result<StreamSummary, StreamError>>>,
}

impl StreamServer {
    /// Opens `addr` (port 0: a free one, see [`Self::local_addr`]) and starts streaming the
    /// tracker over `layout` along `trajectory` with `noise` and `seed` (no dropouts).
    pub fn start(
        layout: &Layout,
        noise: NoiseModel,
        seed: u64,
        trajectory: TimedTrajectory,
        filter: Option<StreamFilter>,
        addr: SocketAddr,
        options: StreamOptions,
    ) -> Result<Self, StreamError> {
        options.validate()?;
        let tracker =
            TrackerSimulation::new(layout, noise, seed, 0.0, 1.0 / options.rate_hz, filter)?;
        let server = Server::bind(addr).map_err(|source| StreamError::Bind { addr, source })?;
        let bound = server
            .local_addr()
            .map_err(|source| StreamError::Bind { addr, source })?;
        let stop = Arc::new(AtomicBool::new(false));
        let live = Arc::new(StreamLive::default());
        let thread = {
            let (stop, live, options) = (stop.clone(), live.clone(), options.clone());
            std::thread::Builder::new()
                .name("emtsim-stream".into())
                .spawn(move || {
                    run_stream(
                        server,
                        tracker,
                        &trajectory,
                        &options,
                        &stop,
                        &live,
                        &mut |_| Ok(()),
                    )
                })
                .map_err(|e| StreamError::Option(format!("could not start a thread: {e}")))?
        };
        Ok(Self {
            addr: bound,
            options,
            stop,
            live,
            thread: Some(thread),
        })
    }

    /// The address listened on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The options it streams with.
    pub fn options(&self) -> &StreamOptions {
        &self.options
    }

    /// The live counters (clients, samples, messages).
    pub fn live(&self) -> &StreamLive {
        &self.live
    }

    /// True while the loop runs (false after an error or the end of a non-repeating trajectory).
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops the loop (within about 20 ms), closes every connection and returns the summary, or
    /// the error that ended the loop.
    pub fn stop(mut self) -> Result<StreamSummary, StreamError> {
        self.stop_and_join()
    }

    fn stop_and_join(&mut self) -> Result<StreamSummary, StreamError> {
        self.stop.store(true, Ordering::Relaxed);
        match self.thread.take() {
            Some(t) => t
                .join()
                .unwrap_or_else(|_| Err(StreamError::Option("the stream thread panicked".into()))),
            None => Ok(StreamSummary::default()),
        }
    }
}

impl Drop for StreamServer {
    fn drop(&mut self) {
        let _ = self.stop_and_join();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::igtl::HEADER_SIZE;
    use crate::sim::presets::preset;
    use std::io::Read;
    use std::net::{Ipv4Addr, TcpStream};

    fn loopback() -> SocketAddr {
        SocketAddr::from((Ipv4Addr::LOCALHOST, 0))
    }

    #[test]
    fn a_started_server_sends_transforms_and_stops_on_request() {
        let layout = preset("b").unwrap();
        let server = StreamServer::start(
            &layout,
            NoiseModel::None,
            1,
            TimedTrajectory::paper(),
            None,
            loopback(),
            StreamOptions {
                rate_hz: 200.0,
                ..StreamOptions::default()
            },
        )
        .unwrap();
        let addr = server.local_addr();
        assert_ne!(addr.port(), 0);
        let mut client = TcpStream::connect(addr).unwrap();
        client
            .set_read_timeout(Some(Duration::from_secs(20)))
            .unwrap();
        let mut header = [0u8; HEADER_SIZE];
        client.read_exact(&mut header).unwrap();
        assert_eq!(u16::from_be_bytes([header[0], header[1]]), 1, "version 1");
        assert_eq!(&header[2..11], b"TRANSFORM");
        assert!(header[11..14].iter().all(|&b| b == 0));
        assert_eq!(&header[14..20], b"Sensor");
        assert_eq!(u64::from_be_bytes(header[42..50].try_into().unwrap()), 48);
        assert!(server.is_running());
        let summary = server.stop().unwrap();
        assert!(summary.interrupted);
        assert!(summary.messages >= 1 && summary.stats.accepted == 1);
        // The port is closed again: a new connection is refused.
        assert!(TcpStream::connect(addr).is_err());
    }

    #[test]
    fn a_port_in_use_is_a_bind_error_and_bad_options_name_themselves() {
        let layout = preset("b").unwrap();
        let taken = std::net::TcpListener::bind(loopback()).unwrap();
        let addr = taken.local_addr().unwrap();
        let start = |addr, options| {
            StreamServer::start(
                &layout,
                NoiseModel::None,
                1,
                TimedTrajectory::paper(),
                None,
                addr,
                options,
            )
        };
        let e = start(addr, StreamOptions::default()).err().unwrap();
        assert!(matches!(e, StreamError::Bind { .. }), "{e}");
        let e = start(
            loopback(),
            StreamOptions {
                rate_hz: 0.0,
                ..StreamOptions::default()
            },
        )
        .err()
        .unwrap();
        assert!(e.to_string().starts_with("rate:"), "{e}");
        let e = start(
            loopback(),
            StreamOptions {
                device: String::new(),
                ..StreamOptions::default()
            },
        )
        .err()
        .unwrap();
        assert!(e.to_string().starts_with("device:"), "{e}");
    }
}
