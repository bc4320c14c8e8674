//! The worker: runs the core's experiments off the UI thread.
//!
//! - Accuracy requests go to one long-lived thread. While it is busy, newer requests pile up in its
//!   channel; when it is free it takes only the newest (requests coalesce while a coil is dragged).
//!   A sweep that has run for more than [`STALE_AFTER`] while a newer request waits is abandoned.
//! - Each long run (calibration, Kalman, optimisation) gets its own thread and advances the core's
//!   `step()` API one iteration at a time, sending progress after every step and stopping between
//!   steps when its cancel flag is set.
//! - Every request carries a [`JobId`]; the UI drops results older than the ones it shows.
//! - The accuracy thread and the long runs compute in two rayon pools, each one thread smaller
//!   than the machine, so the UI thread keeps a core to draw with and a long run never holds up
//!   the live accuracy (the OS shares the cores between them).
//!
//! The UI never waits: it polls [`Worker::poll`] once per frame; the worker wakes it with
//! `request_repaint` when something arrives.

use super::run_events::{ExperimentEvent, ExperimentKind, ExperimentRun};
use crate::sim::{AccuracySweep, Layout, NoiseModel, SimError, SweepResult, TestVolume};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Identifies one request; ids grow monotonically.
pub type JobId = u64;

/// A sweep abandoned for a newer request only after it has run this long (short sweeps finish, so
/// the map keeps moving during a drag).
pub const STALE_AFTER: Duration = Duration::from_millis(150);

/// One accuracy computation: the Monte-Carlo sweep and the CRLB map of a layout.
#[derive(Clone, Debug)]
pub struct AccuracyRequest {
    /// Job id.
    pub job: JobId,
    /// The (validated) layout.
    pub layout: Layout,
    /// True poses.
    pub volume: TestVolume,
    /// Noise model.
    pub noise: NoiseModel,
    /// Noise seed.
    pub seed: u64,
}

/// The outcome of an accuracy request.
#[derive(Clone, Debug)]
pub struct AccuracyResult {
    /// The request it answers.
    pub request: AccuracyRequest,
    /// The sweep (errors per pose and their summary).
    pub sweep: SweepResult,
    /// CRLB standard deviations per pose `(position m, axis rad)`, `None` where singular; the
    /// whole map is `None` when the build has no CRLB or the noise is off.
    pub crlb: CrlbMap,
    /// The dipole model's own error per pose (noise-free, truth = the layout's models); `None`
    /// when every coil is a dipole (no model error by definition). See [`super::model_error`].
    pub model_error: super::model_error::ModelErrorMap,
    /// Wall time of the computation, seconds.
    pub elapsed_s: f64,
    /// The error with the layout's metal minus without, and the distortion flag, per pose
    /// (the core's distortion experiment); `None` without distorters.
    pub distortion: Option<Arc<super::distortion_map::DistortionMap>>,
    /// The 6-DOF sensor's sweep and bounds; `None` when the sensor is one coil. Where present,
    /// the Monte-Carlo and CRLB maps and the summary show it ([`super::sixdof_map`]).
    pub sixdof: Option<Arc<super::sixdof_map::SixDofMap>>,
}

impl AccuracyResult {
    /// Whether the map's Monte-Carlo and CRLB values are a 6-DOF sensor's.
    pub fn is_six_dof(&self) -> bool {
        self.sixdof.is_some()
    }
}

/// What the worker sends back.
// A few responses a second cross the channel; boxing the large variants would buy nothing.
#[allow(clippy::large_enum_variant)]
pub enum Response {
    /// Progress of an accuracy sweep (poses done, total).
    AccuracyProgress {
        /// The job.
        job: JobId,
        /// Poses done.
        done: usize,
        /// Poses in all.
        total: usize,
    },
    /// A finished accuracy request.
    Accuracy {
        /// The job.
        job: JobId,
        /// The result, or why it failed.
        outcome: Result<Arc<AccuracyResult>, String>,
    },
    /// An event of a long run.
    Experiment {
        /// The job.
        job: JobId,
        /// Which experiment.
        kind: ExperimentKind,
        /// What happened.
        event: ExperimentEvent,
    },
}

/// A long run in progress, as the UI holds it.
#[derive(Clone, Debug)]
pub struct RunHandle {
    /// Its job id.
    pub job: JobId,
    /// Set to stop it between steps.
    pub cancel: Arc<AtomicBool>,
    /// When it started.
    pub started: Instant,
}

