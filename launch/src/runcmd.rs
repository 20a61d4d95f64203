//! `ikt run`: one trial, by default the world-server and one process per
//! robot over zenoh on loopback; or as tasks in this process; or on the
//! in-memory bus. Also the multi-host role that starts only robots I..=J.

use crate::inproc::{self, MemOptions};
use crate::procs::{self, Group, Proc};
use ikt_net::config::Security;
use ikt_net::parallel::Pool;
use ikt_net::tls::Identity;
use ikt_wire::RobotId;
use ikt_world::metrics::Summary;
use ikt_world::scenario::Scenario;
use ikt_world::server::{Progress, RunResult};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
/// Where the world and the robots run.
pub enum Layout {
    /// The world-server and one OS process per robot
    Processes,
    /// The world and every robot as tasks in this process
    Tasks,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
/// What carries the messages.
pub enum TransportKind {
    /// zenoh over TCP
    Zenoh,
    /// The in-memory bus (tasks layout only; the fast path for sweeps)
    Mem,
}

#[derive(clap::Args, Debug, Clone)]
/// `ikt run`: one trial.
pub struct RunArgs {
    /// Scenario file (TOML); with --resume, the run's own (DIR/scenario.toml)
    #[arg(required_unless_present = "resume")]
    pub scenario: Option<PathBuf>,
    #[arg(long)]
    /// Seed (default: the scenario's)
    pub seed: Option<u64>,
    /// Scenario overrides, key=value with dotted keys (e.g. robots.ignorant=39)
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// Result folder (default: runs/NAME-seedSEED)
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "processes")]
    /// Where the world and the robots run
    pub layout: Layout,
    #[arg(long, value_enum, default_value = "zenoh")]
    /// What carries the messages
    pub transport: TransportKind,
    /// Endpoint the world-server listens on (default: a free port on 127.0.0.1)
    #[arg(long)]
    pub listen: Option<String>,
    /// Multi-host: connect robots to this endpoint (a world-server or zenohd)
    /// and start only robots --robots-from..=--robots-to here, no world.
    #[arg(long)]
    pub connect: Option<String>,
    #[arg(long)]
    /// With --connect: the first robot id started here
    pub robots_from: Option<u16>,
    #[arg(long)]
    /// With --connect: the last robot id started here
    pub robots_to: Option<u16>,
    /// Run name (key prefix); must match across hosts
    #[arg(long)]
    pub run: Option<String>,
    /// No progress bar, no table
    #[arg(long)]
    pub quiet: bool,
    /// Record the telemetry stream into the result folder (telemetry.jsonl)
    #[arg(long)]
    pub record: bool,
    /// Watch the run in a browser (processes layout; telemetry every 10 ticks unless set)
    #[arg(long)]
    pub view: bool,
    /// Port of the viewer on 127.0.0.1 (0: any free port)
    #[arg(long, default_value_t = 8000)]
    pub view_port: u16,
    /// Certificate folder (`ikt certs`): every link TLS with mutual
    /// authentication, the world enforces per-robot access control
    #[arg(long)]
    pub tls: Option<PathBuf>,
    /// Threads of the in-memory bus (default: the machine's cores; 1: one
    /// thread). The results are the same for every number.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=1024))]
    pub threads: Option<u16>,
    /// Put K host hubs (`ikt host`) between the world and the robots, the
    /// robots split between them in id order: what K machines would do
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub hosts: Option<u16>,
    /// Continue the run in DIR from its last checkpoint (a stopped or
    /// crashed run): every robot is restored and the files end as an
    /// undisturbed run's would
    #[arg(long, value_name = "DIR", conflicts_with_all = ["seed", "sets", "out", "connect"])]
    pub resume: Option<PathBuf>,
    /// A robot process that dies is started again up to N times (each time
    /// the run rolls back to its last checkpoint); then it is recorded dead
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub respawn: u32,
    /// A world-server process that dies is started again from the last
    /// checkpoint up to N times, with every robot
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub restart: u32,
}

impl RunArgs {
    /// A quiet run of `scenario` in processes over zenoh, results in `out`,
    /// under run name `run`: what sweeps and benchmarks start.
    pub fn quiet(scenario: PathBuf, out: PathBuf, run: String) -> RunArgs {
        RunArgs {
            scenario: Some(scenario),
            seed: None,
            sets: vec![],
            out: Some(out),
            layout: Layout::Processes,
            transport: TransportKind::Zenoh,
            listen: None,
            connect: None,
            robots_from: None,
            robots_to: None,
            run: Some(run),
            quiet: true,
            record: false,
            view: false,
            view_port: 0,
            tls: None,
            threads: None,
            hosts: None,
            resume: None,
            respawn: 3,
            restart: 1,
        }
    }

    /// The scenario file: the one given, or the resumed run's own.
    pub fn scenario_file(&self) -> PathBuf {
        match (&self.resume, &self.scenario) {
            (Some(dir), _) => dir.join("scenario.toml"),
            (None, Some(f)) => f.clone(),
            (None, None) => PathBuf::from("scenario.toml"),
        }
    }
}

