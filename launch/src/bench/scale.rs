//! `ikt bench --scale`: how the simulator scales with the number of robots,
//! measured in one run. The fast layout (in-memory bus, one thread) from 40 to
//! 10 000 robots at the paper's density, each size in a fresh process so its
//! peak memory is its own; and robot processes over zenoh from 40 to 400
//! against a bare zenoh lockstep with the same process count, alternated.

use crate::bench;
use crate::machine;
use crate::runcmd::{self, RunArgs};
use ikt_world::scenario::Scenario;
use indicatif::ProgressBar;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The paper's set-up for `n` robots at the paper's density: arena, spawn
/// square and zones scaled by sqrt(n / 40), targets by n / 40 (one Multi-target robot).
pub fn scaled_scenario(n: u32, ticks: u64) -> Result<Scenario, String> {
    let k = (n as f64 / 40.0).sqrt();
    let targets = ((25.0 * n as f64 / 40.0).round() as u32).max(1);
    let text = format!(
        "name = \"scale-{n}\"\nseed = 7\nticks = {ticks}\nstop_when_collected = false\nmodality = \"EU\"\n\
         [robots]\nignorant = {}\nmulti = 1\n\
         [targets]\nred = {targets}\ngreen = {targets}\nyellow = {targets}\nblue = {targets}\n\
         [arena]\nwidth = {w}\nheight = {w}\nspawn_side = {s}\nzone_side = {z}\nzone_offset = {o}\n",
        n - 1,
        w = 2667.0 * k,
        s = 1333.0 * k,
        z = 333.0 * k,
        o = 933.0 * k,
    );
    Scenario::from_toml(&text, &[]).map_err(|e| e.to_string())
}

fn one() -> usize {
    1
}

/// One size of the fast layout, as printed by `ikt scale-point` (JSON).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FastPoint {
    /// Robots.
    pub robots: u32,
    /// Threads of the in-memory bus.
    #[serde(default = "one")]
    pub threads: usize,
    /// Ticks run.
    pub ticks: u64,
    /// Ticks per second after the first tenth of the run (the warm-up:
    /// first allocations and cold caches weigh on a short run of many robots).
    pub ticks_per_second: f64,
    /// Ticks per second over the whole run, warm-up included.
    #[serde(default)]
    pub run_ticks_per_second: f64,
    /// Robot steps (robots × ticks) per second, after the warm-up.
    pub robot_steps_per_second: f64,
    /// Peak resident memory of the process, and what it adds per robot over an empty process.
    pub peak_rss_kib: u64,
    /// KiB per robot over an empty run.
    pub kib_per_robot: f64,
    /// Radio messages heard.
    pub radio_heard: u64,
    /// Radio messages the bus handed out.
    pub radio_delivered: u64,
}

#[derive(clap::Args, Debug, Clone)]
/// One fast-layout measurement (internal, run by `ikt bench --scale`).
pub struct PointArgs {
    #[arg(long)]
    /// Robots
    pub robots: u32,
    #[arg(long)]
    /// Ticks
    pub ticks: u64,
    #[arg(long, default_value_t = 1)]
    /// Threads of the in-memory bus
    pub threads: usize,
    /// Scenario keys to change, as for `ikt run` (`--set model.motion=sequential`)
    #[arg(long = "set")]
    pub sets: Vec<String>,
}

fn status_kib(field: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find_map(|l| l.strip_prefix(field)).and_then(|v| v.split_whitespace().next()?.parse().ok())
        })
        .unwrap_or(0)
}

/// `ikt scale-point`: one fast-layout measurement in this (fresh) process.
pub fn point(a: &PointArgs) -> i32 {
    let run = || -> Result<FastPoint, String> {
        let base = status_kib("VmRSS:");
        let mut sc = scaled_scenario(a.robots, a.ticks)?;
        if !a.sets.is_empty() {
            let text = toml::to_string(&sc).map_err(|e| e.to_string())?;
            sc = Scenario::from_toml(&text, &a.sets).map_err(|e| e.to_string())?;
        }
        let mo = crate::inproc::MemOptions {
            record: None,
            pool: ikt_net::parallel::Pool::new(a.threads)?,
            hosts: 0,
            ..Default::default()
        };
        let r = crate::inproc::run_mem_with(sc, "scale", mo, |_| {})?;
        let peak = status_kib("VmHWM:");
        let s = &r.summary;
        Ok(FastPoint {
            robots: a.robots,
            threads: a.threads,
            ticks: s.ticks_run,
            ticks_per_second: s.world.steady_ticks_per_second,
            run_ticks_per_second: s.ticks_per_second,
            robot_steps_per_second: s.world.steady_ticks_per_second * a.robots as f64,
            peak_rss_kib: peak,
            kib_per_robot: peak.saturating_sub(base) as f64 / a.robots as f64,
            radio_heard: s.counters.radio_heard,
            radio_delivered: s.counters.radio_delivered,
        })
    };
    match run() {
        Ok(p) => {
            println!("{}", serde_json::to_string(&p).unwrap_or_default());
            0
        }
        Err(e) => {
            eprintln!("ikt scale-point: {e}");
            2
        }
    }
}

