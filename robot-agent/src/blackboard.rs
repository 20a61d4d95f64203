//! The state manager: what the robot knows of itself and its surroundings,
//! fed by sensor samples and radio messages, read by the behavior tree.

use crate::knowledge::{CondSeq, Item};
use ikt_proto::msg::{Motion, Pose, SeenTarget, COLLISION_SENSORS};
use ikt_proto::{Colour, RobotId};

/// A query this robot launched and waits an answer for.
#[derive(Clone, Debug)]
pub struct PendingQuery {
    pub s_q: CondSeq,
    pub until: u64,
    /// The target faced when asking (QRA `per_target` forgets the answer with it).
    pub target: Option<u32>,
    /// The tick it was first sent (`query = "open"` repeats it after that).
    pub sent: u64,
}

/// `responders = "first"`: the pauses this robot took for answering, kept
/// provisional until the next tick shows whether a lower-id robot answered too.
#[derive(Clone, Debug)]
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

/// QRA: an answer held for the target at hand, not merged.
#[derive(Clone, Debug)]
pub struct Held {
    pub item: Item,
    /// Tick after which it is forgotten (the original's memory variant);
    /// `None` = forgotten once used.
    pub until: Option<u64>,
    /// The target it was asked for.
    pub target: Option<u32>,
}

/// Collision avoidance in progress: one heading, held until clear.
#[derive(Clone, Copy, Debug)]
pub struct AvoidEpisode {
    pub heading: f64,
    pub moved: u32,
    pub started: u64,
}

#[derive(Clone, Debug, Default)]
pub struct Blackboard {
    pub tick: u64,
    pub pose: Pose,
    /// Pose at the previous tick: where this robot was when the radio
    /// messages it handles now were sent.
    pub prev_pose: Pose,
    pub target: Option<SeenTarget>,
    pub collision: [f32; COLLISION_SENSORS],
    pub zone: Option<Colour>,
    pub carrying: Option<Colour>,
    pub dest: Option<Colour>,
    pub wait_until: u64,
    pub no_look_until: u64,
    pub teach_until: u64,
    pub query: Option<PendingQuery>,
    /// Queries heard this tick: (querier, s_q).
    pub heard_queries: Vec<(RobotId, CondSeq)>,
    /// The answer addressed to this robot, received this tick.
    pub answer: Option<Item>,
    pub held: Option<Held>,
    /// Answers sent last tick whose pause may still be lifted (`responders = "first"`).
    pub provisional: Option<Provisional>,
    /// Queries heard lately: (querier, s_q, tick heard), newest last, bounded.
    pub recent_queries: Vec<(RobotId, CondSeq, u64)>,
    /// Responses to others overheard this tick.
    pub overheard: Vec<Item>,
    pub walk: Option<(f64, f64, u64)>,
    pub avoid: Option<AvoidEpisode>,
    pub placed_last_tick: bool,
    // Outputs of this tick.
    pub motion: Option<Motion>,
    pub pick: Option<u32>,
    pub place: bool,
    pub responded: bool,
    pub eavesdropped: bool,
    pub avoiding: bool,
}

impl Blackboard {
    pub fn waiting(&self) -> bool {
        self.tick < self.wait_until || self.query.is_some()
    }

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

    pub fn clear_outputs(&mut self) {
        self.motion = None;
        self.pick = None;
        self.place = false;
        self.responded = false;
        self.eavesdropped = false;
        self.avoiding = false;
    }
}
