//! The modelling choices the paper leaves open, each switchable per scenario
//! (`[model]`, e.g. `--set model.responders=first`). Defaults follow the
//! paper's text where it speaks, the original simulator where it is silent;
//! the `[model]` table of docs/studies.md gives the source of each.

use serde::{Deserialize, Serialize};

/// Who pays for answering a query.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Responders {
    /// Every free knower in range answers and pauses to teach (the original).
    #[default]
    All,
    /// Every free knower in range answers, but only the one whose answer the
    /// querier takes (the lowest sender id) keeps its pause: a responder that
    /// hears a lower-id answer to the same query resumes at once.
    First,
}

/// How long a query can be answered.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QueryMode {
    /// One message: only knowers in range in the tick it is sent can answer (the original).
    #[default]
    Once,
    /// The querier repeats it every tick while it waits (`query_wait`), so a
    /// knower that comes into range later may answer. Repeats are not counted as queries.
    Open,
}

/// Who can eavesdrop an answer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Eavesdrop {
    /// Anyone in range of the responder (the original).
    #[default]
    Responder,
    /// Only a robot that also heard the query (in range of the querier too),
    /// as the proof of Proposition 1 assumes.
    Both,
}

/// How a tick's moves are resolved against each other.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionRule {
    /// Every robot moves at once, from where everyone stood at the end of
    /// the last tick: a move is made unless its body would overlap another
    /// robot where that one stood or where that one means to go (then
    /// neither moves). No id and no order decides who gets a spot.
    #[default]
    Simultaneous,
    /// Robots move one after another in id order, each seeing the moves
    /// before it: a lower id wins every contested spot (the rule before
    /// simultaneous moves, kept for comparison).
    Sequential,
}

/// A named set of defaults for the choices above. A key the scenario sets
/// itself wins over its preset's value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Today's defaults: the original release where the paper is silent.
    #[default]
    Release,
    /// The paper's definitions read literally: Definition 2 ("intercepts an
    /// ongoing query-response between u and v") and the proof of
    /// Proposition 1 ("w connected with both u and v") are `eavesdrop =
    /// "both"`; Definition 1's one responder v is `responders = "first"`
    /// (every knower in range may answer, only the answer taken pays).
    Paper,
}

impl Preset {
    /// The `[model]` keys it sets, as TOML values.
    pub fn keys(self) -> &'static [(&'static str, &'static str)] {
        match self {
            Preset::Release => &[],
            Preset::Paper => &[("eavesdrop", "both"), ("responders", "first")],
        }
    }

    /// Its name in a scenario.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Release => "release",
            Preset::Paper => "paper",
        }
    }
}

/// Every switchable modelling choice of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Model {
    /// The preset the other keys default to (a key set in the scenario wins).
    pub preset: Preset,
    /// Who pays for answering.
    pub responders: Responders,
    /// How long a query can be answered.
    pub query: QueryMode,
    /// A pending query is dropped (without the no-look penalty) as soon as the
    /// robot learns the same s_q by eavesdropping (EU) or holds it in its buffer (EBU).
    pub cancel_on_learn: bool,
    /// Who can eavesdrop an answer.
    pub eavesdrop: Eavesdrop,
    /// How a tick's moves are resolved against each other.
    pub motion: MotionRule,
    /// How a robot weighs the knowledge others send it (see `trust`).
    pub trust: crate::trust::TrustModel,
    /// `trust = "outcome" | "reputation"`: ticks from picking a target up
    /// under received knowledge to its delivery; `"corroborate"`: how long
    /// a sent subtree counts towards corroboration.
    pub trust_bound: u64,
    /// `trust = "reputation"`: the least mean reputation, in percent, whose
    /// knowledge is taken.
    pub trust_threshold: u8,
    /// `trust = "corroborate"`: distinct senders of the same subtree needed.
    pub corroborate: u8,
}

impl Default for Model {
    fn default() -> Model {
        Model {
            preset: Preset::Release,
            responders: Responders::default(),
            query: QueryMode::default(),
            cancel_on_learn: false,
            eavesdrop: Eavesdrop::default(),
            motion: MotionRule::default(),
            trust: crate::trust::TrustModel::None,
            trust_bound: 2000,
            trust_threshold: 50,
            corroborate: 2,
        }
    }
}

impl Model {
    /// Every alternative to the defaults, one key changed at a time, as
    /// `(key=value, model)`: what the sensitivity study runs.
    pub fn alternatives() -> Vec<(String, Model)> {
        let d = Model::default();
        vec![
            ("responders=first".into(), Model { responders: Responders::First, ..d }),
            ("query=open".into(), Model { query: QueryMode::Open, ..d }),
            ("cancel_on_learn=true".into(), Model { cancel_on_learn: true, ..d }),
            ("eavesdrop=both".into(), Model { eavesdrop: Eavesdrop::Both, ..d }),
            ("motion=sequential".into(), Model { motion: MotionRule::Sequential, ..d }),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alternatives_change_one_key_each() {
        let d = serde_json::to_value(Model::default()).unwrap();
        for (name, m) in Model::alternatives() {
            let v = serde_json::to_value(m).unwrap();
            let changed: Vec<&String> =
                v.as_object().unwrap().iter().filter(|(k, x)| d[k.as_str()] != **x).map(|(k, _)| k).collect();
            assert_eq!(changed.len(), 1, "{name}");
            let (key, value) = name.split_once('=').unwrap();
            assert_eq!(changed[0], key);
            assert_eq!(v[key].to_string().trim_matches('"'), value);
        }
    }
}