/// A scenario file with the seed and `--set` overrides applied (errors name the file and key).
pub fn load_scenario(path: &Path, seed: Option<u64>, sets: &[String]) -> Result<Scenario, String> {
    let mut sets = sets.to_vec();
    if let Some(s) = seed {
        sets.push(format!("seed={s}"));
    }
    Scenario::from_file(path, &sets).map_err(|e| format!("{}: {e}", path.display()))
}

/// The run's progress bar (hidden when `quiet`).
pub fn bar(total: u64, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {bar:30.cyan/blue} {pos}/{len} ticks · {tps} {msg}",
        )
        // A constant template: the plain bar stands in should it ever be refused.
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .with_key("tps", |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{:.0} ticks/s", s.per_sec());
        })
        .progress_chars("=> "),
    );
    pb
}

fn progress_msg(collected: u32, targets: u32, dead: u32, levels: [u32; 5]) -> String {
    let dead = if dead > 0 { format!(" · {dead} dead") } else { String::new() };
    format!("· collected {collected}/{targets} · knowledge levels {levels:?}{dead}")
}

fn watch_progress(p: &Progress, pb: &ProgressBar) {
    pb.set_position(p.tick.load(Ordering::Relaxed));
    let l = std::array::from_fn(|i| p.levels[i].load(Ordering::Relaxed));
    pb.set_message(progress_msg(
        p.collected.load(Ordering::Relaxed),
        p.targets.load(Ordering::Relaxed),
        p.dead.load(Ordering::Relaxed),
        l,
    ));
}

