//! `Transport` over a zenoh session opened with the project's config.

use crate::config::{zenoh_config_serving, ConfigError, Endpoints, Role, Security};
use crate::transport::{
    Callback, PresenceCallback, Publisher, Subscription, Token, Traffic, TrafficCounter, Transport, TransportError,
};
use ikt_wire::keys::{Key, Keys, Pattern, Presence};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// A [`Transport`] over one zenoh session.
pub struct ZenohTransport {
    session: Session,
    keys: Arc<Keys>,
    foreign: Arc<AtomicU64>,
    traffic: Arc<TrafficCounter>,
    /// The threads that put `publish_reliable` messages, one per key (each
    /// hub's batches on their own), started on first use.
    reliable: Mutex<HashMap<Key, Reliable>>,
    /// Reliable messages dropped because their key's queue was full (its
    /// receiver stopped reading): that receiver's loss, nobody else's.
    reliable_dropped: AtomicU64,
}

/// Messages waiting to be put with blocking congestion control, in order.
struct Reliable {
    queue: std::sync::mpsc::SyncSender<(Key, Vec<u8>)>,
    thread: std::thread::JoinHandle<()>,
}

/// How many reliable messages may wait on one key (a hub is sent a few
/// chunks a tick): past it they are dropped, so the caller never waits for a
/// receiver that stopped reading and no queue grows without bound.
pub const RELIABLE_QUEUE: usize = 256;

impl From<ConfigError> for TransportError {
    fn from(e: ConfigError) -> Self {
        TransportError(e.to_string())
    }
}

impl ZenohTransport {
    /// Open a session (blocking API: no async runtime needed by the caller).
    pub fn open(
        keys: Keys,
        role: Role,
        endpoints: &Endpoints,
        security: &Security,
    ) -> Result<ZenohTransport, TransportError> {
        ZenohTransport::open_serving(keys, role, endpoints, security, 0)
    }

    /// [`ZenohTransport::open`] for a session `clients` sessions connect to
    /// (zenoh's session limits sized for them, `config::zenoh_config_serving`).
    pub fn open_serving(
        keys: Keys,
        role: Role,
        endpoints: &Endpoints,
        security: &Security,
        clients: usize,
    ) -> Result<ZenohTransport, TransportError> {
        let config = zenoh_config_serving(role, endpoints, security, clients)?;
        let session = zenoh::open(config).wait().map_err(|e| TransportError(format!("open: {e}")))?;
        if let (Role::Client, Security::Tls(tls)) = (role, security) {
            if let Err(e) = check_servers(&session, tls.me) {
                let _ = session.close().wait();
                return Err(e);
            }
        }
        Ok(ZenohTransport {
            session,
            keys: Arc::new(keys),
            foreign: Arc::new(AtomicU64::new(0)),
            traffic: Arc::default(),
            reliable: Mutex::new(HashMap::new()),
            reliable_dropped: AtomicU64::new(0),
        })
    }

    /// The endpoints this session listens on, port 0 resolved to the port
    /// the OS gave (the first is the one to connect to).
    pub fn listening(&self) -> Vec<String> {
        crate::config::listening(&self.session)
    }

    /// The endpoint to connect to, for a session opened with one listen
    /// endpoint (an error if it listens on none).
    pub fn endpoint(&self) -> Result<String, TransportError> {
        self.listening().into_iter().next().ok_or_else(|| TransportError("the session listens on no endpoint".into()))
    }

    /// The session underneath (tests, the router).
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Close the session (publishers and subscriptions still held become
    /// inert), after the reliable messages already queued are sent.
    pub fn close(&self) {
        self.stop_reliable();
        let _ = self.session.close().wait();
    }

    fn stop_reliable(&self) {
        let all: Vec<Reliable> =
            self.reliable.lock().unwrap_or_else(|e| e.into_inner()).drain().map(|(_, r)| r).collect();
        for Reliable { queue, thread } in all {
            // Its queue closed, the thread sends what is queued and ends.
            drop(queue);
            let _ = thread.join();
        }
    }

    /// Reliable messages dropped so far because their key's queue was full.
    pub fn reliable_dropped(&self) -> u64 {
        self.reliable_dropped.load(Ordering::Relaxed)
    }
}

/// A client's check of whom it reached: every link's peer certificate (its
/// common name, as TLS authenticated it) must name a server this identity may
/// connect to (`Identity::may_connect_to`). The CA vouches for every
/// certificate it signed; this says which of them may serve `me`, so a hub's
/// key cannot pose as the world to robots it does not serve.
fn check_servers(session: &Session, me: crate::tls::Identity) -> Result<(), TransportError> {
    for link in session.info().links().wait() {
        let cn = link.auth_identifier().unwrap_or("(no certificate)");
        match crate::tls::Identity::from_common_name(cn) {
            Some(server) if me.may_connect_to(server) => {}
            _ => {
                return Err(TransportError(format!(
                    "{} presented the certificate of {cn}, which {me} does not connect to",
                    link.dst()
                )))
            }
        }
    }
    Ok(())
}

impl Transport for ZenohTransport {
    fn publish(&self, key: Key, payload: Vec<u8>) {
        // A one-off put declares nothing, so it is safe from inside a callback.
        self.traffic.sent(1);
        if let Err(e) = self.session.put(self.keys.key(key), payload).wait() {
            tracing::warn!("put {key:?}: {e}");
        }
    }

