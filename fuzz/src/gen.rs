//! Hostile inputs built from the fuzzer's bytes: numbers at their edges,
//! trees from the whole registry (deeper and larger than the limits
//! sometimes), well-formed messages carrying them, and byte-level mutations
//! of valid encodings. When the bytes run out every helper still returns a
//! value (arbitrary's `Unstructured` gives zeros), so a harness never fails
//! for want of input.

use arbitrary::Unstructured;
use ikt_bt::tree::{Act, Cond, Label, Node};
use ikt_wire::cells::Cell;
use ikt_wire::counters::Counters;
use ikt_wire::keys::RadioKind;
use ikt_wire::msg::{Action, AgentSetup, Expect, Motion, Pose, Radio, RadioBody, Report, RobotState, SeenTarget};
use ikt_wire::types::ColourSet;
use ikt_wire::{Colour, Modality, RobotId, RobotType};

/// A value that is sometimes the edge case itself.
pub fn f64_edge(u: &mut Unstructured) -> f64 {
    const EDGES: [f64; 10] =
        [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, 1e308, -1e308, f64::MIN_POSITIVE, 1e-300, -1.0];
    match u.int_in_range(0..=3u8).unwrap_or(0) {
        0 => *u.choose(&EDGES).unwrap_or(&0.0),
        1 => f64::from_bits(u.arbitrary().unwrap_or(0)),
        _ => u.int_in_range(-5000..=5000i32).unwrap_or(0) as f64,
    }
}

/// A u64 that is sometimes at its edges.
pub fn u64_edge(u: &mut Unstructured) -> u64 {
    match u.int_in_range(0..=3u8).unwrap_or(0) {
        0 => *u.choose(&[0, 1, u64::MAX, u64::MAX - 1, 1 << 40, (1 << 48) + 1]).unwrap_or(&0),
        1 => u.arbitrary().unwrap_or(0),
        _ => u.int_in_range(0..=1000).unwrap_or(0),
    }
}

/// Up to `max` raw bytes.
pub fn bytes(u: &mut Unstructured, max: usize) -> Vec<u8> {
    let n = u.int_in_range(0..=max).unwrap_or(0);
    u.bytes(n).map(<[u8]>::to_vec).unwrap_or_default()
}

/// One of a fixed list.
pub fn pick<T: Copy>(u: &mut Unstructured, of: &[T]) -> T {
    *u.choose(of).unwrap_or(&of[0])
}

/// Any condition of the registry.
pub fn cond(u: &mut Unstructured) -> Cond {
    pick(u, &Cond::all())
}

/// Any action of the registry.
pub fn act(u: &mut Unstructured) -> Act {
    pick(u, &Act::all())
}

/// A tree from the whole registry: any node kind, any leaf, nesting up to
/// `depth` (harnesses pass more than stringBT's limit now and then).
pub fn node(u: &mut Unstructured, depth: usize) -> Node {
    let leaf = depth == 0 || u.ratio(1u8, 3u8).unwrap_or(true);
    if leaf {
        return if u.arbitrary().unwrap_or(false) { Node::Condition(cond(u)) } else { Node::Action(act(u)) };
    }
    let kids = |u: &mut Unstructured| {
        let n = u.int_in_range(0..=4usize).unwrap_or(0);
        (0..n).map(|_| node(u, depth - 1)).collect::<Vec<_>>()
    };
    match u.int_in_range(0..=5u8).unwrap_or(0) {
        0 => Node::Selector(kids(u)),
        1 => Node::Sequence(kids(u)),
        2 => {
            let children = kids(u);
            let threshold = u.int_in_range(0..=children.len() as u16 + 1).unwrap_or(0);
            Node::Parallel { threshold, children }
        }
        3 => Node::Inverter(Box::new(node(u, depth - 1))),
        4 => Node::Subtree { label: pick(u, &Label::ALL), child: Box::new(node(u, depth - 1)) },
        _ => {
            // A chain: the cheapest way to a tree past the depth limit.
            let mut n = node(u, 0);
            for _ in 0..depth.min(u.int_in_range(0..=80usize).unwrap_or(0)) {
                n = Node::Sequence(vec![n]);
            }
            n
        }
    }
}

