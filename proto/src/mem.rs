//! An in-memory `Transport` for fast sweeps: one bus, one thread, a FIFO queue.
//!
//! `publish` only enqueues; `MemBus::pump` delivers until the queue is empty.
//! Delivery order is the publication order, so a run is a pure function of
//! its inputs, like a zenoh run in which no robot died.

use crate::cells::Cell;
use crate::keys::{Key, Pattern, Presence};
use crate::transport::{Callback, PresenceCallback, Subscription, Token, Transport, TransportError};
use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::{Arc, Mutex};

enum Event {
    Msg(Key, Vec<u8>),
    Presence(Presence, bool),
}

type Cb = Arc<Callback>;
type PCb = Arc<PresenceCallback>;

/// Where a subscription sits, so that dropping it touches one bucket only
/// (agents move their radio subscriptions as they move).
#[derive(Clone, Copy)]
enum Route {
    Sense(usize),
    Act(usize),
    Exact(Key),
    AllRadio,
    Cell(Cell),
    Watcher,
}

#[derive(Default)]
struct Inner {
    queue: VecDeque<Event>,
    next_id: u64,
    routes: HashMap<u64, Route>,
    exact: HashMap<Key, Vec<(u64, Cb)>>,
    /// Sense and act subscriptions by robot id: the bulk of the traffic, without hashing.
    sense: Vec<Vec<(u64, Cb)>>,
    act: Vec<Vec<(u64, Cb)>>,
    all_radio: Vec<(u64, Cb)>,
    cells: HashMap<Cell, Vec<(u64, Cb)>>,
    watchers: Vec<(u64, PCb)>,
    tokens: HashSet<Presence>,
}

/// The shared bus. Clone the `Arc` to hand one to every participant.
#[derive(Default)]
pub struct MemBus {
    inner: Mutex<Inner>,
}

impl MemBus {
    pub fn new() -> Arc<MemBus> {
        Arc::new(MemBus::default())
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Deliver queued events until none is left; returns how many were delivered.
    pub fn pump(&self) -> usize {
        let mut n = 0;
        let mut targets: Vec<Cb> = Vec::new();
        loop {
            let ev = {
                let mut g = self.lock();
                match g.queue.pop_front() {
                    Some(Event::Msg(k, p)) => {
                        targets.clear();
                        match k {
                            Key::Radio { cell, .. } => {
                                targets.extend(g.all_radio.iter().map(|x| x.1.clone()));
                                if let Some(v) = g.cells.get(&cell) {
                                    targets.extend(v.iter().map(|x| x.1.clone()));
                                }
                            }
                            Key::Sense(r) => {
                                if let Some(v) = g.sense.get(r.0 as usize) {
                                    targets.extend(v.iter().map(|x| x.1.clone()));
                                }
                            }
                            Key::Act(r) => {
                                if let Some(v) = g.act.get(r.0 as usize) {
                                    targets.extend(v.iter().map(|x| x.1.clone()));
                                }
                            }
                            _ => {
                                if let Some(v) = g.exact.get(&k) {
                                    targets.extend(v.iter().map(|x| x.1.clone()));
                                }
                            }
                        }
                        Some(Ok((k, p)))
                    }
                    Some(Event::Presence(who, alive)) => {
                        let w: Vec<PCb> = g.watchers.iter().map(|x| x.1.clone()).collect();
                        Some(Err((who, alive, w)))
                    }
                    None => None,
                }
            };
            match ev {
                None => return n,
                Some(Ok((k, p))) => {
                    for cb in &targets {
                        cb(k, &p);
                    }
                }
                Some(Err((who, alive, watchers))) => {
                    for cb in watchers {
                        cb(who, alive);
                    }
                }
            }
            n += 1;
        }
    }

    fn remove(&self, id: u64) {
        let mut g = self.lock();
        let Some(route) = g.routes.remove(&id) else { return };
        let drop_id = |v: &mut Vec<(u64, Cb)>| v.retain(|x| x.0 != id);
        match route {
            Route::Sense(r) => g.sense.get_mut(r).into_iter().for_each(drop_id),
            Route::Act(r) => g.act.get_mut(r).into_iter().for_each(drop_id),
            Route::Exact(k) => g.exact.get_mut(&k).into_iter().for_each(drop_id),
            Route::AllRadio => drop_id(&mut g.all_radio),
            Route::Cell(c) => {
                if let Some(v) = g.cells.get_mut(&c) {
                    drop_id(v);
                    if v.is_empty() {
                        g.cells.remove(&c);
                    }
                }
            }
            Route::Watcher => g.watchers.retain(|x| x.0 != id),
        }
    }
}

/// One participant's handle on the bus.
#[derive(Clone)]
pub struct MemTransport {
    bus: Arc<MemBus>,
}

impl MemTransport {
    pub fn new(bus: &Arc<MemBus>) -> MemTransport {
        MemTransport { bus: bus.clone() }
    }
}

struct Unsub {
    bus: Arc<MemBus>,
    id: u64,
}

impl Drop for Unsub {
    fn drop(&mut self) {
        self.bus.remove(self.id);
    }
}

struct Withdraw {
    bus: Arc<MemBus>,
    who: Presence,
}

impl Drop for Withdraw {
    fn drop(&mut self) {
        let mut g = self.bus.lock();
        if g.tokens.remove(&self.who) {
            g.queue.push_back(Event::Presence(self.who, false));
        }
    }
}

impl Transport for MemTransport {
    fn publish(&self, key: Key, payload: Vec<u8>) {
        self.bus.lock().queue.push_back(Event::Msg(key, payload));
    }

