//! A setup for tests, benches and examples that drive an agent without a
//! world: the paper's arena and timers, short waits so that a test sees a
//! whole query round in a few ticks. Not what any scenario sends (a world
//! derives its setups from the scenario, `World::setup_for`).

use ikt_wire::model::Model;
use ikt_wire::msg::{AgentSetup, Pose, SensorSample, COLLISION_SENSORS};
use ikt_wire::{Modality, RobotType};

/// An agent setup for `robot_type` under `modality` in a run of `robots`,
/// radio range 200, no zones, waits of 50 ticks, the default model.
pub fn setup(robot_type: RobotType, modality: Modality, robots: u16) -> AgentSetup {
    AgentSetup {
        prior: robot_type.prior(),
        modality,
        seed: 1,
        robots,
        arena: [2667.0, 2667.0],
        zones: vec![],
        comm_range: 200.0,
        collision_range: 25.0,
        query_wait: 50,
        delivery_wait: 30,
        no_look: 30,
        buffer_ttl: 5000,
        qra_memory: 0,
        walk_hold: [50, 250],
        avoid_turn_deg: [70.0, 79.0],
        radio_wait_ms: 1000,
        radio_cell: 200.0,
        hearing_margin: 4.0,
        model: Model::default(),
        conduct: ikt_wire::trust::Conduct::Honest,
    }
}

/// A sample of `tick` at (x, y) with nothing in view and no radio to hear,
/// carrying `setup` (tick 0's); tests set the fields they care about.
pub fn sample(tick: u64, x: f64, y: f64, setup: Option<AgentSetup>) -> SensorSample {
    SensorSample {
        tick,
        pose: Pose { x, y, heading: 0.0 },
        target: None,
        collision: [f32::INFINITY; COLLISION_SENSORS],
        zone: None,
        carrying: None,
        expect: vec![],
        setup: setup.map(Box::new),
        finish: false,
        epoch: 0,
        checkpoint: false,
        restore: None,
    }
}
