//! The world's side of host hubs: a [`Transport`] that speaks batches.
//!
//! With hubs (`ikt host`) the world's session hears one up batch per hub and
//! tick instead of one message per robot, and sends one down batch per hub
//! instead of one sample per robot. `HubLink` unpacks each up chunk into the
//! very calls the world's callbacks would have had from robots one by one, in
//! the chunk's order (a robot's radio before its action, as on its own link),
//! and packs the world's samples per hub until `flush`. So the world runs the
//! same code on the same inputs: it does not know hubs exist.
//!
//! Radio between hosts: every radio message a hub sends up is handed to the
//! world (which counts and checks it, as always) and put in every other hub's
//! down batch, ahead of the next samples. A robot behind hub g hears a
//! tick-k message of a robot behind hub h after the world has every tick-k
//! action and before its own sample k+1, which is when it needs it; zenoh's
//! declarations between routers play no part (see ARCHITECTURE.md).
//!
//! Trust: a hub speaks only for its range. The range is known before tick
//! 0 — planned (`--hub-ranges`; under TLS the hub's certificate names it, and
//! only a planned range's certificate may send) or, without a plan, taken
//! from the hub's first [`Up::Claim`], overlapping claims refused. Presence,
//! actions, radio and `Gone` for an id outside the hub's range, or at or
//! above the robot count, are refused and counted under that hub
//! ([`HubRefusals`]), never forwarded; so is an undecodable chunk or one
//! whose hub differs from its key. Radio forwarding to other hubs is capped
//! per robot and per hub between two flushes.

use crate::transport::{
    Callback, PresenceCallback, Publisher, Subscription, Token, Traffic, Transport, TransportError,
};
use ikt_wire::hub::{self, Down, DownChunk, HubRange, HubRefusals, Up};
use ikt_wire::keys::{Key, Pattern, Presence};
use ikt_wire::msg::MAX_RADIO_PER_TICK;
use ikt_wire::{HubId, RobotId};
use serde_bytes::ByteBuf;
use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, RwLock};

/// Radio messages one robot may have forwarded between two flushes (two
/// ticks' worth): a robot that floods costs other hosts no more than that.
const MAX_FORWARD_PER_ROBOT: u16 = 2 * MAX_RADIO_PER_TICK;
/// Bytes one hub may have forwarded between two flushes, whatever its
/// robots: what one host can push into every other host's down batch.
pub const MAX_FORWARD_BYTES_PER_HUB: usize = 16 * 1024 * 1024;

/// Who may speak for which robots.
#[derive(Clone, Debug)]
pub struct HubPlan {
    /// Robots `0..robots` take part; an id at or above it is made up.
    pub robots: u16,
    /// The hubs' ranges, if known before the run (else each hub's first claim).
    pub ranges: Option<Vec<HubRange>>,
}

#[derive(Default)]
struct Routes {
    next: u64,
    act: HashMap<RobotId, Vec<(u64, Callback)>>,
    radio: Vec<(u64, Pattern, Callback)>,
    presence: Vec<(u64, PresenceCallback)>,
}

#[derive(Default)]
struct State {
    /// Each hub's range: planned, or its first claim.
    ranges: BTreeMap<HubId, HubRange>,
    /// Which hub speaks for a robot (present now).
    bound: HashMap<RobotId, HubId>,
    /// How many robots each hub speaks for (the hubs radio is forwarded to).
    served: BTreeMap<HubId, usize>,
    /// What each hub is to be sent at the next flush, in order.
    down: BTreeMap<HubId, Vec<Down>>,
    /// Radio forwarded per sender since the last flush.
    forwarded: HashMap<RobotId, u16>,
    /// Radio bytes forwarded per hub since the last flush.
    forwarded_bytes: HashMap<HubId, usize>,
    /// What each hub had refused.
    refused: BTreeMap<HubId, HubRefusals>,
    /// Chunks on a key that names no hub id a plan has (counted apart: no hub to blame).
    unplanned: u64,
}

