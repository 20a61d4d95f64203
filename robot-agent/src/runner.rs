//! Drives an `Agent` over any `Transport`: subscriptions feed it, its outbox
//! is published from inside the callback (no runtime, no extra hop).

use crate::agent::{Agent, Effect, Outbox};
use ikt_net::transport::{Outlet, Subscription, Token, Transport, TransportError};
use ikt_wire::cells::Cell;
use ikt_wire::keys::{Key, Pattern, Presence};
use ikt_wire::msg::SetupError;
use ikt_wire::RobotId;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// How an agent's run ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// The world sent the final sample and got the final report.
    Finished,
    /// The world's presence token went away before the end.
    WorldLost,
    /// Neither happened within the caller's time limit.
    TimedOut,
    /// The setup of tick 0 was refused (a forged sample: the world's own
    /// setups always pass). The agent withdrew its presence, so the world
    /// records it dead and goes on.
    BadSetup(SetupError),
}

struct Shared {
    agent: Mutex<Agent>,
    /// The radio subscriptions: one per cell, and the one to all radio held
    /// until the first tick. Changed only by `apply`, in effect order.
    radio: Mutex<Radio>,
    done: Mutex<Option<Outcome>>,
    cv: Condvar,
    stop: AtomicBool,
    /// A sample waits for radio: the timer thread has something to time.
    /// It sleeps on `wake` otherwise (no periodic wake-ups per process).
    waiting: Mutex<bool>,
    wake: Condvar,
    world_gone: AtomicBool,
    /// The presence token, withdrawn when the agent ends itself (bad setup) or its handle goes.
    token: Mutex<Option<Token>>,
}

impl Shared {
    fn finish(&self, o: Outcome) {
        let mut d = self.done.lock().unwrap_or_else(|e| e.into_inner());
        if d.is_none() {
            *d = Some(o);
        }
        self.cv.notify_all();
    }
}

#[derive(Default)]
struct Radio {
    all: Option<Subscription>,
    cells: HashMap<Cell, Subscription>,
}

/// A running agent. Dropping it withdraws its presence and subscriptions.
pub struct AgentHandle {
    shared: Arc<Shared>,
    timer: Option<std::thread::JoinHandle<()>>,
    subs: Vec<Subscription>,
}

/// Carry out the agent's effects in order, outside the agent's lock (zenoh
/// delivers our own radio messages to our own subscriber from inside `put`).
fn apply(sh: &Arc<Shared>, t: &Arc<Outlet>, out: &mut Outbox) {
    for e in out.drain(..) {
        match e {
            Effect::Publish(k, p) => t.put(k, p),
            Effect::Listen(c) => match subscribe_radio(sh, t, Pattern::RadioCell(c)) {
                Ok(s) => {
                    sh.radio.lock().unwrap_or_else(|e| e.into_inner()).cells.insert(c, s);
                }
                Err(e) => tracing::warn!("listen to cell {c:?}: {e}"),
            },
            Effect::Unlisten(c) => {
                let s = sh.radio.lock().unwrap_or_else(|e| e.into_inner()).cells.remove(&c);
                drop(s); // undeclared outside the lock
            }
            Effect::UnlistenAll => {
                let s = sh.radio.lock().unwrap_or_else(|e| e.into_inner()).all.take();
                drop(s);
            }
        }
    }
}

fn subscribe_radio(sh: &Arc<Shared>, t: &Arc<Outlet>, p: Pattern) -> Result<Subscription, TransportError> {
    // Weak: the subscription lives inside `Shared`, which must not keep itself alive.
    let (w, t2) = (Arc::downgrade(sh), t.clone());
    t.transport().subscribe(
        p,
        Box::new(move |key, payload| {
            let Some(sh) = w.upgrade() else { return };
            let mut out = Outbox::new();
            sh.agent.lock().unwrap_or_else(|e| e.into_inner()).on_radio(key, payload, &mut out);
            apply(&sh, &t2, &mut out);
        }),
    )
}

