//! BehaviorTree.CPP v4 XML in: the inverse of [`crate::export::to_btcpp`],
//! for trees authored in Groot2 or written by hand.
//!
//! What is taken: `Fallback`, `Sequence`, `Parallel` (with the failure count
//! this engine's Parallel has: it fails once success can no longer be
//! reached, `failure_count = children + 1 - success_count`), `Inverter`,
//! `AlwaysFailure` / `AlwaysSuccess` (an empty Selector / Sequence),
//! `SubTree` (a slot label of the IKT-BT layout keeps its name, with the
//! export's `_2`, `_3` suffixes; any other sub-tree is ticked in place), and
//! leaves of the registry, written `<target_seen/>` or `<Condition
//! ID="target_seen"/>`. Everything else is an error naming the line, the
//! column and what is not understood: another control node or decorator, a
//! port (an attribute other than `name`), a leaf outside the registry.
//! Imported trees are data, held to stringBT's limits.

use crate::stringbt::{MAX_DEPTH, MAX_NODES};
use crate::tree::{Act, Cond, Label, Node};
use std::fmt;

/// The largest XML document accepted (a tree at stringBT's node limit, indented, fits).
pub const MAX_XML_BYTES: usize = 1024 * 1024;

/// Why an XML document was not a tree, and where (1-based line and column).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImportError {
    /// Line, from 1.
    pub line: u32,
    /// Column, from 1 (in characters).
    pub column: u32,
    /// What is wrong there.
    pub reason: String,
}

impl fmt::Display for ImportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}, column {}: {}", self.line, self.column, self.reason)
    }
}

impl std::error::Error for ImportError {}

/// The main tree of a BehaviorTree.CPP v4 document: the one named by
/// `main_tree_to_execute`, or the only `<BehaviorTree>` if there is one.
pub fn from_btcpp(xml: &str) -> Result<Node, ImportError> {
    if xml.len() > MAX_XML_BYTES {
        return Err(ImportError {
            line: 1,
            column: 1,
            reason: format!("{} bytes: over the limit of {MAX_XML_BYTES}", xml.len()),
        });
    }
    let doc = roxmltree::Document::parse(xml).map_err(|e| {
        let p = e.pos();
        ImportError { line: p.row, column: p.col, reason: e.to_string() }
    })?;
    let im = Importer { doc: &doc };
    let root = doc.root_element();
    if root.tag_name().name() != "root" {
        return Err(im.at(root, format!("the document element is <{}>, not <root>", root.tag_name().name())));
    }
    match root.attribute("BTCPP_format") {
        Some("4") => {}
        Some(v) => return Err(im.at(root, format!("BTCPP_format=\"{v}\": only version 4 is read"))),
        None => return Err(im.at(root, "no BTCPP_format attribute: only version 4 documents are read".into())),
    }
    let trees: Vec<roxmltree::Node> = root.children().filter(|n| n.has_tag_name("BehaviorTree")).collect();
    let main = match root.attribute("main_tree_to_execute") {
        Some(id) => *trees
            .iter()
            .find(|t| t.attribute("ID") == Some(id))
            .ok_or_else(|| im.at(root, format!("main_tree_to_execute=\"{id}\" names no <BehaviorTree>")))?,
        None => match trees.as_slice() {
            [one] => *one,
            [] => return Err(im.at(root, "no <BehaviorTree> in the document".into())),
            _ => return Err(im.at(root, "several <BehaviorTree>s and no main_tree_to_execute".into())),
        },
    };
    let mut st = State { trees, stack: Vec::new(), nodes: 0 };
    let tree = im.tree(main, &mut st)?;
    if tree.depth() > MAX_DEPTH {
        return Err(im.at(main, format!("the tree is {} deep: over the limit of {MAX_DEPTH}", tree.depth())));
    }
    Ok(tree)
}

struct Importer<'a, 'i> {
    doc: &'a roxmltree::Document<'i>,
}

struct State<'a, 'i> {
    trees: Vec<roxmltree::Node<'a, 'i>>,
    /// The sub-trees being expanded (a tree that includes itself is refused).
    stack: Vec<&'a str>,
    nodes: usize,
}

impl<'a, 'i> Importer<'a, 'i> {
    fn at(&self, n: roxmltree::Node, reason: String) -> ImportError {
        let p = self.doc.text_pos_at(n.range().start);
        ImportError { line: p.row, column: p.col, reason }
    }

    fn elements(n: roxmltree::Node<'a, 'i>) -> impl Iterator<Item = roxmltree::Node<'a, 'i>> {
        n.children().filter(|c| c.is_element())
    }

