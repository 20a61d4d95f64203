//! The agent as a state machine: messages in, messages out. No I/O here, so
//! the same code runs in its own process over zenoh, as a task beside others,
//! or on the in-memory bus, and gives the same numbers.
//!
//! Per tick (ARCHITECTURE.md, "A tick, step by step"): wait for exactly the radio messages the sample says
//! this robot hears, handle them in (sender, seq) order, tick T_ikt once,
//! publish this tick's radio messages, then the action.

use crate::blackboard::{Blackboard, Held, MAX_RECENT_QUERIES};
use crate::leaves::Ctx;
use crate::modality::{self, OnAnswer};
use crate::report::Tracked;
use crate::trust::{Seen, Trust};
use ikt_bt::knowledge::{self, Buffer, Item, Knowledge};
use ikt_net::payload::{Message, Payload};
use ikt_wire::cells::{Cell, CellGrid};
use ikt_wire::codec::{decode, encode};
use ikt_wire::interned::{hash_of, Interner};
use ikt_wire::keys::{Key, Pattern, RadioKind};
use ikt_wire::model::{Eavesdrop, QueryMode};
use ikt_wire::msg::{
    Action, AgentCheckpoint, AgentSetup, Motion, Radio, RadioBody, Report, Restore, RobotState, SensorSample,
    SetupError, SetupField, MAX_RADIO_PER_TICK, MAX_TICK,
};
use ikt_wire::trust::TrustModel;
use ikt_wire::RobotId;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Angle in (-pi, pi].
pub(crate) fn wrap(a: f64) -> f64 {
    let a = ikt_wire::angle::rem_euclid_tau(a);
    if a > std::f64::consts::PI {
        a - std::f64::consts::TAU
    } else {
        a
    }
}

// What the agent asks its driver to do, in this order: the one driver's
// effects, carried out as they are (no copy). Publish; listen to a radio
// cell (`Pattern::RadioCell`); stop listening to one, or to all radio
// (`Pattern::AllRadio`, held until tick 0's position is known). The order is
// part of the determinism argument: new radio cells are listened to before
// the action of the tick is published (ARCHITECTURE.md, "Moving subscriptions").
pub use ikt_net::driver::Effect;

/// Effects of one event, in order.
pub type Outbox = Vec<Effect>;

/// At most this many radio messages wait in an agent's inbox...
pub const MAX_INBOX: usize = 4096;
/// ...and at most this many bytes of them; what comes beyond is dropped and counted.
pub const MAX_INBOX_BYTES: usize = 4 * 1024 * 1024;

fn radio_bytes(m: &Radio) -> usize {
    16 + match &m.body {
        RadioBody::Query { s_q } => s_q.len(),
        RadioBody::Response { s_q, subtree, .. } => s_q.len() + subtree.len(),
    }
}

/// The sizes of an agent's network-fed queues, against their bounds:
/// `MAX_INBOX`, `MAX_INBOX_BYTES`, `knowledge::MAX_BUFFERED`,
/// `knowledge::MAX_BUFFERED_BYTES`, `blackboard::MAX_RECENT_QUERIES`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Queues {
    /// Radio messages waiting for their tick.
    pub inbox: usize,
    /// Their bytes.
    pub inbox_bytes: usize,
    /// L_buffer's items.
    pub buffer: usize,
    /// L_buffer's bytes.
    pub buffer_bytes: usize,
    /// Queries remembered for `eavesdrop = "both"`.
    pub recent_queries: usize,
    /// Radio messages to send this tick (at most `MAX_RADIO_PER_TICK` are).
    pub outgoing: usize,
}

impl Queues {
    /// Every queue within its bound.
    pub fn within_bounds(&self) -> bool {
        self.inbox <= MAX_INBOX
            && self.inbox_bytes <= MAX_INBOX_BYTES
            && self.buffer <= knowledge::MAX_BUFFERED
            && self.buffer_bytes <= knowledge::MAX_BUFFERED_BYTES
            && self.recent_queries <= MAX_RECENT_QUERIES
    }
}

/// The knowledge a robot starts with under this setup, or why the setup is
/// refused: a field out of bounds, or prior items that are not control
/// knowledge or break a limit (a group's items come over the network too).
pub fn knowledge_for(setup: &AgentSetup) -> Result<Knowledge, SetupError> {
    setup.validate()?;
    let refused = |reason: String| SetupError { field: SetupField::Prior, reason };
    let prior = crate::trees::prior_items(&setup.prior).map_err(|e| refused(format!("a prior item: {e}")))?;
    // The layout is built in and the items were checked; a tree over the
    // stringBT limits (items near every cap) is refused here.
    Knowledge::new(crate::trees::tree_with(&prior, setup.modality), prior)
        .map_err(|e| refused(format!("the tree with these items: {e:?}")))
}

/// The setups alive in this process (see [`shared_setup`]).
static SETUPS: Interner<AgentSetup> = Interner::new();

/// The one copy of this setup that the agents of this process share. Every
/// step reads it in a dozen places; at 10 000 robots, with one copy each,
/// those reads were cache misses, and one shared copy stays in cache.
fn shared_setup(setup: Box<AgentSetup>) -> Arc<AgentSetup> {
    // Its encoding's hash (it holds floats, which have no `Hash`): equal
    // setups encode alike (one that could not be encoded goes under key 0,
    // told apart by equality like any other).
    let key = postcard::to_allocvec(&*setup).map_or(0, |bytes| hash_of(&bytes));
    SETUPS.share(key, setup)
}

/// The per-robot generator: ChaCha8 seeded from (seed, robot id).
pub fn robot_rng(seed: u64, id: RobotId) -> ChaCha8Rng {
    let mut s = [0u8; 32];
    s[..8].copy_from_slice(&seed.to_le_bytes());
    s[8..10].copy_from_slice(&id.0.to_le_bytes());
    s[16..24].copy_from_slice(b"ikt-robo");
    ChaCha8Rng::from_seed(s)
}

/// One robot's controller: blackboard, knowledge, buffer and T_ikt, stepped by samples and radio messages (no I/O).
///
/// `repr(C)` keeps the declared order: what every step reads first and
/// together (at 10 000 robots each line of it is a cache miss a step), the
/// random generator, which a step seldom touches, last.
#[repr(C)]
pub struct Agent {
    /// The setup was refused: the agent does nothing more.
    fault: Option<SetupError>,
    /// The epoch of the run this agent steps in (see `SensorSample::epoch`).
    epoch: u32,
    id: RobotId,
    listening_all: bool,
    finished: bool,
    /// Shared with every agent of this process that has an equal setup (see
    /// [`shared_setup`]); taken out and put back every step (a pointer).
    setup: Option<Arc<AgentSetup>>,
    /// The sample waiting for its radio messages, and since when (set by the
    /// timer). Boxed: most ticks have none, and the agent's state stays smaller.
    pending: Option<Box<(SensorSample, Option<Instant>)>>,
    last_done: Option<u64>,
    inbox: Vec<Radio>,
    /// Where `cells` was computed, and how far from there they stay the
    /// same (`CellGrid::cells_near_with_slack`): a robot within that distance
    /// (one standing, turning, or crossing the middle of a cell) keeps its
    /// cells without recomputing them.
    cells_at: Option<(f64, f64)>,
    cells_slack: f64,
    buffer: Buffer,
    outgoing: Vec<RadioBody>,
    /// The knowledge version whose tree was sent last.
    tree_sent: Option<u64>,
    /// Leaves evaluated in the last tick of the tree.
    leaf_calls: u32,
    kn: Option<Knowledge>,
    bb: Blackboard,
    /// Sent again only when it changed.
    report: Tracked,
    /// Whom it believes (`model.trust`; empty under `none`).
    trust: Trust,
    // Rarely touched by a step from here on.
    inbox_bytes: usize,
    /// The radio cells listened to now (sorted), and whether every radio
    /// message still is (until the first tick).
    cells: Vec<Cell>,
    /// The cells wanted this tick (kept between ticks: no allocation per step).
    want: Vec<Cell>,
    rng: ChaCha8Rng,
}

impl Agent {
    /// A robot that has not yet received its setup (that comes with tick 0).
    pub fn new(id: RobotId) -> Agent {
        Agent {
            id,
            setup: None,
            kn: None,
            buffer: Buffer::default(),
            bb: Blackboard::default(),
            rng: robot_rng(0, id),
            report: Tracked::default(),
            tree_sent: None,
            pending: None,
            inbox: Vec::new(),
            inbox_bytes: 0,
            outgoing: Vec::new(),
            cells: Vec::new(),
            want: Vec::new(),
            cells_at: None,
            cells_slack: 0.0,
            listening_all: true,
            last_done: None,
            finished: false,
            fault: None,
            leaf_calls: 0,
            epoch: 0,
            trust: Trust::default(),
        }
    }

    /// Its id.
    pub fn id(&self) -> RobotId {
        self.id
    }

    /// A sample waits for radio messages it lists (only then has `on_timer` anything to do).
    pub fn waiting_for_radio(&self) -> bool {
        self.pending.is_some()
    }

    /// True once the world's final sample was answered.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// Its counters and known colours so far.
    pub fn report(&self) -> &Report {
        self.report.get()
    }

    /// Why the setup was refused, if it was: the agent then ignores every
    /// message, and its driver ends it (its presence goes, so the world
    /// records it dead).
    pub fn fault(&self) -> Option<&SetupError> {
        self.fault.as_ref()
    }

    /// Leaves evaluated by the last tick of the tree (a held answer's
    /// included): bounded by the tree sizes, whatever the trees hold.
    pub fn leaf_calls(&self) -> u32 {
        self.leaf_calls
    }

