//! The world-server: arena, physics, sensing, the radio model, the tick
//! barrier, metrics and result files. `world::World` is pure; `server`
//! drives it over any transport; the binary is a thin main.

#![warn(missing_docs)]

pub mod barrier;
pub mod cli;
pub mod grid;
pub mod metrics;
pub mod physics;
pub mod radio;
mod record;
pub mod results;
pub mod scenario;
pub mod server;
pub mod signals;
pub mod world;