    /// A `<BehaviorTree>`'s one child.
    fn tree(&self, t: roxmltree::Node<'a, 'i>, st: &mut State<'a, 'i>) -> Result<Node, ImportError> {
        let kids: Vec<_> = Self::elements(t).collect();
        match kids.as_slice() {
            [one] => self.node(*one, st, 1),
            _ => Err(self.at(t, format!("a <BehaviorTree> holds exactly one node, this one {}", kids.len()))),
        }
    }

    fn children(
        &self,
        n: roxmltree::Node<'a, 'i>,
        st: &mut State<'a, 'i>,
        depth: usize,
    ) -> Result<Vec<Node>, ImportError> {
        Self::elements(n).map(|c| self.node(c, st, depth + 1)).collect()
    }

    /// Refuse any attribute but `name` (a display name) and those listed.
    fn ports(&self, n: roxmltree::Node, allowed: &[&str]) -> Result<(), ImportError> {
        match n.attributes().find(|a| a.name() != "name" && !allowed.contains(&a.name())) {
            Some(a) => Err(self.at(
                n,
                format!(
                    "<{}> has a port or attribute `{}` this engine does not understand",
                    n.tag_name().name(),
                    a.name()
                ),
            )),
            None => Ok(()),
        }
    }

    fn node(&self, n: roxmltree::Node<'a, 'i>, st: &mut State<'a, 'i>, depth: usize) -> Result<Node, ImportError> {
        st.nodes += 1;
        if st.nodes > MAX_NODES {
            return Err(self.at(n, format!("more than {MAX_NODES} nodes")));
        }
        if depth > MAX_DEPTH {
            return Err(self.at(n, format!("nested deeper than {MAX_DEPTH}")));
        }
        let tag = n.tag_name().name();
        let one = |kids: Vec<Node>| -> Result<Node, ImportError> {
            let found = kids.len();
            kids.into_iter()
                .next()
                .filter(|_| found == 1)
                .ok_or_else(|| self.at(n, format!("<{tag}> takes exactly one child, this one has {found}")))
        };
        match tag {
            "Fallback" | "Sequence" => {
                self.ports(n, &[])?;
                let kids = self.children(n, st, depth)?;
                Ok(if tag == "Fallback" { Node::Selector(kids) } else { Node::Sequence(kids) })
            }
            "AlwaysFailure" | "AlwaysSuccess" => {
                self.ports(n, &[])?;
                if Self::elements(n).next().is_some() {
                    return Err(self.at(n, format!("<{tag}> is a leaf")));
                }
                Ok(if tag == "AlwaysFailure" { Node::Selector(vec![]) } else { Node::Sequence(vec![]) })
            }
            "Parallel" => {
                self.ports(n, &["success_count", "failure_count"])?;
                let children = self.children(n, st, depth)?;
                let count = |key: &str| -> Result<Option<i64>, ImportError> {
                    n.attribute(key)
                        .map(|v| {
                            v.trim().parse::<i64>().map_err(|_| self.at(n, format!("{key}=\"{v}\" is not a number")))
                        })
                        .transpose()
                };
                let k = children.len() as i64;
                let success = count("success_count")?.unwrap_or(-1);
                // BehaviorTree.CPP reads -1 as "all children".
                let success = if success < 0 { k + 1 + success } else { success };
                // Over the children is allowed (it never succeeds), and 0 (it always
                // does), as in stringBT: every tree it can hold comes back.
                if success < 0 {
                    return Err(self.at(n, format!("success_count {success}: -1 is all children, below that is none")));
                }
                let want_fail = (k + 1 - success).max(1);
                let fail = count("failure_count")?.unwrap_or(1);
                let fail = if fail < 0 { k + 1 + fail } else { fail };
                if fail != want_fail {
                    return Err(self.at(
                        n,
                        format!(
                            "failure_count {fail}: this engine's Parallel fails when success can no longer be reached, \
                             failure_count = {want_fail} for success_count {success} of {k}"
                        ),
                    ));
                }
                let threshold = u16::try_from(success).map_err(|_| self.at(n, "success_count too large".into()))?;
                Ok(Node::Parallel { threshold, children })
            }
            "Inverter" => {
                self.ports(n, &[])?;
                Ok(Node::Inverter(Box::new(one(self.children(n, st, depth)?)?)))
            }
            "SubTree" => self.subtree(n, st, depth),
            "Condition" | "Action" => {
                self.ports(n, &["ID"])?;
                let id = n.attribute("ID").ok_or_else(|| self.at(n, format!("<{tag}> without an ID")))?;
                self.leaf(n, id, Some(tag))
            }
            _ => {
                self.ports(n, &[])?;
                self.leaf(n, tag, None)
            }
        }
    }

