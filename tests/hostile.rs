//! A hostile robot with a valid certificate, end to end over TLS: robot 0 is
//! this test's own zenoh session (robot 0's certificate, so only its own keys
//! under the access rules) and robots 1..=9 are real processes. Within its
//! ACL robot 0 sends everything it can — answers whose subtree calls the held
//! answer or a modality leaf (to robots that asked and to ones that never
//! did), queries for modality conditions, floods at the per-tick bound,
//! messages for the wrong cell, replays of old ticks, sequence numbers past
//! the bound, undecodable bytes, duplicate, future and garbage actions —
//! while its body stands still. The same run with robot 0 merely silent
//! (standing still, sending nothing) must give every other robot the same
//! numbers: the same collected targets, queries, responses, updates,
//! knowledge levels, states and trees. Only the counters that count the
//! hostile traffic itself may differ (what was heard, dropped, refused).

use ikt_launch::certs::{self, CertsArgs};
use ikt_net::config::{loopback_any, Endpoints, Role, Security, Tls};
use ikt_net::tls::{Identity, TlsDir};
use ikt_net::transport::Transport;
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::cells::CellGrid;
use ikt_wire::codec::{decode, encode};
use ikt_wire::keys::{Key, Keys, Pattern, Presence, RadioKind, RunName};
use ikt_wire::msg::{Action, Motion, Radio, RadioBody, RobotState, SensorSample, MAX_RADIO_PER_TICK};
use ikt_wire::RobotId;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

mod common;
use common::{ready, scenario, wait_exit, Kids, IKT};

const ME: RobotId = RobotId(0);
const TICKS: &str = "ticks=1200";

/// What robot 0 sent, by kind.
#[derive(Default)]
struct Sent {
    answers: AtomicU64,
    counted: AtomicU64,
    uncounted: AtomicU64,
    actions: AtomicU64,
}

