//! An in-memory `Transport` for fast sweeps: one bus, one thread, a FIFO queue.
//!
//! The bus drives itself: whatever enqueues an event (a publish, a presence
//! token, a subscription change) also delivers the queue until it is empty,
//! unless a delivery is already under way further up the stack or on another
//! thread (then that one delivers it). Inside a callback, publishing only
//! enqueues. Subscribing and unsubscribing take effect as soon as the event
//! whose callback asked for them is delivered (before the next), which is never later
//! than a zenoh declaration on its link would. Delivery order is the
//! publication order, so a run is a pure function of its inputs, like a zenoh
//! run in which no robot died. Callbacks run under a read lock of the
//! subscription table, by reference: no per-message allocation or refcount.
//!
//! With a `Pool` of more than one thread, a run of sensor samples at the
//! front of the queue (one tick's, all published by the world at once) is
//! delivered in parallel: each agent steps on a worker, and what each
//! delivery publishes or (un)subscribes is captured and appended in the
//! samples' order, which is where the single-threaded bus would have put
//! it, but for the actions: they go behind the rest, so that the world takes
//! a tick's actions as one run. (A sample's delivery cannot depend on another
//! agent's output of the same tick: radio is heard the tick after, and sample
//! subscriptions do not change in callbacks. Only the world listens to both
//! actions and radio, and a tick's radio counts until its last action, which
//! comes after all of it either way.) So every thread count gives the same
//! run.
//!
//! A run of radio messages at the front of the queue (a tick's, queued by
//! the agents' steps) is one event too, on any pool: every delivery reads
//! the table as the run found it, so a subscription change asked for inside
//! the run takes effect after it. With threads, each owner's deliveries (a
//! driver's, through any of its subscriptions) go in turn on one worker, the
//! owners side by side, and what they publish or (un)subscribe is queued in
//! the order one by one gives.

use crate::parallel::Pool;
use crate::payload::{Message, Payload};
use crate::transport::{
    Callback, PayloadCallback, PresenceCallback, Publisher, RunReceiver, Subscription, Token, Traffic, TrafficCounter,
    Transport, TransportError,
};
use crate::warm::Warm;
use ikt_wire::cells::Cell;
use ikt_wire::keys::{Key, Pattern, Presence};
use ikt_wire::types::RobotId;
use std::cell::RefCell;
// A fixed, cheap hash: these tables are looked up for every radio message and
// subscription change (SipHash was 6% of a tick's serial part at 10 000
// robots), and never iterated, so their order cannot reach a result.
use rustc_hash::FxHashMap as HashMap;
use std::collections::{HashSet, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, RwLock};

enum Event {
    /// Carried as published: a sample or an action is handed over unencoded.
    Msg(Key, Message),
    /// Publications in order, delivered as if each were its own `Msg`: a
    /// tick's samples, published together by the world, or a tick's actions,
    /// queued together by a parallel delivery (a receiver of runs takes them
    /// as one run).
    Batch(Vec<(Key, Message)>),
    Presence(Presence, bool),
}

/// What the callbacks of one parallel delivery asked for, in order.
#[derive(Default)]
struct Captured {
    /// The first event inline: a delivery usually publishes one (an
    /// action), and a list per delivery was an allocation per robot and tick,
    /// freed on another thread.
    first: Option<Event>,
    more: Vec<Event>,
    changes: Vec<Change>,
}

impl Captured {
    fn event(&mut self, e: Event) {
        match self.first {
            None => self.first = Some(e),
            Some(_) => self.more.push(e),
        }
    }
}

thread_local! {
    /// Set while this thread delivers one event of a parallel batch.
    static CAPTURE: RefCell<Option<Captured>> = const { RefCell::new(None) };
}

/// What `f` publishes and (un)subscribes on this thread, captured. The
/// outer capture is saved and restored, not just replaced: a worker waiting
/// inside a delivery may run another item of the batch on this stack.
fn capture(f: impl FnOnce()) -> Captured {
    let outer = CAPTURE.with(|c| c.borrow_mut().replace(Captured::default()));
    f();
    CAPTURE.with(|c| std::mem::replace(&mut *c.borrow_mut(), outer)).unwrap_or_default()
}

/// Keep `x` in the batch this thread delivers (`keep`), if it delivers one;
/// else hand it back.
fn captured<T>(x: T, keep: fn(&mut Captured, T)) -> Option<T> {
    CAPTURE.with(|c| match c.borrow_mut().as_mut() {
        Some(cap) => {
            keep(cap, x);
            None
        }
        None => Some(x),
    })
}

/// A receiver of runs, with the counter of the transport it subscribed through.
type Run = (Arc<dyn RunReceiver>, Option<Arc<TrafficCounter>>);

enum Change {
    /// Its id, pattern, callback, receiver of runs (kept for actions only),
    /// owner (see `RadioSub`) and where the receiver's state lies.
    Subscribe(u64, Pattern, PayloadCallback, Option<Run>, usize, Option<Warm>),
    /// The subscription's id and where it sits (known when it was made:
    /// no index of every subscription to look it up in).
    Unsubscribe(u64, Route),
}

/// Where a subscription sits, so that dropping it touches one bucket only
/// (agents move their radio subscriptions as they move).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Route {
    Sense(usize),
    Act(usize),
    Exact(Key),
    AllRadio,
    AllHubUp,
    Cell(Cell),
    Watch,
    WatchOne(Presence),
}

#[derive(Default)]
struct Queue {
    events: VecDeque<Event>,
    /// Subscription changes not yet in the table (asked for inside a callback,
    /// while the table is read-locked).
    changes: Vec<Change>,
    next_id: u64,
    tokens: HashSet<Presence>,
}

#[derive(Default)]
struct Subs {
    exact: HashMap<Key, Vec<(u64, PayloadCallback)>>,
    /// Sense and act subscriptions by robot id: the bulk of the traffic, without hashing.
    sense: Vec<Vec<(u64, PayloadCallback)>>,
    /// Per robot, where the state its samples are handled with lies (its
    /// driver's), prefetched while the robot before it steps (`deliver`)
    /// when all of them together overflow the cache (`warm::worth_it`).
    sense_warm: Vec<Option<Warm>>,
    /// The bytes `sense_warm` names, and whether that is worth prefetching.
    warm_bytes: usize,
    warm_on: bool,
    act: Vec<Vec<(u64, PayloadCallback)>>,
    /// Per robot, the receiver of runs of its actions, if its one
    /// subscriber takes runs (the world): by subscription id.
    act_run: Vec<Option<(u64, Run)>>,
    /// Per robot, the id of the receiver of runs that is its actions' only
    /// subscriber (`NO_RUN` if none): what `run_of` finds, kept compact so
    /// that checking a tick's 10 000 actions reads 80 KB in order instead of
    /// two tables a cache miss apart per robot.
    act_solo: Vec<usize>,
    all_radio: Vec<RadioSub>,
    all_hub_up: Vec<(u64, PayloadCallback)>,
    cells: HashMap<Cell, Vec<RadioSub>>,
    watchers: Vec<(u64, PresenceCallback)>,
    /// Watchers of one token each, by the token.
    watch_one: HashMap<Presence, Vec<(u64, PresenceCallback)>>,
}