    fn subtree(&self, n: roxmltree::Node<'a, 'i>, st: &mut State<'a, 'i>, depth: usize) -> Result<Node, ImportError> {
        self.ports(n, &["ID", "_autoremap"])?;
        if n.attribute("_autoremap").is_some_and(|v| v != "false") {
            return Err(self.at(n, "_autoremap: this engine's sub-trees have no ports to remap".into()));
        }
        if Self::elements(n).next().is_some() {
            return Err(self.at(n, "<SubTree> refers to a <BehaviorTree> by ID and holds nothing".into()));
        }
        let id = n.attribute("ID").ok_or_else(|| self.at(n, "<SubTree> without an ID".into()))?;
        let Some(t) = st.trees.iter().copied().find(|t| t.attribute("ID") == Some(id)) else {
            return Err(self.at(n, format!("<SubTree ID=\"{id}\"> names no <BehaviorTree>")));
        };
        if st.stack.contains(&id) {
            return Err(self.at(n, format!("<SubTree ID=\"{id}\"> includes itself")));
        }
        st.stack.push(id);
        let kids: Vec<_> = Self::elements(t).collect();
        let child = match kids.as_slice() {
            [one] => self.node(*one, st, depth + 1),
            _ => Err(self.at(t, format!("a <BehaviorTree> holds exactly one node, this one {}", kids.len()))),
        };
        st.stack.pop();
        let child = child?;
        // The export names the second T_k `T_k_2`, and so on.
        let base = match id.rsplit_once('_') {
            Some((b, k)) if !k.is_empty() && k.bytes().all(|c| c.is_ascii_digit()) && Label::from_name(b).is_some() => {
                b
            }
            _ => id,
        };
        Ok(match Label::from_name(base) {
            Some(label) => Node::Subtree { label, child: Box::new(child) },
            None => child,
        })
    }

    fn leaf(&self, n: roxmltree::Node<'a, 'i>, id: &str, kind: Option<&str>) -> Result<Node, ImportError> {
        let cond = Cond::from_name(id).filter(|_| kind != Some("Action"));
        let act = Act::from_name(id).filter(|_| kind != Some("Condition"));
        let leaf = match (cond, act) {
            (Some(c), _) => Ok(Node::Condition(c)),
            (None, Some(a)) => Ok(Node::Action(a)),
            (None, None) => Err(self.at(
                n,
                match kind {
                    Some(k) => format!("{k} `{id}` is not in the registry (see `ikt bt nodes`)"),
                    None if CONTROL.contains(&id) => {
                        format!("<{id}> is a BehaviorTree.CPP node this engine does not have")
                    }
                    None => format!("<{id}> is neither a node this engine has nor a leaf of the registry"),
                },
            )),
        }?;
        if Self::elements(n).next().is_some() {
            return Err(self.at(n, format!("`{id}` is a leaf of the registry and holds no children")));
        }
        Ok(leaf)
    }
}

