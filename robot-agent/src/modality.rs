//! Each modality in one place (paper definitions 5-8): its T_Mod sub-tree
//! and its policies, what it does with the answer to its own query and
//! whether an overheard answer in its buffer settles a pending query. Its
//! name (`QRA`, ...) is `ikt_wire::Modality`, which the scenario and the
//! tick-0 setup carry; the leaves the trees use mean what
//! `crate::leaves` says.

use ikt_wire::Modality;

const RESPOND: &str = "<sq><c>(query_heard)<a>(respond)<e>";
const UPDATE: &str = "<sq><c>(answer_received)<a>(update)<e>";
const EAVESDROP: &str = "<sq><c>(overheard)<a>(eavesdrop)<e>";
const ALG1: &str = "<sq><c>(buffer_not_empty)<a>(eavesdrop_update)<e>";
const QUERY: &str = "<sq><c>(target_unknown)<iv><c>(querying)<e><a>(query)<e>";

/// T_Mod: the modality's sub-tree.
pub fn tree(m: Modality) -> String {
    let branches = match m {
        // QRA: answer what one knows; use a held answer; otherwise ask.
        Modality::Qra => format!("{RESPOND}<sq><c>(answer_held)<a>(use_answer)<e>{QUERY}"),
        Modality::Qru => format!("{RESPOND}{UPDATE}{QUERY}"),
        // EU (+QRU): overheard answers go to the buffer and are merged at once.
        Modality::Eu => format!("{RESPOND}{UPDATE}{EAVESDROP}{ALG1}{QUERY}"),
        // EBU (+QRU): overheard answers wait in the buffer; an unknown target
        // looks there first and queries only if it is not there.
        Modality::Ebu => format!(
            "{RESPOND}{UPDATE}{EAVESDROP}<sq><c>(target_unknown)<iv><c>(querying)<e><sl><a>(buffer_update)<a>(query)<e><e>"
        ),
    };
    format!("<st:T_Mod><pl:1>{branches}<e><e>")
}

/// What a robot does with the answer to its own query.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnAnswer {
    /// QRA: hold it and use it for the target at hand, not merged.
    Hold,
    /// QRU, EU, EBU: merge it in front of T_NK (`update`).
    Merge,
}

/// What this modality does with the answer to its own query.
pub fn on_answer(m: Modality) -> OnAnswer {
    match m {
        Modality::Qra => OnAnswer::Hold,
        Modality::Qru | Modality::Eu | Modality::Ebu => OnAnswer::Merge,
    }
}

/// Whether an overheard answer waiting in L_buffer settles a pending query
/// (`model.cancel_on_learn`): only EBU keeps them there to use later.
pub fn buffer_settles_query(m: Modality) -> bool {
    m == Modality::Ebu
}
