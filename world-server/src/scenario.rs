//! Scenarios: every parameter of a trial, with its default
//! (the original simulator's, divided by 3), read from TOML, overridden with
//! `--set key=value`, and validated with errors that name the key.

use ikt_bt::group::{self, Format};
use ikt_bt::knowledge::Item;
use ikt_wire::model::Model;
use ikt_wire::msg::{AgentSetup, Prior, PriorItem, SetupField, Zone, MAX_TICK};
use ikt_wire::trust::Conduct;
use ikt_wire::types::ColourSet;
use ikt_wire::{Colour, Modality, RobotType};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// A scenario file: everything a trial depends on.
pub struct Scenario {
    /// A label for reports.
    pub name: String,
    /// The seed of every generator of the run.
    pub seed: u64,
    /// Ticks to run at most (the paper: 100 000).
    pub ticks: u64,
    /// End the trial when every target is collected.
    pub stop_when_collected: bool,
    /// The knowledge-transfer modality.
    pub modality: Modality,
    /// Communication range (paper units).
    pub comm_range: f64,
    /// Probability that a sender's messages of one tick do not reach one hearer.
    pub loss: f64,
    /// Side of the radio cells that radio keys name; 0 = `comm_range`.
    /// Smaller cells deliver fewer needless messages but move subscriptions more often.
    pub radio_cell: f64,
    /// t_m: ticks an eavesdropped message stays in the EBU buffer.
    pub buffer_ttl: u64,
    /// Publish telemetry every this many ticks (0 = never).
    pub telemetry_every: u64,
    /// How many robots of each type.
    pub robots: Robots,
    /// How many targets of each colour.
    pub targets: Targets,
    /// The arena.
    pub arena: Arena,
    /// The robots' bodies and sensors.
    pub body: Body,
    /// Timers of the behaviour and of the barrier.
    pub timing: Timing,
    /// The modelling choices the paper leaves open (see `ikt_wire::model`).
    pub model: Model,
    /// Checkpoints, which let a run survive a fault with its numbers.
    pub checkpoint: Checkpointing,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// How often the run saves its whole state (`checkpoint.rs`).
pub struct Checkpointing {
    /// Every this many ticks (0: never; a fault then rolls back to tick 0).
    pub every: u64,
}

impl Default for Checkpointing {
    fn default() -> Self {
        Checkpointing { every: 2000 }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// Robots per type (ids are given out in this order).
pub struct Robots {
    /// Knowing no colour.
    pub ignorant: u16,
    /// Knowing every colour.
    pub multi: u16,
    /// Knowing red.
    pub red: u16,
    /// Knowing green.
    pub green: u16,
    /// Knowing yellow.
    pub yellow: u16,
    /// Knowing blue.
    pub blue: u16,
    /// Groups of one's own (`[[robots.group]]`), after the built-in types.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub group: Vec<Group>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
/// A group of robots of one's own: a name, a count, and what they know at the
/// start, either colours (the built-in item for each) or a tree of their own.
pub struct Group {
    /// Its name in `summary.json`, `timeseries.csv` and the viewer.
    pub name: String,
    /// How many robots.
    pub count: u16,
    /// The colours it knows (the foraging item of each).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colours: Option<Vec<Colour>>,
    /// A file holding its T_PK items (BehaviorTree.CPP XML or stringBT),
    /// relative to the scenario file; read when the scenario is loaded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tree: Option<String>,
    /// Its items as stringBT, written inline or filled from `tree` on load
    /// (so a run's `scenario.toml` carries the tree it ran; this one counts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stringbt: Option<String>,
    /// How its robots answer queries (honest unless said).
    #[serde(default, skip_serializing_if = "is_honest")]
    pub conduct: Conduct,
    /// Its robots are taken from this built-in type's count (so a study
    /// can turn a share of the swarm into liars and keep its size).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instead_of: Option<RobotType>,
}

fn is_honest(c: &Conduct) -> bool {
    *c == Conduct::Honest
}

/// A group as a run uses it: the built-in types with robots, then the
/// scenario's own groups, with ids given out in that order.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupPlan {
    /// Its name (a built-in type's is the type's).
    pub name: String,
    /// Its first robot id.
    pub first: u16,
    /// How many robots.
    pub count: u16,
    /// What its robots are told they know.
    pub prior: Prior,
    /// The colours that knowledge is about (the level at the start).
    pub known: ColourSet,
    /// Its items in stringBT (T_k each), for the summary.
    pub items: Vec<String>,
    /// How its robots answer queries (the built-in types are honest).
    pub conduct: Conduct,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// Targets per colour.
pub struct Targets {
    /// Red.
    pub red: u32,
    /// Green.
    pub green: u32,
    /// Yellow.
    pub yellow: u32,
    /// Blue.
    pub blue: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
/// A rectangular obstacle.
pub struct Obstacle {
    /// Lowest x (the rectangle spans x .. x + w).
    pub x: f64,
    /// Lowest y (the rectangle spans y .. y + h).
    pub y: f64,
    /// Width.
    pub w: f64,
    /// Height.
    pub h: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// The arena.
pub struct Arena {
    /// Width.
    pub width: f64,
    /// Height.
    pub height: f64,
    /// Robots and targets spawn uniformly in the central square of this side.
    pub spawn_side: f64,
    /// Side of each square destination zone.
    pub zone_side: f64,
    /// Zone centres lie this far from the arena centre along both axes.
    pub zone_offset: f64,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// The robots' bodies and sensors.
pub struct Body {
    /// Radius.
    pub radius: f64,
    /// Target sensor range.
    pub target_sensor: f64,
    /// Collision sensor range.
    pub collision_sensor: f64,
    /// Distance per tick.
    pub speed: f64,
    /// Largest turn per tick, degrees.
    pub turn_rate_deg: f64,
    /// Move only when the heading error is under this.
    pub align_deg: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
/// Timers, in ticks unless named otherwise.
pub struct Timing {
    /// A querier waits this long for an answer.
    pub query_wait: u64,
    /// After a delivery or teaching a robot waits this long...
    pub delivery_wait: u64,
    /// ...and then does not look for targets for this long (also after an unanswered query).
    pub no_look: u64,
    /// QRA: keep a received answer this many ticks (0 = forget once used).
    pub qra_memory: u64,
    /// Random walk: fewest ticks a waypoint is held.
    pub walk_hold_min: u64,
    /// Random walk: most ticks a waypoint is held.
    pub walk_hold_max: u64,
    /// Obstacle avoidance: smallest turn, degrees.
    pub avoid_turn_min_deg: f64,
    /// Obstacle avoidance: largest turn, degrees.
    pub avoid_turn_max_deg: f64,
    /// A robot silent this long in a tick does nothing that tick (faults only).
    pub deadline_ms: u64,
    /// A live robot that misses this many deadlines in a row is recorded
    /// dead (a hung process that keeps its token costs at most this many).
    pub strikes: u32,
    /// An agent waits this long for expected radio messages before going on.
    pub radio_wait_ms: u64,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            name: "unnamed".into(),
            seed: 1,
            ticks: 100_000,
            stop_when_collected: true,
            modality: Modality::Eu,
            comm_range: 200.0,
            loss: 0.0,
            radio_cell: 0.0,
            buffer_ttl: 5000,
            telemetry_every: 0,
            robots: Robots::default(),
            targets: Targets::default(),
            arena: Arena::default(),
            body: Body::default(),
            timing: Timing::default(),
            model: Model::default(),
            checkpoint: Checkpointing::default(),
        }
    }
}

impl Default for Robots {
    fn default() -> Self {
        Robots { ignorant: 39, multi: 1, red: 0, green: 0, yellow: 0, blue: 0, group: vec![] }
    }
}

impl Default for Targets {
    fn default() -> Self {
        Targets { red: 25, green: 25, yellow: 25, blue: 25 }
    }
}

impl Default for Arena {
    fn default() -> Self {
        Arena {
            width: 2667.0,
            height: 2667.0,
            spawn_side: 1333.0,
            zone_side: 333.0,
            zone_offset: 933.0,
            obstacles: vec![],
        }
    }
}

impl Default for Body {
    fn default() -> Self {
        Body {
            radius: 11.0,
            target_sensor: 20.0,
            collision_sensor: 25.0,
            speed: 2.0,
            turn_rate_deg: 4.0,
            align_deg: 5.0,
        }
    }
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            query_wait: 500,
            delivery_wait: 500,
            no_look: 500,
            qra_memory: 0,
            walk_hold_min: 50,
            walk_hold_max: 250,
            avoid_turn_min_deg: 70.0,
            avoid_turn_max_deg: 79.0,
            deadline_ms: 10_000,
            strikes: 3,
            radio_wait_ms: 5_000,
        }
    }
}

/// A scenario error that names the key (dotted path) and the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError {
    /// The dotted key (`robots.ignorant`, `timing.query_wait`).
    pub key: String,
    /// What is wrong with it.
    pub reason: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "scenario: {}", self.reason)
        } else {
            write!(f, "scenario key `{}`: {}", self.key, self.reason)
        }
    }
}