/// Start an agent: subscribe to its sensor key and to all radio (until the
/// first sample says where it is; then to the cells around it), watch the
/// world's presence, then declare its own presence (so that a world which sees
/// the token also sees the subscriptions, declared earlier on the same link).
/// `timer` starts a thread that lets the agent give up on missing radio messages.
pub fn start(transport: Arc<dyn Transport>, id: RobotId, timer: bool) -> Result<AgentHandle, TransportError> {
    let shared = Arc::new(Shared {
        agent: Mutex::new(Agent::new(id)),
        radio: Mutex::new(Radio::default()),
        done: Mutex::new(None),
        cv: Condvar::new(),
        stop: AtomicBool::new(false),
        waiting: Mutex::new(false),
        wake: Condvar::new(),
        world_gone: AtomicBool::new(false),
        token: Mutex::new(None),
    });
    let outlet = Arc::new(Outlet::new(transport.clone(), [Key::Act(id)])?);
    let mut subs = Vec::new();
    {
        let (sh, t) = (shared.clone(), outlet.clone());
        subs.push(transport.subscribe(
            Pattern::Exact(Key::Sense(id)),
            Box::new(move |_, payload| {
                let mut out = Outbox::with_capacity(8); // an action, radio, a few cell moves
                let mut a = sh.agent.lock().unwrap_or_else(|e| e.into_inner());
                a.on_sense(payload, &mut out);
                if a.waiting_for_radio() {
                    *sh.waiting.lock().unwrap_or_else(|e| e.into_inner()) = true;
                    sh.wake.notify_one();
                }
                let finished = a.finished();
                let fault = a.fault().cloned();
                // Publish without the lock: zenoh delivers our own radio
                // messages to our own subscriber from inside `put`.
                drop(a);
                apply(&sh, &t, &mut out);
                if finished {
                    sh.finish(Outcome::Finished);
                }
                if let Some(e) = fault {
                    // Leave the run: without our presence the world records
                    // us dead instead of waiting for actions that never come.
                    let token = sh.token.lock().unwrap_or_else(|e| e.into_inner()).take();
                    drop(token);
                    sh.finish(Outcome::BadSetup(e));
                }
            }),
        )?);
    }
    let all = subscribe_radio(&shared, &outlet, Pattern::AllRadio)?;
    shared.radio.lock().unwrap_or_else(|e| e.into_inner()).all = Some(all);
    {
        let sh = shared.clone();
        subs.push(transport.watch_presence_of(
            Presence::World,
            Box::new(move |who, alive| {
                if who == Presence::World && !alive {
                    sh.world_gone.store(true, Ordering::Relaxed);
                    if !sh.agent.lock().unwrap_or_else(|e| e.into_inner()).finished() {
                        sh.finish(Outcome::WorldLost);
                    }
                }
            }),
        )?);
    }
    let token = transport.declare_presence(Presence::Robot(id))?;
    *shared.token.lock().unwrap_or_else(|e| e.into_inner()) = Some(token);
    let timer = timer.then(|| {
        let (sh, t) = (shared.clone(), outlet.clone());
        std::thread::spawn(move || loop {
            {
                let mut w = sh.waiting.lock().unwrap_or_else(|e| e.into_inner());
                while !*w && !sh.stop.load(Ordering::Relaxed) {
                    w = sh.wake.wait(w).unwrap_or_else(|e| e.into_inner());
                }
            }
            if sh.stop.load(Ordering::Relaxed) {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
            let mut out = Outbox::new();
            let mut a = sh.agent.lock().unwrap_or_else(|e| e.into_inner());
            a.on_timer(&mut out);
            // Checked under the agent's lock, the one `on_sense` sets it under.
            *sh.waiting.lock().unwrap_or_else(|e| e.into_inner()) = a.waiting_for_radio();
            drop(a);
            apply(&sh, &t, &mut out);
        })
    });
    Ok(AgentHandle { shared, timer, subs })
}

impl AgentHandle {
    /// Block until the run ends for this agent, or `limit` passes.
    pub fn wait(&self, limit: Duration) -> Outcome {
        let deadline = Instant::now() + limit;
        let mut d = self.shared.done.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some(o) = &*d {
                return o.clone();
            }
            let now = Instant::now();
            if now >= deadline {
                return Outcome::TimedOut;
            }
            d = self.shared.cv.wait_timeout(d, deadline - now).unwrap_or_else(|e| e.into_inner()).0;
        }
    }

    /// After `Finished`: wait (bounded) until the world has gone, so that the
    /// final action is delivered before this session closes.
    pub fn linger(&self, limit: Duration) {
        let end = Instant::now() + limit;
        while !self.shared.world_gone.load(Ordering::Relaxed) && Instant::now() < end {
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Inspect the agent (tests, final reports).
    pub fn with<R>(&self, f: impl FnOnce(&Agent) -> R) -> R {
        f(&self.shared.agent.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

impl Drop for AgentHandle {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        // Under the lock the timer thread checks `stop` under: no lost wake-up.
        drop(self.shared.waiting.lock().unwrap_or_else(|e| e.into_inner()));
        self.shared.wake.notify_all();
        if let Some(t) = self.timer.take() {
            let _ = t.join();
        }
        // Undeclare the radio subscriptions with the agent, then the
        // others, then withdraw the presence (the order the fields had).
        let r = std::mem::take(&mut *self.shared.radio.lock().unwrap_or_else(|e| e.into_inner()));
        drop(r);
        drop(std::mem::take(&mut self.subs));
        let token = self.shared.token.lock().unwrap_or_else(|e| e.into_inner()).take();
        drop(token);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ikt_net::mem::{MemBus, MemTransport};
    use ikt_wire::codec::encode;
    use ikt_wire::msg::SetupField;
    use ikt_wire::{Modality, RobotType};

    #[test]
    fn a_refused_setup_ends_the_agent_and_withdraws_its_presence() {
        let bus = MemBus::new();
        let world: Arc<dyn Transport> = Arc::new(MemTransport::new(&bus));
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s2 = seen.clone();
        let _w = world.watch_presence(Box::new(move |who, alive| s2.lock().unwrap().push((who, alive)))).unwrap();
        let h = start(Arc::new(MemTransport::new(&bus)), RobotId(2), false).unwrap();
        let mut setup = crate::fixtures::setup(RobotType::Ignorant, Modality::Eu, 4);
        setup.walk_hold = [9, 1];
        let sample = crate::fixtures::sample(0, 0.0, 0.0, Some(setup));
        world.publish(Key::Sense(RobotId(2)), encode(&sample));
        match h.wait(Duration::from_secs(5)) {
            Outcome::BadSetup(e) => assert_eq!(e.field, SetupField::WalkHold),
            o => panic!("{o:?}"),
        }
        let seen = seen.lock().unwrap().clone();
        assert_eq!(seen.last(), Some(&(Presence::Robot(RobotId(2)), false)), "{seen:?}");
    }

    /// A sample that lists a message which never comes: the timer (asleep
    /// until then) lets the agent act after `radio_wait_ms`, counting it missing.
    #[test]
    fn an_expected_message_that_never_comes_is_waited_for_then_counted_missing() {
        use ikt_wire::msg::{Action, Expect};
        let bus = MemBus::new();
        let world: Arc<dyn Transport> = Arc::new(MemTransport::new(&bus));
        let (tx, rx) = std::sync::mpsc::channel();
        let _acts = world
            .subscribe(
                Pattern::Exact(Key::Act(RobotId(0))),
                Box::new(move |_, p| {
                    let _ = tx.send(ikt_wire::codec::decode::<Action>(p).unwrap());
                }),
            )
            .unwrap();
        let h = start(Arc::new(MemTransport::new(&bus)), RobotId(0), true).unwrap();
        let mut setup = crate::fixtures::setup(RobotType::Ignorant, Modality::Eu, 2);
        setup.radio_wait_ms = 200;
        world.publish(Key::Sense(RobotId(0)), encode(&crate::fixtures::sample(0, 100.0, 100.0, Some(setup))));
        assert_eq!(rx.recv_timeout(Duration::from_secs(5)).expect("tick 0").tick, 0);
        let mut s1 = crate::fixtures::sample(1, 100.0, 100.0, None);
        s1.expect = vec![Expect { sender: RobotId(1), count: 1 }];
        let sent = Instant::now();
        world.publish(Key::Sense(RobotId(0)), encode(&s1));
        let a = rx.recv_timeout(Duration::from_secs(10)).expect("the agent went on without the message");
        assert_eq!(a.tick, 1);
        assert!(sent.elapsed() >= Duration::from_millis(200), "it waited radio_wait_ms first");
        assert_eq!(a.report.expect("a changed report").counters.missing_radio, 1);
        drop(h);
    }
}
