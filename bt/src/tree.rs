//! Behavior trees as data, and the engine that ticks them.
//!
//! The tree is a plain serializable value (`Node`), so knowledge can be sent,
//! merged, printed (stringBT) and exported. Leaves name entries of a fixed
//! registry (`Cond`, `Act`): a tree that names anything else cannot be built,
//! which is what makes received knowledge data rather than code.
//!
//! The engine is reactive (every tick starts at the root, as in the original
//! FluidBT-based simulator): a Running child of a Sequence or Selector is ticked
//! again next tick through its ancestors, so no per-node memory is needed and
//! rebuilding the live tree after a merge loses nothing.

use ikt_wire::interned::{hash_of, Interner};
use ikt_wire::types::Colour;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Result of ticking a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Status {
    /// Not done yet: tick again.
    Running,
    /// Done, and it worked.
    Success,
    /// Done, and it did not work.
    Failure,
}

/// Declares one kind of leaf (conditions or actions) from its table: the
/// enum, and for every leaf its registry name, concern and meaning, so that a
/// leaf cannot be added without all of them, and `all()` cannot miss one. A
/// row `Name(c: Colour)` is a family with one leaf per colour, named by its
/// prefix and the colour (`target_is_red`).
macro_rules! leaf_table {
    (
        $(#[$meta:meta])*
        pub enum $Enum:ident: $kind:literal {
            $( $Var:ident $( ($bind:ident : $Ty:ty) )? = $name:literal, $concern:ident, $doc:literal; )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        pub enum $Enum {
            $( #[doc = $doc] $Var $( ($Ty) )?, )*
        }

        impl $Enum {
            /// `condition` or `action`.
            pub const KIND: &'static str = $kind;

            /// What it means (the registry table).
            pub fn doc(self) -> &'static str {
                match self {
                    $( $Enum::$Var $( ($bind) )? => { $( let _ = $bind; )? $doc } )*
                }
            }

            /// What it is about.
            pub fn concern(self) -> Concern {
                match self {
                    $( $Enum::$Var $( ($bind) )? => { $( let _ = $bind; )? Concern::$concern } )*
                }
            }

            /// Its registry name, as written in stringBT and exports.
            pub fn name(self) -> String {
                match self {
                    $( $Enum::$Var $( ($bind) )? => {
                        #[allow(unused_mut)]
                        let mut s = String::from($name);
                        $( s.push_str(&$bind.to_string()); )?
                        s
                    } )*
                }
            }

            /// Its name in the registry's table: a family once, as `prefix<colour>`.
            pub fn family_name(self) -> String {
                match self {
                    $( $Enum::$Var $( ($bind) )? => {
                        #[allow(unused_mut)]
                        let mut s = String::from($name);
                        $( let _ = $bind; s.push_str("<colour>"); )?
                        s
                    } )*
                }
            }

            /// Every leaf of this kind, in table order (a family once per colour).
            #[allow(clippy::vec_init_then_push)]
            pub fn all() -> Vec<$Enum> {
                let mut v = Vec::new();
                $( leaf_table!(@push v, $Enum::$Var $(, $Ty)?); )*
                v
            }

            /// The leaf with this registry name (no allocation: stringBT
            /// parsing looks up every leaf of every received tree).
            pub fn from_name(s: &str) -> Option<$Enum> {
                $( leaf_table!(@from s, $Enum::$Var, $name $(, $Ty)?); )*
                None
            }
        }
    };
    (@from $s:ident, $p:path, $name:literal) => {
        if $s == $name {
            return Some($p);
        }
    };
    (@from $s:ident, $p:path, $name:literal, $Ty:ty) => {
        if let Some(x) = $s.strip_prefix($name).and_then(<$Ty>::from_name) {
            return Some($p(x));
        }
    };
    (@push $v:ident, $p:path) => { $v.push($p) };
    (@push $v:ident, $p:path, $Ty:ty) => { $v.extend(<$Ty>::ALL.map($p)) };
}

leaf_table! {
    /// Conditions of the registry: questions the blackboard (state manager) answers.
    pub enum Cond: "condition" {
        ObstacleNear = "obstacle_near", Safety, "something is within collision range ahead (within 90° of the heading), or an avoidance episode is under way";
        Waiting = "waiting", Safety, "a wait timer runs (after a delivery or teaching), or a query of this robot is pending";
        Carrying = "carrying", Targets, "the robot carries a target";
        AtDestination = "at_destination", Targets, "the robot carries a target and is inside the zone it is destined for";
        TargetSeen = "target_seen", Targets, "a free target is in the target sensor and the robot is looking for targets";
        TargetIs(c: Colour) = "target_is_", Targets, "the target in the sensor has this colour";
        TargetUnknown = "target_unknown", Knowledge, "not waiting, and the target in the sensor has a condition sequence that is neither known (L_ks) nor held (QRA)";
        Querying = "querying", Radio, "a query of this robot waits for its answer";
        QueryHeard = "query_heard", Radio, "the robot is free and a query heard this tick asks for knowledge it has";
        AnswerReceived = "answer_received", Radio, "the answer to this robot's query arrived this tick";
        Overheard = "overheard", Radio, "answers to other robots were overheard this tick";
        BufferNotEmpty = "buffer_not_empty", Knowledge, "L_buffer holds at least one message";
        AnswerHeld = "answer_held", Knowledge, "QRA: an answer for the target at hand is held (not merged)";
    }
}

leaf_table! {
    /// Actions of the registry: routines of the action manager.
    pub enum Act: "action" {
        Wait = "wait", Safety, "stop for this tick (Running)";
        Avoid = "avoid", Safety, "hold one heading away from what the collision sensors see, the repulsion rotated by 70-79°, until the robot has moved clear (Running)";
        RandomWalk = "random_walk", Motion, "head for a random point, renewed after 50-250 ticks or on arrival (Running)";
        Pick = "pick", Targets, "pick up the target in the sensor (Success); Failure if there is none to look at";
        MoveToDestination = "move_to_dest", Motion, "head for the destination zone (Running); Failure without a destination";
        Place = "place", Targets, "put the carried target down here and stop (Success)";
        SetDestination(c: Colour) = "dest_", Targets, "the carried target goes to this colour's zone (Success)";
        Query = "query", Radio, "broadcast a query for the faced unknown condition sequence, stop and wait `query_wait` (Success); Failure if nothing unknown is faced";
        Respond = "respond", Radio, "answer every heard query this robot knows, then pause to teach (Success); Failure if not free or nothing to answer";
        Update = "update", Knowledge, "merge the answer addressed to this robot in front of T_NK (Success); Failure without one";
        UseAnswer = "use_answer", Knowledge, "QRA: tick the held answer's subtree for the target at hand without merging it (its status)";
        Eavesdrop = "eavesdrop", Knowledge, "record overheard answers this robot does not know into L_buffer (Success if any)";
        EavesdropUpdate = "eavesdrop_update", Knowledge, "algorithm 1: merge every unknown buffered item, clear the buffer";
        BufferUpdate = "buffer_update", Knowledge, "algorithm 2: merge the buffered item for the faced condition sequence; Failure if it is not there";
    }
}

/// Labels of the named sub-trees of the IKT-BT layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Label {
    /// T_ikt = Parallel(T_Control, T_Mod)
    Ikt,
    /// T_Control = Selector(T_C, T_CK, T_PK, T_NK, T_F)
    Control,
    /// T_C: critical (collision avoidance, wait)
    Critical,
    /// T_CK: common knowledge (carry to the zone, place)
    Common,
    /// T_PK: prior knowledge
    Prior,
    /// T_NK: new knowledge, merged at run time, newest first
    New,
    /// T_F: fallback (random walk)
    Fallback,
    /// T_Mod: the modality sub-tree
    Mod,
    /// A knowledge item Sequence(s_q, T_ka*)
    Item,
}

/// A behavior-tree node.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Node {
    /// Ticks children left to right; the first that does not fail decides.
    Selector(Vec<Node>),
    /// Ticks children left to right; the first that does not succeed decides.
    Sequence(Vec<Node>),
    /// Ticks every child; Success when at least `threshold` succeed, Failure
    /// when that can no longer happen, Running otherwise.
    Parallel {
        /// Successes needed.
        threshold: u16,
        /// The children, ticked left to right.
        children: Vec<Node>,
    },
    /// Swaps Success and Failure; Running stays Running.
    Inverter(Box<Node>),
    /// A leaf asking the blackboard.
    Condition(Cond),
    /// A leaf running an action.
    Action(Act),
    /// A named sub-tree (a slot of the IKT-BT layout): ticks its one child.
    Subtree {
        /// Which slot.
        label: Label,
        /// What it holds.
        child: Box<Node>,
    },
}