struct Inner {
    under: Arc<dyn Transport>,
    plan: HubPlan,
    routes: RwLock<Routes>,
    state: Mutex<State>,
    /// Everything refused (the sum of `State::refused` and `unplanned`), read without the lock.
    refused: AtomicU64,
}

/// The world's transport when its robots come through host hubs.
pub struct HubLink {
    inner: Arc<Inner>,
    _subs: Vec<Subscription>,
}

impl HubLink {
    /// Listen for hubs on `under` (the world's session): their up batches and tokens.
    pub fn new(under: Arc<dyn Transport>, plan: HubPlan) -> Result<HubLink, TransportError> {
        let mut st = State::default();
        for r in plan.ranges.iter().flatten() {
            st.ranges.insert(r.hub(), *r);
        }
        let inner = Arc::new(Inner {
            under: under.clone(),
            plan,
            routes: RwLock::default(),
            state: Mutex::new(st),
            refused: AtomicU64::new(0),
        });
        let i = inner.clone();
        let ups = under.subscribe(
            Pattern::AllHubUp,
            Box::new(move |key, payload| {
                if let Key::HubUp(h) = key {
                    i.on_up(h, payload);
                }
            }),
        )?;
        let i = inner.clone();
        let hubs = under.watch_presence(Box::new(move |who, alive| {
            if let (Presence::Hub(h), false) = (who, alive) {
                i.hub_gone(h);
            }
        }))?;
        Ok(HubLink { inner, _subs: vec![ups, hubs] })
    }

    /// The robots each hub speaks for now (tests, the summary).
    pub fn hubs(&self) -> BTreeMap<HubId, Vec<RobotId>> {
        let st = self.inner.lock();
        let mut m: BTreeMap<HubId, Vec<RobotId>> = BTreeMap::new();
        for (r, h) in &st.bound {
            m.entry(*h).or_default().push(*r);
        }
        m.values_mut().for_each(|v| v.sort());
        m
    }
}

impl Inner {
    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn presence(&self, who: Presence, alive: bool) {
        let routes = self.routes.read().unwrap_or_else(|e| e.into_inner());
        for (_, cb) in &routes.presence {
            cb(who, alive);
        }
    }

    /// Count a refusal of hub `h` (in its reasons and in the lock-free total).
    fn refuse(&self, st: &mut State, h: HubId, why: fn(&mut HubRefusals) -> &mut u64) {
        st.refuse(h, why);
        self.refused.fetch_add(1, Ordering::Relaxed);
    }

    /// May hub `h` speak for `r` now? If not, counted under `h` and false.
    fn check(&self, st: &mut State, h: HubId, r: RobotId, must_be_present: bool) -> bool {
        let why: Option<fn(&mut HubRefusals) -> &mut u64> = if r.0 >= self.plan.robots {
            Some(|c| &mut c.unknown_robots)
        } else if !st.ranges.get(&h).is_some_and(|g| g.contains(r)) {
            Some(|c| &mut c.foreign_robots)
        } else if must_be_present && st.bound.get(&r) != Some(&h) {
            Some(|c| &mut c.not_present)
        } else {
            None
        };
        if let Some(w) = why {
            self.refuse(st, h, w);
        }
        why.is_none()
    }

