//! The native half of the `ikt` Python package: scenarios loaded and runs and
//! sweeps driven by the same code as `ikt run --layout tasks --transport mem`
//! and `ikt sweep`. The Python half (`ikt/__init__.py`) turns the results
//! into dicts and pandas DataFrames and gives the functions their docs.
//!
//! A run goes on a thread of its own while the calling thread, without the
//! GIL, polls Python's signals: Ctrl-C stops the run as it stops `ikt run`,
//! with what it measured, and is raised once the results are kept.

use ikt_launch::runcmd::{self, TransportKind};
use ikt_launch::trials::Trials;
use ikt_net::parallel::Pool;
use ikt_study::sweep::SweepArgs;
use ikt_world::scenario::{Scenario, ScenarioError};
use ikt_world::signals;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A bad scenario: ValueError((message, key, reason)); the Python half
/// raises it as `ikt.ScenarioError` with `.key` and `.reason`.
fn scenario_error(path: &Path, e: ScenarioError) -> PyErr {
    PyValueError::new_err((format!("{}: {e}", path.display()), e.key, e.reason))
}

fn load(path: &Path, sets: &[String]) -> PyResult<Scenario> {
    Scenario::from_file(path, sets).map_err(|e| scenario_error(path, e))
}

/// Run `work` on its own thread; Ctrl-C in Python asks it to stop. Returns
/// its value and whether it was interrupted.
fn interruptible<T: Send + 'static>(py: Python<'_>, work: impl FnOnce() -> T + Send + 'static) -> PyResult<(T, bool)> {
    signals::clear();
    let h = std::thread::spawn(work);
    let mut interrupted = false;
    while !h.is_finished() {
        py.detach(|| std::thread::sleep(Duration::from_millis(20)));
        if !interrupted && py.check_signals().is_err() {
            interrupted = true;
            signals::request_stop();
        }
    }
    let r = h.join().map_err(|_| PyRuntimeError::new_err("the run panicked"));
    signals::clear();
    Ok((r?, interrupted))
}

