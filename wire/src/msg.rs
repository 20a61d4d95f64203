//! Message types of the wire. World <-> agent messages travel on `world/...`
//! keys, robot <-> robot messages on `radio/...` keys, telemetry as JSON.

use crate::counters::Counters;
use crate::types::{Colour, ColourSet, Modality, RobotId};
use serde::{Deserialize, Serialize};

/// Position and heading (radians, 0 = +x, counter-clockwise) in arena units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Pose {
    /// Position, arena units.
    pub x: f64,
    /// Position, arena units.
    pub y: f64,
    /// Heading, radians.
    pub heading: f64,
}

/// The nearest free target in the target sensor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeenTarget {
    /// The target's id (what `Action::pick` names).
    pub id: u32,
    /// Its colour.
    pub colour: Colour,
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
}

/// At most this many radio messages by one robot in one tick count; the
/// world ignores a sequence number at or above it.
pub const MAX_RADIO_PER_TICK: u16 = 64;

/// Number of collision sensors, evenly spaced around the body, sensor 0 ahead.
pub const COLLISION_SENSORS: usize = 8;

/// Radio messages sent by `sender` in the previous tick that this robot hears.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Expect {
    /// Who sent it.
    pub sender: RobotId,
    /// How many messages of that sender this robot hears.
    pub count: u16,
}

/// A collection zone: an axis-aligned square.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Zone {
    /// The colour delivered here.
    pub colour: Colour,
    /// Centre.
    pub cx: f64,
    /// Centre.
    pub cy: f64,
    /// Half the side of the square.
    pub half: f64,
}

impl Zone {
    /// Whether (x, y) lies inside the zone.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (x - self.cx).abs() <= self.half && (y - self.cy).abs() <= self.half
    }
}

/// What an agent needs to know of the scenario; sent by the world with tick 0,
/// so a robot process needs only its run name, its id and an endpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentSetup {
    /// What the robot knows at the start (its T_PK).
    pub prior: Prior,
    /// The knowledge-transfer modality.
    pub modality: Modality,
    /// The scenario seed (the robot seeds its generator from it and its id).
    pub seed: u64,
    /// How many robots the run has.
    pub robots: u16,
    /// Arena width and height.
    pub arena: [f64; 2],
    /// The destination zones.
    pub zones: Vec<Zone>,
    /// Radio range.
    pub comm_range: f64,
    /// Range of the collision sensors.
    pub collision_range: f64,
    /// Ticks a querier waits for a response.
    pub query_wait: u64,
    /// Ticks a robot waits after a delivery or after teaching.
    pub delivery_wait: u64,
    /// Ticks it then does not look for targets (also after an unanswered query).
    pub no_look: u64,
    /// t_m: ticks an eavesdropped item stays in the buffer.
    pub buffer_ttl: u64,
    /// QRA: ticks a received answer is kept (0: forgotten once used).
    pub qra_memory: u64,
    /// Random walk: the range of ticks a heading is held.
    pub walk_hold: [u64; 2],
    /// Obstacle avoidance: the range of the turn, degrees.
    pub avoid_turn_deg: [f64; 2],
    /// Radio messages expected but missing are waited for this long.
    pub radio_wait_ms: u64,
    /// Side of the radio cells that radio keys name (see `cells`).
    pub radio_cell: f64,
    /// How far beyond `comm_range` an agent subscribes: at least the distance a
    /// robot can move in one tick, so the cells it needs next tick are already declared.
    pub hearing_margin: f64,
    /// The switchable modelling choices (`[model]`).
    pub model: crate::model::Model,
    /// How this robot answers queries (its group's `conduct`).
    pub conduct: crate::trust::Conduct,
}

/// What a robot knows before the mission starts: the items of its T_PK.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Prior {
    /// The foraging item of each of these colours (the built-in robot types,
    /// and groups given `colours`).
    Colours(ColourSet),
    /// A group's own items, from its tree (stringBT), checked by the agent as
    /// received knowledge is: control leaves only, within the limits.
    Items(Vec<PriorItem>),
}

/// One item of a group's own tree, as stringBT.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PriorItem {
    /// s_q: a Sequence of conditions.
    pub s_q: String,
    /// T_ka*: the action sub-tree.
    pub t_ka: String,
}