/// No receiver of runs (see `Subs::act_solo`), or no owner known (`RadioSub`).
const NO_RUN: usize = usize::MAX;

/// A subscription to radio: its id, its owner and its callback. The owner
/// is the id of the receiver of runs it came with (the driver it feeds:
/// every delivery to one owner goes through that one role), `NO_RUN` if it
/// came with none. A run of radio is delivered on the pool by owner
/// (`MemBus::deliver_radio`); subscriptions of no known owner count as one.
type RadioSub = (u64, usize, PayloadCallback);

/// A run of radio with at least this many deliveries is shared out on the
/// pool (fewer are delivered in turn on the driving thread). Each delivery
/// is a role's lock and step, a cache line or more the other thread wrote:
/// some 160 of them a tick at 10 000 robots were a third of the serial part.
const RADIO_SHARE: usize = 16;

fn slot(v: &mut Vec<Vec<(u64, PayloadCallback)>>, r: usize) -> &mut Vec<(u64, PayloadCallback)> {
    if v.len() <= r {
        v.resize_with(r + 1, Vec::new);
    }
    &mut v[r]
}

impl Route {
    /// Where a subscription to `pattern` sits.
    fn of(pattern: Pattern) -> Route {
        match pattern {
            Pattern::Exact(Key::Sense(r)) => Route::Sense(r.0 as usize),
            Pattern::Exact(Key::Act(r)) => Route::Act(r.0 as usize),
            // An exact radio key: kept with its cell, filtered on delivery.
            Pattern::Exact(Key::Radio { cell, .. }) | Pattern::RadioCell(cell) => Route::Cell(cell),
            Pattern::Exact(k) => Route::Exact(k),
            Pattern::AllRadio => Route::AllRadio,
            Pattern::AllHubUp => Route::AllHubUp,
        }
    }
}

impl Subs {
    fn add(
        &mut self,
        id: u64,
        pattern: Pattern,
        cb: PayloadCallback,
        run: Option<Run>,
        owner: usize,
        warm: Option<Warm>,
    ) {
        if let (Pattern::Exact(Key::Act(r)), Some(run)) = (pattern, run) {
            let r = r.0 as usize;
            if self.act_run.len() <= r {
                self.act_run.resize_with(r + 1, || None);
            }
            self.act_run[r] = Some((id, run));
        }
        let cb = match pattern {
            Pattern::Exact(k @ Key::Radio { .. }) => Box::new(move |key: Key, p: Payload<'_>| {
                if key == k {
                    cb(key, p)
                }
            }),
            _ => cb,
        };
        match Route::of(pattern) {
            Route::Sense(r) => {
                slot(&mut self.sense, r).push((id, cb));
                if let Some(w) = warm {
                    if self.sense_warm.len() <= r {
                        self.sense_warm.resize(r + 1, None);
                    }
                    self.set_warm(r, Some(w));
                }
            }
            Route::Act(r) => {
                slot(&mut self.act, r).push((id, cb));
                self.refresh_solo(r);
            }
            Route::Cell(c) => self.cells.entry(c).or_default().push((id, owner, cb)),
            Route::Exact(k) => self.exact.entry(k).or_default().push((id, cb)),
            Route::AllRadio => self.all_radio.push((id, owner, cb)),
            Route::AllHubUp => self.all_hub_up.push((id, cb)),
            Route::Watch | Route::WatchOne(_) => {} // not of a pattern
        }
    }

    /// Robot `r`'s entry of `sense_warm` (which exists), and the total.
    fn set_warm(&mut self, r: usize, w: Option<Warm>) {
        let old = std::mem::replace(&mut self.sense_warm[r], w);
        self.warm_bytes = self.warm_bytes - old.map_or(0, Warm::len) + w.map_or(0, Warm::len);
        self.warm_on = crate::warm::worth_it(self.warm_bytes);
    }

    /// Robot `r`'s entry of `act_solo`, after a change to its subscribers.
    fn refresh_solo(&mut self, r: usize) {
        let solo = self.run_of(Key::Act(RobotId(r as u16))).map_or(NO_RUN, |(run, _)| run.id());
        if self.act_solo.len() <= r {
            self.act_solo.resize(r + 1, NO_RUN);
        }
        self.act_solo[r] = solo;
    }

    /// The id of the receiver of runs that alone hears `k` (an action), if any.
    fn solo_run(&self, k: Key) -> Option<usize> {
        let Key::Act(r) = k else { return None };
        self.act_solo.get(r.0 as usize).copied().filter(|&id| id != NO_RUN)
    }

    /// Take subscription `id` out of the table; its callback, if it had one
    /// (the caller decides where it is dropped).
    fn remove(&mut self, id: u64, route: Route) -> Option<PayloadCallback> {
        // Ids are unique: the first found is the only one.
        let take = |v: &mut Vec<(u64, PayloadCallback)>| v.iter().position(|x| x.0 == id).map(|i| v.remove(i).1);
        let take_radio = |v: &mut Vec<RadioSub>| v.iter().position(|x| x.0 == id).map(|i| v.remove(i).2);
        match route {
            Route::Sense(r) => {
                let cb = self.sense.get_mut(r).and_then(take);
                if self.sense.get(r).is_some_and(Vec::is_empty) && r < self.sense_warm.len() {
                    self.set_warm(r, None);
                }
                cb
            }
            Route::Act(r) => {
                let cb = self.act.get_mut(r).and_then(take);
                if let Some(slot) = self.act_run.get_mut(r) {
                    if slot.as_ref().is_some_and(|(rid, _)| *rid == id) {
                        *slot = None;
                    }
                }
                self.refresh_solo(r);
                cb
            }
            Route::Exact(k) => self.exact.get_mut(&k).and_then(take),
            Route::AllRadio => take_radio(&mut self.all_radio),
            Route::AllHubUp => take(&mut self.all_hub_up),
            Route::Watch => {
                self.watchers.retain(|x| x.0 != id);
                None
            }
            Route::WatchOne(p) => {
                if let Some(v) = self.watch_one.get_mut(&p) {
                    v.retain(|x| x.0 != id);
                }
                None
            }
            Route::Cell(c) => {
                let v = self.cells.get_mut(&c)?;
                let cb = take_radio(v);
                if v.is_empty() {
                    self.cells.remove(&c);
                }
                cb
            }
        }
    }

    /// The subscribers of radio message `k`, in the order it is delivered to them.
    fn radio_subs(&self, k: Key) -> impl Iterator<Item = &RadioSub> {
        let cell = match k {
            Key::Radio { cell, .. } => self.cells.get(&cell),
            _ => None,
        };
        self.all_radio.iter().chain(cell.into_iter().flatten())
    }

    /// The receiver of runs that is the only subscriber of `k`, if any.
    fn run_of(&self, k: Key) -> Option<&Run> {
        let Key::Act(r) = k else { return None };
        let r = r.0 as usize;
        match (self.act.get(r).map(Vec::as_slice), self.act_run.get(r)) {
            (Some([(id, _)]), Some(Some((rid, run)))) if id == rid => Some(run),
            _ => None,
        }
    }

    fn deliver(&self, k: Key, p: Payload<'_>) {
        let call = |v: &[(u64, PayloadCallback)]| v.iter().for_each(|(_, cb)| cb(k, p));
        match k {
            Key::Radio { .. } => self.radio_subs(k).for_each(|(_, _, cb)| cb(k, p)),
            Key::Sense(r) => {
                // Samples go out in robot order: the next robot's state is
                // on its way while this one steps.
                if self.warm_on {
                    if let Some(w) = self.sense_warm.get(r.0 as usize + 1).copied().flatten() {
                        w.prefetch();
                    }
                }
                self.sense.get(r.0 as usize).into_iter().for_each(|v| call(v))
            }
            Key::Act(r) => self.act.get(r.0 as usize).into_iter().for_each(|v| call(v)),
            Key::HubUp(_) => {
                call(&self.all_hub_up);
                self.exact.get(&k).into_iter().for_each(|v| call(v))
            }
            _ => self.exact.get(&k).into_iter().for_each(|v| call(v)),
        }
    }
}