/// Returns the process exit code.
pub fn run(args: &RunArgs, exe: &Path) -> Result<i32, String> {
    let scenario = load_scenario(&args.scenario_file(), args.seed, &args.sets)?;
    let args = &RunArgs { out: args.resume.clone().or_else(|| args.out.clone()), ..args.clone() };
    // A checkpoint that will not do is said here, before any process starts.
    if let Some(dir) = &args.resume {
        ikt_world::checkpoint::Checkpoint::load(dir, &scenario).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let run_name = args.run.clone().unwrap_or_else(|| format!("ikt-{}-{}", std::process::id(), scenario.seed));
    if let Some(connect) = &args.connect {
        return robots_only(args, exe, &scenario, &run_name, connect);
    }
    let out =
        args.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/{}-seed{}", scenario.name, scenario.seed)));
    let label = match (args.layout, args.transport) {
        (Layout::Processes, TransportKind::Mem) => {
            return Err("--transport mem needs --layout tasks (processes cannot share memory)".into())
        }
        (Layout::Processes, _) => "processes over zenoh",
        (Layout::Tasks, TransportKind::Zenoh) => "tasks over zenoh",
        (Layout::Tasks, TransportKind::Mem) => "tasks on the in-memory bus",
    };
    if args.tls.is_some() && args.layout != Layout::Processes {
        return Err("--tls secures links between processes: use it with --layout processes".into());
    }
    if args.hosts.is_some() && args.layout == Layout::Tasks && args.transport == TransportKind::Zenoh {
        return Err("--hosts runs host hubs as processes (--layout processes) or on the in-memory bus (--layout tasks --transport mem)".into());
    }
    let hubs = args.hosts.map(|k| format!(" through {k} host hub(s)")).unwrap_or_default();
    let label = format!("{label}{hubs}");
    let label = label.as_str();
    if args.threads.is_some() && args.transport != TransportKind::Mem {
        return Err("--threads sets the in-memory bus's threads: use it with --layout tasks --transport mem".into());
    }
    if args.view && args.layout != Layout::Processes {
        return Err("--view watches a run over zenoh: use it with --layout processes".into());
    }
    let pb = bar(scenario.ticks, args.quiet);
    let started = Instant::now();
    let mut stats = None;
    let summary = match args.layout {
        Layout::Processes => {
            let (s, st) = run_processes(
                &RunArgs { run: Some(run_name.clone()), out: Some(out.clone()), ..args.clone() },
                exe,
                &pb,
            )?;
            stats = Some(st);
            s
        }
        Layout::Tasks => {
            procs::install_signal_handlers();
            let resume = match &args.resume {
                Some(dir) => Some(Box::new(
                    ikt_world::checkpoint::Checkpoint::load(dir, &scenario)
                        .map_err(|e| format!("{}: {e}", dir.display()))?,
                )),
                None => None,
            };
            // Started as the world-server starts its folder: a crash leaves
            // the scenario beside the checkpoints, enough to resume.
            if args.resume.is_none() {
                ikt_world::results::TrialWriter::create(&out, &scenario)
                    .map_err(|e| format!("{}: {e}", out.display()))?;
            }
            let mo = MemOptions {
                record: args.record.then(|| out.join("telemetry.jsonl")),
                pool: Pool::new(args.threads.map_or_else(Pool::cores, usize::from))?,
                hosts: args.hosts.unwrap_or(0),
                checkpoints: Some(out.clone()),
                resume,
            };
            let r = run_in_process_with(scenario.clone(), &run_name, args.transport, mo, &pb)?;
            ikt_world::results::write_trial(&out, &r).map_err(|e| format!("{}: {e}", out.display()))?;
            if !r.summary.complete {
                pb.finish_and_clear();
                return Err(format!(
                    "interrupted at tick {}: what was measured is in {}/ (summary.json says \"complete\": false){}",
                    r.summary.ticks_run,
                    out.display(),
                    resume_hint(&out)
                ));
            }
            r.summary
        }
    };
    pb.finish_and_clear();
    if !args.quiet {
        print_summary(&summary, label, &out, started.elapsed().as_secs_f64());
        if let Some(st) = stats {
            println!(
                "  robot processes   {} · resident memory max {:.1} MB, mean {:.1} MB · CPU {:.2} s in all children",
                st.robots,
                st.max_rss_kib as f64 / 1024.0,
                st.mean_rss_kib as f64 / 1024.0,
                st.cpu_seconds_all
            );
        }
    }
    Ok(0)
}

/// How to go on from a run's last checkpoint, if it has one.
pub fn resume_hint(out: &Path) -> String {
    if out.join(ikt_world::checkpoint::FILE).exists() {
        format!("; continue it from its last checkpoint with: ikt run --resume {}", out.display())
    } else {
        String::new()
    }
}

/// A trial in this process with a progress bar fed from the world's counters.
pub fn run_in_process(scenario: Scenario, run: &str, t: TransportKind, pb: &ProgressBar) -> Result<RunResult, String> {
    run_in_process_with(scenario, run, t, MemOptions::default(), pb)
}

/// `run_in_process` with options (recording; threads, for the in-memory bus).
pub fn run_in_process_with(
    scenario: Scenario,
    run: &str,
    t: TransportKind,
    mo: MemOptions,
    pb: &ProgressBar,
) -> Result<RunResult, String> {
    let (tx, rx) = std::sync::mpsc::channel::<Arc<Progress>>();
    let pb2 = pb.clone();
    let drawer = std::thread::spawn(move || {
        if let Ok(p) = rx.recv() {
            while !p.done.load(Ordering::Relaxed) {
                watch_progress(&p, &pb2);
                std::thread::sleep(Duration::from_millis(100));
            }
            watch_progress(&p, &pb2);
        }
    });
    let on_start = move |p: Arc<Progress>| {
        let _ = tx.send(p);
    };
    let r = match t {
        TransportKind::Mem => inproc::run_mem_with(scenario, run, mo, on_start),
        TransportKind::Zenoh => inproc::run_tasks(scenario, run, mo, on_start),
    };
    let _ = drawer.join();
    r
}

/// The command of one robot process (`ikt agent`) joining `run` at `connect`.
pub fn agent_cmd(exe: &Path, run: &str, id: u16, connect: &str, tls: Option<&Path>) -> std::process::Command {
    let mut c = procs::robot_command(exe, id);
    c.args(["agent", "--run", run, "--id", &id.to_string(), "--connect", connect]);
    if let Some(d) = tls {
        c.arg("--tls").arg(d);
    }
    c
}

/// Fail before anything starts if a certificate the run needs is missing.
fn check_tls(dir: Option<&Path>, who: impl Iterator<Item = Identity>) -> Result<(), String> {
    let Some(d) = dir else { return Ok(()) };
    let d = ikt_net::tls::TlsDir::new(d);
    for w in who {
        d.files(w)?;
    }
    Ok(())
}

/// Resources of the robot processes of a run.
#[derive(Clone, Copy, Debug, Default)]
pub struct ProcStats {
    /// How many robot processes.
    pub robots: usize,
    /// Largest resident set of any robot process (sampled every 0.5 s), KiB.
    pub max_rss_kib: u64,
    /// Mean of the robots' largest resident sets, KiB.
    pub mean_rss_kib: u64,
    /// CPU time (user + system) of all children, the world-server included, s.
    pub cpu_seconds_all: f64,
    /// CPU seconds a second that the robot processes took together while the
    /// ticks ran, their start-up (a zenoh session each) and their exit left
    /// out. None where `/proc` cannot say, or where a robot process was started again.
    pub robots_cpu_per_second: Option<f64>,
}

/// CPU time (user + system) a process has had so far, all its threads, the
/// ended ones too, s: `/proc/<pid>/stat`, in clock ticks (a hundredth of a
/// second: summed over many processes and a run of seconds, well under 1%).
pub fn cpu_seconds_of(pid: u32) -> Option<f64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    cpu_seconds_in_stat(&s)
}

/// utime + stime of a `/proc/<pid>/stat` line, s. The name in it (field 2,
/// in parentheses) may hold spaces and parentheses: fields are counted after its last `)`.
fn cpu_seconds_in_stat(stat: &str) -> Option<f64> {
    let mut after = stat.get(stat.rfind(')')? + 1..)?.split_whitespace();
    // Fields 14 and 15 of the line; the first after the name is field 3.
    let utime: u64 = after.nth(11)?.parse().ok()?;
    let stime: u64 = after.next()?.parse().ok()?;
    // SAFETY: sysconf only reads a constant of the system.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    (hz > 0).then(|| (utime + stime) as f64 / hz as f64)
}

