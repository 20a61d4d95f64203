//! `ikt sweep`: a study is a base scenario, fixed overrides, a grid of
//! parameters and a number of trials. Trials run on the in-memory bus by
//! default (bit-identical to the multi-process layout), `--jobs` at a time;
//! a finished trial (its summary.json exists) is never run again; one trial's
//! failure is reported and loses nothing else. Aggregates (mean and 95% CI),
//! CSVs, PNG plots and a Markdown report with the paper's claims follow.

use crate::plots::{self, PlotKind, PlotSpec};
use crate::report;
use crate::runcmd::{self, Layout, RunArgs};
use crate::stats::{estimate, Estimate};
use ikt_world::metrics::{Row, Summary};
use ikt_world::scenario::Scenario;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

#[derive(clap::Args, Debug, Clone)]
pub struct SweepArgs {
    /// Study file(s) (TOML); several make one combined report
    #[arg(required = true)]
    pub studies: Vec<PathBuf>,
    /// Trials per grid point (default: the study's)
    #[arg(long)]
    pub trials: Option<u32>,
    /// Cap every trial at this many ticks
    #[arg(long)]
    pub ticks: Option<u64>,
    /// Extra scenario overrides for every trial
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// Trials at a time (default: every core)
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Result folder (default: sweeps/<study name>, or sweeps/paper for several)
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `processes` runs every trial the fully distributed way
    #[arg(long, value_enum, default_value = "tasks")]
    pub layout: Layout,
    #[arg(long)]
    pub quiet: bool,
    /// Run only the I-th of N slices of the trials (1-based, e.g. 3/8), for a
    /// batch array on many hosts writing into one shared --out; no report
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// Run nothing: aggregate the finished trials in --out and write the
    /// tables, plots and report (missing trials are listed)
    #[arg(long, conflicts_with = "shard")]
    pub report_only: bool,
}

/// One slice of a sweep: trials whose index modulo `of` is `index - 1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u32,
    pub of: u32,
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    let (i, n) = s.split_once('/').ok_or("expected I/N, e.g. 2/8")?;
    let (index, of): (u32, u32) = (i.parse().map_err(|_| "I: a number")?, n.parse().map_err(|_| "N: a number")?);
    if of == 0 || index == 0 || index > of {
        return Err(format!("{s}: need 1 <= I <= N"));
    }
    Ok(Shard { index, of })
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    pub name: String,
    #[serde(default)]
    pub title: String,
    /// The base scenario, relative to the study file.
    pub scenario: PathBuf,
    #[serde(default = "twenty")]
    pub trials: u32,
    /// Seeds are first_seed, first_seed + 1, ... Each study has its own (by
    /// default derived from its name), so studies are independent replications.
    pub first_seed: Option<u64>,
    /// Overrides for every trial.
    #[serde(default)]
    pub set: toml::Table,
    /// Parameter -> values; the study runs their cartesian product.
    /// `targets.each` sets all four colours at once.
    pub grid: toml::Table,
    #[serde(default)]
    pub plot: Vec<PlotSpec>,
    /// Claims of the paper this study tests (see `report`).
    #[serde(default)]
    pub claims: Vec<report::Claim>,
    /// Named sets of overrides, run as one more grid key `model` (the
    /// sensitivity study): name -> { "model.responders" = "first", ... }.
    #[serde(default)]
    pub variants: toml::Table,
}

fn twenty() -> u32 {
    20
}

impl Study {
    /// The first seed: given, or derived from the name (FNV-1a), so that two
    /// studies share no trial unless they say so.
    pub fn seed_base(&self) -> u64 {
        self.first_seed.unwrap_or_else(|| {
            let h =
                self.name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
            1 + (h % 1_000_000) * 1000
        })
    }
}

/// One grid point: its parameter values, in grid order.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Point(pub Vec<(String, String)>);

impl Point {
    pub fn get(&self, k: &str) -> Option<&str> {
        self.0.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str())
    }
    pub fn label(&self) -> String {
        self.0.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(", ")
    }
    fn dir(&self) -> String {
        let s: Vec<String> = self.0.iter().map(|(k, v)| format!("{}-{}", k.replace('.', "_"), v)).collect();
        if s.is_empty() {
            "base".into()
        } else {
            s.join("_")
        }
    }
    fn sets(&self, variants: &toml::Table) -> Vec<String> {
        let mut v = vec![];
        for (k, val) in &self.0 {
            if k == "model" {
                if let Some(toml::Value::Table(t)) = variants.get(val) {
                    v.extend(t.iter().map(|(k, x)| format!("{k}={}", value_text(x))));
                }
            } else if k == "targets.each" {
                for c in ["red", "green", "yellow", "blue"] {
                    v.push(format!("targets.{c}={val}"));
                }
            } else {
                v.push(format!("{k}={val}"));
            }
        }
        v
    }
}

fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

pub fn points(grid: &toml::Table, variants: &toml::Table) -> Result<Vec<Point>, String> {
    let mut pts = vec![Point(vec![])];
    let mut dims: Vec<(String, Vec<toml::Value>)> = vec![];
    if !variants.is_empty() {
        for (name, v) in variants {
            if !v.is_table() {
                return Err(format!("variants.{name}: expected a table of overrides"));
            }
        }
        // The defaults first, the alternatives after them.
        let mut names: Vec<&String> = variants.keys().collect();
        names.sort_by_key(|n| *n != "default");
        dims.push(("model".into(), names.into_iter().map(|k| toml::Value::String(k.clone())).collect()));
    }
    for (k, vals) in grid {
        let vals = vals.as_array().ok_or_else(|| format!("grid.{k}: expected a list of values"))?;
        dims.push((k.clone(), vals.clone()));
    }
    for (k, vals) in &dims {
        if vals.is_empty() {
            return Err(format!("grid.{k}: empty list"));
        }
        let mut next = vec![];
        for p in &pts {
            for v in vals {
                let mut q = p.clone();
                q.0.push((k.clone(), value_text(v)));
                next.push(q);
            }
        }
        pts = next;
    }
    Ok(pts)
}

/// One finished trial.
#[derive(Clone, Debug)]
pub struct Trial {
    pub point: usize,
    pub seed: u64,
    pub summary: Summary,
    pub rows: Vec<Row>,
}

/// A study's results, aggregated.
pub struct StudyResult {
    pub study: Study,
    pub points: Vec<Point>,
    pub trials: Vec<Trial>,
    pub failures: Vec<String>,
    pub dir: PathBuf,
    pub wall: f64,
    /// Trials found finished from an earlier invocation (not run again).
    pub reused: usize,
}

/// The metrics every trial yields, by name (used by plots and claims).
pub const METRICS: [&str; 19] = [
    "collection_ticks",
    "collected_over_time",
    "collected",
    "queries",
    "responses",
    "effective_queries",
    "eq_percent",
    "updates_query",
    "updates_eavesdrop",
    "updates_buffer",
    "updates_total",
    "level0",
    "level1",
    "level2",
    "level3",
    "level4",
    "mean_level",
    "share_query",
    "radio_sent",
];

pub fn metric(s: &Summary, name: &str) -> Option<f64> {
    Some(match name {
        // Ticks to collect every target; a trial that did not is counted at its cap.
        "collection_ticks" => s.completed_tick.unwrap_or(s.ticks_run) as f64,
        "collected" => s.collected.total as f64,
        "collected_over_time" => s.collected_over_time,
        "queries" => s.queries as f64,
        "responses" => s.responses as f64,
        "effective_queries" => s.effective_queries as f64,
        "eq_percent" => s.eq_percent,
        "updates_query" => s.updates.query as f64,
        "updates_eavesdrop" => s.updates.eavesdrop as f64,
        "updates_buffer" => s.updates.buffer as f64,
        "updates_total" => s.updates.total as f64,
        "level0" => s.knowledge_levels[0] as f64,
        "level1" => s.knowledge_levels[1] as f64,
        "level2" => s.knowledge_levels[2] as f64,
        "level3" => s.knowledge_levels[3] as f64,
        "level4" => s.knowledge_levels[4] as f64,
        // Colours known, averaged over the robots (0..4).
        "mean_level" => {
            let n: u32 = s.knowledge_levels.iter().sum();
            let k: u32 = s.knowledge_levels.iter().enumerate().map(|(i, c)| i as u32 * c).sum();
            if n == 0 {
                0.0
            } else {
                k as f64 / n as f64
            }
        }
        // The share of updates that came from the robot's own queries.
        "share_query" => {
            if s.updates.total == 0 {
                0.0
            } else {
                s.updates.query as f64 / s.updates.total as f64
            }
        }
        "radio_sent" => s.radio.sent as f64,
        _ => return None,
    })
}

impl StudyResult {
    pub fn of_point(&self, p: usize) -> impl Iterator<Item = &Trial> {
        self.trials.iter().filter(move |t| t.point == p)
    }

