//! Every counter of a run, declared once.
//!
//! Each entry of the `counters!` table below is one counter: its doc (what it
//! counts), its name (the field, the `timeseries.csv` column, the telemetry
//! key and the sweep metric), its place in `summary.json` (a path such as
//! `updates/query`), its plot label, who counts it and whether its value
//! depends on the process layout. Everything else —
//! the agent's report on the wire, the world's sum over the robots, the
//! summary, the time series, telemetry, sweep aggregates and plot labels — is
//! derived from this table. Adding a counter is one line here plus the place
//! that increments it.

use serde::{Deserialize, Serialize};

/// Who may count a counter. The world keeps only the agent-counted fields of
/// a robot's report, so a robot cannot inflate what only the world measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CountedBy {
    /// The agents (summed over the robots by the world).
    Agent,
    /// The world-server only.
    World,
    /// Both: the world adds its own count to the agents' sum.
    Both,
}

/// One counter's entry in the table.
#[derive(Clone, Copy, Debug)]
pub struct Counter {
    /// Field, time-series column, telemetry key and sweep metric name.
    pub name: &'static str,
    /// Place in `summary.json`: object keys separated by `/`.
    pub path: &'static str,
    /// A short label (plot axes and legends).
    pub label: &'static str,
    /// What it counts (one line).
    pub doc: &'static str,
    /// Who counts it.
    pub counted_by: CountedBy,
    /// True when the value depends on the process layout or the transport
    /// (not part of the determinism contract: kept out of `timeseries.csv`
    /// and ignored by `comparable` summaries).
    pub layout_dependent: bool,
    /// Read it.
    pub get: fn(&Counters) -> u64,
    /// Write it.
    pub set: fn(&mut Counters, u64),
}

