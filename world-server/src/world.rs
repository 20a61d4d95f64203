//! The world: physics, radio and metrics advanced one tick at a time from
//! the robots' actions. Pure: no I/O, no clock.

use crate::metrics::{mean_level, state_counts, Collected, Distrust, GroupSummary, Row, Summary};
use crate::physics::Physics;
use crate::radio::{RadioModel, Station};
use crate::scenario::GroupPlan;
use crate::scenario::Scenario;
use ikt_net::parallel::Pool;
use ikt_wire::cells::CellGrid;
use ikt_wire::codec::decode;
use ikt_wire::counters::Counters;
use ikt_wire::keys::{Key, RadioKind};
use ikt_wire::model::MotionRule;
use ikt_wire::msg::Prior;
use ikt_wire::msg::{
    Action, AgentSetup, Expect, Radio, RadioBody, Report, RobotState, RobotView, SensorSample, TargetView, Telemetry,
    MAX_RADIO_PER_TICK,
};
use ikt_wire::trust::{Conduct, MAX_DISTRUSTED};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::borrow::Borrow;

/// Telemetry positions are for eyes: two decimals keep the JSON small.
fn round(v: f64, scale: f64) -> f64 {
    (v * scale).round() / scale
}

/// Time-series rows are recorded every this many ticks.
pub const ROW_EVERY: u64 = 100;

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
/// What the world keeps of one robot.
pub struct Slot {
    /// Its group: an index into [`World::groups`].
    pub group: u16,
    /// False once recorded dead.
    pub alive: bool,
    /// What it said it was doing.
    pub state: RobotState,
    /// Its last report.
    pub report: Report,
    /// Its last tree (stringBT).
    pub tree: Option<String>,
    /// Targets it delivered to their zone.
    #[serde(default)]
    pub delivered: u32,
    /// Targets it put down in a zone of another colour.
    #[serde(default)]
    pub misplaced: u32,
    /// (peer, tick) for each peer it stopped believing (`model.trust`), the first time.
    #[serde(default)]
    pub distrusted: Vec<(u16, u64)>,
}

impl Slot {
    /// Keep this robot's latest report; what only the world measures is not
    /// the robot's to report, so those fields are zeroed.
    pub fn take_report(&mut self, r: Report) {
        self.report = Report { counters: r.counters.counted_by_agent(), known: r.known };
    }

    /// Robot `me` of `robots` says it stopped believing these peers at
    /// `tick`: the first time for each real peer is kept, at most
    /// `MAX_DISTRUSTED` of them.
    fn take_distrust(&mut self, me: usize, robots: usize, tick: u64, peers: &[ikt_wire::RobotId]) {
        let list = &mut self.distrusted;
        for p in peers.iter().take(MAX_DISTRUSTED) {
            let ok = (p.0 as usize) < robots && p.0 as usize != me && !list.iter().any(|(q, _)| *q == p.0);
            if ok && list.len() < MAX_DISTRUSTED {
                list.push((p.0, tick));
            }
        }
    }
}

/// What the first pass of a tick's apply found for one robot, besides its move.
struct Taken {
    /// Its action carried a tree.
    tree: bool,
    /// It acted, alive, and asked to pick this target up.
    pick: Option<u32>,
    /// It acted, alive, and asked to put its target down.
    place: bool,
    /// Alive, and no action came.
    missed: bool,
}

/// The arena and every robot's record, advanced one tick at a time.
pub struct World {
    /// The scenario.
    pub scenario: Scenario,
    /// Its groups (built-in types with robots first), robot ids in order.
    pub groups: Vec<GroupPlan>,
    /// The bodies.
    pub phys: Physics,
    radio: RadioModel,
    /// The current tick.
    pub tick: u64,
    /// One per robot, by id.
    pub slots: Vec<Slot>,
    expect: Vec<Vec<Expect>>,
    /// Each robot as the radio model sees it this tick.
    stations: Vec<Station>,
    /// Per robot, the sequence numbers of its radio messages of this tick that
    /// reached the world (bit i = seq i): only what arrived is ever expected.
    arrived: Vec<u64>,
    pub(crate) grid: CellGrid,
    /// What the world counts itself (radio refused, decode errors, deadline
    /// misses, foreign messages); added to the agents' sum.
    pub own: Counters,
    /// The time series so far.
    pub rows: Vec<Row>,
    /// The tick every target was collected by.
    pub completed_tick: Option<u64>,
    /// Robots recorded dead, in the order they died.
    pub dead_robots: Vec<u16>,
    /// Why the run ended before its end, if it did.
    pub stopped: Option<String>,
    /// Robots whose tree changed since the last telemetry frame.
    trees_changed: Vec<u16>,
    /// How many times the run rolled back to a checkpoint (or resumed): what
    /// samples, actions and radio carry, so that older messages are stale.
    pub epoch: u32,
    /// Actions and radio of an older epoch that arrived (dropped).
    pub stale: u64,
}

