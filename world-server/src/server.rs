//! The world-server's shell: drives the barrier (`barrier.rs`) over any
//! `Transport`. Subscriptions feed it events with the clock, its outputs are
//! published after its lock is released, telemetry frames are recorded
//! under it; a timer thread gives it the time for deadlines.

use crate::barrier::Out;
pub use crate::barrier::{Barrier, Output, Progress, RunError, RunResult, ServerOptions};
use crate::record::Recorder;
use crate::scenario::Scenario;
use crate::world::World;
use ikt_net::transport::{Outlet, Subscription, Token, Transport};
use ikt_wire::keys::{Key, Pattern, Presence};
use ikt_wire::RobotId;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

struct Shared {
    barrier: Mutex<Barrier>,
    /// The telemetry recording, if asked for (`ServerOptions::record`).
    recorder: Mutex<Option<Recorder>>,
    /// Whether there is one (no lock taken per event when there is not).
    recording: bool,
    cv: Condvar,
    stop: AtomicBool,
    /// For the summary's `world` load: the transport's counts, the CPU at the start.
    transport: Arc<dyn Transport>,
    cpu_at_start: f64,
    started: Instant,
}

impl Shared {
    /// Write the frames the barrier asked to record, and close the recording
    /// once the run is over. Called under the barrier's lock, so the file is
    /// complete by the time anyone can take the result.
    fn record(&self, b: &Barrier, out: &Out) {
        if !self.recording {
            return;
        }
        let mut r = self.recorder.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(rec) = r.as_mut() {
            for o in out {
                if let Output::Record { frame, last } = o {
                    rec.frame(frame, *last);
                }
            }
        }
        if b.done() {
            if let Some(rec) = r.take() {
                rec.close();
            }
        }
    }
}

/// A running world-server on a transport.
pub struct WorldHandle {
    shared: Arc<Shared>,
    timer: Option<std::thread::JoinHandle<()>>,
    _subs: Vec<Subscription>,
    _token: Token,
    /// Live counters for a progress bar.
    pub progress: Arc<Progress>,
}

/// Publish what the barrier asked for (recording is done under its lock, by `Shared::record`).
fn flush(t: &Outlet, out: &mut Out) {
    let mut sent = false;
    for o in out.drain(..) {
        if let Output::Publish(k, p) = o {
            t.put(k, p);
            sent = true;
        }
    }
    if sent {
        // A transport that batches (a hub link) sends the burst now.
        t.transport().flush();
    }
}

