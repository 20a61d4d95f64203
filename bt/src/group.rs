//! A robot group's own tree: the file a scenario names (`[[robots.group]]
//! tree = ...`), BehaviorTree.CPP XML or stringBT, read into the items of the
//! group's T_PK. Those items are what the group acts on and what the others
//! can learn from it; the rest of its T_ikt (T_C, T_CK, T_NK, T_F, T_Mod) is
//! every robot's.
//!
//! Three shapes are taken: a whole robot tree (as `ikt bt export` writes it;
//! its T_PK is used), a Selector/Fallback whose children are items, or one
//! item. An item is a Sequence of one or more conditions followed by what to
//! do: `Sequence(target_seen, target_is_red, pick, dest_red)`.
//!
//! ```
//! use ikt_bt::group;
//! let items = group::items_from_text(
//!     "<sl><sq><c>(target_seen)<c>(target_is_red)<a>(pick)<a>(dest_blue)<e><e>",
//!     group::Format::StringBt,
//! )
//! .unwrap();
//! assert_eq!(items.len(), 1);
//! assert_eq!(items[0].colour(), Some(ikt_wire::Colour::Red));
//! ```

use crate::knowledge::{Item, MAX_ITEMS, MAX_ITEM_BYTES};
use crate::tree::{Label, Node};
use crate::{import, stringbt};
use std::fmt;

/// At most this many nodes in a group's items (half the stringBT limit).
pub const MAX_GROUP_NODES: usize = stringbt::MAX_NODES / 2;
/// Levels of the layout above an item of T_PK, with room to spare.
const LAYOUT_DEPTH: usize = 10;
/// At most this deep an item of a group (the stringBT limit less the layout).
pub const MAX_GROUP_DEPTH: usize = stringbt::MAX_DEPTH - LAYOUT_DEPTH;

/// How a group's tree is written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// BehaviorTree.CPP v4 XML (Groot2).
    Xml,
    /// stringBT.
    StringBt,
}

impl Format {
    /// XML if the text starts with `<?xml` or `<root`, else stringBT.
    pub fn guess(text: &str) -> Format {
        let t = text.trim_start();
        if t.starts_with("<?xml") || t.starts_with("<root") || t.starts_with("<!--") {
            Format::Xml
        } else {
            Format::StringBt
        }
    }
}

/// Why a group's tree gives no items: where and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GroupTreeError {
    /// Line and column (1-based) in the file, when the fault has one.
    pub at: Option<(usize, usize)>,
    /// What is wrong.
    pub reason: String,
}

impl fmt::Display for GroupTreeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.at {
            Some((l, c)) => write!(f, "line {l}, column {c}: {}", self.reason),
            None => f.write_str(&self.reason),
        }
    }
}

impl std::error::Error for GroupTreeError {}

fn whole(reason: String) -> GroupTreeError {
    GroupTreeError { at: None, reason }
}

/// The line and column of a byte offset.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    // An offset past the end or inside a character (a size bound cuts
    // anywhere) counts from the character it falls in.
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = text.get(..at).unwrap_or_default();
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Parse a group's tree and take its items.
pub fn items_from_text(text: &str, format: Format) -> Result<Vec<Item>, GroupTreeError> {
    let tree = match format {
        Format::Xml => import::from_btcpp(text)
            .map_err(|e| GroupTreeError { at: Some((e.line as usize, e.column as usize)), reason: e.reason })?,
        Format::StringBt => {
            let lead = text.len() - text.trim_start().len();
            stringbt::parse(text.trim())
                .map_err(|e| GroupTreeError { at: Some(line_col(text, lead + e.offset)), reason: e.to_string() })?
        }
    };
    items_of(&tree)
}