    /// How full each network-fed queue is now (each has a bound).
    pub fn queues(&self) -> Queues {
        Queues {
            inbox: self.inbox.len(),
            inbox_bytes: self.inbox_bytes,
            buffer: self.buffer.len(),
            buffer_bytes: self.buffer.bytes(),
            recent_queries: self.bb.recent_queries.len(),
            outgoing: self.outgoing.len(),
        }
    }

    /// Its knowledge (None before the setup).
    pub fn knowledge(&self) -> Option<&Knowledge> {
        self.kn.as_ref()
    }

    /// Its eavesdrop buffer.
    pub fn buffer(&self) -> &Buffer {
        &self.buffer
    }

    /// Its blackboard.
    pub fn blackboard(&self) -> &Blackboard {
        &self.bb
    }

    /// The radio cells listened to now.
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    fn init(&mut self, setup: Box<AgentSetup>) {
        match knowledge_for(&setup) {
            Ok(k) => self.kn = Some(k),
            Err(e) => {
                tracing::error!(robot = %self.id, "refusing the setup of tick 0: {e}");
                self.fault = Some(e);
                return;
            }
        }
        self.rng = robot_rng(setup.seed, self.id);
        self.setup = Some(shared_setup(setup));
    }

    /// A sensor sample arrived on `world/sense/<id>` (any bytes).
    pub fn on_sense(&mut self, payload: &[u8], out: &mut Outbox) {
        self.on_sample(Payload::Bytes(payload), out)
    }

