//! Integration tests with in-process zenoh sessions: a scripted world (this
//! test) and real agents, each agent on its own client session, the test's
//! session the router on its own 127.0.0.1 port; and the real world-server
//! with a scripted fake agent.

use ikt_agent::runner::{self, AgentHandle};
use ikt_net::config::{loopback_any, Endpoints, Role, Security};
use ikt_net::transport::{Subscription, Transport};
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::cells::CellGrid;
use ikt_wire::codec::{decode, encode};
use ikt_wire::keys::{Key, Keys, Pattern, Presence, RadioKind, RunName};
use ikt_wire::msg::*;
use ikt_wire::{Colour, Modality, RobotId, RobotType};
use ikt_world::scenario::Scenario;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(20);

fn run_name(tag: &str) -> String {
    format!("t-{tag}-{}", std::process::id())
}

/// The run's hub on a port the OS picks as it binds, and the endpoint to connect to.
fn hub(keys: &Keys) -> (Arc<ZenohTransport>, String) {
    let t = open(keys, Role::Router, &loopback_any(&Security::Plain));
    let ep = t.endpoint().expect("the hub listens");
    (t, ep)
}

fn open(keys: &Keys, role: Role, ep: &str) -> Arc<ZenohTransport> {
    let e = match role {
        Role::Router => Endpoints { listen: vec![ep.into()], connect: vec![] },
        _ => Endpoints { listen: vec![], connect: vec![ep.into()] },
    };
    Arc::new(ZenohTransport::open(keys.clone(), role, &e, &Security::Plain).expect("open zenoh session"))
}

/// What the scripted world says to one robot in one tick.
#[derive(Clone, Copy)]
struct Say {
    x: f64,
    y: f64,
    target: Option<Colour>,
}

fn at(x: f64, y: f64) -> Say {
    Say { x, y, target: None }
}

fn seeing(x: f64, y: f64, c: Colour) -> Say {
    Say { x, y, target: Some(c) }
}

/// A scripted world: real agents, hand-placed robots, the project's radio rule.
struct Script {
    t: Arc<ZenohTransport>,
    others: Vec<Arc<ZenohTransport>>,
    agents: Vec<AgentHandle>,
    acts: mpsc::Receiver<(usize, Action)>,
    _subs: Vec<Subscription>,
    types: Vec<RobotType>,
    modality: Modality,
    tick: u64,
    last: Vec<(Say, u16)>,
    endpoint: String,
    pub range: f64,
    pub buffer_ttl: u64,
}

impl Script {
    fn new(tag: &str, modality: Modality, types: &[RobotType]) -> Script {
        let keys = Keys::new(RunName::new(&run_name(tag)).unwrap());
        let (t, ep) = hub(&keys);
        let n = types.len();
        let (tx, acts) = mpsc::channel();
        let mut subs = Vec::new();
        for i in 0..n {
            let tx = tx.clone();
            subs.push(
                t.subscribe(
                    Pattern::Exact(Key::Act(RobotId(i as u16))),
                    Box::new(move |_, p| {
                        let _ = tx.send((i, decode::<Action>(p).expect("agents send valid actions")));
                    }),
                )
                .unwrap(),
            );
        }
        let present = Arc::new(AtomicUsize::new(0));
        let p2 = present.clone();
        subs.push(
            t.watch_presence(Box::new(move |w, alive| {
                if matches!(w, Presence::Robot(_)) && alive {
                    p2.fetch_add(1, Ordering::SeqCst);
                }
            }))
            .unwrap(),
        );
        let mut others = Vec::new();
        let mut agents = Vec::new();
        for i in 0..n {
            let a = open(&keys, Role::Client, &ep);
            agents.push(runner::start(a.clone(), RobotId(i as u16), true).unwrap());
            others.push(a);
        }
        let end = Instant::now() + LIMIT;
        while present.load(Ordering::SeqCst) < n {
            assert!(Instant::now() < end, "agents never appeared");
            std::thread::sleep(Duration::from_millis(5));
        }
        Script {
            t,
            others,
            agents,
            acts,
            _subs: subs,
            types: types.to_vec(),
            modality,
            tick: 0,
            last: vec![],
            endpoint: ep,
            range: 200.0,
            buffer_ttl: 5000,
        }
    }

    fn setup(&self, i: usize) -> AgentSetup {
        AgentSetup {
            zones: Scenario::default().zones(),
            comm_range: self.range,
            radio_cell: self.range,
            delivery_wait: 20,
            no_look: 20,
            buffer_ttl: self.buffer_ttl,
            radio_wait_ms: 5000,
            ..ikt_agent::fixtures::setup(self.types[i], self.modality, self.types.len() as u16)
        }
    }

    /// One tick: publish every robot's sample (expectations from the last
    /// tick's positions and message counts), collect every action.
    fn step(&mut self, say: &[Say]) -> Vec<Action> {
        let n = self.types.len();
        for (i, s) in say.iter().enumerate() {
            let mut expect = vec![];
            for (j, (o, sent)) in self.last.iter().enumerate() {
                if j != i && *sent > 0 {
                    let me = self.last[i].0;
                    if (o.x - me.x).hypot(o.y - me.y) <= self.range {
                        expect.push(Expect { sender: RobotId(j as u16), count: *sent });
                    }
                }
            }
            let sample = SensorSample {
                tick: self.tick,
                pose: Pose { x: s.x, y: s.y, heading: 0.0 },
                target: s.target.map(|colour| SeenTarget { id: 100 + i as u32, colour, x: s.x + 5.0, y: s.y }),
                collision: [f32::INFINITY; COLLISION_SENSORS],
                zone: None,
                carrying: None,
                expect,
                setup: (self.tick == 0).then(|| Box::new(self.setup(i))),
                finish: false,
                epoch: 0,
                checkpoint: false,
                restore: None,
            };
            self.t.publish(Key::Sense(RobotId(i as u16)), encode(&sample));
        }
        let mut got: Vec<Option<Action>> = vec![None; n];
        let end = Instant::now() + LIMIT;
        while got.iter().any(|g| g.is_none()) {
            let (i, a) = self
                .acts
                .recv_timeout(end.saturating_duration_since(Instant::now()))
                .expect("every agent answers in time");
            assert_eq!(a.tick, self.tick, "robot {i} answered the tick it was sent");
            got[i] = Some(a);
        }
        let acts: Vec<Action> = got.into_iter().map(|a| a.expect("all in")).collect();
        self.last = say.iter().zip(&acts).map(|(s, a)| (*s, a.radio_sent)).collect();
        self.tick += 1;
        acts
    }

