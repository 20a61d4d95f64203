//! Every key expression of the project, built and parsed here and nowhere else.
//!
//! Layout (prefix `ikt/<run>/`):
//! `world/sense/<robot>`, `world/act/<robot>`, `world/telemetry`,
//! `radio/<cx>/<cy>/query/<robot>`, `radio/<cx>/<cy>/response/<robot>`
//! (`<cx>/<cy>`: the cell of the sender's position at the send tick, see
//! `cells`), a host hub's batches `hub/<hub>/up` and `hub/<hub>/down`,
//! liveliness `alive/<robot>`, `alive/world` and `alive/hub/<hub>`.

use crate::cells::Cell;
use crate::types::{HubId, RobotId};
use std::fmt;

/// A run name: `[A-Za-z0-9_-]{1,64}`, so that it is one key chunk and no wildcard.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct RunName(String);

impl RunName {
    /// Check and wrap a run name.
    pub fn new(s: &str) -> Result<RunName, String> {
        if s.is_empty() || s.len() > 64 || !s.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') {
            return Err(format!("run name {s:?} must be 1-64 characters of [A-Za-z0-9_-]"));
        }
        Ok(RunName(s.to_string()))
    }
    /// The name as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for RunName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The two kinds of radio message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RadioKind {
    /// A query for an unknown s_q.
    Query,
    /// A response carrying (s_q, T_ka*).
    Response,
}

impl RadioKind {
    fn chunk(self) -> &'static str {
        match self {
            RadioKind::Query => "query",
            RadioKind::Response => "response",
        }
    }
}

/// One concrete key of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Key {
    /// World -> agent sensor sample.
    Sense(RobotId),
    /// Agent -> world action.
    Act(RobotId),
    /// A radio message by `sender` from `cell`.
    Radio {
        /// Query or response.
        kind: RadioKind,
        /// The cell of the sender's position at the send tick.
        cell: Cell,
        /// Who sent it.
        sender: RobotId,
    },
    /// World -> anyone: JSON snapshots.
    Telemetry,
    /// A host hub -> the world: its robots' actions, radio and presence, batched.
    HubUp(HubId),
    /// The world -> a host hub: its robots' samples and the radio of other hosts, batched.
    HubDown(HubId),
}

/// Who a liveliness token stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Presence {
    /// The world-server.
    World,
    /// One robot.
    Robot(RobotId),
    /// A host hub (`ikt host`).
    Hub(HubId),
}

/// A set of keys one subscribes to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Pattern {
    /// Exactly one key.
    Exact(Key),
    /// Every radio message of the run (the world, and an agent before it knows where it is).
    AllRadio,
    /// Every radio message sent from one cell.
    RadioCell(Cell),
    /// Every hub's up batches (the world, when robots come through hubs).
    AllHubUp,
}

impl Pattern {
    /// Does this pattern cover that key?
    pub fn matches(self, key: Key) -> bool {
        match self {
            Pattern::Exact(k) => k == key,
            Pattern::AllRadio => matches!(key, Key::Radio { .. }),
            Pattern::RadioCell(c) => matches!(key, Key::Radio { cell, .. } if cell == c),
            Pattern::AllHubUp => matches!(key, Key::HubUp(_)),
        }
    }
}

/// Builds and parses the key strings of one run.
#[derive(Clone, Debug)]
pub struct Keys {
    run: RunName,
    prefix: String,
}

impl Keys {
    /// The keys of one run.
    pub fn new(run: RunName) -> Keys {
        let prefix = format!("ikt/{run}/");
        Keys { run, prefix }
    }

    /// The run these keys belong to.
    pub fn run(&self) -> &RunName {
        &self.run
    }

    /// The key string of a key.
    pub fn key(&self, k: Key) -> String {
        let p = &self.prefix;
        match k {
            Key::Sense(r) => format!("{p}world/sense/{r}"),
            Key::Act(r) => format!("{p}world/act/{r}"),
            Key::Radio { kind, cell, sender } => format!("{p}radio/{}/{}/{}/{sender}", cell.x, cell.y, kind.chunk()),
            Key::Telemetry => format!("{p}world/telemetry"),
            Key::HubUp(h) => format!("{p}hub/{h}/up"),
            Key::HubDown(h) => format!("{p}hub/{h}/down"),
        }
    }