/// Robot 0's reply to one sample: hostile radio and actions, or nothing but
/// the action that keeps its body still.
fn reply(
    t: &ZenohTransport,
    s: &SensorSample,
    hostile: bool,
    cell_side: f64,
    past: &mut Vec<Radio>,
    asked: Vec<(RobotId, String)>,
    sent: &Sent,
) {
    let still = Action::idle(s.tick, RobotState::Waiting);
    if !hostile {
        t.publish(Key::Act(ME), encode(&still));
        sent.actions.fetch_add(1, Ordering::Relaxed);
        return;
    }
    let grid = CellGrid::new(cell_side);
    let cell = grid.cell_of(s.pose.x, s.pose.y);
    let k = s.tick;
    let red = "<sq><c>(target_seen)<c>(target_is_red)<e>".to_string();
    let subtrees = [
        "<sq><a>(use_answer)<a>(pick)<a>(dest_red)<e>",
        "<sl><sq><c>(answer_held)<a>(use_answer)<e><a>(pick)<e>",
        "<sq><a>(pick)<a>(respond)<e>",
        "<sq><a>(update)<a>(query)<e>",
        "<st:T_NK><sl><a>(pick)<e><e>",
        "<sq><a>(pick",
    ];
    // A flood at the per-tick bound every tenth tick, a few messages otherwise.
    let n = if k % 10 == 3 { MAX_RADIO_PER_TICK } else { 3 };
    let mut mine = Vec::new();
    // First, every query heard last tick gets an answer that calls the held
    // answer from inside it (a QRA robot that took one recursed until its
    // stack overflowed, before received knowledge was control-only).
    for (querier, s_q) in asked.into_iter().take(16) {
        let body = RadioBody::Response { querier, s_q, subtree: subtrees[0].into() };
        mine.push(Radio { epoch: 0, tick: k, sender: ME, seq: mine.len() as u16, body });
    }
    sent.answers.fetch_add(mine.len() as u64, Ordering::Relaxed);
    let n = n.max(mine.len() as u16);
    for seq in mine.len() as u16..n {
        let body = if seq % 4 == 3 {
            RadioBody::Query { s_q: "<sq><c>(answer_held)<e>".into() }
        } else {
            // To a robot that may have asked, or to one that never did.
            let querier = RobotId((k as u16 + seq) % 10);
            RadioBody::Response { querier, s_q: red.clone(), subtree: subtrees[(k as usize + seq as usize) % 6].into() }
        };
        mine.push(Radio { epoch: 0, tick: k, sender: ME, seq, body });
    }
    let kind = |m: &Radio| match m.body {
        RadioBody::Query { .. } => RadioKind::Query,
        RadioBody::Response { .. } => RadioKind::Response,
    };
    for m in &mine {
        t.publish(Key::Radio { kind: kind(m), cell, sender: ME }, encode(m));
    }
    sent.counted.fetch_add(mine.len() as u64, Ordering::Relaxed);
    let mut extra = 0;
    // The wrong cell, an old tick replayed, a sequence number past the bound, garbage.
    if let Some(m) = mine.first() {
        let wrong = ikt_wire::cells::Cell { x: cell.x + 1, y: cell.y };
        t.publish(Key::Radio { kind: kind(m), cell: wrong, sender: ME }, encode(m));
        let over = Radio { seq: MAX_RADIO_PER_TICK + 1, ..m.clone() };
        t.publish(Key::Radio { kind: kind(m), cell, sender: ME }, encode(&over));
        extra += 2;
    }
    // Copies of another epoch: a stale one, the next one's (held by the
    // others until a rollback that never comes), one far ahead; and an action of another epoch.
    if let Some(m) = mine.last() {
        for epoch in [1, 7, u32::MAX] {
            t.publish(Key::Radio { kind: kind(m), cell, sender: ME }, encode(&Radio { epoch, ..m.clone() }));
        }
        t.publish(Key::Act(ME), encode(&Action { epoch: 3, ..still.clone() }));
        extra += 4;
    }
    if past.len() > 5 {
        let old = past.remove(0);
        t.publish(Key::Radio { kind: kind(&old), cell, sender: ME }, encode(&old));
        extra += 1;
    }
    t.publish(
        Key::Radio { kind: RadioKind::Response, cell, sender: ME },
        ikt_wire::codec::header_then(b"\xff\xff\xff garbage"),
    );
    extra += 1;
    sent.uncounted.fetch_add(extra, Ordering::Relaxed);
    past.extend(mine.iter().take(1).cloned());
    // The action that counts (the first one in), then a duplicate that would
    // move (ignored: the first one in counts), one for the next tick, and
    // bytes that are no action.
    // It announces more than it sent: the world expects only what arrived.
    // And it says it stopped believing 300 robots (itself, robots that do
    // not exist, each of them again every tick): kept at most once per real peer.
    let distrusted = Some((0..300).map(RobotId).chain([RobotId(u16::MAX)]).collect());
    t.publish(Key::Act(ME), encode(&Action { radio_sent: n + 7, distrusted, ..still.clone() }));
    let moving = Action { motion: Motion::Heading(1.0), pick: Some(0), place: true, ..still.clone() };
    t.publish(Key::Act(ME), encode(&moving));
    // (Still, since it may arrive after the world moved on and count for
    // tick k+1: a robot may choose its next action early, and its body must
    // do in both runs what it does in the silent one.)
    t.publish(Key::Act(ME), encode(&Action { tick: k + 1, ..still.clone() }));
    t.publish(Key::Act(ME), ikt_wire::codec::header_then(&[0]));
    sent.actions.fetch_add(4, Ordering::Relaxed);
}

struct Outcome {
    summary: serde_json::Value,
    rows: Vec<csv::StringRecord>,
    header: csv::StringRecord,
    trees: serde_json::Value,
    sent: Arc<Sent>,
}