impl World {
    /// The world at tick 0 (bodies placed by the seed).
    pub fn new(scenario: Scenario) -> World {
        let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
        let phys = Physics::spawn(&scenario, &mut rng);
        let mut radio_rng = ChaCha8Rng::seed_from_u64(scenario.seed);
        radio_rng.set_stream(1);
        let radio = RadioModel::new(scenario.comm_range, scenario.loss, radio_rng);
        let groups = scenario.groups();
        let slots: Vec<Slot> = groups
            .iter()
            .enumerate()
            .flat_map(|(k, g)| {
                std::iter::repeat_n(
                    Slot {
                        group: k as u16,
                        alive: true,
                        state: RobotState::RandomWalk,
                        report: Report { known: g.known, ..Report::default() },
                        tree: None,
                        delivered: 0,
                        misplaced: 0,
                        distrusted: Vec::new(),
                    },
                    g.count as usize,
                )
            })
            .collect();
        let n = slots.len();
        let scenario_cell = scenario.cell_side();
        let mut w = World {
            scenario,
            groups,
            phys,
            radio,
            tick: 0,
            slots,
            expect: vec![Vec::new(); n],
            stations: vec![Station { alive: true, ..Station::default() }; n],
            arrived: vec![0; n],
            grid: CellGrid::new(scenario_cell),
            own: Counters::default(),
            rows: Vec::new(),
            completed_tick: None,
            dead_robots: Vec::new(),
            stopped: None,
            trees_changed: Vec::new(),
            epoch: 0,
            stale: 0,
        };
        w.record_row(&Pool::one());
        w
    }

    /// The loss generator (a checkpoint keeps where it is).
    pub(crate) fn radio_rng(&self) -> &ChaCha8Rng {
        self.radio.rng()
    }

    pub(crate) fn set_radio_rng(&mut self, rng: ChaCha8Rng) {
        self.radio.set_rng(rng);
    }

    /// Per robot, what its next sample lists.
    pub(crate) fn expect(&self) -> &[Vec<Expect>] {
        &self.expect
    }

    pub(crate) fn set_expect(&mut self, e: Vec<Vec<Expect>>) {
        self.expect = e;
    }

    /// Robots whose tree changed since the last telemetry frame.
    pub(crate) fn trees_changed(&self) -> &[u16] {
        &self.trees_changed
    }

    pub(crate) fn set_trees_changed(&mut self, t: Vec<u16>) {
        self.trees_changed = t;
    }

    /// How many robots.
    pub fn robots(&self) -> usize {
        self.slots.len()
    }

    /// What robot `i` needs to know, sent with tick 0.
    pub fn setup_for(&self, i: usize) -> AgentSetup {
        let g = self.slots.get(i).and_then(|s| self.groups.get(s.group as usize));
        match g {
            Some(g) => self.scenario.agent_setup(g.prior.clone(), g.conduct),
            None => self.scenario.agent_setup(Prior::Colours(Default::default()), Conduct::Honest),
        }
    }

