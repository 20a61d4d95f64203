//! The IKT-BT wire: identifiers, key expressions, radio cells, message
//! types, the counters, the model choices, the codec, and the remainder of a
//! turn that both sides take of a heading. What the world and the robots say
//! to each other, and nothing else: no behavior trees, no network, no
//! physics or agent logic.

//!
//! ```
//! use ikt_wire::codec::{decode, encode};
//! use ikt_wire::keys::{Key, Keys, RunName};
//! use ikt_wire::msg::{Action, RobotState};
//! use ikt_wire::RobotId;
//!
//! // An action on the wire: header, version, postcard body; and its key.
//! let a = Action::idle(7, RobotState::Carrying);
//! let bytes = encode(&a);
//! assert_eq!(decode::<Action>(&bytes).unwrap(), a);
//! assert!(decode::<Action>(&bytes[..4]).is_err(), "garbage is an error value, never a panic");
//! let keys = Keys::new(RunName::new("trial-1").unwrap());
//! assert_eq!(keys.key(Key::Act(RobotId(3))), "ikt/trial-1/world/act/3");
//! assert_eq!(keys.parse("ikt/trial-1/world/act/3"), Some(Key::Act(RobotId(3))));
//! ```

#![warn(missing_docs)]

pub mod angle;
pub mod cells;
pub mod codec;
pub mod counters;
mod fastpath;
pub mod hub;
pub mod interned;
pub mod keys;
pub mod model;
pub mod msg;
pub mod trust;
pub mod types;

pub use types::{Colour, HubId, Modality, RobotId, RobotType};