    fn subscribe(&self, pattern: Pattern, cb: Callback) -> Result<Subscription, TransportError> {
        let mut g = self.bus.lock();
        g.next_id += 1;
        let id = g.next_id;
        let cb = Arc::new(cb);
        let slot = |v: &mut Vec<Vec<(u64, Cb)>>, r: usize| {
            if v.len() <= r {
                v.resize_with(r + 1, Vec::new);
            }
            r
        };
        let route = match pattern {
            Pattern::Exact(Key::Sense(r)) => {
                let i = slot(&mut g.sense, r.0 as usize);
                g.sense[i].push((id, cb));
                Route::Sense(i)
            }
            Pattern::Exact(Key::Act(r)) => {
                let i = slot(&mut g.act, r.0 as usize);
                g.act[i].push((id, cb));
                Route::Act(i)
            }
            Pattern::Exact(k @ Key::Radio { cell, .. }) => {
                // An exact radio key: kept with its cell, filtered on delivery.
                let cb: Cb = Arc::new(Box::new(move |key: Key, p: &[u8]| {
                    if key == k {
                        cb(key, p)
                    }
                }));
                g.cells.entry(cell).or_default().push((id, cb));
                Route::Cell(cell)
            }
            Pattern::Exact(k) => {
                g.exact.entry(k).or_default().push((id, cb));
                Route::Exact(k)
            }
            Pattern::AllRadio => {
                g.all_radio.push((id, cb));
                Route::AllRadio
            }
            Pattern::RadioCell(c) => {
                g.cells.entry(c).or_default().push((id, cb));
                Route::Cell(c)
            }
        };
        g.routes.insert(id, route);
        Ok(Subscription(Box::new(Unsub { bus: self.bus.clone(), id })))
    }

    fn declare_presence(&self, who: Presence) -> Result<Token, TransportError> {
        let mut g = self.bus.lock();
        if !g.tokens.insert(who) {
            return Err(TransportError(format!("presence {who:?} declared twice")));
        }
        g.queue.push_back(Event::Presence(who, true));
        Ok(Token(Box::new(Withdraw { bus: self.bus.clone(), who })))
    }

    fn watch_presence(&self, cb: PresenceCallback) -> Result<Subscription, TransportError> {
        let mut g = self.bus.lock();
        g.next_id += 1;
        let id = g.next_id;
        // History: tokens already declared are reported first, in a fixed order.
        let mut present: Vec<Presence> = g.tokens.iter().copied().collect();
        present.sort_by_key(|p| match p {
            Presence::World => -1i32,
            Presence::Robot(r) => r.0 as i32,
        });
        let cb: PCb = Arc::new(cb);
        g.watchers.push((id, cb.clone()));
        g.routes.insert(id, Route::Watcher);
        drop(g);
        // Outside the lock: the callback may publish.
        for p in present {
            cb(p, true);
        }
        Ok(Subscription(Box::new(Unsub { bus: self.bus.clone(), id })))
    }

    fn foreign_messages(&self) -> u64 {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::keys::RadioKind;
    use crate::types::RobotId;
    use std::sync::atomic::{AtomicUsize, Ordering};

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
        assert_eq!(bus.pump(), 4);
        assert_eq!(*got.lock().unwrap(), vec![(q, vec![1]), (r, vec![4])]);
        assert_eq!(n.load(Ordering::SeqCst), 1);
        drop(s2);
        t.publish(Key::Sense(RobotId(1)), vec![2]);
        bus.pump();
        assert_eq!(n.load(Ordering::SeqCst), 1, "dropped subscription hears nothing");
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
        bus.pump();
        assert_eq!(n.load(Ordering::SeqCst), 1, "only the subscribed cell");
        let _sb = sub(b);
        drop(sa);
        t.publish(key(a), vec![]);
        t.publish(key(b), vec![]);
        bus.pump();
        assert_eq!(n.load(Ordering::SeqCst), 2, "moved from a to b");
        assert_eq!(bus.lock().routes.len(), 1, "the dropped subscription is gone from the index");
    }

    #[test]
    fn presence_history_and_withdrawal() {
        let bus = MemBus::new();
        let t = MemTransport::new(&bus);
        let tok = t.declare_presence(Presence::Robot(RobotId(3))).unwrap();
        bus.pump();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s2 = seen.clone();
        let _w = t.watch_presence(Box::new(move |p, a| s2.lock().unwrap().push((p, a)))).unwrap();
        drop(tok);
        bus.pump();
        assert_eq!(
            *seen.lock().unwrap(),
            vec![(Presence::Robot(RobotId(3)), true), (Presence::Robot(RobotId(3)), false)]
        );
    }
}