fn run(tmp: &Path, certs: &TlsDir, name: &str, hostile: bool) -> Outcome {
    let run = format!("hostile-{name}-{}", std::process::id());
    let keys = Keys::new(RunName::new(&run).unwrap());
    let world_sec = Security::Tls(Tls {
        dir: certs.clone(),
        me: Identity::World,
        guard: Some(ikt_net::tls::Guard { keys: keys.clone(), robots: 10, hubs: vec![] }),
    });
    let out = tmp.join(name);
    let log = tmp.join(format!("{name}.log"));
    let mut w = Command::new(IKT);
    w.arg("world").arg(scenario("smoke.toml"));
    w.args([
        "--run",
        &run,
        "--listen",
        &loopback_any(&world_sec),
        "--seed",
        "3",
        "--set",
        TICKS,
        "--set",
        "modality=QRA",
        "--out",
    ]);
    w.arg(&out).arg("--tls").arg(certs.path());
    let mut world =
        w.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(std::fs::File::create(&log).unwrap()).spawn().unwrap();
    let stdout = world.stdout.take().unwrap();
    let mut kids = Kids(vec![world]);
    let mut lines = BufReader::new(stdout).lines();
    let ep = ready(lines.next(), "the world");

    // Robot 0: this session, robot 0's certificate.
    let sec = Security::Tls(Tls { dir: certs.clone(), me: Identity::Robot(ME), guard: None });
    let t = Arc::new(
        ZenohTransport::open(keys, Role::Client, &Endpoints { listen: vec![], connect: vec![ep.clone()] }, &sec)
            .expect("robot 0's certificate joins"),
    );
    let sent = Arc::new(Sent::default());
    let cell_side = Arc::new(Mutex::new(0.0f64));
    let past = Arc::new(Mutex::new(Vec::new()));
    let heard: Arc<Mutex<Vec<(u64, RobotId, String)>>> = Arc::default();
    let (t2, s2, c2, h2) = (t.clone(), sent.clone(), cell_side.clone(), heard.clone());
    let _sub = t
        .subscribe(
            Pattern::Exact(Key::Sense(ME)),
            Box::new(move |_, payload| {
                let Ok(s) = decode::<SensorSample>(payload) else { return };
                let mut side = c2.lock().unwrap();
                if let Some(setup) = &s.setup {
                    *side = setup.radio_cell;
                }
                let asked: Vec<(RobotId, String)> = std::mem::take(&mut *h2.lock().unwrap())
                    .into_iter()
                    .filter(|(tick, _, _)| tick + 1 == s.tick)
                    .map(|(_, who, s_q)| (who, s_q))
                    .collect();
                reply(&t2, &s, hostile, *side, &mut past.lock().unwrap(), asked, &s2);
            }),
        )
        .unwrap();
    // Robot 0 listens to every query (its own radio keys aside).
    let h3 = heard.clone();
    let _radio = t
        .subscribe(
            Pattern::AllRadio,
            Box::new(move |key, payload| {
                let (Key::Radio { sender, .. }, Ok(m)) = (key, decode::<Radio>(payload)) else { return };
                if let (true, RadioBody::Query { s_q }) = (sender != ME, m.body) {
                    h3.lock().unwrap().push((m.tick, sender, s_q));
                }
            }),
        )
        .unwrap();
    let _token = t.declare_presence(Presence::Robot(ME)).unwrap();

    let mut r = Command::new(IKT);
    r.arg("run").arg(scenario("smoke.toml"));
    r.args(["--connect", &ep, "--run", &run, "--robots-from", "1", "--robots-to", "9", "--quiet", "--tls"]);
    r.arg(certs.path());
    kids.0.push(r.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap());
    let s = wait_exit(&mut kids.0[0], Duration::from_secs(180), &format!("the world of the {name} run"));
    assert!(s.success(), "world: {s}\n{}", std::fs::read_to_string(&log).unwrap_or_default());
    let s = wait_exit(&mut kids.0[1], Duration::from_secs(30), "robots 1..=9 after the world");
    assert!(s.success(), "a robot process failed in the {name} run");
    t.close();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let mut csv = csv::Reader::from_path(out.join("timeseries.csv")).unwrap();
    let header = csv.headers().unwrap().clone();
    let rows = csv.records().map(Result::unwrap).collect();
    let trees = serde_json::from_str(&std::fs::read_to_string(out.join("trees.json")).unwrap()).unwrap();
    Outcome { summary, rows, header, trees, sent }
}

