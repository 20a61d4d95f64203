//! stringBT: the textual form of behavior trees, in the tag style of KT-BT.
//!
//! Grammar (whitespace is allowed between tokens; `print` emits none):
//! ```text
//! node  := "<sl>" node* "<e>"              Selector
//!        | "<sq>" node* "<e>"              Sequence
//!        | "<pl:" N ">" node* "<e>"        Parallel, Success when N children succeed
//!        | "<iv>" node "<e>"               Inverter (exactly one child)
//!        | "<st:" LABEL ">" node "<e>"     named sub-tree (exactly one child)
//!        | "<c>(" NAME ")"                 Condition from the registry
//!        | "<a>(" NAME ")"                 Action from the registry
//! LABEL := T_ikt | T_Control | T_C | T_CK | T_PK | T_NK | T_F | T_Mod | T_k
//! NAME  := [a-z0-9_]+   (must be a registry entry, see `bt::Cond` / `bt::Act`)
//! ```
//! Example, a knowledge item for red targets:
//! `<st:T_k><sq><c>(target_seen)<c>(target_is_red)<sq><a>(pick)<a>(dest_red)<e><e><e>`
//!
//! Limits: text at most `MAX_BYTES`, nesting at most `MAX_DEPTH`, at most
//! `MAX_NODES` nodes. Every error names the byte offset and the reason.

use crate::tree::{Act, Cond, Label, Node};
use std::fmt::{self, Write};

/// The largest stringBT text accepted.
pub const MAX_BYTES: usize = 64 * 1024;
/// The deepest tree accepted.
pub const MAX_DEPTH: usize = 64;
/// The most nodes a tree may have.
pub const MAX_NODES: usize = 4096;

/// Why a stringBT text was rejected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Reason {
    /// Over [`MAX_BYTES`].
    TooLarge {
        /// The text's length.
        bytes: usize,
    },
    /// Deeper than [`MAX_DEPTH`].
    TooDeep,
    /// More than [`MAX_NODES`] nodes.
    TooManyNodes,
    /// The text ends inside a node.
    UnexpectedEnd,
    /// Something else was expected here.
    Expected(&'static str),
    /// Not a tag stringBT knows.
    UnknownTag,
    /// A slot label that is not one of [`crate::tree::Label`].
    UnknownLabel(String),
    /// A condition name not in the registry.
    UnknownCondition(String),
    /// An action name not in the registry.
    UnknownAction(String),
    /// A Parallel threshold that is not a number 0..=65535.
    BadThreshold,
    /// Inverter and sub-tree take exactly one child.
    Arity {
        /// Children it takes.
        expected: usize,
        /// Children it has.
        found: usize,
    },
    /// Text after the tree.
    TrailingInput,
}

/// A stringBT error: where and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    /// Byte offset into the text.
    pub offset: usize,
    /// What is wrong there.
    pub reason: Reason,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "stringBT error at byte {}: ", self.offset)?;
        match &self.reason {
            Reason::TooLarge { bytes } => write!(f, "text is {bytes} bytes, limit {MAX_BYTES}"),
            Reason::TooDeep => write!(f, "nesting deeper than {MAX_DEPTH}"),
            Reason::TooManyNodes => write!(f, "more than {MAX_NODES} nodes"),
            Reason::UnexpectedEnd => write!(f, "unexpected end of text"),
            Reason::Expected(what) => write!(f, "expected {what}"),
            Reason::UnknownTag => {
                write!(f, "unknown tag (expected <sl>, <sq>, <pl:N>, <iv>, <st:LABEL>, <c>, <a> or <e>)")
            }
            Reason::UnknownLabel(l) => write!(f, "unknown sub-tree label {l:?}"),
            Reason::UnknownCondition(c) => write!(f, "condition {c:?} is not in the registry"),
            Reason::UnknownAction(a) => write!(f, "action {a:?} is not in the registry"),
            Reason::BadThreshold => write!(f, "parallel threshold must be a number 0..=65535"),
            Reason::Arity { expected, found } => {
                write!(f, "node takes {expected} child(ren), found {found}")
            }
            Reason::TrailingInput => write!(f, "text continues after the tree"),
        }
    }
}

