//! `ikt bench`: in one run on this machine, (a) the full simulator with one
//! process per robot over zenoh, (b) a bare zenoh lockstep round trip with
//! the same number of processes and the same configuration (the world puts
//! one ~100-byte sample per robot and waits for every reply), their ratio,
//! and the single-process layouts.

pub mod checkpoint;
pub mod hubs;
pub mod scale;

use crate::inproc::MemOptions;
use crate::procs::{self, Group, Proc};
use crate::runcmd::{self, Layout, RunArgs, TransportKind};
use ikt_net::config::{loopback_any, Endpoints, Role, Security};
use ikt_net::parallel::Pool;
use ikt_net::transport::{Publisher, Transport};
use ikt_net::zenoh_transport::ZenohTransport;
use ikt_wire::keys::{Key, Keys, Pattern, Presence, RunName};
use ikt_wire::RobotId;
use indicatif::ProgressBar;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug, Clone)]
/// `ikt bench`: the simulator against a bare zenoh lockstep, measured in one run.
pub struct BenchArgs {
    /// Robots (processes) in both measurements
    #[arg(long, default_value_t = 40)]
    pub robots: u16,
    /// Ticks per measurement
    #[arg(long, default_value_t = 5000)]
    pub ticks: u64,
    /// Also write the figures as JSON here
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Skip the single-process layouts
    #[arg(long)]
    pub only_processes: bool,
    /// Also measure the cost of --tls: the simulator with and without it,
    /// alternated, best of two each (development certificates in a temp dir)
    #[arg(long)]
    pub tls: bool,
    /// Measure scaling instead: the fast layout at 40..10 000 robots and robot
    /// processes at 40..400 against a bare lockstep; CSV and PNG into --out
    #[arg(long)]
    pub scale: bool,
    /// Robot counts of the fast layout (with --scale)
    #[arg(long, value_delimiter = ',', default_value = "40,400,1000,4000,10000")]
    pub fast_sizes: Vec<u32>,
    /// Robot process counts (with --scale; the flag with no value: none)
    #[arg(long, value_delimiter = ',', num_args = 0.., default_value = "40,200,400")]
    pub process_sizes: Vec<u32>,
    /// Pairs of one-thread and every-core runs per fast-layout size (with
    /// --scale; alternated, the median pair's figures reported)
    #[arg(long, default_value_t = 3)]
    pub pairs: usize,
    /// Where --scale writes fast.csv, processes.csv and scale.png (--hubs: hubs.csv, hubs.png)
    #[arg(long, default_value = "results/scale")]
    pub out: PathBuf,
    /// Measure host hubs instead: robot processes at --hub-sizes, each size
    /// direct and through --hub-count hubs, the world's messages and CPU per tick
    #[arg(long)]
    pub hubs: bool,
    /// Robot process counts (with --hubs)
    #[arg(long, value_delimiter = ',', default_value = "40,200,400,1000,1500")]
    pub hub_sizes: Vec<u32>,
    /// Host hubs of the hub runs (with --hubs)
    #[arg(long, default_value_t = 3)]
    pub hub_count: u16,
    /// Measure checkpoints instead: their cost in ticks/s at the default
    /// interval (alternated pairs, fast layout and processes), their size,
    /// and the seconds a killed robot process or world-server costs
    #[arg(long)]
    pub checkpoint: bool,
    /// Runs killed and undisturbed per kind of fault (with --checkpoint)
    #[arg(long, default_value_t = 10)]
    pub recoveries: usize,
}

#[derive(clap::Args, Debug, Clone)]
/// A bare lockstep echo robot (internal, spawned by `ikt bench`).
pub struct EchoArgs {
    #[arg(long)]
    /// Run name
    pub run: String,
    #[arg(long)]
    /// Robot id
    pub id: u16,
    #[arg(long)]
    /// Endpoint of the bench's world
    pub connect: String,
}