    /// A radio message reached the world (it hears every cell). It counts only
    /// if its key and body agree on the sender and kind, it is of this tick, its
    /// sequence number is in bounds, the sender is alive, and the key's cell is
    /// the one the sender really is in. Returns whether it was accepted.
    pub fn on_radio(&mut self, key: Key, payload: &[u8]) -> bool {
        let Key::Radio { kind, cell, sender } = key else { return false };
        let m: Radio = match decode(payload) {
            Ok(m) => m,
            Err(_) => {
                self.own.decode_errors += 1;
                return false;
            }
        };
        if m.epoch != self.epoch {
            self.stale += 1;
            return false; // sent before the run rolled back: stale, not wrong
        }
        let i = sender.0 as usize;
        let kind_ok = match m.body {
            RadioBody::Query { .. } => kind == RadioKind::Query,
            RadioBody::Response { .. } => kind == RadioKind::Response,
        };
        let ok = kind_ok
            && m.sender == sender
            && m.tick == self.tick
            && m.seq < MAX_RADIO_PER_TICK
            && i < self.slots.len()
            && self.slots[i].alive
            && self.grid.cell_of(self.phys.robots[i].x, self.phys.robots[i].y) == cell;
        if ok {
            self.arrived[i] |= 1u64 << m.seq;
        } else {
            self.own.radio_rejected += 1;
        }
        ok
    }

    /// The sensor sample of robot `i` for the current tick.
    pub fn sample(&self, i: usize, finish: bool) -> SensorSample {
        let r = &self.phys.robots[i];
        let senses = self.phys.sense(i);
        SensorSample {
            tick: self.tick,
            pose: ikt_wire::msg::Pose { x: r.x, y: r.y, heading: r.heading },
            target: senses.target,
            collision: senses.collision,
            zone: senses.zone,
            carrying: self.phys.carried_colour(i),
            expect: self.expect[i].clone(),
            setup: (self.tick == 0).then(|| Box::new(self.setup_for(i))),
            finish,
            epoch: self.epoch,
            checkpoint: false,
            restore: None,
        }
    }

    /// Keep robot `i`'s latest report (see [`Slot::take_report`]).
    pub fn take_report(&mut self, i: usize, r: Report) {
        self.slots[i].take_report(r);
    }

    /// Record robot `i` dead; what it carried drops where it is.
    pub fn kill(&mut self, i: usize) {
        if self.slots[i].alive {
            self.slots[i].alive = false;
            self.dead_robots.push(i as u16);
            self.phys.drop_carried(i);
        }
    }

    /// Apply the actions of the current tick (None: the robot did nothing)
    /// and advance to the next tick.
    pub fn apply(&mut self, actions: &[Option<Action>]) {
        self.apply_on(actions, &Pool::one())
    }

