//! Bodies and senses: omnidirectional robots with a heading and a turn rate,
//! 8 collision sensors, the target sensor, the zone sensor, pick / carry /
//! place, walls and rectangular obstacles. Deterministic: robots are applied
//! in id order, and every draw comes from the world's seeded generator.

use crate::grid::Grid;
use crate::scenario::{Obstacle, Scenario};
use ikt_net::parallel::Pool;
use ikt_wire::angle::{rem_euclid_tau, rem_tau};
use ikt_wire::msg::{Motion, SeenTarget, Zone, COLLISION_SENSORS};
use ikt_wire::Colour;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
/// A robot's body.
pub struct Robot {
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
    /// Heading, radians.
    pub heading: f64,
    /// The target it carries, by index.
    pub carrying: Option<u32>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
/// Where a target is in its life.
pub enum TargetState {
    /// Lying in the arena.
    Free,
    /// Carried by this robot.
    Carried(u16),
    /// Placed in its zone.
    Delivered,
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
/// A target.
pub struct Target {
    /// Position.
    pub x: f64,
    /// Position.
    pub y: f64,
    /// Its colour.
    pub colour: Colour,
    /// Free, carried or delivered.
    pub state: TargetState,
}

#[derive(Clone, Debug)]
/// The physical constants of a run (from the scenario).
pub struct Params {
    /// Arena width.
    pub width: f64,
    /// Arena height.
    pub height: f64,
    /// Robot radius.
    pub radius: f64,
    /// Target sensor range.
    pub target_sensor: f64,
    /// Collision sensor range.
    pub collision_sensor: f64,
    /// Distance per tick.
    pub speed: f64,
    /// Largest turn per tick, radians.
    pub turn_rate: f64,
    /// A robot moves only when its heading error is below this, radians.
    pub align: f64,
}

impl Params {
    /// The constants of scenario `s`.
    pub fn from(s: &Scenario) -> Params {
        Params {
            width: s.arena.width,
            height: s.arena.height,
            radius: s.body.radius,
            target_sensor: s.body.target_sensor,
            collision_sensor: s.body.collision_sensor,
            speed: s.body.speed,
            turn_rate: s.body.turn_rate_deg.to_radians(),
            align: s.body.align_deg.to_radians(),
        }
    }
}

/// What one robot senses at the start of a tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Senses {
    /// The free target in sensor range, if any.
    pub target: Option<SeenTarget>,
    /// Collision sensor readings.
    pub collision: [f32; COLLISION_SENSORS],
    /// The zone the robot's centre is in.
    pub zone: Option<Colour>,
}

/// One robot's move of a tick, planned (`Physics::plan`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan {
    heading: f64,
    /// Where it moves if no robot is in the way (None: not aligned yet, or a
    /// wall or an obstacle is).
    to: Option<(f64, f64)>,
    /// No robot is near enough to be in the way, whatever moves first.
    clear: bool,
}

/// The arena's bodies and what happens to them in a tick.
pub struct Physics {
    /// The constants.
    pub p: Params,
    /// Every robot, by id.
    pub robots: Vec<Robot>,
    /// Every target.
    pub targets: Vec<Target>,
    /// The destination zones.
    pub zones: Vec<Zone>,
    /// The obstacles.
    pub obstacles: Vec<Obstacle>,
    robot_grid: Grid,
    target_grid: Grid,
    /// Targets delivered per colour.
    pub delivered: [u32; 4],
}

/// Angle in (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let mut a = rem_tau(a);
    if a <= -PI {
        a += TAU;
    } else if a > PI {
        a -= TAU;
    }
    a
}

/// Whether (dx, dy) is certainly farther than `r` from the origin, by squares
/// with a margin far above their rounding: only then is the exact distance
/// (a `hypot`, the costly part of a look-up) skipped, so every decision that
/// compares `hypot` with a bound is the same as without the shortcut.
fn surely_beyond(dx: f64, dy: f64, r: f64) -> bool {
    let far = r * (1.0 + 1e-6) + 1e-9;
    dx * dx + dy * dy > far * far
}

