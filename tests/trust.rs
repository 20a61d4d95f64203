//! A secured run (`--tls`) on loopback, through the real transport: who may
//! join, who may speak for whom, and that security changes no number.

use ikt_launch::certs::{self, CertsArgs};
use ikt_net::config::{loopback_any, zenoh_config, Endpoints, Role, Security, Tls};
use ikt_net::tls::{Guard, Identity, TlsDir};
use ikt_net::transport::Transport;
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::cells::Cell;
use ikt_wire::keys::{Key, Keys, Pattern, Presence, RadioKind, RunName};
use ikt_wire::RobotId;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::Wait;

mod common;
use common::{ready, scenario, wait_exit, Kids, IKT};

fn smoke() -> PathBuf {
    scenario("smoke.toml")
}

fn write_certs(dir: &Path, robots: u16) -> TlsDir {
    certs::write(&CertsArgs {
        dir: dir.to_path_buf(),
        robots,
        hosts: vec![],
        hubs: ikt_wire::hub::HubRange::parse_list("0-4,5-9").unwrap(),
    })
    .expect("certificates");
    TlsDir::new(dir)
}

fn tls(dir: &TlsDir, me: Identity, guard: Option<Guard>) -> Security {
    Security::Tls(Tls { dir: dir.clone(), me, guard })
}

/// Try to open a client session; give up after 3 s.
fn try_join(mut cfg: zenoh::Config) -> Result<zenoh::Session, String> {
    cfg.insert_json5("connect/timeout_ms", "3000").unwrap();
    zenoh::open(cfg).wait().map_err(|e| e.to_string())
}

#[test]
fn only_a_certificate_of_the_run_ca_joins() {
    // This process opens TLS sessions too: the one-thread runtime (see config::ZENOH_RUNTIME).
    ikt_net::config::default_zenoh_runtime();
    let tmp = tempfile::tempdir().unwrap();
    let dir = write_certs(&tmp.path().join("certs"), 4);
    let keys = Keys::new(RunName::new("trust-join").unwrap());
    let guard = Guard { keys: keys.clone(), robots: 4, hubs: vec![] };
    let plain = Security::Plain;
    let hub_sec = tls(&dir, Identity::World, Some(guard));
    let hub = ZenohTransport::open(
        keys.clone(),
        Role::Router,
        &Endpoints { listen: vec![loopback_any(&hub_sec)], connect: vec![] },
        &hub_sec,
    )
    .expect("TLS hub");
    let ep = hub.endpoint().expect("the hub listens");
    let at = |sec: &Security, ep: &str| {
        zenoh_config(Role::Client, &Endpoints { listen: vec![], connect: vec![ep.to_string()] }, sec).unwrap()
    };

    // Plain TCP to the TLS port: no session.
    let tcp = ep.replacen("tls/", "tcp/", 1);
    assert!(try_join(at(&plain, &tcp)).is_err(), "a plain client joined a TLS hub");

    // TLS, trusting the hub, but showing no certificate (a client that does
    // not do mutual TLS at all): the hub refuses it.
    let mut none = at(&tls(&dir, Identity::Robot(RobotId(3)), None), &ep);
    none.insert_json5("transport/link/tls/enable_mtls", "false").unwrap();
    none.insert_json5("transport/link/tls/connect_certificate", "null").unwrap();
    none.insert_json5("transport/link/tls/connect_private_key", "null").unwrap();
    assert!(try_join(none).is_err(), "a client without a certificate joined");

    // A certificate of another CA, presented by a client that trusts the hub's CA.
    let other = write_certs(&tmp.path().join("other"), 4);
    std::fs::copy(dir.ca(), other.ca()).unwrap();
    assert!(
        try_join(at(&tls(&other, Identity::Robot(RobotId(3)), None), &ep)).is_err(),
        "a certificate of a foreign CA joined"
    );

    // A hub whose certificate the client's CA did not sign: the client refuses it.
    let stranger = write_certs(&tmp.path().join("stranger"), 4);
    let mut s = at(&tls(&dir, Identity::Robot(RobotId(3)), None), &ep);
    s.insert_json5("transport/link/tls/root_ca_certificate", &format!("{:?}", stranger.ca().display().to_string()))
        .unwrap();
    assert!(try_join(s).is_err(), "a client trusted a hub of a foreign CA");

    // A robot's own certificate joins (the control: the hub is up and reachable).
    let s = try_join(at(&tls(&dir, Identity::Robot(RobotId(3)), None), &ep)).expect("robot 3 joins");
    let _ = s.close().wait();
    hub.close();
}

