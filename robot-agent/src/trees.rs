//! The initial T_ikt of every robot type, written in stringBT.
//!
//! T_ikt     = Parallel(T_Control, T_Mod)
//! T_Control = Selector(T_C, T_CK, T_PK, T_NK, T_F)
//! T_C  (critical): wait while a wait timer runs; avoid collisions.
//! T_CK (common):   place the carried target in its zone; else carry it there.
//! T_PK (prior):    one item per colour the type knows.
//! T_NK (new):      empty; merged knowledge goes in front.
//! T_F  (fallback): random walk.
//! T_Mod: the modality's sub-tree (pre-coded per modality, as in the paper;
//!       `crate::modality`).

use ikt_bt::knowledge::{Item, Rejected};
use ikt_bt::stringbt;
use ikt_wire::msg::Prior;
use ikt_wire::{Modality, RobotType};

const T_C: &str = "<st:T_C><sl><sq><c>(waiting)<a>(wait)<e><sq><c>(obstacle_near)<a>(avoid)<e><e><e>";
const T_CK: &str =
    "<st:T_CK><sl><sq><c>(carrying)<c>(at_destination)<a>(place)<e><sq><c>(carrying)<a>(move_to_dest)<e><e><e>";
const T_NK: &str = "<st:T_NK><sl><e><e>";
const T_F: &str = "<st:T_F><a>(random_walk)<e>";

/// The initial T_ikt text of a robot type and modality, with its prior items.
pub fn initial_tree(t: RobotType, m: Modality) -> (String, Vec<Item>) {
    let prior: Vec<Item> = t.prior_knowledge().iter().map(Item::for_colour).collect();
    (tree_with(&prior, m), prior)
}

/// The initial T_ikt text with these items in T_PK, under modality `m`.
pub fn tree_with(prior: &[Item], m: Modality) -> String {
    let pk: String = prior.iter().map(|i| stringbt::print(&i.tree())).collect();
    let control = format!("<st:T_Control><sl>{T_C}{T_CK}<st:T_PK><sl>{pk}<e><e>{T_NK}{T_F}<e><e>");
    format!("<st:T_ikt><pl:1>{control}{}<e><e>", crate::modality::tree(m))
}

/// The items of a setup's prior knowledge; a group's own items are checked
/// as received knowledge is (the setup came over the network).
pub fn prior_items(p: &Prior) -> Result<Vec<Item>, Rejected> {
    match p {
        Prior::Colours(c) => Ok(c.iter().map(Item::for_colour).collect()),
        Prior::Items(v) => v.iter().map(|i| Item::from_wire(&i.s_q, &i.t_ka)).collect(),
    }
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

    #[test]
    fn every_type_and_modality_and_a_tree_after_merges_round_trips_through_btcpp_xml() {
        use ikt_bt::{export, import, knowledge::Knowledge};
        use ikt_wire::Colour;
        for t in RobotType::ALL {
            for m in Modality::ALL {
                let tree = stringbt::parse(&initial_tree(t, m).0).unwrap();
                let xml = export::to_btcpp(&tree, &format!("{t}_{m}"));
                assert_eq!(import::from_btcpp(&xml).unwrap(), tree, "{t} {m}");
            }
        }
        // An ignorant robot after learning every colour, a custom item first.
        let (text, prior) = initial_tree(RobotType::Ignorant, Modality::Ebu);
        let mut k = Knowledge::new(text, prior).unwrap();
        let own = Item::from_wire(
            "<sq><c>(target_seen)<c>(target_is_blue)<e>",
            "<sq><iv><c>(obstacle_near)<e><a>(pick)<a>(dest_blue)<e>",
        )
        .unwrap();
        k.merge(&own);
        for c in Colour::ALL {
            k.merge(&Item::for_colour(c));
        }
        k.refresh();
        assert_eq!(k.new_knowledge().len(), 4);
        let xml = export::to_btcpp(k.live(), "merged");
        assert_eq!(&import::from_btcpp(&xml).unwrap(), k.live());
    }
}