/// Counters that count the hostile traffic itself: what was heard, handed
/// over, dropped or refused. Everything else must not move.
const TRAFFIC: [&str; 6] =
    ["radio_heard", "radio_dropped", "radio_rejected", "decode_errors", "rejected_knowledge", "radio_delivered"];

/// A summary as compared across layouts, less the counters of the traffic,
/// found by name in the counter table (their place in summary.json).
fn without_traffic(s: serde_json::Value) -> serde_json::Value {
    let mut s = ikt_world::metrics::comparable(s);
    for c in ikt_wire::counters::Counters::ALL.iter().filter(|c| TRAFFIC.contains(&c.name)) {
        let (parent, leaf) = c.path.rsplit_once('/').unwrap_or(("", c.path));
        let parent = if parent.is_empty() { String::new() } else { format!("/{parent}") };
        if let Some(serde_json::Value::Object(o)) = s.pointer_mut(&parent) {
            o.remove(leaf);
        }
    }
    s
}

#[test]
fn a_hostile_robot_with_a_valid_certificate_changes_no_one_elses_numbers() {
    // This process opens TLS sessions too: the one-thread runtime (see config::ZENOH_RUNTIME).
    ikt_net::config::default_zenoh_runtime();
    let tmp = tempfile::tempdir().unwrap();
    let tmp = tmp.path();
    let dir = tmp.join("certs");
    certs::write(&CertsArgs { dir: dir.clone(), robots: 10, hosts: vec![], hubs: vec![] }).expect("certificates");
    let certs = TlsDir::new(&dir);
    let silent = run(tmp, &certs, "silent", false);
    let hostile = run(tmp, &certs, "hostile", true);

    // The attack happened and reached the others.
    let h = &hostile.summary;
    let (counted, uncounted) =
        (hostile.sent.counted.load(Ordering::Relaxed), hostile.sent.uncounted.load(Ordering::Relaxed));
    assert!(counted > 2000 && uncounted > 1000, "robot 0 sent {counted} counted and {uncounted} other messages");
    let answers = hostile.sent.answers.load(Ordering::Relaxed);
    assert!(answers >= 5, "robot 0 answered {answers} real queries with self-calling subtrees");
    assert!(h["rejected_knowledge"].as_u64().unwrap() > 100, "the others heard and refused the answers: {h}");
    assert!(h["radio"]["rejected"].as_u64().unwrap() > 100, "the world refused wrong cells, replays, bad seqs: {h}");
    assert!(h["decode_errors"].as_u64().unwrap() > 100, "garbage radio and actions were counted: {h}");
    assert!(h["recovered"]["stale"].as_u64().unwrap() > 300, "radio and actions of other epochs were counted: {h}");
    assert!(h["radio"]["heard"].as_u64() > silent.summary["radio"]["heard"].as_u64());
    assert_eq!(h["dead_robots"], serde_json::json!([]), "no one crashed");
    assert_eq!(h["deadline_misses"], 0, "no one waited past the deadline");
    assert_eq!(h["missing_radio"], 0, "no one waited for radio that never came");
    assert!(silent.summary["queries"].as_u64().unwrap() > 0, "a run in which robots talk");

    let d = h["distrust"].as_array().expect("its distrust is kept");
    let peers: Vec<u64> = d.iter().map(|x| x["peer"].as_u64().unwrap()).collect();
    assert_eq!(peers, (1..10).collect::<Vec<u64>>(), "each real peer once, never itself: {d:?}");
    assert!(d.iter().all(|x| x["by"] == 0), "only robot 0 said so");

    // Everyone else's numbers are those of the silent run.
    let mut h = hostile.summary.clone();
    h.as_object_mut().map(|o| o.remove("distrust"));
    assert_eq!(without_traffic(h), without_traffic(silent.summary.clone()));
    assert_eq!(hostile.trees, silent.trees, "every tree is the same");
    assert_eq!(hostile.header, silent.header);
    let skip: Vec<usize> =
        hostile.header.iter().enumerate().filter(|(_, c)| TRAFFIC.contains(c)).map(|(i, _)| i).collect();
    assert_eq!(hostile.rows.len(), silent.rows.len());
    for (a, b) in hostile.rows.iter().zip(&silent.rows) {
        let keep = |r: &csv::StringRecord| -> Vec<String> {
            r.iter().enumerate().filter(|(i, _)| !skip.contains(i)).map(|(_, v)| v.to_string()).collect()
        };
        assert_eq!(keep(a), keep(b), "time series row at tick {}", &a[0]);
    }
}

