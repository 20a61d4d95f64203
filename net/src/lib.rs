//! The IKT-BT network: the transport seam the world and the agents are
//! written against (`transport`: publish, subscribe, presence), the
//! in-memory bus for fast sweeps (`mem`), zenoh (`config`, the one builder
//! of every session's configuration; `zenoh_transport`) and the TLS access
//! rules (`tls`).

#![warn(missing_docs)]

pub mod config;
pub mod mem;
pub mod tls;
pub mod transport;
pub mod zenoh_transport;