impl RunHandle {
    /// Asks the run to stop after its current step.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }
}

/// Wakes the UI from another thread.
#[derive(Clone, Default)]
pub struct Waker(Arc<Mutex<Option<egui::Context>>>);

impl Waker {
    /// Sets the context to repaint.
    pub fn set(&self, ctx: &egui::Context) {
        if let Ok(mut g) = self.0.lock()
            && g.is_none()
        {
            *g = Some(ctx.clone());
        }
    }

    /// Requests a repaint (no-op before the first frame).
    pub fn wake(&self) {
        if let Ok(g) = self.0.lock()
            && let Some(ctx) = g.as_ref()
        {
            ctx.request_repaint();
        }
    }
}

/// The worker's handle on the UI side.
pub struct Worker {
    accuracy_tx: Sender<AccuracyRequest>,
    responses_tx: Sender<Response>,
    responses: Receiver<Response>,
    next_job: JobId,
    latest_accuracy: Arc<AtomicU64>,
    cancel_accuracy_up_to: Arc<AtomicU64>,
    run_pool: Arc<rayon::ThreadPool>,
    waker: Waker,
}

fn compute_pool(name: &'static str) -> Arc<rayon::ThreadPool> {
    Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(compute_threads())
            .thread_name(move |i| format!("emtsim-{name}-{i}"))
            .build()
            .expect("a rayon pool starts"),
    )
}

/// Threads of the shared compute pool: all cores but one (at least one).
pub fn compute_threads() -> usize {
    std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .saturating_sub(1)
        .max(1)
}

impl Worker {
    /// Starts the accuracy thread.
    pub fn new() -> Self {
        let pool = compute_pool("accuracy");
        let run_pool = compute_pool("runs");
        let (accuracy_tx, accuracy_rx) = channel::<AccuracyRequest>();
        let (responses_tx, responses) = channel();
        let latest_accuracy = Arc::new(AtomicU64::new(0));
        let cancel_accuracy_up_to = Arc::new(AtomicU64::new(0));
        let waker = Waker::default();
        {
            let tx = responses_tx.clone();
            let latest = latest_accuracy.clone();
            let cancel = cancel_accuracy_up_to.clone();
            let pool = pool.clone();
            let waker = waker.clone();
            std::thread::Builder::new()
                .name("emtsim-accuracy".into())
                .spawn(move || accuracy_loop(accuracy_rx, tx, latest, cancel, pool, waker))
                .expect("the accuracy thread starts");
        }
        Self {
            accuracy_tx,
            responses_tx,
            responses,
            next_job: 1,
            latest_accuracy,
            cancel_accuracy_up_to,
            run_pool,
            waker,
        }
    }

    /// Lets the worker wake the UI.
    pub fn set_context(&self, ctx: &egui::Context) {
        self.waker.set(ctx);
    }

    fn new_job(&mut self) -> JobId {
        let job = self.next_job;
        self.next_job += 1;
        job
    }

    /// Queues an accuracy computation; returns its job id. Never blocks.
    pub fn request_accuracy(
        &mut self,
        layout: Layout,
        volume: TestVolume,
        noise: NoiseModel,
        seed: u64,
    ) -> JobId {
        let job = self.new_job();
        self.latest_accuracy.store(job, Ordering::Relaxed);
        // The thread outlives the UI; a send error would mean it panicked, and then there is
        // nothing left to do but show no new results.
        let _ = self.accuracy_tx.send(AccuracyRequest {
            job,
            layout,
            volume,
            noise,
            seed,
        });
        job
    }

    /// Cancels every accuracy request up to `job`.
    pub fn cancel_accuracy(&self, job: JobId) {
        self.cancel_accuracy_up_to.fetch_max(job, Ordering::Relaxed);
    }

    /// Starts a long run on its own thread; returns its handle. Never blocks.
    pub fn start(&mut self, kind: ExperimentKind, run: Box<dyn ExperimentRun>) -> RunHandle {
        let job = self.new_job();
        let cancel = Arc::new(AtomicBool::new(false));
        let handle = RunHandle {
            job,
            cancel: cancel.clone(),
            started: Instant::now(),
        };
        let tx = self.responses_tx.clone();
        let pool = self.run_pool.clone();
        let waker = self.waker.clone();
        let spawned = std::thread::Builder::new()
            .name(format!("emtsim-{}", kind.label()))
            .spawn(move || experiment_loop(job, kind, run, cancel, tx, waker, &pool));
        if let Err(e) = spawned {
            let _ = self.responses_tx.send(Response::Experiment {
                job,
                kind,
                event: ExperimentEvent::Failed(format!("could not start a thread: {e}")),
            });
        }
        handle
    }