/// The shared bus. Clone the `Arc` to hand one to every participant.
#[derive(Default)]
pub struct MemBus {
    queue: Mutex<Queue>,
    subs: RwLock<Subs>,
    /// Someone is delivering (see `drive`).
    delivering: AtomicBool,
    /// Subscription changes wait in the queue: the delivering thread checks
    /// this plain flag between events instead of taking the queue's lock.
    changed: AtomicBool,
    /// A parallel delivery is under way: only then may a publish be
    /// captured, so only then does it look at the thread-local capture.
    capturing: AtomicBool,
    /// The threads a tick's samples are delivered on.
    pool: Pool,
    /// Callbacks taken out of the table, to be dropped on the pool.
    removed: Mutex<Vec<PayloadCallback>>,
}

/// At most this many removed callbacks wait for a parallel delivery (a run
/// too small to share its deliveries out drops them in place past this).
const MAX_REMOVED: usize = 4096;

type Guard<'a> = std::sync::RwLockReadGuard<'a, Subs>;

impl MemBus {
    /// A new, empty bus, single-threaded.
    pub fn new() -> Arc<MemBus> {
        Arc::new(MemBus::default())
    }

    /// A new, empty bus that delivers a tick's samples on `pool`'s threads.
    pub fn with_pool(pool: Pool) -> Arc<MemBus> {
        Arc::new(MemBus { pool, ..MemBus::default() })
    }