    fn report(&self, i: usize) -> Report {
        self.agents[i].with(|a| *a.report())
    }

    fn buffered(&self, i: usize) -> usize {
        self.agents[i].with(|a| a.buffer().len())
    }

    /// The radio key robot `from` at (x, y) sends on.
    fn radio_key(&self, from: u16, body: &RadioBody, x: f64, y: f64) -> Key {
        let kind = match body {
            RadioBody::Query { .. } => RadioKind::Query,
            RadioBody::Response { .. } => RadioKind::Response,
        };
        Key::Radio { kind, cell: CellGrid::new(self.range).cell_of(x, y), sender: RobotId(from) }
    }

    /// Publish a radio message as robot `from` (a forged or foreign robot).
    fn inject(&self, from: u16, body: RadioBody, x: f64, y: f64) -> u16 {
        self.inject_seq(from, 0, body, x, y);
        1
    }

    fn inject_seq(&self, from: u16, seq: u16, body: RadioBody, x: f64, y: f64) {
        let key = self.radio_key(from, &body, x, y);
        let m = Radio { epoch: 0, tick: self.tick - 1, sender: RobotId(from), seq, body };
        self.t.publish(key, encode(&m));
    }
}

impl Drop for Script {
    fn drop(&mut self) {
        self.agents.clear();
        for o in &self.others {
            o.close();
        }
        self.t.close();
    }
}

use RobotType::{Ignorant, Multi};

#[test]
fn a_knower_in_range_answers_and_one_out_of_range_does_not() {
    // 0 ignorant meets a red target; 1 knows, 150 away; 2 knows, 350 away.
    let mut w = Script::new("qr", Modality::Qru, &[Ignorant, Multi, Multi]);
    let a = w.step(&[seeing(1000.0, 1000.0, Colour::Red), at(1150.0, 1000.0), at(1350.0, 1000.0)]);
    assert_eq!(a[0].radio_sent, 1, "the ignorant robot queries");
    assert_eq!(w.report(0).counters.queries, 1);
    let a = w.step(&[at(1000.0, 1000.0), at(1150.0, 1000.0), at(1350.0, 1000.0)]);
    assert_eq!(a[1].radio_sent, 1, "the knower in range answers");
    assert_eq!(a[2].radio_sent, 0, "the knower out of range heard nothing");
    assert_eq!(w.report(2).counters.radio_heard, 0);
    w.step(&[at(1000.0, 1000.0), at(1150.0, 1000.0), at(1350.0, 1000.0)]);
    let r = w.report(0);
    assert_eq!((r.counters.effective_queries, r.counters.updates_query), (1, 1), "answered and merged");
    assert!(r.known.contains(Colour::Red));
}

#[test]
fn eavesdroppers_in_range_learn_under_eu_and_buffer_under_ebu() {
    for m in [Modality::Eu, Modality::Ebu] {
        // 0 asks, 1 answers; 2 is near 1 (hears the answer); 3 is far from everyone.
        let mut w = Script::new(&format!("e{m}"), m, &[Ignorant, Multi, Ignorant, Ignorant]);
        let pos = [(1000.0, 1000.0), (1100.0, 1000.0), (1250.0, 1000.0), (2000.0, 2000.0)];
        let say = |t: Option<Colour>| -> Vec<Say> {
            pos.iter().enumerate().map(|(i, p)| Say { x: p.0, y: p.1, target: if i == 0 { t } else { None } }).collect()
        };
        w.step(&say(Some(Colour::Green)));
        w.step(&say(None));
        w.step(&say(None));
        let (near, far) = (w.report(2), w.report(3));
        assert_eq!(
            near.counters.radio_heard, 1,
            "{m}: the eavesdropper heard the response (and not the query, 250 away)"
        );
        assert_eq!(far.counters.radio_heard, 0, "{m}: the far robot heard nothing");
        assert!(far.known.is_empty() && w.buffered(3) == 0);
        match m {
            Modality::Eu => {
                assert_eq!(near.counters.updates_eavesdrop, 1);
                assert!(near.known.contains(Colour::Green), "EU learns at once");
                assert_eq!(w.buffered(2), 0, "EU clears its buffer");
            }
            _ => {
                assert_eq!(near.counters.updates_eavesdrop + near.counters.updates_buffer, 0, "EBU does not learn yet");
                assert_eq!(w.buffered(2), 1, "EBU buffers");
                // Facing green later: merged from the buffer, no query.
                let mut s = say(None);
                s[2].target = Some(Colour::Green);
                let a = w.step(&s);
                assert_eq!(a[2].radio_sent, 0, "no query");
                let r = w.report(2);
                assert_eq!((r.counters.updates_buffer, r.counters.queries), (1, 0));
                assert!(r.known.contains(Colour::Green));
            }
        }
    }
}

