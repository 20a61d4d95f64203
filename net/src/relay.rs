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
use ikt_wire::hub::{self, Down, HubRange, RadioKey, Up, UpChunk};
use ikt_wire::keys::{Key, Pattern, Presence};
use ikt_wire::msg::MAX_RADIO_PER_TICK;
use ikt_wire::{HubId, RobotId};
use serde_bytes::ByteBuf;
use std::collections::{BTreeMap, BTreeSet, HashMap};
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
    /// How many times a robot whose token went may come back (started
    /// again by a supervisor; the world rolls the run back for it). Past
    /// that, or with 0, a robot gone never rejoins.
    pub respawn: u32,
}

impl RelayOptions {
    /// The hub's id: the first robot it serves.
    pub fn hub(&self) -> HubId {
        HubId(*self.robots.start())
    }
    /// The range it claims (`None` for an empty one).
    pub fn range(&self) -> Option<HubRange> {
        HubRange::new(*self.robots.start(), *self.robots.end()).ok()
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
    /// Robots no longer waited for after [`STRIKES`] timed flushes in a row without acting.
    pub waived: u64,
    /// Presence of a robot whose token had gone (a robot gone never rejoins), refused.
    pub rejoins_refused: u64,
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
    /// Live robots no longer waited for: silent at `STRIKES` timed flushes in a row (hung, token kept).
    waived: BTreeSet<RobotId>,
    /// Timed flushes each live robot has missed in a row.
    strikes: HashMap<RobotId, u32>,
    /// Robots whose token went: a robot gone never rejoins the run (past its respawns).
    gone: BTreeSet<RobotId>,
    /// Times each robot came back.
    returned: BTreeMap<RobotId, u32>,
    items: HashMap<RobotId, u16>,
    world: WorldSeen,
    /// A presence change is pending (sent within [`PRESENCE_DELAY`] with a timer, at once without).
    presence: bool,
    /// This world has had the hub's claim (sent ahead of the first batch to each world seen).
    claimed: bool,
}

/// Timed flushes in a row a live robot may miss before the hub stops
/// waiting for it (the world's `timing.strikes` does the same for the run).
pub const STRIKES: u32 = 3;

/// How long a presence change may wait to share a batch with others (a
/// thousand robots joining make a few batches, not a thousand).
const PRESENCE_DELAY: Duration = Duration::from_millis(10);

#[derive(Default)]
struct Counts {
    up_items: AtomicU64,
    up_chunks: AtomicU64,
    down_items: AtomicU64,
    down_chunks: AtomicU64,
    refused: AtomicU64,
    dropped: AtomicU64,
    timed: AtomicU64,
    waived: AtomicU64,
    rejoins: AtomicU64,
}

struct Shared {
    opts: RelayOptions,
    local: Arc<dyn Transport>,
    sense: Outlet,
    up: Arc<dyn Transport>,
    st: Mutex<St>,
    /// The world's token mirrored on the local side, for the robots to watch.
    world_token: Mutex<Option<Token>>,
    /// The world's presence changed: the thread (re)declares the mirror.
    cv: Condvar,
    stop: AtomicBool,
    n: Counts,
    /// A thread flushes on time (zenoh); without one (the in-memory bus) presence goes at once.
    timed: bool,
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

