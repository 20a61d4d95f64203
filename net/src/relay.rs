//! A host hub's relay (`ikt host`): between the robots of one machine (the
//! `local` transport: the hub's own zenoh router, which they connect to as
//! clients, unchanged) and the world (the `up` transport).
//!
//! Up: the robots' presence, radio and actions, in the order the hub got them
//! (one robot's link is ordered, so its radio comes before its action), sent
//! as one batch when every live robot of the hub has acted since the last
//! batch; presence at once; anything else after `flush_after` (a robot that
//! hangs must not hold the others back for the world's whole deadline).
//! Down: each chunk's items republished on their own keys, unchanged: radio
//! of other hosts first, then samples. Radio between the hub's own robots is
//! routed by the hub's router directly, as the world's router would.
//!
//! Bounds: items per robot between two batches are capped (its action and
//! two ticks' radio); a down chunk that does not decode, or names a robot
//! outside the hub's range, is counted and dropped.

use crate::transport::{Outlet, Subscription, Token, Transport, TransportError};
use ikt_wire::hub::{self, Down, Up, UpChunk};
use ikt_wire::keys::{Key, Pattern, Presence};
use ikt_wire::msg::MAX_RADIO_PER_TICK;
use ikt_wire::{HubId, RobotId};
use serde_bytes::ByteBuf;
use std::collections::{BTreeSet, HashMap};
use std::ops::RangeInclusive;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Items one robot may have in a batch: a few actions and two ticks of radio.
const MAX_ITEMS_PER_ROBOT: u16 = 4 + 2 * MAX_RADIO_PER_TICK;

/// What a relay serves.
#[derive(Clone, Debug)]
pub struct RelayOptions {
    /// The robots of this host (their ids; the hub's id is the first).
    pub robots: RangeInclusive<u16>,
    /// Send what is pending after this long even if a robot has not acted.
    pub flush_after: Duration,
}

impl RelayOptions {
    /// The hub's id: the first robot it serves.
    pub fn hub(&self) -> HubId {
        HubId(*self.robots.start())
    }
}

/// A relay's counts (printed by `ikt host` at the end).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RelayStats {
    /// Items sent up, and the chunks that carried them.
    pub up_items: u64,
    /// Chunks sent up.
    pub up_chunks: u64,
    /// Items republished from the world's batches.
    pub down_items: u64,
    /// Chunks received from the world.
    pub down_chunks: u64,
    /// Received bytes refused: undecodable down chunks, items for robots not served here.
    pub refused: u64,
    /// Items of a robot over its per-batch cap, dropped.
    pub dropped: u64,
    /// Batches sent because `flush_after` passed, not because every robot acted.
    pub timed_flushes: u64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum WorldSeen {
    NotYet,
    Up,
    Gone,
}

struct St {
    pending: Vec<Up>,
    since: Option<Instant>,
    live: BTreeSet<RobotId>,
    acted: BTreeSet<RobotId>,
    items: HashMap<RobotId, u16>,
    world: WorldSeen,
}

#[derive(Default)]
struct Counts {
    up_items: AtomicU64,
    up_chunks: AtomicU64,
    down_items: AtomicU64,
    down_chunks: AtomicU64,
    refused: AtomicU64,
    dropped: AtomicU64,
    timed: AtomicU64,
}

struct Shared {
    opts: RelayOptions,
    local: Arc<dyn Transport>,
    sense: Outlet,
    up: Outlet,
    st: Mutex<St>,
    /// The world's token mirrored on the local side, for the robots to watch.
    world_token: Mutex<Option<Token>>,
    /// The world's presence changed: the thread (re)declares the mirror.
    cv: Condvar,
    stop: AtomicBool,
    n: Counts,
}

/// A running relay; dropping it stops it.
pub struct RelayHandle {
    shared: Arc<Shared>,
    thread: Option<std::thread::JoinHandle<()>>,
    _subs: Vec<Subscription>,
    _token: Option<Token>,
}

fn add(a: &AtomicU64, n: u64) {
    a.fetch_add(n, Ordering::Relaxed);
}

impl Shared {
    fn lock(&self) -> std::sync::MutexGuard<'_, St> {
        self.st.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn serves(&self, r: RobotId) -> bool {
        self.opts.robots.contains(&r.0)
    }

