//! `world-server`: the hub of a run. Listens for robots (or connects to a
//! zenoh router), runs the scenario, writes the result folder.

use clap::Parser;
use ikt_proto::config::{Endpoints, Role};
use ikt_proto::keys::{Keys, RunName};
use ikt_proto::zenoh_transport::ZenohTransport;
use ikt_world::scenario::Scenario;
use ikt_world::server::{self, ServerOptions};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(version, about = "IKT-BT world-server")]
struct Args {
    /// Scenario file (TOML)
    scenario: PathBuf,
    /// Run name (key prefix ikt/<run>/)
    #[arg(long, default_value = "run")]
    run: String,
    #[arg(long)]
    seed: Option<u64>,
    /// Scenario overrides, key=value with dotted keys
    #[arg(long = "set")]
    sets: Vec<String>,
    /// Listen here as the run's router (default tcp/127.0.0.1:7447)
    #[arg(long)]
    listen: Vec<String>,
    /// Connect to a zenoh router instead of being one
    #[arg(long)]
    connect: Vec<String>,
    /// Result folder
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Seconds to wait for every robot to appear
    #[arg(long, default_value_t = 120)]
    handshake_seconds: u64,
}

fn main() {
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).with_writer(std::io::stderr).init();
    let args = Args::parse();
    if let Err(e) = run(&args) {
        eprintln!("world-server: {e}");
        std::process::exit(2);
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let text = std::fs::read_to_string(&args.scenario).map_err(|e| format!("{}: {e}", args.scenario.display()))?;
    let mut sets = args.sets.clone();
    if let Some(s) = args.seed {
        sets.push(format!("seed={s}"));
    }
    let scenario = Scenario::from_toml(&text, &sets)?;
    let keys = Keys::new(RunName::new(&args.run)?);
    let (role, endpoints) = if args.connect.is_empty() {
        (Role::Router, Endpoints { listen: args.listen.clone(), connect: vec![] })
    } else {
        (Role::Client, Endpoints { listen: vec![], connect: args.connect.clone() })
    };
    let t = Arc::new(ZenohTransport::open(keys, role, &endpoints)?);
    let opts = ServerOptions { run: args.run.clone(), handshake_timeout: Duration::from_secs(args.handshake_seconds) };
    let h = server::start(t.clone(), scenario, opts, true)?;
    // The launcher waits for this line before it starts robots.
    println!("READY");
    let res = loop {
        if let Some(r) = h.wait(Duration::from_secs(3600)) {
            break r;
        }
    };
    drop(h);
    t.close();
    let res = res?;
    ikt_world::results::write_trial(&args.out, &res)?;
    println!("{}", serde_json::to_string(&res.summary)?);
    Ok(())
}
