//! The world-server: arena, physics, sensing, the radio model, the tick
//! barrier, metrics and result files. `world::World` is pure; `server`
//! drives it over any transport; the binary is a thin main.

//!
//! ```
//! use ikt_wire::msg::{Action, RobotState};
//! use ikt_world::{scenario::Scenario, world::World};
//!
//! // A world of three robots advanced by hand: every robot stands still.
//! let mut s = Scenario::default();
//! s.robots.ignorant = 3;
//! s.validate().unwrap();
//! let mut w = World::new(s);
//! let still: Vec<Option<Action>> = (0..3).map(|_| Some(Action::idle(0, RobotState::Waiting))).collect();
//! let before = w.sample(0, false).pose;
//! w.apply(&still);
//! assert_eq!(w.tick, 1);
//! assert_eq!(w.sample(0, false).pose, before);
//! ```

#![warn(missing_docs)]

pub mod barrier;
pub mod checkpoint;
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