#[test]
fn an_ebu_item_is_gone_exactly_t_m_after_it_arrived() {
    let mut w = Script::new("ttl", Modality::Ebu, &[Ignorant, Multi, Ignorant]);
    w.buffer_ttl = 30;
    let say = |t: Option<Colour>| vec![Say { x: 1000.0, y: 1000.0, target: t }, at(1100.0, 1000.0), at(1200.0, 1000.0)];
    w.step(&say(Some(Colour::Blue))); // tick 0: query
    w.step(&say(None)); // tick 1: answer sent
    w.step(&say(None)); // tick 2: heard and buffered by robot 2
    assert_eq!(w.buffered(2), 1);
    for _ in 3..32 {
        w.step(&say(None));
    }
    assert_eq!(w.buffered(2), 1, "still there at tick 31 (added at 2, t_m 30)");
    w.step(&say(None)); // tick 32
    assert_eq!(w.buffered(2), 0, "gone at tick 32 = 2 + 30");
}

#[test]
fn qra_queries_again_for_a_colour_met_before_and_qru_does_not() {
    for m in [Modality::Qra, Modality::Qru] {
        let mut w = Script::new(&format!("again{m}"), m, &[Ignorant, Multi]);
        let meet = |w: &mut Script| {
            w.step(&[seeing(1000.0, 1000.0, Colour::Yellow), at(1100.0, 1000.0)]);
            w.step(&[seeing(1000.0, 1000.0, Colour::Yellow), at(1100.0, 1000.0)]);
            // Answer heard; the robot picks the target with what it got (QRA
            // at once, QRU the tick after the merge rebuilt its tree).
            let a = w.step(&[seeing(1000.0, 1000.0, Colour::Yellow), at(1100.0, 1000.0)]);
            let picked = a[0].pick.is_some()
                || w.step(&[seeing(1000.0, 1000.0, Colour::Yellow), at(1100.0, 1000.0)])[0].pick.is_some();
            assert!(picked, "{m}: the answer is used");
            assert_eq!(w.report(0).counters.queries, 1, "{m}: one query for one target");
            // Walk away from it for a while (the no-look window of 20 ticks).
            for _ in 0..25 {
                w.step(&[at(1000.0, 1000.0), at(1100.0, 1000.0)]);
            }
        };
        meet(&mut w);
        meet_second(&mut w, m);
    }
}

fn meet_second(w: &mut Script, m: Modality) {
    let a = w.step(&[seeing(1000.0, 1000.0, Colour::Yellow), at(1100.0, 1000.0)]);
    match m {
        Modality::Qra => {
            assert_eq!(a[0].radio_sent, 1, "QRA asks again");
            assert_eq!(w.report(0).counters.queries, 2);
            assert!(w.report(0).known.is_empty(), "QRA never keeps knowledge");
        }
        _ => {
            assert_eq!(a[0].radio_sent, 0, "QRU remembers");
            assert!(a[0].pick.is_some());
            assert_eq!(w.report(0).counters.queries, 1);
        }
    }
}

#[test]
fn a_response_naming_an_unknown_action_is_rejected_and_counted() {
    let mut w = Script::new("reject", Modality::Eu, &[Ignorant, Ignorant]);
    w.step(&[at(1000.0, 1000.0), at(1100.0, 1000.0)]);
    // Robot 1 "sends" a forged response in tick 0; robot 0 expects it in tick 1.
    w.last[1].1 = w.inject(
        1,
        RadioBody::Response {
            querier: RobotId(9),
            s_q: "<sq><c>(target_seen)<c>(target_is_red)<e>".into(),
            subtree: "<sq><a>(pick)<a>(format_disk)<e>".into(),
        },
        1100.0,
        1000.0,
    );
    w.step(&[at(1000.0, 1000.0), at(1100.0, 1000.0)]);
    let r = w.report(0);
    assert_eq!(r.counters.rejected_knowledge, 1);
    assert!(r.known.is_empty(), "nothing merged");
    assert_eq!(r.counters.updates_eavesdrop, 0);
}

#[test]
fn malformed_radio_payloads_are_counted_and_dropped() {
    let mut w = Script::new("garbage", Modality::Eu, &[Ignorant, Ignorant]);
    w.step(&[at(1000.0, 1000.0), at(1100.0, 1000.0)]);
    let q = w.radio_key(1, &RadioBody::Query { s_q: String::new() }, 1100.0, 1000.0);
    let r = w.radio_key(
        7,
        &RadioBody::Response { querier: RobotId(0), s_q: String::new(), subtree: String::new() },
        1100.0,
        1000.0,
    );
    w.t.publish(q, b"not a message".to_vec());
    w.t.publish(r, vec![b'I', b'K', 99, 0, 0]);
    w.step(&[at(1000.0, 1000.0), at(1100.0, 1000.0)]);
    assert_eq!(w.report(0).counters.decode_errors, 2);
}

/// The scenario of `WithFake`: robots 0 and 1 Ignorant, robot 2 Multi.
fn two_and_a_fake(ticks: u64) -> Scenario {
    let mut sc = Scenario::from_toml("", &[]).unwrap();
    sc.robots.ignorant = 2;
    sc.robots.multi = 1;
    sc.ticks = ticks;
    sc
}

/// The real world-server with robots 0 and 1 real agents and robot 2 played
/// by `script`, which gets robot 2's samples and returns what it publishes.
struct WithFake {
    run: String,
    world: ikt_world::server::WorldHandle,
    hub: Arc<ZenohTransport>,
    agents: Vec<(Arc<ZenohTransport>, AgentHandle)>,
    fake: Arc<ZenohTransport>,
    fake_parts: Option<(Subscription, ikt_net::transport::Token)>,
}