    /// `apply`, the moves planned on `pool`'s threads (the same world for
    /// any pool); the actions as they are held (the barrier keeps them boxed).
    pub fn apply_on<A: Borrow<Action> + Sync>(&mut self, actions: &[Option<A>], pool: &Pool) {
        // One pass over the actions, on the pool: each robot's record is its
        // own, and with 10 000 robots each pass is a cache miss per robot
        // (read here, the actions were written on the agents' threads). Each
        // move is planned there too, from where everyone stood before the
        // tick (what a plan reads: picks and places move no robot). The
        // rest of the tick goes over the few robots with more to do, found
        // on the pool, in id order.
        let (robots, arrived, phys) = (self.slots.len(), &self.arrived, &self.phys);
        let take = |i: usize, slot: &mut Slot, st: &mut Station| {
            let r = &phys.robots[i];
            *st = Station { pos: (r.x, r.y), alive: slot.alive, sent: 0 };
            let mut t = Taken { tree: false, pick: None, place: false, missed: false };
            let Some(a) = actions.get(i).and_then(Option::as_ref).map(Borrow::borrow) else {
                t.missed = slot.alive;
                return (None, t);
            };
            if let Some(tree) = &a.tree {
                slot.tree = Some(tree.clone());
                t.tree = true;
            }
            // What arrived, in an unbroken run from seq 0, and no more than
            // announced: an over-announcing or crashed sender delays nobody.
            let got = (!arrived.get(i).copied().unwrap_or(0)).trailing_zeros() as u16;
            st.sent = got.min(a.radio_sent);
            if let Some(r) = &a.report {
                slot.take_report(**r);
            }
            slot.state = a.state;
            if let Some(d) = &a.distrusted {
                slot.take_distrust(i, robots, a.tick, d);
            }
            if !slot.alive {
                return (None, t);
            }
            (t.pick, t.place) = (a.pick, a.place);
            (phys.plan(i, a.motion), t)
        };
        let (plans, taken) = pool.zip_mut_unzip(&mut self.slots, &mut self.stations, take);
        let more = pool.positions(&taken, |_, t| t.tree || t.missed || t.pick.is_some() || t.place);
        for &i in &more {
            if taken[i].tree {
                self.trees_changed.push(i as u16);
            }
            if taken[i].missed {
                self.own.deadline_misses += 1;
            }
        }
        self.arrived.iter_mut().for_each(|a| *a = 0);
        // Heard in the next tick, from where everyone was in this one.
        // The bodies have not moved yet: the physics grid and the stations
        // hold every robot where it stood this tick.
        let phys = &self.phys;
        self.radio.hear_near(&self.stations, &mut self.expect, pool, |x, y, r, f| phys.robots_near(x, y, r, f));
        for &i in &more {
            if let Some(t) = taken[i].pick {
                self.phys.pick(i, t);
            }
        }
        for &i in &more {
            if !taken[i].place {
                continue;
            }
            let carried = self.phys.carried_colour(i);
            let r = &self.phys.robots[i];
            let zone = self.phys.zone_at(r.x, r.y);
            if self.phys.place(i).is_some() {
                self.slots[i].delivered += 1;
            } else if carried.is_some() && zone.is_some() && zone != carried {
                self.slots[i].misplaced += 1;
                self.own.wrong_deliveries += 1;
            }
        }
        match self.scenario.model.motion {
            // Decided on the pool too, each from the positions before the tick.
            MotionRule::Simultaneous => self.phys.commit_at_once(&plans, pool),
            // Committed in id order: the same moves as driving each in turn.
            MotionRule::Sequential => {
                for (i, plan) in plans.into_iter().enumerate() {
                    if let Some(plan) = plan {
                        self.phys.commit(i, plan);
                    }
                }
            }
        }
        self.tick += 1;
        if self.completed_tick.is_none() && self.all_collected() {
            self.completed_tick = Some(self.tick);
        }
        if self.tick.is_multiple_of(ROW_EVERY) {
            self.record_row(pool);
        }
    }

    /// Targets delivered per colour.
    pub fn collected(&self) -> [u32; 4] {
        self.phys.delivered
    }

    /// Every target delivered.
    pub fn all_collected(&self) -> bool {
        self.collected().iter().sum::<u32>() == self.scenario.targets.total()
    }

    /// The tick cap is reached, or every target collected (if the scenario stops then).
    pub fn done(&self) -> bool {
        self.tick >= self.scenario.ticks || (self.scenario.stop_when_collected && self.all_collected())
    }

    /// Every counter of the run: the agents' reports summed, plus the world's own.
    pub fn totals(&self) -> Counters {
        let mut t = self.own;
        for s in &self.slots {
            t.add(&s.report.counters);
        }
        t
    }

    /// Robots knowing 0, 1, .. 4 colours.
    pub fn levels(&self) -> [u32; 5] {
        let mut l = [0u32; 5];
        for s in &self.slots {
            l[s.report.known.len().min(4)] += 1;
        }
        l
    }

    /// Robots knowing 0, 1, .. 4 colours, per group (their sum is [`World::levels`]).
    pub fn group_levels(&self) -> Vec<[u32; 5]> {
        let mut v = vec![[0u32; 5]; self.groups.len()];
        for s in &self.slots {
            if let Some(l) = v.get_mut(s.group as usize) {
                l[s.report.known.len().min(4)] += 1;
            }
        }
        v
    }

    fn row(&self, pool: &Pool) -> Row {
        let group_levels = self.group_levels();
        Row {
            tick: self.tick,
            collected: self.collected(),
            levels: sum_levels(&group_levels),
            group_levels,
            states: state_counts(self.slots.iter().map(|s| s.state)),
            dead: self.dead_robots.len() as u32,
            in_range: self.pairs_in_range_on(pool),
            counters: self.totals(),
        }
    }

