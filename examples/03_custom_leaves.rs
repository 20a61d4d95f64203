//! 03: your own leaf semantics. A tree is data (stringBT text parsed into
//! `bt::Node`); what its conditions and actions *do* is whoever implements
//! `bt::Leaves`. Here a scripted robot: it sees a red target on tick 2 only,
//! and every leaf the tree visits is logged. The tree ticks compiled to its
//! flat form (`bt::Flat`), the one engine, as the agents tick theirs.
//!
//! cargo run --release -p ikt-examples --example 03_custom_leaves

use ikt_bt::stringbt;
use ikt_bt::tree::{Act, Cond, Flat, Leaves, Status};
use ikt_wire::Colour;

/// Leaves of a scripted robot that logs what the tree asks of it.
struct Scripted {
    tick: u32,
    log: Vec<String>,
}

impl Leaves for Scripted {
    fn condition(&mut self, c: Cond) -> bool {
        let v = match c {
            Cond::TargetSeen => self.tick == 2,
            Cond::TargetIs(col) => self.tick == 2 && col == Colour::Red,
            _ => false,
        };
        self.log.push(format!("{}={v}", c.name()));
        v
    }

    fn action(&mut self, a: Act) -> Status {
        self.log.push(a.name());
        match a {
            Act::RandomWalk => Status::Running,
            _ => Status::Success,
        }
    }
}

fn main() {
    // A red item in front of a random walk, as in a robot's T_PK and T_F.
    let text =
        "<sl><st:T_k><sq><c>(target_seen)<c>(target_is_red)<sq><a>(pick)<a>(dest_red)<e><e><e><a>(random_walk)<e>";
    let tree = stringbt::parse(text).expect("valid stringBT");
    assert_eq!(stringbt::print(&tree), text, "stringBT round-trips");
    // Parsed trees are data; compiled to the flat form, they tick.
    let flat = Flat::new(&tree);
    for tick in 1..=3 {
        let mut leaves = Scripted { tick, log: vec![] };
        let st = flat.tick(&mut leaves);
        println!("tick {tick}: {st:?} after {}", leaves.log.join(", "));
    }
    // A bad tree names the byte and the reason.
    let e = stringbt::parse("<sl><c>(no_such_condition)<e>").unwrap_err();
    println!("bad tree: {e}");
}
