//! The IKT-BT wire: identifiers, key expressions, message types, the codec,
//! behavior trees as data (AST, stringBT text, exports), the zenoh configuration
//! builder and the transport interface shared by the world and the agents.
//!
//! Nothing here knows about physics or agent logic; `world-server` and
//! `robot-agent` meet only through the types of this crate.

#![warn(missing_docs)]

pub mod bt;
pub mod cells;
pub mod codec;
pub mod config;
pub mod counters;
pub mod export;
pub mod keys;
pub mod mem;
pub mod model;
pub mod msg;
pub mod stringbt;
pub mod tls;
pub mod transport;
pub mod types;
pub mod zenoh_transport;

pub use types::{Colour, Modality, RobotId, RobotType};
