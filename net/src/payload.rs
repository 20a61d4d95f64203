//! What a publication carries: bytes, or, between participants of one
//! process (the in-memory bus of the fast layout), the per-tick message
//! itself. Every other transport sends bytes, encoded at the publisher: a
//! robot cannot tell the difference, because decoding what was encoded gives
//! the same message (the codec's tests), and every check a receiver makes
//! after decoding it makes on a handed-over message too. What the fast layout
//! saves is the encoding and decoding of two messages per robot and tick.

use ikt_wire::codec::{decode, encode, DecodeError};
use ikt_wire::msg::{Action, Radio, SensorSample};
use std::borrow::Cow;

/// A message to publish.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    /// Encoded bytes (what arrives from a network is always this).
    Bytes(Vec<u8>),
    /// A sensor sample, not yet encoded.
    Sample(Box<SensorSample>),
    /// An action, not yet encoded.
    Action(Box<Action>),
}

/// A received message, lent to the callback.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Payload<'a> {
    /// Bytes as received: anything at all.
    Bytes(&'a [u8]),
    /// A sensor sample handed over in-process.
    Sample(&'a SensorSample),
    /// An action handed over in-process.
    Action(&'a Action),
}

impl Message {
    /// Lend it to a callback.
    pub fn payload(&self) -> Payload<'_> {
        match self {
            Message::Bytes(b) => Payload::Bytes(b),
            Message::Sample(s) => Payload::Sample(s),
            Message::Action(a) => Payload::Action(a),
        }
    }

    /// An action, taken as it is if handed over (no copy), else decoded
    /// (any bytes), as `payload().action()` would give it.
    pub fn into_action(self) -> Result<Box<Action>, DecodeError> {
        match self {
            Message::Action(a) => Ok(a),
            other => other.payload().action().map(Box::new),
        }
    }

    /// The bytes on the wire.
    pub fn into_bytes(self) -> Vec<u8> {
        match self {
            Message::Bytes(b) => b,
            Message::Sample(s) => encode(&*s),
            Message::Action(a) => encode(&*a),
        }
    }
}

/// No bytes (what is left where a message was taken out: no allocation).
impl Default for Message {
    fn default() -> Message {
        Message::Bytes(Vec::new())
    }
}

impl From<Vec<u8>> for Message {
    fn from(b: Vec<u8>) -> Message {
        Message::Bytes(b)
    }
}

impl<'a> Payload<'a> {
    /// The bytes on the wire (encoded now for a handed-over message).
    pub fn to_bytes(self) -> Cow<'a, [u8]> {
        match self {
            Payload::Bytes(b) => Cow::Borrowed(b),
            Payload::Sample(s) => Cow::Owned(encode(s)),
            Payload::Action(a) => Cow::Owned(encode(a)),
        }
    }

    /// A sensor sample: copied if handed over, else decoded (any bytes).
    pub fn sample(self) -> Result<SensorSample, DecodeError> {
        match self {
            Payload::Sample(s) => Ok(s.clone()),
            other => decode(&other.to_bytes()),
        }
    }

    /// A radio message (always bytes: radio is never handed over).
    pub fn radio(self) -> Result<Radio, DecodeError> {
        decode(&self.to_bytes())
    }

    /// An action: copied if handed over, else decoded (any bytes).
    pub fn action(self) -> Result<Action, DecodeError> {
        match self {
            Payload::Action(a) => Ok(a.clone()),
            other => decode(&other.to_bytes()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ikt_wire::msg::{Pose, RobotState, COLLISION_SENSORS};

    #[test]
    fn a_handed_over_message_reads_as_its_bytes_would() {
        let a = Action::idle(7, RobotState::Carrying);
        let typed = Message::Action(Box::new(a.clone()));
        let bytes = Message::Bytes(encode(&a));
        assert_eq!(typed.payload().action().unwrap(), a);
        assert_eq!(bytes.payload().action().unwrap(), a);
        assert_eq!(typed.payload().to_bytes(), bytes.payload().to_bytes());
        assert_eq!(typed.clone().into_bytes(), bytes.clone().into_bytes());
        // Read as the other kind: what its bytes say, an error here.
        assert!(typed.payload().sample().is_err() && bytes.payload().sample().is_err());
        // Taken whole, the same action either way; a sample is not one.
        assert_eq!(*typed.clone().into_action().unwrap(), a);
        assert_eq!(*bytes.clone().into_action().unwrap(), a);
        let sample = Message::Sample(Box::new(SensorSample {
            tick: 7,
            pose: Pose { x: 1.0, y: 2.0, heading: 0.0 },
            target: None,
            collision: [f32::INFINITY; COLLISION_SENSORS],
            zone: None,
            carrying: None,
            expect: Vec::new(),
            setup: None,
            finish: false,
            epoch: 0,
            checkpoint: false,
            restore: None,
        }));
        assert!(sample.payload().action().is_err() && sample.into_action().is_err());
        assert!(Message::default().into_action().is_err());
    }
}
