//! `ikt bench --checkpoint`: what checkpoints cost and what a fault costs,
//! measured in one run on this machine. The cost: the same run with
//! checkpoints at the default interval and without any, alternated in pairs
//! (the fast layout on one thread, and one process per robot), the median
//! pair's ratio. The size: bytes per robot of a checkpoint. The recovery:
//! a run with one robot process (or the world-server) SIGKILLed at a seeded
//! tick against the same run undisturbed, alternated, the median difference
//! of the seconds from tick 0 to the end.

use crate::inproc::MemOptions;
use crate::runcmd::{self, TransportKind};
use indicatif::ProgressBar;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

/// The default interval, from the scenario's own default.
fn default_every() -> u64 {
    ikt_world::scenario::Checkpointing::default().every
}

fn scenario(dir: &Path, robots: u16, ticks: u64) -> Result<PathBuf, String> {
    let text = format!(
        "name = \"ckbench\"\nseed = 7\nticks = {ticks}\nstop_when_collected = false\nmodality = \"EU\"\n[robots]\nignorant = {}\nmulti = 1\n",
        robots.saturating_sub(1)
    );
    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    let p = dir.join("ckbench.toml");
    std::fs::write(&p, text).map_err(|e| e.to_string())?;
    Ok(p)
}

/// What is killed in a run.
#[derive(Clone, Copy, PartialEq)]
enum Victim {
    Nobody,
    Robot(u16),
    World,
}