    /// Pairs of live robots within radio range of each other, from where the
    /// bodies are now (the radio's own rule: distance ≤ range).
    pub fn pairs_in_range(&self) -> u64 {
        self.pairs_in_range_on(&Pool::one())
    }

    /// [`World::pairs_in_range`], each robot's pairs counted on `pool` (at
    /// 10 000 robots a grid look-up of the radio range each, every row).
    pub fn pairs_in_range_on(&self, pool: &Pool) -> u64 {
        let range = self.scenario.comm_range;
        let r2 = range * range;
        let robots = &self.phys.robots;
        let live = |i: usize| self.slots.get(i).is_some_and(|s| s.alive);
        let pairs_of = |i: usize| {
            let mut n = 0u64;
            let a = &robots[i];
            if live(i) {
                self.phys.robots_near(a.x, a.y, range, &mut |j| {
                    let j = j as usize;
                    if j > i && live(j) {
                        let b = &robots[j];
                        let (dx, dy) = (b.x - a.x, b.y - a.y);
                        if dx * dx + dy * dy <= r2 {
                            n += 1;
                        }
                    }
                });
            }
            n
        };
        pool.map_range(robots.len(), pairs_of).into_iter().sum()
    }

    /// The share of live robots' pairs within range, averaged over the rows.
    pub fn coverage(&self) -> f64 {
        let robots = self.slots.len() as u64;
        let shares: Vec<f64> = self
            .rows
            .iter()
            .filter_map(|r| {
                let live = robots.saturating_sub(r.dead as u64);
                let pairs = live * live.saturating_sub(1) / 2;
                (pairs > 0).then(|| r.in_range as f64 / pairs as f64)
            })
            .collect();
        if shares.is_empty() {
            0.0
        } else {
            shares.iter().sum::<f64>() / shares.len() as f64
        }
    }

    fn record_row(&mut self, pool: &Pool) {
        let r = self.row(pool);
        self.rows.push(r);
    }

    /// The last row, recorded at the end of the run if the tick is not a multiple of 100.
    pub fn finish_rows(&mut self) {
        let r = self.row(&Pool::one());
        match self.rows.last_mut() {
            Some(last) if last.tick == r.tick => *last = r,
            _ => self.rows.push(r),
        }
    }

    /// Mean of the collected count over [0, ticks cap], from the rows (every
    /// 100 ticks) and the count at the end carried to the cap.
    pub fn collected_over_time(&self) -> f64 {
        let cap = self.scenario.ticks.max(1) as f64;
        let mut area = 0.0;
        let mut prev: Option<(u64, u32)> = None;
        for r in &self.rows {
            if let Some((t, c)) = prev {
                area += c as f64 * (r.tick - t) as f64;
            }
            prev = Some((r.tick, r.total()));
        }
        if let Some((t, c)) = prev {
            area += c as f64 * (self.scenario.ticks.saturating_sub(t)) as f64;
        }
        area / cap
    }

