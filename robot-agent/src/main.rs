//! `robot-agent`: one robot as its own process, a client of the run's hub.

use clap::Parser;
use ikt_agent::runner::{self, Outcome};
use ikt_proto::config::{Endpoints, Role};
use ikt_proto::keys::{Keys, RunName};
use ikt_proto::zenoh_transport::ZenohTransport;
use ikt_proto::RobotId;
use std::sync::Arc;
use std::time::Duration;

/// One IKT-BT robot. Its type, modality and parameters come from the world
/// with tick 0, so only the run, the id and where the hub is are needed.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Run name (key prefix ikt/<run>/)
    #[arg(long)]
    run: String,
    /// Robot id, 0-based
    #[arg(long)]
    id: u16,
    /// Endpoint(s) of the world-server or a zenoh router
    #[arg(long, default_value = ikt_proto::config::DEFAULT_ENDPOINT)]
    connect: Vec<String>,
    /// Give up after this many seconds without the run ending
    #[arg(long, default_value_t = 86_400)]
    max_seconds: u64,
}

fn main() {
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).with_writer(std::io::stderr).init();
    let args = Args::parse();
    let code = match run(&args) {
        Ok(Outcome::Finished) => 0,
        Ok(Outcome::WorldLost) => {
            eprintln!("robot {}: the world-server went away", args.id);
            3
        }
        Ok(Outcome::TimedOut) => {
            eprintln!("robot {}: no end of run within {} s", args.id, args.max_seconds);
            4
        }
        Err(e) => {
            eprintln!("robot {}: {e}", args.id);
            2
        }
    };
    std::process::exit(code);
}

fn run(args: &Args) -> Result<Outcome, Box<dyn std::error::Error>> {
    let keys = Keys::new(RunName::new(&args.run)?);
    let t = Arc::new(ZenohTransport::open(keys, Role::Client, &Endpoints { listen: vec![], connect: args.connect.clone() })?);
    let h = runner::start(t.clone(), RobotId(args.id), true)?;
    let o = h.wait(Duration::from_secs(args.max_seconds));
    drop(h);
    t.close();
    Ok(o)
}