impl Physics {
    /// An arena with these bodies.
    pub fn new(
        p: Params,
        zones: Vec<Zone>,
        obstacles: Vec<Obstacle>,
        robots: Vec<Robot>,
        targets: Vec<Target>,
    ) -> Physics {
        // Twice the largest look-up radius: every disc looked up then touches
        // at most 2 x 2 cells. At the paper's density (a robot per ~180 000
        // square units) cells are nearly all empty, so the cost of a look-up
        // is the cells it visits, not the ids in them.
        let reach = (2.0 * p.radius + p.collision_sensor).max(p.target_sensor).max(2.0 * p.radius + p.speed);
        let cell = (2.0 * reach).max(8.0);
        let mut ph = Physics {
            robot_grid: Grid::new(p.width, p.height, cell),
            target_grid: Grid::new(p.width, p.height, cell),
            p,
            robots,
            targets,
            zones,
            obstacles,
            delivered: [0; 4],
        };
        for (i, t) in ph.targets.iter().enumerate() {
            if t.state == TargetState::Free {
                ph.target_grid.insert(i as u32, t.x, t.y);
            }
        }
        ph.rebuild_robot_grid();
        ph
    }

    /// Spawn robots and targets uniformly in the central square of the scenario.
    pub fn spawn(s: &Scenario, rng: &mut ChaCha8Rng) -> Physics {
        let p = Params::from(s);
        let half = s.arena.spawn_side / 2.0;
        let (cx, cy) = (p.width / 2.0, p.height / 2.0);
        let (x0, x1) = (cx - half + p.radius, cx + half - p.radius);
        let (y0, y1) = (cy - half + p.radius, cy + half - p.radius);
        let n = s.robots.total();
        let mut grid = Grid::new(p.width, p.height, 2.0 * p.radius + 1.0);
        let mut robots: Vec<Robot> = Vec::with_capacity(n);
        let obstacles = s.arena.obstacles.clone();
        while robots.len() < n {
            let x = rng.random_range(x0..=x1);
            let y = rng.random_range(y0..=y1);
            let heading = rng.random_range(-PI..PI);
            let mut free = obstacles.iter().all(|o| rect_gap(o, x, y) > p.radius);
            grid.for_each_near(x, y, 2.0 * p.radius + 1.0, |j| {
                let r: &Robot = &robots[j as usize];
                if (r.x - x).hypot(r.y - y) < 2.0 * p.radius + 1.0 {
                    free = false;
                }
            });
            if free {
                grid.insert(robots.len() as u32, x, y);
                robots.push(Robot { x, y, heading, carrying: None });
            }
        }
        let mut targets = Vec::new();
        for c in Colour::ALL {
            for _ in 0..s.targets.get(c) {
                let x = rng.random_range((cx - half)..=(cx + half));
                let y = rng.random_range((cy - half)..=(cy + half));
                targets.push(Target { x, y, colour: c, state: TargetState::Free });
            }
        }
        Physics::new(p, s.zones(), obstacles, robots, targets)
    }

    /// The same arena with these bodies and deliveries (a checkpoint's):
    /// the grids are built again from where the bodies are.
    pub fn with_bodies(&self, robots: Vec<Robot>, targets: Vec<Target>, delivered: [u32; 4]) -> Physics {
        let mut ph = Physics::new(self.p.clone(), self.zones.clone(), self.obstacles.clone(), robots, targets);
        ph.delivered = delivered;
        ph
    }

    fn rebuild_robot_grid(&mut self) {
        self.robot_grid.clear();
        for (i, r) in self.robots.iter().enumerate() {
            self.robot_grid.insert(i as u32, r.x, r.y);
        }
    }

    /// The zone at (x, y), if any.
    pub fn zone_at(&self, x: f64, y: f64) -> Option<Colour> {
        self.zones.iter().find(|z| z.contains(x, y)).map(|z| z.colour)
    }

    /// Every robot in the cells the disc (x, y, r) touches, each once, in no
    /// particular order (the caller checks the distance).
    pub fn robots_near(&self, x: f64, y: f64, r: f64, f: &mut dyn FnMut(u32)) {
        self.robot_grid.for_each_near(x, y, r, f)
    }