/// BehaviorTree.CPP's own control nodes and decorators that have no
/// counterpart here (named in the error so that it is not mistaken for a typo).
const CONTROL: &[&str] = &[
    "ReactiveSequence",
    "ReactiveFallback",
    "SequenceWithMemory",
    "IfThenElse",
    "WhileDoElse",
    "Switch2",
    "Switch3",
    "Switch4",
    "Switch5",
    "Switch6",
    "ForceSuccess",
    "ForceFailure",
    "Repeat",
    "RetryUntilSuccessful",
    "KeepRunningUntilFailure",
    "Delay",
    "Timeout",
    "RunOnce",
    "Precondition",
    "Script",
    "ScriptCondition",
    "SetBlackboard",
    "Sleep",
    "SubTreePlus",
    "WasEntryUpdated",
    "LoopDouble",
    "LoopString",
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::to_btcpp;
    use crate::stringbt;

    #[test]
    fn an_export_imports_as_the_same_tree() {
        let text = "<st:T_ikt><pl:1><st:T_Control><sl><st:T_NK><sl><st:T_k><sq><c>(target_seen)<c>(target_is_red)<sq><a>(pick)<a>(dest_red)<e><e><e><st:T_k><sq><c>(target_seen)<c>(target_is_blue)<sq><a>(pick)<a>(dest_blue)<e><e><e><e><e><st:T_PK><sl><e><e><e><e><st:T_Mod><sq><iv><c>(querying)<e><a>(query)<e><e><e><e>";
        let t = stringbt::parse(text).unwrap();
        assert_eq!(from_btcpp(&to_btcpp(&t, "robot_3")), Ok(t));
    }

    proptest::proptest! {
        /// Any tree stringBT can hold survives export and import.
        #[test]
        fn every_tree_round_trips_through_xml(t in stringbt::tests::arb_tree()) {
            proptest::prop_assert_eq!(from_btcpp(&to_btcpp(&t, "main")), Ok(t));
        }
    }

    fn err(xml: &str) -> ImportError {
        from_btcpp(xml).expect_err("refused")
    }

    const HEAD: &str = "<root BTCPP_format=\"4\">\n  <BehaviorTree ID=\"main\">\n";
    const TAIL: &str = "  </BehaviorTree>\n</root>\n";

    /// A tree drawn with Groot2's palette (`export::palette`) keeps the
    /// palette in the file: it is read past, and every leaf in it is one of ours.
    #[test]
    fn a_tree_saved_with_the_palette_loads_and_the_palette_names_every_leaf() {
        let pal = crate::export::palette();
        let doc = roxmltree::Document::parse(&pal).unwrap();
        let ids: Vec<&str> = doc.descendants().filter_map(|n| n.attribute("ID")).collect();
        assert_eq!(ids.len(), Cond::all().len() + Act::all().len());
        assert!(ids.iter().all(|id| Cond::from_name(id).is_some() || Act::from_name(id).is_some()));
        let saved = pal.replace(
            "<root BTCPP_format=\"4\">",
            "<root BTCPP_format=\"4\" main_tree_to_execute=\"scout\">\n  <BehaviorTree ID=\"scout\"><Fallback><Sequence><Condition ID=\"target_seen\"/><Action ID=\"pick\"/></Sequence><random_walk/></Fallback></BehaviorTree>",
        );
        assert_eq!(
            stringbt::print(&from_btcpp(&saved).unwrap()),
            "<sl><sq><c>(target_seen)<a>(pick)<e><a>(random_walk)<e>"
        );
        assert!(err(&pal).reason.contains("no <BehaviorTree>"), "the palette alone holds no tree");
    }

    #[test]
    fn a_hand_written_tree_with_generic_leaves_and_a_plain_subtree_loads() {
        let xml = format!(
            "{HEAD}    <Sequence name=\"go\">\n      <Condition ID=\"target_seen\"/>\n      <SubTree ID=\"grab\"/>\n    </Sequence>\n{TAIL}"
        )
        .replace("</root>", "  <BehaviorTree ID=\"grab\"><Action ID=\"pick\"/></BehaviorTree>\n</root>")
        .replace("<root BTCPP_format=\"4\">", "<root BTCPP_format=\"4\" main_tree_to_execute=\"main\">");
        assert_eq!(stringbt::print(&from_btcpp(&xml).unwrap()), "<sq><c>(target_seen)<a>(pick)<e>");
    }

    #[test]
    fn errors_name_the_line_the_column_and_the_reason() {
        let e = err(&format!("{HEAD}    <Sequence>\n      <fly_away/>\n    </Sequence>\n{TAIL}"));
        assert_eq!((e.line, e.column), (4, 7), "{e}");
        assert!(e.reason.contains("fly_away"), "{e}");
        let e = err(&format!("{HEAD}    <ReactiveSequence>\n      <pick/>\n    </ReactiveSequence>\n{TAIL}"));
        assert_eq!((e.line, e.column), (3, 5), "{e}");
        assert!(e.reason.contains("does not have"), "{e}");
        let e = err(&format!("{HEAD}    <pick speed=\"3\"/>\n{TAIL}"));
        assert!(e.reason.contains("`speed`") && e.line == 3, "{e}");
        let e = err(&format!("{HEAD}    <Action ID=\"target_seen\"/>\n{TAIL}"));
        assert!(e.reason.contains("not in the registry"), "a condition is not an action: {e}");
        let e = err(&format!("{HEAD}    <Sequence>\n      <pick/>\n{TAIL}"));
        assert_eq!(e.line, 5, "malformed XML, positioned by the parser: {e}");
        let e = err(&format!(
            "{HEAD}    <Parallel success_count=\"1\" failure_count=\"1\"><pick/><place/></Parallel>\n{TAIL}"
        ));
        assert!(e.reason.contains("failure_count = 2"), "{e}");
        let e = err(&format!("{HEAD}    <Inverter><pick/><place/></Inverter>\n{TAIL}"));
        assert!(e.reason.contains("exactly one child"), "{e}");
        let e = err("<root BTCPP_format=\"3\"><BehaviorTree ID=\"m\"><pick/></BehaviorTree></root>");
        assert!(e.reason.contains("version 4"), "{e}");
        let e = err("<root BTCPP_format=\"4\"><BehaviorTree ID=\"m\"><SubTree ID=\"m\"/></BehaviorTree></root>");
        assert!(e.reason.contains("includes itself"), "{e}");
    }

    #[test]
    fn a_tree_past_the_limits_is_refused() {
        let deep = "<Inverter>".repeat(MAX_DEPTH + 1) + "<pick/>" + &"</Inverter>".repeat(MAX_DEPTH + 1);
        assert!(err(&format!("{HEAD}{deep}{TAIL}")).reason.contains("deeper"));
        let wide = "<pick/>".repeat(MAX_NODES + 1);
        assert!(err(&format!("{HEAD}<Sequence>{wide}</Sequence>{TAIL}")).reason.contains("nodes"));
    }
}