impl std::error::Error for ScenarioError {}

fn err(key: &str, reason: impl Into<String>) -> ScenarioError {
    ScenarioError { key: key.into(), reason: reason.into() }
}

impl Robots {
    /// All robots.
    pub fn total(&self) -> usize {
        self.of_types().iter().map(|(_, n)| *n as usize).sum::<usize>()
            + self.group.iter().map(|g| g.count as usize).sum::<usize>()
    }

    /// The counts as given, before groups take their robots.
    fn of_types_given(&self) -> [(RobotType, u16); 6] {
        [
            (RobotType::Ignorant, self.ignorant),
            (RobotType::Multi, self.multi),
            (RobotType::Red, self.red),
            (RobotType::Green, self.green),
            (RobotType::Yellow, self.yellow),
            (RobotType::Blue, self.blue),
        ]
    }

    /// The robots of groups taken from type `t` (`instead_of`).
    fn taken_from(&self, t: RobotType) -> usize {
        self.group.iter().filter(|g| g.instead_of == Some(t)).map(|g| g.count as usize).sum()
    }

    /// Robots per built-in type, in id order.
    pub fn of_types(&self) -> [(RobotType, u16); 6] {
        self.of_types_given().map(|(t, n)| (t, n.saturating_sub(self.taken_from(t).min(u16::MAX as usize) as u16)))
    }
}

/// Longest group name.
pub const MAX_GROUP_NAME: usize = 32;

