//! Fuzz harnesses for every reader of network bytes. Each takes the
//! fuzzer's bytes, builds hostile input from them (`gen`), feeds it to the
//! real code and panics when a property breaks:
//!
//! - no panic, no abort (a stack overflow aborts, and fails the run);
//! - every step finishes within a bound (leaves evaluated per tick, events per run);
//! - every network-fed queue stays within its bound;
//! - the counters account for every refused input.
//!
//! The same functions run under libFuzzer (`fuzz/targets`, nightly) and on
//! stable in the tests of this crate, with a fixed case budget and the
//! committed seed corpus (`fuzz/corpus/<harness>/`).

//!
//! ```
//! // Any bytes are a valid input; a broken property panics.
//! for (name, harness) in ikt_fuzz::HARNESSES {
//!     harness(name.as_bytes());
//! }
//! ```

#![warn(missing_docs)]

pub mod gen;

use arbitrary::Unstructured;
use gen::{kind_of, pick};
use ikt_agent::agent::{Agent, Effect, Outbox};
use ikt_bt::knowledge::{parse_s_q, Item};
use ikt_bt::stringbt::{self, MAX_BYTES, MAX_DEPTH, MAX_NODES};
use ikt_bt::tree::Flat;
use ikt_wire::cells::Cell;
use ikt_wire::codec::{decode, encode, header_then, Wire, MAX_PAYLOAD};
use ikt_wire::keys::{Key, Presence, RadioKind};
use ikt_wire::msg::{
    Action, AgentSetup, Radio, RadioBody, Report, SensorSample, COLLISION_SENSORS, MAX_RADIO_PER_TICK, MAX_TICK,
};
use ikt_wire::{Modality, RobotId, RobotType};
use ikt_world::barrier::{Barrier, Out, Output, Progress, ServerOptions};
use ikt_world::physics::TargetState;
use ikt_world::scenario::Scenario;
use ikt_world::world::World;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A harness: the fuzzer's bytes in, a panic when a property breaks.
pub type Harness = fn(&[u8]);

/// The harnesses by name (the corpus folders and the cargo-fuzz targets).
pub const HARNESSES: [(&str, Harness); 6] = [
    ("codec", codec),
    ("stringbt", stringbt_text),
    ("agent_bytes", agent_bytes),
    ("agent_trees", agent_trees),
    ("world", world),
    ("hubs", hubs),
];

/// The most leaves one tick of an agent may evaluate: its live tree and a
/// held answer, each within stringBT's node limit.
pub const LEAF_BOUND: u32 = 2 * MAX_NODES as u32 + 64;

/// decode . encode . decode is the identity on bytes: a decoded message
/// re-encodes to bytes that decode to the same encoding (NaN-safe, unlike ==).
/// And the codec (hand-written for the per-tick messages) takes exactly the
/// bytes postcard alone takes, to the same value.
fn stable<T: Wire>(bytes: &[u8]) {
    let by_postcard =
        bytes.strip_prefix(&header_then(&[])[..]).and_then(|body| match postcard::take_from_bytes::<T>(body) {
            Ok((v, [])) => Some(postcard::to_allocvec(&v).expect("a wire type serializes")),
            _ => None,
        });
    match decode::<T>(bytes) {
        Ok(v) => {
            let e = encode(&v);
            let again: T = decode(&e).unwrap_or_else(|err| panic!("a decoded message re-encodes to bad bytes: {err}"));
            assert_eq!(encode(&again), e, "decode . encode is not stable");
            if bytes.len() <= MAX_PAYLOAD {
                assert_eq!(by_postcard.as_deref(), Some(&e[3..]), "the codec and postcard read different values");
            }
        }
        Err(_) => assert!(by_postcard.is_none() || bytes.len() > MAX_PAYLOAD, "postcard reads what the codec refused"),
    }
}

/// A well-formed sample (for the agent) with generated contents.
fn sample(
    u: &mut Unstructured,
    tick: u64,
    setup: Option<AgentSetup>,
    expect: Vec<ikt_wire::msg::Expect>,
) -> SensorSample {
    let pose = gen::pose(u, 2667.0, 2667.0);
    let mut collision = [f32::INFINITY; COLLISION_SENSORS];
    for c in collision.iter_mut() {
        if u.ratio(1u8, 6u8).unwrap_or(false) {
            *c = gen::f64_edge(u) as f32;
        }
    }
    SensorSample {
        tick,
        pose,
        target: gen::seen(u, pose),
        collision,
        zone: u.arbitrary::<bool>().unwrap_or(false).then(|| gen::colour(u)),
        carrying: u.ratio(1u8, 5u8).unwrap_or(false).then(|| gen::colour(u)),
        expect,
        setup: setup.map(Box::new),
        finish: false,
        epoch: 0,
        checkpoint: false,
        restore: None,
    }
}

