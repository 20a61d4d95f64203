//! The postcard codec with a header: magic `IK` and the protocol version.
//! Decoding never panics: bad bytes are an error value saying what was wrong.

use serde::{de::DeserializeOwned, Serialize};
use std::fmt;

/// The first two bytes of every message.
pub const MAGIC: [u8; 2] = *b"IK";
/// The third byte: bumped whenever a message's layout changes.
pub const PROTOCOL_VERSION: u8 = 11;
/// The largest payload any message may have (a response carries two stringBT
/// texts of at most 64 KiB each): anything longer is refused before decoding.
pub const MAX_PAYLOAD: usize = 160 * 1024;
const HEADER: usize = 3;

/// The header of every message of this protocol version, for tests that
/// forge bytes after a valid header (no literal to bump with the version).
pub fn header_then(rest: &[u8]) -> Vec<u8> {
    let mut v = Vec::with_capacity(HEADER + rest.len());
    v.extend_from_slice(&MAGIC);
    v.push(PROTOCOL_VERSION);
    v.extend_from_slice(rest);
    v
}

#[derive(Clone, Debug, PartialEq, Eq)]
/// Why received bytes were not a message.
pub enum DecodeError {
    /// Fewer bytes than the header.
    TooShort {
        /// Bytes received.
        len: usize,
    },
    /// More bytes than any message may have.
    TooLong {
        /// Bytes received.
        len: usize,
        /// The bound for this kind of message.
        limit: usize,
    },
    /// The first two bytes are not [`MAGIC`].
    BadMagic([u8; 2]),
    /// Another protocol version.
    WrongVersion {
        /// The version received.
        got: u8,
        /// [`PROTOCOL_VERSION`].
        want: u8,
    },
    /// The body does not decode as the expected message (postcard's reason).
    Body(String),
    /// Bytes left after the message.
    Trailing {
        /// How many.
        bytes: usize,
    },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::TooShort { len } => write!(f, "payload of {len} bytes is shorter than the header"),
            DecodeError::TooLong { len, limit } => write!(f, "payload of {len} bytes is over the limit of {limit}"),
            DecodeError::BadMagic(m) => write!(f, "payload starts with {m:02x?}, not the IKT magic"),
            DecodeError::WrongVersion { got, want } => write!(f, "protocol version {got}, this build speaks {want}"),
            DecodeError::Body(e) => write!(f, "malformed body: {e}"),
            DecodeError::Trailing { bytes } => write!(f, "{bytes} bytes after the message"),
        }
    }
}

impl std::error::Error for DecodeError {}

/// A type that travels on the wire. Its bytes are always postcard's; the
/// per-tick messages (sample, action) write and read them by hand
/// (`fastpath`), the others through serde.
pub trait Wire: Serialize + DeserializeOwned {
    /// Append the body (after the header) by hand; `false`: not handled, use postcard.
    #[doc(hidden)]
    fn write_fast(&self, _out: &mut Vec<u8>) -> bool {
        false
    }
    /// Read the body by hand; `None`: not sure, use postcard (which then
    /// says what is wrong, if anything). Whatever it returns, postcard
    /// would have decoded the same bytes to.
    #[doc(hidden)]
    fn read_fast(_body: &[u8]) -> Option<Self> {
        None
    }
}

/// The bytes of a message: header, then postcard.
pub fn encode<T: Wire>(msg: &T) -> Vec<u8> {
    // Room for a sensor sample without growing.
    let mut out = Vec::with_capacity(160);
    out.extend_from_slice(&MAGIC);
    out.push(PROTOCOL_VERSION);
    if msg.write_fast(&mut out) {
        return out;
    }
    // Serializing our own types into a Vec cannot fail.
    postcard::to_extend(msg, out).expect("postcard serialization of a wire type")
}

/// A message from received bytes: header, size and body checked, nothing trailing.
pub fn decode<T: Wire>(bytes: &[u8]) -> Result<T, DecodeError> {
    decode_bounded(bytes, MAX_PAYLOAD)
}

