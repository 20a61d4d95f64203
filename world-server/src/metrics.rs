//! Metrics of a trial: a time-series row every 100 ticks and the summary,
//! aggregated from the world's own counts and the agents' reports. The
//! counters themselves are declared once, in `ikt_wire::counters`; this file
//! adds what the world alone knows (collected targets, knowledge levels,
//! states) and lays both out as `timeseries.csv` and `summary.json`.

use ikt_wire::counters::Counters;
use ikt_wire::msg::RobotState;
use ikt_wire::Colour;
use serde::{Deserialize, Serialize};

/// Colours known per robot, from the robots at each level 0..4 (0 for none).
pub fn mean_level(levels: &[u32; 5]) -> f64 {
    let robots: u32 = levels.iter().sum();
    if robots == 0 {
        return 0.0;
    }
    levels.iter().enumerate().map(|(k, n)| (k as u32 * n) as f64).sum::<f64>() / robots as f64
}

/// One row of `timeseries.csv`.
#[derive(Clone, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Row {
    /// The tick the row was recorded at.
    pub tick: u64,
    /// Targets collected per colour (red, green, yellow, blue).
    pub collected: [u32; 4],
    /// Robots knowing 0, 1, .. 4 colours.
    pub levels: [u32; 5],
    /// The same per group, in the world's group order (columns `<group>/level0` ..).
    pub group_levels: Vec<[u32; 5]>,
    /// Robots per state, in `RobotState::ALL` order.
    pub states: [u32; 7],
    /// Robots the world has declared dead.
    pub dead: u32,
    /// Pairs of live robots within radio range of each other at this tick
    /// (column `in_range_pairs`; `coverage` in the summary is its share of all pairs).
    pub in_range: u64,
    /// Every counter so far (the layout-dependent ones are not written).
    pub counters: Counters,
}

const COLOURS: [&str; 4] = ["red", "green", "yellow", "blue"];
const LEVELS: [&str; 5] = ["level0", "level1", "level2", "level3", "level4"];

impl Row {
    /// Targets collected, all colours.
    pub fn total(&self) -> u32 {
        self.collected.iter().sum()
    }