    pub fn estimate(&self, p: usize, m: &str) -> Estimate {
        estimate(&self.values(p, m))
    }

    /// The grid keys, in point order (`model` first in a sensitivity study).
    pub fn keys(&self) -> Vec<String> {
        self.points.first().map(|p| p.0.iter().map(|(k, _)| k.clone()).collect()).unwrap_or_default()
    }

    /// A metric of every trial of a point, in seed order.
    pub fn values(&self, p: usize, m: &str) -> Vec<f64> {
        self.of_point(p).filter_map(|t| metric(&t.summary, m)).collect()
    }

    /// The points (and their trials) with these values.
    pub fn only(&self, want: &[(&str, &str)]) -> StudyResult {
        let keep: Vec<usize> =
            (0..self.points.len()).filter(|i| want.iter().all(|(k, v)| self.points[*i].get(k) == Some(*v))).collect();
        let trials = self
            .trials
            .iter()
            .filter_map(|t| keep.iter().position(|k| *k == t.point).map(|np| Trial { point: np, ..t.clone() }))
            .collect();
        StudyResult {
            study: self.study.clone(),
            points: keep.iter().map(|i| self.points[*i].clone()).collect(),
            trials,
            failures: self.failures.clone(),
            dir: self.dir.clone(),
            wall: self.wall,
            reused: self.reused,
        }
    }

    /// The grid point whose values are exactly these.
    pub fn find(&self, want: &[(&str, &str)]) -> Option<usize> {
        self.points.iter().position(|p| want.iter().all(|(k, v)| p.get(k) == Some(*v)))
    }

    /// Mean and CI of a row field at every recorded tick (a trial that
    /// finished early keeps its last values).
    pub fn series(&self, p: usize, field: fn(&Row) -> f64) -> Vec<(u64, Estimate)> {
        let ts: Vec<&Trial> = self.of_point(p).collect();
        let len = ts.iter().map(|t| t.rows.len()).max().unwrap_or(0);
        (0..len)
            .map(|i| {
                let tick = ts.iter().filter_map(|t| t.rows.get(i)).map(|r| r.tick).max().unwrap_or(0);
                let xs: Vec<f64> = ts.iter().filter_map(|t| t.rows.get(i).or(t.rows.last())).map(field).collect();
                (tick, estimate(&xs))
            })
            .collect()
    }
}

fn load_study(path: &Path) -> Result<(Study, Scenario, String), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let study: Study = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let base = path.parent().unwrap_or(Path::new(".")).join(&study.scenario);
    let base_text = std::fs::read_to_string(&base).map_err(|e| format!("{}: {e}", base.display()))?;
    let sc = Scenario::from_toml(&base_text, &[]).map_err(|e| format!("{}: {e}", base.display()))?;
    Ok((study, sc, base_text))
}

fn read_trial(dir: &Path) -> Option<(Summary, Vec<Row>)> {
    let s: Summary = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).ok()?).ok()?;
    if !s.complete {
        return None; // stopped early (Ctrl-C): run again, never counted
    }
    let mut r = csv::Reader::from_path(dir.join("timeseries.csv")).ok()?;
    let rows: Vec<Row> = r.deserialize().collect::<Result<_, _>>().ok()?;
    Some((s, rows))
}

struct Job {
    point: usize,
    seed: u64,
    dir: PathBuf,
    scenario: Scenario,
}

pub fn main(a: &SweepArgs, exe: &Path) -> i32 {
    match sweep(a, exe) {
        Ok(failed) => i32::from(failed > 0),
        Err(e) => {
            eprintln!("ikt sweep: {e}");
            2
        }
    }
}