/// A robot of the bare lockstep: answers every sample with a copy of it.
pub fn echo(a: &EchoArgs) -> i32 {
    let run = || -> Result<(), String> {
        let keys = Keys::new(RunName::new(&a.run)?);
        let t = Arc::new(
            ZenohTransport::open(
                keys,
                Role::Client,
                &Endpoints { listen: vec![], connect: vec![a.connect.clone()] },
                &Security::Plain,
            )
            .map_err(|e| e.to_string())?,
        );
        let id = RobotId(a.id);
        let done = Arc::new((Mutex::new(false), Condvar::new()));
        let act = t.publisher(Key::Act(id)).map_err(|e| e.to_string())?;
        let _s = t
            .subscribe(Pattern::Exact(Key::Sense(id)), Box::new(move |_, p| act.put(p.to_vec().into())))
            .map_err(|e| e.to_string())?;
        let d2 = done.clone();
        let _w = t
            .watch_presence(Box::new(move |who, alive| {
                if who == Presence::World && !alive {
                    *d2.0.lock().unwrap_or_else(|e| e.into_inner()) = true;
                    d2.1.notify_all();
                }
            }))
            .map_err(|e| e.to_string())?;
        let _tok = t.declare_presence(Presence::Robot(id)).map_err(|e| e.to_string())?;
        let mut g = done.0.lock().unwrap_or_else(|e| e.into_inner());
        let end = Instant::now() + Duration::from_secs(3600);
        while !*g && Instant::now() < end {
            g = done.1.wait_timeout(g, Duration::from_secs(1)).unwrap_or_else(|e| e.into_inner()).0;
        }
        Ok(())
    };
    match run() {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("echo {}: {e}", a.id);
            2
        }
    }
}

/// What the bare lockstep measured.
#[derive(Clone, Copy, Debug)]
pub struct Bare {
    /// Ticks per second.
    pub ticks_per_second: f64,
    /// CPU time of an echo process per tick, µs, from the first sample to the
    /// last reply (start-up included where `/proc` cannot say: `echo_startup_ms` is None).
    pub echo_cpu_us: f64,
    /// CPU time of an echo process outside the ticks (start-up and exit), ms;
    /// None where `/proc` could not say, and `echo_cpu_us` holds it too.
    pub echo_startup_ms: Option<f64>,
    /// CPU time of the bare world (this process) per tick, µs, from the first
    /// sample to the last reply.
    pub world_cpu_us: f64,
}

