//! Whole runs inside this process: the world and every agent as tasks, on
//! their own zenoh sessions (`Layout::Tasks`) or on the in-memory bus
//! (`Transport::Mem`, the fast path for sweeps). Same code as the processes.

use ikt_agent::runner::{self, AgentHandle};
use ikt_net::config::{loopback_any, Endpoints, Role, Security};
use ikt_net::hublink::HubLink;
use ikt_net::mem::{MemBus, MemTransport};
use ikt_net::parallel::Pool;
use ikt_net::relay::{self, RelayOptions};
use ikt_net::transport::Transport;
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::keys::{Keys, RunName};
use ikt_wire::RobotId;
use ikt_world::scenario::Scenario;
use ikt_world::server::{self, Progress, RunResult, ServerOptions};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Run a trial on the in-memory bus, single-threaded. `on_start` gets the
/// world's progress counters (for a progress bar on another thread).
pub fn run_mem(
    scenario: Scenario,
    run: &str,
    on_start: impl FnOnce(Arc<Progress>) + Send,
) -> Result<RunResult, String> {
    run_mem_with(scenario, run, MemOptions::default(), on_start)
}

/// How an in-memory run goes beyond the scenario.
#[derive(Clone, Debug, Default)]
pub struct MemOptions {
    /// Record the telemetry stream into this file.
    pub record: Option<std::path::PathBuf>,
    /// The threads the agents' steps and the world's sensing run on (the
    /// same results for every number).
    pub pool: Pool,
    /// Host hubs to put between the world and the robots (0: none), each
    /// with a bus of its own: what `ikt run --hosts K` does across processes.
    pub hosts: u16,
    /// Write checkpoints into this folder.
    pub checkpoints: Option<std::path::PathBuf>,
    /// Continue from this checkpoint.
    pub resume: Option<Box<ikt_world::checkpoint::Checkpoint>>,
}

/// `run_mem` with options: recording, threads.
pub fn run_mem_with(
    scenario: Scenario,
    run: &str,
    mo: MemOptions,
    on_start: impl FnOnce(Arc<Progress>) + Send,
) -> Result<RunResult, String> {
    // With threads, the whole run is driven from one of the pool's own.
    let pool = mo.pool.clone();
    pool.install(move || drive_mem(scenario, run, mo, on_start))
}

fn drive_mem(
    scenario: Scenario,
    run: &str,
    mo: MemOptions,
    on_start: impl FnOnce(Arc<Progress>),
) -> Result<RunResult, String> {
    let bus = MemBus::with_pool(mo.pool.clone());
    let n = scenario.robots.total();
    let opts = ServerOptions {
        run: run.to_string(),
        handshake_timeout: Duration::from_secs(3600),
        record: mo.record,
        pool: mo.pool,
        checkpoints: mo.checkpoints,
        resume: mo.resume,
        ..ServerOptions::default()
    };
    // The world's traffic is counted for its summary; the agents' is not.
    let tw: Arc<dyn Transport> = Arc::new(MemTransport::counted(&bus));
    if mo.hosts > 0 {
        return drive_mem_hubs(&bus, scenario, opts, mo.hosts, on_start);
    }
    let world = server::start(tw, scenario, opts, false).map_err(|e| e.to_string())?;
    on_start(world.progress.clone());
    // The bus delivers on this thread, inside the call that declares the
    // last robot's presence; the world itself stops on Ctrl-C. With one
    // thread no other thread exists: a single-threaded process keeps glibc's
    // malloc on its fast path. With a pool, a tick's steps run on its threads.
    let agents: Vec<AgentHandle> = (0..n)
        .map(|i| runner::start(Arc::new(MemTransport::new(&bus)), RobotId(i as u16), false))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    let r = world.try_result();
    drop(agents);
    match r {
        Some(r) => r.map_err(|e| e.to_string()),
        None => Err("the in-memory run stalled (no messages in flight and the world is not done)".into()),
    }
}

