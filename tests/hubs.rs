//! Host hubs over real zenoh, attacked as a certificate holder would.
//! A world-server with `--tls --hub-ranges 0-4,5-9`, two `ikt host`s and
//! ten robot processes run a trial while this test's own sessions send what
//! a hostile hub would: hub 5's own certificate claims hub 0's range, speaks
//! for robots 0-4 (presence, actions, radio, `Gone`), binds made-up ids and
//! floods their radio; a valid certificate for a hub the run does not plan
//! (40-59) tries the same; an unauthenticated session cannot even join. Each
//! is refused and counted under the hub that made it: the run completes
//! with the numbers of the same trial on the in-memory bus. The run cannot
//! end before the attacks are in: robot 9 starts only after they are sent.
//! Then faults: a hung robot and a hub that stops reading cost a bounded
//! number of deadlines, not one a tick.

use ikt_launch::certs::{self, CertsArgs};
use ikt_net::config::{Endpoints, Role, Security, Tls};
use ikt_net::tls::{Identity, TlsDir};
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::cells::Cell;
use ikt_wire::codec::encode;
use ikt_wire::hub::{HubRange, RadioKey, Up, UpChunk};
use ikt_wire::keys::{Key, Keys, RadioKind, RunName};
use ikt_wire::{HubId, RobotId};
use serde_bytes::ByteBuf;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use zenoh::Wait;

mod common;
use common::{ready, scenario, wait_exit, Kids, IKT};

const SETS: [&str; 6] = ["--set", "ticks=1500", "--set", "stop_when_collected=false", "--seed", "5"];

/// The same trial (smoke.toml, `SETS`, plus `extra`) on the in-memory bus:
/// the numbers every hub set-up must give. Returns its result folder.
fn mem_run(tmp: &std::path::Path, extra: &[&str]) -> std::path::PathBuf {
    let mem = tmp.join("mem");
    let st = Command::new(IKT)
        .args(["run", scenario("smoke.toml").to_str().unwrap(), "--layout", "tasks", "--transport", "mem", "--quiet"])
        .args(SETS)
        .args(extra)
        .arg("--out")
        .arg(&mem)
        .status()
        .unwrap();
    assert!(st.success());
    mem
}

