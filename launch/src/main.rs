//! `ikt`: run IKT-BT scenarios, sweeps and benchmarks; export trees.

use clap::{Parser, Subcommand};

// mimalloc: the fast layout's threads allocate and free each other's messages
// (an agent's action is freed by the world); glibc's per-thread arenas lock
// on every such free, mimalloc frees to the owning thread without a lock.
// Without transparent huge pages (the `no_thp` feature): with them a robot
// process grew from 14 to 24 MB resident. Through `alloc::Alloc`, which asks
// for alignment only when malloc's own does not do (see there).
#[global_allocator]
static GLOBAL: ikt_launch::alloc::Alloc = ikt_launch::alloc::Alloc;
use ikt_launch::{bench, btexport, runcmd, snapshot, trials, view};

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
    /// Run a study (a grid of parameters times trials): CSV, plots, report
    Sweep(trials::SweepCmd),
    /// Watch a run live in a browser, or replay a recording
    View(view::ViewArgs),
    /// Check that two runs have the same results (all but the layout-dependent fields)
    Same(ikt_launch::same::SameArgs),
    /// Render one frame of a recorded run (ikt run --record) to PNG
    Snapshot(snapshot::SnapshotArgs),
    /// Behavior-tree tools
    Bt {
        #[command(subcommand)]
        cmd: BtCmd,
    },
    /// Print every metric: the run's counters and the derived metrics (Markdown)
    Metrics,
    /// Measure the simulator against a bare zenoh lockstep, in one run
    Bench(bench::BenchArgs),
    /// A bare zenoh router (a stand-in for zenohd), for routed multi-host set-ups
    Router(RouterArgs),
    /// One machine's hub: its robots connect here, the world hears one batch per tick
    Host(ikt_launch::host::HostArgs),
    /// Write a development CA and certificates for a secured run (--tls)
    Certs(ikt_launch::certs::CertsArgs),
    /// The world-server role (what `world-server` runs)
    #[command(hide = true)]
    World(ikt_world::cli::WorldArgs),
    /// The robot role (what `robot-agent` runs)
    #[command(hide = true)]
    Agent(ikt_agent::cli::AgentArgs),
    /// A bare lockstep echo robot, for `ikt bench`
    #[command(hide = true)]
    Echo(bench::EchoArgs),
    /// One fast-layout measurement of `ikt bench --scale` (internal)
    #[command(hide = true)]
    ScalePoint(ikt_launch::bench::scale::PointArgs),
}

#[derive(clap::Args)]
struct RouterArgs {
    /// Endpoint(s) to listen on
    #[arg(long, required = true)]
    listen: Vec<String>,
    /// Certificate folder: serve tls/ with the router certificate and enforce
    /// the access control of run --run with --robots robots
    #[arg(long, requires_all = ["run", "robots"])]
    tls: Option<std::path::PathBuf>,
    /// The run to authorise (with --tls)
    #[arg(long)]
    run: Option<String>,
    /// How many robots the run has (with --tls)
    #[arg(long)]
    robots: Option<u16>,
    /// Host hubs (`ikt host`) take part (with --tls), for these robots each
    /// (`0-19,20-39`): only those hubs' certificates may send their batches
    #[arg(long, value_parser = ikt_world::cli::parse_hub_ranges)]
    hub_ranges: Option<ikt_world::cli::HubRanges>,
}

#[derive(Subcommand)]
enum BtCmd {
    /// Print a robot type's initial tree (or any stringBT tree) as stringBT, BehaviorTree.CPP XML or DOT
    Export(btexport::ExportArgs),
    /// Print the node registry: every condition and action, its concern and meaning (Markdown)
    Nodes,
    /// Read a BehaviorTree.CPP v4 XML file (Groot2's, or `ikt bt export --format btcpp`'s) and print it as stringBT
    Import(btexport::ImportArgs),
}

fn main() {
    ikt_net::config::default_zenoh_runtime();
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
        Cmd::Bt { cmd: BtCmd::Import(a) } => match btexport::import(&a) {
            Ok(s) => {
                println!("{s}");
                0
            }
            Err(e) => {
                eprintln!("ikt bt import: {e}");
                2
            }
        },
        Cmd::Bt { cmd: BtCmd::Nodes } => {
            print!("{}", ikt_bt::tree::registry_markdown());
            0
        }
        Cmd::Metrics => {
            print!("{}", ikt_study::study::metrics_markdown());
            0
        }
        Cmd::Sweep(a) => trials::main(&a, &exe),
        Cmd::Same(a) => ikt_launch::same::main(&a),
        Cmd::Snapshot(a) => snapshot::main(&a),
        Cmd::View(a) => view::main(&a),
        Cmd::Bench(a) => bench::main(&a, &exe),
        Cmd::Router(a) => router(&a),
        Cmd::Host(a) => ikt_launch::host::main(&a),
        Cmd::Certs(a) => ikt_launch::certs::main(&a),
        Cmd::World(a) => ikt_world::cli::main(&a),
        Cmd::Agent(a) => ikt_agent::cli::main(&a),
        Cmd::Echo(a) => bench::echo(&a),
        Cmd::ScalePoint(a) => ikt_launch::bench::scale::point(&a),
    };
    std::process::exit(code);
}

