//! The tick barrier as a state machine: events in (presence, actions, radio,
//! the driver's clock), messages to publish and telemetry frames to record
//! out. No I/O and no clock of its own, so every transition is unit-tested
//! below; `server` drives it over a transport.
//!
//! Handshake: wait until every robot's presence token is seen (a robot
//! declares it after its subscriptions, so they are known too), then tick 0.
//! Each tick: publish one sample per live robot; when every live robot's
//! action for the tick is in (or the deadline passed) apply them in id order
//! and start the next tick. A robot whose token goes is recorded dead and the
//! world goes on without it. At the end a final sample asks every robot for
//! its last report and its tree.

use crate::checkpoint::{Checkpoint, WorldState};
use crate::metrics::{Recovered, Row, Summary};
use crate::scenario::Scenario;
use crate::world::World;
use ikt_net::payload::{Message, Payload};
use ikt_net::transport::TransportError;
use ikt_wire::codec::{encode, DecodeError};
use ikt_wire::keys::{Key, Presence};
use ikt_wire::msg::{Action, AgentCheckpoint, Restore, MAX_AGENT_STATE};
use ikt_wire::RobotId;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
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

/// The progress counters at one moment: what `ikt world --progress` prints
/// (`PROGRESS` and this as JSON) for a launcher's progress bar.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProgressLine {
    /// The world's tick.
    pub tick: u64,
    /// Targets collected.
    pub collected: u32,
    /// Targets in all.
    pub targets: u32,
    /// Robots recorded dead.
    pub dead: u32,
    /// Robots per knowledge level.
    pub levels: [u32; 5],
}

impl ProgressLine {
    /// The word a progress line starts with.
    pub const WORD: &'static str = "PROGRESS";

    /// The line as printed.
    pub fn line(&self) -> String {
        format!("{} {}", Self::WORD, serde_json::to_string(self).unwrap_or_default())
    }

    /// A printed line back, if it is one (anything else: None).
    pub fn parse(line: &str) -> Option<ProgressLine> {
        serde_json::from_str(line.strip_prefix(Self::WORD)?.trim()).ok()
    }
}

impl Progress {
    /// The counters now.
    pub fn snapshot(&self) -> ProgressLine {
        ProgressLine {
            tick: self.tick.load(Ordering::Relaxed),
            collected: self.collected.load(Ordering::Relaxed),
            targets: self.targets.load(Ordering::Relaxed),
            dead: self.dead.load(Ordering::Relaxed),
            levels: std::array::from_fn(|i| self.levels[i].load(Ordering::Relaxed)),
        }
    }

    /// Take the counters of a snapshot (a launcher mirroring a world process).
    pub fn store(&self, s: &ProgressLine) {
        self.tick.store(s.tick, Ordering::Relaxed);
        self.collected.store(s.collected, Ordering::Relaxed);
        self.targets.store(s.targets, Ordering::Relaxed);
        self.dead.store(s.dead, Ordering::Relaxed);
        for (l, v) in self.levels.iter().zip(s.levels) {
            l.store(v, Ordering::Relaxed);
        }
    }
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
    /// The threads the robots' samples are computed on (the same samples
    /// whatever their number).
    pub pool: ikt_net::parallel::Pool,
    /// Write checkpoints into this folder (`checkpoint.bin`); without it
    /// they are kept in memory only (a rollback still finds the last).
    pub checkpoints: Option<std::path::PathBuf>,
    /// How many times a robot whose process dies may come back (someone
    /// starts it again: `ikt run`, `ikt host`); each time the run rolls back
    /// to its last checkpoint. 0: a robot that dies is recorded dead.
    pub respawn: u32,
    /// How long the world waits for a dead robot to come back before it
    /// records it dead and goes on.
    pub respawn_wait: Duration,
    /// Continue this run from this checkpoint (`--resume`).
    pub resume: Option<Box<Checkpoint>>,
}

impl Default for ServerOptions {
    fn default() -> Self {
        ServerOptions {
            run: "run".into(),
            handshake_timeout: Duration::from_secs(120),
            record: None,
            pool: Default::default(),
            checkpoints: None,
            respawn: 0,
            respawn_wait: Duration::from_secs(30),
            resume: None,
        }
    }
}

/// What the barrier asks its driver to do, in order.
#[derive(Clone, Debug, PartialEq)]
pub enum Output {
    /// Publish this message.
    Publish(Key, Message),
    /// Publish each of these, in order (a tick's samples, by robot id).
    PublishAll(Vec<(Key, Message)>),
    /// Write this checkpoint file (`checkpoint::FILE`), replacing the last.
    Checkpoint(Vec<u8>),
    /// Append this telemetry frame to the recording (`last`: the run's final frame).
    Record {
        /// The frame, JSON.
        frame: Vec<u8>,
        /// The run's final frame.
        last: bool,
    },
}

/// The outputs of one event.
pub type Out = Vec<Output>;

/// The driver's clock, read only when a transition needs the time (a tick
/// starts or the run ends), not on every message.
pub type Clock<'a> = &'a dyn Fn() -> Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Handshake,
    Running,
    Finishing,
    Done,
}

/// What [`Barrier::check`] found an action to be.
#[derive(Debug)]
pub struct Checked(Verdict);

/// What a check depends on that taking an action can change: a run's
/// actions checked together are taken as checked only while it holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stamp {
    tick: u64,
    epoch: u32,
    phase: Phase,
}

#[derive(Debug)]
enum Verdict {
    /// This tick's, from a live robot: taken unless it is a duplicate;
    /// with its part of the checkpoint being taken, if it fits.
    Take(RobotId, Box<Action>, Option<Box<AgentCheckpoint>>),
    /// Refused (kept, in case it must be checked again).
    Refuse(Refusal, RobotId, Box<Action>),
    /// Not decodable.
    Garbled(RobotId, DecodeError),
}

#[derive(Clone, Copy, Debug)]
enum Refusal {
    /// Its tree too large for any honest robot's.
    Oversized,
    /// From a tick not yet sampled.
    Future,
    /// Of an epoch before the last rollback.
    Stale,
    /// From a robot recorded dead.
    Rejoin,
    /// Late, or while no tick is open.
    Ignored,
}

/// The barrier as a state machine; the driver feeds it events.
pub struct Barrier {
    world: World,
    opts: ServerOptions,
    phase: Phase,
    present: Vec<bool>,
    /// This tick's actions, boxed as the in-memory bus hands them over (kept, not copied).
    actions: Vec<Option<Box<Action>>>,
    pending: usize,
    /// Deadlines each robot has missed in a row (`timing.strikes` of them and it is dead).
    strikes: Vec<u32>,
    created: Instant,
    tick_started: Instant,
    run_started: Option<Instant>,
    wall: f64,
    /// The tick the warm-up ends at (a tenth of the planned ticks), and the
    /// seconds from tick 0 to it once reached: the steady rate counts from there.
    warm_tick: u64,
    warm_seconds: Option<f64>,
    progress: Arc<Progress>,
    result: Option<Result<RunResult, RunError>>,
    /// The transport carries samples unencoded (`Transport::hands_over_messages`).
    hand_over: bool,
    transport_foreign: u64,
    /// What each host hub had refused (the transport's count, for the summary).
    hub_refusals: std::collections::BTreeMap<ikt_wire::HubId, ikt_wire::hub::HubRefusals>,
    /// Emit telemetry frames to record.
    record: bool,
    /// Rows already handed to `take_new_rows`.
    rows_taken: usize,
    /// The rows were rolled back: the next `take_new_rows` starts the file again.
    rows_rewound: bool,
    /// The checkpoint being taken this tick: the world as the tick began, and
    /// the robots' parts as their actions bring them.
    taking: Option<(WorldState, Vec<Option<AgentCheckpoint>>)>,
    /// The last whole checkpoint (None: a rollback goes to tick 0).
    last: Option<Arc<Checkpoint>>,
    /// The scenario as run (what a checkpoint names), written once.
    scenario_toml: String,
    /// A checkpoint was due and put off: take it at the next tick.
    due: bool,
    /// The next tick's samples restore every robot (after a rollback, on resume).
    restoring: bool,
    /// Robots whose process died and is awaited back, and since when.
    absent: Vec<bool>,
    waiting_since: Option<Instant>,
    /// Times each robot came back.
    respawned: Vec<u32>,
    recovered: Recovered,
}

