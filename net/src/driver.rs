//! One driver for every role that runs over a transport: the world and each
//! robot. A role is a state machine behind one lock; subscriptions, presence
//! changes and a timer feed it events; what it asks for (publish, listen,
//! stop listening, flush, leave) is carried out in order after the lock is
//! released, because zenoh and the in-memory bus may deliver from inside
//! `put` to this same role. The host hub's relay sits between two transports
//! and keeps its own shell (`relay.rs`).

use crate::payload::{Message, Payload};
use crate::transport::{Outlet, RunReceiver, Subscription, Token, Transport, TransportError};
use crate::warm::Warm;
use ikt_wire::keys::{Key, Pattern, Presence};
use rustc_hash::FxHashMap as HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, Weak};
use std::time::{Duration, Instant};

/// What a role asks its driver to do after an event.
#[derive(Debug, PartialEq)]
pub enum Effect {
    /// Publish on a key (declared publishers for the keys given at start).
    Publish(Key, Message),
    /// Publish each, in order (a tick's samples: one entry of the in-memory
    /// bus's queue instead of one per robot).
    PublishAll(Vec<(Key, Message)>),
    /// Subscribe; the messages come back to `on_message`.
    Listen(Pattern),
    /// Undeclare a subscription made with `Listen` or at start.
    Unlisten(Pattern),
    /// A transport that batches (a hub link) sends what it holds now.
    Flush,
    /// Withdraw this role's presence (a robot leaving the run).
    Leave,
}

/// A state machine the driver runs. Every method is called under the role's
/// lock, one event at a time; `out` is carried out after it returns.
pub trait Role: Send + 'static {
    /// A message on a key it listens to.
    fn on_message(&mut self, key: Key, payload: Payload<'_>, transport: &dyn Transport, out: &mut Vec<Effect>);
    /// A message on a key it listens to, given whole (a run of them from the
    /// in-memory bus): the same as `on_message` unless the role keeps what
    /// it is given (the world keeps each action it takes, without a copy).
    fn on_owned(&mut self, key: Key, msg: Message, transport: &dyn Transport, out: &mut Vec<Effect>) {
        self.on_message(key, msg.payload(), transport, out)
    }
    /// A run of messages (the in-memory bus's, for a role that subscribed
    /// with runs): taken in order under one lock, returning how many were
    /// taken (at least one of a run that is not empty). By default one by
    /// one through `on_owned`, stopping after a message whose effects must
    /// happen before the next one is taken ([`must_apply_now`]) or after
    /// which the role is done; the rest come again, one by one.
    fn on_run(&mut self, run: &mut [(Key, Message)], transport: &dyn Transport, out: &mut Vec<Effect>) -> usize {
        take_in_order(self, run.iter_mut(), out, |r, (k, m), out| r.on_owned(*k, std::mem::take(m), transport, out))
    }
    /// A presence it watches appeared or went.
    fn on_presence(&mut self, who: Presence, alive: bool, out: &mut Vec<Effect>);
    /// The timer, every `Spec::timer` while `timer_wanted`.
    fn on_timer(&mut self, now: Instant, transport: &dyn Transport, out: &mut Vec<Effect>);
    /// Whether the timer has something to time; while it has not, the timer
    /// thread sleeps until an event says otherwise (no wake-ups for nothing).
    fn timer_wanted(&self) -> bool {
        true
    }
    /// The role is over: `Driver::wait` returns.
    fn done(&self) -> bool;
}

/// Whether these effects must be carried out before the role takes its
/// next message of a run: a subscription to change, or its presence to go
/// (`Transport::subscribe_run`).
#[inline]
pub fn must_apply_now(out: &[Effect]) -> bool {
    out.iter().any(|e| matches!(e, Effect::Listen(_) | Effect::Unlisten(_) | Effect::Leave))
}