impl WithFake {
    fn start(
        tag: &str,
        sc: Scenario,
        script: impl Fn(&SensorSample) -> Vec<(Key, Vec<u8>)> + Send + Sync + 'static,
    ) -> WithFake {
        let name = run_name(tag);
        let keys = Keys::new(RunName::new(&name).unwrap());
        let (hub, ep) = hub(&keys);
        let opts = ikt_world::server::ServerOptions {
            run: name.clone(),
            handshake_timeout: LIMIT,
            record: None,
            pool: Default::default(),
            ..Default::default()
        };
        let world = ikt_world::server::start(hub.clone(), sc, opts, true).unwrap();
        let agents = (0..2)
            .map(|i| {
                let t = open(&keys, Role::Client, &ep);
                let h = runner::start(t.clone(), RobotId(i), true).unwrap();
                (t, h)
            })
            .collect();
        let fake = open(&keys, Role::Client, &ep);
        let f2 = fake.clone();
        let sub = fake
            .subscribe(
                Pattern::Exact(Key::Sense(RobotId(2))),
                Box::new(move |_, p| {
                    let Ok(s) = decode::<SensorSample>(p) else { return };
                    for (k, m) in script(&s) {
                        f2.publish(k, m);
                    }
                }),
            )
            .unwrap();
        let tok = fake.declare_presence(Presence::Robot(RobotId(2))).unwrap();
        WithFake { run: name, world, hub, agents, fake, fake_parts: Some((sub, tok)) }
    }

    /// Robot 2's session goes away (as when its process dies).
    fn kill_fake(&mut self) {
        drop(self.fake_parts.take());
        self.fake.close();
    }

    fn close(mut self) {
        self.kill_fake();
        for (t, h) in std::mem::take(&mut self.agents) {
            drop(h);
            t.close();
        }
        drop(self.world);
        self.hub.close();
    }
}

/// The real world-server with two real agents and one scripted robot that
/// answers for a while, then falls silent (stalled until the deadline),
/// then closes its session (recorded dead); the others go on.
#[test]
fn a_silent_robot_is_stalled_then_recorded_dead_and_the_world_goes_on() {
    let mut sc = two_and_a_fake(300);
    sc.timing.deadline_ms = 300;
    // The scripted robot 2: answers ticks below 50, then nothing.
    let mut w = WithFake::start("dead", sc, |s| {
        if s.tick < 50 {
            vec![(Key::Act(RobotId(2)), encode(&Action::idle(s.tick, RobotState::Waiting)))]
        } else {
            vec![]
        }
    });
    // Silent from tick 50: the world waits one deadline per tick.
    let end = Instant::now() + LIMIT;
    while w.world.progress.tick.load(Ordering::Relaxed) < 53 {
        assert!(Instant::now() < end, "the world went on past the silent robot's deadline");
        std::thread::sleep(Duration::from_millis(20));
    }
    let misses = w.world.with(|w| w.own.deadline_misses);
    assert!(misses >= 3, "deadline misses recorded: {misses}");
    // Its session closes: recorded dead at once, the others finish the run.
    w.kill_fake();
    let r = w.world.wait(LIMIT).expect("the run finished").unwrap();
    assert_eq!(r.summary.dead_robots, vec![2]);
    assert_eq!(r.summary.ticks_run, 300);
    assert_eq!(r.rows.last().unwrap().tick, 300);
    assert!(r.trees[0].is_some() && r.trees[1].is_some() && r.trees[2].is_none());
    w.close();
}

/// Puts on keys under the run's prefix that are no keys of the run (a radio
/// key of the wrong shape, a non-canonical cell, a presence token that names
/// nobody), sent through zenoh by another session: the world counts each as
/// foreign, drops it, and the run goes on to its end.
#[test]
fn foreign_keys_under_the_run_prefix_are_counted_and_dropped() {
    use zenoh::Wait;
    let mut sc = two_and_a_fake(300);
    sc.stop_when_collected = false;
    let w = WithFake::start("foreign", sc, |s| {
        vec![(Key::Act(RobotId(2)), encode(&Action::idle(s.tick, RobotState::RandomWalk)))]
    });
    let session = w.fake.session().clone();
    let p = format!("ikt/{}/", w.run);
    let puts = [format!("{p}radio/0/0/query"), format!("{p}radio/00/0/query/1"), format!("{p}radio/0/0/gossip/1")];
    for k in &puts {
        session.put(k.as_str(), vec![1, 2, 3]).wait().unwrap();
    }
    let token = session.liveliness().declare_token(format!("{p}alive/nobody")).wait().unwrap();
    let r = w.world.wait(LIMIT).expect("the run finished").unwrap();
    assert!(r.summary.counters.foreign_messages >= 4, "counted: {}", r.summary.counters.foreign_messages);
    assert_eq!(r.summary.counters.decode_errors, 0);
    assert_eq!(r.summary.ticks_run, 300);
    assert!(r.summary.dead_robots.is_empty());
    drop(token);
    w.close();
}

/// The real world and a real agent on the in-memory bus: a red robot that
/// meets a red target carries it to the red zone and places it there.
#[test]
fn a_robot_carries_a_target_to_its_zone() {
    let text = "name = \"carry\"\nticks = 20000\n[robots]\nignorant = 0\nmulti = 0\nred = 1\n[targets]\nred = 1\ngreen = 0\nyellow = 0\nblue = 0\n[arena]\nwidth = 600.0\nheight = 600.0\nspawn_side = 60.0\nzone_side = 100.0\nzone_offset = 200.0\n";
    let sc = Scenario::from_toml(text, &[]).unwrap();
    let r = ikt_launch::inproc::run_mem(sc, "carry", |_| {}).unwrap();
    assert_eq!(r.summary.collected.red, 1, "delivered: {:?}", r.summary);
    assert!(r.summary.completed_tick.unwrap() < 20000);
    assert_eq!(r.summary.counters.queries, 0, "a red robot knows red");
}

/// Many robots in a small arena for a long time: bodies never overlap.
#[test]
fn crowded_robots_never_overlap() {
    use ikt_world::world::World;
    let text = "ticks = 3000\n[robots]\nignorant = 30\nmulti = 0\n[arena]\nwidth = 400.0\nheight = 400.0\nspawn_side = 300.0\nzone_side = 60.0\nzone_offset = 150.0\n";
    let sc = Scenario::from_toml(text, &[]).unwrap();
    let mut w = World::new(sc);
    let n = w.robots();
    for k in 0..3000u64 {
        let acts: Vec<Option<Action>> = (0..n)
            .map(|i| {
                Some(Action {
                    motion: Motion::Heading((i as f64 * 1.3 + k as f64 * 0.01) % std::f64::consts::TAU),
                    ..Action::idle(k, RobotState::RandomWalk)
                })
            })
            .collect();
        w.apply(&acts);
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (&w.phys.robots[i], &w.phys.robots[j]);
                assert!((a.x - b.x).hypot(a.y - b.y) >= 22.0 - 1e-9, "robots {i} and {j} overlap at tick {k}");
            }
        }
    }
}