/// The CPU time of all these processes so far; None unless every one can say.
pub fn cpu_seconds_of_all(pids: &[u32]) -> Option<f64> {
    pids.iter().map(|&p| cpu_seconds_of(p)).sum()
}

/// Samples of the robot processes' summed CPU time while the ticks run:
/// the first, and the last two (the last may already hold a robot's exit).
#[derive(Debug)]
struct CpuWindow {
    pids: Vec<u32>,
    first: (Instant, f64),
    before_last: Option<(Instant, f64)>,
    last: (Instant, f64),
}

impl CpuWindow {
    /// Take a sample of `pids`; false once no more can be taken: one could
    /// not be read (a robot has ended: the window ends at the samples before),
    /// or they are not the first sample's processes (one was started again,
    /// which the caller sees in its counts of restarts).
    fn sample(window: &mut Option<CpuWindow>, pids: Vec<u32>) -> bool {
        let Some(cpu) = cpu_seconds_of_all(&pids) else { return false };
        let now = (Instant::now(), cpu);
        match window {
            None => {
                *window = Some(CpuWindow { pids, first: now, before_last: None, last: now });
                true
            }
            Some(w) if w.pids == pids => {
                w.before_last = Some(w.last);
                w.last = now;
                true
            }
            Some(_) => false,
        }
    }

    /// CPU seconds a second from the first sample to the one before the last.
    fn per_second(&self) -> Option<f64> {
        let (t1, c1) = self.before_last?;
        let secs = (t1 - self.first.0).as_secs_f64();
        (secs > 0.0).then(|| (c1 - self.first.1) / secs)
    }
}

fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines().find_map(|l| l.strip_prefix("VmRSS:")).and_then(|v| v.split_whitespace().next()?.parse().ok())
}

/// CPU seconds used by this process's reaped children.
pub fn children_cpu_seconds() -> f64 {
    // SAFETY: getrusage writes into the struct we pass.
    unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_CHILDREN, &mut u);
        let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 / 1e6;
        t(u.ru_utime) + t(u.ru_stime)
    }
}

/// A trial as the world-server process and one process per robot, in three
/// roles: start every process ([`spawn_run`]), watch them until the world
/// ends ([`watch`]), then collect what the world wrote ([`collect`]).
pub fn run_processes(args: &RunArgs, exe: &Path, pb: &ProgressBar) -> Result<(Summary, ProcStats), String> {
    let cpu_before = children_cpu_seconds();
    let sc = load_scenario(&args.scenario_file(), args.seed, &args.sets)?;
    procs::install_signal_handlers();
    let mut run = spawn_run(args, exe, &sc, pb)?;
    let status = watch(&mut run, args, exe, &sc, pb)?;
    collect(run, status, pb, cpu_before)
}

/// The processes of a run and what is read from them while it goes.
pub struct Running {
    group: Group,
    /// Index of the first robot in `group` (before it: the world, the hubs).
    first_robot: usize,
    out: PathBuf,
    viewer: Option<crate::view::Viewer>,
    /// The world's progress, read from its stdout by `lines`.
    progress: Arc<Progress>,
    lines: std::thread::JoinHandle<()>,
    max_rss: Vec<u64>,
    /// What a robot process or a hub is started with again: the run's name,
    /// the world's endpoint, each hub's robots (`group.procs[1..]`), each robot's endpoint.
    run: String,
    world_ep: String,
    hub_ranges: Vec<std::ops::RangeInclusive<u16>>,
    robot_ep: Vec<String>,
    /// Times each robot process was started again, and the world's.
    respawns: Vec<u32>,
    restarts: u32,
    /// The robots' CPU while the ticks run, and whether it takes no more samples.
    cpu_window: Option<CpuWindow>,
    cpu_closed: bool,
}