impl std::error::Error for ParseError {}

/// Print a tree in canonical (whitespace-free) stringBT.
pub fn print(node: &Node) -> String {
    let mut s = String::with_capacity(node.size() * 16);
    write_node(&mut s, node, None);
    s
}

/// Print a tree with one node per line, indented, for people to read.
pub fn pretty(node: &Node) -> String {
    let mut s = String::new();
    write_node(&mut s, node, Some(0));
    s
}

fn write_node(s: &mut String, node: &Node, indent: Option<usize>) {
    let pad = |s: &mut String, d: usize| {
        if indent.is_some() {
            for _ in 0..d {
                s.push_str("  ");
            }
        }
    };
    let d = indent.unwrap_or(0);
    let nl = |s: &mut String| {
        if indent.is_some() {
            s.push('\n');
        }
    };
    pad(s, d);
    let open = |s: &mut String, tag: &str| {
        s.push_str(tag);
    };
    match node {
        Node::Condition(c) => {
            let _ = write!(s, "<c>({})", c.name());
            nl(s);
            return;
        }
        Node::Action(a) => {
            let _ = write!(s, "<a>({})", a.name());
            nl(s);
            return;
        }
        Node::Selector(_) => open(s, "<sl>"),
        Node::Sequence(_) => open(s, "<sq>"),
        Node::Parallel { threshold, .. } => {
            let _ = write!(s, "<pl:{threshold}>");
        }
        Node::Inverter(_) => open(s, "<iv>"),
        Node::Subtree { label, .. } => {
            let _ = write!(s, "<st:{}>", label.name());
        }
    }
    nl(s);
    for c in node.children() {
        write_node(s, c, indent.map(|i| i + 1));
    }
    pad(s, d);
    s.push_str("<e>");
    nl(s);
}

/// Parse stringBT text into a tree, checking the limits and the registry.
pub fn parse(text: &str) -> Result<Node, ParseError> {
    if text.len() > MAX_BYTES {
        return Err(ParseError { offset: MAX_BYTES, reason: Reason::TooLarge { bytes: text.len() } });
    }
    let mut p = Parser { b: text.as_bytes(), pos: 0, nodes: 0 };
    p.ws();
    let node = p.node(1)?;
    p.ws();
    if p.pos != p.b.len() {
        return Err(p.err(Reason::TrailingInput));
    }
    Ok(node)
}

struct Parser<'a> {
    b: &'a [u8],
    pos: usize,
    nodes: usize,
}

enum Open {
    Selector,
    Sequence,
    Parallel(u16),
    Inverter,
    Subtree(Label),
}