/// The codec: raw bytes, and mutations of valid encodings of every message
/// the network carries. Decoding never panics; what decodes re-encodes stably.
pub fn codec(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let me = RobotId(1);
    let bytes = match u.int_in_range(0..=4u8).unwrap_or(0) {
        0 => u.take_rest().to_vec(),
        1 => {
            let setup = gen::setup(&mut u, RobotType::Ignorant, Modality::Ebu, 10);
            let tick = gen::u64_edge(&mut u);
            let s = sample(&mut u, tick, Some(setup), vec![]);
            gen::mutate(&mut u, encode(&s))
        }
        2 => {
            let tick = gen::u64_edge(&mut u);
            let a = gen::action(&mut u, tick, 40);
            gen::mutate(&mut u, encode(&a))
        }
        3 => {
            let (tick, seq) = (gen::u64_edge(&mut u), u.arbitrary().unwrap_or(0));
            let r = gen::radio(&mut u, tick, RobotId(2), seq, me, 10);
            gen::mutate(&mut u, encode(&r))
        }
        _ => {
            let r = Report { counters: gen::counters(&mut u), known: Default::default() };
            gen::mutate(&mut u, encode(&r))
        }
    };
    stable::<SensorSample>(&bytes);
    stable::<Action>(&bytes);
    stable::<Radio>(&bytes);
    stable::<Report>(&bytes);
}

/// stringBT: any text, and mutations of trees from the whole registry past
/// the limits. Parsing never panics, an error's offset lies in the text, and
/// what parses is within the limits and round-trips (canonical and pretty).
pub fn stringbt_text(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let text = if u.arbitrary().unwrap_or(false) {
        gen::tree_text(&mut u, 70)
    } else {
        String::from_utf8_lossy(u.take_rest()).into_owned()
    };
    match stringbt::parse(&text) {
        Ok(t) => {
            assert!(t.depth() <= MAX_DEPTH && t.size() <= MAX_NODES, "a tree past the limits parsed");
            let printed = stringbt::print(&t);
            assert_eq!(stringbt::parse(&printed).as_ref(), Ok(&t), "print does not round-trip: {printed}");
            let pretty = stringbt::pretty(&t);
            if pretty.len() <= MAX_BYTES {
                assert_eq!(stringbt::parse(&pretty).as_ref(), Ok(&t), "pretty does not round-trip");
            }
            assert!(Flat::new(&t).len() <= t.size() - t.subtrees());
        }
        Err(e) => assert!(e.offset <= text.len(), "error offset {} past the text ({} bytes)", e.offset, text.len()),
    }
}

/// What the agent must count as a decode error for these bytes on its sense key.
fn bad_sample(b: &[u8]) -> bool {
    decode::<SensorSample>(b).map_or(true, |s| s.tick > MAX_TICK)
}

/// ... and on a radio key of this kind and sender.
fn bad_radio(b: &[u8], kind: RadioKind, sender: RobotId) -> bool {
    decode::<Radio>(b).map_or(true, |m| kind_of(&m.body) != kind || m.sender != sender)
}

fn check_agent(a: &Agent, out: &Outbox) {
    let q = a.queues();
    assert!(q.within_bounds(), "a queue past its bound: {q:?}");
    assert!(a.leaf_calls() <= LEAF_BOUND, "{} leaves in one tick", a.leaf_calls());
    for e in out {
        if let Effect::Publish(_, p) = e {
            let len = p.payload().to_bytes().len();
            assert!(len <= MAX_PAYLOAD, "the agent published {len} bytes");
        }
    }
}

fn actions(out: &Outbox) -> usize {
    out.iter().filter(|e| matches!(e, Effect::Publish(Key::Act(_), _))).count()
}