fn response(querier: u16, s_q: &str, subtree: &str) -> RadioBody {
    RadioBody::Response { querier: RobotId(querier), s_q: s_q.into(), subtree: subtree.into() }
}

const RED_SQ: &str = "<sq><c>(target_seen)<c>(target_is_red)<e>";

/// An answer valid alone but nested so deep that merged under T_NK it would
/// pass the depth limit: refused and counted; the agent goes on and still
/// learns from the next, good answer.
#[test]
fn an_answer_nested_to_the_limit_is_refused_and_the_agent_goes_on() {
    use ikt_bt::stringbt::MAX_DEPTH;
    let mut w = Script::new("deep", Modality::Eu, &[Ignorant, Ignorant]);
    let here = [at(1000.0, 1000.0), at(1100.0, 1000.0)];
    w.step(&here);
    let deep = "<iv>".repeat(MAX_DEPTH - 2) + "<a>(pick)" + &"<e>".repeat(MAX_DEPTH - 2);
    assert!(ikt_bt::stringbt::parse(&deep).is_ok(), "valid alone");
    w.last[1].1 = w.inject(1, response(9, RED_SQ, &deep), 1100.0, 1000.0);
    w.step(&here);
    let r = w.report(0);
    assert_eq!((r.counters.rejected_knowledge, r.counters.updates_eavesdrop), (1, 0));
    assert!(r.known.is_empty());
    w.last[1].1 = w.inject(1, response(9, RED_SQ, "<sq><a>(pick)<a>(dest_red)<e>"), 1100.0, 1000.0);
    w.step(&here);
    let r = w.report(0);
    assert_eq!((r.counters.rejected_knowledge, r.counters.updates_eavesdrop), (1, 1), "the good answer is merged");
    assert!(r.known.contains(Colour::Red));
}

/// A flood of distinct valid s_q (60 a tick for 4 ticks): knowledge stops at
/// its cap, the rest is refused and counted, the tree stays valid, the agent answers every tick.
#[test]
fn a_flood_of_distinct_valid_answers_stops_at_the_cap() {
    use ikt_bt::knowledge::MAX_ITEMS;
    let mut w = Script::new("flood", Modality::Eu, &[Ignorant, Ignorant]);
    let here = [at(1000.0, 1000.0), at(1100.0, 1000.0)];
    w.step(&here);
    for round in 0..4u16 {
        for seq in 0..60u16 {
            let n = round * 60 + seq;
            // target_seen n % 20 + 1 times, carrying n / 20 times: all distinct.
            let s_q = format!(
                "<sq>{}{}<c>(target_is_red)<e>",
                "<c>(target_seen)".repeat(n as usize % 20 + 1),
                "<c>(carrying)".repeat(n as usize / 20)
            );
            w.inject_seq(1, seq, response(9, &s_q, "<a>(pick)"), 1100.0, 1000.0);
        }
        w.last[1].1 = 60;
        w.step(&here);
    }
    let r = w.report(0);
    assert!(r.counters.updates_eavesdrop as usize <= MAX_ITEMS, "{} merged", r.counters.updates_eavesdrop);
    assert!(r.counters.rejected_knowledge > 0, "the rest is refused: {r:?}");
    assert_eq!(r.counters.missing_radio, 0);
    let text = w.agents[0].with(|a| a.knowledge().unwrap().text().to_string());
    ikt_bt::stringbt::parse(&text).expect("the tree after the flood is valid stringBT");
    let a = w.step(&here);
    assert_eq!(a[0].tick, 5, "still answering");
}

/// One sender's copies crowd out no one: 10 000 copies of "robot 1's"
/// query, then robot 2's message, through zenoh to robot 0, which owes one
/// message from each. It keeps one copy, steps without waiting for its
/// radio timer and misses nothing (on the agent before per-sender dedup the
/// copies filled its inbox, robot 2's message was dropped, and it waited).
#[test]
fn copies_of_one_message_crowd_out_no_one() {
    use zenoh::qos::CongestionControl;
    use zenoh::Wait;
    let mut w = Script::new("copies", Modality::Eu, &[Ignorant, Ignorant, Ignorant]);
    let here = [at(1000.0, 1000.0), at(1100.0, 1000.0), at(1000.0, 1100.0)];
    w.step(&here);
    let keys = Keys::new(RunName::new(&run_name("copies")).unwrap());
    let put = |from: u16, x: f64, y: f64, body: RadioBody| {
        let key = w.radio_key(from, &body, x, y);
        let m = Radio { epoch: 0, tick: w.tick - 1, sender: RobotId(from), seq: 0, body };
        // Blocking, on one session: every copy is sent, in order.
        w.t.session().put(keys.key(key), encode(&m)).congestion_control(CongestionControl::Block).wait().unwrap();
    };
    let q = RadioBody::Query { s_q: RED_SQ.to_string() };
    for _ in 0..10_000 {
        put(1, 1100.0, 1000.0, q.clone());
    }
    put(2, 1000.0, 1100.0, q);
    w.last[1].1 = 1;
    w.last[2].1 = 1;
    let t0 = Instant::now();
    w.step(&here);
    let r = w.report(0);
    assert_eq!(r.counters.missing_radio, 0, "robot 2's message got in: {:?}", r.counters);
    assert_eq!(r.counters.radio_duplicates, 9_999);
    assert!(t0.elapsed() < Duration::from_millis(4_000), "it did not wait its radio timer (5 s): {:?}", t0.elapsed());
}

