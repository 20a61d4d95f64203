//! The transport interface: publish, subscribe, liveliness. The world and the
//! agents are written against it only, so zenoh (`zenoh_transport`) and the
//! in-memory bus for fast sweeps (`mem`) are interchangeable.

use crate::keys::{Key, Pattern, Presence};
use std::any::Any;
use std::collections::HashMap;
use std::fmt;
use std::sync::Arc;

/// Called with every message whose key matches; must not block for long.
pub type Callback = Box<dyn Fn(Key, &[u8]) + Send + Sync>;
/// Called when a presence token appears (`true`) or goes (`false`).
pub type PresenceCallback = Box<dyn Fn(Presence, bool) + Send + Sync>;

#[derive(Debug)]
/// A transport operation that failed, with the reason.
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

/// A declared publisher: puts on one key, set up once, outside any callback
/// (a transport may route a declared key faster than a one-off put).
pub struct Publisher(Box<dyn Fn(Vec<u8>) + Send + Sync>);

impl Publisher {
    /// Wrap a put function.
    pub fn new(put: impl Fn(Vec<u8>) + Send + Sync + 'static) -> Publisher {
        Publisher(Box::new(put))
    }

    /// Publish one message (a failure is logged by the transport, never fatal).
    pub fn put(&self, payload: Vec<u8>) {
        (self.0)(payload)
    }
}

/// What the world and the agents need from a network: publish, subscribe,
/// presence. Implemented by zenoh (`zenoh_transport`) and the in-memory bus
/// (`mem`); a third transport implements this trait and nothing else.
pub trait Transport: Send + Sync {
    /// Publish one message. A failure is logged, never fatal: a lost message
    /// is the fault the barrier's deadline exists for.
    fn publish(&self, key: Key, payload: Vec<u8>);
    /// Declare a publisher for a key published every tick.
    fn publisher(&self, key: Key) -> Result<Publisher, TransportError>;
    /// Call `cb` with every message whose key matches `pattern`, until the
    /// subscription is dropped.
    fn subscribe(&self, pattern: Pattern, cb: Callback) -> Result<Subscription, TransportError>;
    /// Declare `who` present until the token is dropped.
    fn declare_presence(&self, who: Presence) -> Result<Token, TransportError>;
    /// Watch every presence token of the run, including those already there.
    fn watch_presence(&self, cb: PresenceCallback) -> Result<Subscription, TransportError>;
    /// Messages received on the run's key space that are not keys of the run
    /// (foreign or malformed). A transport that cannot carry them counts none.
    fn foreign_messages(&self) -> u64 {
        0
    }
}

/// A participant's way out: publishers declared once for the keys it
/// publishes every tick, one-off puts for the others (radio keys follow the
/// sender's cell).
pub struct Outlet {
    transport: Arc<dyn Transport>,
    declared: HashMap<Key, Publisher>,
}

impl Outlet {
    /// Declare publishers for `keys` on `transport`.
    pub fn new(transport: Arc<dyn Transport>, keys: impl IntoIterator<Item = Key>) -> Result<Outlet, TransportError> {
        let mut declared = HashMap::new();
        for k in keys {
            declared.insert(k, transport.publisher(k)?);
        }
        Ok(Outlet { transport, declared })
    }

    /// Publish on `key`, through its publisher if it has one.
    pub fn put(&self, key: Key, payload: Vec<u8>) {
        match self.declared.get(&key) {
            Some(p) => p.put(payload),
            None => self.transport.publish(key, payload),
        }
    }

    /// The transport underneath.
    pub fn transport(&self) -> &Arc<dyn Transport> {
        &self.transport
    }
}
