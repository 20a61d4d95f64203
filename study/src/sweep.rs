//! `ikt sweep`: a study is a base scenario, fixed overrides, a grid of
//! parameters and a number of trials. Trials run on the in-memory bus by
//! default (bit-identical to the multi-process layout), `--jobs` at a time;
//! a finished trial (its summary.json exists) is never run again; one trial's
//! failure is reported and loses nothing else. Aggregates (mean and 95% CI),
//! CSVs, PNG plots and a Markdown report with the paper's claims follow.

use crate::plots;
use crate::report;
use crate::study::{column, metrics, points, value_text, PlotKind, Study, StudyResult, Trial, TrialMetrics};
use ikt_net::parallel::Pool;
use ikt_world::metrics::{Row, Summary};
use ikt_world::scenario::Scenario;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

#[derive(clap::Args, Debug, Clone)]
/// `ikt sweep`: run one or more studies.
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
    /// Trials at a time (default: every core, or fewer when there are fewer trials)
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Threads per trial (default: the cores the trials at a time leave; 1
    /// when the trials fill the cores). The results are the same for every number.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Result folder (default: sweeps/STUDY, or sweeps/paper for several)
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    /// No progress bar
    pub quiet: bool,
    /// Run only the I-th of N slices of the trials (1-based, e.g. 3/8), for a
    /// batch array on many hosts writing into one shared --out; no report
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// Run nothing: aggregate the finished trials in --out and write the
    /// tables, plots and report (missing trials are listed)
    #[arg(long, conflicts_with = "shard")]
    pub report_only: bool,
    /// Run the studies once under each of these `model.preset`s (comma-separated,
    /// e.g. release,paper), each into --out/PRESET, and write --out/REPORT.md
    /// with every claim's verdict under each side by side
    #[arg(long, value_delimiter = ',', value_parser = ["release", "paper"])]
    pub presets: Vec<String>,
}

/// One slice of a sweep: trials whose index modulo `of` is `index - 1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// Which slice (1-based).
    pub index: u32,
    /// How many slices.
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

/// A study's base scenario: its text and the folder a group's `tree` is relative to.
struct Base {
    text: String,
    dir: std::path::PathBuf,
}

fn load_study(path: &Path) -> Result<(Study, Scenario, Base), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let study: Study = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    study.check().map_err(|e| format!("{}: {e}", path.display()))?;
    let base = path.parent().unwrap_or(Path::new(".")).join(&study.scenario);
    let base_text = std::fs::read_to_string(&base).map_err(|e| format!("{}: {e}", base.display()))?;
    let dir = base.parent().unwrap_or(Path::new(".")).to_path_buf();
    let sc = Scenario::from_toml_in(&base_text, &[], &dir).map_err(|e| format!("{}: {e}", base.display()))?;
    Ok((study, sc, Base { text: base_text, dir }))
}

/// How a sweep runs one trial: the `ikt` launcher's runners run it in this
/// process on the in-memory bus or as a world-server and robot processes.
/// Whatever the runner, a trial of one scenario and seed has the same results.
pub trait Runner: Sync {
    /// Run `scenario` with its files in `dir` (a finished trial's
    /// `summary.json` and `timeseries.csv`; a checkpoint to resume from may
    /// be there), as run `run`, on `pool`'s threads where it runs in process.
    /// An incomplete run is an error: kept on disk, run again next time.
    fn run(&self, scenario: &Scenario, dir: &Path, run: &str, pool: &Pool) -> Result<(Summary, Vec<Row>), String>;

    /// Whether trials share this process's cores (then the sweep says how
    /// many run at a time and with how many threads each).
    fn in_process(&self) -> bool;
}

/// A finished trial's summary and time series, read from its folder (None
/// when it is absent, damaged or stopped early).
pub fn read_trial(dir: &Path) -> Option<(Summary, Vec<Row>)> {
    let s: Summary = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).ok()?).ok()?;
    if !s.complete {
        return None; // stopped early (Ctrl-C): run again, never counted
    }
    let rows = Row::read_csv(std::fs::File::open(dir.join("timeseries.csv")).ok()?).ok()?;
    Some((s, rows))
}

struct Job {
    point: usize,
    seed: u64,
    dir: PathBuf,
    scenario: Scenario,
}

