//! What a host hub (`ikt host`) and the world say to each other: batches of
//! the messages robots and the world would otherwise exchange one by one.
//!
//! Up (`hub/<h>/up`): the hub's robots' presence, radio and actions, in the
//! order the hub received them. Down (`hub/<h>/down`): the radio of robots on
//! other hosts, then the samples of the hub's robots. Every inner payload is
//! the bytes a robot or the world sent, unchanged: the hub republishes them
//! on their own keys, so a robot cannot tell a hub from the world.
//!
//! A batch is cut into chunks under [`MAX_BATCH`]; each chunk stands alone
//! (no reassembly), and one link keeps their order.

use crate::cells::Cell;
use crate::codec::{self, DecodeError, MAX_PAYLOAD};
use crate::keys::{Key, RadioKind};
use crate::types::{HubId, RobotId};
use serde::{Deserialize, Serialize};
use serde_bytes::ByteBuf;
use std::fmt;

/// The largest chunk (bytes, header included). An item's payload is at most
/// [`MAX_PAYLOAD`], so one item always fits; a chunk holds a few of the largest.
pub const MAX_BATCH: usize = 4 * MAX_PAYLOAD;

/// Encoded overhead of one item beyond its payload (tag, ids, cell, length): a bound, not exact.
const ITEM_OVERHEAD: usize = 32;
/// Header and `hub` field of a chunk: a bound.
const CHUNK_OVERHEAD: usize = 16;

/// The robots a hub speaks for: `first..=last`. The hub's id is its first
/// robot. Written `first-last` (`0-19`) on the command line, in a hub
/// certificate's common name (`ikt-hub-0-19`) and in the summary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "RawRange")]
pub struct HubRange {
    first: RobotId,
    last: RobotId,
}

/// A range as it arrives, checked before it becomes a [`HubRange`] (a
/// received range whose first robot is after its last does not decode).
#[derive(Deserialize)]
struct RawRange {
    first: RobotId,
    last: RobotId,
}

impl TryFrom<RawRange> for HubRange {
    type Error = String;
    fn try_from(r: RawRange) -> Result<HubRange, String> {
        HubRange::new(r.first.0, r.last.0)
    }
}

impl HubRange {
    /// `first..=last`, or why not.
    pub fn new(first: u16, last: u16) -> Result<HubRange, String> {
        if first > last {
            return Err(format!("hub range {first}-{last}: the first robot is after the last"));
        }
        Ok(HubRange { first: RobotId(first), last: RobotId(last) })
    }
    /// The hub's id (its first robot).
    pub fn hub(self) -> HubId {
        HubId(self.first.0)
    }
    /// Its first robot.
    pub fn first(self) -> RobotId {
        self.first
    }
    /// Its last robot.
    pub fn last(self) -> RobotId {
        self.last
    }
    /// Does it speak for `r`?
    pub fn contains(self, r: RobotId) -> bool {
        self.first <= r && r <= self.last
    }
    /// Do the two share a robot?
    pub fn overlaps(self, o: HubRange) -> bool {
        self.first <= o.last && o.first <= self.last
    }
    /// How many robots.
    pub fn len(self) -> usize {
        (self.last.0 - self.first.0) as usize + 1
    }
    /// Never empty (a range has at least its first robot); for clippy's sake.
    pub fn is_empty(self) -> bool {
        false
    }
    /// The ids, in order.
    pub fn robots(self) -> impl Iterator<Item = RobotId> {
        (self.first.0..=self.last.0).map(RobotId)
    }
    /// Ranges from `0-9,10-19` (commas; a lone id `7` is `7-7`), refused
    /// with the reason when one is malformed or two overlap.
    pub fn parse_list(text: &str) -> Result<Vec<HubRange>, String> {
        let mut v: Vec<HubRange> = text.split(',').map(|p| p.trim().parse()).collect::<Result<_, _>>()?;
        v.sort();
        for w in v.windows(2) {
            if w[0].overlaps(w[1]) {
                return Err(format!("hub ranges {} and {} overlap", w[0], w[1]));
            }
        }
        Ok(v)
    }
}

impl fmt::Display for HubRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}-{}", self.first, self.last)
    }
}

impl std::str::FromStr for HubRange {
    type Err = String;
    fn from_str(s: &str) -> Result<HubRange, String> {
        let num = |t: &str| t.trim().parse::<u16>().map_err(|_| format!("hub range {s:?}: {t:?} is not a robot id"));
        match s.split_once('-') {
            Some((a, b)) => HubRange::new(num(a)?, num(b)?),
            None => {
                let a = num(s)?;
                HubRange::new(a, a)
            }
        }
    }
}

