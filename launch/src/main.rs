//! `ikt`: run IKT-BT scenarios, sweeps and benchmarks; export trees.

use clap::{Parser, Subcommand};
use ikt_launch::{bench, btexport, runcmd};

#[derive(Parser)]
#[command(version, about = "IKT-BT swarm: multi-robot knowledge transfer through behavior trees and eavesdropping")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run one trial of a scenario
    Run(runcmd::RunArgs),
    /// Behavior-tree tools
    Bt {
        #[command(subcommand)]
        cmd: BtCmd,
    },
    /// Measure the simulator against a bare zenoh lockstep, in one run
    Bench(bench::BenchArgs),
    /// The world-server role (what `world-server` runs)
    #[command(hide = true)]
    World(ikt_world::cli::WorldArgs),
    /// The robot role (what `robot-agent` runs)
    #[command(hide = true)]
    Agent(ikt_agent::cli::AgentArgs),
    /// A bare lockstep echo robot, for `ikt bench`
    #[command(hide = true)]
    Echo(bench::EchoArgs),
}

#[derive(Subcommand)]
enum BtCmd {
    /// Print a robot type's initial tree (or any stringBT tree) as stringBT, BehaviorTree.CPP XML or DOT
    Export(btexport::ExportArgs),
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()))
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let exe = std::env::current_exe().expect("the path of this executable");
    let code = match cli.cmd {
        Cmd::Run(a) => runcmd::run(&a, &exe).unwrap_or_else(|e| {
            eprintln!("ikt run: {e}");
            2
        }),
        Cmd::Bt { cmd: BtCmd::Export(a) } => match btexport::export(&a) {
            Ok(s) => {
                print!("{s}");
                0
            }
            Err(e) => {
                eprintln!("ikt bt export: {e}");
                2
            }
        },
        Cmd::Bench(a) => bench::main(&a, &exe),
        Cmd::World(a) => ikt_world::cli::main(&a),
        Cmd::Agent(a) => ikt_agent::cli::main(&a),
        Cmd::Echo(a) => bench::echo(&a),
    };
    std::process::exit(code);
}