    /// Queue an item of robot `r`, within its cap and the payload bound
    /// (checked here, not when the batch is cut: nothing oversized is held).
    fn push(&self, st: &mut St, r: RobotId, item: Up) {
        let n = st.items.entry(r).or_default();
        if *n >= MAX_ITEMS_PER_ROBOT || hub::up_len(&item) > ikt_wire::codec::MAX_PAYLOAD {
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
        let awaited = st.live.len() - st.waived.len();
        let complete = awaited > 0 && st.acted.len() >= awaited;
        if !complete && !force {
            return;
        }
        let mut items = std::mem::take(&mut st.pending);
        if !st.claimed {
            st.claimed = true;
            if let Some(r) = self.opts.range() {
                items.insert(0, Up::Claim(r));
            }
        }
        st.presence = false;
        st.acted.clear();
        st.items.clear();
        st.since = None;
        add(&self.n.up_items, items.len() as u64);
        let hub = self.opts.hub();
        let (chunks, dropped) = hub::chunks(items, hub::up_len, |items| UpChunk { hub, items });
        add(&self.n.dropped, dropped as u64);
        add(&self.n.up_chunks, chunks.len() as u64);
        for c in chunks {
            self.up.publish_reliable(Key::HubUp(hub), c);
        }
    }

    /// A timed flush is due: each live robot still silent has a strike; at
    /// `STRIKES` in a row the hub stops waiting for it (until it acts).
    fn strike_silent(&self, st: &mut St) {
        let silent: Vec<RobotId> =
            st.live.iter().filter(|r| !st.acted.contains(r) && !st.waived.contains(r)).copied().collect();
        for r in silent {
            let n = st.strikes.entry(r).or_default();
            *n += 1;
            if *n >= STRIKES {
                tracing::warn!("hub: robot {r} silent at {STRIKES} flushes in a row: no longer waited for");
                st.waived.insert(r);
                add(&self.n.waived, 1);
            }
        }
    }

    fn on_act(&self, r: RobotId, payload: &[u8]) {
        let mut st = self.lock();
        self.push(&mut st, r, Up::Act(r, ByteBuf::from(payload)));
        if st.live.contains(&r) {
            st.acted.insert(r);
            st.strikes.remove(&r);
            st.waived.remove(&r);
        }
        self.maybe_flush(&mut st, false);
    }

    fn on_radio(&self, key: Key, payload: &[u8]) {
        let Some(rk) = RadioKey::of(key) else { return };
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
            if st.gone.contains(&r) {
                let back = st.returned.entry(r).or_default();
                if *back >= self.opts.respawn {
                    add(&self.n.rejoins, 1);
                    return;
                }
                *back += 1;
                st.gone.remove(&r);
            }
            st.live.insert(r);
            self.push(&mut st, r, Up::Present(r));
        } else {
            if !st.live.remove(&r) {
                return;
            }
            st.acted.remove(&r);
            st.waived.remove(&r);
            st.strikes.remove(&r);
            st.gone.insert(r);
            self.push(&mut st, r, Up::Gone(r));
        }
        st.presence = true;
        // Presence goes soon (at once without a timer); a robot gone may also complete the batch.
        let now = !self.timed;
        self.maybe_flush(&mut st, now);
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
                    self.local.publish(rk.key(), b.into_vec());
                }
                Down::Sense(r, b) if self.serves(r) => {
                    add(&self.n.down_items, 1);
                    self.sense.put(Key::Sense(r), b.into_vec().into());
                }
                Down::Sense(..) => add(&self.n.refused, 1),
            }
        }
    }

    fn on_world(&self, alive: bool, mirror_now: bool) {
        {
            let mut st = self.lock();
            st.world = if alive { WorldSeen::Up } else { WorldSeen::Gone };
            // A world that comes (again) hears the claim first.
            st.claimed = false;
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

/// `split` as the hub ranges it gives (what the world is told to expect).
pub fn split_ranges(n: u16, hosts: u16) -> Result<Vec<HubRange>, String> {
    split(n, hosts)?.into_iter().map(|r| HubRange::new(*r.start(), *r.end())).collect()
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
    let shared = Arc::new(Shared {
        opts: opts.clone(),
        local: local.clone(),
        sense,
        up: up.clone(),
        st: Mutex::new(St {
            pending: Vec::new(),
            since: None,
            live: BTreeSet::new(),
            acted: BTreeSet::new(),
            waived: BTreeSet::new(),
            strikes: HashMap::new(),
            gone: BTreeSet::new(),
            returned: BTreeMap::new(),
            items: HashMap::new(),
            world: WorldSeen::NotYet,
            presence: false,
            claimed: false,
        }),
        world_token: Mutex::new(None),
        cv: Condvar::new(),
        stop: AtomicBool::new(false),
        n: Counts::default(),
        timed: timer,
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
                let waited = st.since.map(|t| t.elapsed());
                if st.world == WorldSeen::Up {
                    if waited.is_some_and(|w| w >= sh.opts.flush_after) {
                        add(&sh.n.timed, 1);
                        sh.strike_silent(&mut st);
                        sh.maybe_flush(&mut st, true);
                    } else if st.presence && waited.is_some_and(|w| w >= PRESENCE_DELAY) {
                        sh.maybe_flush(&mut st, true);
                    }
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
            waived: g(&n.waived),
            rejoins_refused: g(&n.rejoins),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hublink::HubLink;
    use crate::mem::{MemBus, MemTransport};
    use ikt_wire::cells::Cell;
    use ikt_wire::codec::encode;
    use ikt_wire::hub::{DownChunk, HubRange};
    use ikt_wire::keys::RadioKind;
    use std::time::Instant;

    type Log = Arc<Mutex<Vec<String>>>;

    /// A relay for robots 10..=12 between a local bus and a world bus on which
    /// this test listens to the hub's batches.
    fn rig() -> (Arc<MemBus>, Arc<MemBus>, RelayHandle, Log, Subscription) {
        let (local, world) = (MemBus::new(), MemBus::new());
        let up: Arc<dyn Transport> = Arc::new(MemTransport::new(&world));
        let (log, sub) = up_log(&world);
        let ro = RelayOptions { robots: 10..=12, flush_after: Duration::from_secs(60), respawn: 0 };
        let h = start(Arc::new(MemTransport::new(&local)), up, ro, false).unwrap();
        (local, world, h, log, sub)
    }

    /// Every up batch sent on `world`, its items as text, in order.
    fn up_log(world: &Arc<MemBus>) -> (Log, Subscription) {
        let log: Log = Arc::default();
        let l = log.clone();
        let sub = MemTransport::new(world)
            .subscribe(
                Pattern::AllHubUp,
                Box::new(move |_, p| {
                    let c = hub::decode_up(p).unwrap();
                    l.lock().unwrap().push(format!("{:?}", c.items));
                }),
            )
            .unwrap();
        (log, sub)
    }

    fn act(bus: &Arc<MemBus>, r: u16) {
        MemTransport::new(bus).publish(Key::Act(RobotId(r)), vec![r as u8]);
    }

    #[test]
    fn nothing_goes_up_before_the_world_and_presence_goes_at_once_after() {
        let (local, world, h, log, _ups) = rig();
        let t = MemTransport::new(&local);
        let _a = t.declare_presence(Presence::Robot(RobotId(10))).unwrap();
        assert!(log.lock().unwrap().is_empty(), "no world yet: held");
        let _w = MemTransport::new(&world).declare_presence(Presence::World).unwrap();
        // The hub's claim of its range comes first, once.
        assert_eq!(
            *log.lock().unwrap(),
            ["[Claim(HubRange { first: RobotId(10), last: RobotId(12) }), Present(RobotId(10))]"]
        );
        let _b = t.declare_presence(Presence::Robot(RobotId(11))).unwrap();
        assert_eq!(log.lock().unwrap().len(), 2, "presence is not held for a batch");
        // A robot outside the range is not this hub's to speak for.
        let _c = t.declare_presence(Presence::Robot(RobotId(13))).unwrap();
        assert_eq!(log.lock().unwrap().len(), 2);
        assert_eq!(h.stats().refused, 1);
        assert_eq!(h.live(), 2);
    }

    #[test]
    fn a_batch_goes_when_every_live_robot_has_acted_radio_first() {
        let (local, world, h, log, _ups) = rig();
        let _w = MemTransport::new(&world).declare_presence(Presence::World).unwrap();
        let t = MemTransport::new(&local);
        let _a = t.declare_presence(Presence::Robot(RobotId(10)));
        let _b = t.declare_presence(Presence::Robot(RobotId(12)));
        log.lock().unwrap().clear();
        let cell = Cell { x: 1, y: 2 };
        t.publish(Key::Radio { kind: RadioKind::Query, cell, sender: RobotId(12) }, vec![9]);
        act(&local, 12);
        assert!(log.lock().unwrap().is_empty(), "robot 10 has not acted");
        // Radio of a robot not served here (another host's, republished) is not sent back.
        t.publish(Key::Radio { kind: RadioKind::Query, cell, sender: RobotId(3) }, vec![9]);
        act(&local, 10);
        let got = log.lock().unwrap().clone();
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(
            got[0],
            "[Radio(RadioKey { response: false, cell: Cell { x: 1, y: 2 }, sender: RobotId(12) }, [9]), Act(RobotId(12), [12]), Act(RobotId(10), [10])]"
        );
        // A robot gone completes a batch the others already made.
        act(&local, 12);
        drop(_a);
        assert_eq!(log.lock().unwrap().len(), 2);
        assert_eq!(h.stats().up_chunks, 4);
    }

    #[test]
    fn a_robot_that_floods_is_capped_per_batch() {
        let (local, world, h, log, _ups) = rig();
        let _w = MemTransport::new(&world).declare_presence(Presence::World).unwrap();
        let t = MemTransport::new(&local);
        let _a = t.declare_presence(Presence::Robot(RobotId(10)));
        let _b = t.declare_presence(Presence::Robot(RobotId(11)));
        let cell = Cell { x: 0, y: 0 };
        for _ in 0..1000 {
            t.publish(Key::Radio { kind: RadioKind::Response, cell, sender: RobotId(10) }, vec![1; 100]);
        }
        let cap = MAX_ITEMS_PER_ROBOT as u64;
        assert_eq!(h.stats().dropped, 1000 - cap);
        act(&local, 11);
        // Past its cap its own action is dropped too (an honest robot sends
        // at most 64 radio messages and one action a tick, well under it).
        act(&local, 10);
        assert_eq!(h.stats().dropped, 1000 - cap + 1);
        assert_eq!(
            h.stats().up_items,
            1 + 2 + cap + 1,
            "the claim, two presences, the capped radio, robot 11's action"
        );
        assert_eq!(log.lock().unwrap().len(), 3);
    }

    #[test]
    fn down_chunks_are_republished_in_order_and_garbage_is_counted() {
        let (local, world, h, _, _ups) = rig();
        let seen: Log = Arc::default();
        let s = seen.clone();
        let t = MemTransport::new(&local);
        let _s = t
            .subscribe(Pattern::AllRadio, Box::new(move |k, p| s.lock().unwrap().push(format!("{k:?} {p:?}"))))
            .unwrap();
        let s = seen.clone();
        let _t = t
            .subscribe(
                Pattern::Exact(Key::Sense(RobotId(11))),
                Box::new(move |k, p| s.lock().unwrap().push(format!("{k:?} {p:?}"))),
            )
            .unwrap();
        let w = MemTransport::new(&world);
        let rk = RadioKey::new(RadioKind::Response, Cell { x: 4, y: 4 }, RobotId(2));
        let chunk = DownChunk {
            items: vec![
                Down::Radio(rk, ByteBuf::from(vec![5])),
                Down::Sense(RobotId(11), ByteBuf::from(vec![6])),
                Down::Sense(RobotId(40), ByteBuf::from(vec![7])),
            ],
        };
        w.publish(Key::HubDown(HubId(10)), encode(&chunk));
        w.publish(Key::HubDown(HubId(10)), ikt_wire::codec::header_then(b"\xff garbage"));
        w.publish(Key::HubDown(HubId(10)), vec![]);
        assert_eq!(
            *seen.lock().unwrap(),
            ["Radio { kind: Response, cell: Cell { x: 4, y: 4 }, sender: RobotId(2) } [5]", "Sense(RobotId(11)) [6]"]
        );
        let st = h.stats();
        assert_eq!((st.down_chunks, st.down_items, st.refused), (1, 2, 3), "{st:?}");
    }

    #[test]
    fn the_world_token_is_mirrored_for_the_robots() {
        let (local, world, h, _, _ups) = rig();
        let seen: Arc<Mutex<Vec<bool>>> = Arc::default();
        let s = seen.clone();
        let _s = MemTransport::new(&local)
            .watch_presence_of(Presence::World, Box::new(move |_, alive| s.lock().unwrap().push(alive)))
            .unwrap();
        let w = MemTransport::new(&world).declare_presence(Presence::World).unwrap();
        assert!(!h.world_gone());
        drop(w);
        assert!(h.world_gone());
        assert_eq!(*seen.lock().unwrap(), [true, false]);
    }

    #[test]
    fn split_gives_every_robot_one_host() {
        assert_eq!(split(10, 3).unwrap(), vec![0..=2, 3..=5, 6..=9]);
        assert_eq!(split(5, 5).unwrap(), vec![0..=0, 1..=1, 2..=2, 3..=3, 4..=4]);
        assert!(split(3, 4).is_err() && split(3, 0).is_err());
    }

    /// The world's side: a hub speaks only for the robots it reported first;
    /// radio from one hub reaches every other hub's next batch, not its own.
    #[test]
    fn a_hub_link_binds_robots_to_their_hub_and_forwards_radio_to_the_others() {
        let bus = MemBus::new();
        let under: Arc<dyn Transport> = Arc::new(MemTransport::new(&bus));
        let plan = crate::hublink::HubPlan { robots: 10, ranges: None };
        let link = HubLink::new(under.clone(), plan).unwrap();
        let log: Log = Arc::default();
        let l = log.clone();
        let _p = link.watch_presence(Box::new(move |w, a| l.lock().unwrap().push(format!("{w:?} {a}")))).unwrap();
        let l = log.clone();
        let _a = link
            .subscribe(
                Pattern::Exact(Key::Act(RobotId(1))),
                Box::new(move |k, p| l.lock().unwrap().push(format!("{k:?} {p:?}"))),
            )
            .unwrap();
        let downs: Log = Arc::default();
        let d = downs.clone();
        let _d = MemTransport::new(&bus)
            .subscribe(
                Pattern::Exact(Key::HubDown(HubId(5))),
                Box::new(move |_, p| d.lock().unwrap().push(format!("{:?}", hub::decode_down(p).unwrap().items))),
            )
            .unwrap();
        let send =
            |h: u16, items: Vec<Up>| under.publish(Key::HubUp(HubId(h)), encode(&UpChunk { hub: HubId(h), items }));
        let claim = |s: &str| Up::Claim(s.parse().unwrap());
        send(0, vec![claim("0-4"), Up::Present(RobotId(1)), Up::Present(RobotId(2))]);
        send(
            5,
            vec![
                claim("5-9"),
                Up::Present(RobotId(6)),
                Up::Present(RobotId(1)),
                Up::Act(RobotId(1), ByteBuf::from(vec![66])),
            ],
        );
        let rk = RadioKey::new(RadioKind::Query, Cell { x: 0, y: 0 }, RobotId(1));
        send(0, vec![Up::Radio(rk, ByteBuf::from(vec![3])), Up::Act(RobotId(1), ByteBuf::from(vec![11]))]);
        // A chunk whose hub is not its key's, and garbage.
        under.publish(Key::HubUp(HubId(0)), encode(&UpChunk { hub: HubId(5), items: vec![Up::Gone(RobotId(1))] }));
        under.publish(Key::HubUp(HubId(0)), b"junk".to_vec());
        assert_eq!(
            *log.lock().unwrap(),
            ["Robot(RobotId(1)) true", "Robot(RobotId(2)) true", "Robot(RobotId(6)) true", "Act(RobotId(1)) [11]"]
        );
        assert_eq!(link.foreign_messages(), 4, "robot 1's presence and action from hub 5, the mismatch, the junk");
        let r = link.hub_refusals();
        assert_eq!((r[&HubId(5)].foreign_robots, r[&HubId(0)].bad_chunks), (2, 2), "{r:?}");
        link.publish(Key::Sense(RobotId(6)), vec![60]);
        link.publish(Key::Sense(RobotId(1)), vec![10]);
        assert!(downs.lock().unwrap().is_empty(), "held until the flush");
        link.flush();
        assert_eq!(
            *downs.lock().unwrap(),
            ["[Radio(RadioKey { response: false, cell: Cell { x: 0, y: 0 }, sender: RobotId(1) }, [3]), Sense(RobotId(6), [60])]"]
        );
        // Hub 0's token goes: its robots are gone, in id order.
        let tok = MemTransport::new(&bus).declare_presence(Presence::Hub(HubId(0))).unwrap();
        log.lock().unwrap().clear();
        drop(tok);
        assert_eq!(*log.lock().unwrap(), ["Robot(RobotId(1)) false", "Robot(RobotId(2)) false"]);
        assert_eq!(link.hubs().get(&HubId(5)), Some(&vec![RobotId(6)]));
    }

    /// A rig for the world's side: a hub link over a bus, with what reaches
    /// the world's callbacks logged and each hub's down batches collected.
    struct LinkRig {
        under: Arc<dyn Transport>,
        link: HubLink,
        log: Log,
        downs: Log,
        _subs: Vec<Subscription>,
    }

    impl LinkRig {
        fn new(robots: u16, ranges: Option<&str>) -> LinkRig {
            let bus = MemBus::new();
            let under: Arc<dyn Transport> = Arc::new(MemTransport::new(&bus));
            let ranges = ranges.map(|r| HubRange::parse_list(r).unwrap());
            let link = HubLink::new(under.clone(), crate::hublink::HubPlan { robots, ranges }).unwrap();
            let (log, downs): (Log, Log) = Default::default();
            let mut subs = Vec::new();
            let l = log.clone();
            subs.push(link.watch_presence(Box::new(move |w, a| l.lock().unwrap().push(format!("{w:?} {a}")))).unwrap());
            for r in 0..robots {
                let l = log.clone();
                let p = Pattern::Exact(Key::Act(RobotId(r)));
                subs.push(link.subscribe(p, Box::new(move |k, _| l.lock().unwrap().push(format!("{k:?}")))).unwrap());
            }
            let l = log.clone();
            subs.push(
                link.subscribe(Pattern::AllRadio, Box::new(move |k, _| l.lock().unwrap().push(format!("{k:?}"))))
                    .unwrap(),
            );
            for h in [0u16, 10] {
                let d = downs.clone();
                let cb = move |k: Key, p: &[u8]| {
                    let n = hub::decode_down(p).unwrap().items.len();
                    d.lock().unwrap().push(format!("{k:?} {n}"))
                };
                subs.push(
                    MemTransport::new(&bus).subscribe(Pattern::Exact(Key::HubDown(HubId(h))), Box::new(cb)).unwrap(),
                );
            }
            LinkRig { under, link, log, downs, _subs: subs }
        }

        fn send(&self, h: u16, items: Vec<Up>) {
            self.under.publish(Key::HubUp(HubId(h)), encode(&UpChunk { hub: HubId(h), items }));
        }
    }

    fn radio(sender: u16) -> Up {
        Up::Radio(RadioKey::new(RadioKind::Query, Cell { x: 0, y: 0 }, RobotId(sender)), ByteBuf::from(vec![1]))
    }

    /// The attack of a hub certificate on another host's robots: hub 10
    /// declares robots 0-9 present before hub 0 does, acts and speaks for
    /// them and sends their `Gone`. Each is refused and counted under hub 10;
    /// hub 0 then binds its own robots as if nothing had happened.
    #[test]
    fn a_hub_cannot_take_over_another_hubs_robots() {
        for plan in [Some("0-9,10-19"), None] {
            let w = LinkRig::new(20, plan);
            let mut attack = vec![Up::Claim("10-19".parse().unwrap())];
            attack.extend((0..10).map(|r| Up::Present(RobotId(r))));
            attack.extend((0..10).map(|r| Up::Act(RobotId(r), ByteBuf::from(vec![6]))));
            attack.extend((0..10).map(radio));
            attack.extend((0..10).map(|r| Up::Gone(RobotId(r))));
            // And a claim of hub 0's range in its own name.
            attack.push(Up::Claim("0-9".parse().unwrap()));
            w.send(10, attack);
            assert!(
                w.log.lock().unwrap().is_empty(),
                "{plan:?}: nothing reached the world: {:?}",
                w.log.lock().unwrap()
            );
            let r = w.link.hub_refusals()[&HubId(10)];
            assert_eq!((r.foreign_robots, r.bad_claims), (40, 1), "{plan:?}: {r:?}");
            let mut own = vec![Up::Claim("0-9".parse().unwrap())];
            own.extend((0..10).map(|r| Up::Present(RobotId(r))));
            w.send(0, own);
            assert_eq!(w.link.hubs()[&HubId(0)], (0..10).map(RobotId).collect::<Vec<_>>());
            assert_eq!(w.log.lock().unwrap().len(), 10, "hub 0's robots are present");
            assert!(!w.link.hub_refusals().contains_key(&HubId(0)), "hub 0 did nothing wrong");
        }
    }

    /// Without a plan the first claim stands; one that overlaps it, names
    /// robots past the count, or is not in the hub's own name is refused.
    /// With a plan only the planned range is accepted.
    #[test]
    fn claims_that_overlap_or_differ_from_the_plan_are_refused() {
        let w = LinkRig::new(20, None);
        w.send(0, vec![Up::Claim("0-9".parse().unwrap())]);
        w.send(5, vec![Up::Claim("5-14".parse().unwrap())]);
        w.send(15, vec![Up::Claim("15-25".parse().unwrap())]);
        w.send(12, vec![Up::Claim("13-19".parse().unwrap())]);
        w.send(0, vec![Up::Claim("0-4".parse().unwrap())]);
        let r = w.link.hub_refusals();
        assert_eq!((r[&HubId(5)].bad_claims, r[&HubId(15)].bad_claims, r[&HubId(12)].bad_claims), (1, 1, 1));
        assert_eq!(r[&HubId(0)].bad_claims, 1, "a hub cannot change its range");
        let w = LinkRig::new(20, Some("0-9,10-19"));
        w.send(10, vec![Up::Claim("10-14".parse().unwrap())]);
        w.send(10, vec![Up::Claim("10-19".parse().unwrap())]);
        assert_eq!(w.link.hub_refusals()[&HubId(10)].bad_claims, 1);
        // A hub the plan does not have: its chunk is counted, not kept per hub.
        w.send(40, vec![Up::Claim("40-59".parse().unwrap()), Up::Present(RobotId(40))]);
        assert!(w.link.hub_refusals()[&HubId(40)].total() > 0);
    }

    /// Made-up ids (at or above the robot count) are refused at the link and
    /// their radio reaches no other hub; a flood of radio is capped per hub.
    #[test]
    fn made_up_ids_are_refused_and_radio_is_capped_per_robot_and_hub() {
        let w = LinkRig::new(20, Some("0-9,10-19"));
        w.send(0, vec![Up::Claim("0-9".parse().unwrap()), Up::Present(RobotId(0))]);
        w.send(10, vec![Up::Claim("10-19".parse().unwrap()), Up::Present(RobotId(10))]);
        w.log.lock().unwrap().clear();
        // Hub 10 binds made-up robots 20.. and speaks for them.
        let mut flood: Vec<Up> = (20..200).map(|r| Up::Present(RobotId(r))).collect();
        flood.extend((20..200).map(radio));
        w.send(10, flood);
        assert!(w.log.lock().unwrap().is_empty(), "no made-up robot reached the world");
        assert_eq!(w.link.hub_refusals()[&HubId(10)].unknown_robots, 360);
        // Its own robot 10 floods: forwarded up to its per-robot cap only.
        let big = (0..1000).map(|_| radio(10)).collect();
        w.send(10, big);
        let cap = MAX_RADIO_PER_TICK as u64 * 2;
        assert_eq!(w.link.hub_refusals()[&HubId(10)].over_cap, 1000 - cap);
        w.link.publish(Key::Sense(RobotId(0)), vec![0]);
        w.link.flush();
        assert_eq!(
            *w.downs.lock().unwrap(),
            [format!("HubDown(HubId(0)) {}", cap + 1)],
            "the capped radio, then the sample"
        );
        // Over bytes: one hub's radio between two flushes is bounded whatever its robots.
        let fat = ByteBuf::from(vec![0u8; ikt_wire::codec::MAX_PAYLOAD - 64]);
        let mut heavy = Vec::new();
        for r in 11..20u16 {
            heavy.push(Up::Present(RobotId(r)));
            for _ in 0..MAX_RADIO_PER_TICK {
                heavy.push(Up::Radio(RadioKey::new(RadioKind::Response, Cell { x: 0, y: 0 }, RobotId(r)), fat.clone()));
            }
        }
        let before = w.link.hub_refusals()[&HubId(10)].over_cap;
        for c in heavy.chunks(3) {
            w.send(10, c.to_vec());
        }
        let forwarded = (9 * MAX_RADIO_PER_TICK as u64) - (w.link.hub_refusals()[&HubId(10)].over_cap - before);
        assert!(forwarded as usize * fat.len() <= crate::hublink::MAX_FORWARD_BYTES_PER_HUB, "{forwarded} forwarded");
        assert!(forwarded > 0);
    }

    /// A relay with its timer thread (as `ikt host` runs it) for robots
    /// 10..=12, flushing a partial batch after `flush`.
    fn timed_rig(flush: Duration) -> (Arc<MemBus>, RelayHandle, Log, Subscription, Token) {
        let (local, world) = (MemBus::new(), MemBus::new());
        let (log, sub) = up_log(&world);
        let ro = RelayOptions { robots: 10..=12, flush_after: flush, respawn: 0 };
        let up: Arc<dyn Transport> = Arc::new(MemTransport::new(&world));
        let h = start(Arc::new(MemTransport::new(&local)), up, ro, true).unwrap();
        let w = MemTransport::new(&world).declare_presence(Presence::World).unwrap();
        (local, h, log, sub, w)
    }

    /// Wait (bounded) until `log` holds `n` batches.
    fn batches(log: &Log, n: usize) -> Vec<String> {
        let end = Instant::now() + Duration::from_secs(10);
        while log.lock().unwrap().len() < n {
            assert!(Instant::now() < end, "{n} batches never came: {:?}", log.lock().unwrap());
            std::thread::sleep(Duration::from_millis(2));
        }
        log.lock().unwrap().clone()
    }

    /// The partial-batch flush: robot 11 never acts, so robot 10's action
    /// waits `flush_after`, then goes (one timed flush); at 3 such flushes in
    /// a row the hub stops waiting for robot 11 and the next batch goes as
    /// soon as robot 10 acts (no timed flush more).
    #[test]
    fn a_silent_robot_costs_the_flush_timer_three_times_then_nothing() {
        let flush = Duration::from_millis(150);
        let (local, h, log, _s, _w) = timed_rig(flush);
        let t = MemTransport::new(&local);
        let _a = t.declare_presence(Presence::Robot(RobotId(10))).unwrap();
        let _b = t.declare_presence(Presence::Robot(RobotId(11))).unwrap();
        let mut n = batches(&log, 1).len();
        for round in 1..=3u64 {
            let t0 = Instant::now();
            act(&local, 10);
            batches(&log, n + 1);
            n += 1;
            assert!(t0.elapsed() >= flush, "round {round}: the batch went after {:?}, before the timer", t0.elapsed());
            assert_eq!(h.stats().timed_flushes, round);
        }
        assert_eq!(h.stats().waived, 1, "robot 11 is no longer waited for");
        let t0 = Instant::now();
        act(&local, 10);
        batches(&log, n + 1);
        assert!(t0.elapsed() < flush, "waited {:?} for a robot waived", t0.elapsed());
        assert_eq!(h.stats().timed_flushes, 3);
        // It acts again: waited for again (the next batch needs both).
        act(&local, 11);
        act(&local, 10);
        assert_eq!(batches(&log, n + 2).len(), n + 2);
        assert_eq!(h.stats().timed_flushes, 3, "both acted: no timer");
    }

    /// Presence is coalesced: fifty robots joining within the presence delay
    /// go up in a few batches, not fifty; a robot that dies completes a batch
    /// the others made at once (no timer), and cannot come back.
    #[test]
    fn presence_is_coalesced_and_a_dead_robot_is_not_waited_for_nor_let_back() {
        let (local, world) = (MemBus::new(), MemBus::new());
        let (log, _s) = up_log(&world);
        let ro = RelayOptions { robots: 0..=49, flush_after: Duration::from_secs(3600), respawn: 0 };
        let h = start(Arc::new(MemTransport::new(&local)), Arc::new(MemTransport::new(&world)), ro, true).unwrap();
        let _w = MemTransport::new(&world).declare_presence(Presence::World).unwrap();
        let t = MemTransport::new(&local);
        let tokens: Vec<Token> = (0..50).map(|r| t.declare_presence(Presence::Robot(RobotId(r))).unwrap()).collect();
        let end = Instant::now() + Duration::from_secs(10);
        while h.stats().up_items < 51 {
            assert!(Instant::now() < end, "presence never went up: {:?}", h.stats());
            std::thread::sleep(Duration::from_millis(2));
        }
        let sent = log.lock().unwrap().len();
        assert!(sent <= 5, "50 presences in {sent} batches");
        assert_eq!(h.stats().timed_flushes, 0, "presence goes on its own short delay, not the flush timer");
        // Every robot but 7 acts; 7 dies: the batch goes at once.
        log.lock().unwrap().clear();
        for r in (0..50).filter(|r| *r != 7) {
            act(&local, r);
        }
        assert!(log.lock().unwrap().is_empty(), "robot 7 is still waited for");
        let mut tokens = tokens;
        drop(tokens.remove(7));
        let got = batches(&log, 1);
        assert!(got[0].contains("Gone(RobotId(7))"), "{got:?}");
        assert_eq!(h.stats().timed_flushes, 0);
        // Its token comes back: refused and counted; it is not waited for.
        let _again = t.declare_presence(Presence::Robot(RobotId(7))).unwrap();
        assert_eq!(h.stats().rejoins_refused, 1);
        log.lock().unwrap().clear();
        for r in (0..50).filter(|r| *r != 7) {
            act(&local, r);
        }
        assert_eq!(batches(&log, 1).len(), 1, "the batch went without robot 7");
        drop(tokens);
    }

    /// With respawns, a robot whose token went comes back that many times
    /// (the world decides what its return means), and no more.
    #[test]
    fn a_robot_started_again_is_let_back_as_often_as_its_respawns() {
        let (local, world) = (MemBus::new(), MemBus::new());
        let (log, _s) = up_log(&world);
        let ro = RelayOptions { robots: 0..=1, flush_after: Duration::from_secs(3600), respawn: 1 };
        let h = start(Arc::new(MemTransport::new(&local)), Arc::new(MemTransport::new(&world)), ro, false).unwrap();
        let _w = MemTransport::new(&world).declare_presence(Presence::World).unwrap();
        let t = MemTransport::new(&local);
        let _one = t.declare_presence(Presence::Robot(RobotId(1))).unwrap();
        drop(t.declare_presence(Presence::Robot(RobotId(0))).unwrap());
        let back = t.declare_presence(Presence::Robot(RobotId(0))).unwrap();
        let ups = log.lock().unwrap().concat();
        assert_eq!(ups.matches("Present(RobotId(0))").count(), 2, "{ups}");
        assert_eq!(h.stats().rejoins_refused, 0);
        drop(back);
        let _again = t.declare_presence(Presence::Robot(RobotId(0))).unwrap();
        assert_eq!(h.stats().rejoins_refused, 1, "past its one respawn");
    }
}