    /// A sensor sample arrived, as bytes or handed over in-process (checked
    /// the same either way).
    pub fn on_sample(&mut self, payload: Payload<'_>, out: &mut Outbox) {
        if self.fault.is_some() {
            return;
        }
        // Read where it lies when handed over in-process (a copy of it and
        // its drop were ~140 instructions a step); copied only to be kept.
        let mut sample: Cow<'_, SensorSample> = match payload {
            Payload::Sample(s) => Cow::Borrowed(s),
            other => match other.sample() {
                Ok(s) => Cow::Owned(s),
                Err(e) => {
                    self.report.add(1, |c| &mut c.decode_errors);
                    tracing::warn!(robot = %self.id, "bad sensor sample: {e}");
                    return;
                }
            },
        };
        if sample.tick > MAX_TICK {
            self.report.add(1, |c| &mut c.decode_errors);
            tracing::warn!(robot = %self.id, "sensor sample for tick {} (at most {MAX_TICK})", sample.tick);
            return;
        }
        if sample.epoch < self.epoch {
            return; // sent before the run rolled back
        }
        if sample.restore.is_some() {
            let mut sample = sample.into_owned();
            if let Some(r) = sample.restore.take().filter(|_| sample.epoch > self.epoch) {
                self.restore(*r, sample, out);
            }
            return;
        }
        if sample.epoch > self.epoch {
            return; // a later epoch begins with its restore, not seen yet
        }
        if sample.setup.is_some() {
            // Once a run: the copy is the sample without its setup.
            if let Some(setup) = sample.to_mut().setup.take() {
                if self.setup.is_none() {
                    self.init(setup);
                }
            }
        }
        if self.setup.is_none() || self.last_done.is_some_and(|d| sample.tick <= d) {
            return; // before the setup, or a tick already answered
        }
        if let Some(old) = &self.pending {
            if old.0.tick >= sample.tick {
                return;
            }
            // The world moved on without us (its deadline passed): drop the old tick.
            self.report.add(1, |c| &mut c.missing_radio);
        }
        if self.pending.is_none() && sample.expect.is_empty() && self.inbox.is_empty() {
            // Nothing to wait for or to sort out: what `try_process` would do
            // at once, without parking the sample in the agent (at 10 000
            // robots, lines of agent state that a step need not touch). An
            // empty inbox has no bytes: only `try_process` empties it.
            self.step(&sample, Vec::new(), out);
            return;
        }
        self.pending = Some(Box::new((sample.into_owned(), None)));
        self.try_process(out, false);
    }

    /// A radio message arrived on `radio/...`. Only what can still matter is
    /// kept: messages of the tick whose radio is handled next or the one after
    /// (others may be a tick ahead), within the inbox bounds. Who is heard is
    /// decided by the sample's `expect` list alone (the world's radio model).
    pub fn on_radio(&mut self, key: Key, payload: &[u8], out: &mut Outbox) {
        let Key::Radio { kind, sender, .. } = key else { return };
        if sender == self.id || self.fault.is_some() {
            return; // our own, delivered back by our own cell subscription
        }
        self.report.add(1, |c| &mut c.radio_delivered);
        let msg: Radio = match decode(payload) {
            Ok(m) => m,
            Err(_) => {
                self.report.add(1, |c| &mut c.decode_errors);
                return;
            }
        };
        let consistent = match &msg.body {
            RadioBody::Query { .. } => kind == RadioKind::Query,
            RadioBody::Response { .. } => kind == RadioKind::Response,
        };
        if !consistent || msg.sender != sender {
            self.report.add(1, |c| &mut c.decode_errors);
            return;
        }
        if msg.epoch < self.epoch {
            return; // sent before the run rolled back: stale, not wrong
        }
        let lo = self.last_done.unwrap_or(0);
        let hi = self.last_done.map_or(0, |d| d + 1);
        if msg.epoch > self.epoch {
            // From a robot already restored while this one waits for its
            // restore sample: kept (within the inbox bounds), sorted out
            // then. Only the next epoch's: a rollback moves one at a time.
            let next = msg.epoch == self.epoch.saturating_add(1);
            if next && self.inbox.len() < MAX_INBOX && self.inbox_bytes + radio_bytes(&msg) <= MAX_INBOX_BYTES {
                self.inbox_bytes += radio_bytes(&msg);
                self.inbox.push(msg);
            } else {
                self.report.add(1, |c| &mut c.radio_dropped);
            }
            return;
        }
        if msg.tick.checked_add(1) == Some(lo) {
            return; // one tick late: a sender this robot did not need to hear
        }
        let bytes = radio_bytes(&msg);
        if msg.tick < lo || msg.tick > hi || msg.seq >= MAX_RADIO_PER_TICK {
            self.report.add(1, |c| &mut c.radio_dropped);
            return;
        }
        // One copy of each (tick, sender, seq): a sender that repeats a
        // message holds no more room than one honest copy.
        if self.inbox.iter().any(|m| (m.epoch, m.tick, m.sender, m.seq) == (msg.epoch, msg.tick, msg.sender, msg.seq)) {
            self.report.add(1, |c| &mut c.radio_duplicates);
            return;
        }
        while self.inbox.len() >= MAX_INBOX || self.inbox_bytes + bytes > MAX_INBOX_BYTES {
            if !self.evict_for(msg.sender, bytes) {
                self.report.add(1, |c| &mut c.radio_dropped);
                return;
            }
        }
        self.inbox_bytes += bytes;
        self.inbox.push(msg);
        self.try_process(out, false);
    }

    /// The inbox is full: make room for a message of `sender` (`bytes` long)
    /// by dropping the newest message of the sender holding the most (by
    /// bytes when the bytes are what is full), if that sender holds more than
    /// `sender` would with it. So no sender can crowd out another: one that
    /// floods only ever displaces its own. False when there is nothing fairer.
    fn evict_for(&mut self, sender: RobotId, bytes: usize) -> bool {
        let by_bytes = self.inbox_bytes + bytes > MAX_INBOX_BYTES;
        let mut held: BTreeMap<RobotId, (usize, usize)> = BTreeMap::new();
        for m in &self.inbox {
            let h = held.entry(m.sender).or_default();
            h.0 += 1;
            h.1 += radio_bytes(m);
        }
        let size = |h: &(usize, usize)| if by_bytes { h.1 } else { h.0 };
        let mine = held.get(&sender).copied().unwrap_or_default();
        let mine_after = if by_bytes { mine.1 + bytes } else { mine.0 + 1 };
        let Some((&top, h)) = held.iter().max_by_key(|(r, h)| (size(h), std::cmp::Reverse(**r))) else {
            return false;
        };
        if top == sender || size(h) <= mine_after {
            return false;
        }
        // Its newest: the last of its messages in the inbox.
        let Some(at) = self.inbox.iter().rposition(|m| m.sender == top) else { return false };
        let gone = self.inbox.remove(at);
        self.inbox_bytes -= radio_bytes(&gone);
        self.report.add(1, |c| &mut c.radio_evicted);
        true
    }

    /// Called periodically by the driver: after `radio_wait_ms`, go on without
    /// the expected messages that did not come (counted as missing).
    pub fn on_timer(&mut self, out: &mut Outbox) {
        let wait = self.setup.as_ref().map_or(1000, |s| s.radio_wait_ms);
        // The clock is read here, not per message: the timer thread is the
        // only one that needs it.
        if let Some(p) = &mut self.pending {
            let since = &mut p.1;
            match since {
                None => *since = Some(Instant::now()),
                Some(t) if t.elapsed() >= Duration::from_millis(wait) => self.try_process(out, true),
                Some(_) => {}
            }
        }
    }

    /// Step the pending sample once every radio message it lists is in (or,
    /// with `force`, with what is there).
    fn try_process(&mut self, out: &mut Outbox, force: bool) {
        let Some(p) = &self.pending else { return };
        let sample = &p.0;
        let Some(heard_tick) = sample.tick.checked_sub(1) else {
            if let Some(p) = self.pending.take() {
                self.step(&p.0, Vec::new(), out);
            }
            return;
        };
        // Not enough messages of that tick yet: nothing to look up.
        let want: usize = sample.expect.iter().map(|e| e.count.min(MAX_RADIO_PER_TICK) as usize).sum();
        if !force && self.inbox.iter().filter(|m| m.tick == heard_tick && m.epoch == self.epoch).count() < want {
            return;
        }
        // Sorted and without duplicates, so (sender, seq) can be looked up.
        // Only this epoch's (a later one's wait in the inbox for its restore).
        self.inbox.sort_by_key(|m| (m.epoch != self.epoch, m.tick, m.sender, m.seq));
        self.inbox.dedup_by_key(|m| (m.epoch, m.tick, m.sender, m.seq));
        let ours = self.inbox.partition_point(|m| m.epoch == self.epoch);
        let has = |inbox: &[Radio], sender, seq| {
            inbox.binary_search_by_key(&(heard_tick, sender, seq), |m| (m.tick, m.sender, m.seq)).is_ok()
        };
        let mut missing = 0u64;
        for e in &sample.expect {
            missing +=
                (0..e.count.min(MAX_RADIO_PER_TICK)).filter(|q| !has(&self.inbox[..ours], e.sender, *q)).count() as u64;
        }
        if missing > 0 && !force {
            return;
        }
        self.report.add(missing, |c| &mut c.missing_radio);
        let Some(p) = self.pending.take() else { return };
        let sample = p.0;
        let mut heard: Vec<Radio> = Vec::new();
        let inbox = std::mem::take(&mut self.inbox);
        self.inbox_bytes = 0;
        for m in inbox {
            if m.tick > heard_tick || m.epoch > self.epoch {
                self.inbox_bytes += radio_bytes(&m);
                self.inbox.push(m);
            } else if m.epoch == self.epoch
                && m.tick == heard_tick
                && sample.expect.iter().any(|e| e.sender == m.sender && m.seq < e.count)
            {
                heard.push(m);
            }
        }
        self.step(&sample, heard, out);
    }

    /// Listen to exactly the cells that the hearing disc (comm range plus the
    /// margin one tick of motion needs) touches: new cells first, then the
    /// ones left behind, so that the agent never listens to less than it needs.
    fn move_subscriptions(&mut self, setup: &AgentSetup, out: &mut Outbox) {
        let p = self.bb.pose;
        if let (Some((x, y)), false) = (self.cells_at, self.listening_all) {
            let (dx, dy) = (p.x - x, p.y - y);
            if (dx == 0.0 && dy == 0.0) || dx * dx + dy * dy < self.cells_slack * self.cells_slack {
                return;
            }
        }
        self.cells_at = Some((p.x, p.y));
        let want = &mut self.want;
        // Listed ascending, so the usual case (the same cells as last tick)
        // is one comparison of two slices and a change is one merge.
        let reach = setup.comm_range + setup.hearing_margin;
        self.cells_slack = CellGrid::new(setup.radio_cell).cells_near_with_slack(p.x, p.y, reach, want);
        if *want != self.cells {
            diff_cells(&self.cells, want, out);
        }
        if self.listening_all {
            out.push(Effect::Unlisten(Pattern::AllRadio));
            self.listening_all = false;
        }
        std::mem::swap(&mut self.cells, &mut self.want);
    }

    fn step(&mut self, s: &SensorSample, heard: Vec<Radio>, out: &mut Outbox) {
        // Before anything of this tick changes the state: what a checkpoint keeps.
        let saved = if s.checkpoint { self.save(s.tick, &heard) } else { None };
        // Taken out for the tick (and put back below) instead of cloned.
        let Some(setup) = self.setup.take() else { return };
        if self.kn.is_none() {
            self.setup = Some(setup);
            return;
        }
        let bb = &mut self.bb;
        let carried = bb.carrying;
        let was_carrying = carried.is_some();
        bb.prev_pose = bb.pose;
        bb.tick = s.tick;
        bb.pose = s.pose;
        bb.target = s.target;
        bb.collision = s.collision;
        bb.zone = s.zone;
        bb.carrying = s.carrying;
        if bb.carrying.is_none() {
            bb.dest = None;
        }
        let placed = bb.placed_last_tick && was_carrying && bb.carrying.is_none();
        if placed {
            // Delivered: wait, then do not look for targets for a while.
            bb.wait_until = s.tick + setup.delivery_wait;
            bb.no_look_until = bb.wait_until + setup.no_look;
        }
        bb.placed_last_tick = false;
        if setup.model.trust.verifies_outcomes() {
            let picked = if carried.is_none() { bb.carrying } else { None };
            let seen = Seen { picked, placed: carried.filter(|_| placed).map(|c| (c, s.zone)) };
            self.judge(&setup, seen);
        }
        let bb = &mut self.bb;
        if bb.query.as_ref().is_some_and(|q| s.tick >= q.until) {
            // Unanswered: give up and leave this target alone for a while.
            bb.query = None;
            bb.no_look_until = bb.no_look_until.max(s.tick + setup.no_look);
        }
        if bb.held.as_ref().is_some_and(|h| h.until.is_some_and(|u| s.tick >= u)) {
            bb.held = None;
        }
        // QRA: an answer serves the target it was asked for only.
        if bb.carrying.is_none()
            && bb.held.as_ref().is_some_and(|h| h.until.is_none() && h.target != bb.target.map(|t| t.id))
        {
            bb.held = None;
        }
        self.buffer.expire(s.tick);
        self.move_subscriptions(&setup, out);

        if !s.finish {
            self.hear(heard, &setup);
            self.tick_tree(&setup);
            self.after_tree(&setup);
        }

        // Radio messages of this tick, then the action that counts them.
        let mut bodies = std::mem::take(&mut self.outgoing);
        bodies.truncate(MAX_RADIO_PER_TICK as usize);
        let radio_sent = bodies.len() as u16;
        let cell = CellGrid::new(setup.radio_cell).cell_of(s.pose.x, s.pose.y);
        for (seq, body) in bodies.into_iter().enumerate() {
            let kind = match &body {
                RadioBody::Query { .. } => RadioKind::Query,
                RadioBody::Response { .. } => RadioKind::Response,
            };
            let m = Radio { epoch: self.epoch, tick: s.tick, sender: self.id, seq: seq as u16, body };
            let bytes = encode(&m);
            self.report.add(1, |c| &mut c.radio_sent);
            self.report.add(bytes.len() as u64, |c| &mut c.radio_bytes);
            out.push(Effect::Publish(Key::Radio { kind, cell, sender: self.id }, bytes.into()));
        }
        let Some(kn) = self.kn.as_ref() else {
            self.setup = Some(setup);
            return;
        };
        self.report.set_known(kn.known_colours());
        self.report.set_buffer(self.buffer.len() as u64, self.buffer.bytes() as u64);
        let bb = &self.bb;
        let state = if bb.query.is_some() {
            RobotState::Querying
        } else if bb.responded || bb.tick < bb.teach_until {
            RobotState::Responding
        } else if bb.eavesdropped {
            RobotState::Eavesdropping
        } else if bb.carrying.is_some() {
            RobotState::Carrying
        } else if bb.waiting() {
            RobotState::Waiting
        } else if bb.avoiding {
            RobotState::Avoiding
        } else {
            RobotState::RandomWalk
        };
        let report = self.report.take_if_changed(s.finish);
        let action = Action {
            tick: s.tick,
            motion: bb.motion.unwrap_or(Motion::Stop),
            pick: bb.pick,
            place: bb.place,
            radio_sent,
            state,
            report: report.map(Box::new),
            // The tree goes with the first action, after every change, and at the end.
            tree: (s.finish || self.tree_sent != Some(kn.version)).then(|| kn.text().to_string()),
            epoch: self.epoch,
            saved: saved.map(|state| Box::new(AgentCheckpoint { robot: self.id, tick: s.tick, state })),
            distrusted: self.trust.take_news(),
        };
        self.tree_sent = Some(kn.version);
        // Handed over as it is; a transport that needs bytes encodes it.
        out.push(Effect::Publish(Key::Act(self.id), Message::Action(Box::new(action))));
        self.last_done = Some(s.tick);
        if s.finish {
            self.finished = true;
        }
        self.setup = Some(setup);
    }

    /// What this tick's sample shows of received knowledge in use: an
    /// update whose outcome failed is taken back (a held QRA answer let go).
    fn judge(&mut self, setup: &AgentSetup, seen: Seen) {
        for s_q in self.trust.observe(&setup.model, self.bb.tick, seen) {
            let forgot = self.kn.as_mut().is_some_and(|k| k.forget(&s_q));
            let held = self.bb.held.as_ref().is_some_and(|h| h.item.s_q == s_q);
            if held {
                self.bb.held = None;
            }
            if forgot || held {
                self.report.add(1, |c| &mut c.reverted_updates);
            }
        }
    }

    /// This agent's state as it begins tick `tick`, with the radio it heard
    /// for it; None when it passes `MAX_AGENT_STATE`.
    fn save(&self, tick: u64, heard: &[Radio]) -> Option<Vec<u8>> {
        let (setup, kn) = (self.setup.as_deref()?, self.kn.as_ref()?);
        crate::checkpoint::SavedRef {
            format: crate::checkpoint::FORMAT,
            id: self.id,
            tick,
            setup,
            last_done: self.last_done,
            tree_sent: self.tree_sent,
            leaf_calls: self.leaf_calls,
            report: self.report.get(),
            report_changed: self.report.changed(),
            knowledge: kn.save(),
            buffer: &self.buffer,
            bb: &self.bb,
            rng: &self.rng,
            trust: &self.trust,
            heard,
        }
        .encode()
    }

    /// The run rolled back (or resumed) to `sample.tick` in a new epoch:
    /// become the saved state (or a robot at its start) and step that tick
    /// again. What this agent listens to stays as it is: the step moves its
    /// subscriptions from there. A state that does not hold is a fault, named.
    fn restore(&mut self, r: Restore, mut sample: SensorSample, out: &mut Outbox) {
        // Radio of older epochs is stale; a later epoch's waits as before.
        self.epoch = sample.epoch;
        let epoch = self.epoch;
        self.inbox.retain(|m| m.epoch >= epoch);
        self.inbox_bytes = self.inbox.iter().map(radio_bytes).sum();
        self.pending = None;
        self.outgoing.clear();
        self.finished = false;
        match r {
            Restore::Fresh => {
                let Some(setup) = sample.setup.take() else {
                    self.fault =
                        Some(SetupError { field: SetupField::Restore, reason: "a fresh start without a setup".into() });
                    return;
                };
                self.kn = None;
                self.setup = None;
                self.buffer = Buffer::default();
                self.bb = Blackboard::default();
                self.report = Tracked::default();
                self.trust = Trust::default();
                self.tree_sent = None;
                self.last_done = None;
                self.leaf_calls = 0;
                self.init(setup);
                if self.fault.is_some() {
                    return;
                }
                self.pending = Some(Box::new((sample, None)));
                self.try_process(out, false);
            }
            Restore::From(cp) => {
                let saved = if cp.robot == self.id && cp.tick == sample.tick {
                    crate::checkpoint::decode(&cp.state, self.id, sample.tick)
                } else {
                    Err(crate::checkpoint::Refused::NotOurs { id: cp.robot, tick: cp.tick })
                };
                let s = match saved {
                    Ok(s) => s,
                    Err(e) => return self.refuse_restore(e, sample.tick),
                };
                let kn = match Knowledge::restore(s.knowledge) {
                    Ok(k) => k,
                    Err(e) => {
                        return self
                            .refuse_restore(crate::checkpoint::Refused::Bound(format!("its tree: {e}")), sample.tick)
                    }
                };
                self.setup = Some(shared_setup(Box::new(s.setup)));
                self.kn = Some(kn);
                self.last_done = s.last_done;
                self.tree_sent = s.tree_sent;
                self.leaf_calls = s.leaf_calls;
                self.report = Tracked::restored(s.report, s.report_changed);
                self.buffer = s.buffer;
                self.bb = s.bb;
                self.rng = s.rng;
                self.trust = s.trust;
                // What it heard for this tick, as it heard it (this epoch's now).
                let heard = s.heard.into_iter().map(|m| Radio { epoch, ..m }).collect();
                self.step(&sample, heard, out);
            }
        }
    }

    /// A restore that does not hold: the agent does nothing more, and says why.
    fn refuse_restore(&mut self, e: crate::checkpoint::Refused, tick: u64) {
        tracing::error!(robot = %self.id, "refusing the restore of tick {tick}: {e}");
        self.fault = Some(SetupError { field: SetupField::Restore, reason: e.to_string() });
    }

    /// Sort what was heard into the blackboard: queries, the answer to our
    /// query (the lowest sender id wins), and responses to others.
    fn hear(&mut self, heard: Vec<Radio>, setup: &AgentSetup) {
        let model = &setup.model;
        let bb = &mut self.bb;
        bb.heard_queries.clear();
        bb.answer = None;
        bb.answer_from = None;
        bb.overheard.clear();
        let tick = bb.tick;
        // Queries first, so that `eavesdrop = "both"` does not depend on order.
        let mut responses = Vec::new();
        for m in heard {
            self.report.add(1, |c| &mut c.radio_heard);
            match m.body {
                RadioBody::Query { s_q } => match knowledge::parse_s_q(&s_q) {
                    Ok(q) => {
                        if model.eavesdrop == Eavesdrop::Both {
                            bb.recent_queries.retain(|(who, old, _)| !(*who == m.sender && *old == q));
                            bb.recent_queries.push((m.sender, q.clone(), tick));
                        }
                        bb.heard_queries.push((m.sender, q));
                    }
                    Err(_) => self.report.add(1, |c| &mut c.rejected_knowledge),
                },
                RadioBody::Response { querier, s_q, subtree } => {
                    responses.push((m.sender, m.tick, querier, s_q, subtree))
                }
            }
        }
        if model.eavesdrop == Eavesdrop::Both {
            // A query matters while it can be answered: `query_wait` ticks.
            bb.recent_queries.retain(|(_, _, t)| t + setup.query_wait + 2 > tick);
            let excess = bb.recent_queries.len().saturating_sub(MAX_RECENT_QUERIES);
            bb.recent_queries.drain(..excess);
        }
        // `responders = "first"`: did a lower-id robot answer what we answered last tick?
        let mut beaten = Vec::new();
        let mut items = Vec::with_capacity(responses.len());
        for (sender, _, querier, s_q, subtree) in responses {
            match Item::from_wire(&s_q, &subtree) {
                Ok(i) => {
                    self.trust.heard(model, sender, &i, tick);
                    items.push((sender, querier, i));
                }
                Err(e) => {
                    self.report.add(1, |c| &mut c.rejected_knowledge);
                    tracing::debug!(robot = %self.id, from = %sender, "rejected knowledge: {e}");
                }
            }
        }
        for (sender, querier, item) in items {
            if sender < self.id {
                beaten.push((querier, item.s_q.clone()));
            }
            let mine = querier == self.id && bb.query.as_ref().is_some_and(|q| q.s_q == item.s_q);
            if (mine || querier != self.id) && !self.trust.accepts(model, sender, &item) {
                self.report.add(1, |c| &mut c.answers_disbelieved);
                continue;
            }
            if mine {
                let target = bb.query.as_ref().and_then(|q| q.target);
                bb.query = None;
                self.report.add(1, |c| &mut c.effective_queries);
                match modality::on_answer(setup.modality) {
                    OnAnswer::Hold => {
                        let until = (setup.qra_memory > 0).then(|| tick + setup.qra_memory);
                        self.trust.learned(model, Some(sender), &item);
                        bb.held = Some(Box::new(Held::new(item, until, target)));
                    }
                    OnAnswer::Merge => {
                        bb.answer = Some(Box::new(item));
                        bb.answer_from = Some(sender);
                    }
                }
            } else if querier != self.id {
                let heard_query = model.eavesdrop == Eavesdrop::Responder
                    || bb.recent_queries.iter().any(|(who, q, _)| *who == querier && *q == item.s_q);
                if heard_query {
                    bb.overheard.push((sender, item));
                }
            }
        }
        if model.trust == TrustModel::Reputation && bb.overheard.len() > 1 {
            // Of several answers for one s_q, the best-reputed sender's; of
            // equals the last, as the buffer keeps it without trust.
            let trust = &self.trust;
            let mut kept: Vec<(RobotId, Item)> = Vec::new();
            for (from, item) in std::mem::take(&mut bb.overheard) {
                match kept.iter_mut().find(|(_, k)| k.s_q == item.s_q) {
                    Some(k) if trust.reputation(from) >= trust.reputation(k.0) => *k = (from, item),
                    Some(_) => {}
                    None => kept.push((from, item)),
                }
            }
            bb.overheard = kept;
        }
        if let Some(p) = bb.provisional.take() {
            let released = p.tick + 1 == tick && p.answered.iter().all(|a| beaten.contains(a));
            if released {
                // Our answers were not the ones taken: no pause for them.
                (bb.wait_until, bb.teach_until, bb.no_look_until) = p.before;
            }
        }
    }

    /// Model choices that act after the tree: repeat an open query, drop a
    /// query whose answer arrived by other means.
    fn after_tree(&mut self, setup: &AgentSetup) {
        let model = &setup.model;
        let Some(q) = &self.bb.query else { return };
        if model.cancel_on_learn {
            let learned = self.kn.as_ref().is_some_and(|k| k.knows(&q.s_q))
                || (modality::buffer_settles_query(setup.modality) && self.buffer.has(&q.s_q));
            if learned {
                self.bb.query = None;
                return;
            }
        }
        if model.query == QueryMode::Open && q.sent < self.bb.tick {
            self.outgoing.push(RadioBody::Query { s_q: knowledge::s_q_text(&q.s_q) });
            self.report.add(1, |c| &mut c.queries_repeated);
        }
    }

    fn tick_tree(&mut self, setup: &AgentSetup) {
        self.bb.clear_outputs();
        let Some(kn) = self.kn.as_mut() else { return };
        let tree = kn.take_compiled();
        let mut ctx = Ctx {
            setup,
            bb: &mut self.bb,
            kn,
            buffer: &mut self.buffer,
            rng: &mut self.rng,
            report: &mut self.report,
            outgoing: &mut self.outgoing,
            trust: &mut self.trust,
            id: self.id,
            calls: 0,
        };
        tree.tick(&mut ctx);
        self.leaf_calls = ctx.calls;
        if let Some(kn) = self.kn.as_mut() {
            kn.put_compiled(tree);
            kn.refresh();
        }
        if !self.bb.avoiding {
            self.bb.avoid = None;
        }
    }
}