    /// The counters written to `timeseries.csv`: those the determinism contract covers.
    fn written() -> impl Iterator<Item = &'static ikt_wire::counters::Counter> {
        Counters::ALL.iter().filter(|c| !c.layout_dependent)
    }

    /// The column names, in order, for a run with these groups.
    pub fn header(groups: &[&str]) -> Vec<String> {
        let mut h = vec!["tick"];
        h.extend(COLOURS);
        h.push("total");
        h.extend(LEVELS);
        h.extend(RobotState::ALL.iter().map(|s| s.name()));
        h.push("dead");
        h.push("in_range_pairs");
        h.extend(Row::written().map(|c| c.name));
        let mut h: Vec<String> = h.into_iter().map(str::to_string).collect();
        for g in groups {
            h.extend(LEVELS.iter().map(|l| format!("{g}/{l}")));
        }
        h
    }

    /// The values, in `header` order.
    pub fn record(&self) -> Vec<String> {
        let mut v = vec![self.tick.to_string()];
        v.extend(self.collected.iter().map(u32::to_string));
        v.push(self.total().to_string());
        v.extend(self.levels.iter().map(u32::to_string));
        v.extend(self.states.iter().map(u32::to_string));
        v.push(self.dead.to_string());
        v.push(self.in_range.to_string());
        v.extend(Row::written().map(|c| (c.get)(&self.counters).to_string()));
        v.extend(self.group_levels.iter().flatten().map(u32::to_string));
        v
    }

    /// The value of a column by name (plots and tests).
    pub fn value(&self, column: &str) -> Option<f64> {
        let pos = |names: &[&str]| names.iter().position(|n| *n == column);
        Some(match column {
            "tick" => self.tick as f64,
            "total" => self.total() as f64,
            "dead" => self.dead as f64,
            "in_range_pairs" => self.in_range as f64,
            _ => {
                if let Some(i) = pos(&COLOURS) {
                    self.collected[i] as f64
                } else if let Some(i) = pos(&LEVELS) {
                    self.levels[i] as f64
                } else if let Some(i) = RobotState::ALL.iter().position(|s| s.name() == column) {
                    self.states[i] as f64
                } else {
                    self.counters.get(column)? as f64
                }
            }
        })
    }

    /// Write rows, after the header for these groups if one is given.
    pub fn write_csv<W: std::io::Write>(
        w: &mut csv::Writer<W>,
        rows: &[Row],
        header: Option<&[&str]>,
    ) -> csv::Result<()> {
        if let Some(groups) = header {
            w.write_record(Row::header(groups))?;
        }
        for r in rows {
            w.write_record(r.record())?;
        }
        Ok(())
    }

    /// Read `timeseries.csv`, columns by name: a column missing from an older
    /// file reads as 0, an unknown column is ignored, a bad number is an error;
    /// group columns fill `group_levels` in the order the groups come.
    pub fn read_csv<R: std::io::Read>(r: R) -> Result<Vec<Row>, String> {
        let mut rd = csv::Reader::from_reader(r);
        let header: Vec<String> = rd.headers().map_err(|e| e.to_string())?.iter().map(str::to_string).collect();
        let mut groups: Vec<&str> = Vec::new();
        // Per column: (group index, level) if it is a group's level column.
        let group_col: Vec<Option<(usize, usize)>> = header
            .iter()
            .map(|h| {
                let (g, l) = h.rsplit_once('/')?;
                let l = LEVELS.iter().position(|x| *x == l)?;
                let k = groups.iter().position(|x| *x == g).unwrap_or_else(|| {
                    groups.push(g);
                    groups.len() - 1
                });
                Some((k, l))
            })
            .collect();
        let mut rows = Vec::new();
        for rec in rd.records() {
            let rec = rec.map_err(|e| e.to_string())?;
            let mut row = Row { group_levels: vec![[0; 5]; groups.len()], ..Row::default() };
            for ((name, v), gc) in header.iter().zip(rec.iter()).zip(&group_col) {
                let n: u64 = v.parse().map_err(|_| format!("timeseries.csv: column {name}: {v:?} is not a count"))?;
                let small = u32::try_from(n).unwrap_or(u32::MAX);
                let pos = |names: &[&str]| names.iter().position(|x| x == name);
                if let Some(l) = gc.and_then(|(k, l)| row.group_levels.get_mut(k).and_then(|g| g.get_mut(l))) {
                    *l = small;
                    continue;
                }
                match name.as_str() {
                    "tick" => row.tick = n,
                    "total" | "" => {}
                    "dead" => row.dead = small,
                    "in_range_pairs" => row.in_range = n,
                    _ => {
                        if let Some(i) = pos(&COLOURS) {
                            row.collected[i] = small;
                        } else if let Some(i) = pos(&LEVELS) {
                            row.levels[i] = small;
                        } else if let Some(i) = RobotState::ALL.iter().position(|s| s.name() == name) {
                            row.states[i] = small;
                        } else if let Some(c) = Counters::find(name) {
                            (c.set)(&mut row.counters, n);
                        }
                    }
                }
            }
            rows.push(row);
        }
        Ok(rows)
    }
}

/// Robots per state, in `RobotState::ALL` order.
pub fn state_counts(states: impl Iterator<Item = RobotState>) -> [u32; 7] {
    let mut c = [0u32; 7];
    for s in states {
        let i = RobotState::ALL.iter().position(|x| *x == s).unwrap_or(0);
        c[i] += 1;
    }
    c
}

/// Targets collected, per colour and in all.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Collected {
    /// Red targets.
    pub red: u32,
    /// Green targets.
    pub green: u32,
    /// Yellow targets.
    pub yellow: u32,
    /// Blue targets.
    pub blue: u32,
    /// All colours.
    pub total: u32,
}