    /// Queue an item of robot `r`, within its cap.
    fn push(&self, st: &mut St, r: RobotId, item: Up) {
        let n = st.items.entry(r).or_default();
        if *n >= MAX_ITEMS_PER_ROBOT {
            add(&self.n.dropped, 1);
            return;
        }
        *n += 1;
        st.since.get_or_insert_with(Instant::now);
        st.pending.push(item);
    }

    /// Send what is pending if the batch is complete (or `force`). Under the
    /// lock, so chunks leave in the order their items came.
    fn maybe_flush(&self, st: &mut St, force: bool) {
        if st.world != WorldSeen::Up || st.pending.is_empty() {
            return;
        }
        let complete = !st.live.is_empty() && st.acted.len() >= st.live.len();
        if !complete && !force {
            return;
        }
        let items = std::mem::take(&mut st.pending);
        st.acted.clear();
        st.items.clear();
        st.since = None;
        add(&self.n.up_items, items.len() as u64);
        let hub = self.opts.hub();
        let (chunks, dropped) = hub::chunks(items, hub::up_len, |items| UpChunk { hub, items });
        add(&self.n.dropped, dropped as u64);
        add(&self.n.up_chunks, chunks.len() as u64);
        for c in chunks {
            self.up.put(Key::HubUp(hub), c);
        }
    }

    fn on_act(&self, r: RobotId, payload: &[u8]) {
        let mut st = self.lock();
        self.push(&mut st, r, Up::Act(r, ByteBuf::from(payload)));
        if st.live.contains(&r) {
            st.acted.insert(r);
        }
        self.maybe_flush(&mut st, false);
    }

    fn on_radio(&self, key: Key, payload: &[u8]) {
        let Some(rk) = crate::hublink::radio_key(key) else { return };
        // Radio of other hosts' robots comes back here when this hub republishes it: not ours to send.
        if !self.serves(rk.sender) {
            return;
        }
        let mut st = self.lock();
        self.push(&mut st, rk.sender, Up::Radio(rk, ByteBuf::from(payload)));
    }

    fn on_presence(&self, who: Presence, alive: bool) {
        let Presence::Robot(r) = who else { return };
        if !self.serves(r) {
            add(&self.n.refused, 1);
            return;
        }
        let mut st = self.lock();
        if alive {
            st.live.insert(r);
            self.push(&mut st, r, Up::Present(r));
        } else {
            st.live.remove(&r);
            st.acted.remove(&r);
            self.push(&mut st, r, Up::Gone(r));
        }
        // Presence goes at once; a robot gone may also complete the batch.
        self.maybe_flush(&mut st, true);
    }

    fn on_down(&self, payload: &[u8]) {
        let chunk = match hub::decode_down(payload) {
            Ok(c) => c,
            Err(_) => return add(&self.n.refused, 1),
        };
        add(&self.n.down_chunks, 1);
        for item in chunk.items {
            match item {
                Down::Radio(rk, b) => {
                    add(&self.n.down_items, 1);
                    let key = Key::Radio { kind: rk.kind(), cell: rk.cell, sender: rk.sender };
                    self.local.publish(key, b.into_vec());
                }
                Down::Sense(r, b) if self.serves(r) => {
                    add(&self.n.down_items, 1);
                    self.sense.put(Key::Sense(r), b.into_vec());
                }
                Down::Sense(..) => add(&self.n.refused, 1),
            }
        }
    }

    fn on_world(&self, alive: bool, mirror_now: bool) {
        {
            let mut st = self.lock();
            st.world = if alive { WorldSeen::Up } else { WorldSeen::Gone };
            // What waited for the world (robots present before it) goes now.
            self.maybe_flush(&mut st, true);
        }
        if mirror_now {
            self.mirror();
        } else {
            self.cv.notify_all();
        }
    }

    /// Make the local world token match what the hub sees of the world.
    fn mirror(&self) {
        let world = self.lock().world;
        let mut t = self.world_token.lock().unwrap_or_else(|e| e.into_inner());
        match (world, t.is_some()) {
            (WorldSeen::Up, false) => match self.local.declare_presence(Presence::World) {
                Ok(tok) => *t = Some(tok),
                Err(e) => tracing::warn!("hub: cannot mirror the world's token: {e}"),
            },
            (WorldSeen::Gone, true) => *t = None,
            _ => {}
        }
    }
}