/// `ikt sweep`: exit status 0 when every trial finished and the report was written.
pub fn main(a: &SweepArgs, runner: &dyn Runner) -> i32 {
    match sweep(a, runner) {
        Ok(done) => i32::from(done.failed > 0),
        Err(e) => {
            eprintln!("ikt sweep: {e}");
            2
        }
    }
}

/// What a sweep did: its studies' folders (in the order given) and how many trials failed.
#[derive(Clone, Debug)]
pub struct Swept {
    /// Each study's name and result folder.
    pub dirs: Vec<(String, PathBuf)>,
    /// Trials that failed or were stopped (kept on disk, run again next time).
    pub failed: usize,
}

/// Run the studies, each trial through `runner`.
pub fn sweep(a: &SweepArgs, runner: &dyn Runner) -> Result<Swept, String> {
    if a.presets.is_empty() {
        return sweep_once(a, runner).map(|(swept, _)| swept);
    }
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("sweeps/paper"));
    let mut all = Swept { dirs: vec![], failed: 0 };
    let mut sides = vec![];
    for preset in &a.presets {
        let mut one = a.clone();
        one.presets.clear();
        one.out = Some(out.join(preset));
        // A study's own [set] could name a preset; the one asked for here wins.
        one.sets.push(format!("model.preset=\"{preset}\""));
        let (swept, results) = sweep_once(&one, runner)?;
        all.failed += swept.failed;
        all.dirs.extend(swept.dirs.into_iter().map(|(n, d)| (format!("{preset}/{n}"), d)));
        sides.push((preset.clone(), results));
    }
    if a.shard.is_none() {
        let text = report::presets(&sides, &command_line());
        std::fs::write(out.join("REPORT.md"), text).map_err(|e| e.to_string())?;
    }
    Ok(all)
}