/// What the world refused from one hub, by reason (`summary.json`'s `hubs`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct HubRefusals {
    /// Chunks that did not decode, or named another hub than their key.
    pub bad_chunks: u64,
    /// Claims of a range that is not the hub's (another's, overlapping, or not the planned one).
    pub bad_claims: u64,
    /// Items naming a robot outside the hub's range (another hub's robots).
    pub foreign_robots: u64,
    /// Items naming a robot id at or above the run's robot count.
    pub unknown_robots: u64,
    /// Items for a robot of its range that it had not reported present (or had reported gone).
    pub not_present: u64,
    /// Radio past the forwarding caps (per robot, per hub and tick), not forwarded.
    pub over_cap: u64,
}

impl HubRefusals {
    /// Everything refused.
    pub fn total(&self) -> u64 {
        self.bad_chunks + self.bad_claims + self.foreign_robots + self.unknown_robots + self.not_present + self.over_cap
    }
}

/// Which radio key a message came on (the parts of `Key::Radio`), serialisable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RadioKey {
    /// `true` for a response, `false` for a query.
    pub response: bool,
    /// The cell the key names.
    pub cell: Cell,
    /// The sender the key names.
    pub sender: RobotId,
}

impl RadioKey {
    /// From the parts of a radio key.
    pub fn new(kind: RadioKind, cell: Cell, sender: RobotId) -> RadioKey {
        RadioKey { response: kind == RadioKind::Response, cell, sender }
    }
    /// The parts of a radio key (`None` for any other key).
    pub fn of(key: Key) -> Option<RadioKey> {
        match key {
            Key::Radio { kind, cell, sender } => Some(RadioKey::new(kind, cell, sender)),
            _ => None,
        }
    }
    /// The radio key these parts make.
    pub fn key(self) -> Key {
        Key::Radio { kind: self.kind(), cell: self.cell, sender: self.sender }
    }
    /// The kind of message.
    pub fn kind(self) -> RadioKind {
        if self.response {
            RadioKind::Response
        } else {
            RadioKind::Query
        }
    }
}

/// One thing a hub tells the world.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Up {
    /// The robots this hub speaks for (first in its first chunk; its first
    /// robot must be the chunk's hub). The world holds it to that range.
    Claim(HubRange),
    /// The robot's liveliness token appeared at the hub.
    Present(RobotId),
    /// It went (the robot's process ended or its link broke).
    Gone(RobotId),
    /// The robot's action, as it sent it.
    Act(RobotId, ByteBuf),
    /// A radio message of one of the hub's robots, as it sent it.
    Radio(RadioKey, ByteBuf),
}

/// One thing the world tells a hub.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Down {
    /// A radio message of a robot behind another hub.
    Radio(RadioKey, ByteBuf),
    /// A robot's sample, as the world built it.
    Sense(RobotId, ByteBuf),
}

/// A chunk of a hub's batch to the world.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct UpChunk {
    /// The hub that sent it (must match the key it came on).
    pub hub: HubId,
    /// Items in the order the hub received them.
    pub items: Vec<Up>,
}

/// A chunk of the world's batch to one hub.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DownChunk {
    /// Items in the order the hub is to republish them.
    pub items: Vec<Down>,
}

impl codec::Wire for UpChunk {}
impl codec::Wire for DownChunk {}

/// The encoded size bound of an item with a payload of `len` bytes.
pub fn item_size(len: usize) -> usize {
    len + ITEM_OVERHEAD
}

/// Cut `items` into chunks of at most [`MAX_BATCH`] bytes each (in order) and
/// encode each with `wrap`. An item whose payload alone is over [`MAX_PAYLOAD`]
/// is dropped and counted in the second value (no receiver would take it).
pub fn chunks<I, C: codec::Wire>(
    items: Vec<I>,
    payload_len: impl Fn(&I) -> usize,
    wrap: impl Fn(Vec<I>) -> C,
) -> (Vec<Vec<u8>>, usize) {
    let mut out = Vec::new();
    let mut dropped = 0;
    let mut cur = Vec::new();
    let mut size = CHUNK_OVERHEAD;
    for it in items {
        let len = payload_len(&it);
        if len > MAX_PAYLOAD {
            dropped += 1;
            continue;
        }
        if !cur.is_empty() && size + item_size(len) > MAX_BATCH {
            out.push(codec::encode(&wrap(std::mem::take(&mut cur))));
            size = CHUNK_OVERHEAD;
        }
        size += item_size(len);
        cur.push(it);
    }
    if !cur.is_empty() {
        out.push(codec::encode(&wrap(cur)));
    }
    (out, dropped)
}

