//! The world's tick alone (no network): sense every robot, encode its
//! sample, apply every action. Robots per arena area are held constant, so a
//! linear world costs the same per robot-tick at every size.

use divan::{black_box, Bencher};
use ikt_wire::codec::encode;
use ikt_wire::msg::{Action, Motion, RobotState};
use ikt_world::scenario::Scenario;
use ikt_world::world::World;

fn main() {
    divan::main();
}

fn world(robots: u16) -> World {
    let scale = (robots as f64 / 40.0).sqrt();
    let mut s = Scenario::default();
    s.robots.ignorant = robots - 1;
    s.robots.multi = 1;
    s.arena.width *= scale;
    s.arena.height *= scale;
    s.arena.spawn_side *= scale;
    s.arena.zone_offset *= scale;
    let t = (25.0 * scale * scale) as u32;
    s.targets.red = t;
    s.targets.green = t;
    s.targets.yellow = t;
    s.targets.blue = t;
    s.stop_when_collected = false;
    World::new(s)
}

#[divan::bench(args = [40, 400, 4000])]
fn tick(b: Bencher, robots: u16) {
    let mut w = world(robots);
    let n = w.robots();
    let actions: Vec<Option<Action>> = (0..n)
        .map(|i| {
            Some(Action {
                motion: Motion::Heading(i as f64 * 0.37),
                radio_sent: u16::from(i % 50 == 0),
                ..Action::idle(0, RobotState::RandomWalk)
            })
        })
        .collect();
    b.counter(divan::counter::ItemsCount::new(n)).bench_local(|| {
        let mut bytes = 0;
        for i in 0..n {
            bytes += encode(&w.sample(i, false)).len();
        }
        w.apply(black_box(&actions));
        black_box(bytes)
    });
}
