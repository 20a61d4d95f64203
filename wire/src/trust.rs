//! Whom to believe: how a robot behaves as an informant (`conduct`, per
//! robot group) and how a robot weighs what others tell it (`[model] trust`).
//! Knowledge that passes every check of received knowledge can still be
//! wrong; these choices let a study ask what that costs and what helps.

use serde::{Deserialize, Serialize};

/// How a robot answers queries (`[[robots.group]] conduct`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Conduct {
    /// Answers what it knows with what it knows.
    #[default]
    Honest,
    /// Answers a query it could answer with a well-formed subtree that takes
    /// the colour to another colour's zone (which one: a function of the
    /// seed, its id and the colour). Its own foraging is honest.
    Liar,
    /// Answers every query it hears, known or not, every tick, with such a
    /// wrong subtree, and never pauses to teach.
    Spammer,
    /// Hears queries, never answers.
    Silent,
}

impl Conduct {
    /// Misleading: what it sends is wrong.
    pub fn misleads(self) -> bool {
        matches!(self, Conduct::Liar | Conduct::Spammer)
    }
}

/// How a robot weighs the knowledge others send it (`[model] trust`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrustModel {
    /// Everything that passes the checks of received knowledge is taken (the paper).
    #[default]
    None,
    /// A robot that used received knowledge for colour c and then puts a
    /// c target down outside c's zone, or does not deliver within
    /// `trust_bound` ticks of picking it up, reverts that update and takes
    /// nothing more from its source.
    Outcome,
    /// The same outcomes kept as a Beta(1, 1) reputation per peer (successes,
    /// failures); a peer's knowledge is taken while its mean is at least
    /// `trust_threshold` percent, and of overheard answers for one s_q in a
    /// tick the best-reputed responder's.
    Reputation,
    /// A subtree for s_q is taken (asked for or overheard) only once
    /// `corroborate` distinct robots sent that same subtree within
    /// `trust_bound` ticks.
    Corroborate,
}

impl TrustModel {
    /// Every model, in documentation order.
    pub const ALL: [TrustModel; 4] =
        [TrustModel::None, TrustModel::Outcome, TrustModel::Reputation, TrustModel::Corroborate];

    /// Its name in a scenario.
    pub fn name(self) -> &'static str {
        match self {
            TrustModel::None => "none",
            TrustModel::Outcome => "outcome",
            TrustModel::Reputation => "reputation",
            TrustModel::Corroborate => "corroborate",
        }
    }

    /// Whether it judges a source by what its knowledge did.
    pub fn verifies_outcomes(self) -> bool {
        matches!(self, TrustModel::Outcome | TrustModel::Reputation)
    }
}

/// At most this many peers a robot stops believing are reported (an action
/// naming more is refused by the world).
pub const MAX_DISTRUSTED: usize = 64;
