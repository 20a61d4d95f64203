//! The state manager: what the robot knows of itself and its surroundings,
//! fed by sensor samples and radio messages, read by the behavior tree.

use ikt_bt::knowledge::{CondSeq, Item};
use ikt_bt::tree::Flat;
use ikt_wire::msg::{Motion, Pose, SeenTarget, COLLISION_SENSORS};
use ikt_wire::{Colour, RobotId};
use serde::{Deserialize, Serialize};

/// A query this robot launched and waits an answer for.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PendingQuery {
    /// The unknown condition sequence asked about.
    pub s_q: CondSeq,
    /// The tick the wait for an answer ends.
    pub until: u64,
    /// The target faced when asking (QRA forgets the answer with it).
    pub target: Option<u32>,
    /// The tick it was first sent (`query = "open"` repeats it after that).
    pub sent: u64,
}

/// `responders = "first"`: the pauses this robot took for answering, kept
/// provisional until the next tick shows whether a lower-id robot answered too.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Provisional {
    /// The tick the answers were sent.
    pub tick: u64,
    /// (querier, s_q) of each answer sent.
    pub answered: Vec<(RobotId, CondSeq)>,
    /// wait_until, teach_until, no_look_until before answering.
    pub before: (u64, u64, u64),
}

/// At most this many recently heard queries are remembered (`eavesdrop = "both"`).
pub const MAX_RECENT_QUERIES: usize = 64;

/// QRA: an answer held for the target at hand, not merged. Kept in a
/// checkpoint without its compiled tree, which is built again.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(from = "SavedHeld", into = "SavedHeld")]
pub struct Held {
    /// The answer.
    pub item: Item,
    /// Its tree compiled, what `use_answer` ticks.
    pub flat: Flat,
    /// Tick after which it is forgotten (the original's memory variant);
    /// `None` = forgotten once used.
    pub until: Option<u64>,
    /// The target it was asked for.
    pub target: Option<u32>,
}

impl Held {
    /// Hold `item` (compiled once, here) until `until`, for `target`.
    pub fn new(item: Item, until: Option<u64>, target: Option<u32>) -> Held {
        Held { flat: Flat::new(&item.tree()), item, until, target }
    }
}

#[derive(Serialize, Deserialize)]
struct SavedHeld {
    item: Item,
    until: Option<u64>,
    target: Option<u32>,
}

impl From<SavedHeld> for Held {
    fn from(h: SavedHeld) -> Held {
        Held::new(h.item, h.until, h.target)
    }
}

impl From<Held> for SavedHeld {
    fn from(h: Held) -> SavedHeld {
        SavedHeld { item: h.item, until: h.until, target: h.target }
    }
}

/// Collision avoidance in progress: one heading, held until clear.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct AvoidEpisode {
    /// The heading taken.
    pub heading: f64,
    /// Ticks moved so far.
    pub moved: u32,
    /// The tick it began.
    pub started: u64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
/// What the tree reads and the actions write, one per robot.
pub struct Blackboard {
    /// The current tick.
    pub tick: u64,
    /// Where the robot is.
    pub pose: Pose,
    /// Pose at the previous tick: where this robot was when the radio
    /// messages it handles now were sent.
    pub prev_pose: Pose,
    /// The target in sensor range, if any.
    pub target: Option<SeenTarget>,
    /// Collision sensor readings (distance to the nearest obstacle per direction).
    pub collision: [f32; COLLISION_SENSORS],
    /// The zone the robot is in, if any.
    pub zone: Option<Colour>,
    /// The colour of what it carries.
    pub carrying: Option<Colour>,
    /// Where it is taking what it carries.
    pub dest: Option<Colour>,
    /// Waiting (after a delivery or teaching) until this tick.
    pub wait_until: u64,
    /// Not looking for targets until this tick.
    pub no_look_until: u64,
    /// Teaching (responding) until this tick.
    pub teach_until: u64,
    /// The query this robot waits an answer for.
    pub query: Option<PendingQuery>,
    /// Queries heard this tick: (querier, s_q).
    pub heard_queries: Vec<(RobotId, CondSeq)>,
    /// The answer addressed to this robot, received this tick.
    pub answer: Option<Box<Item>>,
    /// Who sent it.
    pub answer_from: Option<RobotId>,
    /// QRA: the answer held for the target at hand.
    pub held: Option<Box<Held>>,
    /// Answers sent last tick whose pause may still be lifted (`responders = "first"`).
    pub provisional: Option<Box<Provisional>>,
    /// Queries heard lately: (querier, s_q, tick heard), newest last, bounded.
    pub recent_queries: Vec<(RobotId, CondSeq, u64)>,
    /// Responses to others overheard this tick, with their senders.
    pub overheard: Vec<(RobotId, Item)>,
    /// Random walk: the waypoint and the tick it is renewed.
    pub walk: Option<(f64, f64, u64)>,
    /// The collision avoidance in progress.
    pub avoid: Option<AvoidEpisode>,
    /// This robot placed a target last tick (a delivery, if it no longer carries).
    pub placed_last_tick: bool,
    // Outputs of this tick.
    /// Output: where to go this tick.
    pub motion: Option<Motion>,
    /// Output: the target to pick up.
    pub pick: Option<u32>,
    /// Output: put the carried target down.
    pub place: bool,
    /// Output: answered a query this tick.
    pub responded: bool,
    /// Output: learned from an overheard response this tick.
    pub eavesdropped: bool,
    /// Output: avoided an obstacle this tick.
    pub avoiding: bool,
}

impl Blackboard {
    /// A wait timer runs or a query is pending.
    pub fn waiting(&self) -> bool {
        self.tick < self.wait_until || self.query.is_some()
    }

    /// Free to look for targets: carrying nothing, no no-look timer.
    pub fn looking(&self) -> bool {
        self.carrying.is_none() && self.tick >= self.no_look_until
    }

    /// The s_q the robot faces: a free target of some colour in the sensor.
    pub fn faced(&self) -> Option<Colour> {
        // A target being picked up this tick is no longer faced.
        if self.looking() && self.pick.is_none() {
            self.target.map(|t| t.colour)
        } else {
            None
        }
    }

    /// Reset the outputs before a tick.
    pub fn clear_outputs(&mut self) {
        self.motion = None;
        self.pick = None;
        self.place = false;
        self.responded = false;
        self.eavesdropped = false;
        self.avoiding = false;
    }
}