/// An agent fed arbitrary bytes on its sense and radio keys (and mutations of
/// valid messages), after a setup that is sometimes hostile: a setup it
/// accepts runs; one it refuses names a field and nothing runs; every
/// undecodable input is counted as a decode error, exactly.
pub fn agent_bytes(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let me = RobotId(1);
    let (rt, m) = (pick(&mut u, &RobotType::ALL), pick(&mut u, &Modality::ALL));
    let setup = if u.arbitrary().unwrap_or(false) {
        gen::setup(&mut u, rt, m, 10)
    } else {
        ikt_agent::fixtures::setup(rt, m, 10)
    };
    let valid = ikt_agent::agent::knowledge_for(&setup).is_ok();
    let mut a = Agent::new(me);
    let mut out = Outbox::new();
    let first = sample(&mut u, 0, Some(setup), vec![]);
    a.on_sense(&encode(&first), &mut out);
    assert_eq!(a.fault().is_none(), valid, "validate and the agent disagree: {:?}", a.fault());
    assert_eq!(actions(&out), usize::from(valid), "tick 0 answered exactly when the setup is valid");
    check_agent(&a, &out);
    let mut expected = 0u64;
    let mut tick = 0u64;
    for _ in 0..u.int_in_range(0..=64u8).unwrap_or(0) {
        out.clear();
        match u.int_in_range(0..=5u8).unwrap_or(0) {
            0 | 1 => {
                let b = if u.arbitrary().unwrap_or(false) {
                    gen::bytes(&mut u, 256)
                } else {
                    let s = sample(&mut u, tick + 1, None, vec![]);
                    gen::mutate(&mut u, encode(&s))
                };
                expected += u64::from(valid && bad_sample(&b));
                a.on_sense(&b, &mut out);
            }
            2 | 3 => {
                let sender = RobotId(u.int_in_range(0..=12u16).unwrap_or(0));
                let kind = pick(&mut u, &[RadioKind::Query, RadioKind::Response]);
                let key = Key::Radio { kind, cell: gen::cell(&mut u), sender };
                let b = if u.arbitrary().unwrap_or(false) {
                    gen::bytes(&mut u, 256)
                } else {
                    let t = if u.arbitrary().unwrap_or(true) { tick } else { gen::u64_edge(&mut u) };
                    let seq = u.int_in_range(0..=70u16).unwrap_or(0);
                    let r = gen::radio_any_epoch(&mut u, t, sender, seq, me, 10);
                    gen::mutate(&mut u, encode(&r))
                };
                expected += u64::from(valid && sender != me && bad_radio(&b, kind, sender));
                a.on_radio(key, &b, &mut out);
            }
            4 => {
                tick += 1;
                let mut s = sample(&mut u, tick, None, vec![]);
                // Now and then a checkpoint: the agent saves its state with the action.
                s.checkpoint = u.ratio(1u8, 4u8).unwrap_or(false);
                a.on_sense(&encode(&s), &mut out);
            }
            _ => a.on_timer(&mut out),
        }
        if !valid {
            assert!(out.is_empty(), "an agent that refused its setup acted: {out:?}");
        }
        check_agent(&a, &out);
    }
    assert_eq!(a.report().counters.decode_errors, expected, "decode errors do not account for the bad inputs");
    // A rollback whose part is arbitrary bytes: refused by name, never a crash.
    if valid && a.fault().is_none() {
        let part = ikt_wire::msg::AgentCheckpoint { robot: me, tick, state: gen::bytes(&mut u, 512) };
        let s = SensorSample {
            epoch: 1,
            restore: Some(Box::new(ikt_wire::msg::Restore::From(part))),
            ..sample(&mut u, tick, None, vec![])
        };
        let mut out = Outbox::new();
        a.on_sense(&encode(&s), &mut out);
        let f = a.fault().map(|f| f.field);
        assert_eq!(f, Some(ikt_wire::msg::SetupField::Restore), "arbitrary saved bytes were taken");
    }
}

