//! A robot's part of a checkpoint: its whole state as it begins the
//! checkpoint's tick, with the radio it heard for that tick, so that a robot
//! restored from it steps that tick exactly as the original did. Encoded with
//! postcard; trees and items are kept as stringBT and read back through the
//! checks received knowledge meets (a restored state is bytes off the network).

use crate::blackboard::Blackboard;
use crate::trust::Trust;
use ikt_bt::knowledge::{self, Buffer, SavedKnowledge};
use ikt_wire::msg::{AgentSetup, Radio, Report, MAX_AGENT_STATE};
use ikt_wire::RobotId;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Bumped whenever the saved layout changes (the checkpoint file names the
/// protocol version too; this guards the agent's own part).
pub(crate) const FORMAT: u8 = 2;

/// What an agent keeps. Field order is the encoding: `SavedRef` below writes
/// the same fields from borrows.
#[derive(Deserialize)]
pub(crate) struct Saved {
    pub format: u8,
    pub id: RobotId,
    pub tick: u64,
    pub setup: AgentSetup,
    pub last_done: Option<u64>,
    pub tree_sent: Option<u64>,
    pub leaf_calls: u32,
    pub report: Report,
    pub report_changed: bool,
    pub knowledge: SavedKnowledge,
    pub buffer: Buffer,
    pub bb: Blackboard,
    pub rng: ChaCha8Rng,
    pub trust: Trust,
    pub heard: Vec<Radio>,
}

/// `Saved`, written from the agent's own fields without copying them.
#[derive(Serialize)]
pub(crate) struct SavedRef<'a> {
    pub format: u8,
    pub id: RobotId,
    pub tick: u64,
    pub setup: &'a AgentSetup,
    pub last_done: Option<u64>,
    pub tree_sent: Option<u64>,
    pub leaf_calls: u32,
    pub report: &'a Report,
    pub report_changed: bool,
    pub knowledge: SavedKnowledge,
    pub buffer: &'a Buffer,
    pub bb: &'a Blackboard,
    pub rng: &'a ChaCha8Rng,
    pub trust: &'a Trust,
    pub heard: &'a [Radio],
}

impl SavedRef<'_> {
    /// The bytes, or None when they pass `MAX_AGENT_STATE` (the world then
    /// takes its checkpoint a tick later).
    pub fn encode(&self) -> Option<Vec<u8>> {
        let bytes = postcard::to_allocvec(self).ok()?;
        (bytes.len() <= MAX_AGENT_STATE).then_some(bytes)
    }
}

/// Why a saved state was refused (the robot then leaves the run, as with a bad setup).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Refused {
    /// Not a state this build wrote.
    Undecodable(String),
    /// Written by another format of this file.
    Format(u8),
    /// Another robot's, or another tick's.
    NotOurs {
        /// Whose it says it is.
        id: RobotId,
        /// Its tick.
        tick: u64,
    },
    /// A bound it must keep (the setup's rules, the buffer's, the inbox's).
    Bound(String),
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refused::Undecodable(e) => write!(f, "the saved state does not decode: {e}"),
            Refused::Format(v) => write!(f, "the saved state is of format {v}, this robot reads {FORMAT}"),
            Refused::NotOurs { id, tick } => write!(f, "the saved state is robot {id}'s of tick {tick}"),
            Refused::Bound(e) => write!(f, "the saved state breaks a bound: {e}"),
        }
    }
}

/// Read a saved state for robot `id` at `tick`: decoded, and every bound checked.
pub(crate) fn decode(bytes: &[u8], id: RobotId, tick: u64) -> Result<Saved, Refused> {
    if bytes.len() > MAX_AGENT_STATE {
        return Err(Refused::Bound(format!("{} bytes, at most {MAX_AGENT_STATE}", bytes.len())));
    }
    let s: Saved = match postcard::from_bytes(bytes) {
        Ok(s) => s,
        // The format byte comes first: name it when that is what differs.
        Err(e) => {
            return Err(match bytes.first() {
                Some(&v) if v != FORMAT => Refused::Format(v),
                _ => Refused::Undecodable(e.to_string()),
            })
        }
    };
    if s.format != FORMAT {
        return Err(Refused::Format(s.format));
    }
    if (s.id, s.tick) != (id, tick) {
        return Err(Refused::NotOurs { id: s.id, tick: s.tick });
    }
    s.setup.validate().map_err(|e| Refused::Bound(e.to_string()))?;
    if s.buffer.len() > knowledge::MAX_BUFFERED || s.buffer.bytes() > knowledge::MAX_BUFFERED_BYTES {
        return Err(Refused::Bound("the eavesdrop buffer is over its bounds".into()));
    }
    if s.heard.len() > crate::agent::MAX_INBOX || s.bb.recent_queries.len() > crate::blackboard::MAX_RECENT_QUERIES {
        return Err(Refused::Bound("more radio or queries than an agent holds".into()));
    }
    if !s.trust.within_bounds() {
        return Err(Refused::Bound("more trust records than an agent keeps".into()));
    }
    Ok(s)
}