    fn group_slots<'a>(&'a self, g: &GroupPlan) -> impl Iterator<Item = &'a Slot> + 'a {
        self.slots.iter().skip(g.first as usize).take(g.count as usize)
    }

    /// Every robot's distrust of a peer, by robot then peer.
    fn distrust(&self) -> Vec<Distrust> {
        let misleads = |p: u16| {
            self.slots
                .get(p as usize)
                .and_then(|s| self.groups.get(s.group as usize))
                .is_some_and(|g| g.conduct.misleads())
        };
        let mut v: Vec<Distrust> = self
            .slots
            .iter()
            .enumerate()
            .flat_map(|(i, s)| {
                s.distrusted.iter().map(move |&(peer, tick)| Distrust {
                    by: i as u16,
                    peer,
                    tick,
                    misleading: misleads(peer),
                })
            })
            .collect();
        v.sort_by_key(|d| (d.by, d.peer));
        v
    }

    /// `summary.json` as of now.
    pub fn summary(&self, wall_seconds: f64) -> Summary {
        let t = self.totals();
        let by_group = self.group_levels();
        let mut dead = self.dead_robots.clone();
        dead.sort_unstable();
        Summary {
            name: self.scenario.name.clone(),
            modality: self.scenario.modality.name().into(),
            seed: self.scenario.seed,
            robots: self.slots.len(),
            targets: self.scenario.targets.total(),
            ticks_limit: self.scenario.ticks,
            complete: self.stopped.is_none(),
            stopped: self.stopped.clone(),
            ticks_run: self.tick,
            completed_tick: self.completed_tick,
            collected_over_time: self.collected_over_time(),
            collected: Collected::of(self.collected()),
            eq_percent: if t.queries == 0 { 0.0 } else { 100.0 * t.effective_queries as f64 / t.queries as f64 },
            coverage: self.coverage(),
            knowledge_levels: sum_levels(&by_group),
            groups: self
                .groups
                .iter()
                .zip(by_group)
                .map(|(g, l)| GroupSummary {
                    name: g.name.clone(),
                    first: g.first,
                    count: g.count,
                    known_at_start: g.known.iter().collect(),
                    items: g.items.clone(),
                    knowledge_levels: l,
                    mean_level: mean_level(&l),
                    conduct: g.conduct,
                    delivered: self.group_slots(g).map(|s| s.delivered).sum(),
                    wrong_deliveries: self.group_slots(g).map(|s| s.misplaced).sum(),
                })
                .collect(),
            distrust: self.distrust(),
            dead_robots: dead,
            wall_seconds,
            ticks_per_second: if wall_seconds > 0.0 { self.tick as f64 / wall_seconds } else { 0.0 },
            // Filled in by the shell that drives the world (`server.rs`): only it knows the transport.
            world: Default::default(),
            hubs: Default::default(),
            recovered: Default::default(),
            counters: t,
        }
    }

    /// The trees that changed since the last call (for the next telemetry frame).
    pub fn take_changed_trees(&mut self) -> Vec<ikt_wire::msg::TreeView> {
        let mut ids = std::mem::take(&mut self.trees_changed);
        ids.sort_unstable();
        ids.dedup();
        ids.into_iter()
            .filter_map(|i| {
                self.slots[i as usize].tree.clone().map(|stringbt| ikt_wire::msg::TreeView { id: i, stringbt })
            })
            .collect()
    }

    /// A telemetry frame as of now.
    pub fn telemetry(&self, run: &str, finished: bool) -> Telemetry {
        let t = self.totals();
        Telemetry {
            run: run.to_string(),
            tick: self.tick,
            arena: [self.scenario.arena.width, self.scenario.arena.height],
            comm_range: self.scenario.comm_range,
            zones: self.phys.zones.clone(),
            robots: self
                .phys
                .robots
                .iter()
                .zip(&self.slots)
                .enumerate()
                .map(|(i, (r, s))| RobotView {
                    id: i as u16,
                    x: round(r.x, 100.0),
                    y: round(r.y, 100.0),
                    heading: round(r.heading, 1000.0),
                    state: s.state,
                    carrying: self.phys.carried_colour(i),
                    known: s.report.known.iter().collect(),
                    alive: s.alive,
                    group: s.group,
                    distrusts: s.distrusted.iter().map(|d| d.0).collect(),
                })
                .collect(),
            targets: self
                .phys
                .free_targets()
                .map(|t| TargetView { x: round(t.x, 100.0), y: round(t.y, 100.0), colour: t.colour })
                .collect(),
            collected: self.collected(),
            counters: t,
            finished,
            trees: vec![],
            groups: self
                .groups
                .iter()
                .map(|g| ikt_wire::msg::GroupView {
                    name: g.name.clone(),
                    first: g.first,
                    count: g.count,
                    conduct: g.conduct,
                })
                .collect(),
        }
    }
}

