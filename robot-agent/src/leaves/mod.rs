//! The registry's leaf semantics over one agent's parts, by concern (as
//! BehaviorTree.CPP keeps node folders): `safety`, `motion`, `targets`,
//! `radio`, `knowledge`, one function per leaf. `Leaves for Ctx` names every
//! leaf of the registry once (no fall-through), so a leaf added to the
//! registry (`ikt_bt::tree`, `leaf_table!`) does not compile without its
//! meaning here.

mod knowledge;
mod motion;
mod radio;
mod safety;
mod targets;

use crate::agent::wrap;
use crate::blackboard::PendingQuery;
use crate::blackboard::{AvoidEpisode, Blackboard, Provisional};
use crate::report::Tracked;
use ikt_bt::knowledge::{s_q_for, Buffer, Item, Knowledge, Merge};
use ikt_bt::stringbt;
use ikt_bt::tree::{Act, Cond, Leaves, Status};
use ikt_wire::model::Responders;
use ikt_wire::msg::{AgentSetup, Motion, RadioBody};
use ikt_wire::{Colour, RobotId};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// An avoidance episode ends after this many ticks of movement...
const AVOID_STEPS: u32 = 15;
/// ...or after this many ticks in all.
const AVOID_MAX_TICKS: u64 = 120;

/// Collision sensors within 90 degrees of the heading (sensor 0 is ahead).
const FRONT_SENSORS: [usize; 5] = [6, 7, 0, 1, 2];

/// The registry's leaf semantics over one agent's parts.
pub(crate) struct Ctx<'a> {
    pub(crate) setup: &'a AgentSetup,
    pub(crate) bb: &'a mut Blackboard,
    pub(crate) kn: &'a mut Knowledge,
    pub(crate) buffer: &'a mut Buffer,
    pub(crate) rng: &'a mut ChaCha8Rng,
    pub(crate) report: &'a mut Tracked,
    pub(crate) outgoing: &'a mut Vec<RadioBody>,
    pub(crate) trust: &'a mut crate::trust::Trust,
    pub(crate) id: RobotId,
    /// Leaves evaluated this tick (the work bound the fuzz harnesses check).
    pub(crate) calls: u32,
}

impl Ctx<'_> {
    /// The sum of vectors away from what the collision sensors see, as a heading.
    pub(crate) fn repulsion(&self) -> Option<f64> {
        let p = self.bb.pose;
        let range = self.setup.collision_range;
        let n = self.bb.collision.len() as f64;
        let (mut vx, mut vy) = (0.0f64, 0.0f64);
        for (i, g) in self.bb.collision.iter().enumerate() {
            let g = *g as f64;
            if g.is_finite() {
                let a = p.heading + i as f64 * std::f64::consts::TAU / n;
                let w = (range - g.max(0.0)).max(0.0) / range + 1e-3;
                vx -= a.cos() * w;
                vy -= a.sin() * w;
            }
        }
        (vx != 0.0 || vy != 0.0).then(|| vy.atan2(vx))
    }

    pub(crate) fn head_to(&mut self, x: f64, y: f64) {
        let p = self.bb.pose;
        self.bb.motion = Some(Motion::Heading((y - p.y).atan2(x - p.x)));
    }

    /// Merge received knowledge; a refused item is counted and logged, and the robot goes on.
    pub(crate) fn merge(&mut self, item: &Item) -> bool {
        match self.kn.merge(item) {
            Merge::Merged => true,
            Merge::Known => false,
            Merge::Refused(why) => {
                self.report.add(1, |c| &mut c.rejected_knowledge);
                tracing::debug!(robot = %self.id, "refused knowledge: {why}");
                false
            }
        }
    }

    /// Received knowledge from `from` is now merged: counted if it is
    /// wrong, and its outcome watched (`model.trust`).
    pub(crate) fn learned_from(&mut self, from: Option<RobotId>, item: &Item) {
        if item.misdirects() {
            self.report.add(1, |c| &mut c.wrong_updates);
        }
        self.trust.learned(&self.setup.model, from, item);
    }

    pub(crate) fn free(&self) -> bool {
        !self.bb.waiting()
    }

    pub(crate) fn held_covers(&self, c: Colour) -> bool {
        self.bb.held.as_ref().is_some_and(|h| h.item.colour() == Some(c))
    }

    pub(crate) fn faced_unknown(&self) -> Option<Colour> {
        let c = self.bb.faced()?;
        (!self.kn.knows(&s_q_for(c)) && !self.held_covers(c)).then_some(c)
    }
}

/// The leaves of the control task only: what received knowledge (a held QRA
/// answer) is ticked with. Any other leaf fails here without running, so
/// ticking a held answer can never reach `use_answer` again: the recursion is
/// bounded by the held tree's depth (a stringBT limit) whatever it contains,
/// even if an item were built past `Item::from_wire`'s check.
pub(crate) struct ControlOnly<'c, 'a>(pub(crate) &'c mut Ctx<'a>);

impl Leaves for ControlOnly<'_, '_> {
    fn condition(&mut self, c: Cond) -> bool {
        c.concern().is_control() && self.0.condition(c)
    }

    fn action(&mut self, a: Act) -> Status {
        if a.concern().is_control() {
            self.0.action(a)
        } else {
            self.0.calls += 1;
            Status::Failure
        }
    }
}

impl Leaves for Ctx<'_> {
    // One arm per leaf of the registry, no fall-through: a leaf added to the
    // registry does not compile until it has a meaning here. A condition is
    // a few loads: inlined into the tree's loop, its call was half its cost.
    #[inline(always)]
    fn condition(&mut self, c: Cond) -> bool {
        self.calls += 1;
        match c {
            Cond::ObstacleNear => safety::obstacle_near(self),
            Cond::Waiting => safety::waiting(self),
            Cond::Carrying => targets::carrying(self),
            Cond::AtDestination => targets::at_destination(self),
            Cond::TargetSeen => targets::target_seen(self),
            Cond::TargetIs(c) => targets::target_is(self, c),
            Cond::TargetUnknown => knowledge::target_unknown(self),
            Cond::Querying => radio::querying(self),
            Cond::QueryHeard => radio::query_heard(self),
            Cond::AnswerReceived => radio::answer_received(self),
            Cond::Overheard => radio::overheard(self),
            Cond::BufferNotEmpty => knowledge::buffer_not_empty(self),
            Cond::AnswerHeld => knowledge::answer_held(self),
        }
    }

    fn action(&mut self, a: Act) -> Status {
        self.calls += 1;
        match a {
            Act::Wait => safety::wait(self),
            Act::Avoid => safety::avoid(self),
            Act::RandomWalk => motion::random_walk(self),
            Act::Pick => targets::pick(self),
            Act::MoveToDestination => motion::move_to_destination(self),
            Act::Place => targets::place(self),
            Act::SetDestination(c) => targets::set_destination(self, c),
            Act::Query => radio::query(self),
            Act::Respond => radio::respond(self),
            Act::Update => knowledge::update(self),
            Act::UseAnswer => knowledge::use_answer(self),
            Act::Eavesdrop => knowledge::eavesdrop(self),
            Act::EavesdropUpdate => knowledge::eavesdrop_update(self),
            Act::BufferUpdate => knowledge::buffer_update(self),
        }
    }
}
