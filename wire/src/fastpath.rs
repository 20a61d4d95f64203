//! The two messages of every tick, sample and action, written and read by
//! hand in postcard's own layout. Through serde, postcard spent about 1 200
//! instructions a robot and tick on them (a fifth of the fast layout's
//! tick); by hand it is a fraction of that. The bytes are postcard's: the
//! codec's tests check that both ways agree on every generated message, and
//! that whatever this reader accepts, postcard decodes to the same value.
//!
//! The reader is only a shortcut: on anything unusual (the setup of tick 0,
//! a malformed byte, a length it does not trust) it gives up and the codec
//! decodes through postcard, so errors are always postcard's.

use crate::codec::Wire;
use crate::counters::Counters;
use crate::msg::{Action, Expect, Motion, Pose, Report, RobotState, SeenTarget, SensorSample, COLLISION_SENSORS};
use crate::types::{Colour, ColourSet, RobotId};

/// Appends postcard's encoding of values to a buffer.
struct Writer<'a>(&'a mut Vec<u8>);

impl Writer<'_> {
    fn varint(&mut self, mut v: u64) {
        while v >= 0x80 {
            self.0.push((v as u8) | 0x80);
            v >>= 7;
        }
        self.0.push(v as u8);
    }
    fn byte(&mut self, b: u8) {
        self.0.push(b);
    }
    fn bool(&mut self, b: bool) {
        self.0.push(b as u8);
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    /// An enum's variant index (postcard: a varint of a u32).
    fn variant(&mut self, i: usize) {
        self.varint(i as u64);
    }
    fn colour(&mut self, c: Colour) {
        self.variant(c.index());
    }
    fn option_colour(&mut self, c: Option<Colour>) {
        match c {
            None => self.byte(0),
            Some(c) => {
                self.byte(1);
                self.colour(c)
            }
        }
    }
}

/// Reads postcard's encoding; `None` is "not sure: ask postcard".
struct Reader<'a> {
    bytes: &'a [u8],
}

impl<'a> Reader<'a> {
    fn new(bytes: &'a [u8]) -> Reader<'a> {
        Reader { bytes }
    }
    /// Whether every byte was read (postcard refuses trailing bytes).
    fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let (head, rest) = self.bytes.split_first_chunk::<N>()?;
        self.bytes = rest;
        Some(*head)
    }
    fn byte(&mut self) -> Option<u8> {
        let (b, rest) = self.bytes.split_first()?;
        self.bytes = rest;
        Some(*b)
    }
    /// postcard's varint of a `bits`-wide integer, exactly as it decodes one
    /// (non-minimal forms included, a last byte over the width refused).
    fn varint(&mut self, bits: u32) -> Option<u64> {
        let max = bits.div_ceil(7);
        let mut out = 0u64;
        for i in 0..max {
            let b = self.byte()?;
            out |= u64::from(b & 0x7f) << (7 * i);
            if b & 0x80 == 0 {
                let last_max = (1u16 << (bits % 7)) - 1;
                return if i == max - 1 && u16::from(b) > last_max { None } else { Some(out) };
            }
        }
        None
    }
    fn u64(&mut self) -> Option<u64> {
        self.varint(64)
    }
    fn u32(&mut self) -> Option<u32> {
        self.varint(32).map(|v| v as u32)
    }
    fn u16(&mut self) -> Option<u16> {
        self.varint(16).map(|v| v as u16)
    }
    fn bool(&mut self) -> Option<bool> {
        match self.byte()? {
            0 => Some(false),
            1 => Some(true),
            _ => None,
        }
    }
    /// An `Option`'s tag.
    fn some(&mut self) -> Option<bool> {
        self.bool()
    }
    fn f64(&mut self) -> Option<f64> {
        self.take::<8>().map(f64::from_le_bytes)
    }
    fn f32(&mut self) -> Option<f32> {
        self.take::<4>().map(f32::from_le_bytes)
    }
    fn variant(&mut self) -> Option<usize> {
        self.u32().map(|v| v as usize)
    }
    fn colour(&mut self) -> Option<Colour> {
        Colour::ALL.get(self.variant()?).copied()
    }
    fn option_colour(&mut self) -> Option<Option<Colour>> {
        Some(if self.some()? { Some(self.colour()?) } else { None })
    }
    fn len(&mut self) -> Option<usize> {
        usize::try_from(self.u64()?).ok()
    }
    fn string(&mut self) -> Option<String> {
        let n = self.len()?;
        if n > self.bytes.len() {
            return None;
        }
        let (s, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        std::str::from_utf8(s).ok().map(str::to_owned)
    }
}

impl Wire for SensorSample {
    fn write_fast(&self, out: &mut Vec<u8>) -> bool {
        if self.setup.is_some() || self.restore.is_some() {
            return false; // once a run, or after a fault: postcard's
        }
        let mut w = Writer(out);
        w.varint(self.tick);
        w.f64(self.pose.x);
        w.f64(self.pose.y);
        w.f64(self.pose.heading);
        match &self.target {
            None => w.byte(0),
            Some(t) => {
                w.byte(1);
                w.varint(t.id.into());
                w.colour(t.colour);
                w.f64(t.x);
                w.f64(t.y);
            }
        }
        for c in self.collision {
            w.f32(c);
        }
        w.option_colour(self.zone);
        w.option_colour(self.carrying);
        w.varint(self.expect.len() as u64);
        for e in &self.expect {
            w.varint(e.sender.0.into());
            w.varint(e.count.into());
        }
        w.byte(0); // no setup
        w.bool(self.finish);
        w.varint(self.epoch.into());
        w.bool(self.checkpoint);
        w.byte(0); // no restore
        true
    }

