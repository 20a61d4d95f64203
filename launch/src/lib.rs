//! The `ikt` launcher: runs (processes, tasks, in-memory), sweeps, benchmarks
//! and tree exports, composed from the world and agent libraries.

#![warn(missing_docs)]

pub mod bench;
pub mod btexport;
pub mod certs;
pub mod claims;
pub mod inproc;
pub mod plots;
pub mod procs;
pub mod report;
pub mod runcmd;
pub mod scale;
pub mod snapshot;
pub mod stats;
pub mod study;
pub mod sweep;
pub mod view;