/// Start the world-server (and wait for its READY line), the host hubs if
/// asked, the viewer if asked, then one process per robot.
pub fn spawn_run(args: &RunArgs, exe: &Path, sc: &Scenario, pb: &ProgressBar) -> Result<Running, String> {
    let run = &args.run.clone().unwrap_or_else(|| format!("ikt-{}-{}", std::process::id(), sc.seed));
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/{}-seed{}", sc.name, sc.seed)));
    let n = sc.robots.total() as u16;
    let ranges = match args.hosts {
        Some(k) => ikt_net::relay::split_ranges(n, k)?,
        None => vec![],
    };
    let hubs: Vec<Identity> = ranges.iter().map(|r| Identity::Hub(*r)).collect();
    check_tls(
        args.tls.as_deref(),
        [Identity::World].into_iter().chain((0..n).map(|r| Identity::Robot(RobotId(r)))).chain(hubs),
    )?;
    let security = Security::from_option(args.tls.as_deref(), Identity::World, None);
    // By default port 0: the world binds a free port and names it on its READY line.
    let listen = args.listen.clone().unwrap_or_else(|| ikt_net::config::loopback_any(&security));
    // The result folder is the world's to write; remove a stale summary so
    // that an old run cannot pass for this one.
    let _ = std::fs::remove_file(out.join("summary.json"));
    let mut group = Group::default();
    let mut wc = procs::command(exe);
    let scenario = if args.resume.is_some() { out.join("scenario.toml") } else { args.scenario_file() };
    wc.arg("world").arg(&scenario).args(["--run", run, "--listen", &listen, "--progress"]).arg("--out").arg(&out);
    wc.args(["--respawn", &args.respawn.to_string()]);
    if args.resume.is_some() {
        // The scenario as run already holds the seed and every override.
        wc.arg("--resume").arg(&out);
    } else {
        for s in &args.sets {
            wc.args(["--set", s]);
        }
        if args.view && sc.telemetry_every == 0 {
            wc.args(["--set", "telemetry_every=10"]);
        }
        if let Some(s) = args.seed {
            wc.args(["--seed", &s.to_string()]);
        }
    }
    if args.record {
        wc.arg("--record");
    }
    if let Some(d) = &args.tls {
        wc.arg("--tls").arg(d);
    }
    if !ranges.is_empty() {
        // The world knows each hub's robots before tick 0.
        let list: Vec<String> = ranges.iter().map(|r| r.to_string()).collect();
        wc.args(["--hub-ranges", &list.join(",")]);
    }
    let mut world = Proc::spawn("world-server".into(), wc, true).map_err(|e| format!("spawn world-server: {e}"))?;
    let stdout = world.take_stdout().ok_or("the world-server's output is not piped")?;
    group.procs.push(world);
    let (reader, listening) = procs::wait_for_line(stdout, "READY", Duration::from_secs(60), "the world-server")?;
    let ep = listening.into_iter().next().ok_or("the world-server listens on no endpoint")?;
    // With hubs: one `ikt host` per (simulated) machine, its robots connect to it.
    let mut robot_ep = vec![ep.clone(); n as usize];
    let mut hub_ranges = Vec::new();
    if let Some(k) = args.hosts {
        for range in ikt_net::relay::split(n, k)? {
            let (h, hep) = spawn_hub(exe, run, &ep, &range, args)?;
            group.procs.push(h);
            for r in range.clone() {
                robot_ep[r as usize] = hep.clone();
            }
            hub_ranges.push(range);
        }
    }
    let first_robot = group.procs.len();
    if args.listen.is_some() {
        // Asked for a listener (other clients will join): say where it is, port 0 resolved.
        eprintln!("world at {ep}");
    }
    let viewer = if args.view {
        let observer = Security::from_option(args.tls.as_deref(), Identity::Observer, None);
        let v = crate::view::start(Some(run), Some(&ep), None, args.view_port, &observer)?;
        // Said even by a quiet run: with --view-port 0 it is the only way to find the page.
        if pb.is_hidden() {
            eprintln!("viewer at {}", v.url);
        } else {
            pb.println(format!("viewer at {}", v.url));
        }
        Some(v)
    } else {
        None
    };
    for i in 0..n {
        let cmd = agent_cmd(exe, run, i, &robot_ep[i as usize], args.tls.as_deref());
        let p = Proc::spawn(format!("robot {i}"), cmd, false).map_err(|e| format!("spawn robot {i}: {e}"))?;
        group.procs.push(p);
    }
    // The world's progress: typed lines on its stdout.
    let progress = Arc::new(Progress::default());
    let p2 = progress.clone();
    let lines = std::thread::spawn(move || {
        for line in reader.lines().map_while(Result::ok) {
            if let Some(s) = ikt_world::barrier::ProgressLine::parse(&line) {
                p2.store(&s);
            }
        }
    });
    let max_rss = vec![0u64; group.procs.len()];
    let respawns = vec![0; n as usize];
    Ok(Running {
        group,
        first_robot,
        out,
        viewer,
        progress,
        lines,
        max_rss,
        run: run.clone(),
        world_ep: ep,
        hub_ranges,
        robot_ep,
        respawns,
        restarts: 0,
        cpu_window: None,
        cpu_closed: false,
    })
}

/// Start `ikt host` for `range` against the world at `ep`; wait for its
/// READY line. Returns the process and the endpoint its robots connect to.
fn spawn_hub(
    exe: &Path,
    run: &str,
    ep: &str,
    range: &std::ops::RangeInclusive<u16>,
    args: &RunArgs,
) -> Result<(Proc, String), String> {
    let label = format!("hub {}", range.start());
    let mut hc = procs::command(exe);
    hc.args(["host", "--run", run, "--connect", ep, "--no-robots", "--respawn", &args.respawn.to_string()]);
    hc.args(["--robots-from", &range.start().to_string(), "--robots-to", &range.end().to_string()]);
    if let Some(d) = &args.tls {
        hc.arg("--tls").arg(d);
    }
    let mut h = Proc::spawn(label.clone(), hc, true).map_err(|e| format!("spawn {label}: {e}"))?;
    let hout = h.take_stdout().ok_or("the hub's output is not piped")?;
    let (_, words) = procs::wait_for_line(hout, "READY", Duration::from_secs(60), &label)?;
    let hep = words.into_iter().next().ok_or(format!("{label} listens on no endpoint"))?;
    Ok((h, hep))
}