    fn queue(&self) -> std::sync::MutexGuard<'_, Queue> {
        self.queue.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn read(&self) -> Guard<'_> {
        self.subs.read().unwrap_or_else(|e| e.into_inner())
    }

    fn push(&self, e: Event) {
        let e = if self.capturing.load(Ordering::Relaxed) {
            let Some(e) = captured(e, Captured::event) else { return };
            e
        } else {
            e
        };
        self.queue().events.push_back(e);
        self.drive();
    }

    fn change(&self, ch: Change) {
        let ch = if self.capturing.load(Ordering::Relaxed) {
            let Some(ch) = captured(ch, |c, ch| c.changes.push(ch)) else { return };
            ch
        } else {
            ch
        };
        self.queue().changes.push(ch);
        self.changed.store(true, Ordering::Release);
        self.drive();
    }

    /// A tick's sensor samples: `first` if it is a batch of them, else the
    /// run of them at the front of `events` after `first`, when this bus has
    /// threads to deliver them on (else none).
    fn take_samples(&self, first: Event, events: &mut VecDeque<Event>) -> Result<Vec<(Key, Message)>, Event> {
        match first {
            // A batch too small to share out goes the one-thread way: no capture, no merge.
            // Its keys checked on the pool too: 10 000 of them read in turn
            // were a twentieth of the driving thread's serial part.
            Event::Batch(items)
                if self.pool.shares(items.len())
                    && self.pool.position(&items, |(k, _)| !matches!(k, Key::Sense(_))).is_none() =>
            {
                Ok(items)
            }
            Event::Msg(k @ Key::Sense(_), p) if self.pool.threads() > 1 => {
                // Gathered whatever its size: `map` decides whether to share it out.
                let mut batch = vec![(k, p)];
                while let Some(Event::Msg(Key::Sense(_), _)) = events.front() {
                    if let Some(Event::Msg(k, p)) = events.pop_front() {
                        batch.push((k, p));
                    }
                }
                Ok(batch)
            }
            e => Err(e),
        }
    }

    fn pending(&self) -> bool {
        let q = self.queue();
        !q.events.is_empty() || !q.changes.is_empty()
    }

    /// Deliver until the queue is empty, unless someone already is. The check
    /// after letting go catches an event enqueued by another thread just as
    /// the delivering one found the queue empty.
    fn drive(&self) {
        // Inside a callback someone is delivering: a plain load says so
        // without the locked instruction of the exchange below.
        if self.delivering.load(Ordering::Relaxed) {
            return;
        }
        while self.delivering.compare_exchange(false, true, Ordering::Acquire, Ordering::Relaxed).is_ok() {
            self.pump();
            self.delivering.store(false, Ordering::Release);
            if !self.pending() {
                return;
            }
        }
    }

    /// Put the waiting subscription changes into the table (none may be
    /// read-locked by this thread).
    fn apply_changes(&self) {
        let changes = {
            let mut q = self.queue();
            self.changed.store(false, Ordering::Relaxed);
            std::mem::take(&mut q.changes)
        };
        if changes.is_empty() {
            return;
        }
        let mut subs = self.subs.write().unwrap_or_else(|e| e.into_inner());
        // With threads to deliver on, a removed callback is dropped beside the
        // next tick's deliveries (`deliver_parallel`), not here: each drop lets
        // go of its agent's driver, a cache miss on a line the other thread
        // wrote, and with 10 000 robots these were a tenth of the serial part.
        let mut removed = self.removed.lock().unwrap_or_else(|e| e.into_inner());
        for c in changes {
            match c {
                Change::Subscribe(id, p, cb, run, owner, warm) => subs.add(id, p, cb, run, owner, warm),
                Change::Unsubscribe(id, route) => {
                    if let Some(cb) = subs.remove(id, route) {
                        if self.pool.threads() > 1 && removed.len() < MAX_REMOVED {
                            removed.push(cb);
                        }
                    }
                }
            }
        }
    }

    /// Deliver queued events until none is left. Callbacks may publish,
    /// subscribe and unsubscribe (all queued); they must not call `watch_presence`.
    ///
    /// The queue is taken whole under one lock and delivered under one read
    /// lock of the table: what callbacks publish meanwhile goes behind it in
    /// the queue, which is where one event at a time would have put it, and
    /// a subscription change still takes effect before the next event.
    fn pump(&self) {
        // Swapped with the queue's, so both keep their capacity (no
        // allocation per batch).
        let mut events = VecDeque::new();
        let mut run_buf: Vec<(Key, Message)> = Vec::new();
        let mut radio_buf: Vec<(Key, Message)> = Vec::new();
        loop {
            self.apply_changes();
            std::mem::swap(&mut self.queue().events, &mut events);
            if events.is_empty() {
                if !self.pending() {
                    return;
                }
                continue;
            }
            let mut subs = Some(self.read());
            while let Some(ev) = events.pop_front() {
                if self.changed.load(Ordering::Acquire) {
                    drop(subs.take());
                    self.apply_changes();
                }
                let ev = match self.take_samples(ev, &mut events) {
                    Ok(batch) => {
                        // The parallel delivery read-locks the table itself.
                        drop(subs.take());
                        self.deliver_parallel(batch);
                        continue;
                    }
                    Err(ev) => ev,
                };
                // A run of radio (a tick's, queued by the agents' steps):
                // one event, delivered by owner.
                let ev = match ev {
                    Event::Msg(k @ Key::Radio { .. }, p) => {
                        radio_buf.push((k, p));
                        while let Some(Event::Msg(Key::Radio { .. }, _)) = events.front() {
                            if let Some(Event::Msg(k, p)) = events.pop_front() {
                                radio_buf.push((k, p));
                            }
                        }
                        self.deliver_radio(subs.get_or_insert_with(|| self.read()), &mut radio_buf);
                        continue;
                    }
                    ev => ev,
                };
                // A run of actions for one receiver of runs (the world's
                // intake): handed over together, under its one lock.
                let ev = match ev {
                    Event::Msg(k @ Key::Act(_), p) => {
                        let sg = subs.get_or_insert_with(|| self.read());
                        let Some((run, traffic)) = sg.run_of(k).cloned() else {
                            sg.deliver(k, p.payload());
                            continue;
                        };
                        run_buf.push((k, p));
                        while let Some(Event::Msg(k2 @ Key::Act(_), _)) = events.front() {
                            if sg.solo_run(*k2) != Some(run.id()) {
                                break;
                            }
                            if let Some(Event::Msg(k2, p2)) = events.pop_front() {
                                run_buf.push((k2, p2));
                            }
                        }
                        let taken = run.take_run(&mut run_buf).clamp(1, run_buf.len());
                        if let Some(t) = traffic {
                            t.received_n(taken as u64);
                        }
                        // Not taken (a subscription is to change first): back
                        // to the front, delivered one by one after the change.
                        for (k, p) in run_buf.drain(taken..).rev() {
                            events.push_front(Event::Msg(k, p));
                        }
                        run_buf.clear();
                        continue;
                    }
                    Event::Batch(mut items) => {
                        // A tick's actions (queued together by the parallel
                        // delivery) for one receiver of runs: handed over as
                        // they are, not moved one by one into a run first.
                        let sg = subs.get_or_insert_with(|| self.read());
                        if let Some((run, traffic)) = items.first().and_then(|(k, _)| sg.run_of(*k)).cloned() {
                            let rid = Some(run.id()); // once, not a virtual call per action
                            let sg: &Subs = sg;
                            let same =
                                self.pool.position(&items, |(k, _)| sg.solo_run(*k) != rid).unwrap_or(items.len());
                            // The rest (another receiver's) goes first to the
                            // front, then what the run does not take before it.
                            for (k, p) in items.split_off(same).into_iter().rev() {
                                events.push_front(Event::Msg(k, p));
                            }
                            let taken = run.take_run(&mut items).clamp(1, items.len());
                            if let Some(t) = traffic {
                                t.received_n(taken as u64);
                            }
                            for (k, p) in items.drain(taken..).rev() {
                                events.push_front(Event::Msg(k, p));
                            }
                            // What the receiver took out is left empty: freed
                            // on the pool (read on the driving thread, the
                            // 10 000 of a tick were cache misses in a row).
                            self.pool.map_owned(items, drop);
                            continue;
                        }
                        for (k, p) in items {
                            if self.changed.load(Ordering::Acquire) {
                                drop(subs.take());
                                self.apply_changes();
                            }
                            subs.get_or_insert_with(|| self.read()).deliver(k, p.payload());
                        }
                        continue;
                    }
                    ev => ev,
                };
                let subs = subs.get_or_insert_with(|| self.read());
                match ev {
                    Event::Msg(k, p) => subs.deliver(k, p.payload()),
                    Event::Batch(_) => {}
                    Event::Presence(who, alive) => {
                        subs.watchers.iter().for_each(|(_, cb)| cb(who, alive));
                        subs.watch_one.get(&who).into_iter().flatten().for_each(|(_, cb)| cb(who, alive));
                    }
                }
            }
        }
    }

    /// A run of radio messages, delivered as one event: every delivery reads
    /// the table as the run found it (a subscription change asked for in one
    /// takes effect after the run, on one thread as on many). With threads
    /// and enough deliveries, each owner's deliveries go in turn on one
    /// worker, and what they publish or (un)subscribe is captured and queued
    /// in the order one by one gives; else they go one by one here.
    fn deliver_radio(&self, subs: &Subs, run: &mut Vec<(Key, Message)>) {
        if self.pool.threads() < 2 {
            run.drain(..).for_each(|(k, p)| subs.deliver(k, p.payload()));
            return;
        }
        // Each delivery, in the order one by one makes them: its owner and message.
        let mut calls: Vec<(usize, usize, &PayloadCallback)> = Vec::new();
        for (m, (k, _)) in run.iter().enumerate() {
            calls.extend(subs.radio_subs(*k).map(|(_, owner, cb)| (*owner, m, cb)));
        }
        let msgs = &run[..];
        let call = |&(_, m, cb): &(usize, usize, &PayloadCallback)| {
            if let Some((k, p)) = msgs.get(m) {
                cb(*k, p.payload());
            }
        };
        if calls.len() < RADIO_SHARE {
            calls.iter().for_each(call);
            run.clear();
            return;
        }
        // By owner, each owner's in delivery order.
        let mut order: Vec<(usize, usize)> = calls.iter().enumerate().map(|(c, call)| (call.0, c)).collect();
        order.sort_unstable();
        let groups: Vec<&[(usize, usize)]> = order.chunk_by(|a, b| a.0 == b.0).collect();
        self.capturing.store(true, Ordering::Relaxed);
        let caps = self
            .pool
            .map_shared(&groups, |g| g.iter().map(|&(_, c)| capture(|| call(&calls[c]))).collect::<Vec<Captured>>());
        self.capturing.store(false, Ordering::Relaxed);
        let mut in_order: Vec<Option<Captured>> = Vec::new();
        in_order.resize_with(calls.len(), || None);
        for (g, cs) in groups.iter().zip(caps) {
            for (&(_, c), cap) in g.iter().zip(cs) {
                in_order[c] = Some(cap);
            }
        }
        let mut q = self.queue();
        for c in in_order.into_iter().flatten() {
            q.events.extend(c.first.into_iter().chain(c.more));
            if !c.changes.is_empty() {
                q.changes.extend(c.changes);
                self.changed.store(true, Ordering::Release);
            }
        }
        drop(q);
        run.clear();
    }

    /// Deliver a tick's samples on the pool, then queue what each delivery
    /// asked for in the samples' order (see the module's comment). Each
    /// sample is dropped on the worker that delivered it: 10 000 of them
    /// freed on the driving thread were an eighth of its serial part.
    fn deliver_parallel(&self, batch: Vec<(Key, Message)>) {
        self.capturing.store(true, Ordering::Relaxed);
        let removed = std::mem::take(&mut *self.removed.lock().unwrap_or_else(|e| e.into_inner()));
        let caps = {
            let subs = self.read();
            let subs: &Subs = &subs;
            self.pool.map_owned_beside(
                batch,
                move || drop(removed),
                |(k, p)| {
                    capture(|| {
                        subs.deliver(k, p.payload());
                        drop(p);
                    })
                },
            )
        };
        self.capturing.store(false, Ordering::Relaxed);
        // The actions go behind everything else the batch published, each
        // kind in the samples' order: then the world takes a tick's actions
        // as one run (checked on the pool), not as many short runs between
        // the radio messages each agent sends before its action.
        let mut acts = Vec::with_capacity(caps.len());
        let mut q = self.queue();
        for c in caps {
            for e in c.first.into_iter().chain(c.more) {
                match e {
                    Event::Msg(k @ Key::Act(_), m) => acts.push((k, m)),
                    e => q.events.push_back(e),
                }
            }
            if !c.changes.is_empty() {
                q.changes.extend(c.changes);
                self.changed.store(true, Ordering::Release);
            }
        }
        // One event: a batch is delivered as its messages one by one, and a
        // receiver of runs takes it whole.
        if !acts.is_empty() {
            q.events.push_back(Event::Batch(acts));
        }
    }

    fn next_id(&self) -> u64 {
        let mut q = self.queue();
        q.next_id += 1;
        q.next_id
    }
}