/// Robot 3's certificate, held by an attacker: puts garbage on robot 4's
/// action and radio keys and listens to robot 4's samples while a run goes.
struct Attacker {
    stop: Arc<AtomicBool>,
    sent: Arc<AtomicU64>,
    overheard: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
    _sub: zenoh::pubsub::Subscriber<()>,
    session: zenoh::Session,
}

impl Attacker {
    fn start(keys: &Keys, ep: &str, sec: &Security) -> Attacker {
        let cfg =
            zenoh_config(Role::Client, &Endpoints { listen: vec![], connect: vec![ep.to_string()] }, sec).unwrap();
        let session = zenoh::open(cfg).wait().expect("robot 3's certificate is valid");
        let overheard = Arc::new(AtomicU64::new(0));
        let o = overheard.clone();
        let sub = session
            .declare_subscriber(keys.key(Key::Sense(RobotId(4))))
            .callback(move |_| {
                o.fetch_add(1, Ordering::Relaxed);
            })
            .wait()
            .unwrap();
        // In place before the robots start: once the hub answers a query
        // for the world's token, it has taken the subscription declared
        // before it on this link (one ordered link), so nothing is missed.
        let end = Instant::now() + Duration::from_secs(30);
        loop {
            let replies = session.liveliness().get(keys.presence(Presence::World)).wait().expect("liveliness get");
            if replies.recv_timeout(Duration::from_secs(5)).is_ok_and(|r| r.is_some()) {
                break;
            }
            assert!(Instant::now() < end, "the attacker never reached the world");
        }
        let stop = Arc::new(AtomicBool::new(false));
        let sent = Arc::new(AtomicU64::new(0));
        let (s2, st, n) = (session.clone(), stop.clone(), sent.clone());
        let targets: Vec<String> = [
            Key::Act(RobotId(4)),
            Key::Radio { kind: RadioKind::Query, cell: Cell { x: 0, y: 0 }, sender: RobotId(4) },
            Key::Radio { kind: RadioKind::Response, cell: Cell { x: 1, y: 1 }, sender: RobotId(4) },
        ]
        .iter()
        .map(|k| keys.key(*k))
        .collect();
        let thread = std::thread::spawn(move || {
            let mut x = 0x9e37_79b9_7f4a_7c15u64;
            let end = Instant::now() + Duration::from_secs(120);
            while !st.load(Ordering::Relaxed) && Instant::now() < end {
                for t in &targets {
                    let garbage: Vec<u8> = (0..24)
                        .map(|_| {
                            x ^= x << 13;
                            x ^= x >> 7;
                            x ^= x << 17;
                            x as u8
                        })
                        .collect();
                    if s2.put(t, garbage).wait().is_ok() {
                        n.fetch_add(1, Ordering::Relaxed);
                    }
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        });
        Attacker { stop, sent, overheard, thread: Some(thread), _sub: sub, session }
    }

    fn finish(mut self) -> (u64, u64) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = self.session.close().wait();
        (self.sent.load(Ordering::Relaxed), self.overheard.load(Ordering::Relaxed))
    }
}

const TICKS: &str = "ticks=1500";

/// One attacked run: the world (its own process), the attacker, then the ten
/// robots as processes. Returns the summary and the world's log.
fn attacked_run(tmp: &Path, name: &str, certs: Option<&TlsDir>) -> (serde_json::Value, String, (u64, u64)) {
    let run = format!("{name}-{}", std::process::id());
    let keys = Keys::new(RunName::new(&run).unwrap());
    let world_sec = match certs {
        Some(d) => tls(d, Identity::World, Some(Guard { keys: keys.clone(), robots: 10, hubs: vec![] })),
        None => Security::Plain,
    };
    let out = tmp.join(name);
    let log = tmp.join(format!("{name}.log"));
    let mut w = Command::new(IKT);
    w.arg("world").arg(smoke()).args([
        "--run",
        &run,
        "--listen",
        &loopback_any(&world_sec),
        "--seed",
        "5",
        "--set",
        TICKS,
        "--out",
    ]);
    w.arg(&out).env("RUST_LOG", "warn,zenoh::net::routing::interceptor::access_control=trace");
    if let Some(d) = certs {
        w.arg("--tls").arg(d.path());
    }
    let mut world =
        w.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(std::fs::File::create(&log).unwrap()).spawn().unwrap();
    let stdout = world.stdout.take().unwrap();
    let mut kids = Kids(vec![world]);
    let mut lines = BufReader::new(stdout).lines();
    let ep = ready(lines.next(), "the world");
    let attacker_sec = match certs {
        Some(d) => tls(d, Identity::Robot(RobotId(3)), None),
        None => Security::Plain,
    };
    let attacker = Attacker::start(&keys, &ep, &attacker_sec);
    let mut r = Command::new(IKT);
    r.arg("run").arg(smoke()).args(["--connect", &ep, "--run", &run, "--seed", "5", "--set", TICKS, "--quiet"]);
    if let Some(d) = certs {
        r.arg("--tls").arg(d.path());
    }
    kids.0.push(r.stdin(Stdio::null()).stdout(Stdio::null()).spawn().unwrap());
    let s = wait_exit(&mut kids.0[0], Duration::from_secs(120), "the world of the attacked run");
    assert!(s.success(), "world: {s}\n{}", std::fs::read_to_string(&log).unwrap_or_default());
    let counts = attacker.finish();
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    (s, std::fs::read_to_string(&log).unwrap_or_default(), counts)
}

#[test]
fn robot_3s_certificate_cannot_speak_or_listen_for_robot_4() {
    // This process opens TLS sessions too: the one-thread runtime (see config::ZENOH_RUNTIME).
    ikt_net::config::default_zenoh_runtime();
    let tmp = tempfile::tempdir().unwrap();
    let clean = tmp.path().join("clean");
    let o = Command::new(IKT)
        .arg("run")
        .arg(smoke())
        .args(["--layout", "tasks", "--transport", "mem", "--seed", "5", "--set", TICKS, "--quiet", "--out"])
        .arg(&clean)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let clean: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(clean.join("summary.json")).unwrap()).unwrap();