/// A tree of control leaves only (what honest knowledge holds), so that
/// answers are also merged, buffered and held, not only refused.
pub fn control(u: &mut Unstructured, depth: usize) -> Node {
    fn only(n: Node) -> Node {
        let ok = |c: &Node| c.first_non_control().is_none();
        match n {
            Node::Condition(c) if !c.concern().is_control() => Node::Condition(Cond::TargetSeen),
            Node::Action(a) if !a.concern().is_control() => Node::Action(Act::Pick),
            Node::Selector(v) => Node::Selector(v.into_iter().map(only).collect()),
            Node::Sequence(v) => Node::Sequence(v.into_iter().map(only).collect()),
            Node::Parallel { threshold, children } => {
                Node::Parallel { threshold, children: children.into_iter().map(only).collect() }
            }
            Node::Inverter(c) => Node::Inverter(Box::new(only(*c))),
            Node::Subtree { child, .. } => only(*child),
            leaf => {
                debug_assert!(ok(&leaf));
                leaf
            }
        }
    }
    only(node(u, depth))
}

/// Mutate bytes the way a fuzzer would: flips, overwrites, inserts,
/// deletions, truncation.
pub fn mutate(u: &mut Unstructured, mut b: Vec<u8>) -> Vec<u8> {
    for _ in 0..u.int_in_range(0..=4u8).unwrap_or(0) {
        let at = if b.is_empty() { 0 } else { u.int_in_range(0..=b.len() - 1).unwrap_or(0) };
        match u.int_in_range(0..=4u8).unwrap_or(0) {
            0 if !b.is_empty() => b[at] ^= 1 << u.int_in_range(0..=7u8).unwrap_or(0),
            1 if !b.is_empty() => b[at] = u.arbitrary().unwrap_or(0xff),
            2 => b.insert(at.min(b.len()), u.arbitrary().unwrap_or(0)),
            3 if !b.is_empty() => {
                b.remove(at);
            }
            _ => b.truncate(at),
        }
    }
    b
}

/// stringBT text: a generated tree printed, sometimes mutated.
pub fn tree_text(u: &mut Unstructured, depth: usize) -> String {
    let t = ikt_bt::stringbt::print(&node(u, depth));
    if u.ratio(1u8, 4u8).unwrap_or(false) {
        String::from_utf8_lossy(&mutate(u, t.into_bytes())).into_owned()
    } else {
        t
    }
}

/// An s_q text: usually a sequence of registry conditions (any concern).
pub fn s_q_text(u: &mut Unstructured) -> String {
    if u.ratio(1u8, 6u8).unwrap_or(false) {
        return tree_text(u, 3);
    }
    let n = u.int_in_range(0..=3usize).unwrap_or(1);
    let mut v = vec![Node::Condition(Cond::TargetSeen)];
    v.extend(
        (0..n)
            .map(|_| Node::Condition(if u.arbitrary().unwrap_or(true) { Cond::TargetIs(colour(u)) } else { cond(u) })),
    );
    ikt_bt::stringbt::print(&Node::Sequence(v))
}

/// Any colour.
pub fn colour(u: &mut Unstructured) -> Colour {
    pick(u, &Colour::ALL)
}

/// A radio body: a query or a response carrying generated knowledge.
pub fn radio_body(u: &mut Unstructured, me: RobotId, robots: u16) -> RadioBody {
    if u.ratio(1u8, 3u8).unwrap_or(false) {
        RadioBody::Query { s_q: s_q_text(u) }
    } else {
        let querier =
            if u.arbitrary().unwrap_or(false) { me } else { RobotId(u.int_in_range(0..=robots).unwrap_or(0)) };
        let subtree = match u.int_in_range(0..=3u8).unwrap_or(0) {
            0 => tree_text(u, 6),
            1 => ikt_bt::stringbt::print(&control(u, 4)),
            // The honest item's action: pick it up, take it to a zone.
            _ => ikt_bt::stringbt::print(&Node::Sequence(vec![
                Node::Action(Act::Pick),
                Node::Action(Act::SetDestination(colour(u))),
            ])),
        };
        RadioBody::Response { querier, s_q: s_q_text(u), subtree }
    }
}

/// The radio kind that matches a body.
pub fn kind_of(b: &RadioBody) -> RadioKind {
    match b {
        RadioBody::Query { .. } => RadioKind::Query,
        RadioBody::Response { .. } => RadioKind::Response,
    }
}

