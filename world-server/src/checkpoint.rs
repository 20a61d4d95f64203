//! Checkpoints: the world's whole state at the start of a tick and every
//! robot's own part (sent with its action of that tick), in one file that is
//! either whole and right or refused with the reason.
//!
//! The file (`checkpoint.bin` in the trial folder, replaced atomically):
//! `IKTCKPT` magic, the format byte, the protocol version, the body's length
//! (u64 LE) and CRC-32, then the body in postcard. The body names the scenario
//! it belongs to (its TOML as run), so a checkpoint of another run is refused
//! by name, not loaded.

use crate::metrics::Row;
use crate::physics::{Robot, Target};
use crate::scenario::Scenario;
use crate::world::{Slot, World};
use ikt_wire::counters::Counters;
use ikt_wire::msg::{AgentCheckpoint, Expect};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

const MAGIC: &[u8; 7] = b"IKTCKPT";
/// Bumped whenever the body's layout changes.
pub const FORMAT: u8 = 3;
const HEADER: usize = 7 + 1 + 1 + 8 + 4;
/// The file's name in a trial folder.
pub const FILE: &str = "checkpoint.bin";

/// The world at the start of a tick, before its samples: everything the
/// ticks after it read (the grids and scratch are built again from it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorldState {
    tick: u64,
    robots: Vec<Robot>,
    targets: Vec<Target>,
    delivered: [u32; 4],
    radio_rng: ChaCha8Rng,
    slots: Vec<Slot>,
    expect: Vec<Vec<Expect>>,
    own: Counters,
    rows: Vec<Row>,
    completed_tick: Option<u64>,
    dead_robots: Vec<u16>,
    trees_changed: Vec<u16>,
}

impl WorldState {
    /// The tick it was taken at.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Which robots were alive then, by id.
    pub fn alive(&self) -> Vec<bool> {
        self.slots.iter().map(|s| s.alive).collect()
    }
}

/// A whole checkpoint: the world and every live robot's part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The scenario as run (TOML): a checkpoint belongs to one run.
    pub scenario: String,
    /// The epoch the run was in when it was taken.
    pub epoch: u32,
    /// The world.
    pub world: WorldState,
    /// Each robot's part, by id (None: dead at that tick).
    pub agents: Vec<Option<AgentCheckpoint>>,
}

impl World {
    /// Its state now (at the start of a tick: `Barrier` takes it there).
    pub fn save(&self) -> WorldState {
        WorldState {
            tick: self.tick,
            robots: self.phys.robots.clone(),
            targets: self.phys.targets.clone(),
            delivered: self.phys.delivered,
            radio_rng: self.radio_rng().clone(),
            slots: self.slots.clone(),
            expect: self.expect().to_vec(),
            own: self.own,
            rows: self.rows.clone(),
            completed_tick: self.completed_tick,
            dead_robots: self.dead_robots.clone(),
            trees_changed: self.trees_changed().to_vec(),
        }
    }

    /// The world of `scenario` as `state` holds it, or why the state does not
    /// fit the scenario (counts of robots, targets and rows, ids in range).
    pub fn restored(scenario: Scenario, state: WorldState) -> Result<World, Refused> {
        let mut w = World::new(scenario);
        let n = w.robots();
        let bad = |what: &str| Err(Refused::Mismatch(what.to_string()));
        if state.robots.len() != n || state.slots.len() != n || state.expect.len() != n {
            return bad("its robot count is not the scenario's");
        }
        if state.targets.len() != w.phys.targets.len() {
            return bad("its target count is not the scenario's");
        }
        if state.dead_robots.iter().chain(&state.trees_changed).any(|&i| i as usize >= n)
            || state.expect.iter().flatten().any(|e| e.sender.0 as usize >= n)
            || state.slots.iter().any(|s| s.group as usize >= w.groups.len())
        {
            return bad("it names a robot or group the scenario does not have");
        }
        if state.tick > w.scenario.ticks {
            return bad("its tick is past the scenario's end");
        }
        w.phys = w.phys.with_bodies(state.robots, state.targets, state.delivered);
        w.set_radio_rng(state.radio_rng);
        w.tick = state.tick;
        w.slots = state.slots;
        w.set_expect(state.expect);
        w.own = state.own;
        w.rows = state.rows;
        w.completed_tick = state.completed_tick;
        w.dead_robots = state.dead_robots;
        w.set_trees_changed(state.trees_changed);
        Ok(w)
    }
}