/// A tree compiled for ticking: its nodes in pre-order in one array, each
/// with the index just past its sub-tree. One robot's tree is then a few
/// contiguous cache lines instead of a heap allocation per node, which is what
/// keeps a tick flat in cost with 10 000 robots. The only engine that ticks.
///
/// A tick is threaded code: each leaf names the node to go to on Success and
/// on Failure (the next sibling's first leaf, an ancestor's, or the end), and
/// Running ends the tick, as it does through any Selector, Sequence or
/// Inverter. So a tick is one loop over the leaves it calls, with no walk
/// through the composites between them. A Parallel, which ticks every child
/// whatever each returns, is one step of that loop, and each of its children
/// is threaded the same way on its own (its Running ends only that child).
///
/// The nodes are shared: equal trees compiled in one process are one array
/// (see [`Flat::new`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Flat {
    nodes: Arc<[FlatNode]>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
struct FlatNode {
    op: Op,
    /// Index just past this node's sub-tree (its next sibling, if any).
    end: u32,
    /// Where a tick of this node starts: its first leaf (or Parallel), or an
    /// end when it calls none (an empty Selector). Read for the root and for
    /// a Parallel's children.
    start: u32,
    /// For a leaf and a Parallel: the step after it on Success and on Failure
    /// (a leaf or Parallel, [`END_SUCCESS`] or [`END_FAILURE`]). Always a
    /// later node, so a tick calls each leaf at most once and ends.
    ok: u32,
    fail: u32,
}

