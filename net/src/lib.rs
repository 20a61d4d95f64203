//! The IKT-BT network: the transport seam the world and the agents are
//! written against (`transport`: publish, subscribe, presence; `payload`: what a publication carries), the
//! in-memory bus for fast sweeps (`mem`) and its threads (`parallel`), zenoh (`config`, the one builder
//! of every session's configuration; `zenoh_transport`) and the TLS access
//! rules (`tls`); host hubs: the world's side (`hublink`) and the hub's relay (`relay`); prefetching the next
//! receiver's state (`warm`).

//!
//! ```
//! use ikt_net::mem::{MemBus, MemTransport};
//! use ikt_net::transport::Transport;
//! use ikt_wire::keys::{Key, Pattern};
//! use ikt_wire::RobotId;
//! use std::sync::{Arc, Mutex};
//!
//! // Two participants on the in-memory bus: what one publishes, the other hears.
//! let bus = MemBus::new();
//! let (world, robot) = (MemTransport::new(&bus), MemTransport::new(&bus));
//! let heard = Arc::new(Mutex::new(Vec::new()));
//! let h = heard.clone();
//! let _sub = robot
//!     .subscribe(Pattern::Exact(Key::Sense(RobotId(0))), Box::new(move |_, p| h.lock().unwrap().push(p.to_vec())))
//!     .unwrap();
//! world.publish(Key::Sense(RobotId(0)), b"sample".to_vec());
//! assert_eq!(*heard.lock().unwrap(), vec![b"sample".to_vec()]);
//! ```

#![warn(missing_docs)]

pub mod config;
pub mod driver;
pub mod hublink;
pub mod mem;
pub mod parallel;
pub mod payload;
pub mod relay;
pub mod tls;
pub mod transport;
pub mod warm;
pub mod zenoh_transport;
