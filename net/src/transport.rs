//! The transport interface: publish, subscribe, liveliness. The world and the
//! agents are written against it only, so zenoh (`zenoh_transport`) and the
//! in-memory bus for fast sweeps (`mem`) are interchangeable.

use crate::payload::{Message, Payload};
use ikt_wire::keys::{Key, Pattern, Presence};
use std::any::Any;
use std::fmt;
use std::sync::Arc;

/// Called with every message whose key matches; must not block for long.
pub type Callback = Box<dyn Fn(Key, &[u8]) + Send + Sync>;
/// A [`Callback`] that takes a message handed over in-process as it is.
pub type PayloadCallback = Box<dyn Fn(Key, Payload<'_>) + Send + Sync>;

/// A receiver that takes several messages in one go (the one driver's role,
/// under one lock instead of one per message). The in-memory bus hands it a
/// run of consecutive actions meant for it alone (the world's intake).
pub trait RunReceiver: Send + Sync {
    /// Who it is: subscriptions with the same id reach the same receiver.
    fn id(&self) -> usize;
    /// Handle messages from the front of `run`, in order, exactly as its
    /// callback would one at a time, and stop after one whose handling asks
    /// for a subscription to change (which must take effect before the
    /// next). Returns how many it handled: at least one of a non-empty run.
    /// A handled message may be taken out (left as `Message::default()`), so
    /// that the receiver keeps it without a copy.
    fn take_run(&self, run: &mut [(Key, Message)]) -> usize;
    /// Where the state its messages are handled with lies, for a transport
    /// that knows which receiver comes next to prefetch (see [`crate::warm`]).
    fn warm(&self) -> Option<crate::warm::Warm> {
        None
    }
}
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
pub struct Publisher(Box<dyn Fn(Message) + Send + Sync>);

impl Publisher {
    /// Wrap a put function of bytes (a message not yet encoded is encoded first).
    pub fn new(put: impl Fn(Vec<u8>) + Send + Sync + 'static) -> Publisher {
        Publisher(Box::new(move |m: Message| put(m.into_bytes())))
    }

    /// Wrap a put function that carries messages as they are (in-process only).
    pub fn of_messages(put: impl Fn(Message) + Send + Sync + 'static) -> Publisher {
        Publisher(Box::new(put))
    }

    /// Publish one message (a failure is logged by the transport, never fatal).
    pub fn put(&self, msg: Message) {
        (self.0)(msg)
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
    /// [`Transport::subscribe`], for a receiver that also takes a message
    /// handed over in-process. By default everything arrives as bytes.
    fn subscribe_payload(&self, pattern: Pattern, cb: PayloadCallback) -> Result<Subscription, TransportError> {
        self.subscribe(pattern, Box::new(move |k, b| cb(k, Payload::Bytes(b))))
    }
    /// [`Transport::subscribe_payload`], for a receiver that can also take a
    /// run of messages at once (`run`: the same receiver as `cb`). By
    /// default `run` is not used.
    fn subscribe_run(
        &self,
        pattern: Pattern,
        cb: PayloadCallback,
        run: Arc<dyn RunReceiver>,
    ) -> Result<Subscription, TransportError> {
        drop(run);
        self.subscribe_payload(pattern, cb)
    }
    /// Declare `who` present until the token is dropped.
    fn declare_presence(&self, who: Presence) -> Result<Token, TransportError>;
    /// Watch every presence token of the run, including those already there.
    fn watch_presence(&self, cb: PresenceCallback) -> Result<Subscription, TransportError>;
    /// Watch one presence token (an agent watches the world's only: with
    /// every agent watching every token, a start would cost n² callbacks).
    fn watch_presence_of(&self, who: Presence, cb: PresenceCallback) -> Result<Subscription, TransportError> {
        self.watch_presence(Box::new(move |p, alive| {
            if p == who {
                cb(p, alive)
            }
        }))
    }
    /// Messages received on the run's key space that are not keys of the run
    /// (foreign or malformed). A transport that cannot carry them counts none.
    fn foreign_messages(&self) -> u64 {
        0
    }
    /// With host hubs: what each hub had refused, by reason (in
    /// `foreign_messages` too). Empty for a transport without hubs.
    fn hub_refusals(&self) -> std::collections::BTreeMap<ikt_wire::HubId, ikt_wire::hub::HubRefusals> {
        Default::default()
    }
    /// Publish a message that must not be lost to congestion (a hub's batch:
    /// large, one link, and the run waits for it). zenoh sends these from a
    /// thread of its own that waits for room in the link's queue, so that a
    /// caller inside a zenoh callback never waits on the runtime it occupies;
    /// order among them is kept. By default, `publish`.
    fn publish_reliable(&self, key: Key, payload: Vec<u8>) {
        self.publish(key, payload)
    }
    /// Send whatever this transport holds back to batch (a hub link: the
    /// tick's samples per hub). The world calls it after each burst of
    /// publishes; a transport that sends at once has nothing to do.
    fn flush(&self) {}
    /// Whether a message published through a declared publisher reaches
    /// the subscribers as it is, unencoded (the in-memory bus): then a
    /// publisher need not encode it first. By default, no.
    fn hands_over_messages(&self) -> bool {
        false
    }
    /// Publish these in order, as one publication each. Called by `Outlet`
    /// only on a transport that hands over messages (the in-memory bus takes
    /// a tick's samples as one entry of its queue); by default, one by one.
    fn publish_all(&self, msgs: Vec<(Key, Message)>) {
        for (k, m) in msgs {
            self.publish(k, m.into_bytes());
        }
    }
    /// Messages this participant received and sent so far (what its network
    /// handling costs per tick). A transport that does not count says 0.
    fn traffic(&self) -> Traffic {
        Traffic::default()
    }
}

/// Messages through one participant's transport.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Traffic {
    /// Messages delivered to its callbacks.
    pub received: u64,
    /// Messages it published.
    pub sent: u64,
    /// Messages it could not send because their key's queue was full (a
    /// receiver that stopped reading: a hub whose batches pile up).
    pub dropped: u64,
}

/// Counts a participant's traffic (shared by its callbacks and publishers).
#[derive(Debug, Default)]
pub struct TrafficCounter {
    received: std::sync::atomic::AtomicU64,
    sent: std::sync::atomic::AtomicU64,
}

impl TrafficCounter {
    /// One message received.
    pub fn received(&self) {
        self.received_n(1)
    }
    /// `n` messages received.
    pub fn received_n(&self, n: u64) {
        self.received.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    }
    /// `n` messages sent.
    pub fn sent(&self, n: u64) {
        self.sent.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    }
    /// The counts so far.
    pub fn get(&self) -> Traffic {
        use std::sync::atomic::Ordering::Relaxed;
        Traffic { received: self.received.load(Relaxed), sent: self.sent.load(Relaxed), dropped: 0 }
    }
}

/// A participant's way out: publishers declared once for the keys it
/// publishes every tick, one-off puts for the others (radio keys follow the
/// sender's cell).
pub struct Outlet {
    transport: Arc<dyn Transport>,
    /// Declared publishers of sense and action keys, by robot id (the bulk
    /// of the traffic: found without hashing), and of any other key.
    sense: ById,
    act: ById,
    other: Vec<(Key, Publisher)>,
}

/// Publishers by robot id: an agent's one action key inline (with 10 000
/// robots a separate list was a cache miss a robot and tick), the world's
/// sense keys dense from the lowest id declared.
#[derive(Default)]
enum ById {
    #[default]
    Empty,
    One(usize, Publisher),
    Dense {
        first: usize,
        slots: Vec<Option<Publisher>>,
    },
}

impl ById {
    fn insert(&mut self, r: usize, p: Publisher) {
        match std::mem::take(self) {
            ById::Empty => *self = ById::One(r, p),
            ById::One(r0, _) if r0 == r => *self = ById::One(r, p),
            ById::One(r0, p0) => {
                *self = ById::Dense { first: r0, slots: vec![Some(p0)] };
                self.insert(r, p);
            }
            ById::Dense { mut first, mut slots } => {
                if r < first {
                    slots.splice(0..0, (r..first).map(|_| None));
                    first = r;
                }
                let i = r - first;
                if slots.len() <= i {
                    slots.resize_with(i + 1, || None);
                }
                slots[i] = Some(p);
                *self = ById::Dense { first, slots };
            }
        }
    }

    #[inline]
    fn get(&self, r: usize) -> Option<&Publisher> {
        match self {
            ById::One(r0, p) => (*r0 == r).then_some(p),
            ById::Dense { first, slots } => slots.get(r.checked_sub(*first)?)?.as_ref(),
            ById::Empty => None,
        }
    }

    /// Ids it has room for (test: an agent's one key is one slot).
    #[cfg(test)]
    fn span(&self) -> (usize, usize) {
        match self {
            ById::Empty => (0, 0),
            ById::One(r, _) => (*r, 1),
            ById::Dense { first, slots } => (*first, slots.len()),
        }
    }
}

impl Outlet {
    /// Declare publishers for `keys` on `transport`.
    pub fn new(transport: Arc<dyn Transport>, keys: impl IntoIterator<Item = Key>) -> Result<Outlet, TransportError> {
        let mut o = Outlet { transport, sense: ById::default(), act: ById::default(), other: Vec::new() };
        for k in keys {
            let p = o.transport.publisher(k)?;
            match k {
                Key::Sense(r) => o.sense.insert(r.0 as usize, p),
                Key::Act(r) => o.act.insert(r.0 as usize, p),
                _ => o.other.push((k, p)),
            }
        }
        Ok(o)
    }

    fn declared(&self, key: Key) -> Option<&Publisher> {
        match key {
            Key::Sense(r) => self.sense.get(r.0 as usize),
            Key::Act(r) => self.act.get(r.0 as usize),
            _ => self.other.iter().find(|(k, _)| *k == key).map(|(_, p)| p),
        }
    }

    /// Publish on `key`, through its publisher if it has one.
    pub fn put(&self, key: Key, msg: Message) {
        match self.declared(key) {
            Some(p) => p.put(msg),
            None => self.transport.publish(key, msg.into_bytes()),
        }
    }

    /// Publish each on its key, in order: in one go on a transport that
    /// hands over messages, else through `put` (declared publishers).
    pub fn put_all(&self, msgs: Vec<(Key, Message)>) {
        if self.transport.hands_over_messages() {
            self.transport.publish_all(msgs);
        } else {
            msgs.into_iter().for_each(|(k, m)| self.put(k, m));
        }
    }

    /// The transport underneath.
    pub fn transport(&self) -> &Arc<dyn Transport> {
        &self.transport
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ikt_wire::types::RobotId;
    use std::sync::Mutex;

    /// Records which way each message left.
    #[derive(Default)]
    struct Log(Arc<Mutex<Vec<(Key, &'static str)>>>);

    impl Transport for Log {
        fn publish(&self, key: Key, _: Vec<u8>) {
            self.0.lock().unwrap().push((key, "one-off"));
        }
        fn publisher(&self, key: Key) -> Result<Publisher, TransportError> {
            let log = self.0.clone();
            Ok(Publisher::new(move |_| log.lock().unwrap().push((key, "declared"))))
        }
        fn subscribe(&self, _: Pattern, _: Callback) -> Result<Subscription, TransportError> {
            Ok(Subscription(Box::new(())))
        }
        fn declare_presence(&self, _: Presence) -> Result<Token, TransportError> {
            Ok(Token(Box::new(())))
        }
        fn watch_presence(&self, _: PresenceCallback) -> Result<Subscription, TransportError> {
            Ok(Subscription(Box::new(())))
        }
    }

    #[test]
    fn declared_keys_go_through_their_publisher_and_the_rest_one_off() {
        let log = Log::default();
        let seen = log.0.clone();
        let o = Outlet::new(Arc::new(log), [Key::Sense(RobotId(3)), Key::Telemetry, Key::Act(RobotId(0))]).unwrap();
        for k in [
            Key::Sense(RobotId(3)),
            Key::Sense(RobotId(2)),
            Key::Sense(RobotId(9)),
            Key::Telemetry,
            Key::Act(RobotId(0)),
            Key::Act(RobotId(3)),
        ] {
            o.put(k, Message::Bytes(vec![]));
        }
        let ways: Vec<&str> = seen.lock().unwrap().iter().map(|(_, w)| *w).collect();
        assert_eq!(ways, ["declared", "one-off", "one-off", "declared", "declared", "one-off"]);
        // An agent's one action key takes one slot, whatever its id; ids below the first come in front.
        let o = Outlet::new(Arc::new(Log::default()), [Key::Act(RobotId(9999))]).unwrap();
        assert_eq!(o.act.span(), (9999, 1));
        let o = Outlet::new(Arc::new(Log::default()), [Key::Sense(RobotId(7)), Key::Sense(RobotId(4))]).unwrap();
        assert_eq!(o.sense.span(), (4, 4));
        assert!(o.declared(Key::Sense(RobotId(4))).is_some() && o.declared(Key::Sense(RobotId(7))).is_some());
        assert!(o.declared(Key::Sense(RobotId(5))).is_none() && o.declared(Key::Sense(RobotId(3))).is_none());
        // One, then dense below and above it.
        let keys = [7, 4, 9, 2].map(|r| Key::Sense(RobotId(r)));
        let o = Outlet::new(Arc::new(Log::default()), keys).unwrap();
        assert_eq!(o.sense.span(), (2, 8));
        assert!(keys.iter().all(|k| o.declared(*k).is_some()));
        assert!([1, 3, 5, 8, 10].iter().all(|r| o.declared(Key::Sense(RobotId(*r))).is_none()));
    }
}