impl Group {
    /// Its items: the built-in one per colour, or its tree's.
    fn items(&self) -> Result<Vec<Item>, String> {
        match (&self.colours, &self.stringbt) {
            (Some(c), None) => Ok(c.iter().map(|c| Item::for_colour(*c)).collect()),
            (None, Some(text)) => group::items_from_text(text, Format::StringBt).map_err(|e| e.to_string()),
            _ => Err("give either `colours` or a tree (`tree` or `stringbt`)".into()),
        }
    }

    /// Read `tree` (relative to `dir`) into `stringbt`, unless it is there.
    fn resolve(&mut self, key: &str, dir: &Path) -> Result<(), ScenarioError> {
        let (Some(file), None) = (&self.tree, &self.stringbt) else { return Ok(()) };
        let path = dir.join(file);
        let bad = |reason: String| err(&format!("{key}.tree"), format!("{}: {reason}", path.display()));
        let meta = std::fs::metadata(&path).map_err(|e| bad(e.to_string()))?;
        if meta.len() > ikt_bt::import::MAX_XML_BYTES as u64 {
            return Err(bad(format!("{} bytes, at most {}", meta.len(), ikt_bt::import::MAX_XML_BYTES)));
        }
        let text = std::fs::read_to_string(&path).map_err(|e| bad(e.to_string()))?;
        let items = group::items_from_text(&text, Format::guess(&text)).map_err(|e| bad(e.to_string()))?;
        let body: String = items.iter().map(|i| ikt_bt::stringbt::print(&i.tree())).collect();
        self.stringbt = Some(format!("<sl>{body}<e>"));
        Ok(())
    }
}

impl Targets {
    /// Targets of colour `c`.
    pub fn get(&self, c: Colour) -> u32 {
        match c {
            Colour::Red => self.red,
            Colour::Green => self.green,
            Colour::Yellow => self.yellow,
            Colour::Blue => self.blue,
        }
    }
    /// All targets.
    pub fn total(&self) -> u32 {
        Colour::ALL.iter().map(|c| self.get(*c)).sum()
    }
}

/// `[model] preset`: its keys, where the scenario does not set them itself.
fn apply_preset(table: &mut toml::Table) -> Result<(), ScenarioError> {
    let Some(toml::Value::Table(model)) = table.get_mut("model") else { return Ok(()) };
    let Some(name) = model.get("preset") else { return Ok(()) };
    let preset = match name.as_str() {
        Some("paper") => ikt_wire::model::Preset::Paper,
        Some("release") => ikt_wire::model::Preset::Release,
        _ => return Err(err("model.preset", format!("{name}: a preset is \"paper\" or \"release\""))),
    };
    for (k, v) in preset.keys() {
        model.entry(k.to_string()).or_insert_with(|| toml::Value::String(v.to_string()));
    }
    Ok(())
}