    /// The senses of robot `i`.
    pub fn sense(&self, i: usize) -> Senses {
        let r = &self.robots[i];
        let p = &self.p;
        let mut collision = [f32::INFINITY; COLLISION_SENSORS];
        let sector_width = TAU / COLLISION_SENSORS as f64;
        let mut see = |gap: f64, angle: f64| {
            if gap <= p.collision_sensor {
                let rel = rem_euclid_tau(angle - r.heading);
                let s = ((rel / sector_width).round() as usize) % COLLISION_SENSORS;
                let g = gap.max(0.0) as f32;
                if g < collision[s] {
                    collision[s] = g;
                }
            }
        };
        let reach = 2.0 * p.radius + p.collision_sensor;
        self.robot_grid.for_each_near(r.x, r.y, reach, |j| {
            if j as usize != i {
                let o = &self.robots[j as usize];
                let (dx, dy) = (o.x - r.x, o.y - r.y);
                if surely_beyond(dx, dy, reach) {
                    return;
                }
                let gap = dx.hypot(dy) - 2.0 * p.radius;
                // The bearing (an atan2) only for a robot the sensors see.
                if gap <= p.collision_sensor {
                    see(gap, dy.atan2(dx));
                }
            }
        });
        see(r.x - p.radius, PI);
        see(p.width - r.x - p.radius, 0.0);
        see(r.y - p.radius, -PI / 2.0);
        see(p.height - r.y - p.radius, PI / 2.0);
        for o in &self.obstacles {
            let (nx, ny) = (r.x.clamp(o.x, o.x + o.w), r.y.clamp(o.y, o.y + o.h));
            let (dx, dy) = (nx - r.x, ny - r.y);
            see(dx.hypot(dy) - p.radius, dy.atan2(dx));
        }
        let mut target: Option<(f64, u32)> = None;
        if r.carrying.is_none() {
            self.target_grid.for_each_near(r.x, r.y, p.target_sensor, |t| {
                let tg = &self.targets[t as usize];
                if surely_beyond(tg.x - r.x, tg.y - r.y, p.target_sensor) {
                    return;
                }
                let d = (tg.x - r.x).hypot(tg.y - r.y);
                // Nearest; ties go to the lower target id, whatever the grid order.
                if d <= p.target_sensor && target.is_none_or(|(bd, bt)| d < bd || (d == bd && t < bt)) {
                    target = Some((d, t));
                }
            });
        }
        Senses {
            target: target.map(|(_, t)| {
                let tg = &self.targets[t as usize];
                SeenTarget { id: t, colour: tg.colour, x: tg.x, y: tg.y }
            }),
            collision,
            zone: self.zone_at(r.x, r.y),
        }
    }

    /// Robot `i` tries to pick target `t`: it must be free and in its target sensor.
    pub fn pick(&mut self, i: usize, t: u32) -> bool {
        let Some(tg) = self.targets.get(t as usize) else { return false };
        let r = &self.robots[i];
        if r.carrying.is_some()
            || tg.state != TargetState::Free
            || (tg.x - r.x).hypot(tg.y - r.y) > self.p.target_sensor
        {
            return false;
        }
        let (x, y) = (tg.x, tg.y);
        self.target_grid.remove(t, x, y);
        self.targets[t as usize].state = TargetState::Carried(i as u16);
        self.robots[i].carrying = Some(t);
        true
    }

    /// Robot `i` puts its target down: delivered in the zone of its colour,
    /// otherwise free again where the robot stands. Returns the colour delivered.
    pub fn place(&mut self, i: usize) -> Option<Colour> {
        let t = self.robots[i].carrying.take()?;
        let (x, y) = (self.robots[i].x, self.robots[i].y);
        let colour = self.targets[t as usize].colour;
        let tg = &mut self.targets[t as usize];
        tg.x = x;
        tg.y = y;
        if self.zones.iter().any(|z| z.colour == colour && z.contains(x, y)) {
            tg.state = TargetState::Delivered;
            self.delivered[colour.index()] += 1;
            Some(colour)
        } else {
            tg.state = TargetState::Free;
            self.target_grid.insert(t, x, y);
            None
        }
    }

    /// A wall or an obstacle overlaps a body at (x, y).
    fn walled(&self, x: f64, y: f64) -> bool {
        let rad = self.p.radius;
        if x < rad || y < rad || x > self.p.width - rad || y > self.p.height - rad {
            return true;
        }
        self.obstacles.iter().any(|o| rect_gap(o, x, y) < rad)
    }

    /// Another robot, where it stands now, overlaps robot `i`'s body at (x, y).
    fn robot_in_the_way(&self, i: usize, x: f64, y: f64) -> bool {
        let rad = self.p.radius;
        let mut hit = false;
        self.robot_grid.for_each_near(x, y, 2.0 * rad + self.p.speed, |j| {
            if j as usize != i {
                let o = &self.robots[j as usize];
                if !surely_beyond(o.x - x, o.y - y, 2.0 * rad) && (o.x - x).hypot(o.y - y) < 2.0 * rad {
                    hit = true;
                }
            }
        });
        hit
    }

    /// Turn toward the wanted heading and move when aligned, unless the move
    /// would overlap a wall, an obstacle or another robot.
    pub fn drive(&mut self, i: usize, m: Motion) {
        if let Some(plan) = self.plan(i, m) {
            self.commit(i, plan);
        }
    }

