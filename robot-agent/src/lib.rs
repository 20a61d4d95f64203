//! The robot agent: state manager (blackboard), live behavior tree, knowledge
//! (L_ks, L_ka, buffer) and the four modalities. `agent::Agent` is a pure state
//! machine; `runner` drives it over any transport; the binary is a thin main.

//!
//! ```
//! use ikt_agent::agent::{Agent, Effect, Outbox};
//! use ikt_wire::codec::encode;
//! use ikt_wire::keys::Key;
//! use ikt_wire::msg::{Pose, SensorSample, COLLISION_SENSORS};
//! use ikt_wire::{Modality, RobotId, RobotType};
//!
//! // One robot stepped without any transport: its tick-0 sample in, its action out.
//! let mut agent = Agent::new(RobotId(0));
//! let sample = SensorSample {
//!     tick: 0,
//!     pose: Pose { x: 500.0, y: 500.0, heading: 0.0 },
//!     target: None,
//!     collision: [f32::INFINITY; COLLISION_SENSORS],
//!     zone: None,
//!     carrying: None,
//!     expect: vec![],
//!     setup: Some(Box::new(ikt_agent::fixtures::setup(RobotType::Ignorant, Modality::Ebu, 1))),
//!     finish: false,
//!     epoch: 0,
//!     checkpoint: false,
//!     restore: None,
//! };
//! let mut out = Outbox::new();
//! agent.on_sense(&encode(&sample), &mut out);
//! assert!(out.iter().any(|e| matches!(e, Effect::Publish(Key::Act(RobotId(0)), _))));
//! ```

#![warn(missing_docs)]

pub mod agent;
pub mod blackboard;
pub mod checkpoint;
pub mod fixtures;
mod leaves;
pub mod modality;
mod report;
pub mod runner;
pub mod trees;
pub mod trust;

pub use agent::Agent;
pub mod cli;