impl Scenario {
    /// Parse TOML text, apply `key=value` overrides, validate; a group's
    /// `tree` file is looked for from the current directory.
    pub fn from_toml(text: &str, sets: &[String]) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml_in(text, sets, Path::new("."))
    }

    /// A scenario file with `key=value` overrides; a group's `tree` is
    /// relative to the file. A file that cannot be read is an error with no
    /// key (callers name the file, as for every other error).
    pub fn from_file(path: &Path, sets: &[String]) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| err("", e.to_string()))?;
        Scenario::from_toml_in(&text, sets, path.parent().unwrap_or(Path::new(".")))
    }

    /// [`Scenario::from_toml`] for the text of a file in `dir`: a group's
    /// `tree` is relative to it.
    pub fn from_toml_in(text: &str, sets: &[String], dir: &Path) -> Result<Scenario, ScenarioError> {
        let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| toml_error(e, text))?;
        for s in sets {
            apply_set(&mut table, s)?;
        }
        apply_preset(&mut table)?;
        // Deserialize from text so that errors carry a position, hence a key.
        let merged = toml::to_string(&table).map_err(|e| err("", e.to_string()))?;
        let mut sc: Scenario = toml::from_str(&merged).map_err(|e| toml_error(e, &merged))?;
        for (i, g) in sc.robots.group.iter_mut().enumerate() {
            g.resolve(&format!("robots.group[{i}]"), dir)?;
        }
        sc.validate()?;
        Ok(sc)
    }

    /// The scenario as TOML (written as run, seed included).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("scenario serializes")
    }

    /// The four collection zones.
    pub fn zones(&self) -> Vec<Zone> {
        let (cx, cy) = (self.arena.width / 2.0, self.arena.height / 2.0);
        let d = self.arena.zone_offset;
        let half = self.arena.zone_side / 2.0;
        [(Colour::Red, d, d), (Colour::Green, -d, d), (Colour::Yellow, -d, -d), (Colour::Blue, d, -d)]
            .into_iter()
            .map(|(colour, dx, dy)| Zone { colour, cx: cx + dx, cy: cy + dy, half })
            .collect()
    }

    /// The side of the radio cells.
    pub fn cell_side(&self) -> f64 {
        if self.radio_cell > 0.0 {
            self.radio_cell
        } else {
            self.comm_range
        }
    }

    /// How far past `comm_range` an agent listens: twice the most a robot moves
    /// in a tick (the one tick it may be behind), so no needed cell is missing.
    pub fn hearing_margin(&self) -> f64 {
        2.0 * self.body.speed
    }

    /// Every group of the run, built-in types first (ids in this order).
    /// Only a validated scenario's groups all parse; one that does not is
    /// left out, which `validate` refuses.
    pub fn groups(&self) -> Vec<GroupPlan> {
        // (name, count, items, told as colours rather than as items)
        let types = self.robots.of_types().into_iter().filter(|(_, n)| *n > 0).map(|(t, n)| {
            let items = t.prior_knowledge().iter().map(Item::for_colour).collect();
            (t.name().to_string(), n, items, true, Conduct::Honest)
        });
        let own = self
            .robots
            .group
            .iter()
            .filter_map(|g| Some((g.name.clone(), g.count, g.items().ok()?, g.colours.is_some(), g.conduct)));
        let mut first = 0u16;
        types
            .chain(own)
            .map(|(name, count, items, as_colours, conduct): (String, u16, Vec<Item>, bool, Conduct)| {
                let mut known = ColourSet::default();
                for c in items.iter().filter_map(Item::colour) {
                    known.insert(c);
                }
                let prior = if as_colours {
                    Prior::Colours(known)
                } else {
                    Prior::Items(items.iter().map(|i| PriorItem { s_q: i.s_q_text(), t_ka: i.t_ka_text() }).collect())
                };
                let items = items.iter().map(|i| ikt_bt::stringbt::print(&i.tree())).collect();
                let plan = GroupPlan { name, first, count, prior, known, items, conduct };
                first = first.saturating_add(count);
                plan
            })
            .collect()
    }

    /// What a robot with this prior knowledge is told with tick 0.
    pub fn agent_setup(&self, prior: Prior, conduct: Conduct) -> AgentSetup {
        let s = self;
        AgentSetup {
            prior,
            conduct,
            modality: s.modality,
            seed: s.seed,
            robots: s.robots.total().min(u16::MAX as usize) as u16,
            arena: [s.arena.width, s.arena.height],
            zones: s.zones(),
            comm_range: s.comm_range,
            collision_range: s.body.collision_sensor,
            query_wait: s.timing.query_wait,
            delivery_wait: s.timing.delivery_wait,
            no_look: s.timing.no_look,
            buffer_ttl: s.buffer_ttl,
            qra_memory: s.timing.qra_memory,
            walk_hold: [s.timing.walk_hold_min, s.timing.walk_hold_max],
            avoid_turn_deg: [s.timing.avoid_turn_min_deg, s.timing.avoid_turn_max_deg],
            radio_wait_ms: s.timing.radio_wait_ms,
            radio_cell: s.cell_side(),
            hearing_margin: s.hearing_margin(),
            model: s.model,
        }
    }

    /// Check every value; the error names the first bad key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let pos = |k: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(k, format!("must be a positive number, got {v}")))
            }
        };
        pos("comm_range", self.comm_range)?;
        pos("arena.width", self.arena.width)?;
        pos("arena.height", self.arena.height)?;
        pos("arena.spawn_side", self.arena.spawn_side)?;
        pos("arena.zone_side", self.arena.zone_side)?;
        pos("body.radius", self.body.radius)?;
        pos("body.target_sensor", self.body.target_sensor)?;
        pos("body.collision_sensor", self.body.collision_sensor)?;
        pos("body.speed", self.body.speed)?;
        pos("body.turn_rate_deg", self.body.turn_rate_deg)?;
        pos("body.align_deg", self.body.align_deg)?;
        if !self.radio_cell.is_finite() || self.radio_cell < 0.0 {
            return Err(err(
                "radio_cell",
                format!("must be 0 (= comm_range) or a positive number, got {}", self.radio_cell),
            ));
        }
        // A hearing disc must touch few enough cells to be listened to whole.
        let reach = self.comm_range + self.hearing_margin();
        if !ikt_wire::cells::disc_fits(self.cell_side(), reach) {
            return Err(err(
                "radio_cell",
                format!(
                    "cells of side {} are too small for comm_range {}: at least {:.1}",
                    self.cell_side(),
                    self.comm_range,
                    2.0 * reach / 7.0
                ),
            ));
        }
        if !(0.0..=1.0).contains(&self.loss) {
            return Err(err("loss", format!("must be a probability in [0, 1], got {}", self.loss)));
        }
        if self.ticks == 0 {
            return Err(err("ticks", "must be at least 1"));
        }
        if !self.arena.zone_offset.is_finite() || self.arena.zone_offset < 0.0 {
            return Err(err("arena.zone_offset", "must be a non-negative number"));
        }
        if self.model.trust_bound == 0 {
            return Err(err("model.trust_bound", "must be at least 1 tick"));
        }
        if self.model.trust_threshold > 100 {
            return Err(err(
                "model.trust_threshold",
                format!("a percentage, 0-100, got {}", self.model.trust_threshold),
            ));
        }
        if self.model.corroborate == 0 {
            return Err(err("model.corroborate", "at least 1 sender"));
        }
        self.validate_groups()?;
        let n = self.robots.total();
        if n == 0 {
            return Err(err("robots", "a scenario needs at least one robot"));
        }
        if n > u16::MAX as usize {
            return Err(err("robots", format!("{n} robots, at most {}", u16::MAX)));
        }
        if self.arena.spawn_side > self.arena.width || self.arena.spawn_side > self.arena.height {
            return Err(err("arena.spawn_side", "the spawn square must fit in the arena"));
        }
        // Robots spawn without overlapping: they must fit with room to spare.
        let cell = 2.0 * self.body.radius + 2.0;
        let capacity = ((self.arena.spawn_side / cell).floor().powi(2) / 2.0) as usize;
        if n > capacity {
            return Err(err(
                "robots",
                format!(
                    "{n} robots do not fit in a spawn square of side {} (at most {capacity})",
                    self.arena.spawn_side
                ),
            ));
        }
        let t = self.targets.total() as usize;
        let tcap = (self.arena.spawn_side / 2.0).powi(2) as usize;
        if t > tcap {
            return Err(err("targets", format!("{t} targets do not fit in the spawn square (at most {tcap})")));
        }
        for z in self.zones() {
            if z.cx - z.half < 0.0
                || z.cy - z.half < 0.0
                || z.cx + z.half > self.arena.width
                || z.cy + z.half > self.arena.height
            {
                return Err(err("arena.zone_offset", format!("the {} zone lies outside the arena", z.colour)));
            }
        }
        for (i, o) in self.arena.obstacles.iter().enumerate() {
            let k = format!("arena.obstacles[{i}]");
            if !(o.w > 0.0 && o.h > 0.0 && o.x.is_finite() && o.y.is_finite() && o.w.is_finite() && o.h.is_finite()) {
                return Err(err(&k, "needs finite x, y and positive w, h"));
            }
            if o.x < 0.0 || o.y < 0.0 || o.x + o.w > self.arena.width || o.y + o.h > self.arena.height {
                return Err(err(&k, "lies outside the arena"));
            }
        }
        let tm = &self.timing;
        if tm.walk_hold_min > tm.walk_hold_max {
            return Err(err("timing.walk_hold_min", "must not exceed timing.walk_hold_max"));
        }
        if !(tm.avoid_turn_min_deg.is_finite() && tm.avoid_turn_max_deg.is_finite())
            || tm.avoid_turn_min_deg > tm.avoid_turn_max_deg
        {
            return Err(err("timing.avoid_turn_min_deg", "must be finite and not exceed timing.avoid_turn_max_deg"));
        }
        if tm.deadline_ms == 0 {
            return Err(err("timing.deadline_ms", "must be at least 1"));
        }
        if tm.strikes == 0 {
            return Err(err("timing.strikes", "must be at least 1"));
        }
        if self.ticks > MAX_TICK {
            return Err(err("ticks", format!("at most {MAX_TICK}")));
        }
        // The robots check their setup too (a forged one must not crash
        // them): a scenario the world accepts gives a setup they accept.
        for g in self.groups() {
            if let Err(e) = self.agent_setup(g.prior, g.conduct).validate() {
                return Err(err(setup_key(e.field), e.reason));
            }
        }
        Ok(())
    }

    fn validate_groups(&self) -> Result<(), ScenarioError> {
        for (i, g) in self.robots.group.iter().enumerate() {
            let k = |f: &str| format!("robots.group[{i}].{f}");
            let good = g.name.len() <= MAX_GROUP_NAME
                && g.name.starts_with(|c: char| c.is_ascii_lowercase())
                && g.name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '-');
            if !good {
                return Err(err(
                    &k("name"),
                    format!(
                        "{:?}: a group name is 1-{MAX_GROUP_NAME} of a-z, 0-9, _ and -, starting with a letter",
                        g.name
                    ),
                ));
            }
            if RobotType::ALL.iter().any(|t| t.name() == g.name) {
                return Err(err(&k("name"), format!("{:?} is a built-in robot type (`robots.{}`)", g.name, g.name)));
            }
            if self.robots.group[..i].iter().any(|o| o.name == g.name) {
                return Err(err(&k("name"), format!("a second group named {:?}", g.name)));
            }
            if let Some(t) = g.instead_of {
                let had = self.robots.of_types_given().iter().find(|(x, _)| *x == t).map_or(0, |x| x.1 as usize);
                if self.robots.taken_from(t) > had {
                    return Err(err(
                        &k("instead_of"),
                        format!(
                            "groups take {} robots from `robots.{}`, which has {had}",
                            self.robots.taken_from(t),
                            t.name()
                        ),
                    ));
                }
            }
            if let Some(c) = &g.colours {
                if g.tree.is_some() || g.stringbt.is_some() {
                    return Err(err(&k("colours"), "give either `colours` or a tree (`tree` or `stringbt`), not both"));
                }
                if let Some(d) = c.iter().enumerate().find_map(|(j, x)| c[..j].contains(x).then_some(x)) {
                    return Err(err(&k("colours"), format!("{d} is named twice")));
                }
            }
            if let Err(e) = g.items() {
                let field = if g.colours.is_none() && g.stringbt.is_none() && g.tree.is_none() {
                    "name"
                } else if g.tree.is_some() {
                    "tree"
                } else {
                    "stringbt"
                };
                return Err(err(&k(field), e));
            }
        }
        Ok(())
    }
}