/// [`decode`] with another size bound (a hub's batch holds many messages).
pub fn decode_bounded<T: Wire>(bytes: &[u8], limit: usize) -> Result<T, DecodeError> {
    if bytes.len() < HEADER {
        return Err(DecodeError::TooShort { len: bytes.len() });
    }
    if bytes.len() > limit {
        return Err(DecodeError::TooLong { len: bytes.len(), limit });
    }
    if bytes[..2] != MAGIC {
        return Err(DecodeError::BadMagic([bytes[0], bytes[1]]));
    }
    if bytes[2] != PROTOCOL_VERSION {
        return Err(DecodeError::WrongVersion { got: bytes[2], want: PROTOCOL_VERSION });
    }
    if let Some(msg) = T::read_fast(&bytes[HEADER..]) {
        return Ok(msg);
    }
    let (msg, rest) = postcard::take_from_bytes(&bytes[HEADER..]).map_err(|e| DecodeError::Body(e.to_string()))?;
    if !rest.is_empty() {
        return Err(DecodeError::Trailing { bytes: rest.len() });
    }
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::counters::Counters;
    use crate::msg::*;
    use crate::types::*;
    use proptest::prelude::*;

    fn colour() -> impl Strategy<Value = Colour> {
        proptest::sample::select(Colour::ALL.to_vec())
    }
    fn robot() -> impl Strategy<Value = RobotId> {
        any::<u16>().prop_map(RobotId)
    }
    fn pose() -> impl Strategy<Value = Pose> {
        (any::<f64>(), any::<f64>(), any::<f64>()).prop_map(|(x, y, heading)| Pose { x, y, heading })
    }
    fn setup() -> impl Strategy<Value = AgentSetup> {
        (
            proptest::sample::select(RobotType::ALL.to_vec()),
            proptest::sample::select(Modality::ALL.to_vec()),
            any::<u64>(),
            any::<u16>(),
            proptest::collection::vec((colour(), any::<f64>(), any::<f64>(), any::<f64>()), 0..5),
            any::<[u64; 6]>(),
        )
            .prop_map(|(robot_type, modality, seed, robots, zones, w)| AgentSetup {
                prior: robot_type.prior(),
                modality,
                seed,
                robots,
                arena: [2667.0, 2667.0],
                zones: zones.into_iter().map(|(colour, cx, cy, half)| Zone { colour, cx, cy, half }).collect(),
                comm_range: 200.0,
                collision_range: 25.0,
                query_wait: w[0],
                delivery_wait: w[1],
                no_look: w[2],
                buffer_ttl: w[3],
                qra_memory: w[4],
                walk_hold: [50, w[5]],
                avoid_turn_deg: [70.0, 79.0],
                radio_wait_ms: 1000,
                radio_cell: 200.0,
                hearing_margin: 4.0,
                model: Default::default(),
                conduct: [
                    crate::trust::Conduct::Honest,
                    crate::trust::Conduct::Liar,
                    crate::trust::Conduct::Spammer,
                    crate::trust::Conduct::Silent,
                ][(seed % 4) as usize],
            })
    }
    fn sample() -> impl Strategy<Value = SensorSample> {
        (
            any::<u64>(),
            pose(),
            proptest::option::of((any::<u32>(), colour(), any::<f64>(), any::<f64>())),
            any::<[f32; 8]>(),
            proptest::option::of(colour()),
            proptest::option::of(colour()),
            proptest::collection::vec((robot(), any::<u16>()), 0..10),
            proptest::option::of(setup()),
            any::<bool>(),
            (any::<u32>(), any::<bool>(), proptest::option::of(restore())),
        )
            .prop_map(
                |(tick, pose, t, collision, zone, carrying, ex, setup, finish, (epoch, checkpoint, restore))| {
                    SensorSample {
                        tick,
                        pose,
                        target: t.map(|(id, colour, x, y)| SeenTarget { id, colour, x, y }),
                        collision,
                        zone,
                        carrying,
                        expect: ex.into_iter().map(|(sender, count)| Expect { sender, count }).collect(),
                        setup: setup.map(Box::new),
                        finish,
                        epoch,
                        checkpoint,
                        restore: restore.map(Box::new),
                    }
                },
            )
    }
    fn saved() -> impl Strategy<Value = AgentCheckpoint> {
        (robot(), any::<u64>(), proptest::collection::vec(any::<u8>(), 0..40))
            .prop_map(|(robot, tick, state)| AgentCheckpoint { robot, tick, state })
    }
    fn restore() -> impl Strategy<Value = Restore> {
        prop_oneof![Just(Restore::Fresh), saved().prop_map(Restore::From)]
    }
    fn action() -> impl Strategy<Value = Action> {
        (
            any::<u64>(),
            prop_oneof![Just(Motion::Stop), any::<f64>().prop_map(Motion::Heading)],
            proptest::option::of(any::<u32>()),
            any::<bool>(),
            any::<u16>(),
            proptest::sample::select(RobotState::ALL.to_vec()),
            proptest::collection::vec(any::<u64>(), Counters::ALL.len()),
            any::<u8>(),
            proptest::option::of(".{0,40}"),
            any::<bool>(),
            (
                any::<u32>(),
                proptest::option::of(saved()),
                proptest::option::of(proptest::collection::vec(robot(), 0..3).prop_map(Vec::into_boxed_slice)),
            ),
        )
            .prop_map(
                |(
                    tick,
                    motion,
                    pick,
                    place,
                    radio_sent,
                    state,
                    c,
                    k,
                    tree,
                    with_report,
                    (epoch, saved, distrusted),
                )| {
                    let mut counters = Counters::default();
                    for (e, v) in Counters::ALL.iter().zip(c) {
                        (e.set)(&mut counters, v);
                    }
                    Action {
                        tick,
                        motion,
                        pick,
                        place,
                        radio_sent,
                        state,
                        report: with_report.then(|| Box::new(Report { counters, known: ColourSet(k) })),
                        tree,
                        epoch,
                        saved: saved.map(Box::new),
                        distrusted,
                    }
                },
            )
    }
    fn radio() -> impl Strategy<Value = Radio> {
        (
            any::<u64>(),
            robot(),
            any::<u16>(),
            any::<u32>(),
            prop_oneof![
                ".{0,30}".prop_map(|s_q| RadioBody::Query { s_q }),
                (robot(), ".{0,30}", ".{0,60}").prop_map(|(querier, s_q, subtree)| RadioBody::Response {
                    querier,
                    s_q,
                    subtree
                }),
            ],
        )
            .prop_map(|(tick, sender, seq, epoch, body)| Radio { tick, sender, seq, epoch, body })
    }

    /// Field by field, NaN equal to NaN: the Debug form names every field, so
    /// a field that both sides dropped (or defaulted) shows, unlike comparing
    /// re-encodings.
    fn same<T: std::fmt::Debug>(a: &T, b: &T) -> bool {
        format!("{a:?}") == format!("{b:?}")
    }

    fn check<T: Wire + std::fmt::Debug>(m: &T) -> Result<(), TestCaseError> {
        let bytes = encode(m);
        let back: T = decode(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(same(m, &back), "{:?}\n{:?}", m, back);
        for cut in 0..bytes.len() {
            prop_assert!(decode::<T>(&bytes[..cut]).is_err(), "truncated at {} decoded", cut);
        }
        Ok(())
    }

    /// The body as postcard alone writes it.
    fn postcard_body<T: Serialize>(m: &T) -> Vec<u8> {
        postcard::to_allocvec(m).unwrap()
    }

    /// What postcard alone makes of a body (all of it, nothing trailing).
    fn postcard_read<T: DeserializeOwned>(body: &[u8]) -> Option<T> {
        match postcard::take_from_bytes::<T>(body) {
            Ok((v, [])) => Some(v),
            _ => None,
        }
    }

    /// The hand-written path agrees with postcard on `m` and on `bytes` (any
    /// body): it writes postcard's bytes, reads back what it wrote (unless
    /// the message is one it leaves to postcard), and whatever it reads,
    /// postcard reads the same.
    fn agrees<T: Wire + std::fmt::Debug>(m: &T, handled: bool, bytes: &[u8]) -> Result<(), TestCaseError> {
        let ours = encode(m);
        prop_assert_eq!(&ours[HEADER..], &postcard_body(m)[..], "hand-written bytes differ from postcard's");
        let back = T::read_fast(&ours[HEADER..]);
        prop_assert_eq!(back.is_some(), handled, "the hand-written reader took {:?}", back);
        if let Some(back) = back {
            prop_assert!(same(m, &back), "{:?}\n{:?}", m, back);
        }
        if let Some(v) = T::read_fast(bytes) {
            let p: Option<T> = postcard_read(bytes);
            prop_assert!(p.as_ref().is_some_and(|p| same(p, &v)), "hand: {:?}\npostcard: {:?}", v, p);
        }
        Ok(())
    }

    /// `body` with the byte at `at` replaced, or cut there.
    fn mangle(mut body: Vec<u8>, at: prop::sample::Index, byte: u8, cut: bool) -> Vec<u8> {
        if body.is_empty() {
            return body;
        }
        let i = at.index(body.len());
        if cut {
            body.truncate(i);
        } else {
            body[i] = byte;
        }
        body
    }

    #[test]
    fn the_hand_written_reader_takes_postcards_non_minimal_varints_and_refuses_wide_ones() {
        let s = SensorSample {
            tick: 0,
            pose: Pose::default(),
            target: None,
            collision: [f32::INFINITY; COLLISION_SENSORS],
            zone: None,
            carrying: Some(Colour::Blue),
            expect: vec![Expect { sender: RobotId(300), count: 1 }],
            setup: None,
            finish: false,
            epoch: 0,
            checkpoint: false,
            restore: None,
        };
        let body = postcard_body(&s);
        assert_eq!(body[0], 0);
        // tick 0 as two bytes: postcard accepts it, and so must the shortcut.
        let mut long = vec![0x80, 0x00];
        long.extend_from_slice(&body[1..]);
        assert!(same(&SensorSample::read_fast(&long).unwrap(), &s));
        assert!(same(&postcard_read::<SensorSample>(&long).unwrap(), &s));
        // An 11-byte varint for a u64, or a u16 (the sender) whose third byte is over 16 bits: refused by both.
        let mut wide = vec![0x80; 10];
        wide.push(0x00);
        wide.extend_from_slice(&body[1..]);
        assert!(SensorSample::read_fast(&wide).is_none() && postcard_read::<SensorSample>(&wide).is_none());
        let at = body.len() - 9; // expect: len, sender (2 bytes), count; setup tag, finish, epoch, checkpoint, restore tag
        assert_eq!(&body[at..at + 3], &[1, 0xac, 0x02]);
        let mut wide = body[..at + 1].to_vec();
        wide.extend_from_slice(&[0xff, 0xff, 0x04]);
        wide.extend_from_slice(&body[at + 3..]);
        assert!(SensorSample::read_fast(&wide).is_none() && postcard_read::<SensorSample>(&wide).is_none());
        let mut edge = body[..at + 1].to_vec();
        edge.extend_from_slice(&[0xff, 0xff, 0x03]);
        edge.extend_from_slice(&body[at + 3..]);
        let e = SensorSample::read_fast(&edge).unwrap();
        assert_eq!(e.expect[0].sender, RobotId(u16::MAX));
        assert!(same(&postcard_read::<SensorSample>(&edge).unwrap(), &e));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]
        #[test]
        fn samples_by_hand_are_postcards(
            m in sample(), at in any::<prop::sample::Index>(), byte in any::<u8>(), cut in any::<bool>(),
        ) {
            let body = mangle(postcard_body(&m), at, byte, cut);
            agrees(&m, m.setup.is_none() && m.restore.is_none(), &body)?;
        }
        #[test]
        fn actions_by_hand_are_postcards(
            m in action(), at in any::<prop::sample::Index>(), byte in any::<u8>(), cut in any::<bool>(),
        ) {
            let body = mangle(postcard_body(&m), at, byte, cut);
            agrees(&m, m.saved.is_none() && m.distrusted.is_none(), &body)?;
        }
        #[test]
        fn any_body_the_hand_written_reader_takes_postcard_reads_the_same(
            s in sample(), a in action(), bytes in proptest::collection::vec(any::<u8>(), 0..200),
        ) {
            agrees(&s, s.setup.is_none() && s.restore.is_none(), &bytes)?;
            agrees(&a, a.saved.is_none() && a.distrusted.is_none(), &bytes)?;
        }
        #[test]
        fn sample_round_trip(m in sample()) { check(&m)?; }
        #[test]
        fn action_round_trip(m in action()) { check(&m)?; }
        #[test]
        fn radio_round_trip(m in radio()) { check(&m)?; }

        #[test]
        fn corrupted_payloads_never_panic(m in radio(), at in any::<prop::sample::Index>(), byte in any::<u8>()) {
            let mut bytes = encode(&m);
            let i = at.index(bytes.len());
            bytes[i] = byte;
            // Either an error, or some valid message: never a panic.
            let _ = decode::<Radio>(&bytes);
            let _ = decode::<SensorSample>(&bytes);
            let _ = decode::<Action>(&bytes);
            if i < 3 && byte != encode(&m)[i] {
                prop_assert!(decode::<Radio>(&bytes).is_err());
            }
        }

        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = decode::<Radio>(&bytes);
            let _ = decode::<SensorSample>(&bytes);
            let _ = decode::<Action>(&bytes);
        }
    }

    #[test]
    fn header_errors_name_what_is_wrong() {
        let m = Radio { epoch: 0, tick: 1, sender: RobotId(2), seq: 0, body: RadioBody::Query { s_q: "x".into() } };
        let mut b = encode(&m);
        assert_eq!(decode::<Radio>(&b[..2]), Err(DecodeError::TooShort { len: 2 }));
        let other = PROTOCOL_VERSION.wrapping_add(1);
        b[2] = other;
        assert_eq!(decode::<Radio>(&b), Err(DecodeError::WrongVersion { got: other, want: PROTOCOL_VERSION }));
        b[0] = b'X';
        assert!(matches!(decode::<Radio>(&b), Err(DecodeError::BadMagic(_))));
        let mut b = encode(&m);
        b.push(0);
        assert_eq!(decode::<Radio>(&b), Err(DecodeError::Trailing { bytes: 1 }));
    }
}