    fn publish_reliable(&self, key: Key, payload: Vec<u8>) {
        self.traffic.sent(1);
        let mut all = self.reliable.lock().unwrap_or_else(|e| e.into_inner());
        let r = all.entry(key).or_insert_with(|| {
            let (queue, rx) = std::sync::mpsc::sync_channel::<(Key, Vec<u8>)>(RELIABLE_QUEUE);
            let (session, keys) = (self.session.clone(), self.keys.clone());
            let thread = std::thread::spawn(move || {
                for (key, payload) in rx {
                    // Block: wait for room in the link's queue (zenoh's default, Drop,
                    // drops a message that does not fit, and a hub's batch often does not).
                    let put = session.put(keys.key(key), payload).congestion_control(CongestionControl::Block);
                    if let Err(e) = put.wait() {
                        tracing::warn!("put {key:?}: {e}");
                    }
                }
            });
            Reliable { queue, thread }
        });
        match r.queue.try_send((key, payload)) {
            Ok(()) => {}
            Err(std::sync::mpsc::TrySendError::Full(_)) => {
                // Its receiver stopped reading: its loss (its robots miss
                // their deadlines), not a wait for everyone else.
                if self.reliable_dropped.fetch_add(1, Ordering::Relaxed).is_power_of_two() {
                    tracing::warn!("put {key:?}: {RELIABLE_QUEUE} messages wait for it already: dropped");
                }
            }
            Err(std::sync::mpsc::TrySendError::Disconnected(_)) => {
                tracing::warn!("put {key:?}: the session is closing")
            }
        }
    }

    fn publisher(&self, key: Key) -> Result<Publisher, TransportError> {
        // Declared from outside zenoh's callbacks: declaring from inside one
        // stalls the one-thread runtime the project runs zenoh on.
        let p = self
            .session
            .declare_publisher(self.keys.key(key))
            .wait()
            .map_err(|e| TransportError(format!("declare publisher {key:?}: {e}")))?;
        let traffic = self.traffic.clone();
        Ok(Publisher::new(move |payload| {
            traffic.sent(1);
            if let Err(e) = p.put(payload).wait() {
                tracing::warn!("put {key:?}: {e}");
            }
        }))
    }

    fn subscribe(&self, pattern: Pattern, cb: Callback) -> Result<Subscription, TransportError> {
        let keys = self.keys.clone();
        let foreign = self.foreign.clone();
        let traffic = self.traffic.clone();
        let expr = self.keys.pattern(pattern);
        // An exact key is the bulk of the traffic (samples, actions): its own
        // string is recognised without parsing. Anything else that reaches
        // the subscription (a wildcard put) is parsed and checked.
        let exact = match pattern {
            Pattern::Exact(k) => Some((expr.clone(), k)),
            _ => None,
        };
        let sub = self
            .session
            .declare_subscriber(expr)
            .callback(move |sample| {
                let s = sample.key_expr().as_str();
                let key = match &exact {
                    Some((e, k)) if e == s => Some(*k),
                    _ => keys.parse(s),
                };
                match key {
                    Some(k) if pattern.matches(k) => {
                        traffic.received();
                        cb(k, &sample.payload().to_bytes())
                    }
                    _ => {
                        foreign.fetch_add(1, Ordering::Relaxed);
                    }
                }
            })
            .wait()
            .map_err(|e| TransportError(format!("subscribe {pattern:?}: {e}")))?;
        Ok(Subscription(Box::new(sub)))
    }

    fn declare_presence(&self, who: Presence) -> Result<Token, TransportError> {
        let t = self
            .session
            .liveliness()
            .declare_token(self.keys.presence(who))
            .wait()
            .map_err(|e| TransportError(format!("token {who:?}: {e}")))?;
        Ok(Token(Box::new(t)))
    }

    fn watch_presence(&self, cb: PresenceCallback) -> Result<Subscription, TransportError> {
        let keys = self.keys.clone();
        let foreign = self.foreign.clone();
        let sub = self
            .session
            .liveliness()
            .declare_subscriber(self.keys.all_presence())
            .history(true)
            .callback(move |s| match keys.parse_presence(s.key_expr().as_str()) {
                Some(p) => cb(p, s.kind() == SampleKind::Put),
                None => {
                    foreign.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(|e| TransportError(format!("liveliness: {e}")))?;
        Ok(Subscription(Box::new(sub)))
    }

    fn watch_presence_of(&self, who: Presence, cb: PresenceCallback) -> Result<Subscription, TransportError> {
        // One token's key: the router sends this session that token only.
        let sub = self
            .session
            .liveliness()
            .declare_subscriber(self.keys.presence(who))
            .history(true)
            .callback(move |s| cb(who, s.kind() == SampleKind::Put))
            .wait()
            .map_err(|e| TransportError(format!("liveliness: {e}")))?;
        Ok(Subscription(Box::new(sub)))
    }

    fn foreign_messages(&self) -> u64 {
        self.foreign.load(Ordering::Relaxed)
    }

    fn traffic(&self) -> Traffic {
        Traffic { dropped: self.reliable_dropped(), ..self.traffic.get() }
    }
}

impl Drop for ZenohTransport {
    fn drop(&mut self) {
        self.stop_reliable();
    }
}