/// A run's messages taken in order by `step`, stopping as `Role::on_run`
/// says (after one whose effects must happen now, or once the role is done);
/// how many were taken.
pub fn take_in_order<R: Role + ?Sized, I>(
    role: &mut R,
    run: impl IntoIterator<Item = I>,
    out: &mut Vec<Effect>,
    mut step: impl FnMut(&mut R, I, &mut Vec<Effect>),
) -> usize {
    let mut n = 0;
    for item in run {
        step(role, item, out);
        n += 1;
        if must_apply_now(out) || role.done() {
            break;
        }
    }
    n
}

/// Whose presence a role watches.
#[derive(Clone, Copy, Debug)]
pub enum Watch {
    /// Nobody's.
    Nobody,
    /// Everyone's (the world).
    All,
    /// One (a robot watches the world's).
    Of(Presence),
}

/// What a driver declares at start, in this order: publishers, subscriptions,
/// the presence watch, then its own presence (so that whoever sees the
/// presence also sees the subscriptions, declared earlier on the same link).
pub struct Spec {
    /// Keys published often (declared publishers).
    pub publishers: Vec<Key>,
    /// Subscriptions from the start.
    pub listen: Vec<Pattern>,
    /// Whose presence is watched.
    pub watch: Watch,
    /// This role's presence, if it declares one.
    pub presence: Option<Presence>,
    /// The timer's period, if it has a timer.
    pub timer: Option<Duration>,
}

// Laid out in the order an event reads it (`repr(C)`): the flags and the
// outlet, then the role (its lock's word beside the start of the role's own
// state); the rest is read when a subscription or the timer changes. With
// 10 000 robots every line an event touches is a cache miss.
#[repr(C)]
struct Shared<R> {
    /// Whether a timer thread exists (no lock taken per event without one).
    timed: bool,
    /// `armed`'s value, read without its lock: written only with `armed`
    /// and under the role's lock, so an event (which holds the role's lock)
    /// reads it exactly. The world's timer is wanted all run long: taking
    /// `armed`'s lock on every event was a second lock per action.
    armed_now: AtomicBool,
    stop: AtomicBool,
    outlet: Outlet,
    role: Mutex<R>,
    done: Condvar,
    subs: Mutex<HashMap<Pattern, Subscription>>,
    token: Mutex<Option<Token>>,
    /// The timer has something to time (`Role::timer_wanted`); it sleeps on
    /// `wake` otherwise.
    armed: Mutex<bool>,
    wake: Condvar,
}

