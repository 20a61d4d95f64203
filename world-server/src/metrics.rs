//! Metrics of a trial: a time-series row every 100 ticks and the summary,
//! aggregated from the world's own counts and the agents' reports.

use ikt_proto::msg::{Report, RobotState};
use serde::{Deserialize, Serialize};

/// One row of `timeseries.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Row {
    pub tick: u64,
    pub red: u32,
    pub green: u32,
    pub yellow: u32,
    pub blue: u32,
    pub total: u32,
    pub queries: u64,
    pub responses: u64,
    pub effective_queries: u64,
    pub updates_query: u64,
    pub updates_eavesdrop: u64,
    pub updates_buffer: u64,
    pub updates_total: u64,
    pub level0: u32,
    pub level1: u32,
    pub level2: u32,
    pub level3: u32,
    pub level4: u32,
    pub random_walk: u32,
    pub querying: u32,
    pub responding: u32,
    pub eavesdropping: u32,
    pub carrying: u32,
    pub waiting: u32,
    pub avoiding: u32,
    pub buffer_messages: u64,
    pub buffer_bytes: u64,
    pub radio_sent: u64,
    pub radio_heard: u64,
    pub radio_bytes: u64,
    pub decode_errors: u64,
    pub dead: u32,
}

/// Sums of the agents' cumulative reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Totals {
    pub queries: u64,
    pub responses: u64,
    pub effective_queries: u64,
    pub updates_query: u64,
    pub updates_eavesdrop: u64,
    pub updates_buffer: u64,
    pub rejected_knowledge: u64,
    pub decode_errors: u64,
    pub missing_radio: u64,
    pub delivered: u64,
    pub dropped_radio: u64,
    pub heard: u64,
    pub sent: u64,
    pub bytes_sent: u64,
    pub buffer_len: u64,
    pub buffer_bytes: u64,
    pub levels: [u32; 5],
}

impl Totals {
    pub fn add(&mut self, r: &Report) {
        self.queries += r.queries;
        self.responses += r.responses;
        self.effective_queries += r.effective_queries;
        self.updates_query += r.updates_query;
        self.updates_eavesdrop += r.updates_eavesdrop;
        self.updates_buffer += r.updates_buffer;
        self.rejected_knowledge += r.rejected_knowledge;
        self.decode_errors += r.decode_errors;
        self.missing_radio += r.missing_radio;
        self.delivered += r.delivered;
        self.dropped_radio += r.dropped_radio;
        self.heard += r.heard;
        self.sent += r.sent;
        self.bytes_sent += r.bytes_sent;
        self.buffer_len += r.buffer_len as u64;
        self.buffer_bytes += r.buffer_bytes as u64;
        self.levels[r.known.len().min(4)] += 1;
    }

    pub fn updates(&self) -> u64 {
        self.updates_query + self.updates_eavesdrop + self.updates_buffer
    }
}

pub fn state_counts(states: impl Iterator<Item = RobotState>) -> [u32; 7] {
    let mut c = [0u32; 7];
    for s in states {
        let i = RobotState::ALL.iter().position(|x| *x == s).unwrap_or(0);
        c[i] += 1;
    }
    c
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Collected {
    pub red: u32,
    pub green: u32,
    pub yellow: u32,
    pub blue: u32,
    pub total: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Updates {
    pub query: u64,
    pub eavesdrop: u64,
    pub buffer: u64,
    pub total: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RadioStats {
    /// Messages the agents sent.
    pub sent: u64,
    /// Messages the agents handled as heard (the world's radio model said so).
    pub heard: u64,
    /// Bytes sent.
    pub bytes: u64,
    /// Messages the transport handed to agents (counted at the receivers):
    /// what the cell subscriptions cost. Depends on when a transport applies a
    /// subscription change, so it is not compared across layouts.
    pub delivered: u64,
    /// Messages the world refused: a key that names another sender or a cell the
    /// sender is not in, the wrong tick, a sequence number out of bounds.
    pub rejected: u64,
    /// Messages agents dropped unread (outside the ticks that matter, or past the inbox bound).
    pub dropped: u64,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub name: String,
    pub modality: String,
    pub seed: u64,
    pub robots: usize,
    pub targets: u32,
    /// The scenario's tick cap.
    pub ticks_limit: u64,
    /// False when the run was stopped before its end (Ctrl-C, SIGTERM): the
    /// numbers are what was measured up to `ticks_run`. A sweep never counts it.
    pub complete: bool,
    /// Why it stopped early, if it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped: Option<String>,
    pub ticks_run: u64,
    pub completed_tick: Option<u64>,
    /// Targets collected, averaged over the ticks up to the cap (a finished
    /// trial counts all its targets to the end): higher means faster.
    pub collected_over_time: f64,
    pub collected: Collected,
    pub queries: u64,
    pub responses: u64,
    pub effective_queries: u64,
    pub eq_percent: f64,
    pub updates: Updates,
    pub knowledge_levels: [u32; 5],
    pub radio: RadioStats,
    pub decode_errors: u64,
    pub rejected_knowledge: u64,
    pub missing_radio: u64,
    pub deadline_misses: u64,
    pub foreign_messages: u64,
    pub dead_robots: Vec<u16>,
    pub wall_seconds: f64,
    pub ticks_per_second: f64,
}

/// Summary fields that depend on the machine or the transport, not on the
/// scenario and seed (JSON pointers into summary.json).
pub const LAYOUT_DEPENDENT_FIELDS: [&str; 3] = ["/wall_seconds", "/ticks_per_second", "/radio/delivered"];

/// summary.json without the fields that may differ between layouts of one run.
pub fn comparable(mut summary: serde_json::Value) -> serde_json::Value {
    for p in LAYOUT_DEPENDENT_FIELDS {
        let (parent, leaf) = p.rsplit_once('/').unwrap_or(("", p));
        if let Some(serde_json::Value::Object(o)) = summary.pointer_mut(parent) {
            o.remove(leaf);
        }
    }
    summary
}