    /// The key expression of a pattern.
    pub fn pattern(&self, p: Pattern) -> String {
        match p {
            Pattern::Exact(k) => self.key(k),
            Pattern::AllRadio => format!("{}radio/**", self.prefix),
            Pattern::RadioCell(c) => format!("{}radio/{}/{}/**", self.prefix, c.x, c.y),
            Pattern::AllHubUp => format!("{}hub/*/up", self.prefix),
        }
    }

    /// Every radio key of one sender, from any cell and of either kind
    /// (what robot r may publish under the access rules).
    pub fn radio_from(&self, r: RobotId) -> String {
        // radio/<cx>/<cy>/<kind>/<sender>, as `key` builds it.
        format!("{}radio/*/*/*/{r}", self.prefix)
    }

    /// Every key of the run (what the world may do under the access rules).
    pub fn whole_run(&self) -> String {
        format!("{}**", self.prefix)
    }

    /// The liveliness key of a participant.
    pub fn presence(&self, p: Presence) -> String {
        match p {
            Presence::World => format!("{}alive/world", self.prefix),
            Presence::Robot(r) => format!("{}alive/{r}", self.prefix),
            Presence::Hub(h) => format!("{}alive/hub/{h}", self.prefix),
        }
    }

    /// Every liveliness token of the run (robots, the world, hubs).
    pub fn all_presence(&self) -> String {
        format!("{}alive/**", self.prefix)
    }

    /// Parse a key of this run; `None` for anything foreign or malformed.
    pub fn parse(&self, s: &str) -> Option<Key> {
        let rest = s.strip_prefix(self.prefix.as_str())?;
        // On the receive path: the parts go on the stack, not in a Vec.
        let mut parts = [""; 7];
        let mut n = 0;
        for (slot, part) in parts.iter_mut().zip(rest.splitn(7, '/')) {
            *slot = part;
            n += 1;
        }
        match &parts[..n] {
            ["world", "sense", r] => parse_robot(r).map(Key::Sense),
            ["world", "act", r] => parse_robot(r).map(Key::Act),
            ["world", "telemetry"] => Some(Key::Telemetry),
            ["hub", h, "up"] => parse_canonical(h).map(|h| Key::HubUp(HubId(h))),
            ["hub", h, "down"] => parse_canonical(h).map(|h| Key::HubDown(HubId(h))),
            ["radio", cx, cy, kind, r] => {
                let kind = match *kind {
                    "query" => RadioKind::Query,
                    "response" => RadioKind::Response,
                    _ => return None,
                };
                let cell = Cell { x: parse_canonical(cx)?, y: parse_canonical(cy)? };
                Some(Key::Radio { kind, cell, sender: parse_robot(r)? })
            }
            _ => None,
        }
    }

    /// Parse a liveliness key of this run.
    pub fn parse_presence(&self, s: &str) -> Option<Presence> {
        let rest = s.strip_prefix(self.prefix.as_str())?.strip_prefix("alive/")?;
        if rest == "world" {
            Some(Presence::World)
        } else if let Some(h) = rest.strip_prefix("hub/") {
            parse_canonical(h).map(|h| Presence::Hub(HubId(h)))
        } else {
            parse_robot(rest).map(Presence::Robot)
        }
    }
}

