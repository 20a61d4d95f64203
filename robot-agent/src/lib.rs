//! The robot agent: state manager (blackboard), live behavior tree, knowledge
//! (L_ks, L_ka, buffer) and the four modalities. `agent::Agent` is a pure state
//! machine; `runner` drives it over any transport; the binary is a thin main.

#![warn(missing_docs)]

pub mod agent;
pub mod blackboard;
pub mod fixtures;
mod leaves;
pub mod runner;
pub mod trees;

pub use agent::Agent;
pub mod cli;