impl Collected {
    /// From the per-colour counts.
    pub fn of(c: [u32; 4]) -> Collected {
        Collected { red: c[0], green: c[1], yellow: c[2], blue: c[3], total: c.iter().sum() }
    }
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The scenario's name.
    pub name: String,
    /// QRA, QRU, EU or EBU.
    pub modality: String,
    /// The seed it ran with.
    pub seed: u64,
    /// How many robots.
    pub robots: usize,
    /// Targets in the arena at the start.
    pub targets: u32,
    /// The scenario's tick cap.
    pub ticks_limit: u64,
    /// False when the run was stopped before its end (Ctrl-C, SIGTERM): the
    /// numbers are what was measured up to `ticks_run`. A sweep never counts it.
    pub complete: bool,
    /// Why it stopped early, if it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stopped: Option<String>,
    /// Ticks run.
    pub ticks_run: u64,
    /// The tick every target was collected by (null if not).
    pub completed_tick: Option<u64>,
    /// Targets collected, averaged over the ticks up to the cap (a finished
    /// trial counts all its targets to the end): higher means faster.
    pub collected_over_time: f64,
    /// Targets collected.
    pub collected: Collected,
    /// Effective queries over queries, in percent (0 without queries).
    pub eq_percent: f64,
    /// The share of pairs of live robots within radio range of each other,
    /// averaged over the time-series rows (every 100 ticks): how much of the
    /// swarm a message can reach, measured from where the robots were.
    #[serde(default)]
    pub coverage: f64,
    /// Robots knowing 0, 1, .. 4 colours at the end.
    pub knowledge_levels: [u32; 5],
    /// The run's groups (the built-in types with robots, then the scenario's own).
    #[serde(default)]
    pub groups: Vec<GroupSummary>,
    /// Robots recorded dead, by id.
    pub dead_robots: Vec<u16>,
    /// Seconds from tick 0 to the end.
    pub wall_seconds: f64,
    /// Ticks per second of wall time.
    pub ticks_per_second: f64,
    /// What the world's own network handling cost (depends on the layout).
    #[serde(default)]
    pub world: WorldLoad,
    /// With host hubs: what the world refused from each hub, by reason
    /// (keyed by the hub's id; absent without hubs or refusals).
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub hubs: std::collections::BTreeMap<String, ikt_wire::hub::HubRefusals>,
    /// Checkpoints taken and what the run did to survive faults (the numbers
    /// are an undisturbed run's: this object aside, and the timing).
    #[serde(default)]
    pub recovered: Recovered,
    /// Every time a robot stopped believing a peer, by robot then peer
    /// (`model.trust`; absent when no one did).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub distrust: Vec<Distrust>,
    /// Every counter, nested as each counter's path says (`updates/query` is
    /// `"updates": {"query": ..}`).
    #[serde(flatten, with = "ikt_wire::counters::nested")]
    pub counters: Counters,
}

/// `summary.json`'s `recovered`: checkpoints, rollbacks, respawns, resumes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Recovered {
    /// Checkpoints written.
    pub checkpoints: u64,
    /// Bytes of the last one.
    pub checkpoint_bytes: u64,
    /// Checkpoints put off a tick (a robot died in that tick, or a robot's state was too large to send).
    pub deferred: u64,
    /// Times the run rolled back to its last checkpoint (a robot process died and came back).
    pub rollbacks: u64,
    /// Robots whose process died and was started again, in the order they came back.
    pub respawned: Vec<u16>,
    /// Ticks run again after rollbacks.
    pub ticks_replayed: u64,
    /// The tick this run resumed from (`--resume`), if it did.
    pub resumed_from: Option<u64>,
    /// Actions and radio of an older epoch that reached the world (dropped).
    pub stale: u64,
    /// Seconds spent waiting for dead robots to come back.
    pub waited_seconds: f64,
}

/// A group in `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupSummary {
    /// Its name.
    pub name: String,
    /// Its robots' ids: `first` .. `first + count - 1`.
    pub first: u16,
    /// How many robots.
    pub count: u16,
    /// The colours it knew at the start.
    pub known_at_start: Vec<Colour>,
    /// Its prior items (T_k in stringBT): what the others can learn from it.
    pub items: Vec<String>,
    /// Its robots knowing 0, 1, .. 4 colours at the end.
    pub knowledge_levels: [u32; 5],
    /// Their mean knowledge level at the end.
    pub mean_level: f64,
    /// How its robots answer queries (absent: honest).
    #[serde(default, skip_serializing_if = "is_honest")]
    pub conduct: ikt_wire::trust::Conduct,
    /// Targets its robots delivered to their zone.
    #[serde(default)]
    pub delivered: u32,
    /// Targets its robots put down in a zone of another colour.
    #[serde(default)]
    pub wrong_deliveries: u32,
}

