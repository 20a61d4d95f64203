//! The world-server over any `Transport`: the barrier (`barrier.rs`) as a
//! role of the one driver (`ikt_net::driver`). Subscriptions feed it events
//! with the clock, its outputs are published after its lock is released,
//! telemetry frames are recorded under it; the driver's timer gives it the
//! time for deadlines.

use crate::barrier::Out;
pub use crate::barrier::{Barrier, Output, Progress, RunError, RunResult, ServerOptions};
use crate::record::Recorder;
use crate::scenario::Scenario;
use crate::world::World;
use ikt_net::driver::{must_apply_now, Driver, Effect, Role, Spec, Watch};
use ikt_net::payload::{Message, Payload};
use ikt_net::transport::Transport;
use ikt_wire::codec::DecodeError;
use ikt_wire::keys::{Key, Pattern, Presence};
use ikt_wire::msg::Action;
use ikt_wire::RobotId;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The world as a role of the one driver (`ikt_net::driver`): the barrier,
/// with the telemetry recording kept under the same lock so that frames are
/// written in event order.
pub struct WorldRole {
    barrier: Barrier,
    recorder: Option<Recorder>,
    /// Writes checkpoints (on its own thread).
    checkpoints: Option<crate::checkpoint::Writer>,
    out: Out,
}

impl WorldRole {
    /// Carry the barrier's outputs over: frames recorded now, publications
    /// handed to the driver (then a flush, for a transport that batches).
    fn emit(&mut self, effects: &mut Vec<Effect>) {
        // Most of a tick's actions emit nothing (only its last ends the tick).
        if self.out.is_empty() && !self.barrier.done() {
            return;
        }
        let mut sent = false;
        for o in self.out.drain(..) {
            match o {
                Output::Publish(k, p) => {
                    effects.push(Effect::Publish(k, p));
                    sent = true;
                }
                Output::PublishAll(msgs) => {
                    effects.push(Effect::PublishAll(msgs));
                    sent = true;
                }
                Output::Record { frame, last } => {
                    if let Some(r) = self.recorder.as_mut() {
                        r.frame(&frame, last);
                    }
                }
                Output::Checkpoint(bytes) => {
                    if let Some(w) = &self.checkpoints {
                        w.put(bytes);
                    }
                }
            }
        }
        if sent {
            effects.push(Effect::Flush);
        }
        // The file is complete by the time anyone can take the result.
        if self.barrier.done() {
            if let Some(r) = self.recorder.take() {
                r.close();
            }
        }
    }

    /// The transport's refusal counts, as of now (the per-hub ones copied
    /// only when the total moved: at most a few times a run).
    fn transport_counts(&mut self, t: &dyn Transport) {
        let n = t.foreign_messages();
        if n != self.barrier.foreign() {
            self.barrier.set_foreign(n);
            self.barrier.set_hub_refusals(t.hub_refusals());
        }
    }

    /// An action from robot `id`, decoded or handed over.
    fn on_action(&mut self, id: RobotId, action: Result<Box<Action>, DecodeError>, t: &dyn Transport) {
        self.before_action(t);
        self.barrier.on_action(id, action, &Instant::now, &mut self.out);
    }

    fn before_action(&mut self, t: &dyn Transport) {
        // The transport's count as of this action, so the final
        // tick's summary holds every foreign message before it.
        self.transport_counts(t);
        if crate::signals::interrupted() {
            // Ctrl-C or SIGTERM: checked here too, so a driver with
            // no thread of its own (the in-memory bus) stops as well.
            self.barrier.stop("interrupted", Instant::now());
        }
    }
}

impl Role for WorldRole {
    fn on_message(&mut self, key: Key, payload: Payload<'_>, t: &dyn Transport, out: &mut Vec<Effect>) {
        match key {
            Key::Act(id) => self.on_action(id, payload.action().map(Box::new), t),
            // The world hears every cell: it is the one authority on who hears what.
            k => {
                self.barrier.on_radio(k, &payload.to_bytes());
            }
        }
        self.emit(out);
    }

    fn on_owned(&mut self, key: Key, msg: Message, t: &dyn Transport, out: &mut Vec<Effect>) {
        match key {
            // Kept as handed over: no copy of the action.
            Key::Act(id) => {
                self.on_action(id, msg.into_action(), t);
                self.emit(out);
            }
            k => self.on_message(k, msg.payload(), t, out),
        }
    }