fn sweep(a: &SweepArgs, exe: &Path) -> Result<usize, String> {
    let mut loaded = vec![];
    for p in &a.studies {
        loaded.push(load_study(p)?);
    }
    let out = a.out.clone().unwrap_or_else(|| {
        if loaded.len() == 1 {
            PathBuf::from("sweeps").join(&loaded[0].0.name)
        } else {
            PathBuf::from("sweeps/paper")
        }
    });
    let mut results = vec![];
    let mut failed = 0;
    for (study, _, base_text) in loaded {
        let dir = if a.studies.len() == 1 { out.clone() } else { out.join(&study.name) };
        let r = run_study(a, exe, study, &base_text, &dir)?;
        failed += r.failures.len();
        if a.shard.is_none() {
            plots::draw_all(&r)?;
            write_tables(&r)?;
            let text = if r.study.variants.is_empty() { report::study_report(&r) } else { report::sensitivity(&r) };
            std::fs::write(dir.join("report.md"), text).map_err(|e| e.to_string())?;
        }
        results.push(r);
    }
    if let Some(sh) = a.shard {
        if !a.quiet {
            let n: usize = results.iter().map(|r| r.trials.len() - r.reused).sum();
            println!(
                "shard {}/{}: {n} trials run; when every shard is done: ikt sweep ... --report-only",
                sh.index, sh.of
            );
        }
        return Ok(failed);
    }
    if results.len() > 1 {
        let text = report::combined(&results, &command_line());
        std::fs::write(out.join("REPORT.md"), text).map_err(|e| e.to_string())?;
    }
    if !a.quiet {
        for r in &results {
            println!(
                "{}: {} trials ({} failed) in {:.0} s -> {}/",
                r.study.name,
                r.trials.len(),
                r.failures.len(),
                r.wall,
                r.dir.display()
            );
        }
    }
    Ok(failed)
}

fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

fn run_study(a: &SweepArgs, exe: &Path, study: Study, base_text: &str, dir: &Path) -> Result<StudyResult, String> {
    let started = Instant::now();
    let points = points(&study.grid, &study.variants)?;
    let trials = a.trials.unwrap_or(study.trials);
    let mut fixed: Vec<String> = study.set.iter().map(|(k, v)| format!("{k}={}", value_text(v))).collect();
    fixed.extend(a.sets.iter().cloned());
    if let Some(t) = a.ticks {
        fixed.push(format!("ticks={t}"));
    }
    let mut jobs = vec![];
    let mut done = vec![];
    let mut missing = vec![];
    let mut index = 0u32;
    for (pi, p) in points.iter().enumerate() {
        for k in 0..trials as u64 {
            let mine = a.shard.is_none_or(|sh| index % sh.of == sh.index - 1);
            index = index.wrapping_add(1);
            if !mine {
                continue;
            }
            let seed = study.seed_base() + k;
            let tdir = dir.join("trials").join(p.dir()).join(format!("seed-{seed}"));
            let mut sets = fixed.clone();
            sets.extend(p.sets(&study.variants));
            sets.push(format!("seed={seed}"));
            let scenario =
                Scenario::from_toml(base_text, &sets).map_err(|e| format!("{} {}: {e}", study.name, p.label()))?;
            match read_trial(&tdir) {
                // Resumable: a finished trial of the same scenario is not run again.
                Some((s, rows))
                    if s.seed == seed
                        && std::fs::read_to_string(tdir.join("scenario.toml")).ok() == Some(scenario.to_toml()) =>
                {
                    done.push(Trial { point: pi, seed, summary: s, rows })
                }
                _ if a.report_only => missing.push(format!("missing: {} seed {seed} ({})", p.label(), tdir.display())),
                _ => jobs.push(Job { point: pi, seed, dir: tdir, scenario }),
            }
        }
    }
    let total = jobs.len();
    let reused = done.len();
    let pb = if a.quiet { ProgressBar::hidden() } else { ProgressBar::new(total as u64) };
    pb.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg} [{elapsed_precise}] {bar:30.cyan/blue} {pos}/{len} trials, about {eta} left",
        )
        .expect("template"),
    );
    pb.set_message(format!("{} ({} already done)", study.name, done.len()));
    let queue = Arc::new(Mutex::new(jobs));
    let results = Arc::new(Mutex::new(done));
    let failures = Arc::new(Mutex::new(Vec::<String>::new()));
    let n_jobs = a.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    std::thread::scope(|s| {
        for w in 0..n_jobs {
            let (queue, results, failures, pb) = (queue.clone(), results.clone(), failures.clone(), pb.clone());
            let name = study.name.clone();
            s.spawn(move || loop {
                let Some(job) = queue.lock().unwrap_or_else(|e| e.into_inner()).pop() else { break };
                let label = format!("{name} point {} seed {}", job.point, job.seed);
                let run = format!("sw{}-{w}-{}-{}", std::process::id(), job.point, job.seed);
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_trial(&job, &run, a.layout, exe)));
                match r {
                    Ok(Ok((summary, rows))) => results.lock().unwrap_or_else(|e| e.into_inner()).push(Trial {
                        point: job.point,
                        seed: job.seed,
                        summary,
                        rows,
                    }),
                    Ok(Err(e)) => {
                        pb.println(format!("trial failed: {label}: {e}"));
                        failures.lock().unwrap_or_else(|e| e.into_inner()).push(format!("{label}: {e}"));
                    }
                    Err(_) => {
                        pb.println(format!("trial panicked: {label}"));
                        failures.lock().unwrap_or_else(|e| e.into_inner()).push(format!("{label}: panicked"));
                    }
                }
                pb.inc(1);
            });
        }
    });
    pb.finish_and_clear();
    let mut trials: Vec<Trial> = std::mem::take(&mut *results.lock().unwrap_or_else(|e| e.into_inner()));
    trials.sort_by_key(|t| (t.point, t.seed));
    let mut failures = std::mem::take(&mut *failures.lock().unwrap_or_else(|e| e.into_inner()));
    failures.extend(missing);
    Ok(StudyResult {
        study,
        points,
        trials,
        failures,
        dir: dir.to_path_buf(),
        wall: started.elapsed().as_secs_f64(),
        reused,
    })
}