/// Why a checkpoint was refused. Nothing of a refused one is used.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Refused {
    /// The file could not be read.
    Io(String),
    /// Shorter than its header or than the length it gives.
    Truncated {
        /// Bytes there.
        have: usize,
        /// Bytes the header says.
        want: usize,
    },
    /// Not a checkpoint.
    BadMagic,
    /// Written by another format of this file.
    Format(u8),
    /// Written by another protocol version (its robots' parts would not read).
    Protocol(u8),
    /// The body's checksum does not match: a damaged file.
    Checksum,
    /// The body does not decode.
    Body(String),
    /// Another scenario's (or another seed's): the first line that differs.
    OtherScenario(String),
    /// The body does not fit its own scenario.
    Mismatch(String),
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refused::Io(e) => write!(f, "cannot read the checkpoint: {e}"),
            Refused::Truncated { have, want } => write!(f, "the checkpoint is truncated: {have} bytes of {want}"),
            Refused::BadMagic => write!(f, "not a checkpoint (no IKTCKPT header)"),
            Refused::Format(v) => write!(f, "the checkpoint is of format {v}; this build reads format {FORMAT}"),
            Refused::Protocol(v) => write!(
                f,
                "the checkpoint is of protocol version {v}; this build speaks version {}",
                ikt_wire::codec::PROTOCOL_VERSION
            ),
            Refused::Checksum => write!(f, "the checkpoint is damaged (its checksum does not match)"),
            Refused::Body(e) => write!(f, "the checkpoint does not decode: {e}"),
            Refused::OtherScenario(line) => write!(f, "the checkpoint is of another scenario: {line}"),
            Refused::Mismatch(e) => write!(f, "the checkpoint does not fit its scenario: {e}"),
        }
    }
}

impl std::error::Error for Refused {}

impl Checkpoint {
    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        // Every field is plain data: postcard to memory cannot fail.
        let body = postcard::to_allocvec(self).unwrap_or_default();
        let mut out = Vec::with_capacity(HEADER + body.len());
        out.extend_from_slice(MAGIC);
        out.push(FORMAT);
        out.push(ikt_wire::codec::PROTOCOL_VERSION);
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
        out.extend_from_slice(&body);
        out
    }

    /// A checkpoint from a file's bytes, checked for `scenario`; the reason if refused.
    pub fn from_bytes(bytes: &[u8], scenario: &Scenario) -> Result<Checkpoint, Refused> {
        if bytes.len() < HEADER {
            return Err(if bytes.starts_with(&MAGIC[..bytes.len().min(7)]) {
                Refused::Truncated { have: bytes.len(), want: HEADER }
            } else {
                Refused::BadMagic
            });
        }
        let (head, body) = bytes.split_at(HEADER);
        if &head[..7] != MAGIC {
            return Err(Refused::BadMagic);
        }
        if head[7] != FORMAT {
            return Err(Refused::Format(head[7]));
        }
        if head[8] != ikt_wire::codec::PROTOCOL_VERSION {
            return Err(Refused::Protocol(head[8]));
        }
        let len = u64::from_le_bytes(head[9..17].try_into().unwrap_or_default());
        let want = HEADER as u64 + len;
        if (bytes.len() as u64) < want {
            return Err(Refused::Truncated { have: bytes.len(), want: want as usize });
        }
        if (bytes.len() as u64) > want {
            return Err(Refused::Body(format!("{} bytes after the body", bytes.len() as u64 - want)));
        }
        let crc = u32::from_le_bytes(head[17..21].try_into().unwrap_or_default());
        if crc32fast::hash(body) != crc {
            return Err(Refused::Checksum);
        }
        let c: Checkpoint = postcard::from_bytes(body).map_err(|e| Refused::Body(e.to_string()))?;
        let ours = scenario.to_toml();
        if c.scenario != ours {
            let differs = c
                .scenario
                .lines()
                .zip(ours.lines())
                .find(|(a, b)| a != b)
                .map(|(a, b)| format!("it has `{a}` where this run has `{b}`"))
                .unwrap_or_else(|| "its scenario text is longer or shorter".into());
            return Err(Refused::OtherScenario(differs));
        }
        if c.agents.len() != scenario.robots.total() {
            return Err(Refused::Mismatch("its robot count is not the scenario's".into()));
        }
        if c.agents
            .iter()
            .enumerate()
            .any(|(i, a)| a.as_ref().is_some_and(|a| a.robot.0 as usize != i || a.tick != c.world.tick))
        {
            return Err(Refused::Mismatch("a robot's part is another robot's or another tick's".into()));
        }
        Ok(c)
    }

    /// Read and check `dir/checkpoint.bin`.
    pub fn load(dir: &Path, scenario: &Scenario) -> Result<Checkpoint, Refused> {
        let bytes = std::fs::read(dir.join(FILE)).map_err(|e| {
            let finished = e.kind() == std::io::ErrorKind::NotFound
                && std::fs::read_to_string(dir.join("summary.json")).is_ok_and(|t| t.contains("\"complete\": true"));
            Refused::Io(if finished {
                "the run finished, and a finished run keeps no checkpoint: there is nothing to resume".to_string()
            } else {
                format!("{}: {e}", dir.join(FILE).display())
            })
        })?;
        Checkpoint::from_bytes(&bytes, scenario)
    }
}