fn is_honest(c: &ikt_wire::trust::Conduct) -> bool {
    *c == ikt_wire::trust::Conduct::Honest
}

/// One robot stopping to believe another (`model.trust`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Distrust {
    /// Who stopped believing.
    pub by: u16,
    /// Whom.
    pub peer: u16,
    /// The tick it did.
    pub tick: u64,
    /// Whether the peer's group misleads (a liar or a spammer): false is a
    /// false accusation (e.g. an honest robot that passed on wrong knowledge).
    pub misleading: bool,
}

/// The world's network handling in a run: messages through its transport
/// (with host hubs: the hubs' batches, not the robots' messages) and the CPU
/// of the process it runs in (in the tasks and in-memory layouts that process
/// holds the robots too).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WorldLoad {
    /// Messages the world's transport delivered to it.
    pub messages_received: u64,
    /// Messages it published.
    pub messages_sent: u64,
    /// Both, per tick run.
    pub messages_per_tick: f64,
    /// CPU seconds (user + system) of its process during the run.
    pub cpu_seconds: f64,
    /// That per tick run, in milliseconds.
    pub cpu_ms_per_tick: f64,
    /// Seconds from the world's start until tick 0 (every robot joined).
    pub startup_seconds: f64,
    /// Ticks per second after the first tenth of the planned ticks: the
    /// rate without the warm-up (first allocations, cold caches), which in a
    /// short run of many robots is a visible part of the whole.
    #[serde(default)]
    pub steady_ticks_per_second: f64,
    /// Messages the world could not send because their queue was full (a
    /// hub that stopped reading): that hub's robots then miss their deadlines.
    #[serde(default)]
    pub messages_dropped: u64,
}

impl WorldLoad {
    /// From the transport's counts and the process CPU over `ticks`.
    pub fn new(received: u64, sent: u64, cpu_seconds: f64, ticks: u64) -> WorldLoad {
        let per = |x: f64| if ticks == 0 { 0.0 } else { x / ticks as f64 };
        WorldLoad {
            messages_received: received,
            messages_sent: sent,
            messages_per_tick: per((received + sent) as f64),
            cpu_seconds,
            cpu_ms_per_tick: per(cpu_seconds * 1000.0),
            startup_seconds: 0.0,
            steady_ticks_per_second: 0.0,
            messages_dropped: 0,
        }
    }
}

/// CPU seconds (user + system) this process has used.
pub fn process_cpu_seconds() -> f64 {
    // SAFETY: getrusage writes into the struct we pass.
    unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_SELF, &mut u);
        let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 / 1e6;
        t(u.ru_utime) + t(u.ru_stime)
    }
}

/// Summary fields that depend on the machine or the transport, not on the
/// scenario and seed (JSON pointers into summary.json).
pub fn layout_dependent_fields() -> Vec<String> {
    let mut v = vec!["/wall_seconds".to_string(), "/ticks_per_second".to_string(), "/world".to_string()];
    v.push("/hubs".to_string());
    v.push("/recovered".to_string());
    v.extend(Counters::ALL.iter().filter(|c| c.layout_dependent).map(|c| format!("/{}", c.path)));
    v
}