    /// Robot `i`'s move worked out from where every robot stood before any
    /// moved this tick, so that a tick's moves can be planned in parallel.
    /// `commit` in id order then gives exactly what `drive` in id order
    /// gives (proptest `planned_moves_commit_like_drives`): a robot's own
    /// turn and its walls and obstacles do not depend on the others, and a
    /// robot with nobody within two moves of touching (`clear`) cannot be
    /// blocked by anyone, whoever moved first; only the others are checked
    /// again when they commit.
    pub fn plan(&self, i: usize, m: Motion) -> Option<Plan> {
        let Motion::Heading(want) = m else { return None };
        if !want.is_finite() {
            return None;
        }
        let p = &self.p;
        let r = &self.robots[i];
        let err = wrap(want - r.heading);
        let turn = err.clamp(-p.turn_rate, p.turn_rate);
        let heading = wrap(r.heading + turn);
        let mut to = None;
        if (err - turn).abs() < p.align {
            let (nx, ny) = (r.x + p.speed * heading.cos(), r.y + p.speed * heading.sin());
            if !self.walled(nx, ny) {
                to = Some((nx, ny));
            }
        }
        // Any robot at least this far from `i` now stays more than a body
        // width from `i`'s new position whichever of the two moved first
        // (each moves by `speed`, to within rounding; `surely_beyond` keeps a
        // margin far above it).
        let near = 2.0 * p.radius + 2.0 * p.speed;
        let mut clear = true;
        if to.is_some() {
            self.robot_grid.for_each_near(r.x, r.y, near, |j| {
                if j as usize != i {
                    let o = &self.robots[j as usize];
                    if !surely_beyond(o.x - r.x, o.y - r.y, near) {
                        clear = false;
                    }
                }
            });
        }
        Some(Plan { heading, to, clear })
    }

    /// Carry out a plan of this tick (see `plan`), in id order.
    pub fn commit(&mut self, i: usize, plan: Plan) {
        self.robots[i].heading = plan.heading;
        let Some((nx, ny)) = plan.to else { return };
        if !plan.clear && self.robot_in_the_way(i, nx, ny) {
            return;
        }
        self.move_to(i, nx, ny);
    }

    /// Commit a tick's plans as if every robot moved at once (`motion =
    /// "simultaneous"`): every plan turns its robot; a move is made unless
    /// the body at its destination would overlap another robot where it
    /// stands now or where its own plan takes it, in which case neither of
    /// the two moves. `plans` holds one per robot, by id (None: it neither
    /// turns nor moves). Each decision reads only the positions before the
    /// tick and the plans, so it is the same on any thread and in any order
    /// (decided on `pool`, committed after), and symmetric in the two robots.
    pub fn commit_at_once(&mut self, plans: &[Option<Plan>], pool: &Pool) {
        let n = plans.len().min(self.robots.len());
        let this = &*self;
        // Whether each goes, and whether it leaves its grid cell.
        let go = pool.map_range(n, |i| {
            let p = plans[i].as_ref()?;
            let (nx, ny) = p.to?;
            let goes = p.clear || !(this.robot_in_the_way(i, nx, ny) || this.destination_taken(i, nx, ny, plans));
            let r = &this.robots[i];
            goes.then(|| !this.robot_grid.same_cell((r.x, r.y), (nx, ny)))
        });
        // The grid's cell lists, and what robots carry, for those that need
        // it (found on the pool), in id order: the grid's lists come out as
        // committing every move in turn leaves them.
        let shared = pool.positions(&go, |i, g| *g == Some(true) || (g.is_some() && this.robots[i].carrying.is_some()));
        for i in shared {
            let Some((nx, ny)) = plans[i].and_then(|p| p.to) else { continue };
            let r = &self.robots[i];
            if go[i] == Some(true) {
                self.robot_grid.remove(i as u32, r.x, r.y);
                self.robot_grid.insert(i as u32, nx, ny);
            }
            if let Some(t) = r.carrying {
                self.targets[t as usize].x = nx;
                self.targets[t as usize].y = ny;
            }
        }
        // Each robot's own heading and position, on the pool.
        pool.map_mut(&mut self.robots[..n], |i, r| {
            let Some(p) = &plans[i] else { return };
            r.heading = p.heading;
            if let (Some(_), Some((nx, ny))) = (go[i], p.to) {
                (r.x, r.y) = (nx, ny);
            }
        });
    }

