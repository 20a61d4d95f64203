//! `robot-agent`: one robot as its own process (see `ikt_agent::cli`).

use clap::Parser;

#[derive(Parser)]
#[command(version, about = "IKT-BT robot agent: one robot, one process")]
struct Cli {
    #[command(flatten)]
    args: ikt_agent::cli::AgentArgs,
}

fn main() {
    ikt_net::config::default_zenoh_runtime();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    std::process::exit(ikt_agent::cli::main(&Cli::parse().args));
}
