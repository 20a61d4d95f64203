//! The initial T_ikt of every robot type, written in stringBT.
//!
//! T_ikt     = Parallel(T_Control, T_Mod)
//! T_Control = Selector(T_C, T_CK, T_PK, T_NK, T_F)
//! T_C  (critical): wait while a wait timer runs; avoid collisions.
//! T_CK (common):   place the carried target in its zone; else carry it there.
//! T_PK (prior):    one item per colour the type knows.
//! T_NK (new):      empty; merged knowledge goes in front.
//! T_F  (fallback): random walk.
//! T_Mod: the modality's sub-tree (pre-coded per modality, as in the paper).

use ikt_bt::knowledge::Item;
use ikt_bt::stringbt;
use ikt_wire::{Modality, RobotType};

const T_C: &str = "<st:T_C><sl><sq><c>(waiting)<a>(wait)<e><sq><c>(obstacle_near)<a>(avoid)<e><e><e>";
const T_CK: &str =
    "<st:T_CK><sl><sq><c>(carrying)<c>(at_destination)<a>(place)<e><sq><c>(carrying)<a>(move_to_dest)<e><e><e>";
const T_NK: &str = "<st:T_NK><sl><e><e>";
const T_F: &str = "<st:T_F><a>(random_walk)<e>";

const RESPOND: &str = "<sq><c>(query_heard)<a>(respond)<e>";
const UPDATE: &str = "<sq><c>(answer_received)<a>(update)<e>";
const EAVESDROP: &str = "<sq><c>(overheard)<a>(eavesdrop)<e>";
const ALG1: &str = "<sq><c>(buffer_not_empty)<a>(eavesdrop_update)<e>";
const QUERY: &str = "<sq><c>(target_unknown)<iv><c>(querying)<e><a>(query)<e>";

/// T_Mod for a modality.
pub fn modality_tree(m: Modality) -> String {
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

/// The initial T_ikt text of a robot type and modality, with its prior items.
pub fn initial_tree(t: RobotType, m: Modality) -> (String, Vec<Item>) {
    let prior: Vec<Item> = t.prior_knowledge().iter().map(Item::for_colour).collect();
    let pk: String = prior.iter().map(|i| stringbt::print(&i.tree())).collect();
    let control = format!("<st:T_Control><sl>{T_C}{T_CK}<st:T_PK><sl>{pk}<e><e>{T_NK}{T_F}<e><e>");
    (format!("<st:T_ikt><pl:1>{control}{}<e><e>", modality_tree(m)), prior)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ikt_bt::tree::{Label, Node};

    #[test]
    fn every_type_and_modality_parses_with_the_ikt_layout() {
        for t in RobotType::ALL {
            for m in Modality::ALL {
                let (text, prior) = initial_tree(t, m);
                let tree = stringbt::parse(&text).unwrap_or_else(|e| panic!("{t} {m}: {e}"));
                assert_eq!(stringbt::print(&tree), text, "canonical");
                for l in Label::ALL.into_iter().filter(|l| *l != Label::Item) {
                    assert!(tree.find(l).is_some(), "{t} {m} lacks {l:?}");
                }
                let Some(Node::Subtree { child, .. }) = tree.find(Label::Prior) else { panic!() };
                assert_eq!(child.children().len(), prior.len());
                assert_eq!(prior.len(), t.prior_knowledge().len());
            }
        }
    }
}
