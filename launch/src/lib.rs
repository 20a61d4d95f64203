//! The `ikt` launcher: runs (processes, tasks, in-memory), sweeps, benchmarks
//! and tree exports, composed from the world and agent libraries.

//!
//! ```
//! use ikt_world::scenario::Scenario;
//!
//! // A whole trial in this process on the in-memory bus (what sweeps use).
//! let sets = ["ticks=200".to_string()];
//! let s = Scenario::from_toml(include_str!("../../scenarios/smoke.toml"), &sets).unwrap();
//! let r = ikt_launch::inproc::run_mem(s, "doc", |_| {}).unwrap();
//! assert_eq!(r.summary.ticks_run, 200);
//! ```

#![warn(missing_docs)]

pub mod alloc;
pub mod bench;
pub mod btexport;
pub mod certs;
pub mod host;
pub mod inproc;
pub mod machine;
pub mod procs;
pub mod runcmd;
pub mod same;
pub mod snapshot;
pub mod trials;
pub mod view;