/// A radio key's cell, near the arena's origin or anywhere.
pub fn cell(u: &mut Unstructured) -> Cell {
    if u.arbitrary().unwrap_or(true) {
        Cell { x: u.int_in_range(0..=20).unwrap_or(0), y: u.int_in_range(0..=20).unwrap_or(0) }
    } else {
        Cell { x: u.arbitrary().unwrap_or(0), y: u.arbitrary().unwrap_or(0) }
    }
}

/// A radio message of `tick` by `sender`.
pub fn radio(u: &mut Unstructured, tick: u64, sender: RobotId, seq: u16, me: RobotId, robots: u16) -> Radio {
    Radio { epoch: 0, tick, sender, seq, body: radio_body(u, me, robots) }
}

/// `radio`, now and then of another epoch than the run's (0): stale, or from a later one.
pub fn radio_any_epoch(u: &mut Unstructured, tick: u64, sender: RobotId, seq: u16, me: RobotId, robots: u16) -> Radio {
    let epoch = if u.ratio(1u8, 8u8).unwrap_or(false) { u.arbitrary().unwrap_or(1) } else { 0 };
    Radio { epoch, ..radio(u, tick, sender, seq, me, robots) }
}

/// A pose inside a `w` x `h` arena, or anywhere (NaN included).
pub fn pose(u: &mut Unstructured, w: f64, h: f64) -> Pose {
    if u.ratio(1u8, 8u8).unwrap_or(false) {
        Pose { x: f64_edge(u), y: f64_edge(u), heading: f64_edge(u) }
    } else {
        let f = |u: &mut Unstructured, m: f64| u.int_in_range(0..=1000u32).unwrap_or(500) as f64 / 1000.0 * m;
        Pose { x: f(u, w), y: f(u, h), heading: f(u, std::f64::consts::TAU) - std::f64::consts::PI }
    }
}

/// A target in the sensor, or none.
pub fn seen(u: &mut Unstructured, at: Pose) -> Option<SeenTarget> {
    u.arbitrary::<bool>().unwrap_or(false).then(|| SeenTarget {
        id: u.int_in_range(0..=40).unwrap_or(0),
        colour: colour(u),
        x: at.x + 5.0,
        y: at.y,
    })
}

/// A setup the agent must either refuse (naming a field) or run with:
/// the fixture's with some fields at their edges.
pub fn setup(u: &mut Unstructured, robot_type: RobotType, modality: Modality, robots: u16) -> AgentSetup {
    let mut s = ikt_agent::fixtures::setup(robot_type, modality, robots);
    s.seed = u.arbitrary().unwrap_or(1);
    for _ in 0..u.int_in_range(0..=3u8).unwrap_or(0) {
        match u.int_in_range(0..=16u8).unwrap_or(0) {
            16 => {
                // Any conduct, any trust model with its parameters at their edges.
                use ikt_wire::trust::{Conduct, TrustModel};
                s.conduct = pick(u, &[Conduct::Honest, Conduct::Liar, Conduct::Spammer, Conduct::Silent]);
                s.model.trust = pick(u, &TrustModel::ALL);
                s.model.trust_bound = u64_edge(u);
                s.model.trust_threshold = u.arbitrary().unwrap_or(50);
                s.model.corroborate = u.arbitrary().unwrap_or(2);
            }
            15 => {
                // A group's own items: valid, invalid or garbage text.
                let n = u.int_in_range(0..=3usize).unwrap_or(0);
                s.prior = ikt_wire::msg::Prior::Items(
                    (0..n).map(|_| ikt_wire::msg::PriorItem { s_q: s_q_text(u), t_ka: tree_text(u, 3) }).collect(),
                )
            }
            0 => s.robots = u.arbitrary().unwrap_or(0),
            1 => s.arena = [f64_edge(u), f64_edge(u)],
            2 => s.comm_range = f64_edge(u),
            3 => s.collision_range = f64_edge(u),
            4 => s.query_wait = u64_edge(u),
            5 => s.delivery_wait = u64_edge(u),
            6 => s.no_look = u64_edge(u),
            7 => s.buffer_ttl = u64_edge(u),
            8 => s.qra_memory = u64_edge(u),
            9 => s.walk_hold = [u64_edge(u), u64_edge(u)],
            10 => s.avoid_turn_deg = [f64_edge(u), f64_edge(u)],
            11 => s.radio_wait_ms = u64_edge(u),
            12 => s.radio_cell = f64_edge(u),
            13 => s.hearing_margin = f64_edge(u),
            _ => {
                s.zones =
                    vec![ikt_wire::msg::Zone { colour: colour(u), cx: f64_edge(u), cy: f64_edge(u), half: f64_edge(u) }]
            }
        }
    }
    s
}

