//! `Transport` over a zenoh session opened with the project's config.

use crate::config::{zenoh_config, ConfigError, Endpoints, Role, Security};
use crate::keys::{Key, Keys, Pattern, Presence};
use crate::transport::{Callback, PresenceCallback, Subscription, Token, Transport, TransportError};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, RwLock};
use zenoh::pubsub::Publisher;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

pub struct ZenohTransport {
    session: Session,
    keys: Arc<Keys>,
    publishers: RwLock<HashMap<Key, Publisher<'static>>>,
    foreign: Arc<AtomicU64>,
    publish_errors: AtomicU64,
}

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
        let config = zenoh_config(role, endpoints, security)?;
        let session = zenoh::open(config).wait().map_err(|e| TransportError(format!("open: {e}")))?;
        Ok(ZenohTransport {
            session,
            keys: Arc::new(keys),
            publishers: RwLock::new(HashMap::new()),
            foreign: Arc::new(AtomicU64::new(0)),
            publish_errors: AtomicU64::new(0),
        })
    }

    pub fn session(&self) -> &Session {
        &self.session
    }

    pub fn publish_errors(&self) -> u64 {
        self.publish_errors.load(Ordering::Relaxed)
    }

    pub fn close(&self) {
        self.publishers.write().unwrap_or_else(|e| e.into_inner()).clear();
        let _ = self.session.close().wait();
    }
}

impl Transport for ZenohTransport {
    fn prepare(&self, keys: &[Key]) -> Result<(), TransportError> {
        let mut pubs = self.publishers.write().unwrap_or_else(|e| e.into_inner());
        for k in keys {
            if let std::collections::hash_map::Entry::Vacant(v) = pubs.entry(*k) {
                let p = self
                    .session
                    .declare_publisher(self.keys.key(*k))
                    .wait()
                    .map_err(|e| TransportError(format!("declare publisher {k:?}: {e}")))?;
                v.insert(p);
            }
        }
        Ok(())
    }

    fn publish(&self, key: Key, payload: Vec<u8>) {
        if let Key::Radio { .. } = key {
            // Radio keys change with the sender's cell: a put on the session
            // needs no declared publisher (and declares nothing from a callback).
            if let Err(e) = self.session.put(self.keys.key(key), payload).wait() {
                self.publish_errors.fetch_add(1, Ordering::Relaxed);
                tracing::warn!("put {key:?}: {e}");
            }
            return;
        }
        // A read lock while putting: zenoh may deliver to this session's own
        // subscribers from inside `put`, and their callbacks may publish too.
        {
            let pubs = self.publishers.read().unwrap_or_else(|e| e.into_inner());
            if let Some(p) = pubs.get(&key) {
                if let Err(e) = p.put(payload).wait() {
                    self.publish_errors.fetch_add(1, Ordering::Relaxed);
                    tracing::warn!("put {key:?}: {e}");
                }
                return;
            }
        }
        if let Err(e) = self.prepare(&[key]) {
            self.publish_errors.fetch_add(1, Ordering::Relaxed);
            tracing::warn!("{e}");
            return;
        }
        self.publish(key, payload);
    }

    fn subscribe(&self, pattern: Pattern, cb: Callback) -> Result<Subscription, TransportError> {
        let keys = self.keys.clone();
        let foreign = self.foreign.clone();
        let sub = self
            .session
            .declare_subscriber(self.keys.pattern(pattern))
            .callback(move |sample| match keys.parse(sample.key_expr().as_str()) {
                Some(k) if pattern.matches(k) => cb(k, &sample.payload().to_bytes()),
                _ => {
                    foreign.fetch_add(1, Ordering::Relaxed);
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

    fn foreign_messages(&self) -> u64 {
        self.foreign.load(Ordering::Relaxed)
    }
}