/// Robots 0..n split into `hosts` contiguous ranges as even as can be (what
/// `ikt run --hosts K` gives each hub).
pub fn split(n: u16, hosts: u16) -> Result<Vec<RangeInclusive<u16>>, String> {
    if hosts == 0 || hosts > n {
        return Err(format!("{hosts} host(s) for {n} robot(s): each host needs at least one robot"));
    }
    let (n, k) = (n as u32, hosts as u32);
    Ok((0..k).map(|j| (j * n / k) as u16..=(((j + 1) * n / k) - 1) as u16).collect())
}

/// Start a relay. `timer` runs its thread (real networks: the flush timer, and
/// declarations kept out of zenoh's callbacks); the in-memory bus needs none.
pub fn start(
    local: Arc<dyn Transport>,
    up: Arc<dyn Transport>,
    opts: RelayOptions,
    timer: bool,
) -> Result<RelayHandle, TransportError> {
    if opts.robots.is_empty() {
        return Err(TransportError(format!("hub: empty robot range {:?}", opts.robots)));
    }
    let hub = opts.hub();
    let sense = Outlet::new(local.clone(), opts.robots.clone().map(|r| Key::Sense(RobotId(r))))?;
    let upout = Outlet::new(up.clone(), [Key::HubUp(hub)])?;
    let shared = Arc::new(Shared {
        opts: opts.clone(),
        local: local.clone(),
        sense,
        up: upout,
        st: Mutex::new(St {
            pending: Vec::new(),
            since: None,
            live: BTreeSet::new(),
            acted: BTreeSet::new(),
            items: HashMap::new(),
            world: WorldSeen::NotYet,
        }),
        world_token: Mutex::new(None),
        cv: Condvar::new(),
        stop: AtomicBool::new(false),
        n: Counts::default(),
    });
    let mut subs = Vec::new();
    // Down first: the world may send as soon as it hears of this hub.
    let sh = shared.clone();
    subs.push(up.subscribe(Pattern::Exact(Key::HubDown(hub)), Box::new(move |_, p| sh.on_down(p)))?);
    for r in opts.robots.clone().map(RobotId) {
        let sh = shared.clone();
        subs.push(local.subscribe(Pattern::Exact(Key::Act(r)), Box::new(move |_, p| sh.on_act(r, p)))?);
    }
    let sh = shared.clone();
    subs.push(local.subscribe(Pattern::AllRadio, Box::new(move |k, p| sh.on_radio(k, p)))?);
    let sh = shared.clone();
    subs.push(local.watch_presence(Box::new(move |who, alive| sh.on_presence(who, alive)))?);
    let sh = shared.clone();
    subs.push(up.watch_presence_of(Presence::World, Box::new(move |_, alive| sh.on_world(alive, !timer)))?);
    let token = Some(up.declare_presence(Presence::Hub(hub))?);
    let thread = timer.then(|| {
        let sh = shared.clone();
        std::thread::spawn(move || {
            let tick = Duration::from_millis(10);
            while !sh.stop.load(Ordering::Relaxed) {
                sh.mirror();
                let mut st = sh.lock();
                if st.since.is_some_and(|t| t.elapsed() >= sh.opts.flush_after) && st.world == WorldSeen::Up {
                    add(&sh.n.timed, 1);
                    sh.maybe_flush(&mut st, true);
                }
                let _ = sh.cv.wait_timeout(st, tick).unwrap_or_else(|e| e.into_inner());
            }
        })
    });
    Ok(RelayHandle { shared, thread, _subs: subs, _token: token })
}

impl RelayHandle {
    /// The counts so far.
    pub fn stats(&self) -> RelayStats {
        let n = &self.shared.n;
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        RelayStats {
            up_items: g(&n.up_items),
            up_chunks: g(&n.up_chunks),
            down_items: g(&n.down_items),
            down_chunks: g(&n.down_chunks),
            refused: g(&n.refused),
            dropped: g(&n.dropped),
            timed_flushes: g(&n.timed),
        }
    }

    /// Has the world come and gone (the run is over)?
    pub fn world_gone(&self) -> bool {
        self.shared.lock().world == WorldSeen::Gone
    }

    /// Robots of this hub present now.
    pub fn live(&self) -> usize {
        self.shared.lock().live.len()
    }
}

impl Drop for RelayHandle {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        self.shared.cv.notify_all();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