/// One participant's handle on the bus.
#[derive(Clone)]
pub struct MemTransport {
    bus: Arc<MemBus>,
    /// Counted only for a participant whose traffic is reported (the world):
    /// an agent's deliveries are the fast layout's hot path.
    traffic: Option<Arc<TrafficCounter>>,
}

impl MemTransport {
    /// A handle on this bus (its traffic not counted: `traffic` says 0).
    pub fn new(bus: &Arc<MemBus>) -> MemTransport {
        MemTransport { bus: bus.clone(), traffic: None }
    }

    /// A handle that counts the messages it delivers and publishes.
    pub fn counted(bus: &Arc<MemBus>) -> MemTransport {
        MemTransport { bus: bus.clone(), traffic: Some(Arc::default()) }
    }
}

impl MemTransport {
    /// A subscription, its deliveries counted if this handle counts.
    fn subscribe_with(&self, pattern: Pattern, cb: PayloadCallback, run: Option<Arc<dyn RunReceiver>>) -> Subscription {
        let cb: PayloadCallback = match self.traffic.clone() {
            Some(t) => Box::new(move |k, p| {
                t.received();
                cb(k, p)
            }),
            None => cb,
        };
        let id = self.bus.next_id();
        let owner = run.as_ref().map_or(NO_RUN, |r| r.id());
        let warm = run.as_ref().and_then(|r| r.warm());
        // Only a robot's actions come in runs (`Subs::run_of`): any other
        // receiver of runs is let go of here, on the subscriber's thread, not
        // by the table on the driving one (a cold line of the subscriber's
        // per radio-cell subscription at 10 000 robots).
        let run = run.filter(|_| matches!(pattern, Pattern::Exact(Key::Act(_)))).map(|r| (r, self.traffic.clone()));
        self.bus.change(Change::Subscribe(id, pattern, cb, run, owner, warm));
        Subscription(Box::new(Unsub { bus: self.bus.clone(), id, route: Route::of(pattern) }))
    }
}

struct Unsub {
    bus: Arc<MemBus>,
    id: u64,
    route: Route,
}

impl Drop for Unsub {
    fn drop(&mut self) {
        self.bus.change(Change::Unsubscribe(self.id, self.route));
    }
}

struct Withdraw {
    bus: Arc<MemBus>,
    who: Presence,
}

impl Drop for Withdraw {
    fn drop(&mut self) {
        if self.bus.queue().tokens.remove(&self.who) {
            self.bus.push(Event::Presence(self.who, false));
        }
    }
}

impl Transport for MemTransport {
    fn publish(&self, key: Key, payload: Vec<u8>) {
        if let Some(t) = &self.traffic {
            t.sent(1);
        }
        self.bus.push(Event::Msg(key, Message::Bytes(payload)));
    }

    fn publish_all(&self, msgs: Vec<(Key, Message)>) {
        if let Some(t) = &self.traffic {
            t.sent(msgs.len() as u64);
        }
        self.bus.push(Event::Batch(msgs));
    }

    fn publisher(&self, key: Key) -> Result<Publisher, TransportError> {
        let bus = self.bus.clone();
        Ok(match self.traffic.clone() {
            Some(t) => Publisher::of_messages(move |msg| {
                t.sent(1);
                bus.push(Event::Msg(key, msg))
            }),
            None => Publisher::of_messages(move |msg| bus.push(Event::Msg(key, msg))),
        })
    }

    fn hands_over_messages(&self) -> bool {
        true
    }

    fn traffic(&self) -> Traffic {
        self.traffic.as_ref().map_or_else(Traffic::default, |t| t.get())
    }

