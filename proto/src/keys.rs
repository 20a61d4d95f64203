//! Every key expression of the project, built and parsed here and nowhere else.
//!
//! Layout (prefix `ikt/<run>/`):
//! `world/sense/<robot>`, `world/act/<robot>`, `radio/query/<robot>`,
//! `radio/response/<robot>`, `world/telemetry`, liveliness `alive/<robot>` and
//! `alive/world`.

use crate::types::RobotId;
use std::fmt;

/// A run name: `[A-Za-z0-9_-]{1,64}`, so that it is one key chunk and no wildcard.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct RunName(String);

impl RunName {
    pub fn new(s: &str) -> Result<RunName, String> {
        if s.is_empty() || s.len() > 64 || !s.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') {
            return Err(format!("run name {s:?} must be 1-64 characters of [A-Za-z0-9_-]"));
        }
        Ok(RunName(s.to_string()))
    }
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for RunName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// One concrete key of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Key {
    Sense(RobotId),
    Act(RobotId),
    Query(RobotId),
    Response(RobotId),
    Telemetry,
}

/// Who a liveliness token stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Presence {
    World,
    Robot(RobotId),
}

/// A set of keys one subscribes to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Pattern {
    Exact(Key),
    /// Every radio message of the run (queries and responses).
    AllRadio,
}

impl Pattern {
    pub fn matches(self, key: Key) -> bool {
        match self {
            Pattern::Exact(k) => k == key,
            Pattern::AllRadio => matches!(key, Key::Query(_) | Key::Response(_)),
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
    pub fn new(run: RunName) -> Keys {
        let prefix = format!("ikt/{run}/");
        Keys { run, prefix }
    }

    pub fn run(&self) -> &RunName {
        &self.run
    }

    pub fn key(&self, k: Key) -> String {
        let p = &self.prefix;
        match k {
            Key::Sense(r) => format!("{p}world/sense/{r}"),
            Key::Act(r) => format!("{p}world/act/{r}"),
            Key::Query(r) => format!("{p}radio/query/{r}"),
            Key::Response(r) => format!("{p}radio/response/{r}"),
            Key::Telemetry => format!("{p}world/telemetry"),
        }
    }

    pub fn pattern(&self, p: Pattern) -> String {
        match p {
            Pattern::Exact(k) => self.key(k),
            Pattern::AllRadio => format!("{}radio/**", self.prefix),
        }
    }

    pub fn presence(&self, p: Presence) -> String {
        match p {
            Presence::World => format!("{}alive/world", self.prefix),
            Presence::Robot(r) => format!("{}alive/{r}", self.prefix),
        }
    }

    /// Every liveliness token of the run.
    pub fn all_presence(&self) -> String {
        format!("{}alive/*", self.prefix)
    }

    /// Parse a key of this run; `None` for anything foreign or malformed.
    pub fn parse(&self, s: &str) -> Option<Key> {
        let rest = s.strip_prefix(self.prefix.as_str())?;
        let mut parts = rest.split('/');
        let (a, b, c) = (parts.next()?, parts.next()?, parts.next());
        if parts.next().is_some() {
            return None;
        }
        let robot = |c: Option<&str>| c.and_then(parse_robot);
        match (a, b) {
            ("world", "sense") => robot(c).map(Key::Sense),
            ("world", "act") => robot(c).map(Key::Act),
            ("radio", "query") => robot(c).map(Key::Query),
            ("radio", "response") => robot(c).map(Key::Response),
            ("world", "telemetry") if c.is_none() => Some(Key::Telemetry),
            _ => None,
        }
    }

    pub fn parse_presence(&self, s: &str) -> Option<Presence> {
        let rest = s.strip_prefix(self.prefix.as_str())?.strip_prefix("alive/")?;
        if rest == "world" {
            Some(Presence::World)
        } else {
            parse_robot(rest).map(Presence::Robot)
        }
    }
}

fn parse_robot(s: &str) -> Option<RobotId> {
    // Canonical decimal only, so that one robot has one key.
    if s.is_empty() || (s.len() > 1 && s.starts_with('0')) || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok().map(RobotId)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_round_trips_and_foreign_keys_do_not_parse() {
        let k = Keys::new(RunName::new("trial-1").unwrap());
        for key in [
            Key::Sense(RobotId(0)),
            Key::Act(RobotId(39)),
            Key::Query(RobotId(7)),
            Key::Response(RobotId(65535)),
            Key::Telemetry,
        ] {
            assert_eq!(k.parse(&k.key(key)), Some(key), "{}", k.key(key));
        }
        assert_eq!(k.key(Key::Sense(RobotId(3))), "ikt/trial-1/world/sense/3");
        assert_eq!(k.pattern(Pattern::AllRadio), "ikt/trial-1/radio/**");
        for bad in [
            "ikt/other/world/sense/3",
            "ikt/trial-1/world/sense/03",
            "ikt/trial-1/world/sense/x",
            "ikt/trial-1/world/sense/3/4",
            "ikt/trial-1/world/telemetry/3",
            "ikt/trial-1/radio/gossip/3",
            "ikt/trial-1/world/sense/70000",
        ] {
            assert_eq!(k.parse(bad), None, "{bad}");
        }
        assert_eq!(k.parse_presence(&k.presence(Presence::World)), Some(Presence::World));
        assert_eq!(k.parse_presence(&k.presence(Presence::Robot(RobotId(5)))), Some(Presence::Robot(RobotId(5))));
        assert!(RunName::new("a/b").is_err());
        assert!(RunName::new("*").is_err());
        assert!(RunName::new("").is_err());
    }

    #[test]
    fn patterns_match_their_keys() {
        assert!(Pattern::AllRadio.matches(Key::Query(RobotId(1))));
        assert!(Pattern::AllRadio.matches(Key::Response(RobotId(1))));
        assert!(!Pattern::AllRadio.matches(Key::Sense(RobotId(1))));
        assert!(Pattern::Exact(Key::Act(RobotId(2))).matches(Key::Act(RobotId(2))));
        assert!(!Pattern::Exact(Key::Act(RobotId(2))).matches(Key::Act(RobotId(3))));
    }
}
