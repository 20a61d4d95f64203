//! Exports of any tree: BehaviorTree.CPP v4 XML (loadable by BehaviorTree.CPP
//! and Groot2) and Graphviz DOT.
//!
//! BehaviorTree.CPP mapping: Selector -> Fallback, Sequence -> Sequence,
//! Parallel -> Parallel(success_count, failure_count), Inverter -> Inverter,
//! labelled sub-trees -> their own `<BehaviorTree>` referenced by `<SubTree>`,
//! leaves -> custom nodes named after the registry and declared in
//! `<TreeNodesModel>`. An empty Selector/Sequence (an empty T_NK) becomes
//! AlwaysFailure/AlwaysSuccess, which is what it returns.

use crate::tree::{Act, Cond, Node};
use std::collections::BTreeSet;
use std::fmt::Write;

/// BehaviorTree.CPP v4 XML for `root`, whose main tree is called `main_id`.
pub fn to_btcpp(root: &Node, main_id: &str) -> String {
    let mut trees: Vec<(String, String)> = Vec::new();
    let mut conds = BTreeSet::new();
    let mut acts = BTreeSet::new();
    let mut counter = std::collections::HashMap::new();
    let mut body = String::new();
    btcpp_node(&mut body, root, 2, &mut trees, &mut conds, &mut acts, &mut counter);
    let mut out = String::new();
    let _ = writeln!(out, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(out, "<root BTCPP_format=\"4\" main_tree_to_execute=\"{main_id}\">");
    let _ = writeln!(out, "  <BehaviorTree ID=\"{main_id}\">");
    out.push_str(&body);
    let _ = writeln!(out, "  </BehaviorTree>");
    for (id, b) in &trees {
        let _ = writeln!(out, "  <BehaviorTree ID=\"{id}\">");
        out.push_str(b);
        let _ = writeln!(out, "  </BehaviorTree>");
    }
    out.push_str(&nodes_model(&conds, &acts));
    let _ = writeln!(out, "</root>");
    out
}

/// Groot2's palette: a BehaviorTree.CPP v4 document with every leaf of the
/// registry in its `<TreeNodesModel>` (and no tree), so that a tree drawn in
/// Groot2 can use any of them and `ikt bt import` reads it back.
pub fn palette() -> String {
    let conds: BTreeSet<Cond> = Cond::all().into_iter().collect();
    let acts: BTreeSet<Act> = Act::all().into_iter().collect();
    let mut out = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<root BTCPP_format=\"4\">\n");
    out.push_str(&nodes_model(&conds, &acts));
    out.push_str("</root>\n");
    out
}

/// The `<TreeNodesModel>` of these leaves, each with its meaning from the
/// registry as BehaviorTree.CPP v4 metadata.
fn nodes_model(conds: &BTreeSet<Cond>, acts: &BTreeSet<Act>) -> String {
    let mut out = String::from("  <TreeNodesModel>\n");
    let meta = |doc: &str| {
        let doc = doc.replace('&', "&amp;").replace('"', "&quot;").replace('<', "&lt;").replace('>', "&gt;");
        format!("<MetadataFields><Metadata description=\"{doc}\"/></MetadataFields>")
    };
    for c in conds {
        let _ = writeln!(out, "    <Condition ID=\"{}\">{}</Condition>", Cond::name(*c), meta(c.doc()));
    }
    for a in acts {
        let _ = writeln!(out, "    <Action ID=\"{}\">{}</Action>", Act::name(*a), meta(a.doc()));
    }
    out.push_str("  </TreeNodesModel>\n");
    out
}

fn btcpp_node(
    out: &mut String,
    n: &Node,
    depth: usize,
    trees: &mut Vec<(String, String)>,
    conds: &mut BTreeSet<Cond>,
    acts: &mut BTreeSet<Act>,
    counter: &mut std::collections::HashMap<&'static str, usize>,
) {
    let pad = "  ".repeat(depth);
    let mut open = |out: &mut String, tag: &str, children: &[Node], trees: &mut Vec<(String, String)>| {
        let name = tag.split(' ').next().unwrap_or(tag).to_string();
        let _ = writeln!(out, "{pad}<{tag}>");
        for c in children {
            btcpp_node(out, c, depth + 1, trees, conds, acts, counter);
        }
        let _ = writeln!(out, "{pad}</{name}>");
    };
    match n {
        Node::Selector(c) if c.is_empty() => {
            let _ = writeln!(out, "{pad}<AlwaysFailure/>");
        }
        Node::Sequence(c) if c.is_empty() => {
            let _ = writeln!(out, "{pad}<AlwaysSuccess/>");
        }
        Node::Selector(c) => open(out, "Fallback", c, trees),
        Node::Sequence(c) => open(out, "Sequence", c, trees),
        Node::Parallel { threshold, children } => {
            let fail = (children.len() + 1).saturating_sub(*threshold as usize).max(1);
            open(out, &format!("Parallel success_count=\"{threshold}\" failure_count=\"{fail}\""), children, trees)
        }
        Node::Inverter(c) => open(out, "Inverter", std::slice::from_ref(c), trees),
        Node::Condition(c) => {
            conds.insert(*c);
            let _ = writeln!(out, "{pad}<{}/>", c.name());
        }
        Node::Action(a) => {
            acts.insert(*a);
            let _ = writeln!(out, "{pad}<{}/>", a.name());
        }
        Node::Subtree { label, child } => {
            let k = counter.entry(label.name()).or_insert(0);
            *k += 1;
            let id = if *k == 1 { label.name().to_string() } else { format!("{}_{}", label.name(), k) };
            let _ = writeln!(out, "{pad}<SubTree ID=\"{id}\"/>");
            let mut b = String::new();
            btcpp_node(&mut b, child, 2, trees, conds, acts, counter);
            trees.push((id, b));
        }
    }
}

