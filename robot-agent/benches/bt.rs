//! Behavior-tree benchmarks: parse + rebuild of a full T_ikt, one tick of
//! the paper's control tree, and one whole agent step (decode the sample,
//! tick T_ikt, encode the action).

use divan::{black_box, Bencher};
use ikt_agent::agent::{Agent, Outbox};
use ikt_agent::trees::initial_tree;
use ikt_bt::knowledge::{Item, Knowledge};
use ikt_bt::stringbt;
use ikt_bt::tree::{Act, Cond, Leaves, Status};
use ikt_wire::codec::encode;
use ikt_wire::msg::{AgentSetup, Pose, SensorSample, COLLISION_SENSORS};
use ikt_wire::{Colour, Modality, RobotId, RobotType};

fn main() {
    divan::main();
}

/// A Multi-target robot's tree with all four colours also in T_NK: the
/// largest tree of the paper's runs.
fn full_tree() -> String {
    let (text, prior) = initial_tree(RobotType::Multi, Modality::Ebu);
    let mut k = Knowledge::new(text, prior).unwrap();
    let mut i = Knowledge::new(initial_tree(RobotType::Ignorant, Modality::Ebu).0, vec![]).unwrap();
    for c in Colour::ALL {
        i.merge(&Item::for_colour(c));
    }
    i.refresh();
    k.refresh();
    let _ = k;
    i.text().to_string()
}

#[divan::bench]
fn parse_and_rebuild_full_tree(b: Bencher) {
    let text = full_tree();
    b.bench(|| {
        let mut k = Knowledge::new(black_box(text.clone()), vec![]).unwrap();
        k.merge(&Item { s_q: vec![Cond::TargetSeen, Cond::Waiting], t_ka: ikt_bt::tree::Node::Action(Act::Wait) });
        k.refresh();
        black_box(k.live().size())
    });
}

/// Leaves answering like a random-walking robot that sees a known red target:
/// the tree is walked through T_C, T_CK, T_PK and T_NK to the matching item.
struct Walker;

impl Leaves for Walker {
    fn condition(&mut self, c: Cond) -> bool {
        matches!(c, Cond::TargetSeen | Cond::TargetIs(Colour::Red))
    }
    fn action(&mut self, _: Act) -> Status {
        Status::Success
    }
}

#[divan::bench]
fn tick_control_tree(b: Bencher) {
    let tree = ikt_bt::tree::Flat::new(&stringbt::parse(&full_tree()).unwrap());
    b.bench(|| black_box(&tree).tick(&mut Walker));
}

fn setup() -> AgentSetup {
    AgentSetup {
        query_wait: 500,
        delivery_wait: 500,
        no_look: 500,
        ..ikt_agent::fixtures::setup(RobotType::Multi, Modality::Ebu, 40)
    }
}

fn sample(tick: u64) -> SensorSample {
    SensorSample {
        tick,
        pose: Pose { x: 1000.0, y: 1000.0, heading: 0.0 },
        target: None,
        collision: [f32::INFINITY; COLLISION_SENSORS],
        zone: None,
        carrying: None,
        expect: vec![],
        setup: (tick == 0).then(|| Box::new(setup())),
        finish: false,
        epoch: 0,
        checkpoint: false,
        restore: None,
    }
}

#[divan::bench]
fn agent_step_decode_tick_encode(b: Bencher) {
    let mut a = Agent::new(RobotId(0));
    let mut out = Outbox::new();
    a.on_sense(&encode(&sample(0)), &mut out);
    let mut tick = 1;
    b.bench_local(|| {
        out.clear();
        a.on_sense(&encode(&sample(tick)), &mut out);
        tick += 1;
        black_box(out.len())
    });
}