/// Watch the processes until the world-server exits (its status): the
/// progress bar, the robots' memory, a robot that dies (started again up to
/// `--respawn` times, the run rolling back to its last checkpoint; past that
/// said once, and the world goes on without it), a world-server that dies
/// (started again from the last checkpoint with every robot, `--restart`),
/// and Ctrl-C (the world ends first, so that it writes what it measured;
/// then every child is ended).
pub fn watch(
    r: &mut Running,
    args: &RunArgs,
    exe: &Path,
    sc: &Scenario,
    pb: &ProgressBar,
) -> Result<std::process::ExitStatus, String> {
    let mut reported = vec![false; r.group.procs.len()];
    let mut polls = 0u64;
    loop {
        if polls.is_multiple_of(10) {
            for (i, p) in r.group.procs.iter().enumerate().skip(r.first_robot) {
                r.max_rss[i] = r.max_rss[i].max(rss_kib(p.pid()).unwrap_or(0));
            }
            // From tick 1 (every robot past its start-up) until the world's
            // progress says the last tick (the line may be 250 ms old: the
            // window ends a sample earlier, before any robot's exit).
            let tick = r.progress.tick.load(Ordering::Relaxed);
            if !r.cpu_closed && tick >= 1 && tick < sc.ticks {
                let pids = r.group.procs[r.first_robot..].iter().map(Proc::pid).collect();
                r.cpu_closed = !CpuWindow::sample(&mut r.cpu_window, pids);
            }
        }
        polls += 1;
        if procs::interrupted() {
            r.group.procs[0].terminate();
            let end = Instant::now() + Duration::from_secs(15);
            while r.group.procs[0].poll().is_none() && Instant::now() < end {
                std::thread::sleep(Duration::from_millis(20));
            }
            r.group.kill_all();
            let tick = r.progress.tick.load(Ordering::Relaxed);
            let out = r.out.display();
            let hint = resume_hint(&r.out);
            return Err(if r.out.join("summary.json").exists() {
                format!("interrupted near tick {tick}: what was measured is in {out}/ (summary.json says \"complete\": false); every child process was ended{hint}")
            } else {
                format!("interrupted near tick {tick}: the world-server wrote no summary; rows so far are in {out}/timeseries.csv; every child process was ended{hint}")
            });
        }
        if let Some(s) = r.group.procs[0].poll() {
            if s.success() || r.restarts >= args.restart || r.out.join("summary.json").exists() {
                return Ok(s);
            }
            // The world died: everything again from its last checkpoint (or from the start).
            let restarts = r.restarts + 1;
            pb.println(format!("warning: the world-server exited: {s}; starting the run again from its last checkpoint ({restarts} of {})", args.restart));
            r.group.kill_all();
            let resume = r.out.join(ikt_world::checkpoint::FILE).exists().then(|| r.out.clone());
            let again = RunArgs { resume, out: Some(r.out.clone()), run: Some(r.run.clone()), ..args.clone() };
            let fresh = spawn_run(&again, exe, sc, pb)?;
            let old = std::mem::replace(r, fresh);
            r.restarts = restarts;
            drop(old);
            reported = vec![false; r.group.procs.len()];
            continue;
        }
        // A hub that died took its robots' links with it: the hub again, then its robots.
        for k in 0..r.hub_ranges.len() {
            let Some(s) = r.group.procs[1 + k].poll() else { continue };
            let range = r.hub_ranges[k].clone();
            if s.success() || range.clone().all(|x| r.respawns[x as usize] >= args.respawn) {
                continue;
            }
            pb.println(format!("warning: hub {} exited: {s}; started again with its robots", range.start()));
            let (h, hep) = spawn_hub(exe, &r.run, &r.world_ep, &range, args)?;
            r.group.procs[1 + k] = h;
            for x in range {
                let i = r.first_robot + x as usize;
                r.group.procs[i].kill();
                r.robot_ep[x as usize] = hep.clone();
                if r.respawns[x as usize] < args.respawn {
                    r.respawns[x as usize] += 1;
                    let cmd = agent_cmd(exe, &r.run, x, &hep, args.tls.as_deref());
                    match Proc::spawn(format!("robot {x}"), cmd, false) {
                        Ok(p) => r.group.procs[i] = p,
                        Err(e) => pb.println(format!("warning: cannot start robot {x} again: {e}")),
                    }
                }
            }
        }
        for i in r.first_robot..r.group.procs.len() {
            let robot = i - r.first_robot;
            let Some(s) = r.group.procs[i].poll() else { continue };
            if s.success() || r.respawns[robot] >= args.respawn {
                continue;
            }
            r.respawns[robot] += 1;
            pb.println(format!(
                "warning: robot {robot} (pid {}) exited: {s}; started again ({} of {}), the run rolls back to its last checkpoint",
                r.group.procs[i].pid(),
                r.respawns[robot],
                args.respawn
            ));
            let cmd = agent_cmd(exe, &r.run, robot as u16, &r.robot_ep[robot], args.tls.as_deref());
            match Proc::spawn(format!("robot {robot}"), cmd, false) {
                Ok(p) => r.group.procs[i] = p,
                Err(e) => pb.println(format!("warning: cannot start robot {robot} again: {e}")),
            }
        }
        for (i, p) in r.group.procs.iter_mut().enumerate().skip(1) {
            if let Some(s) = p.poll() {
                if !reported[i] && !s.success() {
                    reported[i] = true;
                    pb.println(format!(
                        "warning: {} (pid {}) exited: {s}; the world goes on without it",
                        p.label,
                        p.pid()
                    ));
                }
            }
        }
        watch_progress(&r.progress, pb);
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// After the world-server exited: let the robots end, keep the viewer up
/// for a person at a terminal, then read the summary the world wrote.
pub fn collect(
    mut r: Running,
    status: std::process::ExitStatus,
    pb: &ProgressBar,
    cpu_before: f64,
) -> Result<(Summary, ProcStats), String> {
    // Robots end by themselves after the final sample; give them a moment.
    r.group.wait_all(Duration::from_secs(10));
    if let Some(v) = &r.viewer {
        use std::io::IsTerminal;
        if std::io::stdin().is_terminal() {
            pb.println(format!("the run is over; the viewer stays at {} until Ctrl-C", v.url));
            while !procs::interrupted() {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    let _ = r.lines.join();
    let out = &r.out;
    if !status.success() {
        let rows = std::fs::read_to_string(out.join("timeseries.csv")).map(|t| t.lines().count().saturating_sub(1));
        let kept = match rows {
            Ok(n) => format!("{n} time-series rows (every 100 ticks) it wrote are in {}/timeseries.csv", out.display()),
            Err(_) => "it wrote no time series".to_string(),
        };
        return Err(format!("the world-server failed ({status}); {kept}; see its messages above"));
    }
    let text = std::fs::read_to_string(out.join("summary.json")).map_err(|e| format!("{}: {e}", out.display()))?;
    let robots = r.max_rss.len() - r.first_robot;
    let stats = ProcStats {
        robots,
        max_rss_kib: r.max_rss[r.first_robot..].iter().copied().max().unwrap_or(0),
        mean_rss_kib: r.max_rss[r.first_robot..].iter().sum::<u64>() / robots.max(1) as u64,
        cpu_seconds_all: children_cpu_seconds() - cpu_before,
        robots_cpu_per_second: if r.restarts > 0 || r.respawns.iter().any(|&k| k > 0) {
            None
        } else {
            r.cpu_window.as_ref().and_then(CpuWindow::per_second)
        },
    };
    Ok((serde_json::from_str(&text).map_err(|e| e.to_string())?, stats))
}

fn robots_only(args: &RunArgs, exe: &Path, sc: &Scenario, run: &str, connect: &str) -> Result<i32, String> {
    procs::install_signal_handlers();
    let n = sc.robots.total() as u16;
    let from = args.robots_from.unwrap_or(0);
    let to = args.robots_to.unwrap_or(n.saturating_sub(1));
    if from > to || to >= n {
        return Err(format!("--robots-from {from} --robots-to {to}: the scenario has robots 0..={}", n - 1));
    }
    if args.run.is_none() {
        return Err("--connect needs --run NAME, the same run name as the world-server's".into());
    }
    check_tls(args.tls.as_deref(), (from..=to).map(|r| Identity::Robot(RobotId(r))))?;
    let mut group = Group::default();
    for i in from..=to {
        let cmd = agent_cmd(exe, run, i, connect, args.tls.as_deref());
        group.procs.push(Proc::spawn(format!("robot {i}"), cmd, false).map_err(|e| e.to_string())?);
    }
    if !args.quiet {
        eprintln!("started robots {from}..={to} of run {run:?} against {connect}");
    }
    let mut failed = 0;
    loop {
        if procs::interrupted() {
            group.kill_all();
            return Err("interrupted: every child process was ended".into());
        }
        if group.procs.iter_mut().all(|p| p.poll().is_some()) {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    for p in &mut group.procs {
        if let Some(s) = p.poll() {
            if !s.success() {
                failed += 1;
                eprintln!("{} exited: {s}", p.label);
            }
        }
    }
    if !args.quiet {
        eprintln!("robots {from}..={to}: {} finished, {failed} failed", (to - from + 1) as usize - failed);
    }
    Ok(if failed == 0 { 0 } else { 1 })
}

/// The summary printed at the end of `ikt run`.
pub fn print_summary(s: &Summary, layout: &str, out: &Path, wall: f64) {
    let done = match s.completed_tick {
        Some(t) => format!("(all collected at tick {t})"),
        None => "(not all collected)".into(),
    };
    let dead = if s.dead_robots.is_empty() { "none".to_string() } else { format!("{:?}", s.dead_robots) };
    let c = &s.collected;
    let n = &s.counters;
    let l = s.knowledge_levels;
    println!("IKT-BT run {:?} · {} · seed {} · {} robots · {layout}", s.name, s.modality, s.seed, s.robots);
    println!("  ticks run         {} {done}", s.ticks_run);
    println!(
        "  collected         {}/{} (red {}, green {}, yellow {}, blue {})",
        c.total, s.targets, c.red, c.green, c.yellow, c.blue
    );
    println!(
        "  queries           {} · responses {} · effective {} (EQ {:.1} %)",
        n.queries, n.responses, n.effective_queries, s.eq_percent
    );
    println!(
        "  updates           query {} · eavesdrop {} · buffer {} · total {}",
        n.updates_query, n.updates_eavesdrop, n.updates_buffer, n.updates_total
    );
    println!("  knowledge levels  0:{} 1:{} 2:{} 3:{} 4:{}", l[0], l[1], l[2], l[3], l[4]);
    println!("  radio             sent {} · heard {} · {} bytes", n.radio_sent, n.radio_heard, n.radio_bytes);
    println!(
        "  faults            dead robots {dead} · missed deadlines {} · missing radio {} · decode errors {} · rejected knowledge {}",
        n.deadline_misses, n.missing_radio, n.decode_errors, n.rejected_knowledge
    );
    println!(
        "  speed             {:.0} ticks/s ({:.2} s of ticks, {:.2} s joining before tick 0, {wall:.2} s in all)",
        s.ticks_per_second, s.wall_seconds, s.world.startup_seconds
    );
    let rc = &s.recovered;
    if rc.rollbacks > 0 || rc.resumed_from.is_some() {
        let resumed = rc.resumed_from.map(|t| format!("resumed from tick {t} · ")).unwrap_or_default();
        println!(
            "  recovered         {resumed}{} rollback(s) for robots {:?} · {} ticks run again · {:.1} s waiting",
            rc.rollbacks, rc.respawned, rc.ticks_replayed, rc.waited_seconds
        );
    }
    if rc.checkpoints > 0 {
        println!(
            "  checkpoints       {} of {} KiB (the last removed once the run finished)",
            rc.checkpoints,
            rc.checkpoint_bytes / 1024
        );
    }
    println!(
        "  world             {:.1} messages a tick · {:.3} ms CPU a tick (its process)",
        s.world.messages_per_tick, s.world.cpu_ms_per_tick
    );
    println!("  results           {}/", out.display());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stat_line_gives_user_and_system_time_whatever_the_name() {
        // SAFETY: sysconf only reads a constant of the system.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
        // Fields 14 and 15 (utime, stime) are 250 and 50; the name holds a space and a ")".
        let line = "4242 (ikt (a) b) S 1 4242 4242 0 -1 4194560 100 0 0 0 250 50 0 0 20 0 9 0 100 1000 200";
        assert_eq!(cpu_seconds_in_stat(line), Some(300.0 / hz));
        assert_eq!(cpu_seconds_in_stat("4242 (short) S 1 2"), None, "too few fields");
        assert_eq!(cpu_seconds_in_stat("no name at all"), None);
        assert_eq!(cpu_seconds_in_stat(""), None);
    }

    #[test]
    fn a_process_cpu_time_is_read_and_every_pid_must_answer() {
        let me = std::process::id();
        let t0 = cpu_seconds_of(me).expect("this process's stat");
        // Spin until it counts 50 ms more (however busy the machine), for at most 20 s.
        let until = Instant::now() + Duration::from_secs(20);
        let mut x = 0u64;
        while cpu_seconds_of(me).expect("again") < t0 + 0.05 && Instant::now() < until {
            for _ in 0..100_000 {
                x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
            }
        }
        assert!(cpu_seconds_of(me).expect("again") >= t0 + 0.05, "spinning counted");
        // A pid that is not there (the kernel's limit is below u32::MAX) makes the sum unknown.
        assert_eq!(cpu_seconds_of_all(&[me, u32::MAX]), None);
        assert!(cpu_seconds_of_all(&[me, me]).is_some());
    }

    #[test]
    fn the_cpu_window_runs_from_the_first_sample_to_the_one_before_the_last() {
        let t = Instant::now();
        let at = |ms: u64, cpu: f64| (t + Duration::from_millis(ms), cpu);
        let mut w = CpuWindow { pids: vec![1], first: at(0, 1.0), before_last: None, last: at(0, 1.0) };
        assert_eq!(w.per_second(), None, "one sample: no window");
        w.before_last = Some(at(0, 1.0));
        assert_eq!(w.per_second(), None, "no time between them");
        w.before_last = Some(at(2000, 4.0));
        w.last = at(2500, 100.0); // may hold an exit: left out
        assert!((w.per_second().unwrap() - 1.5).abs() < 1e-9);
        // Other processes than the first sample's: no more samples.
        let mut some = Some(w);
        assert!(!CpuWindow::sample(&mut some, vec![std::process::id()]));
        let mut none = None;
        assert!(CpuWindow::sample(&mut none, vec![std::process::id()]));
        assert!(CpuWindow::sample(&mut none, vec![std::process::id()]));
        assert!(none.unwrap().before_last.is_some());
    }
}