/// A threaded run ends with Success (Failure): past every node index.
const END_SUCCESS: u32 = u32::MAX;
const END_FAILURE: u32 = u32::MAX - 1;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Op {
    Selector,
    Sequence,
    Parallel(u16),
    Inverter,
    Condition(Cond),
    Action(Act),
}

/// The compiled trees alive in this process, by a hash of their nodes.
/// Robots that know the same things tick the same tree: with 10 000 robots in
/// one process (about a hundred distinct trees) one shared copy of each stays
/// in cache where 10 000 copies were a few cache misses per robot and tick.
static SHARED: Interner<[FlatNode]> = Interner::new();

/// The one shared array equal to `nodes`, made from it if none is alive.
fn shared(nodes: Vec<FlatNode>) -> Arc<[FlatNode]> {
    SHARED.share(hash_of(&nodes), nodes)
}

/// Builds a [`Flat`]'s nodes.
struct Compiler {
    nodes: Vec<FlatNode>,
}

impl Flat {
    /// Compile a tree. An equal tree compiled before in this process and
    /// still held is shared rather than copied (the nodes are never mutated).
    pub fn new(root: &Node) -> Flat {
        let mut c = Compiler { nodes: Vec::with_capacity(root.size()) };
        c.push(root);
        if !c.nodes.is_empty() {
            c.thread(0, END_SUCCESS, END_FAILURE);
        }
        Flat { nodes: shared(c.nodes) }
    }

    /// Whether `self` and `other` are one shared array of nodes (not just equal).
    pub fn shares_nodes_with(&self, other: &Flat) -> bool {
        Arc::ptr_eq(&self.nodes, &other.nodes)
    }
}

impl Compiler {
    fn push(&mut self, n: &Node) {
        let at = self.nodes.len();
        let op = match n {
            Node::Selector(_) => Op::Selector,
            Node::Sequence(_) => Op::Sequence,
            Node::Parallel { threshold, .. } => Op::Parallel(*threshold),
            Node::Inverter(_) => Op::Inverter,
            Node::Condition(c) => Op::Condition(*c),
            Node::Action(a) => Op::Action(*a),
            // A named sub-tree ticks its one child and nothing else: compiled
            // away, it costs a tick nothing (the slots nest up to four deep).
            Node::Subtree { child, .. } => return self.push(child),
        };
        self.nodes.push(FlatNode { op, end: 0, start: END_FAILURE, ok: END_SUCCESS, fail: END_FAILURE });
        self.push_children(op, n);
        self.nodes[at].end = self.nodes.len() as u32;
    }

    /// The children of node `i` (their indices).
    fn children(&self, i: usize) -> Vec<usize> {
        let end = self.nodes[i].end as usize;
        let mut kids = Vec::new();
        let mut c = i + 1;
        while c < end {
            kids.push(c);
            c = self.nodes[c].end as usize;
        }
        kids
    }

