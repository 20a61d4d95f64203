//! Host hubs over real zenoh: hostile bytes at both ends of a hub's link.
//! A world-server with `--hubs`, one `ikt host` for robots 0..=9 and ten
//! robot processes run a trial while this test's own session, connected to
//! the world as any client could, sends what a broken or forged hub would:
//! an up batch that does not decode, one whose hub is not its key's, items
//! for robots another hub speaks for, and down batches that do not decode or
//! name a robot the hub does not serve. Each is counted and dropped: the run
//! completes with the numbers of the same trial on the in-memory bus.

use ikt_net::config::{Endpoints, Role, Security};
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::cells::Cell;
use ikt_wire::codec::encode;
use ikt_wire::hub::{Down, DownChunk, RadioKey, Up, UpChunk};
use ikt_wire::keys::{Key, Keys, RadioKind, RunName};
use ikt_wire::{HubId, RobotId};
use serde_bytes::ByteBuf;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use zenoh::Wait;

mod common;
use common::{ready, scenario, wait_exit, Kids, IKT};

const SETS: [&str; 6] = ["--set", "ticks=1500", "--set", "stop_when_collected=false", "--seed", "5"];

/// The same trial (smoke.toml, `SETS`) on the in-memory bus: the numbers every
/// hub set-up must give. Returns its result folder.
fn mem_run(tmp: &std::path::Path) -> std::path::PathBuf {
    let mem = tmp.join("mem");
    let st = Command::new(IKT)
        .args(["run", scenario("smoke.toml").to_str().unwrap(), "--layout", "tasks", "--transport", "mem", "--quiet"])
        .args(SETS)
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
fn put_when_heard(t: &ZenohTransport, keys: &Keys, key: Key, payload: Vec<u8>) {
    let p = t.session().declare_publisher(keys.key(key)).wait().unwrap();
    let end = Instant::now() + Duration::from_secs(20);
    while !p.matching_status().wait().unwrap().matching() {
        assert!(Instant::now() < end, "nobody subscribes to {key:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
    p.put(payload).wait().unwrap();
}

#[test]
fn forged_and_garbage_hub_batches_are_counted_and_the_run_is_unchanged() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("hubs");
    let run = format!("hubs-{}", std::process::id());
    let sc = scenario("smoke.toml");
    let mut world = Command::new(IKT);
    world.args(["world", sc.to_str().unwrap(), "--run", &run, "--listen", "tcp/127.0.0.1:0", "--progress", "--hubs"]);
    world.args(SETS).arg("--out").arg(&out);
    let mut world = world.stdin(Stdio::null()).stdout(Stdio::piped()).spawn().unwrap();
    let mut lines = BufReader::new(world.stdout.take().unwrap()).lines();
    let mut kids = Kids(vec![world]);
    let ep = ready(lines.next(), "the world");
    let hub_log = tmp.path().join("hub.log");
    let mut hub = Command::new(IKT)
        .args(["host", "--run", &run, "--connect", &ep, "--robots-from", "0", "--robots-to", "9", "--no-robots"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&hub_log).unwrap())
        .spawn()
        .unwrap();
    let hub_out = hub.stdout.take().unwrap();
    kids.0.push(hub);
    let hub_ep = ready(BufReader::new(hub_out).lines().next(), "the hub");
    for i in 0..10 {
        let a = ["agent", "--run", &run, "--id", &i.to_string(), "--connect", &hub_ep];
        kids.0.push(Command::new(IKT).args(a).stdin(Stdio::null()).spawn().unwrap());
    }
    // Once the run is under way (every robot bound to hub 0), the forgeries.
    let end = Instant::now() + Duration::from_secs(60);
    for line in lines.by_ref() {
        let tick = ikt_world::barrier::ProgressLine::parse(&line.unwrap()).map_or(0, |p| p.tick);
        if tick > 200 {
            break;
        }
        assert!(Instant::now() < end, "the run never got going");
    }
    let keys = Keys::new(RunName::new(&run).unwrap());
    let me = ZenohTransport::open(
        keys.clone(),
        Role::Client,
        &Endpoints { listen: vec![], connect: vec![ep.clone()] },
        &Security::Plain,
    )
    .unwrap();
    let junk = ikt_wire::codec::header_then(b"\xff\xff\xff\xff junk");
    let rk = RadioKey::new(RadioKind::Query, Cell { x: 0, y: 0 }, RobotId(3));
    // Up: garbage (1), a chunk naming hub 5 on hub 0's key (1), hub 5 speaking
    // for robot 3, which hub 0 serves: its presence, action and radio (3).
    put_when_heard(&me, &keys, Key::HubUp(HubId(0)), junk.clone());
    put_when_heard(&me, &keys, Key::HubUp(HubId(0)), encode(&UpChunk { hub: HubId(5), items: vec![] }));
    let forged = vec![
        Up::Present(RobotId(3)),
        Up::Act(RobotId(3), ByteBuf::from(vec![1, 2, 3])),
        Up::Radio(rk, ByteBuf::from(vec![4, 5])),
    ];
    put_when_heard(&me, &keys, Key::HubUp(HubId(5)), encode(&UpChunk { hub: HubId(5), items: forged }));
    // Down, to hub 0: garbage (1) and a sample for robot 50, not hub 0's (1).
    put_when_heard(&me, &keys, Key::HubDown(HubId(0)), junk);
    let stray = DownChunk { items: vec![Down::Sense(RobotId(50), ByteBuf::from(vec![9]))] };
    put_when_heard(&me, &keys, Key::HubDown(HubId(0)), encode(&stray));
    // The world's further lines, read so that its writes do not block.
    let rest = std::thread::spawn(move || lines.map_while(Result::ok).any(|l| l == "DONE"));
    let s = wait_exit(&mut kids.0[0], Duration::from_secs(120), "the world");
    assert!(s.success(), "world: {s}");
    assert!(rest.join().unwrap(), "the world said DONE");
    let s = wait_exit(&mut kids.0[1], Duration::from_secs(30), "the hub after the world");
    assert!(s.success(), "hub: {s}");
    me.close();
    let hub_said = std::fs::read_to_string(&hub_log).unwrap();
    assert!(hub_said.contains(", 2 refused"), "the hub counts both down forgeries: {hub_said}");
    let mut got = summary(&out);
    assert_eq!(got["foreign_messages"], 5, "the world counts every forged up batch or item");
    assert_eq!(got["complete"], true);
    // The same trial on the in-memory bus, without any of it.
    let mem = mem_run(tmp.path());
    let mut want = summary(&mem);
    for v in [&mut got, &mut want] {
        v.as_object_mut().unwrap().remove("foreign_messages");
    }
    assert_eq!(ikt_world::metrics::comparable(got), ikt_world::metrics::comparable(want));
    assert_eq!(std::fs::read(out.join("trees.json")).unwrap(), std::fs::read(mem.join("trees.json")).unwrap());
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
    let mem = mem_run(tmp.path());
    assert_eq!(ikt_world::metrics::comparable(summary(&out)), ikt_world::metrics::comparable(summary(&mem)));
    for f in ["timeseries.csv", "trees.json"] {
        assert_eq!(std::fs::read(out.join(f)).unwrap(), std::fs::read(mem.join(f)).unwrap(), "{f}");
    }
}