    /// Every response that has arrived since the last call.
    pub fn poll(&self) -> Vec<Response> {
        self.responses.try_iter().collect()
    }
}

impl Default for Worker {
    fn default() -> Self {
        Self::new()
    }
}

fn accuracy_loop(
    rx: Receiver<AccuracyRequest>,
    tx: Sender<Response>,
    latest: Arc<AtomicU64>,
    cancel_up_to: Arc<AtomicU64>,
    pool: Arc<rayon::ThreadPool>,
    waker: Waker,
) {
    while let Ok(mut req) = rx.recv() {
        // Coalesce: only the newest pending request runs.
        while let Ok(newer) = rx.try_recv() {
            req = newer;
        }
        let job = req.job;
        if cancel_up_to.load(Ordering::Relaxed) >= job {
            continue;
        }
        let t0 = Instant::now();
        // A panic in the computation fails this request (the map shows the message) instead of
        // ending the thread and leaving the map "computing…" forever.
        let outcome = catch_panic(|| {
            pool.install(|| {
                run_accuracy(&req, &tx, &waker, || {
                    let newer_waiting =
                        latest.load(Ordering::Relaxed) > job && t0.elapsed() > STALE_AFTER;
                    newer_waiting || cancel_up_to.load(Ordering::Relaxed) >= job
                })
            })
        });
        let outcome = match outcome {
            Err(panic) => Err(panic),
            Ok(Ok((sweep, crlb, model_error, distortion, sixdof))) => {
                Ok(Arc::new(AccuracyResult {
                    request: req,
                    sweep,
                    crlb,
                    model_error,
                    elapsed_s: t0.elapsed().as_secs_f64(),
                    distortion: distortion.map(Arc::new),
                    sixdof: sixdof.map(Arc::new),
                }))
            }
            Ok(Err(SimError::Cancelled)) => continue,
            Ok(Err(e)) => Err(e.to_string()),
        };
        if tx.send(Response::Accuracy { job, outcome }).is_err() {
            return;
        }
        waker.wake();
    }
}

/// Per-pose CRLB standard deviations `(position m, axis rad)`; see [`AccuracyResult::crlb`].
pub type CrlbMap = Option<Vec<Option<(f64, f64)>>>;

type AccuracyOutcome = (
    SweepResult,
    CrlbMap,
    super::model_error::ModelErrorMap,
    Option<super::distortion_map::DistortionMap>,
    Option<super::sixdof_map::SixDofMap>,
);

fn run_accuracy(
    req: &AccuracyRequest,
    tx: &Sender<Response>,
    waker: &Waker,
    should_stop: impl Fn() -> bool,
) -> Result<AccuracyOutcome, SimError> {
    let sweep = AccuracySweep::new(&req.layout, req.volume.clone(), req.noise, req.seed)?;
    let crlb = crlb_of(req)?;
    let mut last_report = Instant::now();
    // With distorters the distortion experiment follows the sweep, with a 6-DOF sensor its
    // sweep; progress counts every phase.
    let phases = 1
        + usize::from(!req.layout.distorters.is_empty())
        + usize::from(!req.layout.sensor_coils.is_empty());
    let mut report = |phase: usize, done: usize, total: usize| {
        if last_report.elapsed() > Duration::from_millis(100) {
            last_report = Instant::now();
            let _ = tx.send(Response::AccuracyProgress {
                job: req.job,
                done: phase * total + done,
                total: phases * total,
            });
            waker.wake();
        }
        !should_stop()
    };
    let result = sweep.run_with_progress(|done, total| report(0, done, total))?;
    let distortion = super::distortion_map::DistortionMap::compute(
        &req.layout,
        &req.volume,
        req.noise,
        req.seed,
        |done, total| report(1, done, total),
    )?;
    let sixdof_phase = phases - 1;
    let sixdof = super::sixdof_map::SixDofMap::compute(
        &req.layout,
        &req.volume,
        req.noise,
        req.seed,
        |done, total| report(sixdof_phase, done, total),
    )?;
    let model_error = super::model_error::model_error_map(req, &should_stop)?;
    Ok((result, crlb, model_error, distortion, sixdof))
}

