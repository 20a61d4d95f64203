//! `world-server`: the hub of a run (see `ikt_world::cli`).

use clap::Parser;

#[derive(Parser)]
#[command(version, about = "IKT-BT world-server: the arena, the radio and the tick barrier")]
struct Cli {
    #[command(flatten)]
    args: ikt_world::cli::WorldArgs,
}

fn main() {
    ikt_net::config::default_zenoh_runtime();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    std::process::exit(ikt_world::cli::main(&Cli::parse().args));
}