/// At most this many items in a group's own tree.
pub const MAX_PRIOR_ITEMS: usize = 64;
/// At most this many bytes of them (s_q and T_ka* text).
pub const MAX_PRIOR_BYTES: usize = 32 * 1024;

impl Prior {
    /// The bytes of its items' text (0 for colours).
    pub fn bytes(&self) -> usize {
        match self {
            Prior::Colours(_) => 0,
            Prior::Items(v) => v.iter().map(|i| i.s_q.len() + i.t_ka.len()).sum(),
        }
    }
}

/// The latest tick a sample may name: far beyond any run (about 8900 years
/// at 1000 ticks/s), and low enough that a tick plus two timers cannot overflow.
pub const MAX_TICK: u64 = 1 << 48;
/// The longest timer of a setup, in ticks (`query_wait`, `delivery_wait`,
/// `no_look`, `buffer_ttl`, `qra_memory`, `walk_hold`).
pub const MAX_TIMER_TICKS: u64 = 1 << 40;
/// The longest an agent may be told to wait for missing radio messages.
pub const MAX_RADIO_WAIT_MS: u64 = 3_600_000;

/// A field of [`AgentSetup`], as named in errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SetupField {
    /// `prior`.
    Prior,
    /// `robots`.
    Robots,
    /// `arena`.
    Arena,
    /// `zones`.
    Zones,
    /// `comm_range`.
    CommRange,
    /// `collision_range`.
    CollisionRange,
    /// `query_wait`.
    QueryWait,
    /// `delivery_wait`.
    DeliveryWait,
    /// `no_look`.
    NoLook,
    /// `buffer_ttl`.
    BufferTtl,
    /// `qra_memory`.
    QraMemory,
    /// `walk_hold`.
    WalkHold,
    /// `avoid_turn_deg`.
    AvoidTurnDeg,
    /// `radio_wait_ms`.
    RadioWaitMs,
    /// `radio_cell`.
    RadioCell,
    /// `hearing_margin`.
    HearingMargin,
    /// `model` (its trust parameters).
    Model,
    /// Not a field: the state a rollback restored (see `SensorSample::restore`).
    Restore,
}

impl SetupField {
    /// The field's name in [`AgentSetup`].
    pub fn name(self) -> &'static str {
        match self {
            SetupField::Prior => "prior",
            SetupField::Robots => "robots",
            SetupField::Arena => "arena",
            SetupField::Zones => "zones",
            SetupField::CommRange => "comm_range",
            SetupField::CollisionRange => "collision_range",
            SetupField::QueryWait => "query_wait",
            SetupField::DeliveryWait => "delivery_wait",
            SetupField::NoLook => "no_look",
            SetupField::BufferTtl => "buffer_ttl",
            SetupField::QraMemory => "qra_memory",
            SetupField::WalkHold => "walk_hold",
            SetupField::AvoidTurnDeg => "avoid_turn_deg",
            SetupField::RadioWaitMs => "radio_wait_ms",
            SetupField::RadioCell => "radio_cell",
            SetupField::HearingMargin => "hearing_margin",
            SetupField::Model => "model",
            SetupField::Restore => "restore",
        }
    }
}

/// Why an agent refused its setup: the field and the reason.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SetupError {
    /// The field at fault.
    pub field: SetupField,
    /// What is wrong with it.
    pub reason: String,
}

impl std::fmt::Display for SetupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "bad setup field `{}`: {}", self.field.name(), self.reason)
    }
}

impl std::error::Error for SetupError {}