/// `Listen` for each cell of `new` not in `old`, then `Unlisten` for each of
/// `old` not in `new`; both lists strictly ascending.
fn diff_cells(old: &[Cell], new: &[Cell], out: &mut Outbox) {
    out.extend(not_in(new, old).map(|c| Effect::Listen(Pattern::RadioCell(c))));
    out.extend(not_in(old, new).map(|c| Effect::Unlisten(Pattern::RadioCell(c))));
}

/// The cells of `xs` not in `ys`, both strictly ascending: one merge.
fn not_in<'a>(xs: &'a [Cell], ys: &'a [Cell]) -> impl Iterator<Item = Cell> + 'a {
    let mut j = 0;
    xs.iter().copied().filter(move |x| {
        while ys.get(j).is_some_and(|y| y < x) {
            j += 1;
        }
        ys.get(j) != Some(x)
    })
}

impl std::fmt::Debug for Agent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Agent").field("id", &self.id).field("report", &self.report).finish()
    }
}

/// The agent without any transport: samples and radio messages in, effects out.
#[cfg(test)]
mod tests {
    use super::*;
    use crate::blackboard::Held;
    use ikt_bt::knowledge::s_q_for;
    use ikt_wire::model::{Model, Responders};
    use ikt_wire::msg::{Expect, Pose, SeenTarget, COLLISION_SENSORS, MAX_AGENT_STATE};
    use ikt_wire::msg::{Prior, MAX_PRIOR_BYTES, MAX_PRIOR_ITEMS};
    use ikt_wire::Modality;
    use ikt_wire::{Colour, RobotType};