    /// Another robot's planned destination overlaps robot `i`'s body at (x,
    /// y). Only robots within two moves of touching `i` now can plan a spot
    /// that near, so the grid is asked about those alone.
    fn destination_taken(&self, i: usize, x: f64, y: f64, plans: &[Option<Plan>]) -> bool {
        let rad = self.p.radius;
        let (ox, oy) = (self.robots[i].x, self.robots[i].y);
        let mut hit = false;
        self.robot_grid.for_each_near(ox, oy, 2.0 * rad + 2.0 * self.p.speed, |j| {
            if j as usize != i {
                if let Some(Some(Plan { to: Some((dx, dy)), .. })) = plans.get(j as usize) {
                    if (dx - x).hypot(dy - y) < 2.0 * rad {
                        hit = true;
                    }
                }
            }
        });
        hit
    }

    fn move_to(&mut self, i: usize, nx: f64, ny: f64) {
        let (ox, oy) = (self.robots[i].x, self.robots[i].y);
        let leaves_cell = !self.robot_grid.same_cell((ox, oy), (nx, ny));
        self.put(i, nx, ny, leaves_cell);
    }

    /// Robot `i` (and what it carries) to (nx, ny); `leaves_cell` as
    /// [`Grid::same_cell`] says of where it stood and (nx, ny).
    fn put(&mut self, i: usize, nx: f64, ny: f64, leaves_cell: bool) {
        if leaves_cell {
            let (ox, oy) = (self.robots[i].x, self.robots[i].y);
            self.robot_grid.remove(i as u32, ox, oy);
            self.robot_grid.insert(i as u32, nx, ny);
        }
        self.robots[i].x = nx;
        self.robots[i].y = ny;
        if let Some(t) = self.robots[i].carrying {
            self.targets[t as usize].x = nx;
            self.targets[t as usize].y = ny;
        }
    }

    /// A dead robot's target goes back to the floor.
    pub fn drop_carried(&mut self, i: usize) {
        if let Some(t) = self.robots[i].carrying.take() {
            let tg = &mut self.targets[t as usize];
            tg.state = TargetState::Free;
            self.target_grid.insert(t, tg.x, tg.y);
        }
    }

    /// The colour robot `i` carries.
    pub fn carried_colour(&self, i: usize) -> Option<Colour> {
        self.robots[i].carrying.map(|t| self.targets[t as usize].colour)
    }

    /// The targets lying in the arena.
    pub fn free_targets(&self) -> impl Iterator<Item = &Target> {
        self.targets.iter().filter(|t| t.state == TargetState::Free)
    }
}

/// Distance from a point to a rectangle (0 inside).
pub fn rect_gap(o: &Obstacle, x: f64, y: f64) -> f64 {
    let (nx, ny) = (x.clamp(o.x, o.x + o.w), y.clamp(o.y, o.y + o.h));
    (nx - x).hypot(ny - y)
}

#[cfg(test)]
mod tests {
    proptest::proptest! {
        /// The shortcut never skips a point that `hypot` puts within the bound.
        #[test]
        fn surely_beyond_means_beyond(dx in -3000.0..3000.0f64, dy in -3000.0..3000.0f64, r in 0.0..600.0f64, k in 0.999..1.001f64) {
            // Also points near the bound itself, where rounding decides.
            let (dx, dy) = if dx.abs() < 1000.0 { (dx, dy) } else { (r * k * dy.signum() * 0.6, r * k * 0.8) };
            if super::surely_beyond(dx, dy, r) {
                proptest::prop_assert!(dx.hypot(dy) > r, "{dx} {dy} {r}");
            }
        }
    }