impl AgentSetup {
    /// Check everything the agent relies on before it uses any of it: ranges
    /// ordered and finite, sizes positive, timers short enough that no tick
    /// sum overflows, and a hearing disc that touches few enough radio cells
    /// to be listened to whole. The world validates its scenario to the same
    /// rules, so only a forged sample can fail here.
    pub fn validate(&self) -> Result<(), SetupError> {
        use SetupField as F;
        let bad = |field, reason: String| Err(SetupError { field, reason });
        let positive = |field, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                bad(field, format!("must be a positive finite number, got {v}"))
            }
        };
        let non_negative = |field, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                bad(field, format!("must be a finite number >= 0, got {v}"))
            }
        };
        let timer = |field, v: u64| {
            if v <= MAX_TIMER_TICKS {
                Ok(())
            } else {
                bad(field, format!("{v} ticks, at most {MAX_TIMER_TICKS}"))
            }
        };
        if self.robots == 0 {
            return bad(F::Robots, "must be at least 1".into());
        }
        match &self.prior {
            Prior::Colours(c) if c.0 > 0x0f => return bad(F::Prior, format!("colour mask {:#x} names no colour", c.0)),
            Prior::Items(v) if v.len() > MAX_PRIOR_ITEMS => {
                return bad(F::Prior, format!("{} items, at most {MAX_PRIOR_ITEMS}", v.len()))
            }
            p if p.bytes() > MAX_PRIOR_BYTES => {
                return bad(F::Prior, format!("{} bytes of items, at most {MAX_PRIOR_BYTES}", p.bytes()))
            }
            _ => {}
        }
        positive(F::Arena, self.arena[0])?;
        positive(F::Arena, self.arena[1])?;
        for z in &self.zones {
            if !(z.cx.is_finite() && z.cy.is_finite() && z.half.is_finite() && z.half >= 0.0) {
                return bad(F::Zones, format!("the {} zone needs a finite centre and side", z.colour));
            }
        }
        non_negative(F::CommRange, self.comm_range)?;
        non_negative(F::CollisionRange, self.collision_range)?;
        timer(F::QueryWait, self.query_wait)?;
        timer(F::DeliveryWait, self.delivery_wait)?;
        timer(F::NoLook, self.no_look)?;
        timer(F::BufferTtl, self.buffer_ttl)?;
        timer(F::QraMemory, self.qra_memory)?;
        let m = &self.model;
        if m.trust_bound == 0 || m.trust_bound > MAX_TIMER_TICKS {
            return bad(F::Model, format!("trust_bound {} ticks, 1 to {MAX_TIMER_TICKS}", m.trust_bound));
        }
        if m.trust_threshold > 100 || m.corroborate == 0 {
            return bad(
                F::Model,
                format!("trust_threshold {} (0-100), corroborate {} (at least 1)", m.trust_threshold, m.corroborate),
            );
        }
        let [lo, hi] = self.walk_hold;
        if lo > hi {
            return bad(F::WalkHold, format!("[{lo}, {hi}] is not ordered"));
        }
        timer(F::WalkHold, hi)?;
        let [lo, hi] = self.avoid_turn_deg;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo.abs() <= 360.0 && hi.abs() <= 360.0) {
            return bad(F::AvoidTurnDeg, format!("[{lo}, {hi}] must be an ordered range within [-360, 360]"));
        }
        if self.radio_wait_ms > MAX_RADIO_WAIT_MS {
            return bad(F::RadioWaitMs, format!("{} ms, at most {MAX_RADIO_WAIT_MS}", self.radio_wait_ms));
        }
        positive(F::RadioCell, self.radio_cell)?;
        non_negative(F::HearingMargin, self.hearing_margin)?;
        let reach = self.comm_range + self.hearing_margin;
        if !crate::cells::disc_fits(self.radio_cell, reach) {
            return bad(
                F::RadioCell,
                format!(
                    "cells of side {} are too small for a hearing disc of radius {reach}: more than {} cells",
                    self.radio_cell,
                    crate::cells::MAX_CELLS_PER_DISC
                ),
            );
        }
        Ok(())
    }
}

/// World -> agent, once per tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorSample {
    /// The tick this sample is for.
    pub tick: u64,
    /// Where the robot is.
    pub pose: Pose,
    /// The target in sensor range, if any.
    pub target: Option<SeenTarget>,
    /// Gap to the nearest obstacle (robot, wall, obstacle) per sensor; infinite when clear.
    pub collision: [f32; COLLISION_SENSORS],
    /// The zone the robot's centre is in.
    pub zone: Option<Colour>,
    /// The colour of the target the robot carries, if any.
    pub carrying: Option<Colour>,
    /// Radio messages of tick-1 this robot is in range of, by sender.
    pub expect: Vec<Expect>,
    /// Boxed: sent once, and the sample is moved around every tick.
    pub setup: Option<Box<AgentSetup>>,
    /// The run is over: answer with the final report and the tree, then exit.
    pub finish: bool,
    /// How many times the run was rolled back to a checkpoint (`checkpoint.rs`
    /// of the world): a message of another epoch is stale and dropped.
    pub epoch: u32,
    /// A checkpoint is taken at this tick: send your state with the action.
    pub checkpoint: bool,
    /// The run rolled back to this tick: become this state first (the epoch
    /// above is the new one). Boxed: sent only after a fault or on resume.
    pub restore: Option<Box<Restore>>,
}