    fn subscribe(&self, pattern: Pattern, cb: Callback) -> Result<Subscription, TransportError> {
        // A receiver of bytes gets a handed-over message encoded.
        self.subscribe_payload(pattern, Box::new(move |k, p: Payload<'_>| cb(k, &p.to_bytes())))
    }

    fn subscribe_payload(&self, pattern: Pattern, cb: PayloadCallback) -> Result<Subscription, TransportError> {
        Ok(self.subscribe_with(pattern, cb, None))
    }

    fn subscribe_run(
        &self,
        pattern: Pattern,
        cb: PayloadCallback,
        run: Arc<dyn RunReceiver>,
    ) -> Result<Subscription, TransportError> {
        Ok(self.subscribe_with(pattern, cb, Some(run)))
    }

    fn declare_presence(&self, who: Presence) -> Result<Token, TransportError> {
        let mut q = self.bus.queue();
        if !q.tokens.insert(who) {
            return Err(TransportError(format!("presence {who:?} declared twice")));
        }
        q.events.push_back(Event::Presence(who, true));
        drop(q);
        self.bus.drive();
        Ok(Token(Box::new(Withdraw { bus: self.bus.clone(), who })))
    }

    fn watch_presence(&self, cb: PresenceCallback) -> Result<Subscription, TransportError> {
        let id = self.bus.next_id();
        // History: tokens already declared are reported first, in a fixed order.
        let mut present: Vec<Presence> = self.bus.queue().tokens.iter().copied().collect();
        present.sort_by_key(|p| match p {
            Presence::World => -1i32,
            Presence::Robot(r) => r.0 as i32,
            Presence::Hub(h) => 65536 + h.0 as i32,
        });
        // Outside any lock: the callback may publish.
        for p in present {
            cb(p, true);
        }
        let mut subs = self.bus.subs.write().unwrap_or_else(|e| e.into_inner());
        subs.watchers.push((id, cb));
        Ok(Subscription(Box::new(Unsub { bus: self.bus.clone(), id, route: Route::Watch })))
    }

    fn watch_presence_of(&self, who: Presence, cb: PresenceCallback) -> Result<Subscription, TransportError> {
        let id = self.bus.next_id();
        let present = self.bus.queue().tokens.contains(&who);
        // Outside any lock: the callback may publish.
        if present {
            cb(who, true);
        }
        let mut subs = self.bus.subs.write().unwrap_or_else(|e| e.into_inner());
        subs.watch_one.entry(who).or_default().push((id, cb));
        Ok(Subscription(Box::new(Unsub { bus: self.bus.clone(), id, route: Route::WatchOne(who) })))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ikt_wire::keys::RadioKind;
    use std::sync::atomic::AtomicUsize;

    #[test]
    fn only_a_batch_big_enough_to_share_out_goes_the_parallel_way() {
        let batch = |n: u16| Event::Batch((0..n).map(|i| (Key::Sense(RobotId(i)), Message::Bytes(vec![1]))).collect());
        let taken = |pool: Pool, n: u16| MemBus::with_pool(pool).take_samples(batch(n), &mut VecDeque::new()).is_ok();
        let two = || Pool::new(2).unwrap();
        assert!(!taken(two(), 40), "40 samples: the one-thread way, no capture and merge");
        assert!(taken(two(), crate::parallel::MIN_BATCH as u16));
        assert!(taken(two().min_batch(2), 40));
        assert!(!taken(Pool::one(), crate::parallel::MIN_BATCH as u16));
    }

    #[test]
    fn delivers_in_order_to_matching_subscribers_only() {
        let bus = MemBus::new();
        let t = MemTransport::new(&bus);
        let got = Arc::new(Mutex::new(Vec::new()));
        let g2 = got.clone();
        let _s =
            t.subscribe(Pattern::AllRadio, Box::new(move |k, p| g2.lock().unwrap().push((k, p.to_vec())))).unwrap();
        let n = Arc::new(AtomicUsize::new(0));
        let n2 = n.clone();
        let s2 = t.subscribe(
            Pattern::Exact(Key::Sense(RobotId(1))),
            Box::new(move |_, _| {
                n2.fetch_add(1, Ordering::SeqCst);
            }),
        );
        let q = Key::Radio { kind: RadioKind::Query, cell: Cell { x: 0, y: 1 }, sender: RobotId(2) };
        let r = Key::Radio { kind: RadioKind::Response, cell: Cell { x: 5, y: 1 }, sender: RobotId(4) };
        t.publish(q, vec![1]);
        t.publish(Key::Sense(RobotId(1)), vec![2]);
        t.publish(Key::Sense(RobotId(3)), vec![3]);
        t.publish(r, vec![4]);
        // Delivered as published: nobody was delivering.
        assert_eq!(*got.lock().unwrap(), vec![(q, vec![1]), (r, vec![4])]);
        assert_eq!(n.load(Ordering::SeqCst), 1);
        drop(s2);
        t.publish(Key::Sense(RobotId(1)), vec![2]);
        assert_eq!(n.load(Ordering::SeqCst), 1, "dropped subscription hears nothing");
    }

    /// A declared publisher hands a message over as it is; a subscriber of
    /// bytes gets what its encoding would be, and a one-off put is bytes.
    #[test]
    fn a_message_is_handed_over_unencoded_and_encoded_for_a_receiver_of_bytes() {
        use ikt_wire::codec::encode;
        use ikt_wire::msg::{Action, RobotState};
        let bus = MemBus::new();
        let t = MemTransport::new(&bus);
        assert!(t.hands_over_messages());
        let key = Key::Act(RobotId(4));
        let typed = Arc::new(Mutex::new(Vec::new()));
        let bytes = Arc::new(Mutex::new(Vec::new()));
        let (t2, b2) = (typed.clone(), bytes.clone());
        let _a = t
            .subscribe_payload(
                Pattern::Exact(key),
                Box::new(move |_, p| {
                    t2.lock().unwrap().push(matches!(p, Payload::Action(_)));
                    assert_eq!(p.action().unwrap(), Action::idle(3, RobotState::Waiting));
                }),
            )
            .unwrap();
        let _b = t.subscribe(Pattern::Exact(key), Box::new(move |_, p| b2.lock().unwrap().push(p.to_vec()))).unwrap();
        let a = Action::idle(3, RobotState::Waiting);
        t.publisher(key).unwrap().put(Message::Action(Box::new(a.clone())));
        t.publish(key, encode(&a));
        assert_eq!(*typed.lock().unwrap(), [true, false], "handed over, then bytes");
        assert_eq!(*bytes.lock().unwrap(), [encode(&a), encode(&a)]);
    }

    /// Published together from inside a callback (as the world publishes a
    /// tick's samples), a batch is delivered exactly as the same messages
    /// published one after the other: each in turn, a subscription made by
    /// one item's callback hearing the next, what callbacks publish behind
    /// them all. On one thread and on a pool.
    #[test]
    fn a_batch_is_delivered_as_its_messages_one_by_one() {
        fn run(batch: bool, pool: Pool, late_listener: bool) -> Vec<String> {
            let bus = MemBus::with_pool(pool);
            let t = Arc::new(MemTransport::new(&bus));
            let log = Arc::new(Mutex::new(Vec::new()));
            let mut keep = Vec::new();
            for r in 0..3u16 {
                let (l, t2) = (log.clone(), t.clone());
                let late = Arc::new(Mutex::new(None));
                keep.push(
                    t.subscribe(
                        Pattern::Exact(Key::Sense(RobotId(r))),
                        Box::new(move |_, p| {
                            l.lock().unwrap().push(format!("sense {r}: {}", p[0]));
                            t2.publish(Key::Act(RobotId(r)), vec![p[0]]);
                            if r == 0 && late_listener {
                                // Robot 0 starts listening to robot 2's samples too.
                                let l3 = l.clone();
                                let s = t2.subscribe(
                                    Pattern::Exact(Key::Sense(RobotId(2))),
                                    Box::new(move |_, p| l3.lock().unwrap().push(format!("late: {}", p[0]))),
                                );
                                *late.lock().unwrap() = Some(s);
                            }
                        }),
                    )
                    .unwrap(),
                );
            }
            let l = log.clone();
            for r in 0..3u16 {
                let l = l.clone();
                keep.push(
                    t.subscribe(
                        Pattern::Exact(Key::Act(RobotId(r))),
                        Box::new(move |_, p| l.lock().unwrap().push(format!("act {r}: {}", p[0]))),
                    )
                    .unwrap(),
                );
            }
            let t3 = t.clone();
            keep.push(
                t.subscribe(
                    Pattern::Exact(Key::Telemetry),
                    Box::new(move |_, _| {
                        let msgs: Vec<(Key, Message)> =
                            (0..3u16).map(|r| (Key::Sense(RobotId(r)), Message::Bytes(vec![10 + r as u8]))).collect();
                        if batch {
                            t3.publish_all(msgs);
                        } else {
                            msgs.into_iter().for_each(|(k, m)| t3.publish(k, m.into_bytes()));
                        }
                    }),
                )
                .unwrap(),
            );
            t.publish(Key::Telemetry, vec![]);
            let got = log.lock().unwrap().clone();
            got
        }
        let one_by_one = run(false, Pool::one(), true);
        assert_eq!(one_by_one.len(), 7, "{one_by_one:?}");
        assert!(one_by_one.contains(&"late: 12".to_string()), "{one_by_one:?}");
        assert_eq!(run(true, Pool::one(), true), one_by_one);
        // On threads, samples are delivered side by side: as the module says,
        // their subscriptions must not change in their own callbacks.
        // Their callbacks run at once, so they log in any order; what they
        // publish is queued in the samples' order.
        let pool = Pool::new(2).unwrap().min_batch(2);
        let (mut threaded, mut one) = (run(true, pool, false), run(false, Pool::one(), false));
        threaded[..3].sort();
        one[..3].sort();
        assert_eq!(threaded, one);
    }

    /// A tick's actions reach a receiver of runs (the world's intake) in
    /// the samples' order, whether the samples were delivered on one thread
    /// or on a pool; what a run does not take is handed over again, in order.
    #[test]
    fn a_ticks_actions_reach_a_receiver_of_runs_in_order_on_any_pool() {
        struct Intake {
            log: Mutex<Vec<Vec<u16>>>,
            /// At most this many a call (as a role that must stop early).
            most: usize,
        }
        impl RunReceiver for Intake {
            fn id(&self) -> usize {
                7
            }
            fn take_run(&self, run: &mut [(Key, Message)]) -> usize {
                let n = run.len().min(self.most);
                let ids = run[..n].iter().map(|(k, _)| if let Key::Act(r) = k { r.0 } else { u16::MAX }).collect();
                self.log.lock().unwrap().push(ids);
                n
            }
        }
        fn run(pool: Pool, most: usize) -> (Vec<u16>, usize) {
            let bus = MemBus::with_pool(pool);
            let t = Arc::new(MemTransport::new(&bus));
            let intake = Arc::new(Intake { log: Mutex::new(Vec::new()), most });
            let mut keep = Vec::new();
            for r in 0..6u16 {
                let t2 = t.clone();
                let sense = Pattern::Exact(Key::Sense(RobotId(r)));
                let act = Box::new(move |_: Key, _: &[u8]| t2.publish(Key::Act(RobotId(r)), vec![r as u8]));
                keep.push(t.subscribe(sense, act).unwrap());
                let cb: PayloadCallback = Box::new(|_, _| panic!("a receiver of runs takes its actions as a run"));
                keep.push(t.subscribe_run(Pattern::Exact(Key::Act(RobotId(r))), cb, intake.clone()).unwrap());
            }
            t.publish_all((0..6u16).map(|r| (Key::Sense(RobotId(r)), Message::Bytes(vec![1]))).collect());
            let calls = intake.log.lock().unwrap().clone();
            (calls.iter().flatten().copied().collect(), calls.len())
        }
        let order: Vec<u16> = (0..6).collect();
        assert_eq!(run(Pool::one(), usize::MAX), (order.clone(), 1), "one run on one thread");
        let pool = || Pool::new(2).unwrap().min_batch(2);
        assert_eq!(run(pool(), usize::MAX), (order.clone(), 1), "one run from the parallel delivery");
        assert_eq!(run(pool(), 4), (order.clone(), 2), "the rest handed over after");
        assert_eq!(run(Pool::one(), 4), (order, 2));
    }

    #[test]
    fn a_callbacks_publish_is_delivered_after_it_returns_in_order() {
        let bus = MemBus::new();
        let t = Arc::new(MemTransport::new(&bus));
        let log = Arc::new(Mutex::new(Vec::new()));
        let (l1, t1) = (log.clone(), t.clone());
        let _a = t
            .subscribe(
                Pattern::Exact(Key::Sense(RobotId(0))),
                Box::new(move |_, p| {
                    l1.lock().unwrap().push(format!("sense {}", p[0]));
                    t1.publish(Key::Act(RobotId(0)), vec![p[0]]);
                    l1.lock().unwrap().push(format!("sense {} returns", p[0]));
                }),
            )
            .unwrap();
        let l2 = log.clone();
        let _b = t
            .subscribe(
                Pattern::Exact(Key::Act(RobotId(0))),
                Box::new(move |_, p| l2.lock().unwrap().push(format!("act {}", p[0]))),
            )
            .unwrap();
        t.publish(Key::Sense(RobotId(0)), vec![1]);
        assert_eq!(*log.lock().unwrap(), ["sense 1", "sense 1 returns", "act 1"]);
        // From another thread: delivered there (nobody else is delivering).
        let t2 = t.clone();
        std::thread::spawn(move || t2.publish(Key::Sense(RobotId(0)), vec![2])).join().unwrap();
        assert_eq!(log.lock().unwrap().len(), 6);
    }

    #[test]
    fn radio_goes_to_the_cell_subscribers_and_moves_with_them() {
        let bus = MemBus::new();
        let t = MemTransport::new(&bus);
        let n = Arc::new(AtomicUsize::new(0));
        let sub = |c: Cell| {
            let n = n.clone();
            t.subscribe(
                Pattern::RadioCell(c),
                Box::new(move |_, _| {
                    n.fetch_add(1, Ordering::SeqCst);
                }),
            )
            .unwrap()
        };
        let (a, b) = (Cell { x: 1, y: 1 }, Cell { x: 2, y: 1 });
        let key = |c: Cell| Key::Radio { kind: RadioKind::Query, cell: c, sender: RobotId(0) };
        let sa = sub(a);
        t.publish(key(a), vec![]);
        t.publish(key(b), vec![]);
        assert_eq!(n.load(Ordering::SeqCst), 1, "only the subscribed cell");
        let _sb = sub(b);
        drop(sa);
        t.publish(key(a), vec![]);
        t.publish(key(b), vec![]);
        assert_eq!(n.load(Ordering::SeqCst), 2, "moved from a to b");
        assert_eq!(bus.subs.read().unwrap().cells.len(), 1, "the dropped subscription's cell is gone from the table");
        assert_eq!(Arc::strong_count(&n), 2, "and its callback is dropped (one thread: at once)");
    }

    /// A sample's receiver that says where its state lies is prefetched
    /// while the robot before it steps: the table keeps where, counts it,
    /// and forgets it with the last subscription; delivery is as before.
    #[test]
    fn sense_receivers_state_is_kept_for_prefetching_and_forgotten_when_unsubscribed() {
        struct Stateful(Box<[u8; 2048]>);
        impl RunReceiver for Stateful {
            fn id(&self) -> usize {
                self.0.as_ptr() as usize
            }
            fn take_run(&self, _: &mut [(Key, Message)]) -> usize {
                0
            }
            fn warm(&self) -> Option<Warm> {
                Some(Warm::of(&*self.0))
            }
        }
        let bus = MemBus::new();
        let t = MemTransport::new(&bus);
        let heard = Arc::new(AtomicUsize::new(0));
        let subs: Vec<_> = (0..3u16)
            .map(|r| {
                let h = heard.clone();
                let cb: PayloadCallback = Box::new(move |_, _| {
                    h.fetch_add(1, Ordering::SeqCst);
                });
                t.subscribe_run(Pattern::Exact(Key::Sense(RobotId(r))), cb, Arc::new(Stateful(Box::new([0; 2048]))))
                    .unwrap()
            })
            .collect();
        for r in 0..3 {
            t.publish(Key::Sense(RobotId(r)), vec![1]);
        }
        assert_eq!(heard.load(Ordering::SeqCst), 3);
        {
            let table = bus.read();
            assert_eq!(table.sense_warm.iter().flatten().count(), 3);
            assert_eq!(table.warm_bytes, 3 * 2048);
            assert!(!table.warm_on, "three robots fit in any cache");
        }
        drop(subs);
        t.publish(Key::Sense(RobotId(1)), vec![1]); // the unsubscriptions take effect
        let table = bus.read();
        assert_eq!((table.sense_warm.iter().flatten().count(), table.warm_bytes), (0, 0));
    }

    /// A run of radio is one event, on one thread and on a pool alike: each
    /// owner hears its messages in the order published (through either of
    /// its subscriptions), what the callbacks publish is queued in the order
    /// one by one gives, and a subscription made inside the run hears the
    /// messages after the run only.
    #[test]
    fn a_run_of_radio_is_delivered_by_owner_in_order_on_any_pool() {
        struct Owner(usize);
        impl RunReceiver for Owner {
            fn id(&self) -> usize {
                self.0
            }
            fn take_run(&self, _: &mut [(Key, Message)]) -> usize {
                0
            }
        }
        type Log = Arc<Mutex<Vec<Vec<u8>>>>;
        /// What each owner heard, the replies in order, what the late listener heard.
        type Heard = (Vec<Vec<u8>>, Vec<Vec<u8>>, Vec<Vec<u8>>);
        fn run(pool: Pool) -> Heard {
            let bus = MemBus::with_pool(pool);
            let t = Arc::new(MemTransport::new(&bus));
            fn cell(x: u32) -> Cell {
                Cell { x, y: 0 }
            }
            fn key(m: u8) -> Key {
                Key::Radio { kind: RadioKind::Query, cell: cell(m as u32 % 5), sender: RobotId(0) }
            }
            let (replies, late): (Log, Log) = Default::default();
            let heard: Vec<Log> = (0..40).map(|_| Log::default()).collect();
            let mut keep = Vec::new();
            for (o, h) in heard.iter().enumerate() {
                for c in [o % 5, (o + 1) % 5] {
                    let (h, t2) = (h.clone(), t.clone());
                    let cb: PayloadCallback = Box::new(move |_, p| {
                        let m = p.to_bytes()[0];
                        h.lock().unwrap().push(vec![m]);
                        if m as usize % 3 == o % 3 {
                            t2.publish(Key::Act(RobotId(0)), vec![o as u8, m]);
                        }
                    });
                    keep.push(
                        t.subscribe_run(Pattern::RadioCell(cell(c as u32)), cb, Arc::new(Owner(100 + o))).unwrap(),
                    );
                }
            }
            let r = replies.clone();
            keep.push(
                t.subscribe(
                    Pattern::Exact(Key::Act(RobotId(0))),
                    Box::new(move |_, p| r.lock().unwrap().push(p.to_vec())),
                )
                .unwrap(),
            );
            // Of no owner: on its sixth message it starts another listener.
            let (t2, l, n) = (t.clone(), late.clone(), Arc::new(AtomicUsize::new(0)));
            let later = Arc::new(Mutex::new(Vec::new()));
            let later2 = later.clone();
            keep.push(
                t.subscribe(
                    Pattern::AllRadio,
                    Box::new(move |_, _| {
                        if n.fetch_add(1, Ordering::SeqCst) == 5 {
                            let l = l.clone();
                            let s = t2
                                .subscribe(Pattern::AllRadio, Box::new(move |_, p| l.lock().unwrap().push(p.to_vec())));
                            later2.lock().unwrap().push(s.unwrap());
                        }
                    }),
                )
                .unwrap(),
            );
            // The run: published together from inside one callback.
            let t3 = t.clone();
            keep.push(
                t.subscribe(
                    Pattern::Exact(Key::Telemetry),
                    Box::new(move |_, _| (0..30u8).for_each(|m| t3.publish(key(m), vec![m]))),
                )
                .unwrap(),
            );
            t.publish(Key::Telemetry, vec![]);
            t.publish(key(30), vec![30]);
            let heard = heard.iter().map(|h| h.lock().unwrap().concat()).collect();
            let (replies, late) = (replies.lock().unwrap().clone(), late.lock().unwrap().clone());
            drop(later);
            (heard, replies, late)
        }
        let one = run(Pool::one());
        for (o, h) in one.0.iter().enumerate() {
            let mine: Vec<u8> = (0..31u8).filter(|m| [o % 5, (o + 1) % 5].contains(&(*m as usize % 5))).collect();
            assert_eq!(h, &mine, "owner {o} hears its cells' messages in order");
        }
        assert!(one.1.len() > 100, "{} replies", one.1.len());
        assert_eq!(one.2, vec![vec![30]], "the listener made inside the run hears what comes after it");
        for threads in [2, 7] {
            assert_eq!(run(Pool::new(threads).unwrap()), one, "{threads} threads");
        }
    }

    /// With threads, a removed callback waits for the next parallel delivery
    /// and is dropped there; a run that never shares its deliveries out
    /// keeps at most `MAX_REMOVED` of them waiting.
    #[test]
    fn a_removed_callback_is_dropped_beside_the_next_parallel_delivery_and_no_more_wait() {
        let bus = MemBus::with_pool(Pool::new(2).unwrap().min_batch(2));
        let t = MemTransport::new(&bus);
        let n = Arc::new(());
        let sub = |c: Cell| {
            let n = n.clone();
            t.subscribe(
                Pattern::RadioCell(c),
                Box::new(move |_, _| {
                    let _ = &n;
                }),
            )
            .unwrap()
        };
        let key = |c: Cell| Key::Radio { kind: RadioKind::Query, cell: c, sender: RobotId(0) };
        let a = Cell { x: 1, y: 1 };
        drop(sub(a));
        t.publish(key(a), vec![]);
        assert_eq!(Arc::strong_count(&n), 2, "out of the table, not yet dropped");
        let samples = (0..2).map(|i| (Key::Sense(RobotId(i)), Message::Bytes(vec![1]))).collect();
        t.publish_all(samples);
        assert_eq!(Arc::strong_count(&n), 1, "dropped beside the samples' delivery");
        for _ in 0..MAX_REMOVED + 10 {
            drop(sub(a));
        }
        t.publish(key(a), vec![]);
        assert_eq!(Arc::strong_count(&n), 1 + MAX_REMOVED, "the rest dropped in place");
    }

    #[test]
    fn presence_history_and_withdrawal() {
        let bus = MemBus::new();
        let t = MemTransport::new(&bus);
        let tok = t.declare_presence(Presence::Robot(RobotId(3))).unwrap();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s2 = seen.clone();
        let _w = t.watch_presence(Box::new(move |p, a| s2.lock().unwrap().push((p, a)))).unwrap();
        drop(tok);
        assert_eq!(
            *seen.lock().unwrap(),
            vec![(Presence::Robot(RobotId(3)), true), (Presence::Robot(RobotId(3)), false)]
        );
    }

    /// A watcher of one token hears that token only, history first, and
    /// nothing once its subscription is dropped.
    #[test]
    fn watching_one_token_hears_that_token_only() {
        let bus = MemBus::new();
        let t = MemTransport::new(&bus);
        let world = t.declare_presence(Presence::World).unwrap();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s2 = seen.clone();
        let w = t.watch_presence_of(Presence::World, Box::new(move |p, a| s2.lock().unwrap().push((p, a)))).unwrap();
        let robot = t.declare_presence(Presence::Robot(RobotId(1))).unwrap();
        drop(robot);
        drop(world);
        assert_eq!(*seen.lock().unwrap(), vec![(Presence::World, true), (Presence::World, false)]);
        drop(w);
        let _again = t.declare_presence(Presence::World).unwrap();
        assert_eq!(seen.lock().unwrap().len(), 2, "a dropped watcher hears nothing");
    }
}