    fn on_up(&self, h: HubId, payload: &[u8]) {
        let chunk = match hub::decode_up(payload) {
            Ok(c) if c.hub == h => c,
            _ => {
                let mut st = self.lock();
                if self.plan.ranges.is_some() && !st.ranges.contains_key(&h) {
                    st.unplanned += 1;
                    self.refused.fetch_add(1, Ordering::Relaxed);
                } else {
                    self.refuse(&mut st, h, |c| &mut c.bad_chunks);
                }
                return;
            }
        };
        for item in chunk.items {
            match item {
                Up::Claim(range) => {
                    let mut st = self.lock();
                    let ok = range.hub() == h
                        && match st.ranges.get(&h) {
                            Some(g) => *g == range,
                            None => {
                                self.plan.ranges.is_none()
                                    && range.last().0 < self.plan.robots
                                    && !st.ranges.values().any(|g| g.overlaps(range))
                            }
                        };
                    if ok {
                        st.ranges.insert(h, range);
                    } else {
                        self.refuse(&mut st, h, |c| &mut c.bad_claims);
                    }
                }
                Up::Present(r) => {
                    let mine = {
                        let mut st = self.lock();
                        let ok = self.check(&mut st, h, r, false);
                        if ok && !st.bound.contains_key(&r) {
                            st.bind(r, h);
                        }
                        ok
                    };
                    if mine {
                        self.presence(Presence::Robot(r), true)
                    }
                }
                Up::Gone(r) => {
                    let mine = {
                        let mut st = self.lock();
                        let mine = self.check(&mut st, h, r, true);
                        if mine {
                            st.unbind(r);
                        }
                        mine
                    };
                    if mine {
                        self.presence(Presence::Robot(r), false)
                    }
                }
                Up::Act(r, bytes) => {
                    if !self.check(&mut self.lock(), h, r, true) {
                        continue;
                    }
                    let routes = self.routes.read().unwrap_or_else(|e| e.into_inner());
                    for (_, cb) in routes.act.get(&r).into_iter().flatten() {
                        cb(Key::Act(r), &bytes);
                    }
                }
                Up::Radio(rk, bytes) => {
                    let key = rk.key();
                    {
                        let mut st = self.lock();
                        if !self.check(&mut st, h, rk.sender, true) {
                            continue;
                        }
                        let n = st.forwarded.get(&rk.sender).copied().unwrap_or(0);
                        let b = st.forwarded_bytes.get(&h).copied().unwrap_or(0);
                        if n < MAX_FORWARD_PER_ROBOT && b + bytes.len() <= MAX_FORWARD_BYTES_PER_HUB {
                            st.forwarded.insert(rk.sender, n + 1);
                            st.forwarded_bytes.insert(h, b + bytes.len());
                            // To every other hub that serves a robot, ahead of its next samples.
                            let others: Vec<HubId> = st.down_targets(h);
                            for g in others {
                                st.down.entry(g).or_default().push(Down::Radio(rk, bytes.clone()));
                            }
                        } else {
                            self.refuse(&mut st, h, |c| &mut c.over_cap);
                        }
                    }
                    let routes = self.routes.read().unwrap_or_else(|e| e.into_inner());
                    for (_, p, cb) in &routes.radio {
                        if p.matches(key) {
                            cb(key, &bytes);
                        }
                    }
                }
            }
        }
    }

    /// A hub's token went: each robot it spoke for is gone (in id order).
    fn hub_gone(&self, h: HubId) {
        let mut gone: Vec<RobotId> = {
            let mut st = self.lock();
            let v: Vec<RobotId> = st.bound.iter().filter(|(_, g)| **g == h).map(|(r, _)| *r).collect();
            v.iter().for_each(|r| st.unbind(*r));
            st.down.remove(&h);
            v
        };
        gone.sort();
        for r in gone {
            self.presence(Presence::Robot(r), false);
        }
    }

    fn sample(&self, r: RobotId, payload: Vec<u8>) {
        let mut st = self.lock();
        match st.bound.get(&r).copied() {
            Some(h) => st.down.entry(h).or_default().push(Down::Sense(r, ByteBuf::from(payload))),
            None => {
                drop(st);
                tracing::debug!("sample for robot {r}, which no hub serves: dropped");
            }
        }
    }

    fn flush(&self) {
        let batches: Vec<(HubId, Vec<Down>)> = {
            let mut st = self.lock();
            st.forwarded.clear();
            st.forwarded_bytes.clear();
            std::mem::take(&mut st.down).into_iter().filter(|(_, v)| !v.is_empty()).collect()
        };
        for (h, items) in batches {
            let (chunks, dropped) = hub::chunks(items, hub::down_len, |items| DownChunk { items });
            if dropped > 0 {
                tracing::warn!("{dropped} item(s) over the payload bound not sent to hub {h}");
            }
            for c in chunks {
                self.under.publish_reliable(Key::HubDown(h), c);
            }
        }
    }
}