/// What a robot becomes when the run rolls back to a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Restore {
    /// Tick 0: a robot as it started (the sample carries the setup).
    Fresh,
    /// The state this robot sent with its action of the checkpoint's tick.
    From(AgentCheckpoint),
}

/// A robot's own part of a checkpoint: its whole state as it began the
/// checkpoint's tick (what it had heard included), sent with that tick's
/// action. `state` is the agent's to read; the world checks only who and when.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct AgentCheckpoint {
    /// Whose.
    pub robot: RobotId,
    /// The checkpoint's tick.
    pub tick: u64,
    /// The agent's state, in the agent's own encoding.
    #[serde(with = "serde_bytes")]
    pub state: Vec<u8>,
}

/// At most this many bytes of agent state go with an action (so that the
/// action, with a tree of `stringbt::MAX_BYTES`, stays under the payload
/// bound); a robot whose state is larger sends none and the world takes the
/// checkpoint a tick later.
pub const MAX_AGENT_STATE: usize = 88 * 1024;

/// How the robot wants to move this tick.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Motion {
    /// Stand still.
    Stop,
    /// Turn toward this heading (radians) and move when aligned.
    Heading(f64),
}

/// What a robot is doing, for metrics and viewers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotState {
    /// Looking for targets.
    RandomWalk,
    /// Waiting for a response to its query.
    Querying,
    /// Answering another robot's query.
    Responding,
    /// Learning from an overheard response.
    Eavesdropping,
    /// Taking a target to its zone.
    Carrying,
    /// Holding still (after a delivery or teaching).
    Waiting,
    /// Turning away from an obstacle.
    Avoiding,
}

impl RobotState {
    /// Every state, in the order of the time-series columns.
    pub const ALL: [RobotState; 7] = [
        RobotState::RandomWalk,
        RobotState::Querying,
        RobotState::Responding,
        RobotState::Eavesdropping,
        RobotState::Carrying,
        RobotState::Waiting,
        RobotState::Avoiding,
    ];
    /// The name in telemetry and `timeseries.csv`.
    pub fn name(self) -> &'static str {
        match self {
            RobotState::RandomWalk => "random_walk",
            RobotState::Querying => "querying",
            RobotState::Responding => "responding",
            RobotState::Eavesdropping => "eavesdropping",
            RobotState::Carrying => "carrying",
            RobotState::Waiting => "waiting",
            RobotState::Avoiding => "avoiding",
        }
    }
}

/// What an agent reports with its actions: its counters and the colours it knows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Report {
    /// The agent's counters (see `counters`; the world keeps only the agent-counted ones).
    pub counters: Counters,
    /// The colours whose behaviour this robot knows (its knowledge level is their number).
    pub known: ColourSet,
}

/// Agent -> world, once per tick, after the radio messages of the tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Action {
    /// The tick it answers.
    pub tick: u64,
    /// Where to go.
    pub motion: Motion,
    /// The id of a target to pick up.
    pub pick: Option<u32>,
    /// Put the carried target down.
    pub place: bool,
    /// How many radio messages this robot sent in this tick.
    pub radio_sent: u16,
    /// What the robot is doing (for the counts per state).
    pub state: RobotState,
    /// The cumulative counters, sent only when they changed since the last
    /// action (and always with the final one); the world keeps the last.
    /// Boxed (the wire is the same): an action is moved several times a
    /// tick, and the report, a few hundred bytes, is rarely there.
    pub report: Option<Box<Report>>,
    /// The T_ikt tree in stringBT: with the first action, whenever it changed, and with the last.
    pub tree: Option<String>,
    /// The epoch of the sample it answers.
    pub epoch: u32,
    /// This robot's state, when the sample asked for a checkpoint.
    pub saved: Option<Box<AgentCheckpoint>>,
    /// Peers this robot stopped believing in this tick (`model.trust`), at
    /// most `trust::MAX_DISTRUSTED` over a run. Boxed and optional (the
    /// wire is an option): nearly every action has none, and an action is
    /// moved and dropped several times a tick.
    pub distrusted: Option<Box<[RobotId]>>,
}