    // The same attack on a plain hub reaches the world: it counts what it drops.
    let (plain, _, (sent, heard)) = attacked_run(tmp.path(), "plain", None);
    assert!(sent > 100, "the attacker sent {sent}");
    assert!(heard > 0, "on a plain hub anyone hears robot 4's samples");
    let dropped = plain["decode_errors"].as_u64().unwrap() + plain["radio"]["rejected"].as_u64().unwrap();
    assert!(dropped > 0, "on a plain hub the forged messages reach the world: {plain}");

    // On a TLS hub the access control drops them before the world sees them.
    let certs = write_certs(&tmp.path().join("certs"), 10);
    let (secure, log, (sent, heard)) = attacked_run(tmp.path(), "secure", Some(&certs));
    assert!(sent > 100, "the attacker sent {sent}");
    assert_eq!(heard, 0, "robot 3's certificate overheard robot 4's samples");
    assert_eq!(secure["decode_errors"], 0, "{secure}");
    assert_eq!(secure["radio"]["rejected"], 0, "{secure}");
    assert_eq!(
        ikt_world::metrics::comparable(secure.clone()),
        ikt_world::metrics::comparable(clean),
        "an attacked secure run has the numbers of a clean one"
    );
    let act4 = "/world/act/4";
    let denied = log.lines().filter(|l| l.contains("unauthorized") && l.contains(act4)).count();
    assert!(denied > 0, "zenoh's access control logs the denial of robot 4's action:\n{}", &log[..log.len().min(4000)]);
    assert!(log.lines().any(|l| l.contains("unauthorized") && l.contains("/radio/0/0/query/4")));
}