/// A radio message whose key names robot 1 but whose body claims robot 2;
/// one from a tick that cannot matter; one with a sequence number out of
/// bounds: counted and dropped, nothing learnt.
#[test]
fn forged_and_untimely_radio_is_counted_and_dropped() {
    let mut w = Script::new("forged", Modality::Eu, &[Ignorant, Ignorant]);
    let here = [at(1000.0, 1000.0), at(1100.0, 1000.0)];
    w.step(&here);
    let body = response(9, RED_SQ, "<sq><a>(pick)<a>(dest_red)<e>");
    let key = w.radio_key(1, &body, 1100.0, 1000.0);
    let claim = Radio { epoch: 0, tick: 0, sender: RobotId(2), seq: 0, body: body.clone() };
    w.t.publish(key, encode(&claim));
    let future = Radio { epoch: 0, tick: 500, sender: RobotId(1), seq: 0, body: body.clone() };
    w.t.publish(key, encode(&future));
    let far_seq = Radio { epoch: 0, tick: 0, sender: RobotId(1), seq: 9999, body };
    w.t.publish(key, encode(&far_seq));
    w.step(&here);
    w.step(&here);
    let r = w.report(0);
    assert_eq!(r.counters.decode_errors, 1, "the claim of another sender");
    assert_eq!(r.counters.radio_dropped, 2, "the far future and the sequence number out of bounds");
    assert!(r.known.is_empty() && r.counters.radio_heard == 0);
}

/// A payload far over the protocol's limit, sent by a stranger on a robot's
/// sense key and on a radio key: it never reaches the agent as a message,
/// and the run goes on.
#[test]
fn an_oversized_payload_is_refused_and_the_run_goes_on() {
    let mut w = Script::new("huge", Modality::Eu, &[Ignorant, Ignorant]);
    let here = [at(1000.0, 1000.0), at(1100.0, 1000.0)];
    w.step(&here);
    let keys = Keys::new(RunName::new(&run_name("huge")).unwrap());
    let ep = w.endpoint.clone();
    let stranger = open(&keys, Role::Client, &ep);
    // One byte past the codec's bound but within zenoh's: delivered, refused
    // by the codec, counted. The stranger is new: it puts only once it knows
    // the agent's subscriptions (zenoh drops puts nobody is known to want).
    use zenoh::Wait;
    let radio = w.radio_key(1, &RadioBody::Query { s_q: String::new() }, 1100.0, 1000.0);
    let over = vec![7u8; ikt_wire::codec::MAX_PAYLOAD + 1];
    for key in [Key::Sense(RobotId(0)), radio] {
        let p = stranger.session().declare_publisher(keys.key(key)).wait().expect("publisher");
        let end = Instant::now() + LIMIT;
        while !p.matching_status().wait().is_ok_and(|m| m.matching()) {
            assert!(Instant::now() < end, "the stranger never learned of the agent's subscription");
            std::thread::sleep(Duration::from_millis(10));
        }
        p.put(over.clone()).wait().expect("put");
    }
    let end = Instant::now() + LIMIT;
    while w.report(0).counters.decode_errors < 2 {
        assert!(Instant::now() < end, "the two payloads past the codec bound were not counted");
        w.step(&here);
    }
    // Past zenoh's message bound, from a session of its own (the original
    // form of this test, stable in CI): dropped by the sender's session or
    // refused on the hub's link, never delivered to the agent. (Sent on the
    // session above, which knows the subscriptions, the 2 MiB put blocked
    // this process's one zenoh thread past the test's limit in 1 run of 16
    // under load: zenoh's link closes mid-transfer.)
    let big = vec![7u8; 2 * 1024 * 1024];
    let stranger2 = open(&keys, Role::Client, &ep);
    stranger2.publish(Key::Sense(RobotId(0)), big.clone());
    stranger2.publish(radio, big);
    // Then, on the same session, one more payload one byte past the codec
    // bound: once it is counted, the big ones before it would have been.
    let p = stranger2.session().declare_publisher(keys.key(Key::Sense(RobotId(0)))).wait().expect("publisher");
    let end = Instant::now() + LIMIT;
    while !p.matching_status().wait().is_ok_and(|m| m.matching()) {
        assert!(Instant::now() < end, "the second stranger never learned of the agent's subscription");
        std::thread::sleep(Duration::from_millis(10));
    }
    p.put(over.clone()).wait().expect("put");
    let end = Instant::now() + LIMIT;
    while w.report(0).counters.decode_errors < 3 {
        assert!(Instant::now() < end, "the control after the big payloads was not counted");
        w.step(&here);
    }
    for _ in 0..3 {
        w.step(&here);
    }
    let r = w.report(0);
    assert_eq!(r.counters.missing_radio, 0);
    assert_eq!(r.counters.decode_errors, 3, "exactly the three payloads one byte past the codec bound");
    let tick = w.tick;
    assert_eq!(w.step(&here)[0].tick, tick, "the agent answers every tick");
    stranger.close();
    stranger2.close();
}