impl Action {
    /// A robot that stands still this tick, sends nothing and reports nothing
    /// (fake robots in tests, a robot with nothing to do).
    pub fn idle(tick: u64, state: RobotState) -> Action {
        Action {
            tick,
            motion: Motion::Stop,
            pick: None,
            place: false,
            radio_sent: 0,
            state,
            report: None,
            tree: None,
            epoch: 0,
            saved: None,
            distrusted: None,
        }
    }
}

impl crate::codec::Wire for Radio {}
// Never sent alone; its bytes are checked alone (the fuzz harness).
impl crate::codec::Wire for Report {}

/// Robot -> robots in range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Radio {
    /// The tick in which it was sent.
    pub tick: u64,
    /// Who sent it (must match the key).
    pub sender: RobotId,
    /// Index among the sender's messages of that tick (0, 1, ...).
    pub seq: u16,
    /// The epoch of the tick (see `SensorSample::epoch`).
    pub epoch: u32,
    /// What it says. The sender's position is not claimed here: the key names
    /// its cell and the world, which knows where everyone is, checks it.
    pub body: RadioBody,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// What a radio message says.
pub enum RadioBody {
    /// s_q: the unknown condition sequence, as stringBT (a Sequence of conditions).
    Query {
        /// The condition sequence it asks about.
        s_q: String,
    },
    /// The answer to `querier`: its s_q and the action sub-tree T_ka*, as stringBT.
    Response {
        /// Who asked.
        querier: RobotId,
        /// What it asked.
        s_q: String,
        /// The action sub-tree that answers it.
        subtree: String,
    },
}

/// Telemetry snapshot (JSON on `world/telemetry`), documented in docs/running.md.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// The run name.
    pub run: String,
    /// The tick of the frame.
    pub tick: u64,
    /// Arena width and height.
    pub arena: [f64; 2],
    /// Radio range.
    pub comm_range: f64,
    /// The destination zones.
    pub zones: Vec<Zone>,
    /// Every robot.
    pub robots: Vec<RobotView>,
    /// The targets not yet picked up.
    pub targets: Vec<TargetView>,
    /// Targets delivered per colour.
    pub collected: [u32; 4],
    /// Every counter of the run so far, by name (see `counters`).
    pub counters: Counters,
    /// The last frame of the run.
    pub finished: bool,
    /// The stringBT trees that changed since the previous frame.
    #[serde(default)]
    pub trees: Vec<TreeView>,
    /// The run's groups (built-in types with robots, then the scenario's own).
    #[serde(default)]
    pub groups: Vec<GroupView>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// A group in a telemetry frame.
pub struct GroupView {
    /// Its name.
    pub name: String,
    /// Its first robot id.
    pub first: u16,
    /// How many robots.
    pub count: u16,
    /// How its robots answer queries.
    #[serde(default)]
    pub conduct: crate::trust::Conduct,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// A robot's current tree.
pub struct TreeView {
    /// The robot.
    pub id: u16,
    /// Its T_ikt in stringBT.
    pub stringbt: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// A robot in a telemetry frame.
pub struct RobotView {
    /// Its id.
    pub id: u16,
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
    /// Heading, radians.
    pub heading: f64,
    /// What it is doing.
    pub state: RobotState,
    /// The colour it carries, if any.
    pub carrying: Option<Colour>,
    /// The colours it knows.
    pub known: Vec<Colour>,
    /// False once the world has recorded it dead.
    pub alive: bool,
    /// Its group: an index into the frame's `groups`.
    #[serde(default)]
    pub group: u16,
    /// The peers it has stopped believing (`model.trust`), by id.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub distrusts: Vec<u16>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// A free target in a telemetry frame.
pub struct TargetView {
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
    /// Its colour.
    pub colour: Colour,
}