macro_rules! counters {
    ($( #[doc = $doc:literal] $name:ident = $path:literal, $label:literal, $by:ident $(, $layout:ident)? ; )*) => {
        /// The run's counters: cumulative counts (and two buffer gauges),
        /// one field per entry of [`Counters::ALL`]. The agent sends its own
        /// in every report; the world sums them and adds its own.
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
        pub struct Counters {
            $( #[doc = $doc] pub $name: u64, )*
        }

        impl Counters {
            /// The table: every counter in declaration order.
            pub const ALL: &'static [Counter] = &[
                $( Counter {
                    name: stringify!($name),
                    path: $path,
                    label: $label,
                    doc: $doc.trim_ascii(),
                    counted_by: CountedBy::$by,
                    layout_dependent: counters!(@layout $($layout)?),
                    get: |c| c.$name,
                    set: |c, v| c.$name = v,
                }, )*
            ];

            /// The counters as a robot may report them: world-only fields zeroed.
            pub fn counted_by_agent(mut self) -> Counters {
                $( if matches!(CountedBy::$by, CountedBy::World) { self.$name = 0; } )*
                self
            }

            /// Add `other` field by field (saturating: a lying robot cannot wrap a sum).
            pub fn add(&mut self, other: &Counters) {
                $( self.$name = self.$name.saturating_add(other.$name); )*
            }
        }
    };
    (@layout layout) => { true };
    (@layout) => { false };
}

counters! {
    /// Queries broadcast (n_q).
    queries = "queries", "queries", Agent;
    /// Repeats of a waiting query (`model.query = "open"`); not counted in `queries`.
    queries_repeated = "queries_repeated", "queries repeated", Agent;
    /// Responses sent to other robots' queries.
    responses = "responses", "responses", Agent;
    /// Queries that got at least one response.
    effective_queries = "effective_queries", "effective queries", Agent;
    /// Sub-trees learned from a response to the robot's own query.
    updates_query = "updates/query", "updates: query (Q)", Agent;
    /// Sub-trees learned from an overheard response (EU, EBU).
    updates_eavesdrop = "updates/eavesdrop", "updates: eavesdrop (EU)", Agent;
    /// Sub-trees learned from the eavesdrop buffer (EBU).
    updates_buffer = "updates/buffer", "updates: buffer (EBU)", Agent;
    /// Sub-trees learned, every source (n_u).
    updates_total = "updates/total", "updates, total", Agent;
    /// Overheard responses held in the buffers now (a gauge).
    buffer_messages = "buffer/messages", "messages in the buffers", Agent;
    /// Bytes held in the buffers now (a gauge).
    buffer_bytes = "buffer/bytes", "bytes in the buffers", Agent;
    /// Radio messages sent.
    radio_sent = "radio/sent", "radio messages sent", Agent;
    /// Radio messages heard (the world's radio model said so).
    radio_heard = "radio/heard", "radio messages heard", Agent;
    /// Radio bytes sent.
    radio_bytes = "radio/bytes", "radio bytes sent", Agent;
    /// Radio messages the transport handed to agents (what the cell subscriptions cost).
    radio_delivered = "radio/delivered", "radio messages delivered", Agent, layout;
    /// Radio messages the world refused (a key naming another sender or cell, a wrong tick or sequence number).
    radio_rejected = "radio/rejected", "radio messages refused by the world", World;
    /// Radio messages agents dropped unread (outside the ticks that matter, or past the inbox bound).
    radio_dropped = "radio/dropped", "radio messages dropped unread", Agent;
    /// Copies of a radio message (tick, sender, sequence) an agent already held, dropped as they arrived.
    radio_duplicates = "radio/duplicates", "radio copies dropped", Agent, layout;
    /// Radio messages an agent with a full inbox dropped to make room for a sender holding less (fair share).
    radio_evicted = "radio/evicted", "radio messages evicted", Agent, layout;
    /// Radio messages the world expected a robot to hear that did not arrive.
    missing_radio = "missing_radio", "radio messages missing", Agent;
    /// Messages that could not be decoded (by the world or an agent).
    decode_errors = "decode_errors", "decode errors", Both;
    /// Received sub-trees refused (unparseable, not a Sequence, or over the size bounds).
    rejected_knowledge = "rejected_knowledge", "sub-trees refused", Agent;
    /// Sub-trees merged that take their colour anywhere but its own zone (whoever sent them).
    wrong_updates = "trust/wrong_updates", "wrong updates", Agent;
    /// Merged sub-trees taken back because their outcome failed (`model.trust`).
    reverted_updates = "trust/reverted_updates", "updates reverted", Agent;
    /// Well-formed answers not taken because the trust model did not believe their sender (yet).
    answers_disbelieved = "trust/disbelieved", "answers disbelieved", Agent;
    /// Targets put down in a zone of another colour.
    wrong_deliveries = "trust/wrong_deliveries", "wrong deliveries", World;
    /// Messages on the run's keys that the transport could not parse as a key of the run.
    foreign_messages = "foreign_messages", "foreign messages", World;
    /// Actions of live robots that missed the tick's deadline (the world went on without them).
    deadline_misses = "deadline_misses", "deadline misses", World;
    /// Robots recorded dead for missing `timing.strikes` deadlines in a row (hung, token kept).
    struck_out = "struck_out", "robots struck out", World, layout;
    /// Presence or actions of robots already recorded dead, refused (a dead robot never rejoins).
    rejoins_refused = "rejoins_refused", "rejoins refused", World, layout;
}

impl Counters {
    /// The entry named `name`.
    pub fn find(name: &str) -> Option<&'static Counter> {
        Counters::ALL.iter().find(|c| c.name == name)
    }

    /// The value of the counter named `name`.
    pub fn get(&self, name: &str) -> Option<u64> {
        Counters::find(name).map(|c| (c.get)(self))
    }

    /// Record `n` sub-trees learned from `source` (and in the total).
    pub fn learned(&mut self, source: Source, n: u64) {
        let field = match source {
            Source::Query => &mut self.updates_query,
            Source::Eavesdrop => &mut self.updates_eavesdrop,
            Source::Buffer => &mut self.updates_buffer,
        };
        *field = field.saturating_add(n);
        self.updates_total = self.updates_total.saturating_add(n);
    }
}

/// Where a learned sub-tree came from (the paper's "Q", "EU", "EBU" updates).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// A response to the robot's own query.
    Query,
    /// An overheard response, used at once.
    Eavesdrop,
    /// An overheard response kept in the buffer and used later.
    Buffer,
}

/// `summary.json`'s nesting of the counters: `Counters` as a map whose keys
/// follow each counter's `path`. Used with `#[serde(flatten, with = ...)]`;
/// a counter missing from a file (an older summary) reads as 0.
pub mod nested {
    use super::Counters;
    use serde::ser::SerializeMap;
    use serde::{Deserialize, Deserializer, Serializer};
    use serde_json::{Map, Value};