    /// Thread node `i`, which a run leaves for `ok` on Success and for `fail`
    /// on Failure: set its leaves' continuations and its start, and return
    /// the start. Children are threaded last first, as each one goes on to
    /// where its next sibling starts.
    fn thread(&mut self, i: usize, ok: u32, fail: u32) -> u32 {
        let start = match self.nodes[i].op {
            Op::Condition(_) | Op::Action(_) => {
                self.nodes[i].ok = ok;
                self.nodes[i].fail = fail;
                i as u32
            }
            Op::Parallel(_) => {
                // Each child a run of its own.
                for c in self.children(i) {
                    self.thread(c, END_SUCCESS, END_FAILURE);
                }
                self.nodes[i].ok = ok;
                self.nodes[i].fail = fail;
                i as u32
            }
            Op::Selector => self.children(i).into_iter().rev().fold(fail, |next, c| self.thread(c, ok, next)),
            Op::Sequence => self.children(i).into_iter().rev().fold(ok, |next, c| self.thread(c, next, fail)),
            // Always one child (the tree's type says so); none would tick to Failure.
            Op::Inverter => match self.children(i).first() {
                Some(&c) => self.thread(c, fail, ok),
                None => fail,
            },
        };
        self.nodes[i].start = start;
        start
    }

    /// The children of `n`, compiled under a node of kind `op`. A Selector
    /// child of a Selector (a Sequence of a Sequence) is spliced in: the
    /// engine is memoryless, so Selector(a, Selector(b, c), d) ticks exactly
    /// as Selector(a, b, c, d) does, leaf for leaf, and one call and loop
    /// less. The IKT-BT layout nests that way at every level (T_Control's
    /// slots, each item's s_q and T_ka*).
    fn push_children(&mut self, op: Op, n: &Node) {
        for c in n.children() {
            let mut c = c;
            while let Node::Subtree { child, .. } = c {
                c = child;
            }
            match (op, c) {
                (Op::Selector, Node::Selector(_)) | (Op::Sequence, Node::Sequence(_)) => self.push_children(op, c),
                _ => self.push(c),
            }
        }
    }
}

impl Flat {
    /// Number of nodes ticked: the tree's own, less its named sub-trees
    /// (each is compiled into its child) and the Selectors (Sequences)
    /// spliced into a parent of their kind.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True for the empty tree (which ticks to Failure).
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Tick the tree once from its root.
    pub fn tick<L: Leaves + ?Sized>(&self, leaves: &mut L) -> Status {
        match self.nodes.first() {
            Some(root) => self.run(root.start, leaves),
            None => Status::Failure,
        }
    }

    /// A threaded run from `at` to its end (or to a Running).
    #[inline(always)]
    fn run<L: Leaves + ?Sized>(&self, mut at: u32, leaves: &mut L) -> Status {
        // Each step goes to a later node or an end (see `FlatNode::ok`).
        while let Some(n) = self.nodes.get(at as usize) {
            let s = match n.op {
                Op::Condition(c) => status(leaves.condition(c)),
                Op::Action(a) => leaves.action(a),
                Op::Parallel(threshold) => self.parallel(at as usize, threshold, leaves),
                // Never a step: the compiler threads through composites.
                Op::Selector | Op::Sequence | Op::Inverter => Status::Failure,
            };
            at = match s {
                Status::Success => n.ok,
                Status::Failure => n.fail,
                Status::Running => return Status::Running,
            };
        }
        status(at == END_SUCCESS)
    }

    /// The Parallel at `i`: every child run, and its successes counted.
    #[inline(never)]
    fn parallel<L: Leaves + ?Sized>(&self, i: usize, threshold: u16, leaves: &mut L) -> Status {
        let end = self.nodes.get(i).map_or(i, |n| n.end as usize);
        let (mut ok, mut failed, mut count) = (0usize, 0usize, 0usize);
        let mut c = i + 1;
        while let Some(child) = self.nodes.get(c).filter(|_| c < end) {
            match self.run(child.start, leaves) {
                Status::Success => ok += 1,
                Status::Failure => failed += 1,
                Status::Running => {}
            }
            count += 1;
            c = child.end as usize;
        }
        let need = threshold as usize;
        if ok >= need {
            Status::Success
        } else if count - failed < need {
            Status::Failure
        } else {
            Status::Running
        }
    }
}

/// Success for true.
#[inline(always)]
fn status(ok: bool) -> Status {
    if ok {
        Status::Success
    } else {
        Status::Failure
    }
}

/// What the engine needs from the agent: the registry's leaf semantics.
pub trait Leaves {
    /// Answer condition `c` on the current blackboard.
    fn condition(&mut self, c: Cond) -> bool;
    /// Run action `a` for this tick.
    fn action(&mut self, a: Act) -> Status;
}

impl Node {
    /// Number of nodes in the tree.
    pub fn size(&self) -> usize {
        1 + self.children().iter().map(|c| c.size()).sum::<usize>()
    }

    /// Number of named sub-trees (`Subtree` nodes) in the tree.
    pub fn subtrees(&self) -> usize {
        usize::from(matches!(self, Node::Subtree { .. })) + self.children().iter().map(|c| c.subtrees()).sum::<usize>()
    }

