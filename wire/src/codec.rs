//! The postcard codec with a header: magic `IK` and the protocol version.
//! Decoding never panics: bad bytes are an error value saying what was wrong.

use serde::{de::DeserializeOwned, Serialize};
use std::fmt;

/// The first two bytes of every message.
pub const MAGIC: [u8; 2] = *b"IK";
/// The third byte: bumped whenever a message's layout changes.
pub const PROTOCOL_VERSION: u8 = 7;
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

/// The bytes of a message: header, then postcard.
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    // Room for a sensor sample without growing.
    let mut out = Vec::with_capacity(160);
    out.extend_from_slice(&MAGIC);
    out.push(PROTOCOL_VERSION);
    // Serializing our own types into a Vec cannot fail.
    postcard::to_extend(msg, out).expect("postcard serialization of a wire type")
}

/// A message from received bytes: header, size and body checked, nothing trailing.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    decode_bounded(bytes, MAX_PAYLOAD)
}

/// [`decode`] with another size bound (a hub's batch holds many messages).
pub fn decode_bounded<T: DeserializeOwned>(bytes: &[u8], limit: usize) -> Result<T, DecodeError> {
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
        )
            .prop_map(|(tick, pose, t, collision, zone, carrying, ex, setup, finish)| SensorSample {
                tick,
                pose,
                target: t.map(|(id, colour, x, y)| SeenTarget { id, colour, x, y }),
                collision,
                zone,
                carrying,
                expect: ex.into_iter().map(|(sender, count)| Expect { sender, count }).collect(),
                setup: setup.map(Box::new),
                finish,
            })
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
        )
            .prop_map(|(tick, motion, pick, place, radio_sent, state, c, k, tree)| {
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
                    report: Some(Box::new(Report { counters, known: ColourSet(k) })),
                    tree,
                }
            })
    }
    fn radio() -> impl Strategy<Value = Radio> {
        (
            any::<u64>(),
            robot(),
            any::<u16>(),
            prop_oneof![
                ".{0,30}".prop_map(|s_q| RadioBody::Query { s_q }),
                (robot(), ".{0,30}", ".{0,60}").prop_map(|(querier, s_q, subtree)| RadioBody::Response {
                    querier,
                    s_q,
                    subtree
                }),
            ],
        )
            .prop_map(|(tick, sender, seq, body)| Radio { tick, sender, seq, body })
    }

    /// Field by field, NaN equal to NaN: the Debug form names every field, so
    /// a field that both sides dropped (or defaulted) shows, unlike comparing
    /// re-encodings.
    fn same<T: std::fmt::Debug>(a: &T, b: &T) -> bool {
        format!("{a:?}") == format!("{b:?}")
    }

    fn check<T: Serialize + DeserializeOwned + std::fmt::Debug>(m: &T) -> Result<(), TestCaseError> {
        let bytes = encode(m);
        let back: T = decode(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(same(m, &back), "{:?}\n{:?}", m, back);
        for cut in 0..bytes.len() {
            prop_assert!(decode::<T>(&bytes[..cut]).is_err(), "truncated at {} decoded", cut);
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]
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
        let m = Radio { tick: 1, sender: RobotId(2), seq: 0, body: RadioBody::Query { s_q: "x".into() } };
        let mut b = encode(&m);
        assert_eq!(decode::<Radio>(&b[..2]), Err(DecodeError::TooShort { len: 2 }));
        b[2] = 9;
        assert_eq!(decode::<Radio>(&b), Err(DecodeError::WrongVersion { got: 9, want: PROTOCOL_VERSION }));
        b[0] = b'X';
        assert!(matches!(decode::<Radio>(&b), Err(DecodeError::BadMagic(_))));
        let mut b = encode(&m);
        b.push(0);
        assert_eq!(decode::<Radio>(&b), Err(DecodeError::Trailing { bytes: 1 }));
    }
}
