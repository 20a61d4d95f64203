//! Studies of IKT-BT runs: a study file (a base scenario, a grid, seeds and
//! the paper's claims it tests), the sweep that runs its trials through a
//! [`sweep::Runner`] the caller provides (the `ikt` launcher runs them in
//! memory or as processes), and what the finished trials yield: aggregates,
//! statistics, the claims' verdicts, reports and plots.
//!
//! Modules depend one way: `stats` and `grid` on nothing here; `claims` on
//! `grid`; `study` on `claims` and `stats`; `report` and `plots` on those;
//! `sweep` on all of them.

#![warn(missing_docs)]

pub mod claims;
pub mod grid;
pub mod plots;
pub mod report;
pub mod stats;
pub mod study;
pub mod sweep;