/// Route between the sessions that connect, until SIGINT/SIGTERM.
fn router(a: &RouterArgs) -> i32 {
    use ikt_net::config::{zenoh_config, Endpoints, Role, Security};
    use ikt_net::tls::{Guard, Identity};
    use ikt_wire::keys::{Keys, RunName};
    use zenoh::Wait;
    let e = Endpoints { listen: a.listen.clone(), connect: vec![] };
    let guard = match (&a.run, a.robots) {
        (Some(run), Some(robots)) => match RunName::new(run) {
            Ok(r) => {
                Some(Guard { keys: Keys::new(r), robots, hubs: a.hub_ranges.clone().map(|r| r.0).unwrap_or_default() })
            }
            Err(e) => {
                eprintln!("ikt router: {e}");
                return 2;
            }
        },
        _ => None,
    };
    let security = Security::from_option(a.tls.as_deref(), Identity::Router, guard);
    let cfg = match zenoh_config(Role::Router, &e, &security) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("ikt router: {e}");
            return 2;
        }
    };
    let s = match zenoh::open(cfg).wait() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("ikt router: {e}");
            return 2;
        }
    };
    ikt_launch::procs::install_signal_handlers();
    ikt_world::cli::say(&ikt_world::cli::ready_line(&ikt_net::config::listening(&s)));
    while !ikt_launch::procs::interrupted() {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let _ = s.close().wait();
    0
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// Every `ikt` (and `world-server`, `robot-agent`) command the README and
    /// the guides show, in shell blocks or inline: each parses, so a renamed or
    /// removed flag cannot leave a recipe that no longer runs.
    #[test]
    fn every_documented_command_parses() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let mut files = vec![root.join("README.md"), root.join("ARCHITECTURE.md"), root.join("CONTRIBUTING.md")];
        let mut docs: Vec<_> = std::fs::read_dir(root.join("docs")).unwrap().map(|e| e.unwrap().path()).collect();
        docs.sort();
        files.extend(docs.into_iter().filter(|p| p.extension().is_some_and(|e| e == "md")));
        let mut commands = Vec::new();
        for f in &files {
            let text = std::fs::read_to_string(f).unwrap();
            let name = f.file_name().unwrap().to_string_lossy().to_string();
            let mut in_sh = false;
            let mut joined = String::new();
            for line in text.lines() {
                if line.starts_with("```") {
                    in_sh = line == "```sh";
                    continue;
                }
                if in_sh {
                    let line = line.split(" #").next().unwrap_or("").trim_end();
                    if let Some(rest) = line.strip_suffix('\\') {
                        joined.push_str(rest);
                        continue;
                    }
                    joined.push_str(line);
                    commands.push((name.clone(), std::mem::take(&mut joined)));
                } else {
                    // Inline code: `ikt ...` in prose and tables.
                    commands.extend(line.split('`').skip(1).step_by(2).map(|s| (name.clone(), s.to_string())));
                }
            }
        }
        let mut checked = 0;
        let mut bad = Vec::new();
        for (file, c) in &commands {
            // A prompt such as `A$ ` names the machine.
            let c = c.trim();
            let c = c.split_once("$ ").filter(|(p, _)| p.len() <= 2).map_or(c, |(_, r)| r);
            // A scheduler's variable in a recipe stands for a number.
            let c = c.replace("$SLURM_ARRAY_TASK_ID", "3");
            let mut words: Vec<String> =
                c.as_str().split_whitespace().map(|w| w.trim_matches(|q| q == '\'' || q == '"').to_string()).collect();
            match words.first().map(String::as_str) {
                Some("ikt") => {}
                Some("world-server") => words.splice(0..1, ["ikt".to_string(), "world".to_string()]).for_each(drop),
                Some("robot-agent") => words.splice(0..1, ["ikt".to_string(), "agent".to_string()]).for_each(drop),
                _ => continue,
            }
            // "ikt run" alone, or "ikt" naming the tool in prose, is not a recipe.
            if words.len() < 3 {
                continue;
            }
            checked += 1;
            if let Err(e) = Cli::try_parse_from(&words) {
                let why = e.to_string().lines().take(2).collect::<Vec<_>>().join(" ");
                bad.push(format!("{file}: `{c}`: {why}"));
            }
        }
        assert!(checked >= 30, "only {checked} documented commands found");
        assert!(bad.is_empty(), "documented commands that do not parse:\n{}", bad.join("\n"));
    }
}
