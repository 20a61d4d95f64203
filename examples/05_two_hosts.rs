//! 05: two hosts. The world listens on two endpoints (127.0.0.1 and
//! 127.0.0.2 stand in for two network interfaces); robots 0-4 connect to one,
//! robots 5-9 to the other, each on its own zenoh session. On real machines
//! the same is `world-server --listen tcp/A:7447` and
//! `ikt run --connect tcp/A:7447 --robots-from I --robots-to J` per host.
//! The numbers equal the in-memory run of the same seed.
//!
//! cargo run --release -p ikt-examples --example 05_two_hosts

use ikt_agent::runner;
use ikt_examples::scenario;
use ikt_net::config::{Endpoints, Role, Security};
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::keys::{Keys, RunName};
use ikt_wire::RobotId;
use ikt_world::server::{self, ServerOptions};
use std::sync::Arc;
use std::time::Duration;

fn free(host: &str) -> String {
    let l = std::net::TcpListener::bind((host, 0)).expect("a free port");
    format!("tcp/{host}:{}", l.local_addr().expect("address").port())
}

fn main() {
    let sc = scenario("smoke.toml", &["ticks=2000", "modality=EBU"]);
    let keys = Keys::new(RunName::new("example-05").expect("a run name"));
    let (a, b) = (free("127.0.0.1"), free("127.0.0.2"));
    let open = |role, listen: Vec<String>, connect: Vec<String>| {
        Arc::new(
            ZenohTransport::open(keys.clone(), role, &Endpoints { listen, connect }, &Security::Plain)
                .expect("a zenoh session"),
        )
    };
    let world_t = open(Role::Router, vec![a.clone(), b.clone()], vec![]);
    let opts = ServerOptions {
        run: "example-05".into(),
        handshake_timeout: Duration::from_secs(60),
        record: None,
        pool: Default::default(),
        ..Default::default()
    };
    let world = server::start(world_t.clone(), sc.clone(), opts, true).expect("the world");
    println!("world listening on {a} and {b}");
    let mut robots = vec![];
    for i in 0..sc.robots.total() as u16 {
        let ep = if i < 5 { &a } else { &b };
        let t = open(Role::Client, vec![], vec![ep.clone()]);
        robots.push((runner::start(t.clone(), RobotId(i), true).expect("a robot"), t));
    }
    println!("robots 0-4 on {a}, robots 5-9 on {b}");
    let r = world.wait(Duration::from_secs(120)).expect("the run ended in time").expect("a result");
    for (h, t) in &robots {
        h.wait(Duration::from_secs(5));
        t.close();
    }
    world_t.close();
    let mem = ikt_launch::inproc::run_mem(sc, "example-05-mem", |_| {}).expect("the in-memory run");
    let json = |s| ikt_world::metrics::comparable(serde_json::to_value(s).expect("json"));
    println!(
        "ticks {} · collected {} · queries {} · updates {}",
        r.summary.ticks_run, r.summary.collected.total, r.summary.counters.queries, r.summary.counters.updates_total
    );
    let same = json(&r.summary) == json(&mem.summary);
    println!("same numbers as the in-memory run: {}", if same { "yes" } else { "NO" });
    assert!(same);
}