/// The payload length of an up item (0 for presence).
pub fn up_len(u: &Up) -> usize {
    match u {
        Up::Claim(_) | Up::Present(_) | Up::Gone(_) => 0,
        Up::Act(_, b) | Up::Radio(_, b) => b.len(),
    }
}

/// The payload length of a down item.
pub fn down_len(d: &Down) -> usize {
    match d {
        Down::Radio(_, b) | Down::Sense(_, b) => b.len(),
    }
}

/// An up chunk from received bytes (never panics).
pub fn decode_up(bytes: &[u8]) -> Result<UpChunk, DecodeError> {
    codec::decode_bounded(bytes, MAX_BATCH)
}

/// A down chunk from received bytes (never panics).
pub fn decode_down(bytes: &[u8]) -> Result<DownChunk, DecodeError> {
    codec::decode_bounded(bytes, MAX_BATCH)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn act(r: u16, len: usize) -> Up {
        Up::Act(RobotId(r), ByteBuf::from(vec![r as u8; len]))
    }

    #[test]
    fn chunks_keep_order_stay_under_the_bound_and_round_trip() {
        let items: Vec<Up> = (0..40u16).map(|r| act(r, if r % 7 == 0 { MAX_PAYLOAD } else { 1000 })).collect();
        let (enc, dropped) = chunks(items.clone(), up_len, |items| UpChunk { hub: HubId(3), items });
        assert_eq!(dropped, 0);
        assert!(enc.len() > 1, "40 items with six of the largest need several chunks");
        let mut back = Vec::new();
        for c in &enc {
            assert!(c.len() <= MAX_BATCH, "{} bytes", c.len());
            let c = decode_up(c).unwrap();
            assert_eq!(c.hub, HubId(3));
            back.extend(c.items);
        }
        assert_eq!(back, items);
    }

    #[test]
    fn an_item_over_the_payload_bound_is_dropped_and_counted() {
        let items = vec![act(1, 10), act(2, MAX_PAYLOAD + 1), act(3, 10)];
        let (enc, dropped) = chunks(items, up_len, |items| UpChunk { hub: HubId(0), items });
        assert_eq!(dropped, 1);
        let c = decode_up(&enc[0]).unwrap();
        assert_eq!(c.items, vec![act(1, 10), act(3, 10)]);
        let (enc, _) = chunks(Vec::<Up>::new(), up_len, |items| UpChunk { hub: HubId(0), items });
        assert!(enc.is_empty(), "nothing to say sends nothing");
    }

    #[test]
    fn hub_ranges_parse_print_and_refuse_overlaps() {
        let v = HubRange::parse_list("10-19, 0-9,20").unwrap();
        assert_eq!(v.iter().map(|r| r.to_string()).collect::<Vec<_>>(), ["0-9", "10-19", "20-20"]);
        assert_eq!(v[1].hub(), HubId(10));
        assert!(v[1].contains(RobotId(19)) && !v[1].contains(RobotId(20)) && !v[1].contains(RobotId(9)));
        assert_eq!(v[0].len(), 10);
        let e = HubRange::parse_list("0-9,5-12").unwrap_err();
        assert!(e.contains("0-9 and 5-12 overlap"), "{e}");
        assert!(HubRange::parse_list("9-0").unwrap_err().contains("after the last"));
        assert!(HubRange::parse_list("a-3").unwrap_err().contains("not a robot id"));
        assert!(HubRange::parse_list("").is_err());
        // From the wire: an inverted range does not decode.
        let ok = codec::encode(&UpChunk { hub: HubId(3), items: vec![Up::Claim(HubRange::new(3, 5).unwrap())] });
        assert!(decode_up(&ok).is_ok());
        let mut bad = ok.clone();
        let n = bad.len();
        bad.swap(n - 1, n - 2); // last and first (single-byte varints) swapped: 5-3
        assert!(decode_up(&bad).is_err(), "{bad:?}");
    }

    #[test]
    fn garbage_and_oversized_chunks_are_errors() {
        assert!(decode_up(&crate::codec::header_then(b"\xff\xff\xff")).is_err());
        assert!(decode_down(&[]).is_err());
        let mut big = codec::encode(&DownChunk { items: vec![] });
        big.resize(MAX_BATCH + 1, 0);
        assert_eq!(decode_down(&big), Err(DecodeError::TooLong { len: MAX_BATCH + 1, limit: MAX_BATCH }));
    }
}