fn sweep_once(a: &SweepArgs, runner: &dyn Runner) -> Result<(Swept, Vec<StudyResult>), String> {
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
    for (study, _, base) in loaded {
        let dir = if a.studies.len() == 1 { out.clone() } else { out.join(&study.name) };
        let r = run_study(a, runner, study, &base, &dir)?;
        failed += r.failures.len();
        if a.shard.is_none() {
            plots::draw_all(&r)?;
            write_tables(&r)?;
            write_trials_csv(&r)?;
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
        let dirs = results.iter().map(|r| (r.study.name.clone(), r.dir.clone())).collect();
        return Ok((Swept { dirs, failed }, results));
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
    let dirs = results.iter().map(|r| (r.study.name.clone(), r.dir.clone())).collect();
    Ok((Swept { dirs, failed }, results))
}

fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

fn run_study(a: &SweepArgs, runner: &dyn Runner, study: Study, base: &Base, dir: &Path) -> Result<StudyResult, String> {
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
    let saved = if a.report_only { read_trials_csv(&dir.join(TRIALS_CSV))? } else { Default::default() };
    let mut from_csv = 0;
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
            let scenario = Scenario::from_toml_in(&base.text, &sets, &base.dir)
                .map_err(|e| format!("{} {}: {e}", study.name, p.label()))?;
            match read_trial(&tdir) {
                // Resumable: a finished trial of the same scenario is not run again.
                Some((s, rows))
                    if s.seed == seed
                        && std::fs::read_to_string(tdir.join("scenario.toml")).ok() == Some(scenario.to_toml()) =>
                {
                    done.push(Trial { point: pi, seed, metrics: TrialMetrics::of(&s), rows })
                }
                _ if a.report_only => match saved.get(&(p.label(), seed)) {
                    // The committed per-trial numbers stand in for a trial folder that is not there.
                    Some(m) => {
                        from_csv += 1;
                        done.push(Trial { point: pi, seed, metrics: m.clone(), rows: vec![] })
                    }
                    None => missing.push(format!("missing: {} seed {seed} ({})", p.label(), tdir.display())),
                },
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
        // A constant template: the plain bar stands in should it ever be refused.
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.set_message(format!("{} ({} already done)", study.name, done.len()));
    let queue = Arc::new(Mutex::new(jobs));
    let results = Arc::new(Mutex::new(done));
    let failures = Arc::new(Mutex::new(Vec::<String>::new()));
    let (n_jobs, threads) = share_cores(Pool::cores(), total, a.jobs, a.threads);
    if !a.quiet && total > 0 && runner.in_process() {
        let msg = format!("{n_jobs} trial(s) at a time, {threads} thread(s) each");
        // A bar that is not drawn (stderr not a terminal) would swallow it.
        if pb.is_hidden() {
            eprintln!("{msg}");
        } else {
            pb.println(msg);
        }
    }
    let pools: Vec<Pool> = (0..n_jobs).map(|_| Pool::new(threads)).collect::<Result<_, _>>()?;
    std::thread::scope(|s| {
        for (w, pool) in pools.into_iter().enumerate() {
            let (queue, results, failures, pb) = (queue.clone(), results.clone(), failures.clone(), pb.clone());
            let name = study.name.clone();
            s.spawn(move || loop {
                let Some(job) = queue.lock().unwrap_or_else(|e| e.into_inner()).pop() else { break };
                let label = format!("{name} point {} seed {}", job.point, job.seed);
                let run = format!("sw{}-{w}-{}-{}", std::process::id(), job.point, job.seed);
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    runner.run(&job.scenario, &job.dir, &run, &pool)
                }));
                match r {
                    Ok(Ok((summary, rows))) => results.lock().unwrap_or_else(|e| e.into_inner()).push(Trial {
                        point: job.point,
                        seed: job.seed,
                        metrics: TrialMetrics::of(&summary),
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
        from_csv,
    })
}

/// The per-trial numbers of a study (committed with its results, so that its
/// reports can be rebuilt and its tests redone without the trial folders).
pub const TRIALS_CSV: &str = "trials.csv";

/// Write `trials.csv`: one row per trial — its grid point, each grid key, its
/// seed, its target count and every metric.
fn write_trials_csv(r: &StudyResult) -> Result<(), String> {
    let path = r.dir.join(TRIALS_CSV);
    let mut w = csv::Writer::from_path(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let keys = r.keys();
    let mut head: Vec<String> = vec!["point".into()];
    head.extend(keys.iter().cloned());
    head.extend(["seed".to_string(), "targets".to_string()]);
    head.extend(metrics().map(|(n, _)| n.to_string()));
    w.write_record(&head).map_err(|e| e.to_string())?;
    for t in &r.trials {
        let p = &r.points[t.point];
        let mut rec = vec![p.label()];
        rec.extend(keys.iter().map(|k| p.get(k).unwrap_or("").to_string()));
        rec.extend([t.seed.to_string(), t.metrics.targets.to_string()]);
        // Shortest text that reads back as the same f64.
        rec.extend(t.metrics.values.iter().map(|v| format!("{v:?}")));
        w.write_record(&rec).map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| e.to_string())
}

/// Read `trials.csv` (absent: nothing) into (point label, seed) -> metrics.
/// Metrics are found by column name, so a column added later reads as NaN in
/// an older file and an unknown one is ignored; a bad number is an error.
fn read_trials_csv(path: &Path) -> Result<std::collections::HashMap<(String, u64), TrialMetrics>, String> {
    let mut out = std::collections::HashMap::new();
    let Ok(mut rd) = csv::Reader::from_path(path) else { return Ok(out) };
    let head: Vec<String> =
        rd.headers().map_err(|e| format!("{}: {e}", path.display()))?.iter().map(String::from).collect();
    let col = |name: &str| head.iter().position(|h| h == name);
    let (Some(pc), Some(sc), Some(tc)) = (col("point"), col("seed"), col("targets")) else {
        return Err(format!("{}: needs point, seed and targets columns", path.display()));
    };
    let mcols: Vec<Option<usize>> = metrics().map(|(n, _)| col(n)).collect();
    for (i, rec) in rd.records().enumerate() {
        let rec = rec.map_err(|e| format!("{}: {e}", path.display()))?;
        let bad = |what: &str| format!("{}: row {}: {what}", path.display(), i + 2);
        let field = |c: usize| rec.get(c).unwrap_or("");
        let seed: u64 = field(sc).parse().map_err(|_| bad("seed is not a number"))?;
        let targets: u32 = field(tc).parse().map_err(|_| bad("targets is not a number"))?;
        let mut values = Vec::with_capacity(mcols.len());
        for c in &mcols {
            values.push(match c {
                Some(c) => field(*c).parse::<f64>().map_err(|_| bad(&format!("column {}: not a number", head[*c])))?,
                None => f64::NAN,
            });
        }
        out.insert((field(pc).to_string(), seed), TrialMetrics { values, targets });
    }
    Ok(out)
}

/// Trials at a time and threads per trial on `cores` cores for `trials`
/// trials: the cores go to trials first (a trial per core scales best), and
/// what is left to threads within each; either may be fixed by the user.
pub fn share_cores(cores: usize, trials: usize, jobs: Option<usize>, threads: Option<usize>) -> (usize, usize) {
    let cores = cores.max(1);
    let jobs = jobs.unwrap_or(cores.min(trials.max(1))).max(1);
    let threads = threads.unwrap_or((cores / jobs).max(1)).max(1);
    (jobs, threads)
}

fn write_tables(r: &StudyResult) -> Result<(), String> {
    let keys = r.keys();
    let mut w = csv::Writer::from_path(r.dir.join("aggregate.csv")).map_err(|e| e.to_string())?;
    let mut head: Vec<String> = keys.clone();
    head.push("trials".into());
    for (m, _) in metrics() {
        head.push(format!("{m}_mean"));
        head.push(format!("{m}_ci95"));
    }
    w.write_record(&head).map_err(|e| e.to_string())?;
    for (pi, p) in r.points.iter().enumerate() {
        let mut rec: Vec<String> = p.0.iter().map(|(_, v)| v.clone()).collect();
        rec.push(r.of_point(pi).count().to_string());
        for (m, _) in metrics() {
            let e = r.estimate(pi, m);
            rec.push(format!("{:.4}", e.mean));
            rec.push(format!("{:.4}", e.ci));
        }
        w.write_record(&rec).map_err(|e| e.to_string())?;
    }
    w.flush().map_err(|e| e.to_string())?;
    if r.from_csv > 0 {
        // Read back from trials.csv: no time series to average; the file from the run stays.
        return Ok(());
    }
    // Collected, updates and queries over time, and whatever a time-series plot of the study shows.
    let mut cols: Vec<&str> = vec!["collected", "updates", "queries"];
    for spec in r.study.plot.iter().filter(|p| p.kind == PlotKind::Timeseries) {
        for y in &spec.y {
            if !cols.contains(&y.as_str()) {
                cols.push(y);
            }
        }
    }
    let mut w = csv::Writer::from_path(r.dir.join("timeseries.csv")).map_err(|e| e.to_string())?;
    let mut head = keys.clone();
    head.push("tick".into());
    for c in &cols {
        head.push(format!("{c}_mean"));
        head.push(format!("{c}_ci95"));
    }
    w.write_record(&head).map_err(|e| e.to_string())?;
    for (pi, p) in r.points.iter().enumerate() {
        let series: Vec<_> = cols
            .iter()
            .map(|c| {
                let col = column(c);
                r.series(pi, |row| row.value(col).unwrap_or(0.0))
            })
            .collect();
        for (i, (tick, _)) in series[0].iter().enumerate() {
            let mut rec: Vec<String> = p.0.iter().map(|(_, v)| v.clone()).collect();
            rec.push(tick.to_string());
            for s in &series {
                let e = s[i].1;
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

#[cfg(test)]
mod tests {
    use super::share_cores;

    #[test]
    fn trials_take_the_cores_first_and_threads_what_is_left() {
        assert_eq!(share_cores(2, 40, None, None), (2, 1), "a study fills the cores with trials");
        assert_eq!(share_cores(2, 1, None, None), (1, 2), "one trial gets every core");
        assert_eq!(share_cores(8, 3, None, None), (3, 2));
        assert_eq!(share_cores(8, 0, None, None), (1, 8), "nothing to run");
        assert_eq!(share_cores(8, 40, Some(2), None), (2, 4), "--jobs leaves the rest to threads");
        assert_eq!(share_cores(8, 40, None, Some(3)), (8, 3), "--threads as given");
        assert_eq!(share_cores(0, 5, Some(0), Some(0)), (1, 1), "never zero");
    }
}