/// Counters with some fields at their edges.
pub fn counters(u: &mut Unstructured) -> Counters {
    let mut c = Counters::default();
    for _ in 0..u.int_in_range(0..=6u8).unwrap_or(0) {
        let k = u.choose(Counters::ALL).ok().copied();
        if let Some(k) = k {
            (k.set)(&mut c, u64_edge(u));
        }
    }
    c
}

/// A well-formed action for `tick` with hostile contents: any motion (NaN
/// headings), any target id, placing without carrying, more radio than
/// sent, inflated counters, trees of any size.
pub fn action(u: &mut Unstructured, tick: u64, targets: u32) -> Action {
    let motion = match u.int_in_range(0..=2u8).unwrap_or(0) {
        0 => Motion::Stop,
        1 => Motion::Heading(f64_edge(u)),
        _ => Motion::Heading(u.int_in_range(-314..=314i32).unwrap_or(0) as f64 / 100.0),
    };
    let target = match u.int_in_range(0..=2u8).unwrap_or(0) {
        0 => None,
        1 => Some(u.int_in_range(0..=targets).unwrap_or(0)),
        _ => Some(u.arbitrary().unwrap_or(u32::MAX)),
    };
    let report = u.arbitrary::<bool>().unwrap_or(false).then(|| Report {
        counters: counters(u),
        known: {
            let mut k = ColourSet::default();
            for c in Colour::ALL {
                if u.arbitrary().unwrap_or(false) {
                    k.insert(c);
                }
            }
            k
        },
    });
    let tree = match u.int_in_range(0..=3u8).unwrap_or(0) {
        0 => None,
        1 => Some(tree_text(u, 5)),
        2 => Some("<".repeat(ikt_bt::stringbt::MAX_BYTES + u.int_in_range(0..=2usize).unwrap_or(1))),
        _ => Some(String::from_utf8_lossy(&bytes(u, 64)).into_owned()),
    };
    Action {
        tick,
        motion,
        pick: target,
        place: u.arbitrary().unwrap_or(false),
        radio_sent: u.arbitrary().unwrap_or(0),
        state: pick(u, &RobotState::ALL),
        report: report.map(Box::new),
        tree,
        // Mostly this epoch; sometimes an older or later one, or a state
        // claimed for any robot and tick.
        epoch: if u.int_in_range(0..=7u8).unwrap_or(0) == 0 { u.arbitrary().unwrap_or(1) } else { 0 },
        saved: u.int_in_range(0..=7u8).unwrap_or(1).eq(&0).then(|| {
            Box::new(ikt_wire::msg::AgentCheckpoint {
                robot: RobotId(u.arbitrary().unwrap_or(0)),
                tick: u.int_in_range(0..=tick.saturating_add(1)).unwrap_or(tick),
                state: bytes(u, 64),
            })
        }),
        // Now and then news of distrust: any ids, itself, repeats, too many.
        distrusted: match u.int_in_range(0..=7u8).unwrap_or(1) {
            0 => Some(
                (0..u.int_in_range(0..=200usize).unwrap_or(3)).map(|_| RobotId(u.arbitrary().unwrap_or(0))).collect(),
            ),
            _ => None,
        },
    }
}

/// An expect list naming what was sent (by sender, in id order).
pub fn expect_for(msgs: &[Radio]) -> Vec<Expect> {
    let mut v: Vec<Expect> = Vec::new();
    for m in msgs {
        match v.iter_mut().find(|e| e.sender == m.sender) {
            Some(e) => e.count = e.count.max(m.seq + 1),
            None => v.push(Expect { sender: m.sender, count: m.seq + 1 }),
        }
    }
    v.sort_by_key(|e| e.sender);
    v
}