/// What `take_new_rows` gives: rows to append, or (after a rollback) every
/// row, to write the file again from its header.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NewRows {
    /// The file starts again with these rows.
    pub restart: bool,
    /// The rows.
    pub rows: Vec<Row>,
}

impl Barrier {
    /// A barrier waiting for the robots of `scenario`.
    pub fn new(scenario: Scenario, opts: ServerOptions, progress: Arc<Progress>, now: Instant) -> Barrier {
        let world = World::new(scenario);
        let warm_tick = (world.scenario.ticks / 10).max(1);
        let n = world.robots();
        progress.targets.store(world.scenario.targets.total(), Ordering::Relaxed);
        Barrier {
            phase: Phase::Handshake,
            present: vec![false; n],
            actions: vec![None; n],
            pending: 0,
            strikes: vec![0; n],
            created: now,
            tick_started: now,
            run_started: None,
            wall: 0.0,
            warm_tick,
            warm_seconds: None,
            progress,
            result: None,
            hand_over: false,
            transport_foreign: 0,
            hub_refusals: Default::default(),
            record: opts.record.is_some(),
            scenario_toml: world.scenario.to_toml(),
            world,
            opts,
            rows_taken: 0,
            rows_rewound: false,
            taking: None,
            last: None,
            due: false,
            restoring: false,
            absent: vec![false; n],
            waiting_since: None,
            respawned: vec![0; n],
            recovered: Recovered::default(),
        }
    }

    /// A barrier that continues a run from `cp` (already checked against the
    /// scenario by `Checkpoint::load`): every robot is restored at its tick.
    pub fn resumed(
        scenario: Scenario,
        mut opts: ServerOptions,
        progress: Arc<Progress>,
        now: Instant,
    ) -> Result<Barrier, crate::checkpoint::Refused> {
        let cp = opts.resume.take();
        let mut b = Barrier::new(scenario, opts, progress, now);
        if let Some(cp) = cp {
            let mut w = World::restored(b.world.scenario.clone(), cp.world.clone())?;
            w.epoch = cp.epoch + 1;
            b.recovered.resumed_from = Some(w.tick);
            b.progress.dead.store(w.dead_robots.len() as u32, Ordering::Relaxed);
            b.world = w;
            b.last = Some(Arc::new(*cp));
            b.restoring = true;
            b.rows_rewound = true;
        }
        Ok(b)
    }

    /// Publish samples unencoded: the transport hands messages over in-process
    /// (else they are encoded here, on the pool, with the rest of the sample).
    pub fn hand_over_messages(&mut self, yes: bool) {
        self.hand_over = yes;
    }

    /// A radio message reached the world: counted for the next tick's samples
    /// if the world accepts it (see `World::on_radio`). Returns whether it did.
    pub fn on_radio(&mut self, key: Key, payload: &[u8]) -> bool {
        self.phase == Phase::Running && self.world.on_radio(key, payload)
    }

    /// The time-series rows recorded since the last call, for writing as the run goes.
    pub fn take_new_rows(&mut self) -> NewRows {
        let restart = std::mem::take(&mut self.rows_rewound);
        let from = if restart { 0 } else { self.rows_taken };
        let rows = self.world.rows.get(from..).unwrap_or_default().to_vec();
        self.rows_taken = self.world.rows.len();
        NewRows { restart, rows }
    }

