//! The tick barrier over any `Transport`.
//!
//! Handshake: wait until every robot's presence token is seen (a robot
//! declares it after its subscriptions, so they are known too), then tick 0.
//! Each tick: publish one sample per live robot; when every live robot's
//! action for the tick is in (or the deadline passed) apply them in id order
//! and start the next tick. A robot whose token goes is recorded dead and the
//! world goes on without it. At the end a final sample asks every robot for
//! its last report and its tree.

use crate::metrics::{Row, Summary};
use crate::scenario::Scenario;
use crate::world::World;
use ikt_proto::codec::{decode, encode};
use ikt_proto::keys::{Key, Pattern, Presence};
use ikt_proto::msg::Action;
use ikt_proto::transport::{Outlet, Subscription, Token, Transport, TransportError};
use ikt_proto::RobotId;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Live counters for progress bars, readable from any thread.
#[derive(Default)]
pub struct Progress {
    /// The world's tick.
    pub tick: AtomicU64,
    /// Targets collected.
    pub collected: AtomicU32,
    /// Targets in all.
    pub targets: AtomicU32,
    /// Robots per knowledge level.
    pub levels: [AtomicU32; 5],
    /// Robots recorded dead.
    pub dead: AtomicU32,
    /// Tick 0 has been sent.
    pub started: AtomicBool,
    /// The run is over.
    pub done: AtomicBool,
}

/// Everything a finished trial produced.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// The scenario as run.
    pub scenario: Scenario,
    /// `summary.json`.
    pub summary: Summary,
    /// `timeseries.csv`.
    pub rows: Vec<Row>,
    /// Each robot's last tree (stringBT), by id.
    pub trees: Vec<Option<String>>,
}