impl State {
    /// The hubs other than `h` that serve at least one robot, in id order.
    fn down_targets(&self, h: HubId) -> Vec<HubId> {
        self.served.keys().copied().filter(|g| *g != h).collect()
    }

    fn bind(&mut self, r: RobotId, h: HubId) {
        self.bound.insert(r, h);
        *self.served.entry(h).or_default() += 1;
    }

    fn unbind(&mut self, r: RobotId) {
        if let Some(h) = self.bound.remove(&r) {
            if let Some(n) = self.served.get_mut(&h) {
                *n -= 1;
                if *n == 0 {
                    self.served.remove(&h);
                }
            }
        }
    }

    /// Count one refusal of hub `h` under the reason `why` picks.
    fn refuse(&mut self, h: HubId, why: fn(&mut HubRefusals) -> &mut u64) {
        *why(self.refused.entry(h).or_default()) += 1;
    }
}

impl Transport for HubLink {
    fn publish(&self, key: Key, payload: Vec<u8>) {
        match key {
            Key::Sense(r) => self.inner.sample(r, payload),
            _ => self.inner.under.publish(key, payload),
        }
    }

    fn publisher(&self, key: Key) -> Result<Publisher, TransportError> {
        match key {
            Key::Sense(r) => {
                let i = self.inner.clone();
                Ok(Publisher::new(move |p| i.sample(r, p)))
            }
            _ => self.inner.under.publisher(key),
        }
    }

    fn subscribe(&self, pattern: Pattern, cb: Callback) -> Result<Subscription, TransportError> {
        let mut routes = self.inner.routes.write().unwrap_or_else(|e| e.into_inner());
        routes.next += 1;
        let id = routes.next;
        match pattern {
            Pattern::Exact(Key::Act(r)) => routes.act.entry(r).or_default().push((id, cb)),
            Pattern::AllRadio | Pattern::RadioCell(_) | Pattern::Exact(Key::Radio { .. }) => {
                routes.radio.push((id, pattern, cb))
            }
            // Anything else is not a robot's: the world's own session carries it.
            _ => {
                drop(routes);
                return self.inner.under.subscribe(pattern, cb);
            }
        }
        Ok(Subscription(Box::new(Unroute { inner: self.inner.clone(), id })))
    }

    fn declare_presence(&self, who: Presence) -> Result<Token, TransportError> {
        self.inner.under.declare_presence(who)
    }

    fn watch_presence(&self, cb: PresenceCallback) -> Result<Subscription, TransportError> {
        // Robots already reported, first (as a liveliness history would).
        let present: Vec<RobotId> = {
            let st = self.inner.lock();
            let mut v: Vec<RobotId> = st.bound.keys().copied().collect();
            v.sort();
            v
        };
        for r in present {
            cb(Presence::Robot(r), true);
        }
        let mut routes = self.inner.routes.write().unwrap_or_else(|e| e.into_inner());
        routes.next += 1;
        let id = routes.next;
        routes.presence.push((id, cb));
        Ok(Subscription(Box::new(Unroute { inner: self.inner.clone(), id })))
    }

    fn foreign_messages(&self) -> u64 {
        self.inner.under.foreign_messages() + self.inner.refused.load(Ordering::Relaxed)
    }

    fn hub_refusals(&self) -> BTreeMap<HubId, HubRefusals> {
        self.inner.lock().refused.clone()
    }

    fn flush(&self) {
        self.inner.flush();
    }

    fn traffic(&self) -> Traffic {
        self.inner.under.traffic()
    }
}

struct Unroute {
    inner: Arc<Inner>,
    id: u64,
}

impl Drop for Unroute {
    fn drop(&mut self) {
        let mut routes = self.inner.routes.write().unwrap_or_else(|e| e.into_inner());
        let id = self.id;
        routes.act.values_mut().for_each(|v| v.retain(|x| x.0 != id));
        routes.radio.retain(|x| x.0 != id);
        routes.presence.retain(|x| x.0 != id);
    }
}