/// The mechanism the moving subscriptions rely on: a subscriber declared from
/// inside a callback (zenoh's one-thread runtime, as the agents run) is in the
/// router's table before anything the client publishes after it, so a
/// message put on the new key after that arrives. 500 times in a row.
#[test]
fn a_subscription_declared_in_a_callback_is_routed_before_the_next_message() {
    let keys = Keys::new(RunName::new(&run_name("order")).unwrap());
    let (hub, ep) = hub(&keys);
    let client = open(&keys, Role::Client, &ep);
    let got = Arc::new(AtomicUsize::new(0));
    let (acks_tx, acks) = mpsc::channel::<u32>();
    let subs = Arc::new(std::sync::Mutex::new(Vec::new()));
    let (c2, g2, s2) = (client.clone(), got.clone(), subs.clone());
    let cell_key =
        |x: u32| Key::Radio { kind: RadioKind::Query, cell: ikt_wire::cells::Cell { x, y: 0 }, sender: RobotId(1) };
    let _trigger = client
        .subscribe(
            Pattern::Exact(Key::Sense(RobotId(0))),
            Box::new(move |_, p| {
                let x = u32::from_le_bytes(p[..4].try_into().unwrap());
                let g3 = g2.clone();
                let sub = c2
                    .subscribe(
                        Pattern::RadioCell(ikt_wire::cells::Cell { x, y: 0 }),
                        Box::new(move |_, _| {
                            g3.fetch_add(1, Ordering::SeqCst);
                        }),
                    )
                    .unwrap();
                let mut v = s2.lock().unwrap();
                v.push(sub);
                if v.len() > 2 {
                    v.remove(0); // undeclared inside the callback too
                }
                c2.publish(Key::Act(RobotId(0)), x.to_le_bytes().to_vec());
            }),
        )
        .unwrap();
    let _acks = hub
        .subscribe(
            Pattern::Exact(Key::Act(RobotId(0))),
            Box::new(move |_, p| {
                let _ = acks_tx.send(u32::from_le_bytes(p[..4].try_into().unwrap()));
            }),
        )
        .unwrap();
    let tok = client.declare_presence(Presence::Robot(RobotId(0))).unwrap();
    let seen = Arc::new(AtomicUsize::new(0));
    let s3 = seen.clone();
    let _w = hub
        .watch_presence(Box::new(move |_, alive| {
            if alive {
                s3.fetch_add(1, Ordering::SeqCst);
            }
        }))
        .unwrap();
    let end = Instant::now() + LIMIT;
    while seen.load(Ordering::SeqCst) == 0 {
        assert!(Instant::now() < end, "the client never appeared");
        std::thread::sleep(Duration::from_millis(5));
    }
    for x in 0..500u32 {
        hub.publish(Key::Sense(RobotId(0)), x.to_le_bytes().to_vec());
        assert_eq!(acks.recv_timeout(LIMIT).expect("ack"), x);
        // Published after the ack, as a neighbour's next-tick radio would be.
        hub.publish(cell_key(x), vec![1]);
    }
    let end = Instant::now() + LIMIT;
    while got.load(Ordering::SeqCst) < 500 {
        assert!(Instant::now() < end, "only {} of 500 arrived", got.load(Ordering::SeqCst));
        std::thread::sleep(Duration::from_millis(5));
    }
    drop(tok);
    client.close();
    hub.close();
}

/// The real world-server, two real agents and a scripted robot 2 that
/// announces 5 radio messages every tick but sends none of them, and sends
/// one from a cell it is not in: the world lists only what reached it, so
/// nobody waits (the run takes seconds, not 5 s a tick), and the wrong cell is refused.
#[test]
fn an_over_announcing_robot_delays_nobody() {
    let mut sc = two_and_a_fake(200);
    sc.comm_range = 2000.0; // everyone hears everyone
    let w = WithFake::start("liar", sc, |s| {
        let wrong =
            Key::Radio { kind: RadioKind::Query, cell: ikt_wire::cells::Cell { x: 999, y: 999 }, sender: RobotId(2) };
        let q =
            Radio { epoch: 0, tick: s.tick, sender: RobotId(2), seq: 0, body: RadioBody::Query { s_q: RED_SQ.into() } };
        let a = Action { radio_sent: 5, ..Action::idle(s.tick, RobotState::Querying) };
        vec![(wrong, encode(&q)), (Key::Act(RobotId(2)), encode(&a))]
    });
    let started = Instant::now();
    let r = w.world.wait(LIMIT).expect("the run finished in time").unwrap();
    assert!(started.elapsed() < Duration::from_secs(15), "took {:?}", started.elapsed());
    assert_eq!(r.summary.ticks_run, 200);
    assert_eq!(r.summary.counters.missing_radio, 0, "nobody waited for what was never sent");
    assert_eq!(r.summary.counters.radio_rejected, 200, "the wrong cell, every tick");
    assert_eq!(r.summary.dead_robots, Vec::<u16>::new());
    w.close();
}

/// The fast layout on several threads: the same summary, time series and
/// trees as on one, for every seed and modality tried (agents step in
/// parallel, their outputs are merged in id order).
#[test]
fn every_thread_count_gives_the_same_run() {
    use ikt_launch::inproc::{run_mem_with, MemOptions};
    use ikt_net::parallel::Pool;
    let text = std::fs::read_to_string(common_root().join("scenarios/paper.toml")).unwrap();
    // Every batch shared out, however small (by default only from MIN_BATCH robots);
    // and 2 threads by default, where 40 robots' batches go the one-thread way.
    let mut pools: Vec<Pool> = [1, 2, 7].into_iter().map(|n| Pool::new(n).unwrap().min_batch(2)).collect();
    pools.push(Pool::new(2).unwrap());
    // Both motion rules: moves at once are decided on the pool too.
    for (seed, motion) in
        [(1u64, "simultaneous"), (2, "simultaneous"), (3, "simultaneous"), (1, "sequential"), (2, "sequential")]
    {
        for modality in ["QRA", "QRU", "EU", "EBU"] {
            // Short ranges and cells: robots change cells every few ticks and radio is busy.
            let sets = [
                format!("seed={seed}"),
                format!("modality={modality}"),
                format!("model.motion={motion}"),
                "ticks=2500".into(),
                "comm_range=150".into(),
                "stop_when_collected=false".into(),
            ];
            let sc = Scenario::from_toml(&text, &sets).unwrap();
            let runs: Vec<_> = pools
                .iter()
                .map(|p| {
                    let mo = MemOptions { record: None, pool: p.clone(), hosts: 0, ..Default::default() };
                    let r = run_mem_with(sc.clone(), "threads", mo, |_| {}).unwrap();
                    let summary = ikt_world::metrics::comparable(serde_json::to_value(&r.summary).unwrap());
                    (summary, ikt_world::results::timeseries_csv(&r), r.trees.clone(), r.summary.counters.radio_heard)
                })
                .collect();
            assert!(runs[0].3 > 0, "seed {seed} {modality} {motion}: radio was heard");
            for (r, p) in runs.iter().zip(&pools).skip(1) {
                assert!(r.0 == runs[0].0, "seed {seed} {modality} {motion}: summary on {} threads", p.threads());
                assert!(r.1 == runs[0].1, "seed {seed} {modality} {motion}: time series on {} threads", p.threads());
                assert!(r.2 == runs[0].2, "seed {seed} {modality} {motion}: trees on {} threads", p.threads());
            }
        }
    }
}