/// The scenario key an agent-setup field comes from.
fn setup_key(f: SetupField) -> &'static str {
    match f {
        SetupField::Prior => "robots.group",
        SetupField::Robots => "robots",
        SetupField::Arena => "arena.width",
        SetupField::Zones => "arena.zone_offset",
        SetupField::CommRange => "comm_range",
        SetupField::CollisionRange => "body.collision_sensor",
        SetupField::QueryWait => "timing.query_wait",
        SetupField::DeliveryWait => "timing.delivery_wait",
        SetupField::NoLook => "timing.no_look",
        SetupField::BufferTtl => "buffer_ttl",
        SetupField::QraMemory => "timing.qra_memory",
        SetupField::WalkHold => "timing.walk_hold_max",
        SetupField::AvoidTurnDeg => "timing.avoid_turn_min_deg",
        SetupField::RadioWaitMs => "timing.radio_wait_ms",
        SetupField::RadioCell => "radio_cell",
        SetupField::HearingMargin => "body.speed",
        SetupField::Model => "model",
        SetupField::Restore => "checkpoint",
    }
}

fn toml_error(e: toml::de::Error, text: &str) -> ScenarioError {
    let msg = e.message().trim().to_string();
    // The dotted key from the position; "unknown field `x`" names at least x.
    let named = msg.split('`').nth(1).filter(|_| msg.starts_with("unknown field")).map(str::to_string);
    let at = e.span().map(|s| s.start);
    let key = match (named, at.and_then(|a| key_at(text, a))) {
        (Some(n), Some(k)) if k == n || k.ends_with(&format!(".{n}")) => k,
        // The position is the table's header: the unknown key is in that table.
        (Some(n), Some(table)) => format!("{table}.{n}"),
        (Some(n), None) => n,
        (None, k) => k.unwrap_or_default(),
    };
    let pos = at.map(|a| format!(" (at byte {a})")).unwrap_or_default();
    ScenarioError { key, reason: format!("{msg}{pos}") }
}