/// One `ikt run` in processes; `victim` SIGKILLed once the row of `at` is written.
/// Returns the summary.
fn process_run(
    exe: &Path,
    scen: &Path,
    out: &Path,
    sets: &[String],
    victim: Victim,
    at: u64,
) -> Result<ikt_world::metrics::Summary, String> {
    let name = format!("ckb-{}-{}", std::process::id(), out.file_name().and_then(|n| n.to_str()).unwrap_or("x"));
    let _ = std::fs::remove_dir_all(out);
    let mut c = Command::new(exe);
    c.arg("run").arg(scen).args(["--quiet", "--run", &name]).arg("--out").arg(out);
    for s in sets {
        c.args(["--set", s]);
    }
    let mut child = c.stdout(Stdio::null()).stderr(Stdio::null()).spawn().map_err(|e| e.to_string())?;
    let end = Instant::now() + Duration::from_secs(600);
    let mut done = victim == Victim::Nobody;
    let row = (at / 100 * 100).to_string();
    while child.try_wait().map_err(|e| e.to_string())?.is_none() {
        if Instant::now() > end {
            let _ = child.kill();
            return Err("a benchmark run took over ten minutes".into());
        }
        if !done {
            let text = std::fs::read_to_string(out.join("timeseries.csv")).unwrap_or_default();
            if text.lines().any(|l| l.split(',').next() == Some(row.as_str())) {
                let scen_s = scen.to_string_lossy().into_owned();
                let id;
                let pid = match victim {
                    Victim::Robot(r) => {
                        id = r.to_string();
                        crate::procs::pid_of(&["agent", "--run", &name, "--id", &id])
                    }
                    _ => crate::procs::pid_of(&["world", &scen_s, "--run", &name]),
                };
                if let Some(p) = pid {
                    // SAFETY: a pid of this benchmark's own run, found a moment ago.
                    unsafe {
                        libc::kill(p, libc::SIGKILL);
                    }
                }
                done = true;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let text = std::fs::read_to_string(out.join("summary.json")).map_err(|e| format!("{}: {e}", out.display()))?;
    serde_json::from_str(&text).map_err(|e| e.to_string())
}

/// `ikt bench --checkpoint`.
pub fn run(exe: &Path, robots: u16, pairs: usize, recoveries: usize, json: Option<&Path>) -> Result<(), String> {
    let every = default_every();
    let dir = std::env::temp_dir().join(format!("ikt-ckbench-{}", std::process::id()));
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("ikt bench --checkpoint: {robots} robots, checkpoints every {every} ticks (the default), {cores} cores");
    // The fast layout, one thread: 60 000 ticks, thirty checkpoints.
    let fast_ticks = 60_000;
    let scen = scenario(&dir, robots, fast_ticks)?;
    let sc = runcmd::load_scenario(&scen, None, &[])?;
    let mut fast = Vec::new();
    let mut bytes = 0u64;
    for _ in 0..pairs {
        let mut tps = [0.0; 2];
        for (k, e) in [0, every].into_iter().enumerate() {
            let mut s = sc.clone();
            s.checkpoint.every = e;
            let out = dir.join(format!("fast-{e}"));
            std::fs::create_dir_all(&out).map_err(|e| e.to_string())?;
            let mo = MemOptions { checkpoints: Some(out), ..Default::default() };
            let r = runcmd::run_in_process_with(s, "ckb", TransportKind::Mem, mo, &ProgressBar::hidden())?;
            tps[k] = r.summary.ticks_per_second;
            bytes = bytes.max(r.summary.recovered.checkpoint_bytes);
        }
        fast.push(tps[1] / tps[0]);
    }
    let fast_ratio = median(fast.clone());
    println!("(a) fast layout, one thread, {fast_ticks} ticks: with / without checkpoints, median of {pairs} pairs {fast_ratio:>6.3}  {fast:.3?}");
    println!("    a checkpoint: {bytes} bytes, {:.0} bytes per robot", bytes as f64 / f64::from(robots.max(1)));
    // Processes: 6 000 ticks, three checkpoints.
    let proc_ticks = 6_000;
    let pscen = scenario(&dir.join("p"), robots, proc_ticks)?;
    let mut procs = Vec::new();
    for _ in 0..pairs {
        let mut tps = [0.0; 2];
        for (k, e) in [0, every].into_iter().enumerate() {
            let s = process_run(
                exe,
                &pscen,
                &dir.join(format!("proc-{e}")),
                &[format!("checkpoint.every={e}")],
                Victim::Nobody,
                0,
            )?;
            tps[k] = s.ticks_per_second;
        }
        procs.push(tps[1] / tps[0]);
    }
    let proc_ratio = median(procs.clone());
    println!("(b) {robots} robot processes, {proc_ticks} ticks: with / without checkpoints, median of {pairs} pairs {proc_ratio:>6.3}  {procs:.3?}");
    // Recovery: the same run killed and undisturbed, alternated; the kill tick seeded.
    let mut robot_cost = Vec::new();
    let mut world_cost = Vec::new();
    for k in 0..recoveries {
        // After the first checkpoint (2 000), before the end (6 000).
        let at = 2100 + (k as u64 * 389) % 3700;
        let victim = (k as u16 * 7) % robots.max(1);
        let base = process_run(exe, &pscen, &dir.join("undisturbed"), &[], Victim::Nobody, 0)?;
        let r = process_run(exe, &pscen, &dir.join("robot"), &[], Victim::Robot(victim), at)?;
        if r.recovered.rollbacks == 1 {
            robot_cost.push(r.wall_seconds - base.wall_seconds);
        }
        let w = process_run(exe, &pscen, &dir.join("world"), &[], Victim::World, at)?;
        if w.recovered.resumed_from.is_some() {
            // Its wall time counts from the restarted world's tick 0: add what went before the kill.
            world_cost.push(
                w.world.startup_seconds + w.wall_seconds - base.wall_seconds * (1.0 - at as f64 / proc_ticks as f64),
            );
        }
    }
    let (rc, wc) = (median(robot_cost.clone()), median(world_cost.clone()));
    println!("(c) a robot process SIGKILLed at a tick in 2 100..5 800: seconds lost, median of {} {rc:>6.2}  {robot_cost:.2?}", robot_cost.len());
    println!("(d) the world-server SIGKILLed likewise (restarted from the checkpoint, every robot with it): seconds lost, median of {} {wc:>6.2}  {world_cost:.2?}", world_cost.len());
    if let Some(p) = json {
        let j = serde_json::json!({
            "robots": robots, "every": every, "cores": cores,
            "fast_ratio": fast_ratio, "fast_pairs": fast, "process_ratio": proc_ratio, "process_pairs": procs,
            "checkpoint_bytes": bytes, "bytes_per_robot": bytes as f64 / f64::from(robots.max(1)),
            "robot_recovery_seconds": rc, "robot_recoveries": robot_cost,
            "world_recovery_seconds": wc, "world_recoveries": world_cost,
        });
        std::fs::write(p, serde_json::to_vec_pretty(&j).expect("json")).map_err(|e| e.to_string())?;
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