/// An agent fed well-formed samples and radio carrying arbitrary trees built
/// from the whole registry (self-calling answers, modality leaves, slots,
/// trees past the limits, answers to queries never asked, floods at the
/// per-tick bound, replays of old ticks), under every modality and model:
/// it answers every tick, its tree stays a valid tree within the limits,
/// and every refused item is counted.
pub fn agent_trees(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let me = RobotId(3);
    let robots = 10u16;
    let (rt, m) = (pick(&mut u, &RobotType::ALL), pick(&mut u, &Modality::ALL));
    let models = ikt_wire::model::Model::alternatives();
    let model = u.choose(&models).map(|(_, m)| *m).unwrap_or_default();
    let setup = AgentSetup { model, ..ikt_agent::fixtures::setup(rt, m, robots) };
    let mut a = Agent::new(me);
    let mut prev: Vec<Radio> = Vec::new();
    let mut old: Vec<Radio> = Vec::new();
    let mut bad = 0u64;
    let mut target = None;
    let ticks = u.int_in_range(1..=40u64).unwrap_or(1);
    for tick in 0..ticks {
        let mut out = Outbox::new();
        for r in prev.iter().chain(&old) {
            let key = Key::Radio { kind: kind_of(&r.body), cell: Cell { x: 5, y: 5 }, sender: r.sender };
            a.on_radio(key, &encode(r), &mut out);
        }
        for r in &prev {
            bad += u64::from(match &r.body {
                RadioBody::Query { s_q } => parse_s_q(s_q).is_err(),
                RadioBody::Response { s_q, subtree, .. } => Item::from_wire(s_q, subtree).is_err(),
            });
        }
        let mut s = sample(&mut u, tick, (tick == 0).then(|| setup.clone()), gen::expect_for(&prev));
        // Mostly the same target in view for a while, as in a real run (so
        // queries are sent, answered and the answers used).
        if target.is_some() && u.ratio(7u8, 8u8).unwrap_or(true) {
            s.target = target;
        }
        target = s.target;
        a.on_sense(&encode(&s), &mut out);
        assert_eq!(actions(&out), 1, "tick {tick}: one action once every expected message is in");
        check_agent(&a, &out);
        let k = a.knowledge().expect("a valid setup");
        let t = stringbt::parse(k.text()).unwrap_or_else(|e| panic!("the agent's own tree does not parse: {e}"));
        assert!(t.size() <= MAX_NODES && t.depth() <= MAX_DEPTH);
        let asked: Vec<String> = out
            .iter()
            .filter_map(|e| match e {
                Effect::Publish(Key::Radio { .. }, p) => match decode::<Radio>(&p.payload().to_bytes()) {
                    Ok(Radio { body: RadioBody::Query { s_q }, .. }) => Some(s_q),
                    _ => None,
                },
                _ => None,
            })
            .collect();
        // Replays: this tick's messages are heard again later.
        old = std::mem::take(&mut prev);
        // Answers to what was asked: any subtree, self-calling ones included.
        for s_q in asked {
            if u.ratio(3u8, 4u8).unwrap_or(true) {
                let sender = RobotId(pick(&mut u, &[0u16, 6, 7]));
                let subtree = match u.int_in_range(0..=2u8).unwrap_or(0) {
                    0 => "<sq><a>(use_answer)<a>(pick)<e>".to_string(),
                    1 => gen::tree_text(&mut u, 4),
                    _ => stringbt::print(&gen::control(&mut u, 3)),
                };
                let body = RadioBody::Response { querier: me, s_q, subtree };
                prev.push(Radio { epoch: 0, tick, sender, seq: 0, body });
            }
        }
        for _ in 0..u.int_in_range(0..=5u8).unwrap_or(0) {
            let sender = RobotId(pick(&mut u, &[0u16, 1, 2, 4, 5, 8, 9]));
            if prev.iter().any(|r| r.sender == sender) {
                continue;
            }
            let n = if u.ratio(1u8, 8u8).unwrap_or(false) {
                MAX_RADIO_PER_TICK
            } else {
                u.int_in_range(1..=3u16).unwrap_or(1)
            };
            for seq in 0..n {
                prev.push(gen::radio(&mut u, tick, sender, seq, me, robots));
            }
        }
    }
    let c = a.report().counters;
    assert!(c.rejected_knowledge >= bad, "{bad} bad items heard, {} counted", c.rejected_knowledge);
}

/// The world's invariants: every target is free, carried by the one robot
/// that says so, or delivered (and counted once); bodies stay in the arena.
fn check_world(w: &World) {
    let p = &w.phys;
    let mut delivered = 0u32;
    for (t, tg) in p.targets.iter().enumerate() {
        match tg.state {
            TargetState::Carried(i) => {
                assert_eq!(p.robots.get(i as usize).and_then(|r| r.carrying), Some(t as u32), "target {t}")
            }
            TargetState::Delivered => delivered += 1,
            TargetState::Free => assert!(p.robots.iter().all(|r| r.carrying != Some(t as u32)), "target {t}"),
        }
    }
    assert_eq!(delivered, p.delivered.iter().sum::<u32>(), "deliveries counted once");
    for r in &p.robots {
        assert!(r.x.is_finite() && r.y.is_finite() && r.heading.is_finite(), "a body left the reals");
        assert!((0.0..=p.p.width).contains(&r.x) && (0.0..=p.p.height).contains(&r.y), "a body left the arena");
    }
}