thread_local! {
    /// An empty list of effects with room, for this thread's next event.
    static SPARE: std::cell::RefCell<Vec<Effect>> = const { std::cell::RefCell::new(Vec::new()) };
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The role as a [`RunReceiver`]: a run of messages under one lock.
struct RunOf<R>(Arc<Shared<R>>);

impl<R: Role> RunReceiver for RunOf<R> {
    fn id(&self) -> usize {
        Arc::as_ptr(&self.0) as usize
    }

    fn take_run(&self, run: &mut [(Key, Message)]) -> usize {
        self.0.event(|r, t, out| r.on_run(run, t, out))
    }

    fn warm(&self) -> Option<Warm> {
        // The driver with its role inline: the lock, the role's state, the outlet.
        Some(Warm::of(&*self.0))
    }
}

impl<R: Role> Shared<R> {
    /// One event: `f` under the role's lock, then its effects outside it.
    fn event<T>(self: &Arc<Self>, f: impl FnOnce(&mut R, &dyn Transport, &mut Vec<Effect>) -> T) -> T {
        // The effects' list is kept between events, one per thread: a fresh
        // one was an allocation (and its growth) per event, 1.5% of a
        // fast-layout tick; one per driver was a cold cache line per event
        // with 10 000 robots on one thread.
        let mut out = SPARE.with(|s| std::mem::take(&mut *s.borrow_mut()));
        let mut r = lock(&self.role);
        let v = f(&mut r, &**self.outlet.transport(), &mut out);
        let (done, wanted) = (r.done(), self.timed && r.timer_wanted());
        if wanted && !self.armed_now.load(Ordering::Relaxed) {
            // Set under the role's lock, the one the timer reads it under.
            let mut a = lock(&self.armed);
            if !*a {
                *a = true;
                self.wake.notify_one();
            }
            self.armed_now.store(true, Ordering::Relaxed);
        }
        drop(r);
        if done {
            self.done.notify_all();
        }
        self.apply(&mut out);
        // An event inside `apply` (a transport that delivers a session's own
        // publications in `put`) may have put its list back: keep the larger.
        SPARE.with(|s| {
            let mut s = s.borrow_mut();
            if s.capacity() < out.capacity() {
                *s = out;
            }
        });
        v
    }

    fn apply(self: &Arc<Self>, out: &mut Vec<Effect>) {
        for e in out.drain(..) {
            match e {
                Effect::Publish(k, p) => self.outlet.put(k, p),
                Effect::PublishAll(msgs) => self.outlet.put_all(msgs),
                Effect::Flush => self.outlet.transport().flush(),
                Effect::Listen(p) => match self.subscribe(p) {
                    Ok(s) => {
                        // A subscription replaced is undeclared outside the
                        // lock; one made while the driver is being dropped is
                        // dropped at once (`stop` is read under the lock
                        // `Drop` clears the table under), so none outlives it.
                        let mut subs = lock(&self.subs);
                        let old = if self.stop.load(Ordering::Relaxed) { Some(s) } else { subs.insert(p, s) };
                        drop(subs);
                        drop(old);
                    }
                    Err(e) => tracing::warn!("listen to {p:?}: {e}"),
                },
                Effect::Unlisten(p) => {
                    let s = lock(&self.subs).remove(&p);
                    drop(s);
                }
                Effect::Leave => {
                    let t = lock(&self.token).take();
                    drop(t);
                }
            }
        }
    }

    fn subscribe(self: &Arc<Self>, p: Pattern) -> Result<Subscription, TransportError> {
        // A strong reference: the subscription lives inside `Shared`, and the
        // cycle is broken by `Driver`'s drop, which empties the table. (A weak
        // one cost two atomic operations on a cold line per message: with
        // 10 000 robots on one thread, a measurable part of each step.)
        let sh = self.clone();
        self.outlet.transport().subscribe_run(
            p,
            Box::new(move |key, payload| sh.event(|r, t, out| r.on_message(key, payload, t, out))),
            Arc::new(RunOf(self.clone())),
        )
    }
}

/// A role running over a transport. Dropping it stops the timer, undeclares
/// the subscriptions and withdraws the presence, in that order.
pub struct Driver<R: Role> {
    shared: Arc<Shared<R>>,
    watch: Option<Subscription>,
    timer: Option<std::thread::JoinHandle<()>>,
}

impl<R: Role> Driver<R> {
    /// Declare what `spec` says and start feeding `role` its events.
    pub fn start(transport: Arc<dyn Transport>, role: R, spec: Spec) -> Result<Driver<R>, TransportError> {
        let shared = Arc::new(Shared {
            role: Mutex::new(role),
            done: Condvar::new(),
            outlet: Outlet::new(transport.clone(), spec.publishers)?,
            subs: Mutex::new(HashMap::default()),
            token: Mutex::new(None),
            armed: Mutex::new(false),
            armed_now: AtomicBool::new(false),
            wake: Condvar::new(),
            timed: spec.timer.is_some(),
            stop: AtomicBool::new(false),
        });
        for p in spec.listen {
            let s = shared.subscribe(p)?;
            lock(&shared.subs).insert(p, s);
        }
        let on_presence = |sh: Weak<Shared<R>>| -> crate::transport::PresenceCallback {
            Box::new(move |who, alive| {
                if let Some(sh) = sh.upgrade() {
                    sh.event(|r, _, out| r.on_presence(who, alive, out));
                }
            })
        };
        let watch = match spec.watch {
            Watch::Nobody => None,
            Watch::All => Some(transport.watch_presence(on_presence(Arc::downgrade(&shared)))?),
            Watch::Of(p) => Some(transport.watch_presence_of(p, on_presence(Arc::downgrade(&shared)))?),
        };
        if let Some(p) = spec.presence {
            *lock(&shared.token) = Some(transport.declare_presence(p)?);
        }
        let timer = spec.timer.map(|period| {
            let sh = shared.clone();
            let r = lock(&sh.role);
            let w = r.timer_wanted();
            *lock(&sh.armed) = w;
            sh.armed_now.store(w, Ordering::Relaxed);
            drop(r);
            std::thread::spawn(move || loop {
                {
                    let mut a = lock(&sh.armed);
                    while !*a && !sh.stop.load(Ordering::Relaxed) {
                        a = sh.wake.wait(a).unwrap_or_else(|e| e.into_inner());
                    }
                }
                if sh.stop.load(Ordering::Relaxed) {
                    return;
                }
                std::thread::sleep(period);
                sh.event(|r, t, out| r.on_timer(Instant::now(), t, out));
                // Checked under the role's lock, the one events arm it under.
                let r = lock(&sh.role);
                let w = r.timer_wanted();
                *lock(&sh.armed) = w;
                sh.armed_now.store(w, Ordering::Relaxed);
            })
        });
        Ok(Driver { shared, watch, timer })
    }

    /// Block until the role is done or `limit` passes; true if done.
    pub fn wait(&self, limit: Duration) -> bool {
        let deadline = Instant::now() + limit;
        let mut r = lock(&self.shared.role);
        loop {
            if r.done() {
                return true;
            }
            let now = Instant::now();
            if now >= deadline {
                return false;
            }
            // Bounded waits: an event can end a role without an effect to notify by.
            let step = (deadline - now).min(Duration::from_millis(100));
            r = self.shared.done.wait_timeout(r, step).unwrap_or_else(|e| e.into_inner()).0;
        }
    }

    /// Look at the role.
    pub fn with<T>(&self, f: impl FnOnce(&R) -> T) -> T {
        f(&lock(&self.shared.role))
    }

    /// Change the role from outside an event (e.g. stop it); its effects are
    /// carried out as an event's are.
    pub fn act<T>(&self, f: impl FnOnce(&mut R, &mut Vec<Effect>) -> T) -> T {
        self.shared.event(|r, _, out| f(r, out))
    }

    /// The transport it runs over.
    pub fn transport(&self) -> &Arc<dyn Transport> {
        self.shared.outlet.transport()
    }
}

impl<R: Role> Drop for Driver<R> {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        // Under the lock the timer thread checks `stop` under: no lost wake-up.
        drop(lock(&self.shared.armed));
        self.shared.wake.notify_all();
        if let Some(t) = self.timer.take() {
            let _ = t.join();
        }
        let subs = std::mem::take(&mut *lock(&self.shared.subs));
        drop(subs);
        drop(self.watch.take());
        let t = lock(&self.shared.token).take();
        drop(t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mem::{MemBus, MemTransport};
    use ikt_wire::cells::Cell;
    use ikt_wire::RobotId;
    use std::sync::atomic::AtomicUsize;

    /// Counts its messages, listens to one more cell per message, and says when it is dropped.
    struct Counting {
        seen: Arc<AtomicUsize>,
        dropped: Arc<AtomicBool>,
    }

    impl Drop for Counting {
        fn drop(&mut self) {
            self.dropped.store(true, Ordering::SeqCst);
        }
    }

    impl Role for Counting {
        fn on_message(&mut self, _: Key, _: Payload<'_>, _: &dyn Transport, out: &mut Vec<Effect>) {
            let n = self.seen.fetch_add(1, Ordering::SeqCst) as u32;
            out.push(Effect::Listen(Pattern::RadioCell(Cell { x: n, y: 0 })));
        }
        fn on_presence(&mut self, _: Presence, _: bool, _: &mut Vec<Effect>) {}
        fn on_timer(&mut self, _: Instant, _: &dyn Transport, _: &mut Vec<Effect>) {}
        fn done(&self) -> bool {
            false
        }
    }

    /// Logs the actions it hears; on robot 1's it stops listening to robot 3's.
    struct Intake(Arc<Mutex<Vec<u16>>>);

    impl Role for Intake {
        fn on_message(&mut self, k: Key, _: Payload<'_>, _: &dyn Transport, out: &mut Vec<Effect>) {
            if let Key::Act(r) = k {
                self.0.lock().unwrap().push(r.0);
                if r.0 == 1 {
                    out.push(Effect::Unlisten(Pattern::Exact(Key::Act(RobotId(3)))));
                }
            }
        }
        fn on_presence(&mut self, _: Presence, _: bool, _: &mut Vec<Effect>) {}
        fn on_timer(&mut self, _: Instant, _: &dyn Transport, _: &mut Vec<Effect>) {}
        fn done(&self) -> bool {
            false
        }
    }

    /// Actions queued together reach the role as a run, under one lock, and
    /// exactly as one at a time: a subscription it drops on one of them is
    /// gone before the next, and every other action arrives once, in order.
    #[test]
    fn a_run_of_actions_is_taken_as_one_at_a_time() {
        let bus = MemBus::new();
        let log = Arc::new(Mutex::new(Vec::new()));
        let spec = Spec {
            publishers: vec![],
            listen: (0..6).map(|r| Pattern::Exact(Key::Act(RobotId(r)))).collect(),
            watch: Watch::Nobody,
            presence: None,
            timer: None,
        };
        let _driver = Driver::start(Arc::new(MemTransport::counted(&bus)), Intake(log.clone()), spec).unwrap();
        let t = Arc::new(MemTransport::new(&bus));
        let t2 = t.clone();
        // Published from inside a delivery, so that they wait in the queue together.
        let _s = t
            .subscribe(
                Pattern::Exact(Key::Telemetry),
                Box::new(move |_, _| (0..6).for_each(|r| t2.publish(Key::Act(RobotId(r)), vec![r as u8]))),
            )
            .unwrap();
        t.publish(Key::Telemetry, vec![]);
        assert_eq!(*log.lock().unwrap(), [0, 1, 2, 4, 5]);
        assert_eq!(_driver.transport().traffic().received, 5, "each counted once");
    }

    #[test]
    fn a_dropped_driver_drops_its_role_and_hears_nothing_more() {
        // Subscriptions hold the driver's state strongly: only the driver's
        // drop, which empties their table, may end that cycle.
        let bus = MemBus::new();
        let (seen, dropped) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicBool::new(false)));
        let role = Counting { seen: seen.clone(), dropped: dropped.clone() };
        let spec = Spec {
            publishers: vec![],
            listen: vec![Pattern::Exact(Key::Sense(RobotId(0)))],
            watch: Watch::Nobody,
            presence: None,
            timer: None,
        };
        let driver = Driver::start(Arc::new(MemTransport::new(&bus)), role, spec).unwrap();
        let world = MemTransport::new(&bus);
        for _ in 0..3 {
            world.publish(Key::Sense(RobotId(0)), vec![1]);
        }
        assert_eq!(seen.load(Ordering::SeqCst), 3, "every message reaches the role");
        assert!(!dropped.load(Ordering::SeqCst));
        drop(driver);
        assert!(dropped.load(Ordering::SeqCst), "the role (and the state the subscriptions held) is freed");
        world.publish(Key::Sense(RobotId(0)), vec![1]);
        assert_eq!(seen.load(Ordering::SeqCst), 3, "nothing is delivered after the drop");
    }
}