impl Parser<'_> {
    fn err(&self, reason: Reason) -> ParseError {
        ParseError { offset: self.pos, reason }
    }

    fn ws(&mut self) {
        while self.pos < self.b.len() && self.b[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    fn eat(&mut self, lit: &str) -> bool {
        if self.b[self.pos..].starts_with(lit.as_bytes()) {
            self.pos += lit.len();
            true
        } else {
            false
        }
    }

    fn expect(&mut self, lit: &'static str) -> Result<(), ParseError> {
        if self.eat(lit) {
            Ok(())
        } else if self.pos >= self.b.len() {
            Err(self.err(Reason::UnexpectedEnd))
        } else {
            Err(self.err(Reason::Expected(lit)))
        }
    }

    /// Reads `[A-Za-z0-9_]+` and returns it with its start offset.
    fn word(&mut self, what: &'static str) -> Result<(usize, &str), ParseError> {
        let start = self.pos;
        while self.pos < self.b.len() && (self.b[self.pos].is_ascii_alphanumeric() || self.b[self.pos] == b'_') {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(if self.pos >= self.b.len() {
                self.err(Reason::UnexpectedEnd)
            } else {
                self.err(Reason::Expected(what))
            });
        }
        // Only ASCII was consumed, so this cannot fail.
        let w = std::str::from_utf8(&self.b[start..self.pos]).unwrap_or_default();
        Ok((start, w))
    }

    fn node(&mut self, depth: usize) -> Result<Node, ParseError> {
        if depth > MAX_DEPTH {
            return Err(self.err(Reason::TooDeep));
        }
        self.nodes += 1;
        if self.nodes > MAX_NODES {
            return Err(self.err(Reason::TooManyNodes));
        }
        if self.pos >= self.b.len() {
            return Err(self.err(Reason::UnexpectedEnd));
        }
        let tag_at = self.pos;
        let open = if self.eat("<c>(") {
            let (at, w) = self.word("a condition name")?;
            let c =
                Cond::from_name(w).ok_or(ParseError { offset: at, reason: Reason::UnknownCondition(w.to_string()) })?;
            self.expect(")")?;
            return Ok(Node::Condition(c));
        } else if self.eat("<a>(") {
            let (at, w) = self.word("an action name")?;
            let a = Act::from_name(w).ok_or(ParseError { offset: at, reason: Reason::UnknownAction(w.to_string()) })?;
            self.expect(")")?;
            return Ok(Node::Action(a));
        } else if self.eat("<sl>") {
            Open::Selector
        } else if self.eat("<sq>") {
            Open::Sequence
        } else if self.eat("<iv>") {
            Open::Inverter
        } else if self.eat("<pl:") {
            let (at, w) = self.word("a threshold")?;
            let n: u16 = w.parse().map_err(|_| ParseError { offset: at, reason: Reason::BadThreshold })?;
            self.expect(">")?;
            Open::Parallel(n)
        } else if self.eat("<st:") {
            let (at, w) = self.word("a sub-tree label")?;
            let l =
                Label::from_name(w).ok_or(ParseError { offset: at, reason: Reason::UnknownLabel(w.to_string()) })?;
            self.expect(">")?;
            Open::Subtree(l)
        } else {
            return Err(self.err(Reason::UnknownTag));
        };
        let mut children = Vec::new();
        loop {
            self.ws();
            if self.pos >= self.b.len() {
                return Err(self.err(Reason::UnexpectedEnd));
            }
            if self.eat("<e>") {
                break;
            }
            children.push(self.node(depth + 1)?);
        }
        let one = |children: Vec<Node>, p: &Parser| -> Result<Box<Node>, ParseError> {
            let _ = p;
            let found = children.len();
            let mut it = children.into_iter();
            match (it.next(), it.next()) {
                (Some(child), None) => Ok(Box::new(child)),
                _ => Err(ParseError { offset: tag_at, reason: Reason::Arity { expected: 1, found } }),
            }
        };
        Ok(match open {
            Open::Selector => Node::Selector(children),
            Open::Sequence => Node::Sequence(children),
            Open::Parallel(threshold) => Node::Parallel { threshold, children },
            Open::Inverter => Node::Inverter(one(children, self)?),
            Open::Subtree(label) => Node::Subtree { label, child: one(children, self)? },
        })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use ikt_wire::types::Colour;
    use proptest::prelude::*;

    fn item(c: Colour) -> Node {
        Node::subtree(
            Label::Item,
            Node::Sequence(vec![
                Node::Condition(Cond::TargetSeen),
                Node::Condition(Cond::TargetIs(c)),
                Node::Sequence(vec![Node::Action(Act::Pick), Node::Action(Act::SetDestination(c))]),
            ]),
        )
    }

    #[test]
    fn prints_the_documented_example() {
        assert_eq!(
            print(&item(Colour::Red)),
            "<st:T_k><sq><c>(target_seen)<c>(target_is_red)<sq><a>(pick)<a>(dest_red)<e><e><e>"
        );
        assert_eq!(parse(&pretty(&item(Colour::Blue))).unwrap(), item(Colour::Blue));
    }

    #[test]
    fn errors_carry_offset_and_reason() {
        let e = parse("<sq><c>(target_seen)<a>(launch_missiles)<e>").unwrap_err();
        assert_eq!(e, ParseError { offset: 24, reason: Reason::UnknownAction("launch_missiles".into()) });
        let e = parse("<sq><c>(nope)<e>").unwrap_err();
        assert_eq!(e.offset, 8);
        assert!(matches!(e.reason, Reason::UnknownCondition(_)));
        assert_eq!(parse("<sq>").unwrap_err().reason, Reason::UnexpectedEnd);
        assert_eq!(parse("<xx>").unwrap_err(), ParseError { offset: 0, reason: Reason::UnknownTag });
        assert_eq!(parse("<iv><e>").unwrap_err().reason, Reason::Arity { expected: 1, found: 0 });
        assert_eq!(parse("<sl><e> <sl><e>").unwrap_err(), ParseError { offset: 8, reason: Reason::TrailingInput });
        assert_eq!(parse("<pl:70000><e>").unwrap_err().reason, Reason::BadThreshold);
        assert_eq!(parse("<st:T_zz><a>(wait)<e>").unwrap_err().reason, Reason::UnknownLabel("T_zz".into()));
        assert!(parse("").is_err());
        assert!(e_display_mentions_offset());
    }

    fn e_display_mentions_offset() -> bool {
        parse("<sq><a>(x)<e>").unwrap_err().to_string().contains("byte 8")
    }

    #[test]
    fn limits_are_enforced() {
        let deep = "<iv>".repeat(MAX_DEPTH) + "<a>(wait)" + &"<e>".repeat(MAX_DEPTH);
        assert_eq!(parse(&deep).unwrap_err().reason, Reason::TooDeep);
        let ok = "<iv>".repeat(MAX_DEPTH - 1) + "<a>(wait)" + &"<e>".repeat(MAX_DEPTH - 1);
        assert!(parse(&ok).is_ok());
        let big = format!("<sl>{}<e>", " ".repeat(MAX_BYTES));
        assert!(matches!(parse(&big).unwrap_err().reason, Reason::TooLarge { .. }));
        let many = format!("<sl>{}<e>", "<a>(wait)".repeat(MAX_NODES));
        assert_eq!(parse(&many).unwrap_err().reason, Reason::TooManyNodes);
    }

    pub fn arb_tree() -> impl Strategy<Value = Node> {
        let leaf = prop_oneof![
            proptest::sample::select(Cond::all()).prop_map(Node::Condition),
            proptest::sample::select(Act::all()).prop_map(Node::Action),
        ];
        leaf.prop_recursive(8, 128, 6, |inner| {
            prop_oneof![
                proptest::collection::vec(inner.clone(), 0..6).prop_map(Node::Selector),
                proptest::collection::vec(inner.clone(), 0..6).prop_map(Node::Sequence),
                // Mostly thresholds a Parallel's children can meet or miss, so its status depends on theirs.
                (prop_oneof![3 => 0u16..7, 1 => any::<u16>()], proptest::collection::vec(inner.clone(), 0..6))
                    .prop_map(|(threshold, children)| Node::Parallel { threshold, children }),
                inner.clone().prop_map(|c| Node::Inverter(Box::new(c))),
                (proptest::sample::select(Label::ALL.to_vec()), inner).prop_map(|(label, c)| Node::subtree(label, c)),
            ]
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]

        #[test]
        fn round_trip(t in arb_tree()) {
            prop_assert_eq!(parse(&print(&t)).unwrap(), t.clone());
            prop_assert_eq!(parse(&pretty(&t)).unwrap(), t);
        }

        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
            let text = String::from_utf8_lossy(&bytes);
            if let Err(e) = parse(&text) {
                prop_assert!(e.offset <= text.len().max(MAX_BYTES));
            }
        }

        #[test]
        fn mutations_never_panic(t in arb_tree(), at in any::<prop::sample::Index>(), byte in any::<u8>(), op in 0u8..3) {
            let mut b = print(&t).into_bytes();
            let i = at.index(b.len().max(1)).min(b.len());
            match op {
                0 if i < b.len() => b[i] = byte,
                1 => b.insert(i, byte),
                _ => { b.truncate(i); }
            }
            let text = String::from_utf8_lossy(&b).into_owned();
            match parse(&text) {
                Ok(n) => prop_assert_eq!(parse(&print(&n)).unwrap(), n),
                Err(e) => prop_assert!(e.offset <= text.len()),
            }
        }
    }
}