/// The dotted key of the `key = value` line holding byte `at`, if any.
fn key_at(text: &str, at: usize) -> Option<String> {
    let mut table = String::new();
    let mut start = 0;
    for line in text.split_inclusive('\n') {
        let end = start + line.len();
        let l = line.trim();
        if l.starts_with('[') {
            table = l.trim_matches(|c| c == '[' || c == ']').trim().to_string();
        }
        if at >= start && at < end.max(start + 1) {
            if l.starts_with('[') {
                return Some(table);
            }
            let (k, _) = l.split_once('=')?;
            let k = k.trim().trim_matches('"');
            return Some(if table.is_empty() { k.to_string() } else { format!("{table}.{k}") });
        }
        start = end;
    }
    None
}

/// Apply one `dotted.key=value` override to the TOML table.
fn apply_set(table: &mut toml::Table, set: &str) -> Result<(), ScenarioError> {
    let (key, raw) = set.split_once('=').ok_or_else(|| err(set, "an override is written key=value"))?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|p| p.is_empty()) {
        return Err(err(key, "bad key"));
    }
    // A TOML value if it parses as one, else a bare string.
    let value: toml::Value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = table;
    let mut i = 0;
    while i < parts.len() {
        let p = parts[i];
        if i + 1 == parts.len() {
            cur.insert(p.to_string(), value);
            return Ok(());
        }
        let here = parts[..=i].join(".");
        let entry = cur.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match entry {
            toml::Value::Table(t) => t,
            // An array of named tables (`[[robots.group]]`): the next part
            // names one, e.g. `robots.group.scouts.count=4`.
            toml::Value::Array(a) => {
                let name = parts[i + 1];
                i += 1;
                if i + 1 == parts.len() {
                    return Err(err(
                        key,
                        format!("names one of {here}: set one of its keys, e.g. {here}.{name}.count"),
                    ));
                }
                let named = |t: &&mut toml::Table| t.get("name").and_then(|n| n.as_str()) == Some(name);
                a.iter_mut()
                    .filter_map(|v| v.as_table_mut())
                    .find(named)
                    .ok_or_else(|| err(&format!("{here}.{name}"), format!("no {here} is named {name:?}")))?
            }
            _ => return Err(err(&here, "is not a table")),
        };
        i += 1;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_papers() {
        let s = Scenario::from_toml("", &[]).unwrap();
        assert_eq!(s.robots.total(), 40);
        assert_eq!(s.targets.total(), 100);
        assert_eq!(s.comm_range, 200.0);
        let z = s.zones();
        assert_eq!((z[0].colour, z[0].cx, z[0].cy), (Colour::Red, 2266.5, 2266.5));
        assert_eq!((z[2].colour, z[2].cx, z[2].cy), (Colour::Yellow, 400.5, 400.5));
        // round trip through TOML
        assert_eq!(Scenario::from_toml(&s.to_toml(), &[]).unwrap(), s);
    }

    fn key_of(text: &str, sets: &[&str]) -> ScenarioError {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml(text, &sets).unwrap_err()
    }

    #[test]
    fn errors_name_the_key() {
        assert_eq!(key_of("comm_rnage = 3", &[]).key, "comm_rnage");
        assert_eq!(key_of("comm_range = \"far\"", &[]).key, "comm_range", "{}", key_of("comm_range = \"far\"", &[]));
        assert_eq!(key_of("comm_range = -1", &[]).key, "comm_range");
        assert_eq!(key_of("comm_range = 0", &[]).key, "comm_range");
        assert_eq!(key_of("loss = 1.5", &[]).key, "loss");
        assert_eq!(key_of("[robots]\nignorant = 60000", &[]).key, "robots");
        assert_eq!(key_of("[arena]\nzone_offset = 2000", &[]).key, "arena.zone_offset");
        assert_eq!(key_of("modality = \"XYZ\"", &[]).key, "modality");
        assert!(key_of("modality = \"XYZ\"", &[]).reason.contains("XYZ"));
        assert!(key_of("this is not toml", &[]).reason.contains("byte"));
        assert_eq!(key_of("[body]\nspeed = \"fast\"", &[]).key, "body.speed");
        assert_eq!(key_of("", &["robots.ignorant=x"]).key, "robots.ignorant");
        assert_eq!(key_of("", &["robots.purple=3"]).key, "robots.purple");
        assert_eq!(key_of("", &["model.bogus=3"]).key, "model.bogus");
        assert_eq!(key_of("", &["model.responders=some"]).key, "model.responders");
        assert_eq!(key_of("", &["comm_range"]).key, "comm_range");
        assert_eq!(key_of("", &["comm_range.x=3"]).key, "comm_range");
        assert_eq!(key_of("[[arena.obstacles]]\nx=-5\ny=0\nw=10\nh=10", &[]).key, "arena.obstacles[0]");
    }

    /// Every validation rule names its key (and each input is wrong in that key only).
    #[test]
    fn each_validation_error_names_its_key() {
        for (sets, key) in [
            (&["radio_cell=10"][..], "radio_cell"),
            (&["radio_cell=-1"][..], "radio_cell"),
            (&["ticks=0"][..], "ticks"),
            (&["ticks=300000000000000"][..], "ticks"),
            (&["arena.spawn_side=5000"][..], "arena.spawn_side"),
            (&["arena.spawn_side=0"][..], "arena.spawn_side"),
            (&["robots.ignorant=20000"][..], "robots"),
            (&["robots.ignorant=0", "robots.multi=0"][..], "robots"),
            (&["targets.red=2000000"][..], "targets"),
            (&["timing.walk_hold_min=300"][..], "timing.walk_hold_min"),
            (&["timing.avoid_turn_min_deg=90"][..], "timing.avoid_turn_min_deg"),
            (&["timing.deadline_ms=0"][..], "timing.deadline_ms"),
            (&["timing.strikes=0"][..], "timing.strikes"),
            (&["timing.query_wait=2000000000000"][..], "timing.query_wait"),
            (&["timing.no_look=2000000000000"][..], "timing.no_look"),
            (&["timing.radio_wait_ms=99999999999"][..], "timing.radio_wait_ms"),
            (&["buffer_ttl=2000000000000"][..], "buffer_ttl"),
            (&["body.speed=0"][..], "body.speed"),
            (&["arena.width=-1"][..], "arena.width"),
        ] {
            let e = key_of("", sets);
            assert_eq!(e.key, key, "{sets:?}: {e}");
        }
        assert!(Scenario::from_toml("", &[]).is_ok(), "the defaults are valid");
    }

    #[test]
    fn overrides_apply() {
        let s = Scenario::from_toml("", &["robots.ignorant=9".into(), "comm_range=500".into(), "modality=QRA".into()])
            .unwrap();
        assert_eq!(s.robots.ignorant, 9);
        assert_eq!(s.comm_range, 500.0);
        assert_eq!(s.modality, Modality::Qra);
    }

    const ITEM: &str = "<sq><c>(target_seen)<c>(target_is_red)<a>(pick)<a>(dest_red)<e>";

    fn group(body: &str) -> String {
        format!("[robots]\nignorant = 3\n[[robots.group]]\n{body}\n")
    }

    #[test]
    fn groups_get_ids_after_the_built_in_types_and_round_trip_resolved() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("trees")).unwrap();
        std::fs::write(dir.path().join("trees/t.sbt"), format!("\n  {ITEM}\n")).unwrap();
        let text = format!(
            "{}[[robots.group]]\nname = \"b\"\ncount = 2\ncolours = [\"blue\", \"green\"]\n",
            group("name = \"a\"\ncount = 4\ntree = \"trees/t.sbt\"")
        );
        let s = Scenario::from_toml_in(&text, &[], dir.path()).unwrap();
        assert_eq!(s.robots.total(), 3 + 1 + 4 + 2);
        let g = s.groups();
        let names: Vec<(&str, u16, u16)> = g.iter().map(|g| (g.name.as_str(), g.first, g.count)).collect();
        assert_eq!(names, [("ignorant", 0, 3), ("multi", 3, 1), ("a", 4, 4), ("b", 8, 2)]);
        assert_eq!(g[2].known.iter().collect::<Vec<_>>(), [Colour::Red]);
        assert!(matches!(&g[2].prior, Prior::Items(v) if v.len() == 1));
        assert_eq!(g[3].prior, Prior::Colours(g[3].known));
        // The run's scenario.toml carries the tree: it loads anywhere, file or not.
        let back = Scenario::from_toml_in(&s.to_toml(), &[], Path::new("/nonexistent")).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.groups(), g);
    }

    #[test]
    fn a_group_is_overridden_by_its_name() {
        let text = format!(
            "{}[[robots.group]]\nname = \"b\"\ncount = 1\ncolours = [\"red\"]\n",
            group("name = \"a\"\ncount = 1\ncolours = []")
        );
        let s =
            Scenario::from_toml(&text, &["robots.group.b.count=4".into(), "robots.group.a.colours=[\"blue\"]".into()])
                .unwrap();
        assert_eq!((s.robots.group[0].count, s.robots.group[1].count), (1, 4));
        assert_eq!(s.robots.group[0].colours, Some(vec![Colour::Blue]));
        assert_eq!(key_of(&text, &["robots.group.c.count=2"]).key, "robots.group.c");
        assert_eq!(key_of(&text, &["robots.group.b=2"]).key, "robots.group.b");
        assert_eq!(key_of(&text, &["robots.group.b.instead_of=\"red\""]).key, "robots.group[1].instead_of");
        // A group may be empty (a sweep's zero), and may take its robots from a type.
        let s = Scenario::from_toml(
            &text,
            &["robots.group.b.count=0".into(), "robots.group.a.instead_of=\"ignorant\"".into()],
        )
        .unwrap();
        assert_eq!((s.robots.total(), s.robots.of_types()[0].1), (4, 2));
        assert_eq!(s.groups().iter().map(|g| (g.first, g.count)).collect::<Vec<_>>(), [(0, 2), (2, 1), (3, 1), (4, 0)]);
    }

    #[test]
    fn the_paper_preset_sets_its_keys_unless_the_scenario_does() {
        use ikt_wire::model::{Eavesdrop, Preset, Responders};
        let s = Scenario::from_toml("", &["model.preset=\"paper\"".into()]).unwrap();
        assert_eq!(
            (s.model.preset, s.model.eavesdrop, s.model.responders),
            (Preset::Paper, Eavesdrop::Both, Responders::First)
        );
        let s = Scenario::from_toml("[model]\npreset = \"paper\"\nresponders = \"all\"\n", &[]).unwrap();
        assert_eq!((s.model.eavesdrop, s.model.responders), (Eavesdrop::Both, Responders::All), "a key set wins");
        // What a run writes reads back the same.
        assert_eq!(Scenario::from_toml(&s.to_toml(), &[]).unwrap(), s);
        assert_eq!(Scenario::from_toml("", &[]).unwrap().model, ikt_wire::model::Model::default());
        assert_eq!(key_of("", &["model.preset=\"thesis\""]).key, "model.preset");
    }

    #[test]
    fn a_bad_group_names_its_key_and_a_bad_file_its_position() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("bad.xml"),
            "<root BTCPP_format=\"4\">\n <BehaviorTree ID=\"x\">\n  <fly/>\n </BehaviorTree>\n</root>\n",
        )
        .unwrap();
        std::fs::write(dir.path().join("bad.sbt"), "<sq><c>(target_seen)\n<a>(fly)<e>").unwrap();
        for (body, key, says) in [
            ("name = \"Bad Name\"\ncount = 1\ncolours = []", "robots.group[0].name", "a-z"),
            ("name = \"multi\"\ncount = 1\ncolours = []", "robots.group[0].name", "built-in"),
            (
                "name = \"a\"\ncount = 4\ncolours = []\ninstead_of = \"ignorant\"",
                "robots.group[0].instead_of",
                "which has 3",
            ),
            ("name = \"a\"\ncount = 1", "robots.group[0].name", "either"),
            ("name = \"a\"\ncount = 1\ncolours = [\"red\", \"red\"]", "robots.group[0].colours", "twice"),
            ("name = \"a\"\ncount = 1\ncolours = [\"red\"]\nstringbt = \"x\"", "robots.group[0].colours", "not both"),
            ("name = \"a\"\ncount = 1\nstringbt = \"<a>(pick)\"", "robots.group[0].stringbt", "Sequence"),
            ("name = \"a\"\ncount = 1\ntree = \"missing.xml\"", "robots.group[0].tree", "missing.xml"),
            ("name = \"a\"\ncount = 1\ntree = \"bad.xml\"", "robots.group[0].tree", "bad.xml: line 3, column"),
            ("name = \"a\"\ncount = 1\ntree = \"bad.sbt\"", "robots.group[0].tree", "fly"),
            (
                "name = \"a\"\ncount = 1\nstringbt = \"<sq><c>(target_seen)<a>(query)<e>\"",
                "robots.group[0].stringbt",
                "control task",
            ),
            ("name = \"a\"\ncount = 1\ncolour = [\"red\"]", "robots.group", "colour"),
        ] {
            let e = Scenario::from_toml_in(&group(body), &[], dir.path()).unwrap_err();
            assert!(e.key.starts_with(key) && e.to_string().contains(says), "{body}: {e}");
        }
        let two = format!(
            "{}[[robots.group]]\nname = \"a\"\ncount = 1\ncolours = []\n",
            group("name = \"a\"\ncount = 1\ncolours = []")
        );
        assert!(Scenario::from_toml(&two, &[]).unwrap_err().to_string().contains("second group"));
        let e =
            Scenario::from_toml_in(&group("name = \"a\"\ncount = 1\ntree = \"bad.sbt\""), &[], dir.path()).unwrap_err();
        assert!(e.reason.contains("line 2, column 5"), "{e}");
    }
}