    fn setup(robot_type: RobotType, modality: Modality, model: Model) -> AgentSetup {
        AgentSetup { model, ..crate::fixtures::setup(robot_type, modality, 10) }
    }

    const RED: SeenTarget = SeenTarget { id: 7, colour: Colour::Red, x: 1000.0, y: 1000.0 };

    /// A robot under test and the radio traffic it produced.
    struct Bench {
        agent: Agent,
        setup: Option<AgentSetup>,
        tick: u64,
        /// Messages for the next tick: (sender, bodies).
        pending: Vec<(RobotId, Vec<RadioBody>)>,
        /// The epoch samples and radio carry; the next sample's checkpoint flag and restore.
        epoch: u32,
        checkpoint: bool,
        restore: Option<Restore>,
    }

    #[derive(Default)]
    struct Out {
        radio: Vec<RadioBody>,
        action: Option<Action>,
    }

    impl Bench {
        fn new(id: u16, s: AgentSetup) -> Bench {
            Bench {
                agent: Agent::new(RobotId(id)),
                setup: Some(s),
                tick: 0,
                pending: vec![],
                epoch: 0,
                checkpoint: false,
                restore: None,
            }
        }

        /// Radio from `sender`, heard by the robot with the next sample.
        fn hear(&mut self, sender: u16, body: RadioBody) {
            match self.pending.iter_mut().find(|(s, _)| s.0 == sender) {
                Some((_, v)) => v.push(body),
                None => self.pending.push((RobotId(sender), vec![body])),
            }
        }

        fn step(&mut self, target: Option<SeenTarget>) -> Out {
            let mut out = Outbox::new();
            let pending = std::mem::take(&mut self.pending);
            for (sender, bodies) in &pending {
                for (seq, body) in bodies.iter().enumerate() {
                    let m = Radio {
                        epoch: self.epoch,
                        tick: self.tick.wrapping_sub(1),
                        sender: *sender,
                        seq: seq as u16,
                        body: body.clone(),
                    };
                    let kind = match body {
                        RadioBody::Query { .. } => RadioKind::Query,
                        RadioBody::Response { .. } => RadioKind::Response,
                    };
                    let key = Key::Radio { kind, cell: Cell { x: 5, y: 5 }, sender: *sender };
                    self.agent.on_radio(key, &encode(&m), &mut out);
                }
            }
            let sample = SensorSample {
                tick: self.tick,
                pose: Pose { x: 1000.0, y: 1000.0, heading: 0.0 },
                target,
                collision: [f32::INFINITY; COLLISION_SENSORS],
                zone: None,
                carrying: None,
                expect: pending.iter().map(|(s, b)| Expect { sender: *s, count: b.len() as u16 }).collect(),
                setup: self.setup.take().map(Box::new),
                finish: false,
                epoch: self.epoch,
                checkpoint: std::mem::take(&mut self.checkpoint),
                restore: self.restore.take().map(Box::new),
            };
            self.agent.on_sense(&encode(&sample), &mut out);
            self.tick += 1;
            let mut o = Out::default();
            for e in out {
                if let Effect::Publish(k, m) = e {
                    match k {
                        Key::Radio { .. } => o.radio.push(m.payload().radio().expect("own radio").body),
                        Key::Act(_) => o.action = Some(m.payload().action().expect("own action")),
                        _ => {}
                    }
                }
            }
            assert!(o.action.is_some(), "an action every tick");
            o
        }
    }

    fn red_s_q() -> String {
        knowledge::s_q_text(&s_q_for(Colour::Red))
    }

    /// What a robot does at tick `t` of a scripted run: a red target in view
    /// now and then (queries, answers, merges), walking otherwise (its RNG).
    fn script(b: &mut Bench, t: u64) -> Out {
        if t % 7 == 3 {
            b.hear(2, red_answer(5));
            b.hear(4, RadioBody::Query { s_q: red_s_q() });
        }
        if t == 12 {
            b.hear(6, red_answer(b.agent.id().0));
        }
        b.step((t % 5 == 1).then_some(RED))
    }

    #[test]
    fn robots_with_equal_setups_share_one_and_a_different_one_is_its_own() {
        let s = setup(RobotType::Ignorant, Modality::Eu, Model::default());
        let other = AgentSetup { conduct: ikt_wire::trust::Conduct::Liar, ..s.clone() };
        let (mut a, mut b, mut c) = (Bench::new(1, s.clone()), Bench::new(2, s), Bench::new(3, other));
        for bench in [&mut a, &mut b, &mut c] {
            bench.step(None);
        }
        let held = |b: &Bench| b.agent.setup.clone().expect("a setup after tick 0");
        assert!(Arc::ptr_eq(&held(&a), &held(&b)), "equal setups are one copy");
        assert!(!Arc::ptr_eq(&held(&a), &held(&c)));
        assert_eq!(held(&c).conduct, ikt_wire::trust::Conduct::Liar);
        // Stepping on, each keeps its own generator (seeded by its id): shared setup, own runs.
        let (oa, ob) = (a.step(None), b.step(None));
        assert_ne!(oa.action.map(|x| x.motion), ob.action.map(|x| x.motion));
    }

    #[test]
    fn a_robot_restored_from_its_part_of_a_checkpoint_steps_as_the_original() {
        // Under corroboration too: what the trust model remembers is kept.
        let corroborate = Model { trust: ikt_wire::trust::TrustModel::Corroborate, ..Model::default() };
        for (modality, model) in
            Modality::ALL.into_iter().map(|m| (m, Model::default())).chain([(Modality::Eu, corroborate)])
        {
            let s = setup(RobotType::Ignorant, modality, model);
            let mut a = Bench::new(5, s.clone());
            let mut saved = None;
            let mut original = Vec::new();
            for t in 0..300 {
                a.checkpoint = t == 10;
                let o = script(&mut a, t);
                if t == 10 {
                    saved = o.action.as_ref().and_then(|x| x.saved.clone());
                }
                original.push(o);
            }
            let saved = saved.expect("a part with the checkpoint's action");
            assert!(saved.state.len() < MAX_AGENT_STATE);
            // A new process: it becomes the saved state at tick 10 of epoch 1,
            // hears what the original heard after it, and does what it did.
            let mut b = Bench::new(5, s.clone());
            b.setup = None;
            b.epoch = 1;
            b.tick = 10;
            b.restore = Some(Restore::From(*saved.clone()));
            for t in 10..300 {
                // Tick 10's radio (an answer, a query) is in the part, not sent again.
                let o = if t == 10 { b.step(None) } else { script(&mut b, t) };
                let (want, got) = (&original[t as usize], &o);
                let norm = |x: &Action| Action { epoch: 0, saved: None, ..x.clone() };
                assert_eq!(
                    want.action.as_ref().map(norm),
                    got.action.as_ref().map(norm),
                    "{modality:?} tick {t}: the restored robot acts otherwise"
                );
                assert_eq!(want.radio, got.radio, "{modality:?} tick {t}: the restored robot says otherwise");
                assert!(got.action.as_ref().is_some_and(|x| x.epoch == 1));
            }
            assert_eq!(a.agent.report(), b.agent.report(), "{modality:?}: counters");
            // A part that is not this robot's, or damaged, is refused by name.
            for (bad, why) in [
                (AgentCheckpoint { robot: RobotId(4), ..*saved.clone() }, "robot 4"),
                (AgentCheckpoint { tick: 8, ..*saved.clone() }, "tick 8"),
                (AgentCheckpoint { state: vec![9; 40], ..*saved.clone() }, "format 9"),
                (AgentCheckpoint { state: saved.state[..saved.state.len() / 2].to_vec(), ..*saved.clone() }, "decode"),
            ] {
                let mut c = Bench::new(5, s.clone());
                c.setup = None;
                c.epoch = 1;
                c.restore = Some(Restore::From(bad));
                let mut out = Outbox::new();
                let sample = SensorSample {
                    epoch: 1,
                    restore: c.restore.take().map(Box::new),
                    ..crate::fixtures::sample(10, 1000.0, 1000.0, None)
                };
                c.agent.on_sense(&encode(&sample), &mut out);
                let f = c.agent.fault().expect("refused");
                assert_eq!(f.field, SetupField::Restore);
                assert!(f.reason.contains(why), "{why}: {}", f.reason);
            }
        }
    }

    fn red_answer(querier: u16) -> RadioBody {
        let i = Item::for_colour(Colour::Red);
        RadioBody::Response { querier: RobotId(querier), s_q: i.s_q_text(), subtree: i.t_ka_text() }
    }

    fn queries(o: &Out) -> usize {
        o.radio.iter().filter(|b| matches!(b, RadioBody::Query { .. })).count()
    }