/// Host hubs on the in-memory bus (each hub a bus of its own, the world on a
/// hub link): the same run as without them, for every seed, modality and
/// number of hubs tried; radio between hosts goes through the world's batches.
#[test]
fn host_hubs_give_the_same_run() {
    use ikt_launch::inproc::{run_mem_with, MemOptions};
    let text = std::fs::read_to_string(common_root().join("scenarios/paper.toml")).unwrap();
    for seed in [1u64, 2] {
        for modality in ["QRA", "QRU", "EU", "EBU"] {
            let sets = [
                format!("seed={seed}"),
                format!("modality={modality}"),
                "ticks=2500".into(),
                "comm_range=150".into(),
                "stop_when_collected=false".into(),
            ];
            let sc = Scenario::from_toml(&text, &sets).unwrap();
            let runs: Vec<_> = [0u16, 1, 3, 40]
                .into_iter()
                .map(|hosts| {
                    let mo = MemOptions { record: None, pool: Default::default(), hosts, ..Default::default() };
                    let r = run_mem_with(sc.clone(), "hubs", mo, |_| {}).unwrap();
                    let summary = ikt_world::metrics::comparable(serde_json::to_value(&r.summary).unwrap());
                    (hosts, summary, ikt_world::results::timeseries_csv(&r), r.trees.clone(), r.summary.world)
                })
                .collect();
            assert!(runs[0].1["radio"]["heard"].as_u64().unwrap() > 0, "seed {seed} {modality}: radio was heard");
            for r in &runs[1..] {
                assert!(r.1 == runs[0].1, "seed {seed} {modality}: summary with {} hubs", r.0);
                assert!(r.2 == runs[0].2, "seed {seed} {modality}: time series with {} hubs", r.0);
                assert!(r.3 == runs[0].3, "seed {seed} {modality}: trees with {} hubs", r.0);
            }
            // The world's own traffic: two messages per robot and tick plus the radio
            // without hubs; with one hub, a batch each way per tick.
            let per_tick = |i: usize| runs[i].4.messages_per_tick;
            assert!(per_tick(0) > 80.0, "{}", per_tick(0));
            assert!(per_tick(1) < 2.5, "{}", per_tick(1));
        }
    }
}

fn common_root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// Every non-default `[model]` value changes a real run: on the quick
/// scenario, at least one modality's numbers differ from the defaults'
/// (a switch that changed nothing would be a switch in name only).
#[test]
fn every_model_alternative_changes_a_built_run() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/smoke.toml");
    let text = std::fs::read_to_string(path).unwrap();
    // The motion rule decides only contested spots, which robots that avoid
    // each other seldom reach at smoke's density (none in its run); a crowd of
    // 151 robots in the same arena reaches them within a few hundred ticks.
    let crowd = |kv: &str| kv.starts_with("motion=");
    let summary = |modality: &str, extra: Option<&str>, in_crowd: bool| {
        let mut sets = vec![format!("modality={modality}"), "seed=1".to_string()];
        if in_crowd {
            sets.extend(["robots.ignorant=150", "ticks=3000", "stop_when_collected=false"].map(String::from));
        }
        sets.extend(extra.map(|kv| format!("model.{kv}")));
        let sc = Scenario::from_toml(&text, &sets).unwrap();
        let r = ikt_launch::inproc::run_mem(sc, &run_name("model"), |_| {}).unwrap();
        ikt_world::metrics::comparable(serde_json::to_value(&r.summary).unwrap())
    };
    let modalities = ["QRA", "QRU", "EU", "EBU"];
    for (name, _) in ikt_wire::model::Model::alternatives() {
        let c = crowd(&name);
        let changed: Vec<&str> =
            modalities.iter().filter(|m| summary(m, Some(&name), c) != summary(m, None, c)).copied().collect();
        assert!(!changed.is_empty(), "model {name} gives the defaults' numbers under every modality");
    }
}

/// Liars mislead without trust, and every trust model changes a run built
/// for it (scenarios/trust.toml: 2 liars among 20 robots).
#[test]
fn every_trust_model_changes_a_run_with_liars() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/trust.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let run = |trust: &str| {
        let sets = [format!("model.trust={trust}"), "ticks=4000".into()];
        let sc = Scenario::from_toml(&text, &sets).unwrap();
        ikt_launch::inproc::run_mem(sc, &run_name("trust"), |_| {}).unwrap().summary
    };
    let none = run("none");
    assert!(none.counters.wrong_updates > 0 && none.counters.wrong_deliveries > 0, "liars mislead");
    assert!(none.distrust.is_empty() && none.counters.answers_disbelieved == 0);
    let json = |s: &ikt_world::metrics::Summary| ikt_world::metrics::comparable(serde_json::to_value(s).unwrap());
    for t in ["outcome", "reputation", "corroborate"] {
        let s = run(t);
        assert_ne!(json(&s), json(&none), "trust = {t} gives the numbers of no trust");
        match t {
            "corroborate" => assert!(s.counters.answers_disbelieved > 0, "{t}: nothing waited for corroboration"),
            _ => assert!(s.distrust.iter().any(|d| d.misleading), "{t}: no liar was found out"),
        }
    }
}
