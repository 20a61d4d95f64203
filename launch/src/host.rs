//! `ikt host`: the hub of one machine. Its robots connect to it as clients
//! (the robot binary and its keys unchanged); it relays their traffic to the
//! world in one batch per tick and republishes the world's batch to them
//! (`ikt_net::relay`). One per machine; `ikt run --hosts K` starts K on this one.

use ikt_net::config::{loopback_any, Endpoints, Role, Security};
use ikt_net::relay::{self, RelayOptions};
use ikt_net::tls::Identity;
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::keys::{Keys, RunName};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug, Clone)]
/// `ikt host`: one machine's hub.
pub struct HostArgs {
    /// The world-server's endpoint (or a zenoh router's the world is behind)
    #[arg(long)]
    pub connect: String,
    /// Run name (key prefix ikt/RUN/), the world's
    #[arg(long)]
    pub run: String,
    /// The first robot id served here (also the hub's id)
    #[arg(long)]
    pub robots_from: u16,
    /// The last robot id served here
    #[arg(long)]
    pub robots_to: u16,
    /// Where this machine's robots connect (default: a free port on 127.0.0.1;
    /// give the machine's address, e.g. tcp/0.0.0.0:7448, for robots elsewhere)
    #[arg(long)]
    pub listen: Option<String>,
    /// Send a partial batch after this many milliseconds (a robot that hangs
    /// must not hold the others back for the world's whole deadline)
    #[arg(long, default_value_t = 250)]
    pub flush_ms: u64,
    /// Certificate folder (`ikt certs`): tls/ links both ways, this hub's
    /// certificate towards the world, per-robot access control for its robots
    #[arg(long)]
    pub tls: Option<PathBuf>,
    /// Start no robot processes here (they are started by someone else, e.g.
    /// `ikt run --hosts K`, or by `ikt run --connect` pointed at this hub)
    #[arg(long)]
    pub no_robots: bool,
    /// A robot of this host whose process dies may come back this many
    /// times (started again here, unless --no-robots; the world, given the
    /// same --respawn, rolls the run back for it)
    #[arg(long, default_value_t = 0)]
    pub respawn: u32,
}

/// Exit codes: 0 the run ended, 2 bad input or transport error.
pub fn main(a: &HostArgs) -> i32 {
    match run(a) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("ikt host: {e}");
            2
        }
    }
}

fn run(a: &HostArgs) -> Result<(), String> {
    if a.robots_from > a.robots_to {
        return Err(format!("--robots-from {} is after --robots-to {}", a.robots_from, a.robots_to));
    }
    let keys = Keys::new(RunName::new(&a.run)?);
    let range = a.robots_from..=a.robots_to;
    let clients = range.len();
    let hub = ikt_wire::hub::HubRange::new(a.robots_from, a.robots_to)?;
    let guard = ikt_net::tls::Guard { keys: keys.clone(), robots: a.robots_to.saturating_add(1), hubs: vec![] };
    let local_sec = Security::from_option(a.tls.as_deref(), Identity::Hub(hub), Some(guard));
    let up_sec = Security::from_option(a.tls.as_deref(), Identity::Hub(hub), None);
    let listen = a.listen.clone().unwrap_or_else(|| loopback_any(&local_sec));
    let local = Arc::new(
        ZenohTransport::open_serving(
            keys.clone(),
            Role::Router,
            &Endpoints { listen: vec![listen], connect: vec![] },
            &local_sec,
            clients,
        )
        .map_err(|e| format!("this machine's router: {e}"))?,
    );
    let up = Arc::new(
        ZenohTransport::open(
            keys,
            Role::Client,
            &Endpoints { listen: vec![], connect: vec![a.connect.clone()] },
            &up_sec,
        )
        .map_err(|e| format!("the link to the world at {}: {e}", a.connect))?,
    );
    crate::procs::install_signal_handlers();
    let ro = RelayOptions { robots: range, flush_after: Duration::from_millis(a.flush_ms), respawn: a.respawn };
    let h = relay::start(local.clone(), up.clone(), ro, true).map_err(|e| e.to_string())?;
    let ep = local.endpoint().map_err(|e| e.to_string())?;
    ikt_world::cli::say(&ikt_world::cli::ready_line(&local.listening()));
    // One command per machine: this host's robots, one process each, connected here.
    let exe = std::env::current_exe().map_err(|e| format!("the path of this executable: {e}"))?;
    let mut robots = crate::procs::Group::default();
    if !a.no_robots {
        for i in a.robots_from..=a.robots_to {
            let c = crate::runcmd::agent_cmd(&exe, &a.run, i, &ep, a.tls.as_deref());
            let p = crate::procs::Proc::spawn(format!("robot {i}"), c, false)
                .map_err(|e| format!("spawn robot {i}: {e}"))?;
            robots.procs.push(p);
        }
    }
    let mut reported = vec![false; robots.procs.len()];
    let mut respawned = vec![0u32; robots.procs.len()];
    // Until the world has come and gone (then a moment for the robots to
    // take their final sample and leave), or a signal.
    let mut gone_at = None;
    while !crate::procs::interrupted() {
        if h.world_gone() {
            let t = *gone_at.get_or_insert_with(Instant::now);
            if h.live() == 0 || t.elapsed() > Duration::from_secs(5) {
                break;
            }
        }
        for (i, p) in robots.procs.iter_mut().enumerate() {
            if let Some(st) = p.poll() {
                if !st.success() && !h.world_gone() && respawned[i] < a.respawn {
                    respawned[i] += 1;
                    let id = a.robots_from + i as u16;
                    eprintln!(
                        "hub {hub}: {} (pid {}) exited: {st}; started again ({} of {})",
                        p.label,
                        p.pid(),
                        respawned[i],
                        a.respawn
                    );
                    let c = crate::runcmd::agent_cmd(&exe, &a.run, id, &ep, a.tls.as_deref());
                    match crate::procs::Proc::spawn(format!("robot {id}"), c, false) {
                        Ok(q) => *p = q,
                        Err(e) => eprintln!("hub {hub}: cannot start robot {id} again: {e}"),
                    }
                    continue;
                }
                if !reported[i] && !st.success() && !h.world_gone() {
                    reported[i] = true;
                    eprintln!("hub {hub}: {} (pid {}) exited: {st}; the world goes on without it", p.label, p.pid());
                }
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    // Robots end by themselves after the final sample.
    robots.wait_all(Duration::from_secs(10));
    let s = h.stats();
    eprintln!(
        "hub {hub}: up {} items in {} batches ({} sent on time-out), down {} items in {} batches, {} refused, {} dropped",
        s.up_items, s.up_chunks, s.timed_flushes, s.down_items, s.down_chunks, s.refused, s.dropped
    );
    drop(h);
    local.close();
    up.close();
    Ok(())
}