/// Summary.json of a result folder.
fn summary(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Put `payload` on `key` once zenoh knows someone subscribes (a new
/// session's put before it learns of the subscriber would be dropped).
/// False if nobody is heard of within `limit` (an access rule closed the key).
fn put_when_heard(t: &ZenohTransport, keys: &Keys, key: Key, payload: Vec<u8>, limit: Duration) -> bool {
    let p = t.session().declare_publisher(keys.key(key)).wait().unwrap();
    let end = Instant::now() + limit;
    while !p.matching_status().wait().unwrap().matching() {
        if Instant::now() >= end {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    p.put(payload).wait().unwrap();
    true
}

fn agent(run: &str, i: u16, ep: &str, tls: Option<&std::path::Path>) -> Child {
    let mut c = Command::new(IKT);
    c.args(["agent", "--run", run, "--id", &i.to_string(), "--connect", ep]);
    if let Some(d) = tls {
        c.arg("--tls").arg(d);
    }
    c.stdin(Stdio::null()).spawn().unwrap()
}

fn host(run: &str, ep: &str, range: HubRange, tls: Option<&std::path::Path>) -> (Child, String) {
    let mut c = Command::new(IKT);
    let (from, to) = (range.first().to_string(), range.last().to_string());
    c.args(["host", "--run", run, "--connect", ep, "--robots-from", &from, "--robots-to", &to, "--no-robots"]);
    if let Some(d) = tls {
        c.arg("--tls").arg(d);
    }
    let mut h = c.stdin(Stdio::null()).stdout(Stdio::piped()).spawn().unwrap();
    let out = h.stdout.take().unwrap();
    let ep = ready(BufReader::new(out).lines().next(), "a hub");
    (h, ep)
}

#[test]
fn a_hostile_hub_certificate_is_refused_and_counted_and_the_run_is_unchanged() {
    ikt_net::config::default_zenoh_runtime();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("certs");
    let hubs = HubRange::parse_list("0-4,5-9,40-59").unwrap();
    certs::write(&CertsArgs { dir: dir.clone(), robots: 10, hosts: vec![], hubs }).expect("certificates");
    let out = tmp.path().join("hubs");
    let run = format!("hubs-{}", std::process::id());
    let sc = scenario("smoke.toml");
    let mut world = Command::new(IKT);
    world.args(["world", sc.to_str().unwrap(), "--run", &run, "--listen", "tls/127.0.0.1:0", "--progress"]);
    world.args(["--hub-ranges", "0-4,5-9"]).arg("--tls").arg(&dir);
    world.args(SETS).arg("--out").arg(&out);
    let mut world = world.stdin(Stdio::null()).stdout(Stdio::piped()).spawn().unwrap();
    let lines = BufReader::new(world.stdout.take().unwrap()).lines();
    let mut kids = Kids(vec![world]);
    let mut lines = lines;
    let ep = ready(lines.next(), "the world");
    let mut hub_eps = Vec::new();
    for r in ["0-4", "5-9"] {
        let (h, hep) = host(&run, &ep, r.parse().unwrap(), Some(&dir));
        kids.0.push(h);
        hub_eps.push(hep);
    }
    // Robots 0-8 join; robot 9 waits, so tick 0 cannot come before the attacks.
    for i in 0..9u16 {
        kids.0.push(agent(&run, i, &hub_eps[(i / 5) as usize], Some(&dir)));
    }
    let keys = Keys::new(RunName::new(&run).unwrap());
    let open_as = |who: Identity| {
        let sec = Security::Tls(Tls { dir: TlsDir::new(&dir), me: who, guard: None });
        ZenohTransport::open(keys.clone(), Role::Client, &Endpoints { listen: vec![], connect: vec![ep.clone()] }, &sec)
            .expect("a session with a certificate of the run's CA")
    };
    // Hub 5's own certificate, a second session: every attack on hub 0's robots.
    let hub5 = open_as(Identity::Hub("5-9".parse().unwrap()));
    let rk = |r: u16| RadioKey::new(RadioKind::Query, Cell { x: 0, y: 0 }, RobotId(r));
    let mut attack = vec![Up::Claim("0-4".parse().unwrap()), Up::Claim("5-9".parse().unwrap())];
    attack.extend((0..5).map(|r| Up::Present(RobotId(r))));
    attack.extend((0..5).map(|r| Up::Act(RobotId(r), ByteBuf::from(vec![1, 2, 3]))));
    attack.extend((0..5).map(|r| Up::Radio(rk(r), ByteBuf::from(vec![4, 5]))));
    attack.extend((0..5).map(|r| Up::Gone(RobotId(r))));
    // Made-up ids, bound and flooding.
    attack.extend((10..60).map(|r| Up::Present(RobotId(r))));
    attack.extend((10..60).flat_map(|r| (0..4).map(move |_| Up::Radio(rk(r), ByteBuf::from(vec![6])))));
    let chunk = |items: Vec<Up>| encode(&UpChunk { hub: HubId(5), items });
    let limit = Duration::from_secs(20);
    assert!(put_when_heard(&hub5, &keys, Key::HubUp(HubId(5)), chunk(attack), limit), "hub 5's key is open to it");
    // Garbage, and a chunk that names hub 0 on hub 5's key.
    let junk = ikt_wire::codec::header_then(b"\xff\xff\xff\xff junk");
    assert!(put_when_heard(&hub5, &keys, Key::HubUp(HubId(5)), junk, limit));
    let other = encode(&UpChunk { hub: HubId(0), items: vec![Up::Gone(RobotId(1))] });
    assert!(put_when_heard(&hub5, &keys, Key::HubUp(HubId(5)), other, limit));
    // Hub 5's certificate on hub 0's key: closed by the access rules at the
    // world's ingress (had it passed, robot 1 would be dead: checked below).
    let on_0 = encode(&UpChunk { hub: HubId(0), items: vec![Up::Gone(RobotId(1))] });
    put_when_heard(&hub5, &keys, Key::HubUp(HubId(0)), on_0, Duration::from_secs(2));
    // A valid certificate for a hub the run does not plan: no key is open to
    // it (its claim and its robot's Gone would be counted under hub 40).
    let stranger = open_as(Identity::Hub("40-59".parse().unwrap()));
    let claim = vec![Up::Claim("40-59".parse().unwrap()), Up::Gone(RobotId(2))];
    for h in [40u16, 0] {
        let c = encode(&UpChunk { hub: HubId(h), items: claim.clone() });
        put_when_heard(&stranger, &keys, Key::HubUp(HubId(h)), c, Duration::from_secs(2));
    }
    hub5.close();
    stranger.close();
    kids.0.push(agent(&run, 9, &hub_eps[1], Some(&dir)));
    let rest = std::thread::spawn(move || lines.map_while(Result::ok).any(|l| l == "DONE"));
    let s = wait_exit(&mut kids.0[0], Duration::from_secs(120), "the world");
    assert!(s.success(), "world: {s}");
    assert!(rest.join().unwrap(), "the world said DONE");
    let mut got = summary(&out);
    assert_eq!(got["complete"], true);
    assert_eq!(got["dead_robots"], serde_json::json!([]), "no robot of hub 0 was ended by hub 5");
    let h5 = &got["hubs"]["5"];
    assert_eq!(h5["bad_claims"], 1, "{h5}");
    assert_eq!(h5["foreign_robots"], 20, "presence, action, radio and Gone of robots 0-4: {h5}");
    assert_eq!(h5["unknown_robots"], 250, "50 made-up robots and their 200 radio messages: {h5}");
    assert_eq!(h5["bad_chunks"], 2, "{h5}");
    assert!(got["hubs"].get("0").is_none() && got["hubs"].get("40").is_none(), "{}", got["hubs"]);
    assert_eq!(got["foreign_messages"], 273);
    // The same trial on the in-memory bus, without any of it.
    let mem = mem_run(tmp.path(), &[]);
    let mut want = summary(&mem);
    for v in [&mut got, &mut want] {
        v.as_object_mut().unwrap().remove("foreign_messages");
    }
    assert_eq!(ikt_world::metrics::comparable(got), ikt_world::metrics::comparable(want));
    assert_eq!(std::fs::read(out.join("trees.json")).unwrap(), std::fs::read(mem.join("trees.json")).unwrap());
    // Every column of the time series but the count of the refused traffic itself.
    let without_foreign = |d: &std::path::Path| {
        let text = std::fs::read_to_string(d.join("timeseries.csv")).unwrap();
        let rows: Vec<Vec<String>> = text.lines().map(|l| l.split(',').map(String::from).collect()).collect();
        let col = rows[0].iter().position(|h| h == "foreign_messages").expect("a foreign_messages column");
        rows.into_iter()
            .map(|mut r| {
                r.remove(col);
                r
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(without_foreign(&out), without_foreign(&mem));
}

/// Stop (SIGSTOP) `pid` once the world's progress passes `tick`; returns the
/// world's remaining lines' reader thread (DONE seen).
fn stop_at(
    lines: std::io::Lines<BufReader<std::process::ChildStdout>>,
    tick: u64,
    pid: u32,
) -> std::thread::JoinHandle<bool> {
    let mut lines = lines;
    let end = Instant::now() + Duration::from_secs(60);
    for line in lines.by_ref() {
        let t = ikt_world::barrier::ProgressLine::parse(&line.unwrap()).map_or(0, |p| p.tick);
        if t >= tick {
            break;
        }
        assert!(Instant::now() < end, "the run never reached tick {tick}");
    }
    // SAFETY: a plain syscall on a child of this test.
    assert_eq!(unsafe { libc::kill(pid as i32, libc::SIGSTOP) }, 0);
    std::thread::spawn(move || lines.map_while(Result::ok).any(|l| l == "DONE"))
}

/// Hung, not dead: a robot process stopped at tick 300 keeps its token, and
/// a hub process stopped at tick 300 keeps its link. Before, each cost a
/// deadline every tick until a lease ran out (a minute); now `timing.strikes`
/// (3) deadlines in all: the stopped robots are recorded dead and the rest
/// of the run goes at its pace.
#[test]
fn a_hung_robot_or_a_hub_that_stops_reading_costs_at_most_strikes_deadlines() {
    let tmp = tempfile::tempdir().unwrap();
    let deadline = Duration::from_millis(1000);
    let sets = ["--set", "timing.deadline_ms=1000"];
    for hubbed in [false, true] {
        let run = format!("hung-{}-{hubbed}", std::process::id());
        let out = tmp.path().join(format!("hung-{hubbed}"));
        let mut world = Command::new(IKT);
        world.args(["world", scenario("smoke.toml").to_str().unwrap(), "--run", &run, "--listen", "tcp/127.0.0.1:0"]);
        world.arg("--progress").args(SETS).args(sets).arg("--out").arg(&out);
        if hubbed {
            world.args(["--hub-ranges", "0-4,5-9"]);
        }
        let mut world = world.stdin(Stdio::null()).stdout(Stdio::piped()).spawn().unwrap();
        let mut lines = BufReader::new(world.stdout.take().unwrap()).lines();
        let mut kids = Kids(vec![world]);
        let ep = ready(lines.next(), "the world");
        let mut eps = [ep.clone(), ep.clone()];
        if hubbed {
            for (k, r) in ["0-4", "5-9"].iter().enumerate() {
                let (h, hep) = host(&run, &ep, r.parse().unwrap(), None);
                kids.0.push(h);
                eps[k] = hep;
            }
        }
        for i in 0..10u16 {
            kids.0.push(agent(&run, i, &eps[(i / 5) as usize], None));
        }
        let t0 = Instant::now();
        // Direct: robot 3's process. With hubs: hub 5's process (robots 5-9 behind it).
        let victim = if hubbed { kids.0[2].id() } else { kids.0[1 + 3].id() };
        let rest = stop_at(lines, 300, victim);
        let s = wait_exit(&mut kids.0[0], Duration::from_secs(90), "the world");
        let took = t0.elapsed();
        // SAFETY: as above; the stopped child is let go to be killed.
        unsafe { libc::kill(victim as i32, libc::SIGCONT) };
        assert!(s.success(), "world: {s}");
        assert!(rest.join().unwrap(), "the world said DONE");
        let got = summary(&out);
        let dead: Vec<u64> = if hubbed { (5..10).collect() } else { vec![3] };
        assert_eq!(got["dead_robots"], serde_json::json!(dead), "hubbed {hubbed}");
        assert_eq!(got["struck_out"], dead.len(), "hubbed {hubbed}: {got}");
        // Undisturbed, this trial takes a few seconds; allow 4 deadlines and 10 s on top.
        let wall = Duration::from_secs_f64(got["wall_seconds"].as_f64().unwrap());
        assert!(wall < 4 * deadline + Duration::from_secs(20), "hubbed {hubbed}: {wall:?} ({took:?} in all)");
        assert!(got["deadline_misses"].as_u64().unwrap() <= 3 * dead.len() as u64, "{}", got["deadline_misses"]);
    }
}

/// A zenoh router of the user's between the world and the hubs (`ikt router`,
/// our stand-in for zenohd): the world and both hubs connect to it as
/// clients, each hub starts its own robots; the numbers are the in-memory
/// run's.
#[test]
fn hubs_and_the_world_behind_a_zenoh_router_give_the_same_numbers() {
    let tmp = tempfile::tempdir().unwrap();
    let run = format!("hubs-routed-{}", std::process::id());
    let sc = scenario("smoke.toml");
    let mut router = Command::new(IKT)
        .args(["router", "--listen", "tcp/127.0.0.1:0"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let rout = router.stdout.take().unwrap();
    let mut kids = Kids(vec![router]);
    let rep = ready(BufReader::new(rout).lines().next(), "the router");
    let out = tmp.path().join("routed");
    let mut w = Command::new(IKT);
    w.args(["world", sc.to_str().unwrap(), "--run", &run, "--connect", &rep, "--hubs"])
        .args(SETS)
        .arg("--out")
        .arg(&out);
    kids.0.push(w.stdin(Stdio::null()).stdout(Stdio::null()).spawn().unwrap());
    for (from, to) in [("0", "4"), ("5", "9")] {
        let h = ["host", "--run", &run, "--connect", &rep, "--robots-from", from, "--robots-to", to];
        kids.0.push(Command::new(IKT).args(h).stdin(Stdio::null()).stdout(Stdio::null()).spawn().unwrap());
    }
    let s = wait_exit(&mut kids.0[1], Duration::from_secs(120), "the world behind the router");
    assert!(s.success(), "world: {s}");
    for i in [2, 3] {
        let s = wait_exit(&mut kids.0[i], Duration::from_secs(30), "a hub after the world");
        assert!(s.success(), "hub: {s}");
    }
    let mem = mem_run(tmp.path(), &[]);
    assert_eq!(ikt_world::metrics::comparable(summary(&out)), ikt_world::metrics::comparable(summary(&mem)));
    for f in ["timeseries.csv", "trees.json"] {
        assert_eq!(std::fs::read(out.join(f)).unwrap(), std::fs::read(mem.join(f)).unwrap(), "{f}");
    }
}