    /// Depth of the tree (a leaf has depth 1).
    pub fn depth(&self) -> usize {
        1 + self.children().iter().map(|c| c.depth()).max().unwrap_or(0)
    }

    /// The children of this node, in order.
    pub fn children(&self) -> &[Node] {
        match self {
            Node::Selector(c) | Node::Sequence(c) => c,
            Node::Parallel { children, .. } => children,
            Node::Inverter(c) | Node::Subtree { child: c, .. } => std::slice::from_ref(c),
            Node::Condition(_) | Node::Action(_) => &[],
        }
    }

    /// The first sub-tree with this label, depth first.
    pub fn find(&self, label: Label) -> Option<&Node> {
        if let Node::Subtree { label: l, .. } = self {
            if *l == label {
                return Some(self);
            }
        }
        self.children().iter().find_map(|c| c.find(label))
    }

    /// The first sub-tree with this label, mutably.
    pub fn find_mut(&mut self, label: Label) -> Option<&mut Node> {
        if matches!(self, Node::Subtree { label: l, .. } if *l == label) {
            return Some(self);
        }
        match self {
            Node::Selector(c) | Node::Sequence(c) => c.iter_mut().find_map(|n| n.find_mut(label)),
            Node::Parallel { children, .. } => children.iter_mut().find_map(|n| n.find_mut(label)),
            Node::Inverter(c) | Node::Subtree { child: c, .. } => c.find_mut(label),
            Node::Condition(_) | Node::Action(_) => None,
        }
    }

    /// The first leaf (depth first) that is not part of the control task, by
    /// its registry name; None when every leaf is (see `Concern::is_control`).
    pub fn first_non_control(&self) -> Option<String> {
        match self {
            Node::Condition(c) => (!c.concern().is_control()).then(|| c.name()),
            Node::Action(a) => (!a.concern().is_control()).then(|| a.name()),
            _ => self.children().iter().find_map(|c| c.first_non_control()),
        }
    }

    /// A named slot holding `child`.
    pub fn subtree(label: Label, child: Node) -> Node {
        Node::Subtree { label, child: Box::new(child) }
    }
}

/// What a leaf is about: where its meaning lives in the agent
/// (`robot-agent/src/leaves/<concern>.rs`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Concern {
    /// Waiting and collision avoidance (T_C).
    Safety,
    /// Where the robot goes.
    Motion,
    /// Targets: seeing, picking, carrying, placing.
    Targets,
    /// Queries and answers on the radio.
    Radio,
    /// Knowledge: T_NK, L_buffer, held answers.
    Knowledge,
}

impl Concern {
    /// Every concern, in the order of the node list.
    pub const ALL: [Concern; 5] =
        [Concern::Safety, Concern::Motion, Concern::Targets, Concern::Radio, Concern::Knowledge];

    /// Part of the control task (T_Control: safety, motion, targets and
    /// their zones), as opposed to the modality's radio and knowledge leaves.
    /// Received knowledge may hold control leaves only: a subtree that could
    /// query, answer, merge or tick a held answer would let a peer steer the
    /// receiver's modality (or make a held answer tick itself).
    pub fn is_control(self) -> bool {
        matches!(self, Concern::Safety | Concern::Motion | Concern::Targets)
    }

    /// Its name (also the agent's module name).
    pub fn name(self) -> &'static str {
        match self {
            Concern::Safety => "safety",
            Concern::Motion => "motion",
            Concern::Targets => "targets",
            Concern::Radio => "radio",
            Concern::Knowledge => "knowledge",
        }
    }
}

/// One row of the registry table.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LeafInfo {
    /// `condition` or `action`.
    pub kind: &'static str,
    /// The registry name (`target_is_<colour>` for the colour family).
    pub name: String,
    /// What it is about (the module of the agent that gives it meaning).
    pub concern: Concern,
    /// What it means (one sentence).
    pub doc: &'static str,
}

/// The registry, one row per leaf (a colour family once): the source of the
/// BehaviorTree.CPP TreeNodesModel descriptions, `ikt bt nodes` and the
/// node list of docs/trees.md.
pub fn registry() -> Vec<LeafInfo> {
    let mut v: Vec<LeafInfo> = vec![];
    let mut add = |kind, name: String, concern, doc| {
        if !v.iter().any(|l| l.kind == kind && l.name == name) {
            v.push(LeafInfo { kind, name, concern, doc });
        }
    };
    for c in Cond::all() {
        add(Cond::KIND, c.family_name(), c.concern(), c.doc());
    }
    for a in Act::all() {
        add(Act::KIND, a.family_name(), a.concern(), a.doc());
    }
    v.sort_by_key(|l| (l.concern, l.kind == Act::KIND));
    v
}

