//! `ikt sweep`'s trials: the study crate's sweep runs each through one of
//! the two runners here, every robot a task of this process on the in-memory
//! bus (the default: fast, and bit-identical) or the fully distributed way (a
//! world-server and a process per robot over zenoh, `--layout processes`).

use crate::runcmd::{self, Layout, RunArgs};
use ikt_net::parallel::Pool;
use ikt_study::sweep::{read_trial, Runner, SweepArgs};
use ikt_world::checkpoint::{Checkpoint, Refused};
use ikt_world::metrics::{Row, Summary};
use ikt_world::scenario::Scenario;
use indicatif::ProgressBar;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug, Clone)]
/// `ikt sweep`: run one or more studies.
pub struct SweepCmd {
    #[command(flatten)]
    /// What to run and where the results go.
    pub sweep: SweepArgs,
    /// `processes` runs every trial the fully distributed way
    #[arg(long, value_enum, default_value = "tasks")]
    pub layout: Layout,
}

/// A trial runner of either layout.
#[derive(Clone, Debug)]
pub struct Trials {
    layout: Layout,
    /// The `ikt` binary (needed only by the processes layout).
    exe: PathBuf,
}

impl Trials {
    /// Every trial in this process on the in-memory bus.
    pub fn in_memory() -> Trials {
        Trials { layout: Layout::Tasks, exe: PathBuf::from("ikt") }
    }

    /// Trials of `layout`; `exe` is the `ikt` binary the processes layout starts.
    pub fn new(layout: Layout, exe: &Path) -> Trials {
        Trials { layout, exe: exe.to_path_buf() }
    }
}

/// `ikt sweep`: its exit status.
pub fn main(a: &SweepCmd, exe: &Path) -> i32 {
    ikt_study::sweep::main(&a.sweep, &Trials::new(a.layout, exe))
}

impl Runner for Trials {
    fn in_process(&self) -> bool {
        self.layout == Layout::Tasks
    }

    fn run(&self, scenario: &Scenario, dir: &Path, run: &str, pool: &Pool) -> Result<(Summary, Vec<Row>), String> {
        std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
        match self.layout {
            Layout::Tasks => {
                // An interrupted trial goes on from its last checkpoint (one of
                // another scenario or damaged is refused: the trial starts over).
                let resume = match Checkpoint::load(dir, scenario) {
                    Ok(c) => Some(Box::new(c)),
                    Err(Refused::Io(_)) => None,
                    Err(e) => {
                        tracing::warn!("{}: {e}; running the trial from its start", dir.display());
                        None
                    }
                };
                let mo = crate::inproc::MemOptions {
                    record: None,
                    pool: pool.clone(),
                    hosts: 0,
                    checkpoints: Some(dir.to_path_buf()),
                    resume,
                };
                let r = crate::inproc::run_mem_with(scenario.clone(), run, mo, |_| {})?;
                ikt_world::results::write_trial(dir, &r).map_err(|e| e.to_string())?;
                if !r.summary.complete {
                    return Err(format!("stopped at tick {}: kept on disk, rerun next time", r.summary.ticks_run));
                }
                Ok((r.summary, r.rows))
            }
            Layout::Processes => {
                let f = dir.join("input.toml");
                std::fs::write(&f, scenario.to_toml()).map_err(|e| e.to_string())?;
                let mut args = RunArgs::quiet(f, dir.to_path_buf(), run.to_string());
                if Checkpoint::load(dir, scenario).is_ok() {
                    args = RunArgs { resume: Some(dir.to_path_buf()), ..args };
                }
                runcmd::run_processes(&args, &self.exe, &ProgressBar::hidden())?;
                read_trial(dir).ok_or_else(|| "no results".into())
            }
        }
    }
}