/// One process-count of the zenoh comparison.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ProcPoint {
    /// Robot processes.
    pub robots: u32,
    /// Ticks run.
    pub ticks: u64,
    /// The simulator's ticks per second.
    pub simulator_ticks_per_second: f64,
    /// The bare lockstep's ticks per second.
    pub bare_ticks_per_second: f64,
    /// Simulator over bare.
    pub ratio: f64,
}

fn fast_ticks(n: u32) -> u64 {
    // About the same work per size: robot-steps held near 2 million.
    (2_000_000 / n as u64).clamp(200, 20_000)
}

fn proc_ticks(n: u32) -> u64 {
    (200_000 / n as u64).clamp(500, 5_000)
}

/// The speed goals of the fast layout, each beside the ceiling measured in
/// this run: 2 threads / 1 at the largest size against 0.95 × the machine's
/// own ceiling (arithmetic with no serial part), and robot-steps/s at the
/// largest size against 0.6 × those at the smallest.
fn print_fast_goals(one: &[FastPoint], many: &[FastPoint], m: &machine::Machine) {
    let (Some(small), Some(large)) = (one.first(), one.last()) else { return };
    let verdict = |ok: bool| if ok { "met" } else { "not met" };
    println!("goals, against this run's own ceilings:");
    if let (Some(q), Some(c)) = (many.iter().find(|q| q.robots == large.robots), &m.compute_speedup) {
        let speedup = q.ticks_per_second / large.ticks_per_second;
        let goal = 0.95 * c.median;
        println!(
            "  {} robots, threads / 1: {speedup:.2}; the machine's ceiling {:.2}; goal >= 0.95 x ceiling = {goal:.2}: {}",
            large.robots,
            c.median,
            verdict(speedup >= goal)
        );
        // The run is bound by memory: where it stands between the two
        // memory ceilings says more than arithmetic's ceiling does.
        if let (Some(p), Some(h)) = (&m.private_speedup, &m.handoff_speedup) {
            println!(
                "    of the memory ceilings: {:.2} x the private sweep's {:.2}, {:.2} x the handed-on sweep's {:.2}",
                speedup / p.median,
                p.median,
                speedup / h.median,
                h.median
            );
        }
    }
    let rel = large.robot_steps_per_second / small.robot_steps_per_second;
    println!(
        "  robot-steps/s at {} / at {} robots, one thread: {rel:.2}; goal >= 0.60: {}",
        large.robots,
        small.robots,
        verdict(rel >= 0.6)
    );
}

