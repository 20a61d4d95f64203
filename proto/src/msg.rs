//! Message types of the wire. World <-> agent messages travel on `world/...`
//! keys, robot <-> robot messages on `radio/...` keys, telemetry as JSON.

use crate::counters::Counters;
use crate::types::{Colour, ColourSet, Modality, RobotId, RobotType};
use serde::{Deserialize, Serialize};

/// Position and heading (radians, 0 = +x, counter-clockwise) in arena units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
}

/// The nearest free target in the target sensor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeenTarget {
    pub id: u32,
    pub colour: Colour,
    pub x: f64,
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
    pub sender: RobotId,
    pub count: u16,
}

/// A collection zone: an axis-aligned square.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Zone {
    pub colour: Colour,
    pub cx: f64,
    pub cy: f64,
    pub half: f64,
}

impl Zone {
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (x - self.cx).abs() <= self.half && (y - self.cy).abs() <= self.half
    }
}

/// What an agent needs to know of the scenario; sent by the world with tick 0,
/// so a robot process needs only its run name, its id and an endpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentSetup {
    pub robot_type: RobotType,
    pub modality: Modality,
    pub seed: u64,
    pub robots: u16,
    pub arena: [f64; 2],
    pub zones: Vec<Zone>,
    pub comm_range: f64,
    pub collision_range: f64,
    pub query_wait: u64,
    pub delivery_wait: u64,
    pub no_look: u64,
    pub buffer_ttl: u64,
    pub qra_memory: u64,
    pub walk_hold: [u64; 2],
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
}

/// World -> agent, once per tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorSample {
    pub tick: u64,
    pub pose: Pose,
    pub target: Option<SeenTarget>,
    /// Gap to the nearest obstacle (robot, wall, obstacle) per sensor; infinite when clear.
    pub collision: [f32; COLLISION_SENSORS],
    /// The zone the robot's centre is in.
    pub zone: Option<Colour>,
    pub carrying: Option<Colour>,
    /// Radio messages of tick-1 this robot is in range of, by sender.
    pub expect: Vec<Expect>,
    /// Boxed: sent once, and the sample is moved around every tick.
    pub setup: Option<Box<AgentSetup>>,
    /// The run is over: answer with the final report and the tree, then exit.
    pub finish: bool,
}

/// How the robot wants to move this tick.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Motion {
    Stop,
    /// Turn toward this heading (radians) and move when aligned.
    Heading(f64),
}

/// What a robot is doing, for metrics and viewers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotState {
    RandomWalk,
    Querying,
    Responding,
    Eavesdropping,
    Carrying,
    Waiting,
    Avoiding,
}

impl RobotState {
    pub const ALL: [RobotState; 7] = [
        RobotState::RandomWalk,
        RobotState::Querying,
        RobotState::Responding,
        RobotState::Eavesdropping,
        RobotState::Carrying,
        RobotState::Waiting,
        RobotState::Avoiding,
    ];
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
    pub tick: u64,
    pub motion: Motion,
    pub pick: Option<u32>,
    pub place: bool,
    /// How many radio messages this robot sent in this tick.
    pub radio_sent: u16,
    pub state: RobotState,
    /// The cumulative counters, sent only when they changed since the last
    /// action (and always with the final one); the world keeps the last.
    pub report: Option<Report>,
    /// The T_ikt tree in stringBT: with the first action, whenever it changed, and with the last.
    pub tree: Option<String>,
}

impl Action {
    /// A robot that stands still this tick, sends nothing and reports nothing
    /// (fake robots in tests, a robot with nothing to do).
    pub fn idle(tick: u64, state: RobotState) -> Action {
        Action { tick, motion: Motion::Stop, pick: None, place: false, radio_sent: 0, state, report: None, tree: None }
    }
}

/// Robot -> robots in range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Radio {
    /// The tick in which it was sent.
    pub tick: u64,
    pub sender: RobotId,
    /// Index among the sender's messages of that tick (0, 1, ...).
    pub seq: u16,
    /// What it says. The sender's position is not claimed here: the key names
    /// its cell and the world, which knows where everyone is, checks it.
    pub body: RadioBody,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum RadioBody {
    /// s_q: the unknown condition sequence, as stringBT (a Sequence of conditions).
    Query { s_q: String },
    /// The answer to `querier`: its s_q and the action sub-tree T_ka*, as stringBT.
    Response { querier: RobotId, s_q: String, subtree: String },
}

/// Telemetry snapshot (JSON on `world/telemetry`), documented in the README.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    pub run: String,
    pub tick: u64,
    pub arena: [f64; 2],
    pub comm_range: f64,
    pub zones: Vec<Zone>,
    pub robots: Vec<RobotView>,
    pub targets: Vec<TargetView>,
    pub collected: [u32; 4],
    /// Every counter of the run so far, by name (see `counters`).
    pub counters: Counters,
    pub finished: bool,
    /// The stringBT trees that changed since the previous frame.
    #[serde(default)]
    pub trees: Vec<TreeView>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TreeView {
    pub id: u16,
    pub stringbt: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotView {
    pub id: u16,
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub state: RobotState,
    pub carrying: Option<Colour>,
    pub known: Vec<Colour>,
    pub alive: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetView {
    pub x: f64,
    pub y: f64,
    pub colour: Colour,
}