/// The world's action and radio handlers fed arbitrary bytes, mutated
/// messages and well-formed hostile actions (NaN headings, foreign target
/// ids, inflated counters and radio counts, oversized trees, wrong ticks),
/// with robots dying and deadlines passing: no panic, the invariants hold,
/// every undecodable input counts as a decode error and every radio message
/// is accepted or counted, and the run's result is written.
pub fn world(data: &[u8]) {
    let mut u = Unstructured::new(data);
    let mut s = Scenario::default();
    s.robots.ignorant = 3;
    s.robots.multi = 1;
    s.targets = ikt_world::scenario::Targets { red: 2, green: 2, yellow: 2, blue: 2 };
    // Many ticks: a run whose robots all die must still end without recursing.
    s.ticks = if u.arbitrary().unwrap_or(false) { 200_000 } else { 60 };
    s.stop_when_collected = false;
    s.validate().expect("the harness scenario is valid");
    let n = s.robots.total() as u16;
    let opts = ServerOptions {
        run: "fuzz".into(),
        handshake_timeout: Duration::from_secs(60),
        record: None,
        pool: Default::default(),
        ..Default::default()
    };
    let mut now = Instant::now();
    let mut b = Barrier::new(s, opts, Arc::new(Progress::default()), now);
    let mut out = Out::new();
    for i in 0..n {
        b.on_presence(Presence::Robot(RobotId(i)), true, &|| now, &mut out);
    }
    let targets = b.world().phys.targets.len() as u32;
    for _ in 0..u.int_in_range(0..=200u8).unwrap_or(0) {
        out.clear();
        now += Duration::from_millis(u.int_in_range(0..=3000u64).unwrap_or(0));
        let tick = b.world().tick;
        let id = RobotId(u.int_in_range(0..=n + 1).unwrap_or(0));
        let before = b.world().own;
        match u.int_in_range(0..=6u8).unwrap_or(0) {
            0 | 1 => {
                let bytes = if u.arbitrary().unwrap_or(false) {
                    gen::bytes(&mut u, 256)
                } else {
                    let edge = gen::u64_edge(&mut u);
                    let t = pick(&mut u, &[tick, tick, tick.wrapping_sub(1), tick + 1, edge]);
                    let a = gen::action(&mut u, t, targets);
                    if u.arbitrary().unwrap_or(false) {
                        gen::mutate(&mut u, encode(&a))
                    } else {
                        encode(&a)
                    }
                };
                let undecodable = decode::<Action>(&bytes).is_err();
                b.on_act(id, &bytes, &|| now, &mut out);
                if undecodable {
                    assert_eq!(b.world().own.decode_errors, before.decode_errors + 1, "a bad action went uncounted");
                }
            }
            2 | 3 => {
                let kind = pick(&mut u, &[RadioKind::Query, RadioKind::Response]);
                let key = Key::Radio { kind, cell: gen::cell(&mut u), sender: id };
                let bytes = if u.arbitrary().unwrap_or(false) {
                    gen::bytes(&mut u, 256)
                } else {
                    let seq = u.int_in_range(0..=70u16).unwrap_or(0);
                    let r = gen::radio_any_epoch(&mut u, tick, id, seq, RobotId(0), n);
                    gen::mutate(&mut u, encode(&r))
                };
                // The world hears radio while it runs (not after its last tick).
                let running = !b.done() && !b.world().done();
                let stale_before = b.world().stale;
                let accepted = b.on_radio(key, &bytes);
                let after = b.world().own;
                // Refused and counted, or of another epoch and counted as stale.
                let counted = (after.decode_errors - before.decode_errors)
                    + (after.radio_rejected - before.radio_rejected)
                    + (b.world().stale - stale_before);
                assert_eq!(
                    counted,
                    u64::from(running && !accepted),
                    "a radio message neither accepted nor counted once"
                );
            }
            4 => {
                // Every live robot answers the tick (with hostile contents).
                for i in 0..n {
                    if b.world().slots[i as usize].alive {
                        let a = gen::action(&mut u, tick, targets);
                        b.on_act(RobotId(i), &encode(&a), &|| now, &mut out);
                    }
                }
            }
            5 => b.on_presence(Presence::Robot(id), u.arbitrary().unwrap_or(false), &|| now, &mut out),
            _ => b.on_timer(now, &mut out),
        }
        for o in &out {
            let lens: Vec<usize> = match o {
                Output::Publish(_, p) => vec![p.payload().to_bytes().len()],
                Output::PublishAll(v) => v.iter().map(|(_, p)| p.payload().to_bytes().len()).collect(),
                Output::Record { .. } | Output::Checkpoint(_) => vec![],
            };
            for len in lens {
                assert!(len <= MAX_PAYLOAD, "the world published {len} bytes");
            }
        }
        check_world(b.world());
        if b.done() {
            break;
        }
    }
    b.stop("fuzz harness", now);
    // Every robot was present: the run has a result, finished or stopped.
    let r = b.take_result().expect("a run that started has a result").expect("not a handshake error");
    let levels: u32 = r.summary.knowledge_levels.iter().sum();
    assert_eq!(levels as usize, n as usize, "every robot at one knowledge level");
    assert!(serde_json::to_string(&r.summary).is_ok());
}