    /// The counters as nested JSON objects.
    pub fn to_json(c: &Counters) -> Map<String, Value> {
        let mut root = Map::new();
        for e in Counters::ALL {
            let mut at = &mut root;
            let mut parts = e.path.split('/').peekable();
            while let Some(p) = parts.next() {
                if parts.peek().is_none() {
                    at.insert(p.to_string(), Value::from((e.get)(c)));
                    break;
                }
                let next = at.entry(p.to_string()).or_insert_with(|| Value::Object(Map::new()));
                if !next.is_object() {
                    *next = Value::Object(Map::new());
                }
                let Value::Object(m) = next else { break };
                at = m;
            }
        }
        root
    }

    /// The counters read back from nested JSON objects.
    pub fn from_json(v: &Value) -> Counters {
        let mut c = Counters::default();
        for e in Counters::ALL {
            let pointer = format!("/{}", e.path);
            if let Some(n) = v.pointer(&pointer).and_then(Value::as_u64) {
                (e.set)(&mut c, n);
            }
        }
        c
    }

    /// Serialize as the nested map (for `serde(with)`).
    pub fn serialize<S: Serializer>(c: &Counters, s: S) -> Result<S::Ok, S::Error> {
        let m = to_json(c);
        let mut map = s.serialize_map(Some(m.len()))?;
        for (k, v) in &m {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }

    /// Deserialize from the nested map (for `serde(with)`).
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Counters, D::Error> {
        let m = Map::<String, Value>::deserialize(d)?;
        Ok(from_json(&Value::Object(m)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    #[test]
    fn names_are_unique_and_paths_do_not_clash() {
        let mut names: Vec<_> = Counters::ALL.iter().map(|c| c.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Counters::ALL.len());
        // No path is a prefix object of another's leaf.
        for a in Counters::ALL {
            for b in Counters::ALL {
                assert!(!b.path.starts_with(&format!("{}/", a.path)), "{} under {}", b.path, a.path);
            }
        }
    }

    #[test]
    fn every_getter_reads_its_own_field() {
        for (i, e) in Counters::ALL.iter().enumerate() {
            let mut c = Counters::default();
            (e.set)(&mut c, i as u64 + 1);
            for (j, f) in Counters::ALL.iter().enumerate() {
                assert_eq!((f.get)(&c), if i == j { i as u64 + 1 } else { 0 }, "{} vs {}", e.name, f.name);
            }
        }
    }

    #[test]
    fn nested_json_round_trips_and_keeps_the_summary_layout() {
        let mut c = Counters::default();
        for (i, e) in Counters::ALL.iter().enumerate() {
            (e.set)(&mut c, 10 + i as u64);
        }
        let j = Value::Object(nested::to_json(&c));
        assert_eq!(j["updates"]["query"], c.updates_query);
        assert_eq!(j["radio"]["sent"], c.radio_sent);
        assert_eq!(j["queries"], c.queries);
        for e in Counters::ALL {
            assert_eq!(j.pointer(&format!("/{}", e.path)).and_then(Value::as_u64), Some((e.get)(&c)), "{}", e.name);
        }
        assert_eq!(nested::from_json(&j), c);
        // An older file without some counters reads them as 0.
        let old = serde_json::json!({ "queries": 5, "updates": { "total": 2 } });
        let o = nested::from_json(&old);
        assert_eq!((o.queries, o.updates_total, o.radio_sent), (5, 2, 0));
    }

    #[test]
    fn a_robot_cannot_report_what_only_the_world_counts() {
        let c =
            Counters { foreign_messages: 9, radio_rejected: 3, decode_errors: 2, queries: 1, ..Counters::default() };
        let a = c.counted_by_agent();
        assert_eq!((a.foreign_messages, a.radio_rejected, a.decode_errors, a.queries), (0, 0, 2, 1));
    }

    #[test]
    fn sums_saturate() {
        let mut a = Counters { queries: u64::MAX - 1, ..Counters::default() };
        a.add(&Counters { queries: 5, responses: 2, ..Counters::default() });
        assert_eq!((a.queries, a.responses), (u64::MAX, 2));
    }

    #[test]
    fn learned_counts_the_source_and_the_total() {
        let mut c = Counters::default();
        c.learned(Source::Query, 1);
        c.learned(Source::Buffer, 2);
        assert_eq!((c.updates_query, c.updates_eavesdrop, c.updates_buffer, c.updates_total), (1, 0, 2, 3));
    }
}
