//! An `Agent` over any `Transport`, as a role of the one driver
//! (`ikt_net::driver`): subscriptions feed it, its outbox is carried out
//! from inside the callback once its lock is released (no runtime, no extra hop).

use crate::agent::Agent;
use ikt_net::driver::{Driver, Effect, Role, Spec, Watch};
use ikt_net::payload::Payload;
use ikt_net::transport::{Transport, TransportError};
use ikt_wire::keys::{Key, Pattern, Presence};
use ikt_wire::msg::SetupError;
use ikt_wire::RobotId;
use std::sync::Arc;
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

/// A robot as a role of the one driver (`ikt_net::driver`): the agent, and
/// how its run ended once it has.
pub struct AgentRole {
    agent: Agent,
    outcome: Option<Outcome>,
    world_gone: bool,
}

impl AgentRole {
    fn finish(&mut self, o: Outcome) {
        if self.outcome.is_none() {
            self.outcome = Some(o);
        }
    }
}

impl Role for AgentRole {
    fn on_message(&mut self, key: Key, payload: Payload<'_>, _: &dyn Transport, out: &mut Vec<Effect>) {
        match key {
            Key::Sense(_) => {
                self.agent.on_sample(payload, out);
                if self.agent.finished() {
                    self.finish(Outcome::Finished);
                }
                if let Some(e) = self.agent.fault().cloned() {
                    // Leave the run: without our presence the world records
                    // us dead instead of waiting for actions that never come.
                    out.push(Effect::Leave);
                    self.finish(Outcome::BadSetup(e));
                }
            }
            k => {
                self.agent.on_radio(k, &payload.to_bytes(), out);
            }
        }
    }

    fn on_presence(&mut self, who: Presence, alive: bool, _: &mut Vec<Effect>) {
        if who == Presence::World && !alive {
            self.world_gone = true;
            if !self.agent.finished() {
                self.finish(Outcome::WorldLost);
            }
        }
    }

    fn on_timer(&mut self, _: Instant, _: &dyn Transport, out: &mut Vec<Effect>) {
        self.agent.on_timer(out);
    }

    /// Only while a sample waits for radio: no periodic wake-ups per process.
    fn timer_wanted(&self) -> bool {
        self.agent.waiting_for_radio()
    }

    fn done(&self) -> bool {
        self.outcome.is_some()
    }
}

/// A running agent. Dropping it withdraws its presence and subscriptions.
pub struct AgentHandle {
    driver: Driver<AgentRole>,
}

/// Start an agent: subscribe to its sensor key and to all radio (until the
/// first sample says where it is; then to the cells around it), watch the
/// world's presence, then declare its own presence (so that a world which sees
/// the token also sees the subscriptions, declared earlier on the same link).
/// `timer` starts a thread that lets the agent give up on missing radio messages.
pub fn start(transport: Arc<dyn Transport>, id: RobotId, timer: bool) -> Result<AgentHandle, TransportError> {
    let role = AgentRole { agent: Agent::new(id), outcome: None, world_gone: false };
    let spec = Spec {
        publishers: vec![Key::Act(id)],
        listen: vec![Pattern::Exact(Key::Sense(id)), Pattern::AllRadio],
        watch: Watch::Of(Presence::World),
        presence: Some(Presence::Robot(id)),
        timer: timer.then_some(Duration::from_millis(50)),
    };
    Ok(AgentHandle { driver: Driver::start(transport, role, spec)? })
}

impl AgentHandle {
    /// Block until the run ends for this agent, or `limit` passes.
    pub fn wait(&self, limit: Duration) -> Outcome {
        if self.driver.wait(limit) {
            self.driver.with(|r| r.outcome.clone()).unwrap_or(Outcome::TimedOut)
        } else {
            Outcome::TimedOut
        }
    }

    /// After `Finished`: wait (bounded) until the world has gone, so that the
    /// final action is delivered before this session closes.
    pub fn linger(&self, limit: Duration) {
        let end = Instant::now() + limit;
        while !self.driver.with(|r| r.world_gone) && Instant::now() < end {
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Inspect the agent (tests, final reports).
    pub fn with<R>(&self, f: impl FnOnce(&Agent) -> R) -> R {
        self.driver.with(|r| f(&r.agent))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ikt_net::mem::{MemBus, MemTransport};
    use ikt_wire::codec::encode;
    use ikt_wire::msg::SetupField;
    use ikt_wire::{Modality, RobotType};
    use std::sync::Mutex;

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