/// Graphviz DOT for `root`.
pub fn to_dot(root: &Node, name: &str) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "digraph \"{name}\" {{");
    let _ = writeln!(out, "  node [fontname=\"Helvetica\", fontsize=10];");
    let mut next = 0usize;
    dot_node(&mut out, root, &mut next);
    out.push_str("}\n");
    out
}

fn dot_node(out: &mut String, n: &Node, next: &mut usize) -> usize {
    let id = *next;
    *next += 1;
    let (label, shape) = match n {
        Node::Selector(_) => ("?".to_string(), "box"),
        Node::Sequence(_) => ("→".to_string(), "box"),
        Node::Parallel { threshold, .. } => (format!("⇉ {threshold}"), "box"),
        Node::Inverter(_) => ("¬".to_string(), "diamond"),
        Node::Condition(c) => (c.name(), "ellipse"),
        Node::Action(a) => (a.name(), "box, style=rounded"),
        Node::Subtree { label, .. } => (label.name().to_string(), "folder"),
    };
    let _ = writeln!(out, "  n{id} [label=\"{label}\", shape={shape}];");
    for c in n.children() {
        let cid = dot_node(out, c, next);
        let _ = writeln!(out, "  n{id} -> n{cid};");
    }
    id
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tree::Label;

    fn sample() -> Node {
        Node::subtree(
            Label::Ikt,
            Node::Parallel {
                threshold: 1,
                children: vec![
                    Node::Selector(vec![
                        Node::Sequence(vec![Node::Condition(Cond::Waiting), Node::Action(Act::Wait)]),
                        Node::subtree(Label::New, Node::Selector(vec![])),
                        Node::Inverter(Box::new(Node::Action(Act::RandomWalk))),
                    ]),
                    Node::subtree(Label::Item, Node::Action(Act::Query)),
                    Node::subtree(Label::Item, Node::Action(Act::Respond)),
                ],
            },
        )
    }

    #[test]
    fn btcpp_is_well_formed_and_declares_leaves() {
        let x = to_btcpp(&sample(), "Robot");
        let doc = roxmltree::Document::parse(&x).expect("well-formed XML");
        let root = doc.root_element();
        assert_eq!(root.attribute("BTCPP_format"), Some("4"));
        let trees: Vec<_> = root.children().filter(|n| n.has_tag_name("BehaviorTree")).collect();
        let ids: Vec<_> = trees.iter().filter_map(|t| t.attribute("ID")).collect();
        // Every SubTree reference has its BehaviorTree.
        for s in doc.descendants().filter(|n| n.has_tag_name("SubTree")) {
            assert!(ids.contains(&s.attribute("ID").unwrap()), "{x}");
        }
        assert!(ids.contains(&"T_k") && ids.contains(&"T_k_2"));
        let model: Vec<_> = doc
            .descendants()
            .filter(|n| n.has_tag_name("Condition") || n.has_tag_name("Action"))
            .filter_map(|n| n.attribute("ID"))
            .collect();
        for leaf in ["waiting", "wait", "random_walk", "query", "respond"] {
            assert!(model.contains(&leaf), "{leaf} declared");
        }
        assert!(x.contains("<AlwaysFailure/>"), "empty T_NK exported as AlwaysFailure");
        assert!(x.contains("<Parallel success_count=\"1\" failure_count=\"3\">"));
    }

    #[test]
    fn dot_has_every_node_and_edge() {
        let t = sample();
        let d = to_dot(&t, "x");
        assert_eq!(d.matches(" -> ").count(), t.size() - 1);
        assert_eq!(d.matches("[label=").count(), t.size());
    }
}