/// The registry as a Markdown table (what `ikt bt nodes` prints and docs/trees.md shows).
pub fn registry_markdown() -> String {
    let mut s = String::from("| leaf | kind | concern | meaning |\n|---|---|---|---|\n");
    for l in registry() {
        s.push_str(&format!("| `{}` | {} | {} | {} |\n", l.name, l.kind, l.concern.name(), l.doc));
    }
    s
}

impl Label {
    /// Every slot of the IKT-BT layout.
    pub const ALL: [Label; 9] = [
        Label::Ikt,
        Label::Control,
        Label::Critical,
        Label::Common,
        Label::Prior,
        Label::New,
        Label::Fallback,
        Label::Mod,
        Label::Item,
    ];

    /// The label as stringBT writes it.
    pub fn name(self) -> &'static str {
        match self {
            Label::Ikt => "T_ikt",
            Label::Control => "T_Control",
            Label::Critical => "T_C",
            Label::Common => "T_CK",
            Label::Prior => "T_PK",
            Label::New => "T_NK",
            Label::Fallback => "T_F",
            Label::Mod => "T_Mod",
            Label::Item => "T_k",
        }
    }

    /// The slot with this stringBT label.
    pub fn from_name(s: &str) -> Option<Label> {
        Label::ALL.into_iter().find(|l| l.name() == s)
    }
}