#[test]
fn ikt_run_with_tls_gives_the_numbers_of_a_plain_run() {
    // This process opens TLS sessions too: the one-thread runtime (see config::ZENOH_RUNTIME).
    ikt_net::config::default_zenoh_runtime();
    let tmp = tempfile::tempdir().unwrap();
    let certs = write_certs(&tmp.path().join("certs"), 10);
    let run = |name: &str, tls: Option<&Path>, extra: &[&str]| {
        let out = tmp.path().join(name);
        let mut c = Command::new(IKT);
        c.arg("run").arg(smoke()).args(["--seed", "9", "--set", "modality=EBU", "--set", "ticks=2000", "--out"]);
        c.arg(&out).args(extra);
        if let Some(d) = tls {
            c.arg("--tls").arg(d);
        }
        let o = c.stdin(Stdio::null()).output().unwrap();
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        ikt_world::metrics::comparable(s)
    };
    let plain = run("plain", None, &[]);
    let secure = run("secure", Some(certs.path()), &[]);
    assert_eq!(plain, secure);
    // Through two host hubs (hub certificates 0 and 5): the world's rules let
    // each hub send its own batches, each hub's rules its own robots' keys.
    let hubs = run("secure-hubs", Some(certs.path()), &["--hosts", "2"]);
    assert_eq!(plain, hubs);
    assert!(plain["queries"].as_u64().unwrap() > 0);

    // A missing certificate is named before anything starts.
    std::fs::remove_file(certs.key(Identity::Robot(RobotId(7)))).unwrap();
    let o = Command::new(IKT)
        .arg("run")
        .arg(smoke())
        .arg("--tls")
        .arg(certs.path())
        .args(["--out", tmp.path().join("x").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("robot-7.key is missing"), "{e}");
}

/// The access rules through `ikt router --tls` (a routed run's hub) and for
/// the observer identity: robot 3's certificate cannot put on robot 4's
/// action key, robot 4's can; the observer hears telemetry but cannot put
/// an action or a sample. Each denial is checked by its absence at a world
/// subscriber, next to a control message that does arrive.
#[test]
fn the_router_enforces_the_rules_for_robots_and_the_observer() {
    ikt_net::config::default_zenoh_runtime();
    let tmp = tempfile::tempdir().unwrap();
    let dir = write_certs(&tmp.path().join("certs"), 6);
    let run = format!("trust-router-{}", std::process::id());
    let keys = Keys::new(RunName::new(&run).unwrap());
    let router = Command::new(IKT)
        .args([
            "router",
            "--listen",
            &loopback_any(&tls(&dir, Identity::Router, None)),
            "--run",
            &run,
            "--robots",
            "6",
            "--tls",
        ])
        .arg(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut kids = Kids(vec![router]);
    let stdout = kids.0[0].stdout.take().unwrap();
    let ep = ready(BufReader::new(stdout).lines().next(), "the router");
    let client = |who: Identity| {
        let cfg =
            zenoh_config(Role::Client, &Endpoints { listen: vec![], connect: vec![ep.clone()] }, &tls(&dir, who, None))
                .unwrap();
        try_join(cfg).unwrap_or_else(|e| panic!("{who:?} joins: {e}"))
    };
    let world = client(Identity::World);
    let (robot3, robot4, observer) =
        (client(Identity::Robot(RobotId(3))), client(Identity::Robot(RobotId(4))), client(Identity::Observer));
    // What the world hears on robot 4's action key, and what the observer hears.
    let got_act = Arc::new(std::sync::Mutex::new(Vec::<Vec<u8>>::new()));
    let g = got_act.clone();
    let _w = world
        .declare_subscriber(keys.key(Key::Act(RobotId(4))))
        .callback(move |s| g.lock().unwrap().push(s.payload().to_bytes().to_vec()))
        .wait()
        .unwrap();
    // Robot 3's own action key: its control, put after each forgery on the
    // same link, so once a control is in, the forgery before it would be too.
    let own3 = Arc::new(AtomicU64::new(0));
    let o3 = own3.clone();
    let _w3 = world
        .declare_subscriber(keys.key(Key::Act(RobotId(3))))
        .callback(move |_| {
            o3.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .unwrap();
    let got_sense = Arc::new(AtomicU64::new(0));
    let gs = got_sense.clone();
    let _ws = world
        .declare_subscriber(keys.key(Key::Sense(RobotId(4))))
        .callback(move |_| {
            gs.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .unwrap();
    let got_tel = Arc::new(AtomicU64::new(0));
    let gt = got_tel.clone();
    let _o = observer
        .declare_subscriber(keys.key(Key::Telemetry))
        .callback(move |_| {
            gt.fetch_add(1, Ordering::Relaxed);
        })
        .wait()
        .unwrap();
    // Declarations travel through the router: repeat until the controls arrive (bounded).
    let end = Instant::now() + Duration::from_secs(20);
    loop {
        robot3.put(keys.key(Key::Act(RobotId(4))), b"forged by 3".to_vec()).wait().unwrap();
        robot3.put(keys.key(Key::Act(RobotId(3))), b"robot 3's own".to_vec()).wait().unwrap();
        observer.put(keys.key(Key::Act(RobotId(4))), b"forged by the observer".to_vec()).wait().unwrap();
        observer.put(keys.key(Key::Sense(RobotId(4))), b"a sample from the observer".to_vec()).wait().unwrap();
        robot4.put(keys.key(Key::Act(RobotId(4))), b"robot 4".to_vec()).wait().unwrap();
        world.put(keys.key(Key::Telemetry), b"{}".to_vec()).wait().unwrap();
        let acts = got_act.lock().unwrap().len();
        if acts >= 3 && got_tel.load(Ordering::Relaxed) >= 3 && own3.load(Ordering::Relaxed) >= 3 {
            break;
        }
        assert!(
            Instant::now() < end,
            "the controls did not arrive: {acts} actions, {} frames",
            got_tel.load(Ordering::Relaxed)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // Robot 3's forgeries: each came before a control that arrived. The
    // observer may put nothing at all, so it has no control of its own on
    // its link: for its forgeries, a moment for anything in flight.
    std::thread::sleep(Duration::from_millis(300));
    let acts = got_act.lock().unwrap().clone();
    assert!(acts.iter().all(|a| a == b"robot 4"), "a forged action reached the world through the router");
    assert_eq!(got_sense.load(Ordering::Relaxed), 0, "the observer published a sample");
    for s in [world, robot3, robot4, observer] {
        let _ = s.close().wait();
    }
}

/// The world's rules for host hubs: hub 5's certificate may send only hub
/// 5's batches and hear only its own; hub 0's keys are closed to it. Each
/// denial is checked by its absence next to a control message that arrives
/// after it on the same link.
#[test]
fn hub_5s_certificate_cannot_send_or_hear_hub_0s_batches() {
    ikt_net::config::default_zenoh_runtime();
    let tmp = tempfile::tempdir().unwrap();
    let dir = write_certs(&tmp.path().join("certs"), 10);
    let keys = Keys::new(RunName::new("trust-hubs").unwrap());
    let sec = tls(
        &dir,
        Identity::World,
        Some(Guard { keys: keys.clone(), robots: 10, hubs: ikt_wire::hub::HubRange::parse_list("0-4,5-9").unwrap() }),
    );
    let world = ZenohTransport::open(
        keys.clone(),
        Role::Router,
        &Endpoints { listen: vec![loopback_any(&sec)], connect: vec![] },
        &sec,
    )
    .expect("TLS world");
    let ep = world.endpoint().unwrap();
    let ups: Arc<std::sync::Mutex<Vec<Key>>> = Arc::default();
    let u = ups.clone();
    let _ups = world.subscribe(Pattern::AllHubUp, Box::new(move |k, _| u.lock().unwrap().push(k))).unwrap();
    let hub_sec = tls(&dir, Identity::Hub("5-9".parse().unwrap()), None);
    let hub = ZenohTransport::open(
        keys.clone(),
        Role::Client,
        &Endpoints { listen: vec![], connect: vec![ep.clone()] },
        &hub_sec,
    )
    .expect("hub 5's certificate joins");
    let downs: Arc<std::sync::Mutex<Vec<Key>>> = Arc::default();
    let mut subs = Vec::new();
    for h in [0u16, 5] {
        let d = downs.clone();
        let p = Pattern::Exact(Key::HubDown(ikt_wire::HubId(h)));
        subs.push(hub.subscribe(p, Box::new(move |k, _| d.lock().unwrap().push(k))).unwrap());
    }
    let (up0, up5) = (Key::HubUp(ikt_wire::HubId(0)), Key::HubUp(ikt_wire::HubId(5)));
    let (down0, down5) = (Key::HubDown(ikt_wire::HubId(0)), Key::HubDown(ikt_wire::HubId(5)));
    let end = Instant::now() + Duration::from_secs(20);
    // Up: hub 0's key, then hub 5's, until hub 5's arrives.
    while !ups.lock().unwrap().contains(&up5) {
        assert!(Instant::now() < end, "hub 5's own batch never arrived");
        hub.publish(up0, b"forged".to_vec());
        hub.publish(up5, b"mine".to_vec());
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(!ups.lock().unwrap().contains(&up0), "hub 5 sent on hub 0's key");
    // Down: the world sends hub 0's batch, then hub 5's, until hub 5 hears its own.
    while !downs.lock().unwrap().contains(&down5) {
        assert!(Instant::now() < end, "hub 5 never heard its own batch");
        world.publish(down0, b"not yours".to_vec());
        world.publish(down5, b"yours".to_vec());
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(!downs.lock().unwrap().contains(&down0), "hub 5 heard hub 0's batch");
    drop(subs);
    hub.close();
    world.close();
}

/// A server is checked for who it is, not only for its CA: a hub's key
/// (hub 5-9) serving on 127.0.0.1, where the world could be, is refused by
/// robot 3 (not its robot) and by another hub, and taken only by a robot it
/// serves (robot 7), which it can harm anyway.
#[test]
fn a_hub_key_cannot_pose_as_the_world() {
    ikt_net::config::default_zenoh_runtime();
    let tmp = tempfile::tempdir().unwrap();
    let dir = write_certs(&tmp.path().join("certs"), 10);
    let keys = Keys::new(RunName::new("trust-pose").unwrap());
    let guard = Guard { keys: keys.clone(), robots: 10, hubs: vec![] };
    let fake = tls(&dir, Identity::Hub("5-9".parse().unwrap()), Some(guard));
    let impostor = ZenohTransport::open(
        keys.clone(),
        Role::Router,
        &Endpoints { listen: vec![loopback_any(&fake)], connect: vec![] },
        &fake,
    )
    .expect("hub 5-9's key serves");
    let ep = impostor.endpoint().unwrap();
    let join = |who: Identity| {
        ZenohTransport::open(
            keys.clone(),
            Role::Client,
            &Endpoints { listen: vec![], connect: vec![ep.clone()] },
            &tls(&dir, who, None),
        )
    };
    match join(Identity::Robot(RobotId(3))) {
        Ok(_) => panic!("robot 3 took hub 5-9 for its server"),
        Err(e) => assert!(e.to_string().contains("ikt-hub-5-9, which ikt-robot-3 does not connect to"), "{e}"),
    }
    assert!(join(Identity::Hub("0-4".parse().unwrap())).is_err(), "a hub connects to the world or a router only");
    let seven = join(Identity::Robot(RobotId(7))).expect("robot 7 is hub 5-9's own");
    seven.close();
    impostor.close();
}