/// The host hubs' readers: chunk decoding (any bytes; what decodes
/// re-encodes stably), the world's hub link fed well-formed but hostile
/// batches from several hubs (claims of others' ranges, others' and made-up
/// ids, duplicates, floods past every cap, `Gone` for others, replays,
/// garbage and chunks in another hub's name) with flushes in between, and a
/// hub's relay fed arbitrary robot traffic and down chunks. Properties: no
/// panic; a robot is bound only to a hub whose range holds it, and ranges
/// never overlap; every item is either delivered to the world or refused and
/// counted, exactly; no down batch exceeds the forwarding caps; the relay
/// sends only decodable chunks within the bounds, naming only its robots.
pub fn hubs(data: &[u8]) {
    use ikt_net::hublink::{HubLink, HubPlan, MAX_FORWARD_BYTES_PER_HUB};
    use ikt_net::mem::{MemBus, MemTransport};
    use ikt_net::transport::Transport;
    use ikt_wire::hub::{self, Down, DownChunk, HubRange, RadioKey, Up, UpChunk, MAX_BATCH};
    use ikt_wire::keys::Pattern;
    use ikt_wire::HubId;
    use serde_bytes::ByteBuf;
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Mutex;

    let mut u = Unstructured::new(data);
    // A: chunk decoding.
    let raw = gen::bytes(&mut u, 512);
    for bytes in [raw.clone(), header_then(&raw)] {
        if let Ok(c) = hub::decode_up(&bytes) {
            assert_eq!(hub::decode_up(&encode(&c)), Ok(c), "an up chunk re-encodes to itself");
        }
        if let Ok(c) = hub::decode_down(&bytes) {
            assert_eq!(hub::decode_down(&encode(&c)), Ok(c), "a down chunk re-encodes to itself");
        }
    }

    // B: the world's hub link, robots 0..12 behind hubs 0 (0-3), 4 (4-7), 8 (8-11).
    let robots = 12u16;
    let planned = u.arbitrary().unwrap_or(false);
    let ranges = HubRange::parse_list("0-3,4-7,8-11").expect("ranges");
    let bus = MemBus::new();
    let under: Arc<dyn Transport> = Arc::new(MemTransport::new(&bus));
    let link = HubLink::new(under.clone(), HubPlan { robots, ranges: planned.then(|| ranges.clone()) })
        .expect("a hub link on the in-memory bus");
    let delivered = Arc::new(AtomicU64::new(0));
    let mut subs = Vec::new();
    let d = delivered.clone();
    subs.push(link.watch_presence(Box::new(move |_, _| {
        d.fetch_add(1, Ordering::Relaxed);
    })));
    for r in 0..robots + 4 {
        let d = delivered.clone();
        subs.push(link.subscribe(
            Pattern::Exact(Key::Act(RobotId(r))),
            Box::new(move |_, _| {
                d.fetch_add(1, Ordering::Relaxed);
            }),
        ));
    }
    let d = delivered.clone();
    subs.push(link.subscribe(
        Pattern::AllRadio,
        Box::new(move |_, _| {
            d.fetch_add(1, Ordering::Relaxed);
        }),
    ));
    // What each hub is sent, per flush: (radio items, radio bytes).
    let downs: Arc<Mutex<Vec<(u16, usize, usize)>>> = Arc::default();
    for h in [0u16, 4, 8] {
        let dl = downs.clone();
        subs.push(MemTransport::new(&bus).subscribe(
            Pattern::Exact(Key::HubDown(HubId(h))),
            Box::new(move |_, p| {
                let c = hub::decode_down(p).expect("the world sends decodable chunks");
                let radio: Vec<usize> = c
                    .items
                    .iter()
                    .filter_map(|i| match i {
                        Down::Radio(_, b) => Some(b.len()),
                        Down::Sense(..) => None,
                    })
                    .collect();
                dl.lock().unwrap_or_else(|e| e.into_inner()).push((h, radio.len(), radio.iter().sum()));
            }),
        ));
    }
    let mut items_sent = 0u64;
    let mut bad_sent = 0u64;
    let hub_ids = [0u16, 4, 8, 12, 40];
    for _ in 0..u.int_in_range(0..=60u8).unwrap_or(0) {
        let h = pick(&mut u, &hub_ids);
        match u.int_in_range(0..=9u8).unwrap_or(0) {
            0 => {
                // Garbage, or a chunk in another hub's name.
                let bytes = if u.arbitrary().unwrap_or(false) {
                    gen::bytes(&mut u, 64)
                } else {
                    encode(&UpChunk { hub: HubId(h.wrapping_add(1)), items: vec![Up::Gone(RobotId(0))] })
                };
                if hub::decode_up(&bytes).is_ok_and(|c| c.hub == HubId(h)) {
                    // A valid chunk by chance: not counted as bad; not sent.
                    continue;
                }
                bad_sent += 1;
                under.publish(Key::HubUp(HubId(h)), bytes);
            }
            1 => link.flush(),
            2 => link.publish(Key::Sense(RobotId(u.int_in_range(0..=robots + 2).unwrap_or(0))), vec![1, 2]),
            _ => {
                let mut items = Vec::new();
                for _ in 0..u.int_in_range(1..=40u8).unwrap_or(1) {
                    let r = RobotId(u.int_in_range(0..=robots + 3).unwrap_or(0));
                    let item = match u.int_in_range(0..=5u8).unwrap_or(0) {
                        0 => {
                            let a = u.int_in_range(0..=robots + 3).unwrap_or(0);
                            let b = u.int_in_range(a..=robots + 3).unwrap_or(a);
                            match HubRange::new(a, b) {
                                Ok(x) if u.arbitrary().unwrap_or(false) => Up::Claim(x),
                                _ => Up::Claim(ranges[(h as usize / 4).min(2)]),
                            }
                        }
                        1 => Up::Present(r),
                        2 => Up::Gone(r),
                        3 => Up::Act(r, ByteBuf::from(gen::bytes(&mut u, 16))),
                        _ => {
                            let len = pick(&mut u, &[1usize, 100, 60_000]);
                            let rk = RadioKey::new(RadioKind::Query, gen::cell(&mut u), r);
                            let most = if len > 100 { 4 } else { 200u16 };
                            let n = u.int_in_range(1..=most).unwrap_or(1);
                            for _ in 1..n {
                                items.push(Up::Radio(rk, ByteBuf::from(vec![7u8; len])));
                            }
                            Up::Radio(rk, ByteBuf::from(vec![7u8; len]))
                        }
                    };
                    items.push(item);
                }
                // Sent in chunks under the bound, as a hub would cut them.
                let (chunks, _) = hub::chunks(items, hub::up_len, |items| UpChunk { hub: HubId(h), items });
                for c in chunks {
                    let n = hub::decode_up(&c).expect("a chunk of ours").items;
                    items_sent += n.iter().filter(|i| !matches!(i, Up::Claim(_))).count() as u64;
                    under.publish(Key::HubUp(HubId(h)), c);
                }
            }
        }
        // Bound robots lie in their hub's range, and ranges never overlap.
        let bound = link.hubs();
        for (h, rs) in &bound {
            for r in rs {
                assert!(r.0 < robots, "made-up robot {r} bound to hub {h}");
                assert!(
                    !planned || ranges.iter().any(|g| g.hub() == *h && g.contains(*r)),
                    "robot {r} bound to hub {h}"
                );
            }
        }
        let all: Vec<RobotId> = bound.values().flatten().copied().collect();
        let mut dedup = all.clone();
        dedup.sort();
        dedup.dedup();
        assert_eq!(dedup.len(), all.len(), "a robot bound to two hubs");
    }
    link.flush();
    // Every item delivered or refused, exactly; every bad chunk counted once.
    let r = link.hub_refusals();
    let total = |f: fn(&ikt_wire::hub::HubRefusals) -> u64| r.values().map(f).sum::<u64>();
    let refused_items = total(|x| x.foreign_robots + x.unknown_robots + x.not_present);
    assert_eq!(
        delivered.load(Ordering::Relaxed) + refused_items,
        items_sent,
        "an item neither delivered nor refused: {r:?}"
    );
    let other = link.foreign_messages() - r.values().map(|x| x.total()).sum::<u64>();
    assert_eq!(total(|x| x.bad_chunks) + other, bad_sent, "bad chunks counted once: {r:?}");
    // Forwarding caps: per hub between two flushes (every sender of a hub shares them).
    let per_flush = downs.lock().unwrap_or_else(|e| e.into_inner()).clone();
    for (h, n, bytes) in per_flush {
        // From the other hubs (at most three in all), each within its byte cap,
        // every sender within its own (the robots are 0..12 whatever the claims).
        assert!(bytes <= 3 * MAX_FORWARD_BYTES_PER_HUB, "hub {h} was sent {bytes} bytes of radio in one flush");
        assert!(
            n <= robots as usize * 2 * MAX_RADIO_PER_TICK as usize,
            "hub {h} was sent {n} radio items in one flush"
        );
    }
    drop(subs);

    // C: a relay for robots 4-7 fed robot traffic and down chunks.
    let (local, world) = (MemBus::new(), MemBus::new());
    let lt: Arc<dyn Transport> = Arc::new(MemTransport::new(&local));
    let ups: Arc<Mutex<Vec<Vec<u8>>>> = Arc::default();
    let up_log = ups.clone();
    let _ups = MemTransport::new(&world).subscribe(
        Pattern::AllHubUp,
        Box::new(move |_, p| up_log.lock().unwrap_or_else(|e| e.into_inner()).push(p.to_vec())),
    );
    let opts = ikt_net::relay::RelayOptions { robots: 4..=7, flush_after: Duration::from_secs(3600), respawn: 0 };
    // Held to the end: the relay stops when dropped.
    let _relay = ikt_net::relay::start(lt.clone(), Arc::new(MemTransport::new(&world)), opts, false).expect("a relay");
    let wt = MemTransport::new(&world);
    let _w = wt.declare_presence(Presence::World);
    let mut tokens = Vec::new();
    for _ in 0..u.int_in_range(0..=60u8).unwrap_or(0) {
        let r = RobotId(u.int_in_range(0..=10u16).unwrap_or(0));
        match u.int_in_range(0..=5u8).unwrap_or(0) {
            0 => tokens.push(lt.declare_presence(Presence::Robot(r))),
            1 => {
                if !tokens.is_empty() {
                    let i = u.int_in_range(0..=tokens.len() - 1).unwrap_or(0);
                    drop(tokens.remove(i));
                }
            }
            2 => lt.publish(Key::Act(r), gen::bytes(&mut u, 64)),
            3 => {
                let len = pick(&mut u, &[0usize, 50, MAX_PAYLOAD, MAX_PAYLOAD + 1]);
                let kind = pick(&mut u, &[RadioKind::Query, RadioKind::Response]);
                let most = if len > 50 { 3 } else { 100u8 };
                for _ in 0..u.int_in_range(1..=most).unwrap_or(1) {
                    lt.publish(Key::Radio { kind, cell: gen::cell(&mut u), sender: r }, vec![1u8; len]);
                }
            }
            _ => {
                let bytes = if u.arbitrary().unwrap_or(false) {
                    gen::bytes(&mut u, 128)
                } else {
                    let items = (0..u.int_in_range(0..=8u8).unwrap_or(0))
                        .map(|_| Down::Sense(RobotId(u.int_in_range(0..=10u16).unwrap_or(0)), ByteBuf::from(vec![3])))
                        .collect();
                    encode(&DownChunk { items })
                };
                wt.publish(Key::HubDown(HubId(4)), bytes);
            }
        }
    }
    drop(tokens);
    for c in ups.lock().unwrap_or_else(|e| e.into_inner()).iter() {
        assert!(c.len() <= MAX_BATCH, "an up chunk of {} bytes", c.len());
        let c = hub::decode_up(c).expect("the relay sends decodable chunks");
        assert_eq!(c.hub, HubId(4));
        for i in &c.items {
            let who = match i {
                Up::Claim(g) => g.first(),
                Up::Present(r) | Up::Gone(r) | Up::Act(r, _) => *r,
                Up::Radio(k, _) => k.sender,
            };
            assert!((4..=7).contains(&who.0), "the relay spoke for robot {who}");
            assert!(hub::up_len(i) <= MAX_PAYLOAD, "an item over the payload bound");
        }
    }
}