    /// A run of actions (a tick's, from the in-memory bus): checked on the
    /// pool, then taken in order, as one by one.
    ///
    /// The stretches of actions taken as checked go in one call with nothing
    /// between them (the per-action steps of the general path were most of
    /// the driving thread's part of taking a tick's actions); whatever
    /// breaks a stretch is taken the general way, one message.
    fn on_run(&mut self, run: &mut [(Key, Message)], t: &dyn Transport, out: &mut Vec<Effect>) -> usize {
        let (stamp, mut checked) = self.barrier.check_run(run);
        let mut n = 0;
        while n < run.len() {
            self.before_action(t);
            let quick = self.barrier.take_run(stamp, &mut checked[n..], &Instant::now, &mut self.out);
            if quick > 0 {
                n += quick;
                self.emit(out);
            } else {
                match checked[n].take() {
                    Some(c) => {
                        self.barrier.take_checked_at(stamp, c, &Instant::now, &mut self.out);
                        self.emit(out);
                    }
                    None => {
                        let (k, m) = &mut run[n];
                        self.on_owned(*k, std::mem::take(m), t, out);
                    }
                }
                n += 1;
            }
            if must_apply_now(out) || self.done() {
                break;
            }
        }
        self.barrier.let_go(checked);
        n
    }

    fn on_presence(&mut self, who: Presence, alive: bool, out: &mut Vec<Effect>) {
        self.barrier.on_presence(who, alive, &Instant::now, &mut self.out);
        self.emit(out);
    }

    fn on_timer(&mut self, now: Instant, t: &dyn Transport, out: &mut Vec<Effect>) {
        self.transport_counts(t);
        self.barrier.on_timer(now, &mut self.out);
        self.emit(out);
    }

    fn done(&self) -> bool {
        self.barrier.done()
    }
}

/// A running world-server on a transport.
pub struct WorldHandle {
    driver: Driver<WorldRole>,
    /// For the summary's `world` load: the CPU at the start, the start.
    cpu_at_start: f64,
    started: Instant,
    /// Live counters for a progress bar.
    pub progress: Arc<Progress>,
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
    let (cpu_at_start, started) = (crate::metrics::process_cpu_seconds(), Instant::now());
    let checkpoints = opts.checkpoints.clone().map(crate::checkpoint::Writer::new);
    let mut barrier = Barrier::resumed(scenario, opts, progress.clone(), Instant::now())
        .map_err(|e| RunError::Transport(e.to_string()))?;
    barrier.hand_over_messages(transport.hands_over_messages());
    let role = WorldRole { barrier, recorder, checkpoints, out: Out::new() };
    // One subscriber per robot key: zenoh routes exact keys without
    // re-matching a wildcard for every message.
    let mut listen: Vec<Pattern> = (0..n).map(|i| Pattern::Exact(Key::Act(RobotId(i as u16)))).collect();
    listen.push(Pattern::AllRadio);
    let spec = Spec {
        publishers: (0..n).map(|i| Key::Sense(RobotId(i as u16))).chain([Key::Telemetry]).collect(),
        listen,
        watch: Watch::All,
        presence: Some(Presence::World),
        timer: timer.then_some(Duration::from_millis(20)),
    };
    let driver = Driver::start(transport, role, spec)?;
    Ok(WorldHandle { driver, cpu_at_start, started, progress })
}

impl WorldHandle {
    /// End the run now with what it measured (see `Barrier::stop`).
    pub fn stop(&self, why: &str) {
        self.driver.act(|w, out| {
            w.barrier.stop(why, Instant::now());
            w.emit(out);
        });
    }

    /// The time-series rows recorded since the last call.
    pub fn take_new_rows(&self) -> crate::barrier::NewRows {
        self.driver.act(|w, _| w.barrier.take_new_rows())
    }

    /// The result with the world's load filled in (what only this shell knows).
    fn loaded(&self, r: Option<Result<RunResult, RunError>>) -> Option<Result<RunResult, RunError>> {
        r.map(|r| {
            r.map(|mut r| {
                let t = self.driver.transport().traffic();
                let cpu = crate::metrics::process_cpu_seconds() - self.cpu_at_start;
                let mut load = crate::metrics::WorldLoad::new(t.received, t.sent, cpu, r.summary.ticks_run);
                // The run's wall time counts from tick 0; before it, robots were joining.
                load.startup_seconds = (self.started.elapsed().as_secs_f64() - r.summary.wall_seconds).max(0.0);
                load.steady_ticks_per_second = r.summary.world.steady_ticks_per_second;
                load.messages_dropped = t.dropped;
                r.summary.world = load;
                r
            })
        })
    }

    /// Block until the run is over (or `limit` passes: `None`).
    pub fn wait(&self, limit: Duration) -> Option<Result<RunResult, RunError>> {
        if !self.driver.wait(limit) {
            return None;
        }
        self.try_result()
    }

    /// The result if the run is over (for the single-threaded in-memory driver).
    pub fn try_result(&self) -> Option<Result<RunResult, RunError>> {
        let r = self.driver.act(|w, _| if w.barrier.done() { w.barrier.take_result() } else { None });
        self.loaded(r)
    }

    /// Look at the world (tests).
    pub fn with<R>(&self, f: impl FnOnce(&World) -> R) -> R {
        self.driver.with(|w| f(w.barrier.world()))
    }
}