/// Start the world on a transport. `timer` runs the deadline thread (needed
/// on real networks; the in-memory bus has no faults to time out).
pub fn start(
    transport: Arc<dyn Transport>,
    scenario: Scenario,
    opts: ServerOptions,
    timer: bool,
) -> Result<WorldHandle, RunError> {
    let progress = Arc::new(Progress::default());
    let n = scenario.robots.total();
    let recorder = opts.record.as_deref().and_then(|p| match Recorder::open(p) {
        Ok(r) => Some(r),
        Err(e) => {
            tracing::warn!("cannot record telemetry to {}: {e}", p.display());
            None
        }
    });
    let shared = Arc::new(Shared {
        barrier: Mutex::new(Barrier::new(scenario, opts, progress.clone(), Instant::now())),
        recording: recorder.is_some(),
        recorder: Mutex::new(recorder),
        cv: Condvar::new(),
        stop: AtomicBool::new(false),
        transport: transport.clone(),
        cpu_at_start: crate::metrics::process_cpu_seconds(),
        started: Instant::now(),
    });
    // Every callback handles its event under the lock and publishes after
    // releasing it, so a transport that delivers from inside `put` cannot deadlock.
    let notify = |sh: &Shared, b: std::sync::MutexGuard<'_, Barrier>, out: &Out| {
        sh.record(&b, out);
        let done = b.done();
        drop(b);
        if done {
            sh.cv.notify_all();
        }
    };
    let keys = (0..n).map(|i| Key::Sense(RobotId(i as u16))).chain([Key::Telemetry]);
    let outlet = Arc::new(Outlet::new(transport.clone(), keys)?);
    let mut subs = Vec::with_capacity(n + 1);
    // One subscriber per robot key: zenoh routes exact keys without
    // re-matching a wildcard for every message.
    for i in 0..n {
        let (sh, t) = (shared.clone(), outlet.clone());
        subs.push(transport.subscribe(
            Pattern::Exact(Key::Act(RobotId(i as u16))),
            Box::new(move |_, payload| {
                let mut out = Out::new();
                let mut b = sh.barrier.lock().unwrap_or_else(|e| e.into_inner());
                // The transport's count as of this action, so the final
                // tick's summary holds every foreign message before it.
                b.set_foreign(t.transport().foreign_messages());
                if crate::signals::interrupted() {
                    // Ctrl-C or SIGTERM: checked here too, so a driver with
                    // no thread of its own (the in-memory bus) stops as well.
                    b.stop("interrupted", Instant::now());
                }
                b.on_act(RobotId(i as u16), payload, &Instant::now, &mut out);
                notify(&sh, b, &out);
                flush(&t, &mut out);
            }),
        )?);
    }
    {
        // The world hears every cell: it is the one authority on who hears what.
        let sh = shared.clone();
        subs.push(transport.subscribe(
            Pattern::AllRadio,
            Box::new(move |key, payload| {
                sh.barrier.lock().unwrap_or_else(|e| e.into_inner()).on_radio(key, payload);
            }),
        )?);
    }
    {
        let (sh, t) = (shared.clone(), outlet.clone());
        subs.push(transport.watch_presence(Box::new(move |who, alive| {
            let mut out = Out::new();
            let mut b = sh.barrier.lock().unwrap_or_else(|e| e.into_inner());
            b.on_presence(who, alive, &Instant::now, &mut out);
            notify(&sh, b, &out);
            flush(&t, &mut out);
        }))?);
    }
    let token = transport.declare_presence(Presence::World)?;
    let timer = timer.then(|| {
        let (sh, t) = (shared.clone(), outlet.clone());
        std::thread::spawn(move || {
            while !sh.stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(20));
                let mut out = Out::new();
                let mut b = sh.barrier.lock().unwrap_or_else(|e| e.into_inner());
                b.set_foreign(t.transport().foreign_messages());
                b.on_timer(Instant::now(), &mut out);
                notify(&sh, b, &out);
                flush(&t, &mut out);
            }
        })
    });
    Ok(WorldHandle { shared, timer, _subs: subs, _token: token, progress })
}

impl WorldHandle {
    /// End the run now with what it measured (see `Barrier::stop`).
    pub fn stop(&self, why: &str) {
        let mut b = self.lock();
        b.stop(why, Instant::now());
        self.shared.record(&b, &Out::new());
        drop(b);
        self.shared.cv.notify_all();
    }

    /// The time-series rows recorded since the last call.
    pub fn take_new_rows(&self) -> Vec<crate::metrics::Row> {
        self.lock().take_new_rows()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Barrier> {
        self.shared.barrier.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The result with the world's load filled in (what only this shell knows).
    fn loaded(&self, r: Option<Result<RunResult, RunError>>) -> Option<Result<RunResult, RunError>> {
        r.map(|r| {
            r.map(|mut r| {
                let t = self.shared.transport.traffic();
                let cpu = crate::metrics::process_cpu_seconds() - self.shared.cpu_at_start;
                let mut load = crate::metrics::WorldLoad::new(t.received, t.sent, cpu, r.summary.ticks_run);
                // The run's wall time counts from tick 0; before it, robots were joining.
                load.startup_seconds = (self.shared.started.elapsed().as_secs_f64() - r.summary.wall_seconds).max(0.0);
                r.summary.world = load;
                r
            })
        })
    }

    /// Block until the run is over (or `limit` passes: `None`).
    pub fn wait(&self, limit: Duration) -> Option<Result<RunResult, RunError>> {
        let deadline = Instant::now() + limit;
        let mut b = self.lock();
        loop {
            if b.done() {
                let r = b.take_result();
                drop(b);
                return self.loaded(r);
            }
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            b = self
                .shared
                .cv
                .wait_timeout(b, (deadline - now).min(Duration::from_millis(100)))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    /// The result if the run is over (for the single-threaded in-memory driver).
    pub fn try_result(&self) -> Option<Result<RunResult, RunError>> {
        let mut b = self.lock();
        if b.done() {
            let r = b.take_result();
            drop(b);
            self.loaded(r)
        } else {
            None
        }
    }

    /// Look at the world (tests).
    pub fn with<R>(&self, f: impl FnOnce(&World) -> R) -> R {
        f(self.lock().world())
    }
}

impl Drop for WorldHandle {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.timer.take() {
            let _ = t.join();
        }
    }
}