    fn read_fast(bytes: &[u8]) -> Option<SensorSample> {
        let mut r = Reader::new(bytes);
        let tick = r.u64()?;
        let pose = Pose { x: r.f64()?, y: r.f64()?, heading: r.f64()? };
        let target = if r.some()? {
            Some(SeenTarget { id: r.u32()?, colour: r.colour()?, x: r.f64()?, y: r.f64()? })
        } else {
            None
        };
        let mut collision = [0f32; COLLISION_SENSORS];
        for c in &mut collision {
            *c = r.f32()?;
        }
        let zone = r.option_colour()?;
        let carrying = r.option_colour()?;
        let n = r.len()?;
        // Each entry takes at least two bytes: a longer count is a lie (postcard says why).
        if n > r.bytes.len() / 2 {
            return None;
        }
        let mut expect = Vec::with_capacity(n);
        for _ in 0..n {
            expect.push(Expect { sender: RobotId(r.u16()?), count: r.u16()? });
        }
        if r.some()? {
            return None; // a setup: postcard's
        }
        let finish = r.bool()?;
        let epoch = r.u32()?;
        let checkpoint = r.bool()?;
        if r.some()? {
            return None; // a restore: postcard's
        }
        r.is_empty().then_some(SensorSample {
            tick,
            pose,
            target,
            collision,
            zone,
            carrying,
            expect,
            setup: None,
            finish,
            epoch,
            checkpoint,
            restore: None,
        })
    }
}

impl Wire for Action {
    fn write_fast(&self, out: &mut Vec<u8>) -> bool {
        if self.saved.is_some() || self.distrusted.is_some() {
            return false; // a checkpoint's, or news of distrust: postcard's
        }
        let mut w = Writer(out);
        w.varint(self.tick);
        match self.motion {
            Motion::Stop => w.variant(0),
            Motion::Heading(h) => {
                w.variant(1);
                w.f64(h)
            }
        }
        match self.pick {
            None => w.byte(0),
            Some(id) => {
                w.byte(1);
                w.varint(id.into())
            }
        }
        w.bool(self.place);
        w.varint(self.radio_sent.into());
        w.variant(state_index(self.state));
        match &self.report {
            None => w.byte(0),
            Some(r) => {
                w.byte(1);
                for c in Counters::ALL {
                    w.varint((c.get)(&r.counters));
                }
                w.byte(r.known.0);
            }
        }
        match &self.tree {
            None => w.byte(0),
            Some(t) => {
                w.byte(1);
                w.varint(t.len() as u64);
                w.0.extend_from_slice(t.as_bytes());
            }
        }
        w.varint(self.epoch.into());
        w.byte(0); // nothing saved
        w.byte(0); // no one distrusted
        true
    }

    fn read_fast(bytes: &[u8]) -> Option<Action> {
        let mut r = Reader::new(bytes);
        let tick = r.u64()?;
        let motion = match r.variant()? {
            0 => Motion::Stop,
            1 => Motion::Heading(r.f64()?),
            _ => return None,
        };
        let pick = if r.some()? { Some(r.u32()?) } else { None };
        let place = r.bool()?;
        let radio_sent = r.u16()?;
        let state = *RobotState::ALL.get(r.variant()?)?;
        let report = if r.some()? {
            let mut counters = Counters::default();
            for c in Counters::ALL {
                (c.set)(&mut counters, r.u64()?);
            }
            Some(Box::new(Report { counters, known: ColourSet(r.byte()?) }))
        } else {
            None
        };
        let tree = if r.some()? { Some(r.string()?) } else { None };
        let epoch = r.u32()?;
        if r.some()? || r.byte()? != 0 {
            return None; // a checkpoint's, or distrust: postcard's
        }
        r.is_empty().then_some(Action {
            tick,
            motion,
            pick,
            place,
            radio_sent,
            state,
            report,
            tree,
            epoch,
            saved: None,
            distrusted: None,
        })
    }
}

/// The variant index serde gives a state (its declaration order).
fn state_index(s: RobotState) -> usize {
    match s {
        RobotState::RandomWalk => 0,
        RobotState::Querying => 1,
        RobotState::Responding => 2,
        RobotState::Eavesdropping => 3,
        RobotState::Carrying => 4,
        RobotState::Waiting => 5,
        RobotState::Avoiding => 6,
    }
}