/// summary.json without the fields that may differ between layouts of one run.
pub fn comparable(mut summary: serde_json::Value) -> serde_json::Value {
    for p in layout_dependent_fields() {
        let (parent, leaf) = p.rsplit_once('/').unwrap_or(("", &p));
        if let Some(serde_json::Value::Object(o)) = summary.pointer_mut(parent) {
            o.remove(leaf);
        }
    }
    summary
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_round_trip_through_csv_by_column_name() {
        let mut c = Counters::default();
        for (i, e) in Counters::ALL.iter().enumerate() {
            // Layout-dependent counters are not written, so they read back as 0.
            (e.set)(&mut c, if e.layout_dependent { 0 } else { 100 + i as u64 });
        }
        let row = Row {
            tick: 300,
            collected: [1, 2, 3, 4],
            levels: [5, 6, 7, 8, 9],
            group_levels: vec![[1, 2, 0, 0, 0], [0, 0, 0, 0, 4]],
            states: [1, 0, 2, 0, 3, 0, 4],
            dead: 1,
            in_range: 12,
            counters: c,
        };
        let mut w = csv::Writer::from_writer(Vec::new());
        Row::write_csv(&mut w, &[row.clone(), row.clone()], Some(&["ignorant", "scouts"])).unwrap();
        let bytes = w.into_inner().unwrap();
        assert_eq!(Row::read_csv(&bytes[..]).unwrap(), vec![row.clone(), row.clone()]);
        assert_eq!(row.value("updates_query"), Some(c.updates_query as f64));
        assert_eq!(row.value("carrying"), Some(3.0));
        assert_eq!(row.value("total"), Some(10.0));
        assert_eq!(row.value("bogus"), None);
        let text = String::from_utf8(bytes).unwrap();
        let header = text.lines().next().unwrap();
        for e in Counters::ALL {
            assert_eq!(header.split(',').any(|h| h == e.name), !e.layout_dependent, "{}", e.name);
        }
        assert!(header.ends_with("scouts/level3,scouts/level4"), "{header}");
    }

    #[test]
    fn an_older_file_reads_and_a_bad_number_is_named() {
        let old = "tick,red,queries,future_column\n100,2,7,1\n";
        let r = Row::read_csv(old.as_bytes()).unwrap();
        assert_eq!((r[0].tick, r[0].collected[0], r[0].counters.queries), (100, 2, 7));
        let bad = "tick,queries\n100,x\n";
        assert!(Row::read_csv(bad.as_bytes()).unwrap_err().contains("column queries"));
    }

    #[test]
    fn the_summary_keeps_its_documented_layout() {
        let s = Summary {
            name: "n".into(),
            modality: "EU".into(),
            seed: 1,
            robots: 2,
            targets: 4,
            ticks_limit: 10,
            complete: true,
            stopped: None,
            ticks_run: 10,
            completed_tick: None,
            collected_over_time: 0.5,
            collected: Collected::of([1, 0, 0, 0]),
            eq_percent: 50.0,
            coverage: 0.25,
            knowledge_levels: [1, 1, 0, 0, 0],
            groups: vec![GroupSummary {
                name: "scouts".into(),
                first: 0,
                count: 2,
                known_at_start: vec![Colour::Red],
                items: vec!["<st:T_k><sq><c>(target_seen)<c>(target_is_red)<a>(pick)<e><e>".into()],
                knowledge_levels: [0, 1, 1, 0, 0],
                mean_level: 1.5,
                conduct: ikt_wire::trust::Conduct::Liar,
                delivered: 3,
                wrong_deliveries: 1,
            }],
            distrust: vec![Distrust { by: 1, peer: 0, tick: 700, misleading: true }],
            dead_robots: vec![],
            wall_seconds: 1.0,
            ticks_per_second: 10.0,
            world: WorldLoad::new(30, 50, 0.25, 10),
            hubs: Default::default(),
            recovered: Default::default(),
            counters: Counters {
                queries: 2,
                updates_total: 3,
                radio_sent: 4,
                radio_delivered: 5,
                ..Counters::default()
            },
        };
        let j = serde_json::to_value(&s).unwrap();
        assert_eq!(j["queries"], 2);
        assert_eq!(j["updates"]["total"], 3);
        assert_eq!(j["radio"]["sent"], 4);
        assert_eq!(j["collected"]["total"], 1);
        assert_eq!(j["groups"][0]["name"], "scouts");
        assert_eq!(j["groups"][0]["known_at_start"][0], "red");
        assert_eq!(j["groups"][0]["conduct"], "liar");
        assert_eq!(j["distrust"][0]["tick"], 700);
        let back: Summary = serde_json::from_value(j.clone()).unwrap();
        assert_eq!(back, s);
        assert_eq!(j["world"]["messages_per_tick"], 8.0);
        assert_eq!(j["world"]["cpu_ms_per_tick"], 25.0);
        let c = comparable(j);
        assert!(c.get("wall_seconds").is_none() && c["radio"].get("delivered").is_none());
        assert!(c.get("world").is_none(), "the world's load depends on the layout");
        assert_eq!(c["radio"]["sent"], 4);
    }
}