/// The reference semantics, written straight over the tree: the oracle the
/// flat engine is tested against (`flat_ticks_like_the_tree`). Only the flat
/// form ticks outside tests: one engine.
#[cfg(test)]
impl Node {
    /// Tick this node once.
    pub(crate) fn tick<L: Leaves + ?Sized>(&self, leaves: &mut L) -> Status {
        match self {
            Node::Selector(children) => {
                for c in children {
                    match c.tick(leaves) {
                        Status::Failure => continue,
                        s => return s,
                    }
                }
                Status::Failure
            }
            Node::Sequence(children) => {
                for c in children {
                    match c.tick(leaves) {
                        Status::Success => continue,
                        s => return s,
                    }
                }
                Status::Success
            }
            Node::Parallel { threshold, children } => {
                let (mut ok, mut failed) = (0usize, 0usize);
                for c in children {
                    match c.tick(leaves) {
                        Status::Success => ok += 1,
                        Status::Failure => failed += 1,
                        Status::Running => {}
                    }
                }
                let need = *threshold as usize;
                if ok >= need {
                    Status::Success
                } else if children.len() - failed < need {
                    Status::Failure
                } else {
                    Status::Running
                }
            }
            Node::Inverter(child) => match child.tick(leaves) {
                Status::Success => Status::Failure,
                Status::Failure => Status::Success,
                Status::Running => Status::Running,
            },
            Node::Condition(c) => {
                if leaves.condition(*c) {
                    Status::Success
                } else {
                    Status::Failure
                }
            }
            Node::Action(a) => leaves.action(*a),
            Node::Subtree { child, .. } => child.tick(leaves),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Leaves whose answers are scripted, recording the order of calls.
    struct Script {
        conds: Vec<(Cond, bool)>,
        acts: Vec<(Act, Status)>,
        log: Vec<String>,
    }

    impl Leaves for Script {
        fn condition(&mut self, c: Cond) -> bool {
            self.log.push(c.name());
            self.conds.iter().find(|(k, _)| *k == c).map(|x| x.1).unwrap_or(false)
        }
        fn action(&mut self, a: Act) -> Status {
            self.log.push(a.name());
            self.acts.iter().find(|(k, _)| *k == a).map(|x| x.1).unwrap_or(Status::Success)
        }
    }

    fn script(conds: &[(Cond, bool)], acts: &[(Act, Status)]) -> Script {
        Script { conds: conds.to_vec(), acts: acts.to_vec(), log: vec![] }
    }

    use Node::{Action as A, Condition as C};

    /// Tick with the engine robots use.
    fn tick(t: &Node, l: &mut impl Leaves) -> Status {
        Flat::new(t).tick(l)
    }

    #[test]
    fn selector_stops_at_first_non_failure() {
        let t = Node::Selector(vec![C(Cond::Carrying), A(Act::Pick), A(Act::Place)]);
        let mut s = script(&[], &[(Act::Pick, Status::Running)]);
        assert_eq!(tick(&t, &mut s), Status::Running);
        assert_eq!(s.log, ["carrying", "pick"]);
        let mut s = script(&[(Cond::Carrying, true)], &[]);
        assert_eq!(tick(&t, &mut s), Status::Success);
        assert_eq!(s.log, ["carrying"]);
        let mut s = script(&[], &[(Act::Pick, Status::Failure), (Act::Place, Status::Failure)]);
        assert_eq!(tick(&t, &mut s), Status::Failure);
        assert_eq!(tick(&Node::Selector(vec![]), &mut s), Status::Failure);
    }

    #[test]
    fn sequence_stops_at_first_non_success() {
        let t = Node::Sequence(vec![C(Cond::Carrying), A(Act::Pick), A(Act::Place)]);
        let mut s = script(&[], &[]);
        assert_eq!(tick(&t, &mut s), Status::Failure);
        assert_eq!(s.log, ["carrying"]);
        let mut s = script(&[(Cond::Carrying, true)], &[(Act::Pick, Status::Running)]);
        assert_eq!(tick(&t, &mut s), Status::Running);
        assert_eq!(s.log, ["carrying", "pick"]);
        let mut s = script(&[(Cond::Carrying, true)], &[]);
        assert_eq!(tick(&t, &mut s), Status::Success);
        assert_eq!(s.log, ["carrying", "pick", "place"]);
        assert_eq!(tick(&Node::Sequence(vec![]), &mut s), Status::Success);
    }

    #[test]
    fn parallel_ticks_all_and_counts_successes() {
        let kids = vec![A(Act::Pick), A(Act::Place), A(Act::Query)];
        let t = |threshold| Node::Parallel { threshold, children: kids.clone() };
        let acts = [(Act::Pick, Status::Success), (Act::Place, Status::Running), (Act::Query, Status::Failure)];
        let mut s = script(&[], &acts);
        assert_eq!(tick(&t(1), &mut s), Status::Success);
        assert_eq!(s.log, ["pick", "place", "query"], "every child is ticked");
        assert_eq!(tick(&t(2), &mut s), Status::Running);
        assert_eq!(tick(&t(3), &mut s), Status::Failure);
    }

    #[test]
    fn inverter_swaps_and_keeps_running() {
        let t = Node::Inverter(Box::new(A(Act::Pick)));
        for (inner, outer) in
            [(Status::Success, Status::Failure), (Status::Failure, Status::Success), (Status::Running, Status::Running)]
        {
            let mut s = script(&[], &[(Act::Pick, inner)]);
            assert_eq!(tick(&t, &mut s), outer);
        }
    }

    #[test]
    fn subtree_is_transparent_and_findable() {
        let mut t =
            Node::subtree(Label::Control, Node::Selector(vec![Node::subtree(Label::New, Node::Selector(vec![]))]));
        let mut s = script(&[], &[]);
        assert_eq!(tick(&t, &mut s), Status::Failure);
        assert!(t.find(Label::New).is_some());
        assert!(t.find(Label::Prior).is_none());
        if let Some(Node::Subtree { child, .. }) = t.find_mut(Label::New) {
            **child = A(Act::Wait);
        }
        assert_eq!(tick(&t, &mut s), Status::Success);
        assert_eq!(t.size(), 4);
        assert_eq!(t.depth(), 4);
    }

    #[test]
    fn registry_names_round_trip() {
        for c in Cond::all() {
            assert_eq!(Cond::from_name(&c.name()), Some(c));
        }
        for a in Act::all() {
            assert_eq!(Act::from_name(&a.name()), Some(a));
        }
        assert_eq!(Cond::from_name("target_is_purple"), None);
        assert_eq!(Act::from_name("rm_rf"), None);
    }
}

#[cfg(test)]
mod flat_tests {
    use super::*;
    use proptest::prelude::*;

    /// Leaves driven by a seed: answers vary per call, and every call is logged.
    struct Noisy {
        state: u64,
        log: Vec<String>,
    }

    impl Noisy {
        fn next(&mut self) -> u64 {
            self.state = self.state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            self.state >> 33
        }
    }

    impl Leaves for Noisy {
        fn condition(&mut self, c: Cond) -> bool {
            self.log.push(c.name());
            self.next().is_multiple_of(2)
        }
        fn action(&mut self, a: Act) -> Status {
            self.log.push(a.name());
            [Status::Success, Status::Failure, Status::Running][(self.next() % 3) as usize]
        }
    }

    /// Every step's continuations are later steps or ends, and the root and
    /// each Parallel's children start at a step or an end: a tick calls each
    /// leaf at most once and always ends.
    fn goes_forward(f: &Flat) -> bool {
        let is_step = |n: &FlatNode| matches!(n.op, Op::Condition(_) | Op::Action(_) | Op::Parallel(_));
        let lands = |to: u32| to >= END_FAILURE || f.nodes.get(to as usize).is_some_and(is_step);
        let mut starts = vec![0];
        for (i, n) in f.nodes.iter().enumerate().filter(|(_, n)| matches!(n.op, Op::Parallel(_))) {
            let mut c = i + 1;
            while c < n.end as usize {
                starts.push(c);
                c = f.nodes[c].end as usize;
            }
        }
        f.nodes.is_empty()
            || starts.iter().all(|&c| lands(f.nodes[c].start))
                && f.nodes
                    .iter()
                    .enumerate()
                    .filter(|(_, n)| is_step(n))
                    .all(|(i, n)| lands(n.ok) && lands(n.fail) && n.ok as usize > i && n.fail as usize > i)
    }

    #[test]
    fn nested_selectors_and_sequences_are_spliced_and_tick_the_same() {
        use Node::{Action as A, Condition as C, Selector as Sl, Sequence as Sq};
        // The layout's shape: slots of Selectors in a Selector, items of
        // Sequence(s_q, T_ka*), an empty slot, a named sub-tree between.
        let item = Sq(vec![Sq(vec![C(Cond::TargetSeen), C(Cond::Carrying)]), Sq(vec![A(Act::Pick), A(Act::Place)])]);
        let t = Sl(vec![
            Node::subtree(Label::Critical, Sl(vec![Sq(vec![C(Cond::Waiting), A(Act::Wait)])])),
            Node::subtree(Label::Prior, Sl(vec![])),
            Node::subtree(Label::New, Sl(vec![Node::subtree(Label::Item, item)])),
            Node::Inverter(Box::new(Sl(vec![A(Act::Query)]))),
            A(Act::RandomWalk),
        ]);
        let f = Flat::new(&t);
        // Selector, Sequence(waiting, wait), Sequence(4 leaves), Inverter(Selector(query)), random_walk.
        assert_eq!(f.len(), 1 + 3 + 5 + 3 + 1, "{f:?}");
        // Threaded: a tick starts at the first leaf, and every leaf goes on forward.
        assert_eq!(f.nodes[f.nodes[0].start as usize].op, Op::Condition(Cond::Waiting));
        assert!(goes_forward(&f), "{f:?}");
        for seed in 0..200 {
            let (mut a, mut b) = (Noisy { state: seed, log: vec![] }, Noisy { state: seed, log: vec![] });
            for _ in 0..3 {
                assert_eq!(t.tick(&mut a), f.tick(&mut b));
            }
            assert_eq!(a.log, b.log);
        }
    }

    #[test]
    fn equal_trees_share_their_nodes_and_the_table_stays_bounded() {
        use Node::{Action as A, Condition as C, Sequence as Sq};
        // Thirteen leaves, each of two kinds: 8 192 distinct trees.
        let tree = |bits: u32| {
            Sq((0..13).map(|b| if bits >> b & 1 == 1 { C(Cond::Carrying) } else { A(Act::Wait) }).collect())
        };
        let (a, b, c) = (Flat::new(&tree(5)), Flat::new(&tree(5)), Flat::new(&tree(6)));
        assert!(a.shares_nodes_with(&b) && a == b, "equal trees are one array");
        assert!(!a.shares_nodes_with(&c) && a != c);
        // A tree nobody holds is freed; the next one compiled is new and ticks the same.
        drop((a, b));
        let d = Flat::new(&tree(5));
        assert_eq!(d, Flat::new(&tree(5)));
        for bits in 0..8192 {
            let f = Flat::new(&tree(bits));
            assert_eq!(f.len(), 14);
        }
        // Dead entries are swept: the table holds at most twice the live trees
        // (a few, here and in the tests running beside) or the sweep's floor.
        let entries = SHARED.entries();
        assert!(entries <= 2048, "{entries} entries for 8 192 trees compiled and dropped");
    }

    proptest! {
        /// The compiled tree ticks exactly as the tree: same status, same leaves called in the same order.
        #[test]
        fn flat_ticks_like_the_tree(t in crate::stringbt::tests::arb_tree(), seed in any::<u64>()) {
            let (mut a, mut b) = (Noisy { state: seed, log: vec![] }, Noisy { state: seed, log: vec![] });
            let f = Flat::new(&t);
            prop_assert!(f.len() <= t.size() - t.subtrees());
            prop_assert!(goes_forward(&f));
            for _ in 0..3 {
                prop_assert_eq!(t.tick(&mut a), f.tick(&mut b));
            }
            prop_assert_eq!(a.log, b.log);
        }
    }
}