    /// End the run now (Ctrl-C, SIGTERM): the result holds what was measured
    /// up to the current tick, marked incomplete. Nothing happens once done.
    pub fn stop(&mut self, why: &str, now: Instant) {
        if self.phase == Phase::Done {
            return;
        }
        tracing::warn!(tick = self.world.tick, "run stopped: {why}");
        self.wall = self.since_start(now);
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
    pub fn on_presence(&mut self, who: Presence, alive: bool, now: Clock, out: &mut Out) {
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
                    self.run_started = Some(now());
                    self.progress.started.store(true, Ordering::Relaxed);
                    self.start_tick(out, false, now);
                    self.maybe_advance(out, now);
                }
            }
            (Phase::Handshake, false) => self.present[i] = false,
            // Recorded dead (its token went, or it struck out): it never rejoins.
            (Phase::Running | Phase::Finishing, true) if !self.world.slots[i].alive => {
                tracing::warn!(robot = i, "a robot recorded dead came back: refused");
                self.world.own.rejoins_refused += 1;
            }
            // After the final sample robots leave by themselves: not a death.
            (Phase::Finishing, false) if self.world.slots[i].alive && self.actions[i].is_none() => {
                self.pending = self.pending.saturating_sub(1);
                self.maybe_advance(out, now);
            }
            // A robot awaited back is back: once every one is, roll back.
            (Phase::Running, true) if self.absent[i] => {
                tracing::info!(robot = i, tick = self.world.tick, "robot back");
                self.absent[i] = false;
                self.respawned[i] += 1;
                self.recovered.respawned.push(i as u16);
                if !self.absent.iter().any(|a| *a) {
                    self.rollback(out, now);
                }
            }
            // Someone starts it again: wait for it (bounded) instead of recording it dead.
            (Phase::Running, false) if self.world.slots[i].alive && self.respawned[i] < self.opts.respawn => {
                tracing::warn!(robot = i, tick = self.world.tick, "robot died: waiting for it to come back");
                self.absent[i] = true;
                self.waiting_since.get_or_insert_with(now);
            }
            (Phase::Running, false) if self.world.slots[i].alive => {
                tracing::warn!(robot = i, tick = self.world.tick, "robot died");
                self.world.kill(i);
                self.progress.dead.fetch_add(1, Ordering::Relaxed);
                if self.actions[i].is_none() {
                    self.pending -= 1;
                }
                self.maybe_advance(out, now);
            }
            _ => {}
        }
    }

    /// An action arrived from robot `id` (any bytes: decoded and checked here).
    pub fn on_act(&mut self, id: RobotId, payload: &[u8], now: Clock, out: &mut Out) {
        self.on_action(id, Payload::Bytes(payload).action().map(Box::new), now, out)
    }

    /// An action arrived from robot `id`, decoded or handed over (checked
    /// here the same either way).
    pub fn on_action(&mut self, id: RobotId, action: Result<Box<Action>, DecodeError>, now: Clock, out: &mut Out) {
        let checked = self.check(id, action);
        self.take(checked, now, out);
    }

    /// What the barrier would do with this action now, reading its state
    /// only: so a run of actions can be checked on the pool, each read on
    /// whichever thread (they were written on the agents'), then taken in
    /// order by [`Barrier::take`].
    pub fn check(&self, id: RobotId, action: Result<Box<Action>, DecodeError>) -> Checked {
        let a = match action {
            Ok(a) => a,
            Err(e) => return Checked(Verdict::Garbled(id, e)),
        };
        let i = id.0 as usize;
        let why = if !matches!(self.phase, Phase::Running | Phase::Finishing) || i >= self.actions.len() {
            Refusal::Ignored
        } else if a.epoch != self.world.epoch {
            Refusal::Stale // answers a sample from before the run rolled back
        } else if !self.world.slots[i].alive {
            Refusal::Rejoin
        } else if a.tree.as_ref().is_some_and(|t| t.len() > ikt_bt::stringbt::MAX_BYTES) {
            Refusal::Oversized // no honest tree is that large
        } else if a.tick > self.world.tick {
            Refusal::Future // from a tick not yet sampled
        } else if a.tick < self.world.tick {
            Refusal::Ignored // late
        } else {
            return self.take_verdict(id, a);
        };
        Checked(Verdict::Refuse(why, id, a))
    }

    /// The verdict on an action that passed every check.
    fn take_verdict(&self, id: RobotId, mut a: Box<Action>) -> Checked {
        // A checkpoint's part is kept only if it is this robot's, of the
        // tick being taken, and not too large.
        let fits = |s: &AgentCheckpoint, t: &WorldState| {
            s.robot == id && s.tick == t.tick() && s.state.len() <= MAX_AGENT_STATE
        };
        // Taken out here, so that taking the action does not read it again.
        let saved = a.saved.take().filter(|s| self.taking.as_ref().is_some_and(|(t, _)| fits(s, t)));
        Checked(Verdict::Take(id, a, saved))
    }

    /// [`Barrier::check`] every action of a run, on the pool when it is
    /// long (a tick's actions at once): each is taken out of the run
    /// (`None` for a message that is not an action, left where it is).
    /// Take them with [`Barrier::take_checked_at`] and the stamp.
    pub fn check_run(&self, run: &mut [(Key, Message)]) -> (Stamp, Vec<Option<Checked>>) {
        let checked = self.opts.pool.map_mut(run, |_, (k, m)| match *k {
            Key::Act(id) => Some(self.check(id, std::mem::take(m).into_action())),
            _ => None,
        });
        (self.stamp(), checked)
    }

    /// What is left of a checked run, let go of on the pool: written there
    /// by `check_run`, 10 000 entries read again on the driving thread to be
    /// dropped were a tenth of its serial part.
    pub fn let_go(&self, checked: Vec<Option<Checked>>) {
        self.opts.pool.map_owned(checked, drop);
    }

    /// Take an action checked at `stamp`: as checked while the barrier is
    /// as it was then, else checked again (taking the run's earlier actions
    /// may have ended the tick).
    #[inline]
    pub fn take_checked_at(&mut self, stamp: Stamp, checked: Checked, now: Clock, out: &mut Out) {
        match checked.0 {
            Verdict::Take(id, mut a, saved) if stamp != self.stamp() => {
                a.saved = saved;
                let again = self.check(id, Ok(a));
                self.take(again, now, out)
            }
            Verdict::Refuse(_, id, a) if stamp != self.stamp() => {
                let again = self.check(id, Ok(a));
                self.take(again, now, out)
            }
            v => self.take(Checked(v), now, out),
        }
    }

    /// Take from the front of a run checked at `stamp` the actions that are
    /// taken as checked, as [`Barrier::take_checked_at`] would one by one,
    /// but with nothing done between them: it stops before a message that
    /// is not such an action (`None`, refused, garbled, or the barrier no
    /// longer as checked), and after the one that ends the tick. How many
    /// it took (each left `None`); the driver takes the next one its own way.
    pub fn take_run(&mut self, stamp: Stamp, run: &mut [Option<Checked>], now: Clock, out: &mut Out) -> usize {
        if stamp != self.stamp() {
            return 0;
        }
        for (n, c) in run.iter_mut().enumerate() {
            let Some(Checked(Verdict::Take(id, a, saved))) = c.take_if(|c| matches!(c.0, Verdict::Take(..))) else {
                return n;
            };
            if self.take_action(id, a, saved) {
                self.maybe_advance(out, now);
                return n + 1;
            }
        }
        run.len()
    }

    /// Take an action that passed every check (unless it is a duplicate):
    /// whether it was the tick's last.
    #[inline]
    fn take_action(&mut self, id: RobotId, a: Box<Action>, saved: Option<Box<AgentCheckpoint>>) -> bool {
        let i = id.0 as usize;
        if self.actions[i].is_some() {
            return false; // a duplicate
        }
        if let (Some(saved), Some((_, parts))) = (saved, self.taking.as_mut()) {
            parts[i] = Some(*saved);
        }
        self.actions[i] = Some(a);
        self.strikes[i] = 0;
        self.pending -= 1;
        self.pending == 0
    }

    /// Take an action just [`Barrier::check`]ed, in the order they
    /// arrived: only here does the barrier change.
    pub fn take(&mut self, checked: Checked, now: Clock, out: &mut Out) {
        match checked.0 {
            Verdict::Take(id, a, saved) => {
                if self.take_action(id, a, saved) {
                    self.maybe_advance(out, now);
                }
            }
            Verdict::Garbled(id, e) => {
                self.world.own.decode_errors += 1;
                tracing::warn!(robot = %id, "bad action: {e}");
            }
            Verdict::Refuse(why, ..) => match why {
                Refusal::Oversized | Refusal::Future => self.world.own.decode_errors += 1,
                Refusal::Stale => self.world.stale += 1,
                Refusal::Rejoin => self.world.own.rejoins_refused += 1,
                Refusal::Ignored => {}
            },
        }
    }

    fn stamp(&self) -> Stamp {
        Stamp { tick: self.world.tick, epoch: self.world.epoch, phase: self.phase }
    }

    /// Deadlines (faults only): a robot silent past the deadline does nothing
    /// this tick. `now` is the driver's clock (tests pass any instant).
    pub fn on_timer(&mut self, now: Instant, out: &mut Out) {
        let deadline = Duration::from_millis(self.world.scenario.timing.deadline_ms);
        if let Some(since) = self.waiting_since {
            if now.saturating_duration_since(since) <= self.opts.respawn_wait {
                return; // no deadline while a robot is awaited back
            }
            self.give_up_waiting(now, out);
            return;
        }
        match self.phase {
            Phase::Handshake if now.saturating_duration_since(self.created) > self.opts.handshake_timeout => {
                let missing = (0..self.present.len()).filter(|i| !self.present[*i]).map(|i| i as u16).collect();
                self.phase = Phase::Done;
                self.result = Some(Err(RunError::Handshake { missing }));
                self.progress.done.store(true, Ordering::Relaxed);
            }
            Phase::Running | Phase::Finishing if now.saturating_duration_since(self.tick_started) > deadline => {
                tracing::warn!(tick = self.world.tick, silent = self.pending, "tick deadline passed");
                if self.phase == Phase::Running {
                    self.strike_silent();
                }
                self.pending = 0;
                self.maybe_advance(out, &|| now);
            }
            _ => {}
        }
    }

    /// The robots awaited back did not come within `respawn_wait`: recorded
    /// dead where they died, and the run goes on without them.
    fn give_up_waiting(&mut self, now: Instant, out: &mut Out) {
        self.recovered.waited_seconds +=
            self.waiting_since.take().map_or(0.0, |s| now.saturating_duration_since(s).as_secs_f64());
        for i in 0..self.absent.len() {
            if std::mem::take(&mut self.absent[i]) {
                tracing::warn!(robot = i, "robot did not come back: dead");
                self.world.kill(i);
                self.progress.dead.fetch_add(1, Ordering::Relaxed);
                if self.actions[i].is_none() {
                    self.pending -= 1;
                }
            }
        }
        self.maybe_advance(out, &|| now);
    }

    /// Every robot that died is back: the world becomes its last checkpoint
    /// (or tick 0) in a new epoch, and every robot becomes its own part of it.
    fn rollback(&mut self, out: &mut Out, now: Clock) {
        let t = now();
        self.recovered.waited_seconds +=
            self.waiting_since.take().map_or(0.0, |s| t.saturating_duration_since(s).as_secs_f64());
        let scenario = self.world.scenario.clone();
        let restored = match &self.last {
            Some(cp) => World::restored(scenario, cp.world.clone()),
            None => Ok(World::new(scenario)),
        };
        let mut w = match restored {
            Ok(w) => w,
            Err(e) => {
                // Our own checkpoint, checked when taken: never expected.
                tracing::error!("cannot roll back: {e}");
                return;
            }
        };
        tracing::warn!(
            from = self.world.tick,
            to = w.tick,
            "every robot is back: the run rolls back to its last checkpoint"
        );
        w.epoch = self.world.epoch + 1;
        w.stale = self.world.stale;
        // A robot recorded dead since the checkpoint is gone for good: it
        // stays dead (from the checkpoint's tick on; a run with a death is
        // not an undisturbed run's).
        for i in 0..w.robots() {
            if !self.world.slots[i].alive && w.slots[i].alive {
                w.kill(i);
            }
        }
        self.recovered.rollbacks += 1;
        self.recovered.ticks_replayed += self.world.tick.saturating_sub(w.tick);
        self.world = w;
        self.progress.dead.store(self.world.dead_robots.len() as u32, Ordering::Relaxed);
        self.strikes.iter_mut().for_each(|s| *s = 0);
        self.taking = None;
        self.due = false;
        self.restoring = true;
        self.rows_rewound = true;
        self.start_tick(out, false, now);
    }

    /// Each live robot silent at this deadline has one strike more; one
    /// with `timing.strikes` in a row is recorded dead and no longer awaited.
    fn strike_silent(&mut self) {
        let limit = self.world.scenario.timing.strikes;
        for i in 0..self.actions.len() {
            if !self.world.slots[i].alive || self.actions[i].is_some() {
                continue;
            }
            self.strikes[i] += 1;
            if self.strikes[i] >= limit {
                tracing::warn!(robot = i, tick = self.world.tick, "robot missed {limit} deadlines in a row: dead");
                // This tick's miss is still a miss.
                self.world.own.deadline_misses += 1;
                self.world.own.struck_out += 1;
                self.world.kill(i);
                self.progress.dead.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// The transport's count of foreign messages so far.
    pub fn set_foreign(&mut self, n: u64) {
        self.transport_foreign = n;
    }

    /// The transport's refusals per host hub so far.
    pub fn set_hub_refusals(&mut self, r: std::collections::BTreeMap<ikt_wire::HubId, ikt_wire::hub::HubRefusals>) {
        self.hub_refusals = r;
    }

    /// The foreign count it was last told (the driver re-reads the per-hub
    /// counts only when it moved).
    pub fn foreign(&self) -> u64 {
        self.transport_foreign
    }

    fn start_tick(&mut self, out: &mut Out, finish: bool, now: Clock) {
        self.tick_started = now();
        // Freed on the pool: the actions were boxed on the agents' threads.
        self.opts.pool.each_mut(&mut self.actions, |a| *a = None);
        // Read on the pool: each slot is a cache line of its own.
        let alive = self.opts.pool.map(&self.world.slots, |s| s.alive);
        let mut ids = Vec::with_capacity(alive.len());
        ids.extend((0..self.actions.len()).filter(|&i| alive.get(i).copied().unwrap_or(false)));
        let alive = ids;
        self.pending = alive.len();
        let tick = self.world.tick;
        let every = self.world.scenario.checkpoint.every;
        let restore = std::mem::take(&mut self.restoring).then(|| self.last.clone());
        let checkpoint = !finish
            && restore.is_none()
            && tick > 0
            && (self.due || (every > 0 && tick.is_multiple_of(every)))
            && self.last.as_ref().is_none_or(|c| c.world.tick() != tick);
        self.taking = checkpoint.then(|| (self.world.save(), vec![None; self.actions.len()]));
        // Each sample reads the world only: computed on the pool, published in id order.
        let world = &self.world;
        let hand_over = self.hand_over;
        let samples = self.opts.pool.map(&alive, |&i| {
            let mut s = world.sample(i, finish);
            s.checkpoint = checkpoint;
            s.restore = restore.as_ref().map(|cp| {
                Box::new(match cp.as_ref().and_then(|c| c.agents.get(i).cloned().flatten()) {
                    Some(part) => Restore::From(part),
                    None => Restore::Fresh,
                })
            });
            let key = Key::Sense(RobotId(i as u16));
            if hand_over {
                (key, Message::Sample(Box::new(s)))
            } else {
                (key, Message::Bytes(encode(&s)))
            }
        });
        out.push(Output::PublishAll(samples));
        let every = self.world.scenario.telemetry_every;
        let rec_every = if every > 0 { every } else { 10 };
        let publish = every > 0 && (finish || self.world.tick.is_multiple_of(every));
        let record = self.record && (finish || self.world.tick.is_multiple_of(rec_every));
        if publish || record {
            let mut t = self.world.telemetry(&self.opts.run, finish);
            t.trees = self.world.take_changed_trees();
            let json = serde_json::to_vec(&t).expect("telemetry serializes");
            match (record, publish) {
                (true, true) => {
                    out.push(Output::Record { frame: json.clone(), last: finish });
                    out.push(Output::Publish(Key::Telemetry, json.into()));
                }
                (true, false) => out.push(Output::Record { frame: json, last: finish }),
                _ => out.push(Output::Publish(Key::Telemetry, json.into())),
            }
        }
    }

    /// Apply the tick once every action is in, and go on while nothing is
    /// awaited. A loop, not recursion: with every robot dead each tick
    /// completes at once, and a run of 100 000 ticks recursed that deep.
    fn maybe_advance(&mut self, out: &mut Out, now: Clock) {
        while self.pending == 0 && self.advance(out, now) {}
    }

    /// One step of `maybe_advance`; false when there is no next tick to wait for.
    fn advance(&mut self, out: &mut Out, now: Clock) -> bool {
        match self.phase {
            Phase::Running => {
                if self.waiting_since.is_some() {
                    return false; // a robot is awaited back: the tick waits
                }
                self.finish_checkpoint(out);
                self.world.apply_on(&self.actions, &self.opts.pool);
                if self.world.tick == self.warm_tick {
                    self.warm_seconds = Some(self.since_start(now()));
                }
                let p = &self.progress;
                p.tick.store(self.world.tick, Ordering::Relaxed);
                p.collected.store(self.world.collected().iter().sum(), Ordering::Relaxed);
                if self.world.tick.is_multiple_of(50) {
                    for (l, v) in p.levels.iter().zip(self.world.levels()) {
                        l.store(v, Ordering::Relaxed);
                    }
                }
                if self.world.done() {
                    self.wall = self.since_start(now());
                    self.phase = Phase::Finishing;
                    self.start_tick(out, true, now);
                } else {
                    self.start_tick(out, false, now);
                }
                true
            }
            Phase::Finishing => {
                for (i, a) in self.actions.iter_mut().enumerate() {
                    if let Some(a) = a.take() {
                        if let Some(r) = a.report {
                            self.world.take_report(i, *r);
                        }
                        if let Some(t) = a.tree.filter(|t| t.len() <= ikt_bt::stringbt::MAX_BYTES) {
                            self.world.slots[i].tree = Some(t);
                        }
                    }
                }
                self.conclude();
                false
            }
            _ => false,
        }
    }

    /// The tick's actions are in: the checkpoint taken at its start is whole
    /// if every robot alive then is alive now and sent its part; then it is
    /// the last, and written. Else it is put off to the next tick.
    fn finish_checkpoint(&mut self, out: &mut Out) {
        let Some((state, parts)) = self.taking.take() else { return };
        let whole = self.world.slots.iter().zip(&parts).all(|(s, p)| !s.alive || p.is_some())
            && state.alive() == self.world.slots.iter().map(|s| s.alive).collect::<Vec<_>>();
        if !whole {
            tracing::info!(tick = self.world.tick, "checkpoint put off a tick");
            self.recovered.deferred += 1;
            self.due = true;
            return;
        }
        self.due = false;
        let cp =
            Checkpoint { scenario: self.scenario_toml.clone(), epoch: self.world.epoch, world: state, agents: parts };
        if self.opts.checkpoints.is_some() {
            let bytes = cp.to_bytes();
            self.recovered.checkpoint_bytes = bytes.len() as u64;
            out.push(Output::Checkpoint(bytes));
        }
        self.recovered.checkpoints += 1;
        self.last = Some(Arc::new(cp));
    }

    /// Seconds from tick 0 to `now` (0 before the start).
    fn since_start(&self, now: Instant) -> f64 {
        self.run_started.map_or(0.0, |s| now.saturating_duration_since(s).as_secs_f64())
    }

    /// Write up the result (complete or not) and end the run.
    fn conclude(&mut self) {
        self.world.own.foreign_messages = self.transport_foreign;
        self.world.finish_rows();
        let mut summary = self.world.summary(self.wall);
        summary.hubs = self.hub_refusals.iter().map(|(h, r)| (h.to_string(), *r)).collect();
        summary.recovered = Recovered { stale: self.world.stale, ..self.recovered.clone() };
        summary.world.steady_ticks_per_second = match self.warm_seconds {
            Some(w) if self.wall > w && summary.ticks_run > self.warm_tick => {
                (summary.ticks_run - self.warm_tick) as f64 / (self.wall - w)
            }
            // Stopped before the warm-up was over: the whole run is all there is.
            _ => summary.ticks_per_second,
        };
        self.result = Some(Ok(RunResult {
            scenario: self.world.scenario.clone(),
            summary,
            rows: self.world.rows.clone(),
            trees: self.world.slots.iter().map(|s| s.tree.clone()).collect(),
        }));
        self.phase = Phase::Done;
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

/// The barrier without any transport: events in, messages out.
#[cfg(test)]
mod tests {
    use super::*;
    use ikt_wire::msg::{RobotState, SensorSample};

    const N: usize = 3;

    fn barrier(ticks: u64) -> Barrier {
        created_at(ticks, Instant::now())
    }

    /// The samples in `out`, by robot.
    fn samples(out: &Out) -> Vec<(u16, SensorSample)> {
        out.iter()
            .flat_map(|o| match o {
                Output::Publish(k, p) => vec![(*k, p.clone())],
                Output::PublishAll(v) => v.clone(),
                Output::Record { .. } | Output::Checkpoint(_) => vec![],
            })
            .filter_map(|(k, p)| match k {
                Key::Sense(r) => Some((r.0, p.payload().sample().unwrap())),
                _ => None,
            })
            .collect()
    }

    fn act(b: &mut Barrier, robot: u16, tick: u64, out: &mut Out) {
        b.on_act(RobotId(robot), &encode(&Action::idle(tick, RobotState::Waiting)), &Instant::now, out);
    }

    fn started() -> (Barrier, Out) {
        let mut b = barrier(5);
        let mut out = Out::new();
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), true, &Instant::now, &mut out);
        }
        (b, out)
    }

    #[test]
    fn tick_zero_starts_when_every_robot_is_present_with_its_setup() {
        let mut b = barrier(5);
        let mut out = Out::new();
        b.on_presence(Presence::Robot(RobotId(0)), true, &Instant::now, &mut out);
        b.on_presence(Presence::Robot(RobotId(1)), true, &Instant::now, &mut out);
        b.on_presence(Presence::Robot(RobotId(1)), false, &Instant::now, &mut out);
        b.on_presence(Presence::Robot(RobotId(2)), true, &Instant::now, &mut out);
        assert!(out.is_empty(), "robot 1 left again: no start");
        b.on_presence(Presence::Robot(RobotId(1)), true, &Instant::now, &mut out);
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

    /// A run of actions checked at once (on the pool, every batch shared out)
    /// and then taken leaves the barrier as taking them one by one does: a
    /// duplicate, one from the future, one of a dead tick after the run's
    /// earlier actions ended it, and garbage among them.
    #[test]
    fn a_run_checked_at_once_is_taken_as_one_by_one() {
        let moving =
            |tick| Action { motion: ikt_wire::msg::Motion::Heading(1.0), ..Action::idle(tick, RobotState::Carrying) };
        let run = || -> Vec<(Key, Message)> {
            let a = |r: u16, act: Action| (Key::Act(RobotId(r)), Message::Action(Box::new(act)));
            vec![
                a(0, Action::idle(0, RobotState::Waiting)),
                a(0, moving(0)), // a duplicate
                a(1, moving(7)), // from the future
                (Key::Act(RobotId(1)), Message::Bytes(b"garbage".to_vec())),
                a(1, Action::idle(0, RobotState::Waiting)),
                a(2, Action::idle(0, RobotState::Waiting)), // the tick ends here
                a(2, moving(0)),                            // late: checked before the tick ended
                a(0, Action::idle(1, RobotState::Waiting)), // checked against tick 0: from the future then
            ]
        };
        let (mut one, _) = started();
        let mut out_one = Out::new();
        for (k, m) in run() {
            let Key::Act(id) = k else { unreachable!() };
            one.on_action(id, m.into_action(), &Instant::now, &mut out_one);
        }
        let (mut at_once, _) = started();
        at_once.opts.pool = ikt_net::parallel::Pool::new(2).unwrap().min_batch(2);
        let mut out_at_once = Out::new();
        let mut r = run();
        let (stamp, mut checked) = at_once.check_run(&mut r);
        // As the world's driver does: stretches taken as checked, the rest one by one.
        let (mut n, mut quick) = (0, 0);
        while n < checked.len() {
            let k = at_once.take_run(stamp, &mut checked[n..], &Instant::now, &mut out_at_once);
            quick += k;
            n += k;
            if k == 0 {
                let c = checked[n].take().expect("every message is an action");
                at_once.take_checked_at(stamp, c, &Instant::now, &mut out_at_once);
                n += 1;
            }
        }
        assert_eq!(quick, 4, "the first and its duplicate; robot 1's and robot 2's, which ended the tick");
        for b in [&one, &at_once] {
            assert_eq!(b.world().tick, 1);
            assert_eq!(b.world().own.decode_errors, 2, "the future and the garbage");
            assert_eq!(b.world().slots[0].state, RobotState::Waiting, "the duplicate was not applied");
            assert_eq!(b.pending, N - 1, "robot 0's tick-1 action is in");
        }
        assert_eq!(samples(&out_one).len(), samples(&out_at_once).len());
        assert_eq!(one.world().sample(2, false).pose, at_once.world().sample(2, false).pose);
    }

    #[test]
    fn late_duplicate_future_and_garbage_actions_change_nothing() {
        let (mut b, _) = started();
        let mut out = Out::new();
        let moving =
            |tick| Action { motion: ikt_wire::msg::Motion::Heading(1.0), ..Action::idle(tick, RobotState::Carrying) };
        let before = b.world().sample(0, false).pose;
        act(&mut b, 0, 0, &mut out);
        // A duplicate that would move robot 0 and change its state: the first one in counts.
        b.on_act(RobotId(0), &encode(&moving(0)), &Instant::now, &mut out);
        act(&mut b, 1, 7, &mut out); // from the future: counted
        b.on_act(RobotId(1), b"garbage", &Instant::now, &mut out); // counted
        b.on_act(RobotId(99), &encode(&Action::idle(0, RobotState::Waiting)), &Instant::now, &mut out); // no such robot
        assert!(samples(&out).is_empty(), "robots 1 and 2 have not acted");
        assert_eq!(b.world().own.decode_errors, 2);
        act(&mut b, 1, 0, &mut out);
        act(&mut b, 2, 0, &mut out);
        assert_eq!(samples(&out).len(), N);
        assert_eq!(b.world().tick, 1);
        assert_eq!(b.world().slots[0].state, RobotState::Waiting, "the duplicate was not applied");
        assert_eq!(b.world().sample(0, false).pose, before, "robot 0 stood still, as its first action said");
        // Late now: a tick-0 action that would move robot 2 does not count for tick 1.
        out.clear();
        b.on_act(RobotId(2), &encode(&moving(0)), &Instant::now, &mut out);
        act(&mut b, 0, 1, &mut out);
        act(&mut b, 1, 1, &mut out);
        assert!(samples(&out).is_empty(), "tick 1 still waits for robot 2: the late action did not stand in");
        assert_eq!(b.world().tick, 1);
        act(&mut b, 2, 1, &mut out);
        assert_eq!(samples(&out).len(), N);
        assert_eq!(b.world().slots[2].state, RobotState::Waiting);
    }

    #[test]
    fn a_dead_robot_is_not_waited_for_and_gets_no_more_samples() {
        let (mut b, _) = started();
        let mut out = Out::new();
        act(&mut b, 0, 0, &mut out);
        act(&mut b, 1, 0, &mut out);
        b.on_presence(Presence::Robot(RobotId(2)), false, &Instant::now, &mut out);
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

    /// A hung robot (token kept, no action) costs `timing.strikes` deadlines
    /// in all, not one a tick; one that acts in between starts again at
    /// zero; once dead it cannot come back, by token or by action.
    #[test]
    fn a_robot_silent_for_strikes_deadlines_in_a_row_is_dead_and_never_rejoins() {
        let mut b = barrier(100);
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), true, &Instant::now, &mut Out::new());
        }
        let limit = b.world().scenario.timing.strikes;
        assert_eq!(limit, 3, "the default");
        let deadline = Duration::from_millis(b.world().scenario.timing.deadline_ms + 1);
        let mut t = Instant::now();
        let mut out = Out::new();
        // Robot 2 misses two, acts once (back to zero), then hangs.
        for tick in 0..2 {
            act(&mut b, 0, tick, &mut out);
            act(&mut b, 1, tick, &mut out);
            t += deadline;
            b.on_timer(t, &mut out);
        }
        assert_eq!(b.world().tick, 2);
        for r in 0..3 {
            act(&mut b, r, 2, &mut out);
        }
        let mut deadlines = 0;
        for tick in 3..20 {
            out.clear();
            act(&mut b, 0, tick, &mut out);
            act(&mut b, 1, tick, &mut out);
            if b.world().tick == tick {
                t += deadline;
                b.on_timer(t, &mut out);
                deadlines += 1;
            }
            assert_eq!(b.world().tick, tick + 1, "tick {tick} went on");
        }
        assert_eq!(deadlines, limit, "three deadlines after it hung, then none");
        assert!(!b.world().slots[2].alive);
        assert_eq!(b.world().own.struck_out, 1);
        assert_eq!(b.world().own.deadline_misses, 2 + limit as u64);
        assert_eq!(b.progress.dead.load(Ordering::Relaxed), 1);
        // It wakes up: its token and its action are refused and counted; nothing waits for it.
        out.clear();
        b.on_presence(Presence::Robot(RobotId(2)), true, &Instant::now, &mut out);
        act(&mut b, 2, 20, &mut out);
        assert_eq!(b.world().own.rejoins_refused, 2);
        act(&mut b, 0, 20, &mut out);
        act(&mut b, 1, 20, &mut out);
        assert_eq!(b.world().tick, 21, "tick 20 did not wait for the dead robot");
        assert!(samples(&out).iter().all(|(r, _)| *r != 2), "no sample for it");
    }

    #[test]
    fn robots_that_never_appear_end_the_handshake_with_their_ids() {
        let mut b = barrier(5);
        let mut out = Out::new();
        b.on_presence(Presence::Robot(RobotId(1)), true, &Instant::now, &mut out);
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
            b.on_act(RobotId(r), &encode(&a), &Instant::now, &mut out);
        }
        assert!(b.done() && samples(&out).is_empty());
        let r = b.take_result().unwrap().unwrap();
        assert_eq!(r.summary.ticks_run, 5);
        assert!(r.summary.complete);
        assert_eq!(r.trees[2].as_deref(), Some("<a>(wait)<e>2"));
    }

    #[test]
    fn the_steady_rate_leaves_out_the_first_tenth_of_the_ticks() {
        let mut b = barrier(20);
        let t0 = Instant::now();
        let mut out = Out::new();
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), true, &|| t0, &mut out);
        }
        for tick in 0..20u64 {
            // A slow first tick (10 s), then ticks that each take longer than
            // the last (tick k ends at 10 + k^2 s): a cut-off at any other
            // tick than the tenth gives another rate.
            let at = t0 + Duration::from_secs(10 + tick * tick);
            for r in 0..N as u16 {
                b.on_act(RobotId(r), &encode(&Action::idle(tick, RobotState::Waiting)), &|| at, &mut out);
            }
        }
        for r in 0..N as u16 {
            b.on_act(RobotId(r), &encode(&Action::idle(20, RobotState::Waiting)), &|| t0, &mut out);
        }
        let s = b.take_result().unwrap().unwrap().summary;
        assert_eq!(s.wall_seconds, 371.0, "tick 19 ended at 10 + 19^2 s");
        assert_eq!(s.ticks_per_second, 20.0 / 371.0);
        // From tick 2 (reached at 11 s) to tick 20 (371 s): 18 ticks in 360 s.
        assert_eq!(s.world.steady_ticks_per_second, 18.0 / 360.0);
        for other in [1u64, 3] {
            let (w, ticks) = (10 + (other - 1) * (other - 1), 20 - other);
            assert_ne!(s.world.steady_ticks_per_second, ticks as f64 / (371 - w) as f64, "cut at tick {other}");
        }
    }

    #[test]
    fn time_is_an_input_and_frames_to_record_are_outputs() {
        let mut s = Scenario::default();
        s.robots.ignorant = (N - 1) as u16;
        s.robots.multi = 1;
        s.ticks = 25;
        s.stop_when_collected = false;
        let opts = ServerOptions {
            run: "t".into(),
            handshake_timeout: Duration::from_secs(60),
            record: Some("never-opened-by-the-barrier.jsonl".into()),
            pool: Default::default(),
            ..Default::default()
        };
        let t0 = Instant::now();
        let mut b = Barrier::new(s, opts, Arc::new(Progress::default()), t0);
        let mut out = Out::new();
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), true, &|| t0, &mut out);
        }
        let mut frames = vec![];
        let mut tick = 0;
        while !b.done() {
            frames.extend(out.iter().filter_map(|o| match o {
                Output::Record { last, .. } => Some((tick, *last)),
                _ => None,
            }));
            assert!(!out.iter().any(|o| matches!(o, Output::Publish(Key::Telemetry, _))), "telemetry is off");
            out.clear();
            for r in 0..N as u16 {
                // The run's clock: one second per tick.
                let at = t0 + Duration::from_secs(tick + 1);
                b.on_act(RobotId(r), &encode(&Action::idle(tick, RobotState::Waiting)), &|| at, &mut out);
            }
            tick += 1;
        }
        // Every 10 ticks (telemetry is off), and the final sample's frame.
        assert_eq!(frames, vec![(0, false), (10, false), (20, false), (25, true)]);
        let r = b.take_result().unwrap().unwrap();
        assert_eq!(r.summary.wall_seconds, 25.0, "wall time is the driver's clock from tick 0 to the last tick");
        assert!(!std::path::Path::new("never-opened-by-the-barrier.jsonl").exists());
    }

    #[test]
    fn a_stop_keeps_what_was_measured_and_marks_it_incomplete() {
        let (mut b, _) = started();
        let mut out = Out::new();
        for r in 0..N as u16 {
            act(&mut b, r, 0, &mut out);
        }
        b.stop("interrupted", Instant::now());
        let r = b.take_result().unwrap().unwrap();
        assert!(!r.summary.complete);
        assert_eq!(r.summary.ticks_run, 1);
        b.stop("again", Instant::now()); // nothing happens once done
        assert!(b.take_result().is_none());
    }

    #[test]
    fn a_run_whose_robots_all_die_runs_out_its_ticks_without_recursing() {
        let mut b = barrier(1_000_000);
        let mut out = Out::new();
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), true, &Instant::now, &mut out);
        }
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), false, &Instant::now, &mut out);
        }
        assert!(b.done(), "every remaining tick completes at once");
        let r = b.take_result().expect("a result").expect("a run");
        assert_eq!(r.summary.ticks_run, 1_000_000);
        assert_eq!(r.summary.dead_robots, vec![0, 1, 2]);
    }

    fn created_at(ticks: u64, t0: Instant) -> Barrier {
        let mut s = Scenario::default();
        s.robots.ignorant = (N - 1) as u16;
        s.robots.multi = 1;
        s.ticks = ticks;
        s.stop_when_collected = false;
        s.validate().unwrap();
        let opts = ServerOptions {
            run: "t".into(),
            handshake_timeout: Duration::from_secs(60),
            record: None,
            pool: Default::default(),
            ..Default::default()
        };
        Barrier::new(s, opts, Arc::new(Progress::default()), t0)
    }

    /// Robots that act at every tick of `ticks`, sending their part when a
    /// sample asks (its state: the robot and tick as text).
    fn act_all(b: &mut Barrier, out: &Out, robots: &[u16]) -> Out {
        let mut next = Out::new();
        for (r, s) in samples(out) {
            if !robots.contains(&r) {
                continue;
            }
            let saved = s.checkpoint.then(|| {
                Box::new(AgentCheckpoint {
                    robot: RobotId(r),
                    tick: s.tick,
                    state: format!("{r}@{}", s.tick).into_bytes(),
                })
            });
            let a = Action { epoch: s.epoch, saved, ..Action::idle(s.tick, RobotState::Waiting) };
            b.on_act(RobotId(r), &encode(&a), &Instant::now, &mut next);
        }
        next
    }

    /// A started run of 30 ticks whose robots may come back once, awaited 5 s.
    fn respawning(every: u64) -> (Barrier, Out, Instant, Vec<u16>) {
        let t0 = Instant::now();
        let mut b = created_at(30, t0);
        b.world.scenario.checkpoint.every = every;
        b.opts.respawn = 1;
        b.opts.respawn_wait = Duration::from_secs(5);
        let mut out = Out::new();
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), true, &Instant::now, &mut out);
        }
        (b, out, t0, (0..N as u16).collect())
    }

    #[test]
    fn a_robot_that_dies_and_comes_back_rolls_the_run_back_to_the_last_checkpoint() {
        let (mut b, mut out, t0, all) = respawning(4);
        while b.world().tick < 9 {
            out = act_all(&mut b, &out, &all);
        }
        assert_eq!(b.last.as_ref().map(|c| c.world.tick()), Some(8), "checkpoints at 4 and 8");
        // Robot 1 dies at tick 9 after the others acted: the world waits for it.
        let others = [0u16, 2];
        let waiting = act_all(&mut b, &out, &others);
        assert!(samples(&waiting).is_empty());
        b.on_presence(Presence::Robot(RobotId(1)), false, &Instant::now, &mut out);
        b.on_timer(t0 + Duration::from_secs(2), &mut out);
        assert!(samples(&out).iter().all(|(_, s)| s.tick == 9), "no tick while it is awaited");
        assert_eq!(b.world().own.deadline_misses, 0);
        // It is back: every robot is told to become its part of tick 8, in epoch 1.
        let mut back = Out::new();
        b.on_presence(Presence::Robot(RobotId(1)), true, &Instant::now, &mut back);
        let s = samples(&back);
        assert_eq!(s.len(), N);
        for (r, x) in &s {
            assert_eq!((x.tick, x.epoch), (8, 1));
            match x.restore.as_deref() {
                Some(Restore::From(p)) => assert_eq!(p.state, format!("{r}@8").into_bytes()),
                other => panic!("robot {r}: {other:?}"),
            }
        }
        // An action of the old epoch is stale: dropped, counted apart.
        b.on_act(RobotId(0), &encode(&Action::idle(8, RobotState::Waiting)), &Instant::now, &mut Out::new());
        assert_eq!(b.world().stale, 1);
        let mut out = back;
        while !b.done() {
            let next = act_all(&mut b, &out, &all);
            out = if samples(&next).is_empty() { break } else { next };
        }
        let r = b.take_result().unwrap().unwrap();
        assert!(r.summary.dead_robots.is_empty());
        assert_eq!((r.summary.recovered.rollbacks, r.summary.recovered.respawned.clone()), (1, vec![1]));
        assert_eq!(r.summary.recovered.ticks_replayed, 1);
    }

    #[test]
    fn a_robot_that_does_not_come_back_in_time_or_past_its_respawns_is_dead() {
        let (mut b, mut out, _, all) = respawning(2000);
        out = act_all(&mut b, &out, &all);
        b.on_presence(Presence::Robot(RobotId(2)), false, &Instant::now, &mut Out::new());
        let mut late = Out::new();
        b.on_timer(Instant::now() + Duration::from_secs(6), &mut late);
        assert_eq!(b.world().dead_robots, vec![2], "not back within respawn_wait");
        // The others' actions of the tick complete it without robot 2.
        let next = act_all(&mut b, &out, &[0, 1]);
        assert!(samples(&next).iter().all(|(r, s)| *r != 2 && s.tick == 2));
        // Robot 0 comes back once (a rollback to tick 0), then dies for good.
        b.on_presence(Presence::Robot(RobotId(0)), false, &Instant::now, &mut Out::new());
        let mut again = Out::new();
        b.on_presence(Presence::Robot(RobotId(0)), true, &Instant::now, &mut again);
        let s = samples(&again);
        assert!(s
            .iter()
            .all(|(_, x)| x.tick == 0 && x.restore.as_deref() == Some(&Restore::Fresh) && x.setup.is_some()));
        assert_eq!(s.iter().map(|(r, _)| *r).collect::<Vec<_>>(), vec![0, 1], "robot 2 stays dead");
        b.on_presence(Presence::Robot(RobotId(0)), false, &Instant::now, &mut Out::new());
        assert_eq!(b.world().dead_robots, vec![2, 0]);
    }

    #[test]
    fn a_handshake_error_names_at_most_ten_missing_robots() {
        let e = RunError::Handshake { missing: (0..12).collect() };
        assert_eq!(e.to_string(), "12 robot(s) never appeared: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]");
        assert_eq!(RunError::Transport("link down".into()).to_string(), "link down");
    }

    /// Exactly at the handshake limit the world still waits; just past it, it gives up.
    #[test]
    fn the_handshake_limit_and_the_deadline_are_strict() {
        let t0 = Instant::now();
        let mut b = created_at(5, t0);
        let mut out = Out::new();
        b.on_timer(t0 + Duration::from_secs(60), &mut out);
        assert!(!b.done(), "at the limit: still waiting");
        b.on_timer(t0 + Duration::from_secs(60) + Duration::from_nanos(1), &mut out);
        assert!(b.done());
        // The tick deadline likewise.
        let mut b = created_at(5, t0);
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), true, &|| t0, &mut out);
        }
        out.clear();
        let deadline = Duration::from_millis(b.world().scenario.timing.deadline_ms);
        b.on_timer(t0 + deadline, &mut out);
        assert!(samples(&out).is_empty(), "at the deadline: still waiting");
        b.on_timer(t0 + deadline + Duration::from_nanos(1), &mut out);
        assert_eq!(samples(&out).len(), N);
    }

    /// Radio counts only while the run runs, and only what the world accepts.
    #[test]
    fn radio_is_taken_only_while_running() {
        use ikt_wire::msg::{Radio, RadioBody};
        let mut b = barrier(5);
        let me = RobotId(1);
        let query =
            encode(&Radio { epoch: 0, tick: 0, sender: me, seq: 0, body: RadioBody::Query { s_q: "<sq><e>".into() } });
        let p = &b.world().phys.robots[1];
        let cell = b.world().grid.cell_of(p.x, p.y);
        let key = Key::Radio { kind: ikt_wire::keys::RadioKind::Query, cell, sender: me };
        assert!(!b.on_radio(key, &query), "before the start");
        let mut out = Out::new();
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), true, &Instant::now, &mut out);
        }
        assert!(!b.on_radio(key, b"garbage"));
        assert!(b.on_radio(key, &query));
        assert_eq!(b.world().own.decode_errors, 1);
    }

    /// Rows as the run goes: each once, in order.
    #[test]
    fn new_rows_are_handed_out_once() {
        let (mut b, _) = started();
        assert_eq!(b.take_new_rows().rows.iter().map(|r| r.tick).collect::<Vec<_>>(), vec![0]);
        assert!(b.take_new_rows().rows.is_empty(), "taken already");
        for tick in 0..=5 {
            let mut out = Out::new();
            for r in 0..N as u16 {
                act(&mut b, r, tick, &mut out);
            }
        }
        assert!(b.done());
        let rows = b.take_new_rows().rows;
        assert_eq!(rows.iter().map(|r| r.tick).collect::<Vec<_>>(), vec![5], "the final row");
        assert_eq!(b.world().rows.len(), 2);
    }

    /// After the final sample robots leave: one that has not sent its final
    /// action is no longer waited for (and not dead); one that has is not
    /// counted twice.
    #[test]
    fn robots_leaving_after_the_final_sample_are_not_dead_nor_counted_twice() {
        let (mut b, _) = started();
        for tick in 0..5 {
            let mut out = Out::new();
            for r in 0..N as u16 {
                act(&mut b, r, tick, &mut out);
            }
        }
        let mut out = Out::new();
        act(&mut b, 0, 5, &mut out);
        b.on_presence(Presence::Robot(RobotId(0)), false, &Instant::now, &mut out);
        b.on_presence(Presence::Robot(RobotId(0)), false, &Instant::now, &mut out);
        assert!(!b.done(), "robots 1 and 2 are still waited for");
        b.on_presence(Presence::Robot(RobotId(1)), false, &Instant::now, &mut out);
        assert!(!b.done(), "robot 2 is still waited for");
        act(&mut b, 2, 5, &mut out);
        assert!(b.done());
        let r = b.take_result().unwrap().unwrap();
        assert!(r.summary.complete && r.summary.dead_robots.is_empty());
    }

    /// A robot whose token goes twice dies once: the tick waits for the others still.
    #[test]
    fn a_death_reported_twice_counts_once() {
        let (mut b, _) = started();
        let mut out = Out::new();
        b.on_presence(Presence::Robot(RobotId(2)), false, &Instant::now, &mut out);
        b.on_presence(Presence::Robot(RobotId(2)), false, &Instant::now, &mut out);
        act(&mut b, 0, 0, &mut out);
        assert!(samples(&out).is_empty(), "robot 1 is still waited for");
        assert_eq!(b.progress.dead.load(Ordering::Relaxed), 1);
        act(&mut b, 1, 0, &mut out);
        assert_eq!(samples(&out).len(), N - 1);
    }

    /// A tree of exactly stringBT's byte limit is taken; one byte more is
    /// refused and counted. An action from a later tick is counted, a late one not.
    #[test]
    fn action_checks_count_exactly_what_they_refuse() {
        let (mut b, _) = started();
        let mut out = Out::new();
        let with_tree = |n: usize| Action { tree: Some("x".repeat(n)), ..Action::idle(0, RobotState::Waiting) };
        let max = ikt_bt::stringbt::MAX_BYTES;
        b.on_act(RobotId(0), &encode(&with_tree(max + 1)), &Instant::now, &mut out);
        assert_eq!(b.world().own.decode_errors, 1);
        b.on_act(RobotId(0), &encode(&with_tree(max)), &Instant::now, &mut out);
        assert_eq!(b.world().own.decode_errors, 1, "at the limit: taken");
        act(&mut b, 1, 3, &mut out);
        assert_eq!(b.world().own.decode_errors, 2, "from the future");
        act(&mut b, 1, 0, &mut out);
        act(&mut b, 2, 0, &mut out);
        assert_eq!(samples(&out).len(), N, "robot 0's action at the limit counted for tick 0");
        act(&mut b, 2, 0, &mut out);
        assert_eq!(b.world().own.decode_errors, 2, "late: dropped, not counted");
    }

    /// The transport's foreign messages reach the summary.
    #[test]
    fn foreign_messages_are_summarised() {
        let (mut b, _) = started();
        b.set_foreign(7);
        b.stop("test", Instant::now());
        assert_eq!(b.take_result().unwrap().unwrap().summary.counters.foreign_messages, 7);
    }

    /// Telemetry every 3 ticks and a recording (every 10 when telemetry is
    /// off, else with it): exactly those frames, the final one in both.
    #[test]
    fn telemetry_and_recording_frames_come_exactly_when_due() {
        let t0 = Instant::now();
        let mut s = Scenario::default();
        s.robots.ignorant = (N - 1) as u16;
        s.robots.multi = 1;
        s.ticks = 7;
        s.telemetry_every = 3;
        s.stop_when_collected = false;
        let opts = ServerOptions {
            run: "t".into(),
            handshake_timeout: Duration::from_secs(60),
            record: Some("never-opened.jsonl".into()),
            pool: Default::default(),
            ..Default::default()
        };
        let mut b = Barrier::new(s, opts, Arc::new(Progress::default()), t0);
        let mut out = Out::new();
        for i in 0..N as u16 {
            b.on_presence(Presence::Robot(RobotId(i)), true, &|| t0, &mut out);
        }
        let (mut published, mut recorded) = (vec![], vec![]);
        let mut tick = 0;
        while !b.done() {
            for o in &out {
                match o {
                    Output::Publish(Key::Telemetry, _) => published.push(tick),
                    Output::Record { .. } => recorded.push(tick),
                    _ => {}
                }
            }
            out.clear();
            for r in 0..N as u16 {
                act(&mut b, r, tick, &mut out);
            }
            tick += 1;
        }
        assert_eq!(published, vec![0, 3, 6, 7]);
        assert_eq!(recorded, vec![0, 3, 6, 7]);
    }

    /// The progress line a world process prints is read back field by field;
    /// anything else (another line, a misspelt field) is not taken for one.
    #[test]
    fn a_progress_line_reads_back_and_nothing_else_does() {
        let p = Progress::default();
        p.tick.store(1234, Ordering::Relaxed);
        p.collected.store(7, Ordering::Relaxed);
        p.targets.store(100, Ordering::Relaxed);
        p.dead.store(1, Ordering::Relaxed);
        p.levels[4].store(39, Ordering::Relaxed);
        let line = p.snapshot().line();
        assert!(line.starts_with("PROGRESS {"), "{line}");
        let back = ProgressLine::parse(&line).unwrap();
        let q = Progress::default();
        q.store(&back);
        assert_eq!(q.snapshot(), p.snapshot());
        assert_eq!(ProgressLine::parse("READY tcp/127.0.0.1:1"), None);
        assert_eq!(ProgressLine::parse(&line.replace("collected", "colected")), None);
        assert_eq!(ProgressLine::parse("PROGRESS 12 3 4 0 1,2,3,4,5"), None, "the old format is not guessed at");
    }
}