/// `ikt bench --scale`: measure every size, write the CSVs and the plot into
/// `out`. Each fast-layout size runs `pairs` times on one thread and on every
/// core, alternated; the pair with the median ratio is the one reported.
pub fn run(exe: &Path, out: &Path, fast: &[u32], procs: &[u32], pairs: usize) -> Result<(), String> {
    let pairs = pairs.max(1);
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let m = machine::measure();
    let cores = m.cores;
    println!("ikt bench --scale: {cores} cores; this machine's own limits first (launch/src/machine.rs)");
    match (&m.line_one_way_ns, &m.compute_speedup, &m.private_speedup, &m.handoff_speedup) {
        (Some(ns), Some(c), Some(p), Some(h)) => {
            println!("  a cache line from one core to another: {ns:.0} ns");
            println!("  {cores} threads / 1, no serial part, nothing shared: arithmetic {c}");
            println!("  {cores} threads / 1, no serial part, nothing shared: sweeping 20 MiB {p}");
            println!("  {cores} threads / 1, no serial part, each share to another core every sweep: {h}");
        }
        _ => println!("  one core: no thread figures"),
    }
    let json = serde_json::to_string_pretty(&m).map_err(|e| e.to_string())?;
    std::fs::write(out.join("machine.json"), json + "\n").map_err(|e| e.to_string())?;
    println!("fast layout (in-memory bus) on 1 and {cores} threads, paper density, {pairs} alternated pairs a size");
    println!(
        "{:>7} {:>7} {:>10} {:>14} {:>9} {:>11} {:>10} {:>12} {:>8} {:>11} {:>9}",
        "robots",
        "ticks",
        "ticks/s",
        "robot-steps/s",
        "vs 40",
        "KiB/robot",
        "dlv/heard",
        format!("{cores} threads"),
        "speedup",
        "range",
        "line ns"
    );
    let point = |n: u32, threads: usize| -> Result<FastPoint, String> {
        let o = std::process::Command::new(exe)
            .args(["scale-point", "--robots", &n.to_string(), "--ticks", &fast_ticks(n).to_string()])
            .args(["--threads", &threads.to_string()])
            .output()
            .map_err(|e| e.to_string())?;
        let text = String::from_utf8_lossy(&o.stdout);
        serde_json::from_str(text.trim())
            .map_err(|e| format!("scale-point {n}: {e}: {}", String::from_utf8_lossy(&o.stderr)))
    };
    let (mut fp, mut fpn): (Vec<FastPoint>, Vec<FastPoint>) = (Vec::new(), Vec::new());
    for &n in fast {
        // One thread, then every core, one after the other: a ratio of the same minute.
        // Where the host has put the two cores just then (see `machine`).
        let mut lines: Vec<f64> = Vec::new();
        let mut runs: Vec<(FastPoint, Option<FastPoint>)> = Vec::new();
        for _ in 0..pairs {
            if cores > 1 {
                lines.extend(machine::line_one_way_ns(100_000, std::time::Duration::from_secs(1)));
            }
            let p = point(n, 1)?;
            let q = if cores > 1 { Some(point(n, cores)?) } else { None };
            runs.push((p, q));
        }
        let ratio = |r: &(FastPoint, Option<FastPoint>)| {
            r.1.as_ref().map_or(1.0, |q| q.ticks_per_second / r.0.ticks_per_second)
        };
        let spread = if cores > 1 { machine::Spread::of(runs.iter().map(ratio).collect()) } else { None };
        runs.sort_by(|a, b| ratio(a).total_cmp(&ratio(b)));
        let (p, q) = runs.swap_remove(runs.len() / 2);
        let rel = p.robot_steps_per_second / fp.first().map_or(p.robot_steps_per_second, |f| f.robot_steps_per_second);
        println!(
            "{:>7} {:>7} {:>10.0} {:>14.0} {:>9.2} {:>11.1} {:>10.2} {:>12} {:>8} {:>11} {:>9}",
            p.robots,
            p.ticks,
            p.ticks_per_second,
            p.robot_steps_per_second,
            rel,
            p.kib_per_robot,
            p.radio_delivered as f64 / p.radio_heard.max(1) as f64,
            q.as_ref().map_or("-".into(), |q| format!("{:.0}", q.ticks_per_second)),
            q.as_ref().map_or("-".into(), |q| format!("{:.2}", q.ticks_per_second / p.ticks_per_second)),
            spread.map_or("-".into(), |s| format!("{:.2}-{:.2}", s.min, s.max)),
            machine::Spread::of(lines).map_or("-".into(), |l| format!("{:.0}-{:.0}", l.min, l.max)),
        );
        fp.push(p);
        fpn.extend(q);
    }
    write_csv(&out.join("fast.csv"), &fp.iter().chain(&fpn).cloned().collect::<Vec<_>>())?;
    print_fast_goals(&fp, &fpn, &m);
    let mut pp: Vec<ProcPoint> = Vec::new();
    if !procs.is_empty() {
        println!("robot processes over zenoh against a bare zenoh lockstep with as many processes (alternated)");
        println!("{:>7} {:>7} {:>12} {:>12} {:>7}", "robots", "ticks", "simulator", "bare", "ratio");
    }
    let dir = std::env::temp_dir().join(format!("ikt-scale-{}", std::process::id()));
    for &n in procs {
        let ticks = proc_ticks(n);
        let sc = scaled_scenario(n, ticks)?;
        std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
        let f = dir.join(format!("scale-{n}.toml"));
        std::fs::write(&f, sc.to_toml()).map_err(|e| e.to_string())?;
        let args = RunArgs::quiet(f, dir.join(format!("out-{n}")), format!("scale-{n}-{}", std::process::id()));
        // Alternate: simulator, bare, simulator, bare; the best of each.
        let (mut sim, mut bare) = (0f64, 0f64);
        for _ in 0..2 {
            let t0 = Instant::now();
            let (s, _) = runcmd::run_processes(&args, exe, &ProgressBar::hidden())?;
            sim = sim.max(s.ticks_per_second);
            let b = bench::bare_lockstep(exe, n as u16, ticks)?.ticks_per_second;
            bare = bare.max(b);
            tracing::debug!("{n}: round in {:?}", t0.elapsed());
        }
        let p = ProcPoint {
            robots: n,
            ticks,
            simulator_ticks_per_second: sim,
            bare_ticks_per_second: bare,
            ratio: sim / bare,
        };
        println!("{:>7} {:>7} {:>12.0} {:>12.0} {:>7.2}", n, ticks, sim, bare, p.ratio);
        pp.push(p);
    }
    let _ = std::fs::remove_dir_all(&dir);
    if !pp.is_empty() {
        write_csv(&out.join("processes.csv"), &pp)?;
    }
    plot(&out.join("scale.png"), &fp, &fpn, &pp)?;
    println!("wrote {}/fast.csv{} and scale.png", out.display(), if pp.is_empty() { "" } else { ", processes.csv" });
    Ok(())
}