/// Robots at each level over every group.
fn sum_levels(by_group: &[[u32; 5]]) -> [u32; 5] {
    let mut l = [0u32; 5];
    for g in by_group {
        for (a, b) in l.iter_mut().zip(g) {
            *a += b;
        }
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;
    use ikt_wire::codec::encode;
    use ikt_wire::RobotId;

    /// Pairs in range agree with every pair measured by hand, a dead robot
    /// takes its pairs with it, and coverage is their share of the live pairs.
    #[test]
    fn pairs_in_range_match_a_brute_force_count_and_coverage_their_share() {
        for range in [1.0, 150.0, 700.0, 1e5] {
            let mut s = Scenario::default();
            s.robots.ignorant = 12;
            s.comm_range = range;
            // Cells must hold a hearing disc, whose margin outgrows a tiny range.
            s.radio_cell = range.max(200.0);
            s.validate().unwrap();
            let mut w = World::new(s);
            let brute = |w: &World| {
                let r = &w.phys.robots;
                let mut n = 0;
                for i in 0..r.len() {
                    for j in i + 1..r.len() {
                        let live = w.slots[i].alive && w.slots[j].alive;
                        let (dx, dy) = (r[j].x - r[i].x, r[j].y - r[i].y);
                        n += u64::from(live && dx * dx + dy * dy <= range * range);
                    }
                }
                n
            };
            let n = w.pairs_in_range();
            assert_eq!(n, brute(&w), "range {range}");
            assert_eq!(w.pairs_in_range_on(&Pool::new(2).unwrap().min_batch(2)), n, "range {range}, 2 threads");
            w.record_row(&Pool::one());
            let robots = w.slots.len() as u64;
            let all = robots * (robots - 1) / 2;
            assert!((w.coverage() - n as f64 / all as f64).abs() < 1e-12);
            if range >= 1e5 {
                assert_eq!(n, all);
                w.kill(3);
                assert_eq!(w.pairs_in_range(), (robots - 1) * (robots - 2) / 2);
            }
            if range == 1.0 {
                assert_eq!(w.coverage(), 0.0, "no two robots start a unit apart");
            }
        }
    }

    /// The world's radio checks, one wrong field at a time: each is refused
    /// and counted, and only the right message is expected by anyone.
    #[test]
    fn radio_is_accepted_only_with_the_right_kind_tick_seq_sender_and_cell() {
        let mut s = Scenario::default();
        s.robots.ignorant = 3;
        s.validate().unwrap();
        let mut w = World::new(s);
        let me = RobotId(1);
        let cell = w.grid.cell_of(w.phys.robots[1].x, w.phys.robots[1].y);
        let query =
            |tick, sender, seq| Radio { epoch: 0, tick, sender, seq, body: RadioBody::Query { s_q: "<sq><e>".into() } };
        let key = |kind, cell, sender| Key::Radio { kind, cell, sender };
        let other = ikt_wire::cells::Cell { x: cell.x + 1, y: cell.y };
        let wrong: Vec<(&str, Key, Vec<u8>)> = vec![
            ("kind", key(RadioKind::Response, cell, me), encode(&query(0, me, 0))),
            ("tick", key(RadioKind::Query, cell, me), encode(&query(1, me, 0))),
            ("seq", key(RadioKind::Query, cell, me), encode(&query(0, me, MAX_RADIO_PER_TICK))),
            ("sender in the body", key(RadioKind::Query, cell, me), encode(&query(0, RobotId(2), 0))),
            ("no such robot", key(RadioKind::Query, cell, RobotId(9)), encode(&query(0, RobotId(9), 0))),
            ("cell", key(RadioKind::Query, other, me), encode(&query(0, me, 0))),
        ];
        for (i, (what, k, bytes)) in wrong.into_iter().enumerate() {
            assert!(!w.on_radio(k, &bytes), "a message with the wrong {what} was accepted");
            assert_eq!(w.own.radio_rejected, i as u64 + 1, "{what}");
        }
        assert!(!w.on_radio(key(RadioKind::Query, cell, me), b"garbage"));
        assert_eq!(w.own.decode_errors, 1);
        assert_eq!(w.arrived[1], 0, "nothing refused is expected by anyone");
        assert!(w.on_radio(key(RadioKind::Query, cell, me), &encode(&query(0, me, 0))));
        assert_eq!(w.arrived[1], 1);
        // A dead sender is not heard.
        w.kill(2);
        let cell2 = w.grid.cell_of(w.phys.robots[2].x, w.phys.robots[2].y);
        assert!(!w.on_radio(key(RadioKind::Query, cell2, RobotId(2)), &encode(&query(0, RobotId(2), 0))));
        assert_eq!(w.own.radio_rejected, 7);
    }
}