/// The bare lockstep world: `ticks` ticks with `n` echo processes.
pub fn bare_lockstep(exe: &Path, n: u16, ticks: u64) -> Result<Bare, String> {
    let cpu_before = runcmd::children_cpu_seconds();
    let run = format!("bare-{}", std::process::id());
    let keys = Keys::new(RunName::new(&run)?);
    let t = Arc::new(
        ZenohTransport::open(
            keys,
            Role::Router,
            &Endpoints { listen: vec![loopback_any(&Security::Plain)], connect: vec![] },
            &Security::Plain,
        )
        .map_err(|e| e.to_string())?,
    );
    let ep = t.endpoint().map_err(|e| e.to_string())?;
    let present = Arc::new(AtomicUsize::new(0));
    let p2 = present.clone();
    let _w = t
        .watch_presence(Box::new(move |who, alive| {
            if matches!(who, Presence::Robot(_)) && alive {
                p2.fetch_add(1, Ordering::SeqCst);
            }
        }))
        .map_err(|e| e.to_string())?;
    let _tok = t.declare_presence(Presence::World).map_err(|e| e.to_string())?;
    let sense: Arc<Vec<Publisher>> = Arc::new(
        (0..n).map(|i| t.publisher(Key::Sense(RobotId(i)))).collect::<Result<_, _>>().map_err(|e| e.to_string())?,
    );
    let replies = Arc::new(AtomicUsize::new(0));
    let tick = Arc::new(AtomicU64::new(0));
    let end = Arc::new((Mutex::new(None::<Instant>), Condvar::new()));
    let sample = vec![0x5au8; 100];
    let mut subs = Vec::new();
    for i in 0..n {
        let (p2, r2, k2, e2, s2) = (sense.clone(), replies.clone(), tick.clone(), end.clone(), sample.clone());
        subs.push(
            t.subscribe(
                Pattern::Exact(Key::Act(RobotId(i))),
                Box::new(move |_, _| {
                    if r2.fetch_add(1, Ordering::SeqCst) + 1 == n as usize {
                        r2.store(0, Ordering::SeqCst);
                        let k = k2.fetch_add(1, Ordering::SeqCst) + 1;
                        if k >= ticks {
                            *e2.0.lock().unwrap_or_else(|e| e.into_inner()) = Some(Instant::now());
                            e2.1.notify_all();
                        } else {
                            for p in p2.iter() {
                                p.put(s2.clone().into());
                            }
                        }
                    }
                }),
            )
            .map_err(|e| e.to_string())?,
        );
    }
    let mut group = Group::default();
    for i in 0..n {
        let mut c = procs::robot_command(exe, i);
        c.args(["echo", "--run", &run, "--id", &i.to_string(), "--connect", &ep]);
        group.procs.push(Proc::spawn(format!("echo {i}"), c, false).map_err(|e| e.to_string())?);
    }
    let wait_until = Instant::now() + Duration::from_secs(120);
    while present.load(Ordering::SeqCst) < n as usize {
        if Instant::now() > wait_until {
            return Err("echo robots did not appear".into());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let pids: Vec<u32> = group.procs.iter().map(Proc::pid).collect();
    let echo_cpu_at_start = runcmd::cpu_seconds_of_all(&pids);
    let start = Instant::now();
    let world_cpu_before = ikt_world::metrics::process_cpu_seconds();
    for p in sense.iter() {
        p.put(sample.clone().into());
    }
    let mut g = end.0.lock().unwrap_or_else(|e| e.into_inner());
    while g.is_none() {
        let (ng, to) = end.1.wait_timeout(g, Duration::from_secs(600)).unwrap_or_else(|e| e.into_inner());
        g = ng;
        if to.timed_out() {
            return Err("bare lockstep stalled".into());
        }
    }
    let secs = (g.expect("set") - start).as_secs_f64();
    let world_cpu = ikt_world::metrics::process_cpu_seconds() - world_cpu_before;
    // Every echo is still there (waiting for a next sample): their CPU of the ticks alone.
    let echo_cpu_in_ticks = echo_cpu_at_start.zip(runcmd::cpu_seconds_of_all(&pids)).map(|(a, b)| b - a);
    drop(g);
    drop(subs);
    drop(_tok);
    group.wait_all(Duration::from_secs(5));
    t.close();
    let echo_cpu_all = runcmd::children_cpu_seconds() - cpu_before;
    let echo_cpu = echo_cpu_in_ticks.unwrap_or(echo_cpu_all);
    Ok(Bare {
        echo_startup_ms: echo_cpu_in_ticks.map(|c| (echo_cpu_all - c) / n as f64 * 1e3),
        ticks_per_second: ticks as f64 / secs,
        echo_cpu_us: echo_cpu / n as f64 / ticks as f64 * 1e6,
        world_cpu_us: world_cpu / ticks as f64 * 1e6,
    })
}

fn bench_scenario(dir: &Path, robots: u16, ticks: u64) -> Result<PathBuf, String> {
    let text = format!(
        "name = \"bench\"\nseed = 7\nticks = {ticks}\nstop_when_collected = false\nmodality = \"EU\"\n[robots]\nignorant = {}\nmulti = 1\n",
        robots.saturating_sub(1)
    );
    let p = dir.join("bench.toml");
    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    std::fs::write(&p, text).map_err(|e| e.to_string())?;
    Ok(p)
}

/// `ikt bench`: print the figures; exit status 0 on success.
pub fn main(a: &BenchArgs, exe: &Path) -> i32 {
    match bench(a, exe) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("ikt bench: {e}");
            2
        }
    }
}