/// The scenario as run (JSON), defaults filled in and a group's tree read.
#[pyfunction]
fn scenario_json(path: PathBuf, sets: Vec<String>) -> PyResult<String> {
    let s = load(&path, &sets)?;
    serde_json::to_string(&s).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// Run a scenario in this process on the in-memory bus (with `out`,
/// checkpoints go there; with `resume`, the run in that folder goes on from
/// its last checkpoint). Returns (summary JSON, timeseries CSV, trees JSON,
/// scenario TOML, interrupted).
#[pyfunction]
#[pyo3(signature = (path, sets, threads=None, out=None, progress=true, resume=None))]
fn run(
    py: Python<'_>,
    path: Option<PathBuf>,
    sets: Vec<String>,
    threads: Option<usize>,
    out: Option<PathBuf>,
    progress: bool,
    resume: Option<PathBuf>,
) -> PyResult<(String, String, String, String, bool)> {
    let (scenario, checkpoint, out) = match (&resume, &path) {
        (Some(dir), _) => {
            if !sets.is_empty() {
                return Err(PyValueError::new_err("resume= continues a run as it was: no seed= or set="));
            }
            let s = load(&dir.join("scenario.toml"), &[])?;
            let c = ikt_world::checkpoint::Checkpoint::load(dir, &s)
                .map_err(|e| PyRuntimeError::new_err(format!("{}: {e}", dir.display())))?;
            (s, Some(Box::new(c)), Some(out.clone().unwrap_or_else(|| dir.clone())))
        }
        (None, Some(p)) => (load(p, &sets)?, None, out.clone()),
        (None, None) => return Err(PyValueError::new_err("a scenario path, or resume= a run's folder")),
    };
    if let (Some(dir), None) = (&out, &checkpoint) {
        ikt_world::results::TrialWriter::create(dir, &scenario)
            .map_err(|e| PyRuntimeError::new_err(format!("{}: {e}", dir.display())))?;
    }
    let pool = Pool::new(threads.unwrap_or_else(Pool::cores)).map_err(PyValueError::new_err)?;
    let run_name = format!("py-{}-{}", std::process::id(), scenario.seed);
    let ticks = scenario.ticks;
    let out2 = out.clone();
    let work = move || {
        let pb = runcmd::bar(ticks, !progress);
        let mo = ikt_launch::inproc::MemOptions { record: None, pool, hosts: 0, checkpoints: out2, resume: checkpoint };
        let r = runcmd::run_in_process_with(scenario, &run_name, TransportKind::Mem, mo, &pb);
        pb.finish_and_clear();
        r
    };
    let (r, interrupted) = interruptible(py, work)?;
    let r = r.map_err(PyRuntimeError::new_err)?;
    if let Some(dir) = &out {
        ikt_world::results::write_trial(dir, &r)
            .map_err(|e| PyRuntimeError::new_err(format!("{}: {e}", dir.display())))?;
    }
    let summary = serde_json::to_string(&r.summary).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let csv = String::from_utf8_lossy(&ikt_world::results::timeseries_csv(&r)).into_owned();
    let trees: std::collections::BTreeMap<usize, &str> =
        r.trees.iter().enumerate().filter_map(|(i, t)| t.as_deref().map(|t| (i, t))).collect();
    let trees = serde_json::to_string(&trees).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((summary, csv, trees, r.scenario.to_toml(), interrupted))
}

/// Run studies as `ikt sweep` does. Returns ((name, folder) of each study, failed trials).
/// `shard` = (I, N) runs only the I-th of N slices of the trials (no report);
/// `report_only` runs nothing and writes the report of what is in `out`.
#[pyfunction]
#[pyo3(signature = (studies, sets, out=None, trials=None, ticks=None, jobs=None, threads=None, progress=true, shard=None, report_only=false))]
#[allow(clippy::too_many_arguments)]
fn sweep(
    py: Python<'_>,
    studies: Vec<PathBuf>,
    sets: Vec<String>,
    out: Option<PathBuf>,
    trials: Option<u32>,
    ticks: Option<u64>,
    jobs: Option<usize>,
    threads: Option<usize>,
    progress: bool,
    shard: Option<(u32, u32)>,
    report_only: bool,
) -> PyResult<(Vec<(String, String)>, usize)> {
    let shard = match shard {
        None => None,
        Some((index, of)) if index >= 1 && index <= of => Some(ikt_study::sweep::Shard { index, of }),
        Some((index, of)) => return Err(PyValueError::new_err(format!("shard {index}/{of}: need 1 <= I <= N"))),
    };
    if shard.is_some() && report_only {
        return Err(PyValueError::new_err("a shard writes no report: shard and report_only exclude each other"));
    }
    let a = SweepArgs {
        studies,
        trials,
        ticks,
        sets,
        jobs,
        threads,
        out,
        quiet: !progress,
        shard,
        report_only,
        presets: vec![],
    };
    let (r, interrupted) = interruptible(py, move || ikt_study::sweep::sweep(&a, &Trials::in_memory()))?;
    let done = r.map_err(PyRuntimeError::new_err)?;
    if interrupted {
        return Err(PyKeyboardInterrupt::new_err(format!(
            "the sweep was stopped: finished trials are kept, {} to run again next time",
            done.failed
        )));
    }
    Ok((done.dirs.iter().map(|(n, d)| (n.clone(), d.display().to_string())).collect(), done.failed))
}

/// summary.json without the fields that depend on the process layout.
#[pyfunction]
fn comparable(summary_json: &str) -> PyResult<String> {
    let v: serde_json::Value = serde_json::from_str(summary_json).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(ikt_world::metrics::comparable(v).to_string())
}

/// The native module.
#[pymodule]
fn _ikt(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(comparable, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