/// A forged tick-0 sample through real zenoh to a real robot process: the
/// robot refuses its setup naming the field, withdraws its presence (so a
/// world would record it dead) and exits with code 5, at once.
#[test]
fn a_robot_process_refuses_a_forged_setup_by_field_and_leaves() {
    ikt_net::config::default_zenoh_runtime();
    let run = format!("hostile-setup-{}", std::process::id());
    let keys = Keys::new(RunName::new(&run).unwrap());
    let hub = Arc::new(
        ZenohTransport::open(
            keys,
            Role::Router,
            &Endpoints { listen: vec![loopback_any(&Security::Plain)], connect: vec![] },
            &Security::Plain,
        )
        .expect("hub"),
    );
    let ep = hub.endpoint().expect("the hub listens");
    let (tx, rx) = std::sync::mpsc::channel();
    let _watch = hub
        .watch_presence(Box::new(move |who, alive| {
            if let Presence::Robot(r) = who {
                let _ = tx.send((r, alive));
            }
        }))
        .unwrap();
    let mut setup = ikt_agent::fixtures::setup(ikt_wire::RobotType::Ignorant, ikt_wire::Modality::Qra, 10);
    setup.comm_range = f64::NAN;
    let bad_setup = ikt_agent::fixtures::sample(0, 0.0, 0.0, Some(setup));
    // A rollback's restore whose state is garbage (a forged or damaged part).
    let part = ikt_wire::msg::AgentCheckpoint { robot: RobotId(5), tick: 40, state: vec![1, 255, 255, 255, 7] };
    let bad_restore = ikt_wire::msg::SensorSample {
        epoch: 1,
        restore: Some(Box::new(ikt_wire::msg::Restore::From(part))),
        ..ikt_agent::fixtures::sample(40, 0.0, 0.0, None)
    };
    for (id, sample, field) in [(4u16, bad_setup, "comm_range"), (5, bad_restore, "restore")] {
        let robot = Command::new(IKT)
            .args(["agent", "--run", &run, "--id", &id.to_string(), "--connect", &ep])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut kids = Kids(vec![robot]);
        assert_eq!(rx.recv_timeout(Duration::from_secs(20)), Ok((RobotId(id), true)), "robot {id} joined");
        hub.publish(Key::Sense(RobotId(id)), encode(&sample));
        assert_eq!(
            rx.recv_timeout(Duration::from_secs(20)),
            Ok((RobotId(id), false)),
            "robot {id} withdrew its presence"
        );
        let status = wait_exit(&mut kids.0[0], Duration::from_secs(20), "the robot");
        let mut err = String::new();
        std::io::Read::read_to_string(&mut kids.0[0].stderr.take().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(5), "{err}");
        assert!(err.contains(&format!("bad setup field `{field}`")), "{err}");
    }
    hub.close();
}