/// Runs `f`, turning a panic into `Err` with its message (`internal error: …`).
fn catch_panic<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|payload| {
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("unknown panic");
        format!("internal error: {msg}")
    })
}

fn experiment_loop(
    job: JobId,
    kind: ExperimentKind,
    mut run: Box<dyn ExperimentRun>,
    cancel: Arc<AtomicBool>,
    tx: Sender<Response>,
    waker: Waker,
    pool: &rayon::ThreadPool,
) {
    let send = |event: ExperimentEvent| {
        let ok = tx.send(Response::Experiment { job, kind, event }).is_ok();
        waker.wake();
        ok
    };
    loop {
        if cancel.load(Ordering::Relaxed) {
            send(ExperimentEvent::Cancelled(run.cancelled()));
            return;
        }
        // A panic in a step fails the run with its message (caught, so the run never stays
        // "running" with a dead thread).
        match catch_panic(|| run.is_finished()) {
            Ok(true) => {
                let event = match catch_panic(|| pool.install(|| run.finish())).and_then(|r| r) {
                    Ok(r) => ExperimentEvent::Finished(r),
                    Err(e) => ExperimentEvent::Failed(e),
                };
                send(event);
                return;
            }
            Ok(false) => {}
            Err(e) => {
                send(ExperimentEvent::Failed(e));
                return;
            }
        }
        // One step at a time inside the pool: runs share it step by step.
        let event = match catch_panic(|| pool.install(|| run.step())).and_then(|r| r) {
            Ok(update) => ExperimentEvent::Progress(update),
            Err(e) => {
                send(ExperimentEvent::Failed(e));
                return;
            }
        };
        if !send(event) {
            return;
        }
    }
}

/// The CRLB map of the request from the core (`experiments::crlb_map`); `None` without noise,
/// where every bound is zero.
fn crlb_of(req: &AccuracyRequest) -> Result<CrlbMap, SimError> {
    if req.noise.sigma_v() == 0.0 {
        return Ok(None);
    }
    let map = crate::experiments::crlb_map(&req.layout, &req.volume.poses, req.noise)?;
    Ok(Some(
        map.into_iter()
            .map(|c| c.map(|c| (c.position_std_m, c.axis_std_rad)))
            .collect(),
    ))
}

#[cfg(test)]
mod tests {
    use super::super::run_events::{RunOutcome, StepUpdate};
    use super::*;

    /// A run that panics in its first step, or, when `finished`, in `finish`.
    struct PanickingRun {
        finished: bool,
    }

    impl ExperimentRun for PanickingRun {
        fn step(&mut self) -> Result<StepUpdate, String> {
            panic!("injected panic in step");
        }
        fn is_finished(&self) -> bool {
            self.finished
        }
        fn finish(&mut self) -> Result<RunOutcome, String> {
            panic!("injected panic in finish");
        }
    }

    /// The message of the `Failed` event of `job`, waiting for it (bounded; not a timing test).
    fn failure_of(worker: &Worker, job: JobId) -> String {
        for _ in 0..1000 {
            for r in worker.poll() {
                match r {
                    Response::Experiment {
                        job: j,
                        event: ExperimentEvent::Failed(msg),
                        ..
                    } if j == job => return msg,
                    Response::Experiment { job: j, .. } if j == job => {
                        panic!("job {job} sent another event than Failed")
                    }
                    _ => {}
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        panic!("job {job} was never reported as failed");
    }

    #[test]
    fn a_panicking_run_is_reported_failed_with_its_message() {
        let mut worker = Worker::new();
        for (finished, what) in [(false, "step"), (true, "finish")] {
            let handle = worker.start(ExperimentKind::Kalman, Box::new(PanickingRun { finished }));
            let msg = failure_of(&worker, handle.job);
            assert_eq!(msg, format!("internal error: injected panic in {what}"));
        }
    }

    #[test]
    fn catch_panic_passes_values_and_turns_panics_into_errors() {
        assert_eq!(catch_panic(|| 7), Ok(7));
        let e = catch_panic(|| -> u8 { panic!("boom {}", 3) }).unwrap_err();
        assert_eq!(e, "internal error: boom 3");
        let e = catch_panic(|| -> u8 { std::panic::panic_any(5_i32) }).unwrap_err();
        assert_eq!(e, "internal error: unknown panic");
    }
}
