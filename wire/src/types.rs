//! Small value types used everywhere: robot ids, colours, modalities, robot types.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A robot's index in its run, 0-based. Robots are ticked and applied in this order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct RobotId(pub u16);

impl fmt::Display for RobotId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A host hub (`ikt host`): named by the first robot id it serves, so hubs
/// with disjoint robot ranges never share an id.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct HubId(pub u16);

impl fmt::Display for HubId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// The four target colours of the paper, each with its own collection zone.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Colour {
    /// Red.
    Red,
    /// Green.
    Green,
    /// Yellow.
    Yellow,
    /// Blue.
    Blue,
}

impl Colour {
    /// Every colour, in index order.
    pub const ALL: [Colour; 4] = [Colour::Red, Colour::Green, Colour::Yellow, Colour::Blue];

    /// 0 to 3, in [`Colour::ALL`] order.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name in scenario files and leaf names.
    pub fn name(self) -> &'static str {
        match self {
            Colour::Red => "red",
            Colour::Green => "green",
            Colour::Yellow => "yellow",
            Colour::Blue => "blue",
        }
    }

    /// The colour with this name.
    pub fn from_name(s: &str) -> Option<Colour> {
        Colour::ALL.into_iter().find(|c| c.name() == s)
    }
}

impl fmt::Display for Colour {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A set of colours as a bit mask (bit i = `Colour::ALL[i]`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ColourSet(pub u8);

impl ColourSet {
    /// Whether `c` is in the set.
    pub fn contains(self, c: Colour) -> bool {
        self.0 & (1 << c.index()) != 0
    }
    /// Add `c`.
    pub fn insert(&mut self, c: Colour) {
        self.0 |= 1 << c.index();
    }
    /// How many colours (the knowledge level).
    pub fn len(self) -> usize {
        (self.0 & 0x0f).count_ones() as usize
    }
    /// No colour at all.
    pub fn is_empty(self) -> bool {
        self.len() == 0
    }
    /// The colours, in index order.
    pub fn iter(self) -> impl Iterator<Item = Colour> {
        Colour::ALL.into_iter().filter(move |c| self.contains(*c))
    }
}

/// The knowledge-transfer modality of a group (paper definitions 5-8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Modality {
    /// query-response-action: use the answer for the target at hand, keep nothing.
    #[serde(rename = "QRA")]
    Qra,
    /// query-response-update: merge the answer into T_NK.
    #[serde(rename = "QRU")]
    Qru,
    /// eavesdrop-update (+QRU): merge every overheard unknown item at once.
    #[serde(rename = "EU")]
    Eu,
    /// eavesdrop-buffer-update (+QRU): keep overheard items t_m ticks, merge on need.
    #[serde(rename = "EBU")]
    Ebu,
}

impl Modality {
    /// Every modality, in the paper's order.
    pub const ALL: [Modality; 4] = [Modality::Qra, Modality::Qru, Modality::Eu, Modality::Ebu];
    /// The name in scenario files (`QRA`, `QRU`, `EU`, `EBU`).
    pub fn name(self) -> &'static str {
        match self {
            Modality::Qra => "QRA",
            Modality::Qru => "QRU",
            Modality::Eu => "EU",
            Modality::Ebu => "EBU",
        }
    }
}

impl fmt::Display for Modality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Modality {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Modality::ALL.into_iter().find(|m| m.name().eq_ignore_ascii_case(s)).ok_or_else(|| {
            let names: Vec<&str> = Modality::ALL.iter().map(|m| m.name()).collect();
            format!("unknown modality {s:?} (expected one of {})", names.join(", "))
        })
    }
}

/// Robot types of the paper: what prior knowledge a robot starts with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RobotType {
    /// Knows no colour.
    Ignorant,
    /// Knows every colour.
    Multi,
    /// Knows red.
    Red,
    /// Knows green.
    Green,
    /// Knows yellow.
    Yellow,
    /// Knows blue.
    Blue,
}

impl RobotType {
    /// Every type, in the order robot ids are given out.
    pub const ALL: [RobotType; 6] =
        [RobotType::Ignorant, RobotType::Multi, RobotType::Red, RobotType::Green, RobotType::Yellow, RobotType::Blue];

    /// The name in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            RobotType::Ignorant => "ignorant",
            RobotType::Multi => "multi",
            RobotType::Red => "red",
            RobotType::Green => "green",
            RobotType::Yellow => "yellow",
            RobotType::Blue => "blue",
        }
    }

    /// What a robot of this type is told it knows (tick 0's setup).
    pub fn prior(self) -> crate::msg::Prior {
        crate::msg::Prior::Colours(self.prior_knowledge())
    }

    /// The colours this type knows before the mission starts.
    pub fn prior_knowledge(self) -> ColourSet {
        match self {
            RobotType::Ignorant => ColourSet(0),
            RobotType::Multi => ColourSet(0x0f),
            RobotType::Red => ColourSet(1 << Colour::Red.index()),
            RobotType::Green => ColourSet(1 << Colour::Green.index()),
            RobotType::Yellow => ColourSet(1 << Colour::Yellow.index()),
            RobotType::Blue => ColourSet(1 << Colour::Blue.index()),
        }
    }
}

impl FromStr for RobotType {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        RobotType::ALL.into_iter().find(|t| t.name().eq_ignore_ascii_case(s)).ok_or_else(|| {
            let names: Vec<&str> = RobotType::ALL.iter().map(|t| t.name()).collect();
            format!("unknown robot type {s:?} (expected one of {})", names.join(", "))
        })
    }
}

impl fmt::Display for RobotType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
