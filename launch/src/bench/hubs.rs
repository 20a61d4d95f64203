//! `ikt bench --hubs`: robot processes at the paper's density with every
//! robot linked to the world, then the same run through K host hubs on this
//! machine (`ikt run --hosts K`), one after the other at each size: the
//! world's messages and CPU per tick, the ticks per second and the seconds
//! until tick 0, as ratios of the same minute. CSV and PNG into --out.

use super::scale::scaled_scenario;
use crate::runcmd::{self, RunArgs};
use indicatif::ProgressBar;
use plotters::prelude::*;
use serde::Serialize;
use std::path::Path;

/// One size, both layouts.
#[derive(Clone, Debug, Serialize)]
pub struct HubPoint {
    /// Robots (one process each).
    pub robots: u32,
    /// Host hubs of the second run.
    pub hubs: u16,
    /// Ticks of each run.
    pub ticks: u64,
    /// Without hubs: the world's messages per tick.
    pub direct_messages_per_tick: f64,
    /// With hubs.
    pub hubs_messages_per_tick: f64,
    /// Without hubs: the world process's CPU per tick (ms).
    pub direct_cpu_ms_per_tick: f64,
    /// With hubs.
    pub hubs_cpu_ms_per_tick: f64,
    /// Without hubs: ticks per second.
    pub direct_ticks_per_second: f64,
    /// With hubs.
    pub hubs_ticks_per_second: f64,
    /// Without hubs: seconds until tick 0.
    pub direct_startup_seconds: f64,
    /// With hubs.
    pub hubs_startup_seconds: f64,
    /// Without hubs: robots the run recorded dead (the machine overloaded:
    /// each one fewer takes its messages out of the world's count).
    pub direct_dead: usize,
    /// With hubs.
    pub hubs_dead: usize,
}

fn ticks_for(n: u32) -> u64 {
    (20_000 / n.max(1) as u64).clamp(60, 1000)
}

/// Run the comparison at `sizes` with `hubs` hubs; write `hubs.csv` and `hubs.png` into `out`.
pub fn run(exe: &Path, out: &Path, sizes: &[u32], hubs: u16) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let dir = std::env::temp_dir().join(format!("ikt-hubbench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "ikt bench --hubs: {cores} cores; robot processes at the paper's density, direct and through {hubs} host hubs"
    );
    println!(
        "{:>7} {:>6} {:>14} {:>14} {:>7} {:>15} {:>15} {:>7} {:>9} {:>9} {:>12} {:>10}",
        "robots",
        "ticks",
        "msgs/tick dir",
        "msgs/tick hubs",
        "ratio",
        "CPU ms/tick dir",
        "CPU ms/tick hubs",
        "ratio",
        "tps dir",
        "tps hubs",
        "start s d/h",
        "dead d/h"
    );
    let mut points = Vec::new();
    for &n in sizes {
        let ticks = ticks_for(n);
        let sc = scaled_scenario(n, ticks)?;
        let f = dir.join(format!("hubs-{n}.toml"));
        std::fs::write(&f, sc.to_toml()).map_err(|e| e.to_string())?;
        let run = |k: Option<u16>| -> Result<ikt_world::metrics::Summary, String> {
            let name = format!("hubs-{n}-{}-{}", k.unwrap_or(0), std::process::id());
            let args = RunArgs { hosts: k, ..RunArgs::quiet(f.clone(), dir.join(&name), name) };
            Ok(runcmd::run_processes(&args, exe, &ProgressBar::hidden())?.0)
        };
        let d = run(None)?;
        let h = run(Some(hubs))?;
        let p = HubPoint {
            robots: n,
            hubs,
            ticks,
            direct_messages_per_tick: d.world.messages_per_tick,
            hubs_messages_per_tick: h.world.messages_per_tick,
            direct_cpu_ms_per_tick: d.world.cpu_ms_per_tick,
            hubs_cpu_ms_per_tick: h.world.cpu_ms_per_tick,
            direct_ticks_per_second: d.ticks_per_second,
            hubs_ticks_per_second: h.ticks_per_second,
            direct_startup_seconds: d.world.startup_seconds,
            hubs_startup_seconds: h.world.startup_seconds,
            direct_dead: d.dead_robots.len(),
            hubs_dead: h.dead_robots.len(),
        };
        println!(
            "{:>7} {:>6} {:>14.1} {:>14.1} {:>7.3} {:>15.3} {:>15.3} {:>7.3} {:>9.0} {:>9.0} {:>5.1}/{:<5.1} {:>10}",
            n,
            ticks,
            p.direct_messages_per_tick,
            p.hubs_messages_per_tick,
            p.hubs_messages_per_tick / p.direct_messages_per_tick,
            p.direct_cpu_ms_per_tick,
            p.hubs_cpu_ms_per_tick,
            p.hubs_cpu_ms_per_tick / p.direct_cpu_ms_per_tick,
            p.direct_ticks_per_second,
            p.hubs_ticks_per_second,
            p.direct_startup_seconds,
            p.hubs_startup_seconds,
            format!("{}/{}", p.direct_dead, p.hubs_dead),
        );
        points.push(p);
    }
    let _ = std::fs::remove_dir_all(&dir);
    let csv_path = out.join("hubs.csv");
    let mut w = csv::Writer::from_path(&csv_path).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    for p in &points {
        w.serialize(p).map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| e.to_string())?;
    plot(&out.join("hubs.png"), &points)?;
    println!("wrote {}/hubs.csv and hubs.png", out.display());
    Ok(())
}

fn plot(path: &Path, pts: &[HubPoint]) -> Result<(), String> {
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let xmax = pts.iter().map(|p| p.robots as f64).fold(1f64, f64::max);
    let xmin = pts.iter().map(|p| p.robots as f64).fold(f64::MAX, f64::min).min(xmax);
    let ys = pts.iter().flat_map(|p| {
        [p.direct_messages_per_tick, p.hubs_messages_per_tick, p.direct_cpu_ms_per_tick, p.hubs_cpu_ms_per_tick]
    });
    let (ymin, ymax) = ys.filter(|y| *y > 0.0).fold((f64::MAX, 1f64), |(a, b), y| (a.min(y), b.max(y)));
    let hubs = pts.first().map_or(0, |p| p.hubs);
    let mut chart = ikt_study::plots::log_log_chart(
        &root,
        &format!("The world's load per tick, direct and through {hubs} host hubs (log-log)"),
        (xmin, xmax),
        (ymin.min(ymax), ymax),
        ("robot processes", "per tick"),
    )?;
    type Line = (&'static str, RGBColor, fn(&HubPoint) -> f64);
    let lines: [Line; 4] = [
        ("direct: world messages", RED, |p| p.direct_messages_per_tick),
        ("hubs: world messages", BLUE, |p| p.hubs_messages_per_tick),
        ("direct: world CPU (ms)", MAGENTA, |p| p.direct_cpu_ms_per_tick),
        ("hubs: world CPU (ms)", GREEN, |p| p.hubs_cpu_ms_per_tick),
    ];
    for (label, colour, f) in lines {
        let v: Vec<(f64, f64)> = pts.iter().map(|p| (p.robots as f64, f(p))).filter(|(_, y)| *y > 0.0).collect();
        ikt_study::plots::log_log_series(&mut chart, label, colour, v)?;
    }
    ikt_study::plots::finish(chart, &root, SeriesLabelPosition::UpperLeft)
}