/// Write `bytes` as `dir/checkpoint.bin`, replacing the old one atomically.
pub fn write(dir: &Path, bytes: &[u8]) -> std::io::Result<()> {
    crate::results::write_atomic(&dir.join(FILE), bytes)
}

type Pending = std::sync::Arc<(std::sync::Mutex<(Option<Vec<u8>>, bool)>, std::sync::Condvar)>;

/// Writes checkpoints on a thread of its own, so that a tick never waits for
/// the disk (a file is synced before it replaces the last one). Only the
/// newest waiting checkpoint is written; dropping the writer writes what
/// waits and returns when it is on disk.
pub struct Writer {
    slot: Pending,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Writer {
    /// A writer into `dir`.
    pub fn new(dir: std::path::PathBuf) -> Writer {
        let slot: Pending = Default::default();
        let s = slot.clone();
        let thread = std::thread::spawn(move || loop {
            let (next, closed) = {
                let mut g = s.0.lock().unwrap_or_else(|e| e.into_inner());
                while g.0.is_none() && !g.1 {
                    g = s.1.wait(g).unwrap_or_else(|e| e.into_inner());
                }
                (g.0.take(), g.1)
            };
            if let Some(bytes) = next {
                if let Err(e) = write(&dir, &bytes) {
                    tracing::warn!("cannot write the checkpoint into {}: {e}", dir.display());
                }
            } else if closed {
                return;
            }
        });
        Writer { slot, thread: Some(thread) }
    }

    /// Write this checkpoint (replacing one that waits, if any).
    pub fn put(&self, bytes: Vec<u8>) {
        self.slot.0.lock().unwrap_or_else(|e| e.into_inner()).0 = Some(bytes);
        self.slot.1.notify_one();
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        self.slot.0.lock().unwrap_or_else(|e| e.into_inner()).1 = true;
        self.slot.1.notify_one();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ikt_wire::msg::{Action, Motion, RobotState};

    fn scenario(seed: u64) -> Scenario {
        let mut s = Scenario::default();
        s.robots.ignorant = 6;
        s.seed = seed;
        s.validate().unwrap();
        s
    }

    /// Tick k's actions: every robot turning and moving, some picking, some placing.
    fn actions(w: &World) -> Vec<Option<Action>> {
        let k = w.tick;
        (0..w.robots())
            .map(|i| {
                let pick = w.sample(i, false).target.map(|t| t.id).filter(|_| (k + i as u64).is_multiple_of(3));
                Some(Action {
                    motion: Motion::Heading((i as f64 * 0.9 + k as f64 * 0.013) % std::f64::consts::TAU),
                    pick,
                    place: (k + i as u64).is_multiple_of(97),
                    ..Action::idle(k, RobotState::RandomWalk)
                })
            })
            .collect()
    }

    fn checkpoint_at(s: &Scenario, ticks: u64) -> (World, Checkpoint) {
        let mut w = World::new(s.clone());
        while w.tick < ticks {
            let a = actions(&w);
            w.apply(&a);
        }
        let cp = Checkpoint { scenario: s.to_toml(), epoch: 2, world: w.save(), agents: vec![None; w.robots()] };
        (w, cp)
    }

    #[test]
    fn a_world_restored_from_its_file_goes_on_as_the_original() {
        let s = scenario(3);
        let (mut w, cp) = checkpoint_at(&s, 700);
        let back = Checkpoint::from_bytes(&cp.to_bytes(), &s).expect("its own file");
        assert_eq!(back, cp);
        let mut r = World::restored(s, back.world).expect("it fits");
        for _ in 0..900 {
            let a = actions(&w);
            w.apply(&a);
            r.apply(&a);
            assert_eq!(w.phys.robots, r.phys.robots, "tick {}", w.tick);
            assert_eq!(w.phys.targets, r.phys.targets, "tick {}", w.tick);
        }
        assert_eq!(w.rows, r.rows);
        assert_eq!(
            (0..w.robots()).map(|i| w.sample(i, false)).collect::<Vec<_>>(),
            (0..r.robots()).map(|i| r.sample(i, false)).collect::<Vec<_>>()
        );
    }

    #[test]
    fn a_damaged_truncated_or_foreign_checkpoint_is_refused_with_the_reason() {
        let s = scenario(3);
        let (_, cp) = checkpoint_at(&s, 150);
        let bytes = cp.to_bytes();
        // Every byte flipped, every cut: never loaded.
        for i in 0..bytes.len() {
            let mut b = bytes.clone();
            b[i] ^= 0x5a;
            let e = Checkpoint::from_bytes(&b, &s).expect_err("a flipped byte");
            if i >= HEADER {
                assert_eq!(e, Refused::Checksum, "byte {i}");
            }
        }
        for cut in 0..bytes.len() {
            let e = Checkpoint::from_bytes(&bytes[..cut], &s).expect_err("a cut file");
            if cut >= 7 {
                assert!(matches!(e, Refused::Truncated { .. }), "cut at {cut}: {e}");
            }
        }
        let mut b = bytes.clone();
        b[8] = b[8].wrapping_add(1);
        assert_eq!(Checkpoint::from_bytes(&b, &s), Err(Refused::Protocol(b[8])));
        let mut b = bytes.clone();
        b[7] = FORMAT + 1;
        assert!(
            Checkpoint::from_bytes(&b, &s).unwrap_err().to_string().contains(&format!("format {FORMAT}")),
            "the file's format named"
        );
        assert_eq!(Checkpoint::from_bytes(b"not a checkpoint at all....", &s), Err(Refused::BadMagic));
        // Another seed's: named by the line that differs.
        let e = Checkpoint::from_bytes(&bytes, &scenario(4)).unwrap_err();
        assert_eq!(e, Refused::OtherScenario("it has `seed = 3` where this run has `seed = 4`".into()), "{e}");
        // Well-formed, checksummed, and wrong inside: refused too.
        let mut bad = cp.clone();
        bad.agents.pop();
        assert!(matches!(Checkpoint::from_bytes(&bad.to_bytes(), &s), Err(Refused::Mismatch(_))));
        let mut bad = cp;
        bad.world.dead_robots.push(99);
        let back = Checkpoint::from_bytes(&bad.to_bytes(), &s).expect("the file itself is whole");
        assert!(matches!(World::restored(s, back.world), Err(Refused::Mismatch(_))));
    }
}