fn run_trial(job: &Job, run: &str, layout: Layout, exe: &Path) -> Result<(Summary, Vec<Row>), String> {
    match layout {
        Layout::Tasks => {
            let r = crate::inproc::run_mem(job.scenario.clone(), run, |_| {})?;
            ikt_world::results::write_trial(&job.dir, &r).map_err(|e| e.to_string())?;
            if !r.summary.complete {
                return Err(format!("stopped at tick {}: kept on disk, rerun next time", r.summary.ticks_run));
            }
            Ok((r.summary, r.rows))
        }
        Layout::Processes => {
            std::fs::create_dir_all(&job.dir).map_err(|e| e.to_string())?;
            let f = job.dir.join("input.toml");
            std::fs::write(&f, job.scenario.to_toml()).map_err(|e| e.to_string())?;
            let args = RunArgs::quiet(f, job.dir.clone(), run.to_string());
            runcmd::run_processes(&args, exe, &ProgressBar::hidden())?;
            read_trial(&job.dir).ok_or_else(|| "no results".into())
        }
    }
}

fn write_tables(r: &StudyResult) -> Result<(), String> {
    let keys = r.keys();
    let mut w = csv::Writer::from_path(r.dir.join("aggregate.csv")).map_err(|e| e.to_string())?;
    let mut head: Vec<String> = keys.clone();
    head.push("trials".into());
    for m in METRICS {
        head.push(format!("{m}_mean"));
        head.push(format!("{m}_ci95"));
    }
    w.write_record(&head).map_err(|e| e.to_string())?;
    for (pi, p) in r.points.iter().enumerate() {
        let mut rec: Vec<String> = p.0.iter().map(|(_, v)| v.clone()).collect();
        rec.push(r.of_point(pi).count().to_string());
        for m in METRICS {
            let e = r.estimate(pi, m);
            rec.push(format!("{:.4}", e.mean));
            rec.push(format!("{:.4}", e.ci));
        }
        w.write_record(&rec).map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| e.to_string())?;
    let mut w = csv::Writer::from_path(r.dir.join("timeseries.csv")).map_err(|e| e.to_string())?;
    let mut head = keys.clone();
    head.extend(
        ["tick", "collected_mean", "collected_ci95", "updates_mean", "updates_ci95", "queries_mean", "queries_ci95"]
            .map(String::from),
    );
    w.write_record(&head).map_err(|e| e.to_string())?;
    for (pi, p) in r.points.iter().enumerate() {
        let c = r.series(pi, |row| row.total as f64);
        let u = r.series(pi, |row| row.updates_total as f64);
        let q = r.series(pi, |row| row.queries as f64);
        for ((tc, ec), ((_, eu), (_, eq))) in c.iter().zip(u.iter().zip(q.iter())) {
            let mut rec: Vec<String> = p.0.iter().map(|(_, v)| v.clone()).collect();
            rec.push(tc.to_string());
            for e in [ec, eu, eq] {
                rec.push(format!("{:.3}", e.mean));
                rec.push(format!("{:.3}", e.ci));
            }
            w.write_record(&rec).map_err(|e| e.to_string())?;
        }
    }
    w.flush().map_err(|e| e.to_string())?;
    // Every plot's data as its own CSV, beside the PNG.
    for spec in &r.study.plot {
        if spec.kind != PlotKind::Timeseries {
            plots::write_plot_csv(r, spec)?;
        }
    }
    Ok(())
}
