//! The robot process: argument parsing and main, shared by the `robot-agent`
//! binary and `ikt agent`.

use crate::runner::{self, Outcome};
use ikt_net::config::{Endpoints, Role, Security};
use ikt_net::tls::Identity;
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::keys::{Keys, RunName};
use ikt_wire::RobotId;
use std::sync::Arc;
use std::time::Duration;

/// One IKT-BT robot. Its type, modality and parameters come from the world
/// with tick 0, so only the run, the id and where the hub is are needed.
#[derive(clap::Args, Debug, Clone)]
pub struct AgentArgs {
    /// Run name (key prefix ikt/RUN/)
    #[arg(long)]
    pub run: String,
    /// Robot id, 0-based (one process, one robot)
    #[arg(long)]
    pub id: u16,
    /// Endpoint(s) of the world-server or of a zenoh router
    /// (default: 127.0.0.1:7447, tcp/ or with --tls tls/)
    #[arg(long)]
    pub connect: Vec<String>,
    /// Certificate folder (`ikt certs`): connect over tls/ with robot-ID's certificate
    #[arg(long)]
    pub tls: Option<std::path::PathBuf>,
    /// Give up after this many seconds without the run ending
    #[arg(long, default_value_t = 86_400)]
    pub max_seconds: u64,
}

/// Exit codes: 0 run finished, 2 error, 3 the world went away, 4 timed out,
/// 5 the setup of tick 0 was refused.
pub fn main(args: &AgentArgs) -> i32 {
    match run(args) {
        Ok(Outcome::Finished) => 0,
        Ok(Outcome::WorldLost) => {
            eprintln!("robot {}: the world-server went away", args.id);
            3
        }
        Ok(Outcome::TimedOut) => {
            eprintln!("robot {}: no end of run within {} s", args.id, args.max_seconds);
            4
        }
        Ok(Outcome::BadSetup(e)) => {
            eprintln!("robot {}: {e}; leaving the run", args.id);
            5
        }
        Err(e) => {
            eprintln!("robot {}: {e}", args.id);
            2
        }
    }
}

fn run(args: &AgentArgs) -> Result<Outcome, String> {
    let keys = Keys::new(RunName::new(&args.run)?);
    let endpoints = Endpoints { listen: vec![], connect: args.connect.clone() };
    let security = Security::from_option(args.tls.as_deref(), Identity::Robot(RobotId(args.id)), None);
    let t = Arc::new(ZenohTransport::open(keys, Role::Client, &endpoints, &security).map_err(|e| e.to_string())?);
    let h = runner::start(t.clone(), RobotId(args.id), true).map_err(|e| e.to_string())?;
    let o = h.wait(Duration::from_secs(args.max_seconds));
    if o == Outcome::Finished {
        h.linger(Duration::from_secs(5));
    }
    drop(h);
    t.close();
    Ok(o)
}