    #[test]
    fn a_query_once_is_sent_once_an_open_one_every_tick_it_waits() {
        for (mode, want) in [(QueryMode::Once, 1), (QueryMode::Open, 10)] {
            let model = Model { query: mode, ..Model::default() };
            let mut b = Bench::new(3, setup(RobotType::Ignorant, Modality::Qru, model));
            b.step(None);
            let sent: usize = (0..10).map(|_| queries(&b.step(Some(RED)))).sum();
            assert_eq!(sent, want, "{mode:?}");
            assert_eq!(b.agent.report().counters.queries, 1, "repeats are not new queries");
            assert_eq!(b.agent.report().counters.queries_repeated as usize, want - 1, "{mode:?}");
            assert!(b.agent.blackboard().query.is_some());
        }
    }

    #[test]
    fn a_liar_answers_wrongly_a_spammer_answers_anything_a_silent_robot_nothing() {
        use ikt_wire::trust::Conduct;
        let answers = |robot_type, conduct| {
            let mut b = Bench::new(5, AgentSetup { conduct, ..setup(robot_type, Modality::Qru, Model::default()) });
            b.step(None);
            b.hear(9, RadioBody::Query { s_q: red_s_q() });
            let o = b.step(None);
            o.radio
                .into_iter()
                .filter_map(|r| match r {
                    RadioBody::Response { s_q, subtree, .. } => Item::from_wire(&s_q, &subtree).ok(),
                    _ => None,
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(answers(RobotType::Multi, Conduct::Honest), vec![Item::for_colour(Colour::Red)]);
        let lie = answers(RobotType::Multi, Conduct::Liar);
        assert!(lie.len() == 1 && lie[0].misdirects() && lie[0].colour() == Some(Colour::Red), "{lie:?}");
        assert!(answers(RobotType::Ignorant, Conduct::Liar).is_empty(), "a liar answers only what it knows");
        let spam = answers(RobotType::Ignorant, Conduct::Spammer);
        assert!(spam.len() == 1 && spam[0].misdirects(), "a spammer answers what it does not know");
        assert!(answers(RobotType::Multi, Conduct::Silent).is_empty());
    }

    #[test]
    fn outcome_trust_takes_back_what_a_liar_taught_and_asks_again() {
        use ikt_wire::trust::{Conduct, TrustModel};
        let model = Model { trust: TrustModel::Outcome, ..Model::default() };
        let mut b = Bench::new(3, setup(RobotType::Ignorant, Modality::Qru, model));
        b.step(None);
        b.step(Some(RED)); // asks
        let s_q = knowledge::s_q_text(&s_q_for(Colour::Red));
        let lie = crate::trust::wrong_subtree(1, RobotId(8), &s_q_for(Colour::Red));
        b.hear(8, RadioBody::Response { querier: RobotId(3), s_q, subtree: lie });
        b.step(None);
        assert!(b.agent.knowledge().is_some_and(|k| k.knows(&s_q_for(Colour::Red))));
        assert_eq!(b.agent.report().counters.wrong_updates, 1);
        let _ = Conduct::Liar;
        // It picks a red target up, and puts it down in the green zone.
        let mut out = Outbox::new();
        let sample = |tick, carrying, zone| {
            encode(&SensorSample { carrying, zone, ..crate::fixtures::sample(tick, 1000.0, 1000.0, None) })
        };
        b.agent.on_sense(&sample(3, Some(Colour::Red), None), &mut out);
        b.agent.bb.placed_last_tick = true;
        b.agent.on_sense(&sample(4, None, Some(Colour::Green)), &mut out);
        assert!(!b.agent.knowledge().is_some_and(|k| k.knows(&s_q_for(Colour::Red))), "taken back");
        assert_eq!(b.agent.report().counters.reverted_updates, 1);
        assert_eq!(b.agent.trust.distrusted(), &[(RobotId(8), 4)]);
        let news: Vec<RobotId> = out
            .iter()
            .filter_map(|e| match e {
                Effect::Publish(Key::Act(_), m) => m.payload().action().ok(),
                _ => None,
            })
            .flat_map(|a| a.distrusted.map(|d| d.into_vec()).unwrap_or_default())
            .collect();
        assert_eq!(news, vec![RobotId(8)], "the world is told once");
    }

    #[test]
    fn only_the_taken_answer_keeps_its_pause_with_responders_first() {
        for (responders, still_waiting) in [(Responders::All, true), (Responders::First, false)] {
            let model = Model { responders, ..Model::default() };
            let mut b = Bench::new(5, setup(RobotType::Multi, Modality::Qru, model));
            b.step(None);
            b.hear(9, RadioBody::Query { s_q: red_s_q() });
            let o = b.step(None);
            assert!(matches!(o.radio[..], [RadioBody::Response { .. }]), "robot 5 answers robot 9");
            assert!(b.agent.blackboard().waiting());
            // Robot 2 answered robot 9 too, and robot 9 takes the lowest id.
            b.hear(2, red_answer(9));
            b.step(None);
            assert_eq!(b.agent.blackboard().waiting(), still_waiting, "{responders:?}");
        }
    }

    #[test]
    fn a_higher_id_answer_does_not_lift_the_pause() {
        let model = Model { responders: Responders::First, ..Model::default() };
        let mut b = Bench::new(5, setup(RobotType::Multi, Modality::Qru, model));
        b.step(None);
        b.hear(9, RadioBody::Query { s_q: red_s_q() });
        b.step(None);
        b.hear(8, red_answer(9));
        b.step(None);
        assert!(b.agent.blackboard().waiting(), "robot 5's answer is the one taken");
    }

    #[test]
    fn eavesdropping_both_needs_the_query_heard_too() {
        for (eavesdrop, heard_query, learns) in
            [(Eavesdrop::Responder, false, true), (Eavesdrop::Both, false, false), (Eavesdrop::Both, true, true)]
        {
            let model = Model { eavesdrop, ..Model::default() };
            let mut b = Bench::new(5, setup(RobotType::Ignorant, Modality::Eu, model));
            b.step(None);
            if heard_query {
                b.hear(9, RadioBody::Query { s_q: red_s_q() });
            }
            b.step(None);
            b.hear(2, red_answer(9));
            b.step(None);
            b.step(None);
            let knows = b.agent.knowledge().is_some_and(|k| k.knows(&s_q_for(Colour::Red)));
            assert_eq!(knows, learns, "{eavesdrop:?}, query heard: {heard_query}");
        }
    }

    #[test]
    fn a_query_is_cancelled_when_its_answer_is_learned_otherwise() {
        for cancel in [false, true] {
            let model = Model { cancel_on_learn: cancel, ..Model::default() };
            let mut b = Bench::new(3, setup(RobotType::Ignorant, Modality::Eu, model));
            b.step(None);
            b.step(Some(RED));
            assert!(b.agent.blackboard().query.is_some());
            // Someone else's answer about red is overheard and merged (EU).
            b.hear(2, red_answer(8));
            b.step(Some(RED));
            b.step(Some(RED));
            assert!(b.agent.knowledge().is_some_and(|k| k.knows(&s_q_for(Colour::Red))));
            assert_eq!(b.agent.blackboard().query.is_none(), cancel, "cancel_on_learn={cancel}");
        }
    }

    #[test]
    fn qra_forgets_the_answer_with_its_target() {
        let mut b = Bench::new(3, setup(RobotType::Ignorant, Modality::Qra, Model::default()));
        b.step(None);
        b.step(Some(RED));
        b.hear(0, red_answer(3));
        // The answer arrives as the target is gone (another robot took it).
        b.step(None);
        assert!(b.agent.blackboard().held.is_some(), "held on arrival");
        b.step(None);
        assert!(b.agent.blackboard().held.is_none(), "forgotten with its target");
    }

    /// Subtrees a hostile answerer may send: each names a leaf outside the
    /// control task (the first one calls the held answer from inside it).
    const HOSTILE_SUBTREES: [&str; 8] = [
        "<sq><a>(use_answer)<a>(pick)<a>(dest_red)<e>",
        "<sl><sq><c>(answer_held)<a>(use_answer)<e><a>(pick)<e>",
        "<sq><a>(pick)<a>(dest_red)<a>(respond)<e>",
        "<sq><a>(query)<e>",
        "<sq><a>(update)<a>(eavesdrop_update)<e>",
        "<sq><a>(buffer_update)<a>(eavesdrop)<e>",
        "<sq><c>(query_heard)<a>(pick)<e>",
        "<st:T_NK><sl><a>(pick)<e><e>",
    ];

    #[test]
    fn a_self_calling_or_modality_answer_is_refused_in_every_modality() {
        for m in Modality::ALL {
            for subtree in HOSTILE_SUBTREES {
                let mut b = Bench::new(3, setup(RobotType::Ignorant, m, Model::default()));
                b.step(None);
                b.step(Some(RED));
                assert!(b.agent.blackboard().query.is_some(), "{m}: asked for red");
                // The answer to our own query, and the same overheard by us
                // for robot 8 (eavesdropping): both refused, both counted.
                let body = |querier| RadioBody::Response {
                    querier: RobotId(querier),
                    s_q: red_s_q(),
                    subtree: subtree.into(),
                };
                b.hear(0, body(3));
                b.hear(1, body(8));
                for _ in 0..5 {
                    b.step(Some(RED));
                }
                let r = b.agent.report().counters;
                assert_eq!(r.rejected_knowledge, 2, "{m} {subtree}");
                assert_eq!(r.effective_queries, 0, "{m} {subtree}: a refused answer answers nothing");
                assert!(b.agent.blackboard().held.is_none(), "{m} {subtree}");
                assert!(!b.agent.knowledge().is_some_and(|k| k.knows(&s_q_for(Colour::Red))), "{m} {subtree}");
                assert_eq!(b.agent.buffer().len(), 0, "{m} {subtree}");
            }
        }
    }

    #[test]
    fn a_query_for_a_modality_condition_is_refused() {
        let mut b = Bench::new(5, setup(RobotType::Multi, Modality::Qru, Model::default()));
        b.step(None);
        b.hear(9, RadioBody::Query { s_q: "<sq><c>(answer_held)<e>".into() });
        let o = b.step(None);
        assert!(o.radio.is_empty(), "nothing answered");
        assert_eq!(b.agent.report().counters.rejected_knowledge, 1);
    }

    #[test]
    fn a_held_answer_that_calls_itself_is_ticked_with_control_leaves_only() {
        // Past the wire check (as if a future code path built one): ticking
        // it still cannot recurse, by the leaves it is ticked with.
        let mut b = Bench::new(3, setup(RobotType::Ignorant, Modality::Qra, Model::default()));
        b.step(None);
        let t_ka = ikt_bt::stringbt::parse(HOSTILE_SUBTREES[0]).expect("parses");
        // No s_q: the held tree reaches its own `use_answer` at once.
        let item = Item { s_q: vec![], t_ka };
        b.agent.bb.held = Some(Box::new(Held::new(item, Some(1_000), Some(RED.id))));
        for _ in 0..3 {
            b.step(Some(RED));
            assert!(b.agent.leaf_calls() < 200, "{} leaves in one tick", b.agent.leaf_calls());
        }
        assert!(b.agent.blackboard().held.is_some(), "use_answer failed inside, so it was not used up");
    }

    /// Drive one sample with this setup through a fresh agent.
    fn with_setup(s: AgentSetup) -> (Agent, Outbox) {
        let mut a = Agent::new(RobotId(1));
        let sample = SensorSample { target: Some(RED), ..crate::fixtures::sample(0, 1000.0, 1000.0, Some(s)) };
        let mut out = Outbox::new();
        a.on_sense(&encode(&sample), &mut out);
        // A second, well-formed sample changes nothing once refused.
        let again = SensorSample { tick: 1, setup: None, ..sample };
        a.on_sense(&encode(&again), &mut out);
        (a, out)
    }

    const SEEN: &str = "<sq><c>(target_seen)<e>";
    fn item(s_q: &str, t_ka: &str) -> ikt_wire::msg::PriorItem {
        ikt_wire::msg::PriorItem { s_q: s_q.into(), t_ka: t_ka.into() }
    }

    #[test]
    fn a_group_of_ones_own_starts_with_its_items_and_answers_with_them() {
        let yellow = "<sq><iv><c>(obstacle_near)<e><a>(pick)<a>(dest_yellow)<e>";
        let s = AgentSetup {
            prior: Prior::Items(vec![item("<sq><c>(target_seen)<c>(target_is_yellow)<e>", yellow)]),
            ..setup(RobotType::Ignorant, Modality::Qru, Model::default())
        };
        let (a, _) = with_setup(s);
        assert!(a.fault().is_none());
        let k = a.knowledge().unwrap();
        assert_eq!(k.known_colours().iter().collect::<Vec<_>>(), [Colour::Yellow]);
        let t_ka = k.subtree_for(&knowledge::s_q_for(Colour::Yellow)).unwrap();
        assert_eq!(ikt_bt::stringbt::print(t_ka), yellow, "what it teaches is its own T_ka*");
        assert!(k.text().contains(yellow), "and it is in its T_PK");
    }

    #[test]
    fn every_bad_setup_field_is_refused_by_name_and_nothing_runs() {
        use ikt_wire::msg::SetupField as F;
        let ok = || setup(RobotType::Ignorant, Modality::Ebu, Model::default());
        let zone = |cx| ikt_wire::msg::Zone { colour: Colour::Red, cx, cy: 10.0, half: 5.0 };
        let cases: Vec<(F, AgentSetup)> = vec![
            (F::Robots, AgentSetup { robots: 0, ..ok() }),
            (F::Arena, AgentSetup { arena: [f64::NAN, 100.0], ..ok() }),
            (F::Arena, AgentSetup { arena: [100.0, 0.0], ..ok() }),
            (F::Arena, AgentSetup { arena: [f64::INFINITY, 100.0], ..ok() }),
            (F::Zones, AgentSetup { zones: vec![zone(f64::NAN)], ..ok() }),
            (F::CommRange, AgentSetup { comm_range: f64::NAN, ..ok() }),
            (F::CommRange, AgentSetup { comm_range: -1.0, ..ok() }),
            (F::CollisionRange, AgentSetup { collision_range: f64::INFINITY, ..ok() }),
            (F::QueryWait, AgentSetup { query_wait: u64::MAX, ..ok() }),
            (F::DeliveryWait, AgentSetup { delivery_wait: u64::MAX, ..ok() }),
            (F::NoLook, AgentSetup { no_look: u64::MAX, ..ok() }),
            (F::BufferTtl, AgentSetup { buffer_ttl: u64::MAX, ..ok() }),
            (F::QraMemory, AgentSetup { qra_memory: u64::MAX, ..ok() }),
            (F::WalkHold, AgentSetup { walk_hold: [250, 50], ..ok() }),
            (F::WalkHold, AgentSetup { walk_hold: [0, u64::MAX], ..ok() }),
            (F::AvoidTurnDeg, AgentSetup { avoid_turn_deg: [79.0, 70.0], ..ok() }),
            (F::AvoidTurnDeg, AgentSetup { avoid_turn_deg: [f64::NAN, 70.0], ..ok() }),
            (F::AvoidTurnDeg, AgentSetup { avoid_turn_deg: [-1e308, 1e308], ..ok() }),
            (F::RadioWaitMs, AgentSetup { radio_wait_ms: u64::MAX, ..ok() }),
            (F::RadioCell, AgentSetup { radio_cell: 0.0, ..ok() }),
            (F::RadioCell, AgentSetup { radio_cell: f64::NAN, ..ok() }),
            // A huge hearing disc over tiny cells: billions of cells.
            (F::RadioCell, AgentSetup { comm_range: 1e12, radio_cell: 1.0, ..ok() }),
            (F::HearingMargin, AgentSetup { hearing_margin: f64::NAN, ..ok() }),
            (F::Prior, AgentSetup { prior: Prior::Colours(ikt_wire::types::ColourSet(0x10)), ..ok() }),
            (F::Prior, AgentSetup { prior: Prior::Items(vec![item("<sq><c>(target_seen)<e>", "<a>(query)")]), ..ok() }),
            (F::Prior, AgentSetup { prior: Prior::Items(vec![item("<a>(pick)", "<a>(pick)")]), ..ok() }),
            (F::Prior, AgentSetup { prior: Prior::Items(vec![item("<sq><c>(target_seen)<e>", "<a>(pi")]), ..ok() }),
            (F::Prior, AgentSetup { prior: Prior::Items(vec![item(SEEN, "<a>(pick)"); MAX_PRIOR_ITEMS + 1]), ..ok() }),
            (F::Prior, AgentSetup { prior: Prior::Items(vec![item(SEEN, &"x".repeat(MAX_PRIOR_BYTES))]), ..ok() }),
        ];
        for (field, s) in cases {
            let (a, out) = with_setup(s.clone());
            let e = a.fault().unwrap_or_else(|| panic!("{field:?} accepted: {s:?}"));
            assert_eq!(e.field, field, "{e}");
            assert!(e.to_string().contains(field.name()), "{e}");
            assert!(out.is_empty(), "{field:?}: a refused setup does nothing, got {out:?}");
            assert!(a.knowledge().is_none());
        }
        let (a, out) = with_setup(ok());
        assert!(a.fault().is_none() && out.iter().any(|e| matches!(e, Effect::Publish(Key::Act(_), _))));
    }

    /// Sends `m` on its own radio key to the bench's agent.
    fn send(b: &mut Bench, m: &Radio, out: &mut Outbox) {
        let kind = match m.body {
            RadioBody::Query { .. } => RadioKind::Query,
            RadioBody::Response { .. } => RadioKind::Response,
        };
        b.agent.on_radio(Key::Radio { kind, cell: Cell { x: 5, y: 5 }, sender: m.sender }, &encode(m), out);
    }

    /// The sample of the bench's next tick, owing one message from each of `from`.
    fn owing(b: &Bench, from: &[u16]) -> SensorSample {
        let mut s = crate::fixtures::sample(b.tick, 1000.0, 1000.0, None);
        s.expect = from.iter().map(|r| Expect { sender: RobotId(*r), count: 1 }).collect();
        s
    }

    /// One sender's copies of one message take no more room than one copy,
    /// and a flood of distinct messages only displaces the flooder's own: the
    /// victim steps at once with both senders' messages (on the old code it
    /// waited for robot 6's, dropped as the inbox was full).
    #[test]
    fn no_sender_crowds_out_another_by_copies_or_by_volume() {
        let mut b = Bench::new(3, setup(RobotType::Ignorant, Modality::Eu, Model::default()));
        b.step(None);
        let heard = b.tick - 1;
        let mut out = Outbox::new();
        let q = |sender: u16, seq: u16, tick: u64| Radio {
            epoch: 0,
            tick,
            sender: RobotId(sender),
            seq,
            body: RadioBody::Query { s_q: red_s_q() },
        };
        for _ in 0..10_000 {
            send(&mut b, &q(5, 0, heard), &mut out);
        }
        send(&mut b, &q(6, 0, heard), &mut out);
        let c = b.agent.report().counters;
        assert_eq!((c.radio_duplicates, c.radio_dropped, c.radio_evicted), (9_999, 0, 0));
        assert_eq!(b.agent.queues().inbox, 2);
        b.agent.on_sense(&encode(&owing(&b, &[5, 6])), &mut out);
        assert!(out.iter().any(|e| matches!(e, Effect::Publish(Key::Act(_), _))), "stepped at once");
        assert_eq!(b.agent.report().counters.missing_radio, 0);
        b.tick += 1;

        // Volume: robot 5 fills the bytes with large distinct responses of
        // both ticks that can still matter; robot 6's one message still gets in.
        let heard = b.tick - 1;
        let big = |sender: u16, seq: u16, tick: u64| Radio {
            epoch: 0,
            tick,
            sender: RobotId(sender),
            seq,
            body: RadioBody::Response { querier: RobotId(9), s_q: red_s_q(), subtree: "x".repeat(60_000) },
        };
        for tick in [heard, heard + 1] {
            for seq in 0..MAX_RADIO_PER_TICK {
                send(&mut b, &big(5, seq, tick), &mut out);
            }
        }
        assert!(b.agent.queues().inbox_bytes <= MAX_INBOX_BYTES);
        let before = b.agent.report().counters;
        assert!(before.radio_dropped > 0, "the flooder lost some of its own: {before:?}");
        out.clear();
        send(&mut b, &big(6, 0, heard), &mut out);
        assert_eq!(b.agent.report().counters.radio_evicted, before.radio_evicted + 1, "one of robot 5's made room");
        b.agent.on_sense(&encode(&owing(&b, &[6])), &mut out);
        assert!(out.iter().any(|e| matches!(e, Effect::Publish(Key::Act(_), _))), "stepped at once");
        assert!(b.agent.queues().within_bounds());
    }

    #[test]
    fn ticks_past_the_bound_are_refused_and_none_overflows() {
        let mut b = Bench::new(3, setup(RobotType::Ignorant, Modality::Ebu, Model::default()));
        b.step(None);
        let mut out = Outbox::new();
        for tick in [MAX_TICK + 1, u64::MAX] {
            let m = Radio { epoch: 0, tick, sender: RobotId(2), seq: 0, body: RadioBody::Query { s_q: red_s_q() } };
            let key = Key::Radio { kind: RadioKind::Query, cell: Cell { x: 5, y: 5 }, sender: RobotId(2) };
            b.agent.on_radio(key, &encode(&m), &mut out);
            let sample = crate::fixtures::sample(tick, 0.0, 0.0, None);
            b.agent.on_sense(&encode(&sample), &mut out);
        }
        assert!(out.is_empty(), "{out:?}");
        let c = b.agent.report().counters;
        assert_eq!((c.decode_errors, c.radio_dropped), (2, 2));
        b.step(None);
    }

    proptest::proptest! {
        /// `wrap` without `fmod` is `wrap` with it, bit for bit.
        #[test]
        fn wrap_is_the_library_rem_euclid(a in -40.0..40.0f64, b in proptest::num::f64::ANY) {
            let t = std::f64::consts::TAU;
            for a in [a, b, t, -t, 2.0 * t, -0.0] {
                let r = a.rem_euclid(t);
                let want = if r > std::f64::consts::PI { r - t } else { r };
                proptest::prop_assert_eq!(super::wrap(a).to_bits(), want.to_bits(), "{}", a);
            }
        }
    }

    proptest::proptest! {
        /// The merge gives exactly the two set differences, new cells first.
        #[test]
        fn the_cell_diff_is_the_two_set_differences(
            a in proptest::collection::btree_set((0u32..6, 0u32..6), 0..20),
            b in proptest::collection::btree_set((0u32..6, 0u32..6), 0..20),
        ) {
            let sorted = |s: &std::collections::BTreeSet<(u32, u32)>| {
                let mut v: Vec<Cell> = s.iter().map(|&(x, y)| Cell { x, y }).collect();
                v.sort();
                v
            };
            let (old, new) = (sorted(&a), sorted(&b));
            let mut out = Outbox::new();
            diff_cells(&old, &new, &mut out);
            let want: Vec<Effect> = new.iter().filter(|c| !old.contains(c)).map(|c| Effect::Listen(Pattern::RadioCell(*c)))
                .chain(old.iter().filter(|c| !new.contains(c)).map(|c| Effect::Unlisten(Pattern::RadioCell(*c))))
                .collect();
            proptest::prop_assert_eq!(out, want);
        }
    }

    /// Crossing a cell border: the agent listens to the new cells before it
    /// publishes the tick's action, drops the cells left behind, and then
    /// listens to exactly the cells its hearing disc touches.
    #[test]
    fn crossing_a_cell_border_listens_before_acting_and_drops_what_it_left() {
        let s = setup(RobotType::Ignorant, Modality::Eu, Model::default());
        let (cell, reach) = (s.radio_cell, s.comm_range + s.hearing_margin);
        let mut a = Agent::new(RobotId(1));
        let sample = |tick, x, setup| crate::fixtures::sample(tick, x, 1000.0, setup);
        let disc = |x| {
            let mut v = Vec::new();
            CellGrid::new(cell).cells_near(x, 1000.0, reach, &mut v);
            v.sort_unstable();
            v
        };
        let mut out = Outbox::new();
        a.on_sense(&encode(&sample(0, 1000.0, Some(s.clone()))), &mut out);
        assert_eq!(a.cells(), &disc(1000.0)[..]);
        let listen_all = out
            .iter()
            .position(|e| *e == Effect::Unlisten(Pattern::AllRadio))
            .expect("the all-radio subscription goes");
        let first_act = out.iter().position(|e| matches!(e, Effect::Publish(Key::Act(_), _))).unwrap();
        assert!(out.iter().take(listen_all).all(|e| matches!(e, Effect::Listen(_))), "cells first: {out:?}");
        assert!(listen_all < first_act);
        // 1000 -> 1250: the disc's x range moves from cells 3..=6 to 5..=7 (side 200, reach 204).
        out.clear();
        a.on_sense(&encode(&sample(1, 1250.0, None)), &mut out);
        let (old, new) = (disc(1000.0), disc(1250.0));
        let added: Vec<Cell> = new.iter().filter(|c| !old.contains(c)).copied().collect();
        let gone: Vec<Cell> = old.iter().filter(|c| !new.contains(c)).copied().collect();
        assert!(!added.is_empty() && !gone.is_empty(), "the move crosses borders both ways");
        let act = out.iter().position(|e| matches!(e, Effect::Publish(Key::Act(_), _))).expect("an action");
        for c in &added {
            let at = out
                .iter()
                .position(|e| *e == Effect::Listen(Pattern::RadioCell(*c)))
                .unwrap_or_else(|| panic!("{c:?} not listened"));
            assert!(at < act, "cell {c:?} listened after the action");
        }
        for c in &gone {
            assert!(out.contains(&Effect::Unlisten(Pattern::RadioCell(*c))), "{c:?} not dropped: {out:?}");
        }
        let listens = out.iter().filter(|e| matches!(e, Effect::Listen(_))).count();
        assert_eq!(listens, added.len(), "only the new cells");
        assert_eq!(a.cells(), &new[..]);
    }

    /// Proposition 2 with real agents: a QRU querier u, a knower v, an EU and
    /// an EBU eavesdropper in range of everyone. One query by u is answered by
    /// v; the EU robot merges the overheard answer at once, the EBU robot
    /// buffers it and, on meeting the colour later, merges from the buffer
    /// instead of querying: n_q(EU), n_q(EBU) = 0 < n_q(QRU) and
    /// n_u(EBU) <= n_u(EU). The counters are the agents' own.
    #[test]
    fn proposition_2_with_four_real_agents() {
        let m = Model::default();
        let mut bench = [
            Bench::new(0, setup(RobotType::Multi, Modality::Qru, m)),
            Bench::new(1, setup(RobotType::Ignorant, Modality::Qru, m)),
            Bench::new(2, setup(RobotType::Ignorant, Modality::Eu, m)),
            Bench::new(3, setup(RobotType::Ignorant, Modality::Ebu, m)),
        ];
        for tick in 0..12u64 {
            // u meets red at tick 1; the EBU robot meets red at tick 8.
            let seen = [None, (tick == 1).then_some(RED), None, (tick == 8).then_some(RED)];
            let outs: Vec<Out> = bench.iter_mut().zip(seen).map(|(b, t)| b.step(t)).collect();
            for (i, o) in outs.iter().enumerate() {
                for body in &o.radio {
                    for (j, b) in bench.iter_mut().enumerate() {
                        if i != j {
                            b.hear(i as u16, body.clone());
                        }
                    }
                }
            }
        }
        let c = |i: usize| bench[i].agent.report().counters;
        let (v, u, eu, ebu) = (c(0), c(1), c(2), c(3));
        assert_eq!((u.queries, u.updates_query, u.effective_queries), (1, 1, 1), "u asked once and learned");
        assert!(v.responses >= 1, "v answered");
        assert_eq!((eu.queries, eu.updates_eavesdrop, eu.updates_total), (0, 1, 1), "EU merged what it overheard");
        assert_eq!((ebu.queries, ebu.updates_buffer, ebu.updates_total), (0, 1, 1), "EBU merged from its buffer");
        assert!(ebu.queries < u.queries && eu.queries < u.queries);
        assert!(ebu.updates_total <= eu.updates_total);
        for (i, b) in bench.iter().enumerate().skip(1) {
            assert!(b.agent.knowledge().is_some_and(|k| k.knows(&s_q_for(Colour::Red))), "robot {i}");
        }
    }
}
