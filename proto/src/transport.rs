//! The transport interface: publish, subscribe, liveliness. The world and the
//! agents are written against it only, so zenoh (`zenoh_transport`) and the
//! in-memory bus for fast sweeps (`mem`) are interchangeable.

use crate::keys::{Key, Pattern, Presence};
use std::any::Any;
use std::fmt;

/// Called with every message whose key matches; must not block for long.
pub type Callback = Box<dyn Fn(Key, &[u8]) + Send + Sync>;
/// Called when a presence token appears (`true`) or goes (`false`).
pub type PresenceCallback = Box<dyn Fn(Presence, bool) + Send + Sync>;

#[derive(Debug)]
pub struct TransportError(pub String);

impl fmt::Display for TransportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "transport: {}", self.0)
    }
}

impl std::error::Error for TransportError {}

/// Keeps a subscription alive; dropping it undeclares.
pub struct Subscription(#[allow(dead_code)] pub Box<dyn Any + Send + Sync>);

/// Keeps a presence token alive; dropping it withdraws the token.
pub struct Token(#[allow(dead_code)] pub Box<dyn Any + Send + Sync>);

pub trait Transport: Send + Sync {
    /// Publish one message. Failures are logged and counted, never fatal:
    /// a lost message is the fault the barrier's deadline exists for.
    fn publish(&self, key: Key, payload: Vec<u8>);
    /// Declare publishers for these keys now, outside any callback (zenoh
    /// must not declare from inside its own callbacks on a one-thread runtime).
    fn prepare(&self, _keys: &[Key]) -> Result<(), TransportError> {
        Ok(())
    }
    fn subscribe(&self, pattern: Pattern, cb: Callback) -> Result<Subscription, TransportError>;
    fn declare_presence(&self, who: Presence) -> Result<Token, TransportError>;
    /// Watch every presence token of the run, including those already there.
    fn watch_presence(&self, cb: PresenceCallback) -> Result<Subscription, TransportError>;
    /// Messages received on keys this run does not know (foreign or malformed).
    fn foreign_messages(&self) -> u64;
}
