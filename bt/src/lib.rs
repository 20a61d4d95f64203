//! IKT-BT behavior trees, free of any network: the tree as data and its flat
//! engine (`tree`), the leaf registry, the stringBT text (`stringbt`),
//! BehaviorTree.CPP XML and Graphviz exports (`export`), BehaviorTree.CPP
//! XML in (`import`: trees authored in Groot2), and knowledge
//! (`knowledge`: items Sequence(s_q, T_ka*), merging into T_NK, the
//! eavesdrop buffer, algorithms 1 and 2 of the paper), and a robot group's
//! own tree read into items (`group`). A robot of one's own
//! can use it without the rest of the project.
//!
//! ```
//! use ikt_bt::{knowledge::Item, stringbt, tree::{Act, Cond, Flat, Leaves, Status}};
//! use ikt_wire::Colour;
//!
//! // The knowledge item for red targets, printed and parsed back.
//! let item = Item::for_colour(Colour::Red);
//! let text = stringbt::print(&item.tree());
//! assert_eq!(stringbt::parse(&text).unwrap(), item.tree());
//!
//! // Ticked against leaves of one's own: a red target is in view.
//! struct Seeing;
//! impl Leaves for Seeing {
//!     fn condition(&mut self, c: Cond) -> bool {
//!         matches!(c, Cond::TargetSeen | Cond::TargetIs(Colour::Red))
//!     }
//!     fn action(&mut self, _: Act) -> Status {
//!         Status::Success
//!     }
//! }
//! // The tree compiled to its flat form, the one engine that ticks.
//! assert_eq!(Flat::new(&item.tree()).tick(&mut Seeing), Status::Success);
//! ```

#![warn(missing_docs)]

pub mod export;
pub mod group;
pub mod import;
pub mod knowledge;
pub mod stringbt;
pub mod tree;