fn bench(a: &BenchArgs, exe: &Path) -> Result<(), String> {
    // The same zenoh runtime as the child processes get (before any session opens).
    ikt_net::config::default_zenoh_runtime();
    if a.scale {
        return scale::run(exe, &a.out, &a.fast_sizes, &a.process_sizes, a.pairs);
    }
    if a.hubs {
        return hubs::run(exe, &a.out, &a.hub_sizes, a.hub_count);
    }
    if a.checkpoint {
        return checkpoint::run(exe, a.robots, a.pairs.max(1), a.recoveries, a.json.as_deref());
    }
    let dir = std::env::temp_dir().join(format!("ikt-bench-{}", std::process::id()));
    let scen = bench_scenario(&dir, a.robots, a.ticks)?;
    let args = |layout, transport| RunArgs {
        layout,
        transport,
        ..RunArgs::quiet(scen.clone(), dir.join("out"), format!("bench-{}", std::process::id()))
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("ikt bench: {} robots, {} ticks per measurement, {cores} cores", a.robots, a.ticks);
    let (sim, st) = runcmd::run_processes(&args(Layout::Processes, TransportKind::Zenoh), exe, &ProgressBar::hidden())?;
    let sim_tps = sim.ticks_per_second;
    println!("(a) simulator, {} robot processes over zenoh      {:>9.0} ticks/s", a.robots, sim_tps);
    // The world's CPU from tick 0 on (its summary). The robots' while the
    // ticks ran, where `/proc` says; else all of theirs, start-up and the
    // world's start-up included.
    let ticks = sim.ticks_run.max(1) as f64;
    let world_cpu_us = sim.world.cpu_seconds / ticks * 1e6;
    let n = f64::from(a.robots.max(1));
    let cpu_per_robot_tick_us = match st.robots_cpu_per_second {
        Some(c) => c / sim.ticks_per_second.max(1e-9) / n * 1e6,
        None => (st.cpu_seconds_all - sim.world.cpu_seconds).max(0.0) / n / ticks * 1e6,
    };
    let in_ticks = |yes: bool| if yes { "" } else { " (start-up included: /proc could not say)" };
    println!(
        "    per robot process: max RSS {:.1} MB, mean {:.1} MB; CPU {:.1} µs per process per tick{}",
        st.max_rss_kib as f64 / 1024.0,
        st.mean_rss_kib as f64 / 1024.0,
        cpu_per_robot_tick_us,
        in_ticks(st.robots_cpu_per_second.is_some())
    );
    println!("    the world-server: CPU {world_cpu_us:.0} µs per tick");
    let b = bare_lockstep(exe, a.robots, a.ticks)?;
    let bare = b.ticks_per_second;
    println!("(b) bare zenoh lockstep, {} processes             {:>9.0} ticks/s", a.robots, bare);
    println!(
        "    per echo process: CPU {:.1} µs per process per tick{}",
        b.echo_cpu_us,
        in_ticks(b.echo_startup_ms.is_some())
    );
    if let Some(ms) = b.echo_startup_ms {
        println!("    (and {ms:.1} ms of CPU a process outside the ticks: start-up and exit)");
    }
    println!("    the bare world: CPU {:.0} µs per tick", b.world_cpu_us);
    println!("(a)/(b)                                            {:>9.2}", sim_tps / bare);
    // Both CPU-bound on the same cores: ticks/s go as the inverse of the CPU a tick costs in all.
    let predicted = (n * b.echo_cpu_us + b.world_cpu_us) / (n * cpu_per_robot_tick_us + world_cpu_us).max(1e-9);
    let robot_over_echo = cpu_per_robot_tick_us / b.echo_cpu_us.max(1e-9);
    // What the prediction assumes: both keep the cores as busy. Where the
    // simulator keeps them less busy, its ticks wait on something else than
    // CPU (the one world process's serial part).
    let busy_sim = (n * cpu_per_robot_tick_us + world_cpu_us) * sim_tps / 1e6;
    let busy_bare = (n * b.echo_cpu_us + b.world_cpu_us) * bare / 1e6;
    println!("    cores kept busy by the processes: (a) {busy_sim:.2}, (b) {busy_bare:.2} of {cores}");
    let verdict = |ok: bool| if ok { "met" } else { "not met" };
    println!("goals, against this run's own ceilings:");
    println!(
        "  (a)/(b) {:.2}; the CPU-sum prediction {predicted:.2}; goal >= 0.97 x prediction = {:.2}: {}",
        sim_tps / bare,
        0.97 * predicted,
        verdict(sim_tps / bare >= 0.97 * predicted)
    );
    println!(
        "  robot / echo process CPU per tick {robot_over_echo:.2}; goal <= 1.10: {}",
        verdict(robot_over_echo <= 1.10)
    );
    let mut tls_tps = None;
    let mut plain_best = sim_tps;
    if a.tls {
        let certs = dir.join("certs");
        crate::certs::write(&crate::certs::CertsArgs {
            dir: certs.clone(),
            robots: a.robots,
            hosts: vec![],
            hubs: vec![],
        })?;
        let secure = RunArgs { tls: Some(certs), ..args(Layout::Processes, TransportKind::Zenoh) };
        let mut best = 0f64;
        for round in 0..2 {
            let (s, _) = runcmd::run_processes(&secure, exe, &ProgressBar::hidden())?;
            best = best.max(s.ticks_per_second);
            if round == 0 {
                let (s, _) =
                    runcmd::run_processes(&args(Layout::Processes, TransportKind::Zenoh), exe, &ProgressBar::hidden())?;
                plain_best = plain_best.max(s.ticks_per_second);
            }
        }
        println!("(e) simulator, {} robot processes, --tls           {:>9.0} ticks/s", a.robots, best);
        println!("    plain, best of two                              {:>9.0} ticks/s", plain_best);
        println!("(e)/plain                                          {:>9.2}", best / plain_best);
        tls_tps = Some(best);
    }
    let mut tasks_tps = None;
    let mut mem_tps = None;
    let mut mem_threads_tps = None;
    if !a.only_processes {
        let sc = runcmd::load_scenario(&scen, None, &[])?;
        let r = runcmd::run_in_process(
            sc.clone(),
            &format!("bench-t-{}", std::process::id()),
            TransportKind::Zenoh,
            &ProgressBar::hidden(),
        )?;
        println!("(c) simulator, tasks over zenoh, one process      {:>9.0} ticks/s", r.summary.ticks_per_second);
        tasks_tps = Some(r.summary.ticks_per_second);
        let mut sc_long = sc.clone();
        sc_long.ticks = a.ticks.max(20_000);
        let r = runcmd::run_in_process(sc_long.clone(), "bench-m", TransportKind::Mem, &ProgressBar::hidden())?;
        println!("(d) simulator, in-memory bus, one thread          {:>9.0} ticks/s", r.summary.ticks_per_second);
        mem_tps = Some(r.summary.ticks_per_second);
        if cores > 1 {
            let mo = MemOptions { record: None, pool: Pool::new(cores)?, hosts: 0, ..Default::default() };
            let rn = runcmd::run_in_process_with(sc_long, "bench-mn", TransportKind::Mem, mo, &ProgressBar::hidden())?;
            let tps = rn.summary.ticks_per_second;
            println!("    in-memory bus, {cores} threads                    {tps:>9.0} ticks/s");
            println!("    {cores} threads / one thread                      {:>9.2}", tps / r.summary.ticks_per_second);
            mem_threads_tps = Some(tps);
        }
    }
    if let Some(p) = &a.json {
        let j = serde_json::json!({
            "robots": a.robots, "ticks": a.ticks, "cores": cores,
            "simulator_processes_tps": sim_tps, "bare_lockstep_tps": bare, "ratio": sim_tps / bare,
            "cpu_sum_prediction": predicted, "robot_over_echo_cpu": robot_over_echo,
            "cores_busy_simulator": busy_sim, "cores_busy_bare": busy_bare,
            "simulator_tasks_tps": tasks_tps, "simulator_mem_tps": mem_tps, "simulator_mem_threads_tps": mem_threads_tps,
            "simulator_processes_tls_tps": tls_tps, "simulator_processes_plain_best_tps": plain_best,
            "robot_max_rss_kib": st.max_rss_kib, "robot_mean_rss_kib": st.mean_rss_kib,
            "cpu_us_per_process_tick": cpu_per_robot_tick_us,
            "bare_cpu_us_per_process_tick": b.echo_cpu_us, "bare_startup_ms_per_process": b.echo_startup_ms,
            "world_cpu_us_per_tick": world_cpu_us, "bare_world_cpu_us_per_tick": b.world_cpu_us,
        });
        std::fs::write(p, serde_json::to_vec_pretty(&j).expect("json")).map_err(|e| e.to_string())?;
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