/// The items of a tree: its T_PK's if it has one, else the children of a
/// root Selector, else the root as one item. Each is checked as received
/// knowledge is (control leaves only, no slot), s_q are distinct, and the
/// whole stays within the caps of T_NK (so any robot can learn all of it).
pub fn items_of(tree: &Node) -> Result<Vec<Item>, GroupTreeError> {
    let (nodes, whose): (Vec<&Node>, &str) = match tree.find(Label::Prior) {
        Some(Node::Subtree { child, .. }) => (child.children().iter().collect(), "child of T_PK"),
        _ => match tree {
            Node::Selector(v) => (v.iter().collect(), "child of the root Selector"),
            n => (vec![n], "root"),
        },
    };
    if nodes.is_empty() {
        return Err(whole("the tree holds no item (an item is Sequence(conditions, actions))".into()));
    }
    if nodes.len() > MAX_ITEMS {
        return Err(whole(format!("{} items, at most {MAX_ITEMS}", nodes.len())));
    }
    let mut items: Vec<Item> = Vec::with_capacity(nodes.len());
    let mut bytes = 0;
    for (k, n) in nodes.into_iter().enumerate() {
        let place = if whose == "root" { whose.to_string() } else { format!("{} {whose}", ordinal(k + 1)) };
        let item = item_of(n).map_err(|r| whole(format!("the {place}: {r}")))?;
        if let Some(j) = items.iter().position(|i| i.s_q == item.s_q) {
            return Err(whole(format!(
                "the {place} has the conditions of the {} item ({}): only the first would ever be used",
                ordinal(j + 1),
                item.s_q_text()
            )));
        }
        bytes += stringbt::print(&item.tree()).len();
        items.push(item);
    }
    if bytes > MAX_ITEM_BYTES {
        return Err(whole(format!("{bytes} bytes of items, at most {MAX_ITEM_BYTES}")));
    }
    // Room for the layout around them (T_ikt, T_Control, T_PK: LAYOUT_DEPTH
    // levels, a few dozen nodes) and for what the robot learns later.
    let nodes: usize = items.iter().map(|i| i.tree().size()).sum();
    if nodes > MAX_GROUP_NODES {
        return Err(whole(format!("{nodes} nodes of items, at most {MAX_GROUP_NODES}")));
    }
    if let Some((k, d)) = items.iter().map(|i| i.tree().depth()).enumerate().find(|(_, d)| *d > MAX_GROUP_DEPTH) {
        return Err(whole(format!("the {} item is {d} deep, at most {MAX_GROUP_DEPTH}", ordinal(k + 1))));
    }
    Ok(items)
}

fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (_, 11..=13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

/// One item: Sequence(c_1 .. c_k, rest) with k >= 1; T_ka* is the one node
/// after the conditions, or a Sequence of them.
fn item_of(n: &Node) -> Result<Item, String> {
    let n = match n {
        Node::Subtree { label: Label::Item, child } => child.as_ref(),
        Node::Subtree { label, .. } => return Err(format!("the slot {} cannot be an item", label.name())),
        n => n,
    };
    let Node::Sequence(v) = n else {
        return Err("an item is a Sequence of conditions followed by what to do".into());
    };
    let k = v.iter().take_while(|c| matches!(c, Node::Condition(_))).count();
    if k == 0 {
        return Err("an item starts with at least one condition (its s_q)".into());
    }
    let t_ka = match &v[k..] {
        [] => return Err("an item needs something to do after its conditions".into()),
        [one] => one.clone(),
        more => Node::Sequence(more.to_vec()),
    };
    let s_q = crate::tree::Node::Sequence(v[..k].to_vec());
    Item::from_wire(&stringbt::print(&s_q), &stringbt::print(&t_ka)).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export;
    use ikt_wire::Colour;

    #[test]
    fn a_selector_of_items_an_item_and_an_exported_robot_tree_all_give_items() {
        let one = "<sq><c>(target_seen)<c>(target_is_blue)<a>(pick)<a>(dest_red)<e>";
        let items = items_from_text(one, Format::StringBt).unwrap();
        assert_eq!(items.len(), 1);
        assert_eq!(items[0].t_ka_text(), "<sq><a>(pick)<a>(dest_red)<e>");
        let two =
            format!("<sl>{one}<sq><c>(target_seen)<c>(target_is_red)<st:T_k><sq><a>(pick)<a>(dest_red)<e><e><e><e>");
        assert!(items_from_text(&two, Format::StringBt).is_err(), "a slot inside T_ka* is refused");
        let two = format!("<sl>{one}<sq><c>(target_seen)<c>(target_is_red)<a>(pick)<a>(dest_red)<e><e>");
        let items = items_from_text(&two, Format::StringBt).unwrap();
        assert_eq!(items.iter().map(|i| i.colour()).collect::<Vec<_>>(), [Some(Colour::Blue), Some(Colour::Red)]);
        // The multi robot's tree, exported to XML, gives its four prior items.
        let multi: Vec<Item> = Colour::ALL.into_iter().map(Item::for_colour).collect();
        let pk: String = multi.iter().map(|i| stringbt::print(&i.tree())).collect();
        let whole =
            stringbt::parse(&format!("<st:T_ikt><sl><st:T_PK><sl>{pk}<e><e><st:T_NK><sl><e><e><e><e>")).unwrap();
        let xml = export::to_btcpp(&whole, "multi");
        assert_eq!(Format::guess(&xml), Format::Xml);
        assert_eq!(items_from_text(&xml, Format::Xml).unwrap(), multi);
    }

    /// A too-long tree is cut at a byte bound that may fall inside a
    /// character: the position is still given, from that character.
    #[test]
    fn a_size_error_inside_a_multi_byte_character_gives_a_position() {
        let text = format!("x{}", "\u{e9}".repeat(40_000));
        let e = items_from_text(&text, Format::StringBt).unwrap_err();
        let (line, col) = e.at.expect("a position");
        assert_eq!(line, 1);
        assert!(col > 1 && col <= 1 + stringbt::MAX_BYTES / 2 + 1, "column {col}");
        assert_eq!(line_col("a\u{e9}b", 2), (1, 2), "inside the e-acute: its column");
        assert_eq!(line_col("ab", 99), (1, 3), "past the end: the end");
    }

    #[test]
    fn every_fault_says_where_and_why() {
        let e = items_from_text("<sl><sq><c>(target_seen)\n<a>(fly)<e><e>", Format::StringBt).unwrap_err();
        assert_eq!(e.at, Some((2, 5)), "{e}");
        assert!(e.reason.contains("fly"), "{e}");
        let e = items_from_text("<root BTCPP_format=\"4\">\n  <BehaviorTree ID=\"t\">\n    <Foo/>", Format::Xml)
            .unwrap_err();
        assert!(e.at.is_some(), "{e}");
        for (text, says) in [
            ("<sl><e>", "no item"),
            ("<sq><a>(pick)<e>", "at least one condition"),
            ("<sq><c>(target_seen)<e>", "something to do"),
            ("<a>(pick)", "Sequence of conditions"),
            ("<sl><sq><c>(target_seen)<a>(pick)<e><sq><c>(target_seen)<a>(place)<e><e>", "2nd child"),
            ("<sq><c>(target_seen)<a>(query)<e>", "query"),
            ("<sq><c>(querying)<a>(pick)<e>", "querying"),
        ] {
            let e = items_from_text(text, Format::StringBt).unwrap_err();
            assert!(e.to_string().contains(says), "{text}: {e}");
        }
        let deep = format!(
            "<sq><c>(target_seen){}<a>(pick){}<e>",
            "<iv>".repeat(MAX_GROUP_DEPTH),
            "<e>".repeat(MAX_GROUP_DEPTH)
        );
        let e = items_from_text(&deep, Format::StringBt).unwrap_err();
        assert!(e.reason.contains("deep"), "{e}");
        let many: String = (0..=MAX_ITEMS).map(|_| "<sq><c>(target_seen)<a>(pick)<e>").collect();
        let e = items_from_text(&format!("<sl>{many}<e>"), Format::StringBt).unwrap_err();
        assert!(e.reason.contains("at most"), "{e}");
    }
}