/// The in-memory run with host hubs: the world on a hub link over its bus,
/// each hub's relay between that bus and a bus of its own, and each hub's
/// robots on its bus.
fn drive_mem_hubs(
    bus: &Arc<MemBus>,
    scenario: Scenario,
    opts: ServerOptions,
    hosts: u16,
    on_start: impl FnOnce(Arc<Progress>),
) -> Result<RunResult, String> {
    let n = scenario.robots.total() as u16;
    let tw: Arc<dyn Transport> = Arc::new(MemTransport::counted(bus));
    let plan = ikt_net::hublink::HubPlan { robots: n, ranges: Some(relay::split_ranges(n, hosts)?) };
    let link: Arc<dyn Transport> = Arc::new(HubLink::new(tw, plan).map_err(|e| e.to_string())?);
    let world = server::start(link, scenario, opts, false).map_err(|e| e.to_string())?;
    on_start(world.progress.clone());
    let mut relays = Vec::new();
    let mut agents = Vec::new();
    for range in relay::split(n, hosts)? {
        let local = MemBus::new();
        let ro = RelayOptions { robots: range.clone(), flush_after: Duration::from_secs(3600), respawn: 0 };
        // Each hub on a transport of its own: the world's counts only its own traffic.
        let up = Arc::new(MemTransport::new(bus));
        relays.push(relay::start(Arc::new(MemTransport::new(&local)), up, ro, false).map_err(|e| e.to_string())?);
        for i in range {
            agents.push(
                runner::start(Arc::new(MemTransport::new(&local)), RobotId(i), false).map_err(|e| e.to_string())?,
            );
        }
    }
    let r = world.try_result();
    drop(agents);
    drop(relays);
    match r {
        Some(r) => r.map_err(|e| e.to_string()),
        None => Err("the in-memory run with hubs stalled (no messages in flight and the world is not done)".into()),
    }
}

/// Run a trial with the world and every agent in this process, each on its
/// own zenoh session over TCP on loopback.
pub fn run_tasks(
    scenario: Scenario,
    run: &str,
    mo: MemOptions,
    on_start: impl FnOnce(Arc<Progress>),
) -> Result<RunResult, String> {
    let keys = Keys::new(RunName::new(run)?);
    let n = scenario.robots.total();
    let tw = Arc::new(
        ZenohTransport::open(
            keys.clone(),
            Role::Router,
            &Endpoints { listen: vec![loopback_any(&Security::Plain)], connect: vec![] },
            &Security::Plain,
        )
        .map_err(|e| e.to_string())?,
    );
    let ep = tw.endpoint().map_err(|e| e.to_string())?;
    let opts = ServerOptions {
        run: run.to_string(),
        handshake_timeout: Duration::from_secs(120),
        record: mo.record,
        pool: Pool::one(),
        checkpoints: mo.checkpoints,
        resume: mo.resume,
        ..ServerOptions::default()
    };
    let world = server::start(tw.clone(), scenario, opts, true).map_err(|e| e.to_string())?;
    on_start(world.progress.clone());
    let mut sessions = Vec::with_capacity(n);
    let mut agents = Vec::with_capacity(n);
    for i in 0..n {
        let t = Arc::new(
            ZenohTransport::open(
                keys.clone(),
                Role::Client,
                &Endpoints { listen: vec![], connect: vec![ep.clone()] },
                &Security::Plain,
            )
            .map_err(|e| e.to_string())?,
        );
        agents.push(runner::start(t.clone(), RobotId(i as u16), true).map_err(|e| e.to_string())?);
        sessions.push(t);
    }
    let r = loop {
        if ikt_world::signals::interrupted() {
            world.stop("interrupted");
        }
        if let Some(r) = world.wait(Duration::from_millis(200)) {
            break r;
        }
    };
    // A finished run: let the agents see the end (5 s in all, not each). A
    // stopped one sent no final sample, so there is nothing to wait for.
    if r.as_ref().is_ok_and(|r| r.summary.complete) {
        let end = Instant::now() + Duration::from_secs(5);
        for a in &agents {
            a.wait(end.saturating_duration_since(Instant::now()));
        }
    }
    drop(agents);
    for s in &sessions {
        s.close();
    }
    drop(world);
    tw.close();
    r.map_err(|e| e.to_string())
}