    proptest::proptest! {
        /// Planning every move of a tick from where the robots stood, then
        /// committing the plans in id order, moves every robot exactly as
        /// driving them one after the other does, in crowds where robots
        /// block each other.
        #[test]
        fn planned_moves_commit_like_drives(
            spacing in 22.5..40.0f64,
            cells in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64, -3.2..3.2f64), 36),
            turns in proptest::collection::vec(proptest::collection::vec(-0.3..0.3f64, 36), 1..12),
        ) {
            let bodies = crowd(spacing, &cells);
            let (mut one, mut planned) = (world(bodies.clone(), vec![], vec![]), world(bodies, vec![], vec![]));
            for round in turns {
                // Mostly along the current heading (so that robots move), some stopping.
                let motions: Vec<Motion> = round.iter().enumerate().map(|(i, d)| {
                    if i % 7 == 3 { Motion::Stop } else { Motion::Heading(one.robots[i].heading + d) }
                }).collect();
                for (i, m) in motions.iter().enumerate() {
                    drive_checking_everyone(&mut one, i, *m);
                }
                let plans: Vec<Option<Plan>> = motions.iter().enumerate().map(|(i, m)| planned.plan(i, *m)).collect();
                for (i, p) in plans.into_iter().enumerate() {
                    if let Some(p) = p {
                        planned.commit(i, p);
                    }
                }
                let bits = |w: &Physics| -> Vec<[u64; 3]> {
                    w.robots.iter().map(|r| [r.x.to_bits(), r.y.to_bits(), r.heading.to_bits()]).collect()
                };
                proptest::prop_assert_eq!(bits(&one), bits(&planned));
            }
        }
    }

    use super::*;

    proptest::proptest! {
        /// Moves at once: the same result whatever the number of threads,
        /// the grid's cell lists as committing the moves in turn leaves
        /// them, and no two bodies that were apart overlap after the tick.
        #[test]
        fn moves_at_once_ignore_threads_keep_the_grid_in_id_order_and_never_overlap(
            spacing in 22.5..40.0f64,
            cells in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64, -3.2..3.2f64), 36),
            turns in proptest::collection::vec(proptest::collection::vec(-0.3..0.3f64, 36), 1..10),
        ) {
            let bodies = crowd(spacing, &cells);
            let (mut a, mut b) = (world(bodies.clone(), vec![], vec![]), world(bodies.clone(), vec![], vec![]));
            // Each robot moved in turn to where `a`'s moves took it.
            let mut turn = world(bodies, vec![], vec![]);
            let one = Pool::one();
            let seven = Pool::new(7).unwrap().min_batch(2);
            for round in turns {
                let motions: Vec<Motion> = round.iter().enumerate().map(|(i, d)| {
                    if i % 7 == 3 { Motion::Stop } else { Motion::Heading(a.robots[i].heading + d) }
                }).collect();
                let before: Vec<(f64, f64)> = a.robots.iter().map(|r| (r.x, r.y)).collect();
                let plans = |w: &Physics| -> Vec<Option<Plan>> {
                    motions.iter().enumerate().map(|(i, m)| w.plan(i, *m)).collect()
                };
                let (pa, pb) = (plans(&a), plans(&b));
                a.commit_at_once(&pa, &one);
                b.commit_at_once(&pb, &seven);
                let bits = |w: &Physics| -> Vec<[u64; 3]> {
                    w.robots.iter().map(|r| [r.x.to_bits(), r.y.to_bits(), r.heading.to_bits()]).collect()
                };
                proptest::prop_assert_eq!(bits(&a), bits(&b));
                // The grid's lists as moving each robot in id order leaves them.
                for (i, r) in a.robots.iter().enumerate() {
                    turn.move_to(i, r.x, r.y);
                }
                proptest::prop_assert_eq!(&a.robot_grid, &turn.robot_grid);
                proptest::prop_assert_eq!(&b.robot_grid, &turn.robot_grid);
                let d = 2.0 * a.p.radius;
                for i in 0..a.robots.len() {
                    for j in i + 1..a.robots.len() {
                        let was = (before[i].0 - before[j].0).hypot(before[i].1 - before[j].1);
                        let now = (a.robots[i].x - a.robots[j].x).hypot(a.robots[i].y - a.robots[j].y);
                        proptest::prop_assert!(was < d || now >= d * (1.0 - 1e-9), "{i} and {j}: {was} -> {now}");
                    }
                }
            }
        }
    }

    /// Two robots stepping into one spot: at once, neither moves, whichever
    /// has the lower id; in id order the lower id moves and the other is
    /// blocked by where it went.
    #[test]
    fn a_contested_spot_stops_both_at_once_and_goes_to_the_lower_id_in_order() {
        let gap = 2.0 * params().radius + 2.0 * params().speed - 0.5;
        for flip in [false, true] {
            let (east, west) = ((1000.0, 1000.0, 0.0), (1000.0 + gap, 1000.0, PI));
            let bodies = if flip { vec![west, east] } else { vec![east, west] };
            let go = |b: &[(f64, f64, f64)]| [Motion::Heading(b[0].2), Motion::Heading(b[1].2)];
            let mut at_once = world(bodies.clone(), vec![], vec![]);
            let plans: Vec<Option<Plan>> = go(&bodies).iter().enumerate().map(|(i, m)| at_once.plan(i, *m)).collect();
            at_once.commit_at_once(&plans, &Pool::one());
            let stood = |w: &Physics, i: usize| (w.robots[i].x, w.robots[i].y) == (bodies[i].0, bodies[i].1);
            assert!(stood(&at_once, 0) && stood(&at_once, 1), "flip {flip}: both stop");
            let mut in_order = world(bodies.clone(), vec![], vec![]);
            for (i, m) in go(&bodies).iter().enumerate() {
                in_order.drive(i, *m);
            }
            assert!(!stood(&in_order, 0) && stood(&in_order, 1), "flip {flip}: robot 0 moves, robot 1 is blocked");
        }
        // Apart by more than two steps: both move, either way.
        let far = 2.0 * params().radius + 2.0 * params().speed + 0.5;
        let bodies = vec![(1000.0, 1000.0, 0.0), (1000.0 + far, 1000.0, PI)];
        let mut w = world(bodies.clone(), vec![], vec![]);
        let plans = vec![w.plan(0, Motion::Heading(0.0)), w.plan(1, Motion::Heading(PI))];
        w.commit_at_once(&plans, &Pool::one());
        assert!(w.robots[0].x > 1000.0 && w.robots[1].x < 1000.0 + far);
    }

    /// The move as it was before plans: every robot checked where it stands now.
    fn drive_checking_everyone(w: &mut Physics, i: usize, m: Motion) {
        let Motion::Heading(want) = m else { return };
        if !want.is_finite() {
            return;
        }
        let p = w.p.clone();
        let r = w.robots[i].clone();
        let err = wrap(want - r.heading);
        let turn = err.clamp(-p.turn_rate, p.turn_rate);
        let heading = wrap(r.heading + turn);
        w.robots[i].heading = heading;
        if (err - turn).abs() < p.align {
            let (nx, ny) = (r.x + p.speed * heading.cos(), r.y + p.speed * heading.sin());
            if !w.walled(nx, ny) && !w.robot_in_the_way(i, nx, ny) {
                w.robot_grid.remove(i as u32, r.x, r.y);
                w.robot_grid.insert(i as u32, nx, ny);
                w.robots[i].x = nx;
                w.robots[i].y = ny;
            }
        }
    }

    /// A 6 x 6 crowd `spacing` apart, each body jittered within its cell so
    /// that no two overlap, with the headings given.
    fn crowd(spacing: f64, cells: &[(f64, f64, f64)]) -> Vec<(f64, f64, f64)> {
        let jitter = (spacing - 22.0) / 2.0 * 0.99;
        let at = |j: f64, line: usize| 300.0 + line as f64 * spacing + j * jitter;
        cells.iter().enumerate().map(|(k, (jx, jy, h))| (at(*jx, k % 6), at(*jy, k / 6), *h)).collect()
    }

    fn params() -> Params {
        Params::from(&Scenario::default())
    }

    fn world(robots: Vec<(f64, f64, f64)>, targets: Vec<(f64, f64, Colour)>, obstacles: Vec<Obstacle>) -> Physics {
        let s = Scenario::default();
        Physics::new(
            params(),
            s.zones(),
            obstacles,
            robots.into_iter().map(|(x, y, heading)| Robot { x, y, heading, carrying: None }).collect(),
            targets.into_iter().map(|(x, y, colour)| Target { x, y, colour, state: TargetState::Free }).collect(),
        )
    }

    #[test]
    fn collision_sensor_is_exact_at_its_range() {
        // Gap between bodies = distance - 22; range 25.
        let w = world(vec![(1000.0, 1000.0, 0.0), (1047.0, 1000.0, 0.0)], vec![], vec![]);
        assert_eq!(w.sense(0).collision[0], 25.0, "at exactly the range: seen ahead");
        assert_eq!(w.sense(1).collision[4], 25.0, "and from the other side, behind");
        let w = world(vec![(1000.0, 1000.0, 0.0), (1047.001, 1000.0, 0.0)], vec![], vec![]);
        assert!(w.sense(0).collision.iter().all(|g| g.is_infinite()), "just beyond: nothing");
        // Sector follows the heading: robot facing +y sees +x on its right (sector 6).
        let w = world(vec![(1000.0, 1000.0, PI / 2.0), (1030.0, 1000.0, 0.0)], vec![], vec![]);
        assert_eq!(w.sense(0).collision[6], 8.0);
    }

    #[test]
    fn target_sensor_is_exact_at_its_range_and_picks_nearest() {
        let w = world(
            vec![(500.0, 500.0, 0.0)],
            vec![(520.0, 500.0, Colour::Red), (500.0, 520.0001, Colour::Blue)],
            vec![],
        );
        let t = w.sense(0).target.unwrap();
        assert_eq!((t.id, t.colour), (0, Colour::Red));
        let w = world(vec![(500.0, 500.0, 0.0)], vec![(520.0001, 500.0, Colour::Red)], vec![]);
        assert_eq!(w.sense(0).target, None);
        let w =
            world(vec![(500.0, 500.0, 0.0)], vec![(515.0, 500.0, Colour::Red), (490.0, 500.0, Colour::Blue)], vec![]);
        assert_eq!(w.sense(0).target.unwrap().colour, Colour::Blue, "nearest wins");
    }

    #[test]
    fn zone_sensor_is_exact_at_the_square() {
        let s = Scenario::default();
        let red = s.zones()[0];
        let w = world(vec![(red.cx + red.half, red.cy, 0.0), (red.cx + red.half + 0.001, red.cy, 0.0)], vec![], vec![]);
        assert_eq!(w.sense(0).zone, Some(Colour::Red));
        assert_eq!(w.sense(1).zone, None);
    }

    #[test]
    fn lower_id_wins_a_contested_pick() {
        let mut w = world(vec![(500.0, 500.0, 0.0), (530.0, 500.0, 0.0)], vec![(515.0, 500.0, Colour::Green)], vec![]);
        assert!(w.pick(0, 0));
        assert!(!w.pick(1, 0));
        assert_eq!(w.carried_colour(0), Some(Colour::Green));
        assert_eq!(w.sense(1).target, None, "a carried target is not free");
    }

    #[test]
    fn walls_obstacles_and_robots_hold() {
        // Driving into the left wall: never closer than the body radius.
        let mut w = world(vec![(30.0, 500.0, PI)], vec![], vec![]);
        for _ in 0..100 {
            w.drive(0, Motion::Heading(PI));
        }
        assert!(w.robots[0].x >= 11.0 && w.robots[0].x < 14.0, "{}", w.robots[0].x);
        // Into an obstacle.
        let o = Obstacle { x: 600.0, y: 400.0, w: 50.0, h: 200.0 };
        let mut w = world(vec![(500.0, 500.0, 0.0)], vec![], vec![o.clone()]);
        for _ in 0..200 {
            w.drive(0, Motion::Heading(0.0));
        }
        assert!(rect_gap(&o, w.robots[0].x, w.robots[0].y) >= 11.0);
        assert!(w.robots[0].x > 585.0, "it got there");
        // Two robots driven head-on never overlap.
        let mut w = world(vec![(500.0, 500.0, 0.0), (560.0, 500.0, PI)], vec![], vec![]);
        for _ in 0..100 {
            w.drive(0, Motion::Heading(0.0));
            w.drive(1, Motion::Heading(PI));
            let (a, b) = (&w.robots[0], &w.robots[1]);
            assert!((a.x - b.x).hypot(a.y - b.y) >= 22.0);
        }
    }

    #[test]
    fn turning_is_rate_limited_and_moves_only_when_aligned() {
        let mut w = world(vec![(500.0, 500.0, 0.0)], vec![], vec![]);
        w.drive(0, Motion::Heading(PI / 2.0));
        assert!((w.robots[0].heading - 4f64.to_radians()).abs() < 1e-12);
        assert_eq!((w.robots[0].x, w.robots[0].y), (500.0, 500.0), "not aligned: no move");
        for _ in 0..22 {
            w.drive(0, Motion::Heading(PI / 2.0));
        }
        assert!(w.robots[0].y > 500.0, "aligned: moves");
    }

    #[test]
    fn a_carried_target_counts_in_its_zone_only() {
        let s = Scenario::default();
        let red = s.zones()[0];
        let mut w = world(
            vec![(red.cx, red.cy - red.half - 30.0, PI / 2.0)],
            vec![(red.cx, red.cy - red.half - 20.0, Colour::Red)],
            vec![],
        );
        assert!(w.pick(0, 0));
        // Outside the zone: placing drops it.
        assert_eq!(w.place(0), None);
        assert!(w.pick(0, 0));
        for _ in 0..40 {
            w.drive(0, Motion::Heading(PI / 2.0));
        }
        assert_eq!(w.sense(0).zone, Some(Colour::Red));
        assert_eq!(w.place(0), Some(Colour::Red));
        assert_eq!(w.delivered, [1, 0, 0, 0]);
        assert_eq!(w.targets[0].state, TargetState::Delivered);
    }
}