/// Canonical decimal only, so that one robot (or cell) has one key.
fn parse_canonical<T: std::str::FromStr>(s: &str) -> Option<T> {
    if s.is_empty() || (s.len() > 1 && s.starts_with('0')) || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

fn parse_robot(s: &str) -> Option<RobotId> {
    parse_canonical(s).map(RobotId)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn radio(kind: RadioKind, x: u32, y: u32, r: u16) -> Key {
        Key::Radio { kind, cell: Cell { x, y }, sender: RobotId(r) }
    }

    #[test]
    fn every_key_round_trips_and_foreign_keys_do_not_parse() {
        let k = Keys::new(RunName::new("trial-1").unwrap());
        for key in [
            Key::Sense(RobotId(0)),
            Key::Act(RobotId(39)),
            radio(RadioKind::Query, 0, 0, 7),
            radio(RadioKind::Response, 12, 4_000_000, 65535),
            Key::Telemetry,
            Key::HubUp(HubId(0)),
            Key::HubDown(HubId(400)),
        ] {
            assert_eq!(k.parse(&k.key(key)), Some(key), "{}", k.key(key));
        }
        assert_eq!(k.key(Key::Sense(RobotId(3))), "ikt/trial-1/world/sense/3");
        assert_eq!(k.key(radio(RadioKind::Query, 2, 5, 9)), "ikt/trial-1/radio/2/5/query/9");
        assert_eq!(k.pattern(Pattern::AllRadio), "ikt/trial-1/radio/**");
        assert_eq!(k.pattern(Pattern::RadioCell(Cell { x: 2, y: 5 })), "ikt/trial-1/radio/2/5/**");
        for bad in [
            "ikt/other/world/sense/3",
            "ikt/trial-1/world/sense/03",
            "ikt/trial-1/world/sense/x",
            "ikt/trial-1/world/sense/3/4",
            "ikt/trial-1/world/telemetry/3",
            "ikt/trial-1/radio/gossip/3",
            "ikt/trial-1/radio/query/3",
            "ikt/trial-1/radio/1/2/gossip/3",
            "ikt/trial-1/radio/01/2/query/3",
            "ikt/trial-1/radio/1/-2/query/3",
            "ikt/trial-1/radio/1/2/query/3/4",
            "ikt/trial-1/radio/1/99999999999/query/3",
            "ikt/trial-1/world/sense/70000",
            "ikt/trial-1/hub/01/up",
            "ikt/trial-1/hub/1/sideways",
            "ikt/trial-1/hub/1/up/2",
        ] {
            assert_eq!(k.parse(bad), None, "{bad}");
        }
        assert_eq!(k.parse_presence(&k.presence(Presence::World)), Some(Presence::World));
        assert_eq!(k.parse_presence(&k.presence(Presence::Robot(RobotId(5)))), Some(Presence::Robot(RobotId(5))));
        assert_eq!(k.parse_presence(&k.presence(Presence::Hub(HubId(40)))), Some(Presence::Hub(HubId(40))));
        assert_eq!(k.presence(Presence::Hub(HubId(40))), "ikt/trial-1/alive/hub/40");
        assert_eq!(k.key(Key::HubUp(HubId(40))), "ikt/trial-1/hub/40/up");
        assert_eq!(k.parse_presence("ikt/trial-1/alive/hub/040"), None);
        assert!(RunName::new("a/b").is_err());
        assert!(RunName::new("*").is_err());
        assert!(RunName::new("").is_err());
    }

    #[test]
    fn patterns_match_their_keys() {
        let c = Cell { x: 1, y: 1 };
        assert!(Pattern::AllRadio.matches(radio(RadioKind::Query, 1, 1, 1)));
        assert!(Pattern::AllRadio.matches(radio(RadioKind::Response, 9, 0, 1)));
        assert!(!Pattern::AllRadio.matches(Key::Sense(RobotId(1))));
        assert!(Pattern::AllHubUp.matches(Key::HubUp(HubId(7))));
        assert!(!Pattern::AllHubUp.matches(Key::HubDown(HubId(7))));
        assert!(Pattern::RadioCell(c).matches(radio(RadioKind::Response, 1, 1, 4)));
        assert!(!Pattern::RadioCell(c).matches(radio(RadioKind::Response, 1, 2, 4)));
        assert!(Pattern::Exact(Key::Act(RobotId(2))).matches(Key::Act(RobotId(2))));
        assert!(!Pattern::Exact(Key::Act(RobotId(2))).matches(Key::Act(RobotId(3))));
    }
}
