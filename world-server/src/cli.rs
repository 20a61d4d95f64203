//! The world-server process: argument parsing and main, shared by the
//! `world-server` binary and `ikt world`.

use crate::scenario::Scenario;
use crate::server::{self, ServerOptions};
use ikt_net::config::{Endpoints, Role, Security};
use ikt_net::tls::{Guard, Identity};
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::keys::{Keys, RunName};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

#[derive(clap::Args, Debug, Clone)]
/// The world-server's command line.
pub struct WorldArgs {
    /// Scenario file (TOML)
    pub scenario: PathBuf,
    /// Run name (key prefix ikt/RUN/)
    #[arg(long, default_value = "run")]
    pub run: String,
    #[arg(long)]
    /// Override the scenario's seed.
    pub seed: Option<u64>,
    /// Scenario overrides, key=value with dotted keys
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// Listen here as the run's router (default tcp/127.0.0.1:7447)
    #[arg(long)]
    pub listen: Vec<String>,
    /// Connect to a zenoh router (zenohd) instead of being the router
    #[arg(long)]
    pub connect: Vec<String>,
    /// Result folder
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Seconds to wait for every robot to appear
    #[arg(long, default_value_t = 120)]
    pub handshake_seconds: u64,
    /// Print machine-readable progress lines on stdout
    #[arg(long)]
    pub progress: bool,
    /// Record the telemetry stream into OUT/telemetry.jsonl (for replay and snapshots)
    #[arg(long)]
    pub record: bool,
    /// Certificate folder (`ikt certs`): tls/ endpoints, mutual authentication,
    /// and, as the hub, access control for this run's robots
    #[arg(long)]
    pub tls: Option<PathBuf>,
    /// The robots come through host hubs (`ikt host`), not one link each:
    /// the world hears one batch per hub and tick. Each hub's robots are
    /// those it claims first (overlapping claims refused); give
    /// `--hub-ranges` to fix them before the run
    #[arg(long)]
    pub hubs: bool,
    /// The host hubs and the robots each speaks for (`0-19,20-39`; implies
    /// `--hubs`): anything a hub says for another robot is refused and
    /// counted. Needed with `--tls`: only these ranges' certificates may send
    #[arg(long, value_parser = parse_hub_ranges)]
    pub hub_ranges: Option<HubRanges>,
    /// Continue the run in this folder from its last checkpoint
    /// (`checkpoint.bin`): its results are written there, every robot is
    /// restored, and the files end as an undisturbed run's would
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// A robot whose process dies may come back this many times (whoever
    /// started it starts it again); each time the run rolls back to its last
    /// checkpoint. 0: a robot that dies is recorded dead
    #[arg(long, default_value_t = 0)]
    pub respawn: u32,
    /// Seconds to wait for a dead robot to come back before recording it dead
    #[arg(long, default_value_t = 30)]
    pub respawn_wait_seconds: u64,
}

/// A parsed `--hub-ranges` (sorted, without overlaps).
#[derive(Clone, Debug)]
pub struct HubRanges(pub Vec<ikt_wire::hub::HubRange>);

/// `--hub-ranges`' parser.
pub fn parse_hub_ranges(s: &str) -> Result<HubRanges, String> {
    ikt_wire::hub::HubRange::parse_list(s).map(HubRanges)
}

/// Exit codes: 0 done, 2 bad input or transport error, 3 robots never appeared.
pub fn main(args: &WorldArgs) -> i32 {
    match run(args) {
        Ok(()) => 0,
        Err((code, e)) => {
            eprintln!("world-server: {e}");
            code
        }
    }
}

/// Print a line for the launcher. Its reader may be gone (the launcher
/// killed, a pipe closed): the run goes on and still writes its results, so
/// a failed write is ignored, never a panic as `println!` would make it.
pub fn say(line: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}").and_then(|_| out.flush());
}

/// `READY` and the endpoints a hub listens on: the line a launcher waits for.
pub fn ready_line(listening: &[String]) -> String {
    std::iter::once("READY").chain(listening.iter().map(String::as_str)).collect::<Vec<_>>().join(" ")
}

