//! The IKT-BT wire: identifiers, key expressions, radio cells, message
//! types, the counters, the model choices and the codec. What the world and
//! the robots say to each other, and nothing else: no behavior trees, no
//! network, no physics or agent logic.

#![warn(missing_docs)]

pub mod cells;
pub mod codec;
pub mod counters;
pub mod keys;
pub mod model;
pub mod msg;
pub mod types;

pub use types::{Colour, Modality, RobotId, RobotType};