fn write_csv<T: Serialize>(path: &PathBuf, rows: &[T]) -> Result<(), String> {
    let mut w = csv::Writer::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
    for r in rows {
        w.serialize(r).map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| e.to_string())
}

/// One line of the plot: label, colour, points.
type Series = (String, RGBColor, Vec<(f64, f64)>);

fn plot(path: &Path, fast: &[FastPoint], fast_n: &[FastPoint], procs: &[ProcPoint]) -> Result<(), String> {
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let xs = fast.iter().map(|p| p.robots as f64).chain(procs.iter().map(|p| p.robots as f64));
    let (xmin, xmax) = xs.fold((f64::MAX, 1f64), |(a, b), x| (a.min(x), b.max(x)));
    let ys = fast
        .iter()
        .flat_map(|p| [p.ticks_per_second, p.robot_steps_per_second])
        .chain(procs.iter().flat_map(|p| [p.simulator_ticks_per_second, p.bare_ticks_per_second]));
    let (ymin, ymax) = ys.fold((f64::MAX, 1f64), |(a, b), y| (a.min(y), b.max(y)));
    let mut chart = ikt_study::plots::log_log_chart(
        &root,
        "IKT-BT scaling (log-log): same run, same machine",
        (xmin, xmax),
        (ymin, ymax),
        ("robots", "per second"),
    )?;
    let threads = fast_n.first().map_or(1, |p| p.threads);
    let series: [Series; 5] = [
        (
            "fast layout, 1 thread: ticks/s".into(),
            BLUE,
            fast.iter().map(|p| (p.robots as f64, p.ticks_per_second)).collect(),
        ),
        (
            format!("fast layout, {threads} threads: ticks/s"),
            MAGENTA,
            fast_n.iter().map(|p| (p.robots as f64, p.ticks_per_second)).collect(),
        ),
        (
            "fast layout, 1 thread: robot-steps/s".into(),
            GREEN,
            fast.iter().map(|p| (p.robots as f64, p.robot_steps_per_second)).collect(),
        ),
        (
            "processes: simulator ticks/s".into(),
            RED,
            procs.iter().map(|p| (p.robots as f64, p.simulator_ticks_per_second)).collect(),
        ),
        (
            "processes: bare zenoh lockstep ticks/s".into(),
            BLACK,
            procs.iter().map(|p| (p.robots as f64, p.bare_ticks_per_second)).collect(),
        ),
    ];
    for (label, colour, pts) in series {
        if !pts.is_empty() {
            ikt_study::plots::log_log_series(&mut chart, &label, colour, pts)?;
        }
    }
    // Between the ticks/s and the robot-steps/s on the right: nothing is drawn there.
    ikt_study::plots::finish(chart, &root, SeriesLabelPosition::MiddleRight)
}