fn run(args: &WorldArgs) -> Result<(), (i32, String)> {
    let bad = |e: String| (2, e);
    let mut sets = args.sets.clone();
    if let Some(s) = args.seed {
        sets.push(format!("seed={s}"));
    }
    let scenario =
        Scenario::from_file(&args.scenario, &sets).map_err(|e| bad(format!("{}: {e}", args.scenario.display())))?;
    let keys = Keys::new(RunName::new(&args.run).map_err(bad)?);
    let (role, endpoints) = if args.connect.is_empty() {
        (Role::Router, Endpoints { listen: args.listen.clone(), connect: vec![] })
    } else {
        (Role::Client, Endpoints { listen: vec![], connect: args.connect.clone() })
    };
    let robots = scenario.robots.total() as u16;
    let ranges = args.hub_ranges.as_ref().map(|r| r.0.clone());
    let hubs = args.hubs || ranges.is_some();
    if let Some(last) = ranges.iter().flatten().map(|r| r.last()).max().filter(|l| l.0 >= robots) {
        return Err(bad(format!("--hub-ranges names robot {last}; the scenario has {robots} robots")));
    }
    if hubs && args.tls.is_some() && ranges.is_none() {
        return Err(bad("--hubs with --tls needs --hub-ranges (only the planned hubs' certificates may send)".into()));
    }
    let guard = Guard { keys: keys.clone(), robots, hubs: ranges.clone().unwrap_or_default() };
    let security = Security::from_option(args.tls.as_deref(), Identity::World, Some(guard));
    let n = scenario.robots.total();
    let t =
        Arc::new(ZenohTransport::open_serving(keys, role, &endpoints, &security, n).map_err(|e| bad(e.to_string()))?);
    let link: Arc<dyn ikt_net::transport::Transport> = if hubs {
        let plan = ikt_net::hublink::HubPlan { robots, ranges };
        Arc::new(ikt_net::hublink::HubLink::new(t.clone(), plan).map_err(|e| bad(e.to_string()))?)
    } else {
        t.clone()
    };
    let out = args.resume.clone().unwrap_or_else(|| args.out.clone());
    let resume = match &args.resume {
        Some(dir) => Some(Box::new(
            crate::checkpoint::Checkpoint::load(dir, &scenario).map_err(|e| bad(format!("{}: {e}", dir.display())))?,
        )),
        None => None,
    };
    let opts = ServerOptions {
        run: args.run.clone(),
        handshake_timeout: Duration::from_secs(args.handshake_seconds),
        record: args.record.then(|| out.join("telemetry.jsonl")),
        pool: Default::default(),
        checkpoints: Some(out.clone()),
        respawn: args.respawn,
        respawn_wait: Duration::from_secs(args.respawn_wait_seconds),
        resume,
    };
    let mut files =
        crate::results::TrialWriter::create(&out, &scenario).map_err(|e| bad(format!("{}: {e}", out.display())))?;
    crate::signals::install();
    let h = server::start(link, scenario, opts, true).map_err(|e| bad(e.to_string()))?;
    // The launcher waits for this line before it starts robots; it names the
    // endpoints the world listens on (port 0 resolved), the ones to connect to.
    say(&ready_line(&t.listening()));
    let p = h.progress.clone();
    let write_rows = |files: &mut crate::results::TrialWriter| {
        if let Err(e) = files.rows(&h.take_new_rows()) {
            eprintln!("world-server: {}: {e}", out.display());
        }
    };
    let res = loop {
        if crate::signals::interrupted() {
            // Ctrl-C or SIGTERM (the launcher's, on its own Ctrl-C): end with what was measured.
            h.stop("interrupted");
        }
        if let Some(r) = h.wait(Duration::from_millis(250)) {
            break r;
        }
        write_rows(&mut files);
        if args.progress {
            say(&p.snapshot().line());
        }
    };
    drop(h);
    t.close();
    let res = res.map_err(|e| (3, e.to_string()))?;
    files.finish(&res).map_err(|e| bad(format!("{}: {e}", out.display())))?;
    if !res.summary.complete {
        say(&format!("STOPPED {}", res.summary.ticks_run));
        return Ok(());
    }
    say("DONE");
    Ok(())
}