#[derive(Clone, Debug, PartialEq)]
/// Why a run could not be carried out.
pub enum RunError {
    /// Some robots never showed up.
    Handshake {
        /// Their ids.
        missing: Vec<u16>,
    },
    /// The transport failed.
    Transport(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Handshake { missing } => {
                write!(f, "{} robot(s) never appeared: {:?}", missing.len(), &missing[..missing.len().min(10)])
            }
            RunError::Transport(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

impl From<TransportError> for RunError {
    fn from(e: TransportError) -> Self {
        RunError::Transport(e.to_string())
    }
}

#[derive(Clone, Debug)]
/// How the world-server runs a trial.
pub struct ServerOptions {
    /// The run name (the key prefix).
    pub run: String,
    /// How long to wait for every robot before giving up.
    pub handshake_timeout: Duration,
    /// Record the telemetry stream (JSON lines) into this file.
    pub record: Option<std::path::PathBuf>,
}

/// A recording of the telemetry stream: one JSON object per line, every
/// `telemetry_every` ticks (10 when telemetry is otherwise off). Bounded: past
/// `RECORD_CAP` bytes the stride doubles, so a long run thins out instead of
/// growing without end; the last frame is always kept.
pub const RECORD_CAP: u64 = 64 * 1024 * 1024;

struct Recorder {
    path: std::path::PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    bytes: u64,
    frames: u64,
    stride: u64,
}

impl Recorder {
    fn open(path: &std::path::Path) -> std::io::Result<Recorder> {
        if let Some(d) = path.parent() {
            std::fs::create_dir_all(d)?;
        }
        let tmp = path.with_extension("jsonl.tmp");
        let f = std::fs::File::create(&tmp)?;
        Ok(Recorder { path: path.to_path_buf(), out: std::io::BufWriter::new(f), bytes: 0, frames: 0, stride: 1 })
    }

    fn frame(&mut self, json: &[u8], last: bool) {
        use std::io::Write;
        self.frames += 1;
        if !last && !self.frames.is_multiple_of(self.stride) {
            return;
        }
        if self.out.write_all(json).and_then(|_| self.out.write_all(b"\n")).is_ok() {
            self.bytes += json.len() as u64 + 1;
            if self.bytes > RECORD_CAP * self.stride {
                self.stride *= 2;
            }
        }
    }

    fn close(mut self) {
        use std::io::Write;
        let tmp = self.path.with_extension("jsonl.tmp");
        if self.out.flush().is_ok() {
            let _ = std::fs::rename(tmp, &self.path);
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Handshake,
    Running,
    Finishing,
    Done,
}

/// The barrier as a state machine; the driver feeds it events.
pub struct Barrier {
    world: World,
    opts: ServerOptions,
    phase: Phase,
    present: Vec<bool>,
    actions: Vec<Option<Action>>,
    pending: usize,
    created: Instant,
    tick_started: Instant,
    run_started: Option<Instant>,
    wall: f64,
    progress: Arc<Progress>,
    result: Option<Result<RunResult, RunError>>,
    transport_foreign: u64,
    recorder: Option<Recorder>,
    /// Rows already handed to `take_new_rows`.
    rows_taken: usize,
}

type Out = Vec<(Key, Vec<u8>)>;

impl Barrier {
    /// A barrier waiting for the robots of `scenario`.
    pub fn new(scenario: Scenario, opts: ServerOptions, progress: Arc<Progress>) -> Barrier {
        let world = World::new(scenario);
        let n = world.robots();
        progress.targets.store(world.scenario.targets.total(), Ordering::Relaxed);
        let recorder = opts.record.as_deref().and_then(|p| match Recorder::open(p) {
            Ok(r) => Some(r),
            Err(e) => {
                tracing::warn!("cannot record telemetry to {}: {e}", p.display());
                None
            }
        });
        Barrier {
            world,
            opts,
            phase: Phase::Handshake,
            present: vec![false; n],
            actions: vec![None; n],
            pending: 0,
            created: Instant::now(),
            tick_started: Instant::now(),
            run_started: None,
            wall: 0.0,
            progress,
            result: None,
            transport_foreign: 0,
            recorder,
            rows_taken: 0,
        }
    }

    /// A radio message reached the world: counted for the next tick's samples
    /// if the world accepts it (see `World::on_radio`).
    pub fn on_radio(&mut self, key: Key, payload: &[u8]) {
        if self.phase == Phase::Running {
            self.world.on_radio(key, payload);
        }
    }

    /// The time-series rows recorded since the last call, for writing as the run goes.
    pub fn take_new_rows(&mut self) -> Vec<crate::metrics::Row> {
        let rows = self.world.rows.get(self.rows_taken..).unwrap_or_default().to_vec();
        self.rows_taken = self.world.rows.len();
        rows
    }

    /// End the run now (Ctrl-C, SIGTERM): the result holds what was measured
    /// up to the current tick, marked incomplete. Nothing happens once done.
    pub fn stop(&mut self, why: &str) {
        if self.phase == Phase::Done {
            return;
        }
        tracing::warn!(tick = self.world.tick, "run stopped: {why}");
        self.wall = self.run_started.map_or(0.0, |s| s.elapsed().as_secs_f64());
        self.world.stopped = Some(why.to_string());
        self.conclude();
    }

    /// The world it drives.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The run is over (finished or stopped).
    pub fn done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// A presence token came or went.
    pub fn on_presence(&mut self, who: Presence, alive: bool, out: &mut Out) {
        let Presence::Robot(RobotId(i)) = who else { return };
        let i = i as usize;
        if i >= self.present.len() {
            return;
        }
        match (self.phase, alive) {
            (Phase::Handshake, true) => {
                self.present[i] = true;
                if self.present.iter().all(|p| *p) {
                    self.phase = Phase::Running;
                    self.run_started = Some(Instant::now());
                    self.progress.started.store(true, Ordering::Relaxed);
                    self.start_tick(out, false);
                }
            }
            (Phase::Handshake, false) => self.present[i] = false,
            // After the final sample robots leave by themselves: not a death.
            (Phase::Finishing, false) if self.world.slots[i].alive && self.actions[i].is_none() => {
                self.pending = self.pending.saturating_sub(1);
                self.maybe_advance(out);
            }
            (Phase::Running, false) if self.world.slots[i].alive => {
                tracing::warn!(robot = i, tick = self.world.tick, "robot died");
                self.world.kill(i);
                self.progress.dead.fetch_add(1, Ordering::Relaxed);
                if self.actions[i].is_none() {
                    self.pending -= 1;
                }
                self.maybe_advance(out);
            }
            _ => {}
        }
    }

    /// An action arrived from robot `id` (any bytes: decoded and checked here).
    pub fn on_act(&mut self, id: RobotId, payload: &[u8], out: &mut Out) {
        let a: Action = match decode(payload) {
            Ok(a) => a,
            Err(e) => {
                self.world.own.decode_errors += 1;
                tracing::warn!(robot = %id, "bad action: {e}");
                return;
            }
        };
        let i = id.0 as usize;
        if !matches!(self.phase, Phase::Running | Phase::Finishing)
            || i >= self.actions.len()
            || !self.world.slots[i].alive
        {
            return;
        }
        if a.tree.as_ref().is_some_and(|t| t.len() > ikt_proto::stringbt::MAX_BYTES) {
            self.world.own.decode_errors += 1;
            return; // no honest tree is that large
        }
        if a.tick != self.world.tick || self.actions[i].is_some() {
            if a.tick > self.world.tick {
                self.world.own.decode_errors += 1;
            }
            return; // late, duplicate, or from the future
        }
        self.actions[i] = Some(a);
        self.pending -= 1;
        self.maybe_advance(out);
    }

    /// Deadlines (faults only): a robot silent past the deadline does nothing
    /// this tick. `now` is the driver's clock (tests pass any instant).
    pub fn on_timer(&mut self, now: Instant, out: &mut Out) {
        let deadline = Duration::from_millis(self.world.scenario.timing.deadline_ms);
        match self.phase {
            Phase::Handshake if now.saturating_duration_since(self.created) > self.opts.handshake_timeout => {
                let missing = (0..self.present.len()).filter(|i| !self.present[*i]).map(|i| i as u16).collect();
                self.phase = Phase::Done;
                self.result = Some(Err(RunError::Handshake { missing }));
                self.progress.done.store(true, Ordering::Relaxed);
            }
            Phase::Running | Phase::Finishing if now.saturating_duration_since(self.tick_started) > deadline => {
                tracing::warn!(tick = self.world.tick, silent = self.pending, "tick deadline passed");
                self.pending = 0;
                self.maybe_advance(out);
            }
            _ => {}
        }
    }

    /// The transport's count of foreign messages so far.
    pub fn set_foreign(&mut self, n: u64) {
        self.transport_foreign = n;
    }

    fn start_tick(&mut self, out: &mut Out, finish: bool) {
        self.tick_started = Instant::now();
        self.pending = 0;
        for i in 0..self.actions.len() {
            self.actions[i] = None;
            if self.world.slots[i].alive {
                self.pending += 1;
                out.push((Key::Sense(RobotId(i as u16)), encode(&self.world.sample(i, finish))));
            }
        }
        let every = self.world.scenario.telemetry_every;
        let rec_every = if every > 0 { every } else { 10 };
        let publish = every > 0 && (finish || self.world.tick.is_multiple_of(every));
        let record = self.recorder.is_some() && (finish || self.world.tick.is_multiple_of(rec_every));
        if publish || record {
            let mut t = self.world.telemetry(&self.opts.run, finish);
            t.trees = self.world.take_changed_trees();
            let json = serde_json::to_vec(&t).expect("telemetry serializes");
            if let (true, Some(r)) = (record, self.recorder.as_mut()) {
                r.frame(&json, finish);
            }
            if publish {
                out.push((Key::Telemetry, json));
            }
        }
        if self.pending == 0 {
            self.maybe_advance(out);
        }
    }

    fn maybe_advance(&mut self, out: &mut Out) {
        if self.pending > 0 {
            return;
        }
        match self.phase {
            Phase::Running => {
                self.world.apply(&self.actions);
                let p = &self.progress;
                p.tick.store(self.world.tick, Ordering::Relaxed);
                p.collected.store(self.world.collected().iter().sum(), Ordering::Relaxed);
                if self.world.tick.is_multiple_of(50) {
                    for (l, v) in p.levels.iter().zip(self.world.levels()) {
                        l.store(v, Ordering::Relaxed);
                    }
                }
                if self.world.done() {
                    self.wall = self.run_started.map_or(0.0, |s| s.elapsed().as_secs_f64());
                    self.phase = Phase::Finishing;
                    self.start_tick(out, true);
                } else {
                    self.start_tick(out, false);
                }
            }
            Phase::Finishing => {
                for (i, a) in self.actions.iter_mut().enumerate() {
                    if let Some(a) = a.take() {
                        if let Some(r) = a.report {
                            self.world.take_report(i, r);
                        }
                        if let Some(t) = a.tree.filter(|t| t.len() <= ikt_proto::stringbt::MAX_BYTES) {
                            self.world.slots[i].tree = Some(t);
                        }
                    }
                }
                self.conclude();
            }
            _ => {}
        }
    }

    /// Write up the result (complete or not) and end the run.
    fn conclude(&mut self) {
        self.world.own.foreign_messages = self.transport_foreign;
        self.world.finish_rows();
        let summary = self.world.summary(self.wall);
        self.result = Some(Ok(RunResult {
            scenario: self.world.scenario.clone(),
            summary,
            rows: self.world.rows.clone(),
            trees: self.world.slots.iter().map(|s| s.tree.clone()).collect(),
        }));
        self.phase = Phase::Done;
        if let Some(r) = self.recorder.take() {
            r.close();
        }
        for (l, v) in self.progress.levels.iter().zip(self.world.levels()) {
            l.store(v, Ordering::Relaxed);
        }
        self.progress.done.store(true, Ordering::Relaxed);
    }

    /// The result, once (None until the run is over).
    pub fn take_result(&mut self) -> Option<Result<RunResult, RunError>> {
        self.result.take()
    }
}

struct Shared {
    barrier: Mutex<Barrier>,
    cv: Condvar,
    stop: AtomicBool,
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

fn flush(t: &Outlet, out: &mut Out) {
    for (k, p) in out.drain(..) {
        t.put(k, p);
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
    let shared = Arc::new(Shared {
        barrier: Mutex::new(Barrier::new(scenario, opts, progress.clone())),
        cv: Condvar::new(),
        stop: AtomicBool::new(false),
    });
    // Every callback handles its event under the lock and publishes after
    // releasing it, so a transport that delivers from inside `put` cannot deadlock.
    let notify = |sh: &Shared, b: std::sync::MutexGuard<'_, Barrier>| {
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
                b.on_act(RobotId(i as u16), payload, &mut out);
                notify(&sh, b);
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
            b.on_presence(who, alive, &mut out);
            notify(&sh, b);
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
                notify(&sh, b);
                flush(&t, &mut out);
            }
        })
    });
    Ok(WorldHandle { shared, timer, _subs: subs, _token: token, progress })
}

impl WorldHandle {
    /// End the run now with what it measured (see `Barrier::stop`).
    pub fn stop(&self, why: &str) {
        self.lock().stop(why);
        self.shared.cv.notify_all();
    }

    /// The time-series rows recorded since the last call.
    pub fn take_new_rows(&self) -> Vec<crate::metrics::Row> {
        self.lock().take_new_rows()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Barrier> {
        self.shared.barrier.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Block until the run is over (or `limit` passes: `None`).
    pub fn wait(&self, limit: Duration) -> Option<Result<RunResult, RunError>> {
        let deadline = Instant::now() + limit;
        let mut b = self.lock();
        loop {
            if b.done() {
                return b.take_result();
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
            b.take_result()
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

/// The barrier without any transport: events in, messages out.
#[cfg(test)]
mod tests {
    use super::*;
    use ikt_proto::msg::{RobotState, SensorSample};

    const N: usize = 3;

    fn barrier(ticks: u64) -> Barrier {
        let mut s = Scenario::default();
        s.robots.ignorant = (N - 1) as u16;
        s.robots.multi = 1;
        s.ticks = ticks;
        s.stop_when_collected = false;
        s.validate().unwrap();
        let opts = ServerOptions { run: "t".into(), handshake_timeout: Duration::from_secs(60), record: None };
        Barrier::new(s, opts, Arc::new(Progress::default()))
    }

    /// The samples in `out`, by robot.
    fn samples(out: &Out) -> Vec<(u16, SensorSample)> {
        out.iter()
            .filter_map(|(k, p)| match k {
                Key::Sense(r) => Some((r.0, decode(p).unwrap())),
                _ => None,
            })
            .collect()
    }

    fn act(b: &mut Barrier, robot: u16, tick: u64, out: &mut Out) {
        b.on_act(RobotId(robot), &encode(&Action::idle(tick, RobotState::Waiting)), out);
    }

    fn started() -> (Barrier, Out) {
        let mut b = barrier(5);
        let mut out = Out::new();
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), true, &mut out);
        }
        (b, out)
    }

    #[test]
    fn tick_zero_starts_when_every_robot_is_present_with_its_setup() {
        let mut b = barrier(5);
        let mut out = Out::new();
        b.on_presence(Presence::Robot(RobotId(0)), true, &mut out);
        b.on_presence(Presence::Robot(RobotId(1)), true, &mut out);
        b.on_presence(Presence::Robot(RobotId(1)), false, &mut out);
        b.on_presence(Presence::Robot(RobotId(2)), true, &mut out);
        assert!(out.is_empty(), "robot 1 left again: no start");
        b.on_presence(Presence::Robot(RobotId(1)), true, &mut out);
        let s = samples(&out);
        assert_eq!(s.len(), N);
        assert!(s.iter().all(|(_, x)| x.tick == 0 && x.setup.is_some() && !x.finish));
    }

    #[test]
    fn the_next_tick_starts_when_every_action_is_in_and_not_before() {
        let (mut b, _) = started();
        let mut out = Out::new();
        act(&mut b, 0, 0, &mut out);
        act(&mut b, 1, 0, &mut out);
        assert!(samples(&out).is_empty());
        act(&mut b, 2, 0, &mut out);
        let s = samples(&out);
        assert_eq!(s.len(), N);
        assert!(s.iter().all(|(_, x)| x.tick == 1 && x.setup.is_none()));
    }

    #[test]
    fn late_duplicate_future_and_garbage_actions_change_nothing() {
        let (mut b, _) = started();
        let mut out = Out::new();
        act(&mut b, 0, 0, &mut out);
        act(&mut b, 0, 0, &mut out); // duplicate
        act(&mut b, 1, 7, &mut out); // from the future: counted
        b.on_act(RobotId(1), b"garbage", &mut out); // counted
        b.on_act(RobotId(99), &encode(&Action::idle(0, RobotState::Waiting)), &mut out); // no such robot
        assert!(samples(&out).is_empty(), "robots 1 and 2 have not acted");
        assert_eq!(b.world().own.decode_errors, 2);
        act(&mut b, 1, 0, &mut out);
        act(&mut b, 2, 0, &mut out);
        assert_eq!(samples(&out).len(), N);
        act(&mut b, 2, 0, &mut out); // late now
        assert_eq!(samples(&out).len(), N);
    }

    #[test]
    fn a_dead_robot_is_not_waited_for_and_gets_no_more_samples() {
        let (mut b, _) = started();
        let mut out = Out::new();
        act(&mut b, 0, 0, &mut out);
        act(&mut b, 1, 0, &mut out);
        b.on_presence(Presence::Robot(RobotId(2)), false, &mut out);
        let s = samples(&out);
        assert_eq!(s.iter().map(|(r, _)| *r).collect::<Vec<_>>(), vec![0, 1], "tick 1 without robot 2");
        assert!(!b.world().slots[2].alive);
    }

    #[test]
    fn the_deadline_moves_a_tick_on_without_the_silent_robot() {
        let (mut b, _) = started();
        let mut out = Out::new();
        act(&mut b, 0, 0, &mut out);
        b.on_timer(Instant::now(), &mut out);
        assert!(samples(&out).is_empty(), "not yet");
        let later = Instant::now() + Duration::from_millis(b.world().scenario.timing.deadline_ms + 1);
        b.on_timer(later, &mut out);
        let s = samples(&out);
        assert_eq!(s.len(), N, "every robot is still alive: it only missed a tick");
        assert!(s.iter().all(|(_, x)| x.tick == 1));
    }

    #[test]
    fn robots_that_never_appear_end_the_handshake_with_their_ids() {
        let mut b = barrier(5);
        let mut out = Out::new();
        b.on_presence(Presence::Robot(RobotId(1)), true, &mut out);
        b.on_timer(Instant::now() + Duration::from_secs(61), &mut out);
        assert!(b.done());
        assert!(matches!(b.take_result(), Some(Err(RunError::Handshake { missing })) if missing == vec![0, 2]));
    }

    #[test]
    fn the_final_tick_asks_for_reports_and_trees_then_the_run_is_done() {
        let (mut b, _) = started();
        for tick in 0..5 {
            let mut out = Out::new();
            for r in 0..N as u16 {
                act(&mut b, r, tick, &mut out);
            }
            let s = samples(&out);
            assert_eq!(s.len(), N);
            assert_eq!(s[0].1.finish, tick == 4, "tick {tick}");
        }
        assert!(!b.done());
        let mut out = Out::new();
        for r in 0..N as u16 {
            let a = Action { tree: Some(format!("<a>(wait)<e>{r}")), ..Action::idle(5, RobotState::Waiting) };
            b.on_act(RobotId(r), &encode(&a), &mut out);
        }
        assert!(b.done() && samples(&out).is_empty());
        let r = b.take_result().unwrap().unwrap();
        assert_eq!(r.summary.ticks_run, 5);
        assert!(r.summary.complete);
        assert_eq!(r.trees[2].as_deref(), Some("<a>(wait)<e>2"));
    }

    #[test]
    fn a_stop_keeps_what_was_measured_and_marks_it_incomplete() {
        let (mut b, _) = started();
        let mut out = Out::new();
        for r in 0..N as u16 {
            act(&mut b, r, 0, &mut out);
        }
        b.stop("interrupted");
        let r = b.take_result().unwrap().unwrap();
        assert!(!r.summary.complete);
        assert_eq!(r.summary.ticks_run, 1);
        b.stop("again"); // nothing happens once done
        assert!(b.take_result().is_none());
    }
}
