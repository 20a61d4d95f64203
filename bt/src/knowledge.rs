//! Knowledge as behavior trees (paper section 3): the T_ikt text and live tree,
//! L_ks / L_ka, the merge into T_NK (newest first), the eavesdrop buffer with
//! its per-message timer, and algorithms 1 and 2 of the paper.

use crate::stringbt::{self, ParseError};
use crate::tree::{Cond, Flat, Label, Node, Status};
use ikt_wire::types::ColourSet;
use ikt_wire::Colour;

/// A condition sequence s_q: conditions that must all hold.
pub type CondSeq = Vec<Cond>;

/// One knowledge item: Sequence(s_q, T_ka*).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Item {
    /// s_q: the condition sequence (when to use it).
    pub s_q: CondSeq,
    /// T_ka*: the action sub-tree (what to do).
    pub t_ka: Node,
}

/// Why received knowledge was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Rejected {
    /// The text is not valid stringBT over this agent's registry.
    Parse(ParseError),
    /// s_q must be a Sequence of Conditions, at least one.
    NotAConditionSequence,
    /// Received knowledge is control knowledge only: this leaf (a modality,
    /// radio or knowledge leaf) may not appear in it.
    NotControl(String),
    /// A slot of the IKT-BT layout inside received knowledge: the layout is
    /// the receiver's own.
    Slot,
}

impl std::fmt::Display for Rejected {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejected::Parse(e) => write!(f, "{e}"),
            Rejected::NotAConditionSequence => write!(f, "s_q is not a sequence of conditions"),
            Rejected::NotControl(leaf) => write!(f, "`{leaf}` is not a leaf of the control task"),
            Rejected::Slot => write!(f, "received knowledge may not hold a labelled sub-tree"),
        }
    }
}

/// An item is kept (in a checkpoint) as its stringBT texts, and read back
/// through the same checks as received knowledge: never a deep structure.
impl serde::Serialize for Item {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        serde::Serialize::serialize(&(self.s_q_text(), self.t_ka_text()), s)
    }
}

impl<'de> serde::Deserialize<'de> for Item {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Item, D::Error> {
        let (s_q, t_ka): (String, String) = serde::Deserialize::deserialize(d)?;
        Item::from_wire(&s_q, &t_ka).map_err(serde::de::Error::custom)
    }
}

impl Item {
    /// The item of the foraging task for one colour: a seen target of that colour
    /// is picked up and destined for that colour's zone.
    pub fn for_colour(c: Colour) -> Item {
        use crate::tree::Act;
        Item {
            s_q: s_q_for(c),
            t_ka: Node::Sequence(vec![Node::Action(Act::Pick), Node::Action(Act::SetDestination(c))]),
        }
    }

    /// T_k = Sequence(s_q, T_ka*), labelled as an item.
    pub fn tree(&self) -> Node {
        let mut v: Vec<Node> = self.s_q.iter().map(|c| Node::Condition(*c)).collect();
        v.push(self.t_ka.clone());
        Node::subtree(Label::Item, Node::Sequence(v))
    }

    /// s_q as stringBT.
    pub fn s_q_text(&self) -> String {
        s_q_text(&self.s_q)
    }

    /// T_ka* as stringBT.
    pub fn t_ka_text(&self) -> String {
        stringbt::print(&self.t_ka)
    }

    /// The wire size of the item (s_q text + T_ka* text).
    pub fn bytes(&self) -> usize {
        self.s_q_text().len() + self.t_ka_text().len()
    }

    /// Parse received knowledge; anything outside the registry or the limits
    /// is refused, and so is any leaf outside the control task (so that a
    /// received subtree can never query, answer, merge or tick a held answer).
    pub fn from_wire(s_q: &str, t_ka: &str) -> Result<Item, Rejected> {
        let s_q = parse_s_q(s_q)?;
        let t_ka = stringbt::parse(t_ka).map_err(Rejected::Parse)?;
        control_only(&t_ka)?;
        Ok(Item { s_q, t_ka })
    }

    /// The colour this item is about, if its s_q names one.
    pub fn colour(&self) -> Option<Colour> {
        colour_of(&self.s_q)
    }

    /// Whether it sends its colour's targets to another colour's zone: the
    /// knowledge is well-formed and wrong (what a lying robot sends).
    pub fn misdirects(&self) -> bool {
        use crate::tree::Act;
        fn dests(n: &Node, out: &mut Vec<Colour>) {
            match n {
                Node::Action(Act::SetDestination(c)) => out.push(*c),
                _ => n.children().iter().for_each(|c| dests(c, out)),
            }
        }
        let Some(c) = self.colour() else { return false };
        let mut d = Vec::new();
        dests(&self.t_ka, &mut d);
        d.iter().any(|x| *x != c)
    }
}

/// The s_q of the item for colour `c`.
pub fn s_q_for(c: Colour) -> CondSeq {
    vec![Cond::TargetSeen, Cond::TargetIs(c)]
}

/// The colour an s_q is about, if it is one of ours.
pub fn colour_of(s_q: &[Cond]) -> Option<Colour> {
    s_q.iter().find_map(|c| match c {
        Cond::TargetIs(c) => Some(*c),
        _ => None,
    })
}

/// An s_q as stringBT (a Sequence of its conditions).
pub fn s_q_text(s_q: &[Cond]) -> String {
    stringbt::print(&Node::Sequence(s_q.iter().map(|c| Node::Condition(*c)).collect()))
}

/// An s_q from received stringBT: a Sequence of known conditions of the
/// control task, within bounds.
pub fn parse_s_q(text: &str) -> Result<CondSeq, Rejected> {
    match stringbt::parse(text).map_err(Rejected::Parse)? {
        Node::Sequence(v) if !v.is_empty() => v
            .into_iter()
            .map(|n| match n {
                Node::Condition(c) if c.concern().is_control() => Ok(c),
                Node::Condition(c) => Err(Rejected::NotControl(c.name())),
                _ => Err(Rejected::NotAConditionSequence),
            })
            .collect(),
        _ => Err(Rejected::NotAConditionSequence),
    }
}

/// Received T_ka* holds control leaves only, and no slot of the layout.
fn control_only(t: &Node) -> Result<(), Rejected> {
    if let Some(leaf) = t.first_non_control() {
        return Err(Rejected::NotControl(leaf));
    }
    fn has_slot(n: &Node) -> bool {
        matches!(n, Node::Subtree { .. }) || n.children().iter().any(has_slot)
    }
    if has_slot(t) {
        return Err(Rejected::Slot);
    }
    Ok(())
}

/// Where new knowledge goes in the stringBT text: right after T_NK's selector opens.
const NK_OPEN: &str = "<st:T_NK><sl>";

/// At most this many items are ever merged into T_NK (the paper's task needs
/// four): a flood of distinct valid s_q cannot grow a robot's tree without end.
pub const MAX_ITEMS: usize = 64;
/// At most this many bytes of merged items (their stringBT text) in T_NK.
pub const MAX_ITEM_BYTES: usize = 32 * 1024;

/// What a merge did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Merge {
    /// The item is now the newest of T_NK.
    Merged,
    /// s_q was known already: nothing changed.
    Known,
    /// Refused, and nothing changed: the reason.
    Refused(Refusal),
}

/// Why a merge was refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// T_NK holds `MAX_ITEMS` items or `MAX_ITEM_BYTES` bytes already.
    Full,
    /// The tree after the merge would break a stringBT limit (depth, nodes, bytes).
    Limits(ParseError),
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Refusal::Full => write!(f, "knowledge full ({MAX_ITEMS} items or {MAX_ITEM_BYTES} bytes)"),
            Refusal::Limits(e) => write!(f, "the merged tree would break a limit: {e}"),
        }
    }
}

/// A robot's knowledge: the T_ikt tree (as stringBT and as the live tree),
/// L_ks and L_ka.
#[derive(Clone, Debug)]
pub struct Knowledge {
    text: String,
    live: Node,
    /// `live` compiled for ticking (out while it is ticked: `take_compiled`).
    compiled: Option<Flat>,
    /// The tree after the last merge, parsed when merged, put live on `refresh`.
    next: Option<Node>,
    /// L_ks: the known condition sequences (changed only by `merge`, which
    /// keeps `known` with them).
    l_ks: Vec<CondSeq>,
    /// L_ka: the action subtree of each, in the same order.
    l_ka: Vec<Node>,
    /// The colours of `l_ks`: asked for every tick, kept rather than
    /// recomputed from the list (a cache miss a robot and tick at 10 000 robots).
    known: ColourSet,
    merged: usize,
    merged_bytes: usize,
    /// Counts the merges, so that a changed tree can be reported once.
    pub version: u64,
}

/// A robot's knowledge as a checkpoint keeps it: texts, parsed again (within
/// stringBT's limits) when restored.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SavedKnowledge {
    text: String,
    /// The live tree, when it is not yet the text's (a merge waits for `refresh`).
    live: Option<String>,
    items: Vec<Item>,
    merged: usize,
    merged_bytes: usize,
    version: u64,
}

/// The built-in tree is not a valid T_ikt (a programming error, not input).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BadTree {
    /// It does not parse.
    Parse(ParseError),
    /// It has no T_NK selector to merge into.
    NoNewKnowledge,
}

/// The colours whose s_q is among `l_ks`.
fn colours_of(l_ks: &[CondSeq]) -> ColourSet {
    let mut s = ColourSet::default();
    for k in l_ks {
        if let Some(c) = colour_of(k) {
            s.insert(c);
        }
    }
    s
}

impl Knowledge {
    /// Build from the initial T_ikt text and the prior items it holds.
    pub fn new(text: String, prior: Vec<Item>) -> Result<Knowledge, BadTree> {
        let live = stringbt::parse(&text).map_err(BadTree::Parse)?;
        if !text.contains(NK_OPEN) {
            return Err(BadTree::NoNewKnowledge);
        }
        let (l_ks, l_ka): (Vec<CondSeq>, Vec<Node>) = prior.into_iter().map(|i| (i.s_q, i.t_ka)).unzip();
        let compiled = Some(Flat::new(&live));
        let known = colours_of(&l_ks);
        Ok(Knowledge { text, live, compiled, next: None, l_ks, l_ka, known, merged: 0, merged_bytes: 0, version: 0 })
    }

    /// What a checkpoint keeps of it.
    pub fn save(&self) -> SavedKnowledge {
        let live = stringbt::print(&self.live);
        SavedKnowledge {
            live: (live != self.text || self.next.is_some()).then_some(live),
            text: self.text.clone(),
            items: self
                .l_ks
                .iter()
                .zip(&self.l_ka)
                .map(|(s_q, t_ka)| Item { s_q: s_q.clone(), t_ka: t_ka.clone() })
                .collect(),
            merged: self.merged,
            merged_bytes: self.merged_bytes,
            version: self.version,
        }
    }

    /// Knowledge as it was saved, or why the saved texts are refused.
    pub fn restore(s: SavedKnowledge) -> Result<Knowledge, ParseError> {
        let text_tree = stringbt::parse(&s.text)?;
        let (live, next) = match &s.live {
            Some(l) => (stringbt::parse(l)?, Some(text_tree)),
            None => (text_tree, None),
        };
        let (l_ks, l_ka): (Vec<CondSeq>, Vec<Node>) = s.items.into_iter().map(|i| (i.s_q, i.t_ka)).unzip();
        Ok(Knowledge {
            compiled: Some(Flat::new(&live)),
            known: colours_of(&l_ks),
            text: s.text,
            live,
            next,
            l_ks,
            l_ka,
            merged: s.merged,
            merged_bytes: s.merged_bytes,
            version: s.version,
        })
    }

    /// Is this s_q in L_ks?
    pub fn knows(&self, s_q: &[Cond]) -> bool {
        self.l_ks.iter().any(|k| k == s_q)
    }

    /// T_ka* for a known s_q.
    pub fn subtree_for(&self, s_q: &[Cond]) -> Option<&Node> {
        self.l_ks.iter().position(|k| k == s_q).and_then(|i| self.l_ka.get(i))
    }

    /// Update (definition 4): merge Sequence(s_q, T_ka*) at the front of T_NK
    /// and add it to L_ks / L_ka. Received knowledge is checked first: the
    /// tree after the merge is parsed (so it is within every stringBT limit)
    /// and the caps hold, or nothing changes. The live tree follows on `refresh`.
    pub fn merge(&mut self, item: &Item) -> Merge {
        if self.knows(&item.s_q) {
            return Merge::Known;
        }
        let printed = stringbt::print(&item.tree());
        if self.merged >= MAX_ITEMS || self.merged_bytes + printed.len() > MAX_ITEM_BYTES {
            return Merge::Refused(Refusal::Full);
        }
        let Some(at) = self.text.find(NK_OPEN).map(|i| i + NK_OPEN.len()) else {
            return Merge::Refused(Refusal::Full);
        };
        let mut text = String::with_capacity(self.text.len() + printed.len());
        text.push_str(&self.text[..at]);
        text.push_str(&printed);
        text.push_str(&self.text[at..]);
        let tree = match stringbt::parse(&text) {
            Ok(t) => t,
            Err(e) => return Merge::Refused(Refusal::Limits(e)),
        };
        self.text = text;
        self.next = Some(tree);
        self.l_ks.push(item.s_q.clone());
        self.known = colours_of(&self.l_ks);
        self.l_ka.push(item.t_ka.clone());
        self.merged += 1;
        self.merged_bytes += printed.len();
        self.version += 1;
        Merge::Merged
    }

    /// Take back a merged item (its outcome failed, `model.trust`): T_NK
    /// without it, L_ks and L_ka without its s_q. False if it is not a
    /// merged item (prior knowledge is never taken back). The live tree
    /// follows on `refresh`.
    pub fn forget(&mut self, s_q: &[Cond]) -> bool {
        let Some(i) = self.l_ks.iter().position(|k| k == s_q) else { return false };
        let Some(t_ka) = self.l_ka.get(i) else { return false };
        let printed = stringbt::print(&Item { s_q: s_q.to_vec(), t_ka: t_ka.clone() }.tree());
        let Some(nk) = self.text.find(NK_OPEN) else { return false };
        let Some(at) = self.text[nk..].find(&printed).map(|j| nk + j) else { return false };
        let mut text = String::with_capacity(self.text.len());
        text.push_str(&self.text[..at]);
        text.push_str(&self.text[at + printed.len()..]);
        let Ok(tree) = stringbt::parse(&text) else { return false };
        self.text = text;
        self.next = Some(tree);
        self.l_ks.remove(i);
        self.l_ka.remove(i);
        self.known = colours_of(&self.l_ks);
        self.merged = self.merged.saturating_sub(1);
        self.merged_bytes = self.merged_bytes.saturating_sub(printed.len());
        self.version += 1;
        true
    }

    /// Make the tree of the last merge the live tree (after a tick, so that
    /// the tree being ticked never changes under its own feet).
    pub fn refresh(&mut self) {
        if let Some(t) = self.next.take() {
            self.compiled = Some(Flat::new(&t));
            self.live = t;
        }
    }

    /// The tree as stringBT.
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The tree as parsed from that text.
    pub fn live(&self) -> &Node {
        &self.live
    }

    /// Take the compiled live tree out to tick it while leaves mutate the rest.
    pub fn take_compiled(&mut self) -> Flat {
        self.compiled.take().unwrap_or_default()
    }

    /// Put it back after the tick.
    pub fn put_compiled(&mut self, f: Flat) {
        self.compiled = Some(f);
    }

    /// Colours known (the knowledge level is their number).
    pub fn known_colours(&self) -> ColourSet {
        self.known
    }

    /// L_ks: the known condition sequences, in the order learned.
    pub fn l_ks(&self) -> &[CondSeq] {
        &self.l_ks
    }

    /// L_ka: the action subtree of each of `l_ks`, in the same order.
    pub fn l_ka(&self) -> &[Node] {
        &self.l_ka
    }

    /// The items of T_NK in tree order (newest first).
    pub fn new_knowledge(&self) -> Vec<&Node> {
        match self.live.find(Label::New) {
            Some(Node::Subtree { child, .. }) => child.children().iter().collect(),
            _ => vec![],
        }
    }
}

/// m_eve = <s_q, T_ka*, t_m>: one eavesdropped message in L_buffer.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Buffered {
    /// The overheard item.
    pub item: Item,
    /// The tick it was buffered.
    pub added: u64,
    /// Ticks it stays (t_m).
    pub ttl: u64,
    /// Size of the item as stringBT, computed once.
    pub bytes: usize,
    /// Who sent it.
    #[serde(default)]
    pub from: Option<ikt_wire::RobotId>,
}

/// L_buffer: eavesdropped messages, each discarded `ttl` ticks after it was added.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Buffer {
    /// Oldest first.
    pub items: Vec<Buffered>,
}

/// L_buffer holds at most this many messages...
pub const MAX_BUFFERED: usize = 64;
/// ...and at most this many bytes of them.
pub const MAX_BUFFERED_BYTES: usize = 64 * 1024;

impl Buffer {
    /// Record a message. A message for an s_q already buffered replaces it
    /// (its timer restarts), so the buffer holds at most one per s_q. A new
    /// s_q that would pass `MAX_BUFFERED` or `MAX_BUFFERED_BYTES` is refused (false).
    pub fn add(&mut self, item: Item, now: u64, ttl: u64) -> bool {
        self.add_from(item, None, now, ttl)
    }

    /// `add`, remembering who sent it.
    pub fn add_from(&mut self, item: Item, from: Option<ikt_wire::RobotId>, now: u64, ttl: u64) -> bool {
        self.items.retain(|b| b.item.s_q != item.s_q);
        let bytes = item.bytes();
        if self.items.len() >= MAX_BUFFERED || self.bytes() + bytes > MAX_BUFFERED_BYTES {
            return false;
        }
        self.items.push(Buffered { item, added: now, ttl, bytes, from });
        true
    }

    /// Message discard (definition 3): at tick `added + ttl` a message is gone.
    pub fn expire(&mut self, now: u64) {
        self.items.retain(|b| now < b.added.saturating_add(b.ttl));
    }

    /// Items held.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Is a message for this s_q buffered?
    pub fn has(&self, s_q: &CondSeq) -> bool {
        self.items.iter().any(|b| b.item.s_q == *s_q)
    }

    /// Nothing held.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Bytes held (stringBT text).
    pub fn bytes(&self) -> usize {
        self.items.iter().map(|b| b.bytes).sum()
    }

    /// Forget everything.
    pub fn clear(&mut self) {
        self.items.clear();
    }
}

/// What one of the algorithms did: its status, items merged, items refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Outcome {
    /// The status of the leaf.
    pub status: Status,
    /// Items merged.
    pub merged: usize,
    /// Items refused by `Knowledge::merge`.
    pub refused: usize,
}

/// Algorithm 1 (query-response/eavesdrop-update): merge every unknown item of
/// the buffer, clear it.
pub fn eavesdrop_update(k: &mut Knowledge, buffer: &mut Buffer) -> Outcome {
    eavesdrop_update_judged(k, buffer, |_| true, |_| {})
}

/// Algorithm 1 with a judge: an item `believe` refuses is dropped unmerged,
/// `merged` is told of each item merged (the trust models' seam).
pub fn eavesdrop_update_judged(
    k: &mut Knowledge,
    buffer: &mut Buffer,
    believe: impl Fn(&Buffered) -> bool,
    mut merged: impl FnMut(&Buffered),
) -> Outcome {
    let mut o = Outcome { status: Status::Failure, merged: 0, refused: 0 };
    if buffer.is_empty() {
        return o;
    }
    for m in buffer.items.iter().filter(|m| believe(m)) {
        match k.merge(&m.item) {
            Merge::Merged => {
                o.merged += 1;
                merged(m);
            }
            Merge::Known => {}
            Merge::Refused(_) => o.refused += 1,
        }
    }
    buffer.clear();
    o.status = Status::Success;
    o
}

/// Algorithm 2 (eavesdrop-buffer-update): when faced with an unknown s_q, merge
/// its buffered item if there is one. Success means knowledge was updated.
pub fn buffer_update(k: &mut Knowledge, buffer: &Buffer, s_q: &[Cond]) -> Outcome {
    buffer_update_judged(k, buffer, s_q, |_| true, |_| {})
}

/// Algorithm 2 with a judge, as `eavesdrop_update_judged`.
pub fn buffer_update_judged(
    k: &mut Knowledge,
    buffer: &Buffer,
    s_q: &[Cond],
    believe: impl Fn(&Buffered) -> bool,
    mut merged: impl FnMut(&Buffered),
) -> Outcome {
    let mut o = Outcome { status: Status::Failure, merged: 0, refused: 0 };
    if s_q.is_empty() || k.knows(s_q) {
        return o;
    }
    if let Some(m) = buffer.items.iter().find(|m| m.item.s_q == s_q && believe(m)) {
        match k.merge(&m.item) {
            Merge::Merged => {
                o.status = Status::Success;
                o.merged = 1;
                merged(m);
            }
            Merge::Known => {}
            Merge::Refused(_) => o.refused = 1,
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The smallest T_ikt with a T_NK to merge into (the agent's own trees
    /// are tested with the agent).
    const BARE: &str = "<st:T_ikt><pl:1><st:T_Control><sl><st:T_NK><sl><e><e><st:T_F><a>(random_walk)<e><e><e><e><e>";

    fn ignorant() -> Knowledge {
        Knowledge::new(BARE.to_string(), vec![]).unwrap()
    }

    #[test]
    fn merge_puts_newest_first_and_ignores_duplicates() {
        let mut k = ignorant();
        assert!(k.new_knowledge().is_empty());
        assert_eq!(k.merge(&Item::for_colour(Colour::Red)), Merge::Merged);
        assert_eq!(k.merge(&Item::for_colour(Colour::Blue)), Merge::Merged);
        assert_eq!(k.merge(&Item::for_colour(Colour::Red)), Merge::Known, "duplicate ignored");
        k.refresh();
        let nk = k.new_knowledge();
        assert_eq!(nk.len(), 2);
        assert_eq!(*nk[0], Item::for_colour(Colour::Blue).tree(), "newest first");
        assert_eq!(*nk[1], Item::for_colour(Colour::Red).tree());
        assert_eq!(k.l_ks, vec![s_q_for(Colour::Red), s_q_for(Colour::Blue)]);
        assert_eq!(k.known_colours().len(), 2);
        // The text and the live tree agree.
        assert_eq!(stringbt::parse(k.text()).unwrap(), *k.live());
    }

    #[test]
    fn buffer_expires_exactly_t_m_after_insertion() {
        let mut b = Buffer::default();
        b.add(Item::for_colour(Colour::Green), 100, 50);
        b.expire(149);
        assert_eq!(b.len(), 1, "still there at t_m - 1");
        b.expire(150);
        assert!(b.is_empty(), "gone at exactly t_m");
    }

    #[test]
    fn eu_merges_every_unknown_buffered_item_and_clears() {
        let mut k = ignorant();
        k.merge(&Item::for_colour(Colour::Red));
        let mut b = Buffer::default();
        for c in [Colour::Red, Colour::Green, Colour::Yellow] {
            b.add(Item::for_colour(c), 0, 10);
        }
        assert_eq!(eavesdrop_update(&mut k, &mut b), Outcome { status: Status::Success, merged: 2, refused: 0 });
        assert!(b.is_empty());
        assert_eq!(k.known_colours().len(), 3);
        assert_eq!(eavesdrop_update(&mut k, &mut b).status, Status::Failure, "empty buffer fails");
    }

    #[test]
    fn ebu_merges_only_the_faced_item() {
        let mut k = ignorant();
        let mut b = Buffer::default();
        b.add(Item::for_colour(Colour::Green), 0, 10);
        b.add(Item::for_colour(Colour::Yellow), 0, 10);
        assert_eq!(buffer_update(&mut k, &b, &s_q_for(Colour::Blue)).status, Status::Failure);
        assert_eq!(buffer_update(&mut k, &b, &s_q_for(Colour::Yellow)).status, Status::Success);
        assert_eq!(k.l_ks, vec![s_q_for(Colour::Yellow)]);
        assert_eq!(buffer_update(&mut k, &b, &s_q_for(Colour::Yellow)).status, Status::Failure, "known now");
    }

    #[test]
    fn received_knowledge_outside_the_registry_is_rejected() {
        let i = Item::for_colour(Colour::Red);
        assert_eq!(Item::from_wire(&i.s_q_text(), &i.t_ka_text()), Ok(i));
        assert!(matches!(Item::from_wire("<sq><c>(target_seen)<e>", "<a>(exec_shell)"), Err(Rejected::Parse(_))));
        assert_eq!(Item::from_wire("<a>(pick)", "<a>(pick)"), Err(Rejected::NotAConditionSequence));
        assert_eq!(Item::from_wire("<sq><e>", "<a>(pick)"), Err(Rejected::NotAConditionSequence));
    }

    /// Proposition 2's proof: u queries, v answers; w1 (EU) and w2 (EBU)
    /// overhear. Counts: u 1 query 1 update; w1 0 queries 1 update; w2 0 and
    /// 0 at once, then 1 update when it faces s_q before t_m; never with t_m -> 0.
    #[test]
    fn one_answer_updates_the_querier_the_eu_and_the_ebu_buffer() {
        // The knowledge side of Proposition 2 (the agents' counters are tested
        // with real agents in robot-agent: proposition_2_with_four_real_agents).
        let s_q = s_q_for(Colour::Red);
        let mut v = ignorant();
        assert_eq!(v.merge(&Item::for_colour(Colour::Red)), Merge::Merged);
        let (mut u, mut w1, mut w2) = (ignorant(), ignorant(), ignorant());
        assert!(!u.knows(&s_q));
        let answer = Item { s_q: s_q.clone(), t_ka: v.subtree_for(&s_q).unwrap().clone() };
        assert_eq!(u.merge(&answer), Merge::Merged, "query-response-update");
        let mut b1 = Buffer::default();
        b1.add(answer.clone(), 10, 5000);
        assert_eq!(eavesdrop_update(&mut w1, &mut b1).merged, 1, "algorithm 1 at once");
        assert!(b1.is_empty());
        let mut b2 = Buffer::default();
        b2.add(answer.clone(), 10, 5000);
        assert!(!w2.knows(&s_q), "EBU: nothing merged yet");
        b2.expire(4000);
        let o = buffer_update(&mut w2, &b2, &s_q);
        assert_eq!((o.status, o.merged), (Status::Success, 1), "algorithm 2 before t_m");
        assert!(u.knows(&s_q) && w1.knows(&s_q) && w2.knows(&s_q));
        // With t_m -> 0 w2 never updates.
        let mut w3 = ignorant();
        let mut b3 = Buffer::default();
        b3.add(answer, 10, 1);
        b3.expire(11);
        assert_eq!(buffer_update(&mut w3, &b3, &s_q).status, Status::Failure);
    }

    /// A T_ka* valid alone but nested so deep that under T_NK it would pass
    /// MAX_DEPTH: refused, and the knowledge is as before.
    #[test]
    fn a_merge_that_would_break_the_depth_limit_is_refused_and_changes_nothing() {
        use crate::stringbt::MAX_DEPTH;
        let mut k = ignorant();
        let before = (k.text().to_string(), k.version);
        let deep = "<iv>".repeat(MAX_DEPTH - 2) + "<a>(pick)" + &"<e>".repeat(MAX_DEPTH - 2);
        let item = Item::from_wire("<sq><c>(target_seen)<c>(target_is_red)<e>", &deep).expect("valid alone");
        assert!(matches!(k.merge(&item), Merge::Refused(Refusal::Limits(_))));
        assert_eq!((k.text().to_string(), k.version), before);
        assert!(!k.knows(&item.s_q));
        assert_eq!(k.merge(&Item::for_colour(Colour::Red)), Merge::Merged, "still merges what fits");
    }

    /// Distinct valid s_q without end: at most MAX_ITEMS merge, the rest are
    /// refused, and the tree stays parseable.
    #[test]
    fn a_flood_of_distinct_items_stops_at_the_cap() {
        let mut k = ignorant();
        let (mut merged, mut refused) = (0, 0);
        for i in 0..200usize {
            // Distinct s_q: i % 20 + 1 times target_seen, i / 20 times carrying, then the colour.
            let mut s_q = vec![Cond::TargetSeen; i % 20 + 1];
            s_q.extend(std::iter::repeat_n(Cond::Carrying, i / 20));
            s_q.push(Cond::TargetIs(Colour::Red));
            let item = Item { s_q, t_ka: Item::for_colour(Colour::Red).t_ka };
            match k.merge(&item) {
                Merge::Merged => merged += 1,
                Merge::Known => {}
                Merge::Refused(Refusal::Full) => refused += 1,
                Merge::Refused(e) => panic!("{e:?}"),
            }
        }
        assert_eq!((merged, refused), (MAX_ITEMS, 200 - MAX_ITEMS), "the count cap binds at exactly MAX_ITEMS");
        k.refresh();
        assert_eq!(stringbt::parse(k.text()).as_ref(), Ok(k.live()));
    }

    /// Items of about 1 KiB each: the byte cap binds before the count cap,
    /// at exactly the item that would pass it.
    fn big(i: usize) -> Item {
        let mut s_q = vec![Cond::TargetSeen; i % 20 + 1];
        s_q.extend(std::iter::repeat_n(Cond::Carrying, i / 20));
        s_q.push(Cond::TargetIs(Colour::Blue));
        Item { s_q, t_ka: Node::Sequence(vec![Node::Action(crate::tree::Act::Pick); 100]) }
    }

    #[test]
    fn merged_knowledge_stops_at_exactly_the_byte_cap() {
        let mut k = ignorant();
        let mut bytes = 0;
        for i in 0..MAX_ITEMS {
            let item = big(i);
            let size = stringbt::print(&item.tree()).len();
            let want = if bytes + size > MAX_ITEM_BYTES { Merge::Refused(Refusal::Full) } else { Merge::Merged };
            let got = k.merge(&item);
            assert_eq!(got, want, "item {i} of {size} bytes after {bytes}");
            if got == Merge::Merged {
                bytes += size;
            }
        }
        assert!(bytes <= MAX_ITEM_BYTES && bytes + 1100 > MAX_ITEM_BYTES, "{bytes} bytes merged");
        assert!(k.l_ks.len() < MAX_ITEMS, "the byte cap bound first");
    }

    #[test]
    fn the_buffer_stops_at_exactly_its_byte_cap() {
        let mut b = Buffer::default();
        let mut bytes = 0;
        for i in 0..MAX_BUFFERED {
            let item = big(i);
            let size = item.bytes();
            let fits = bytes + size <= MAX_BUFFERED_BYTES;
            assert_eq!(b.add(item, 0, 10), fits, "item {i}");
            if fits {
                bytes += size;
            }
        }
        assert_eq!(b.bytes(), bytes);
        assert!(b.len() < MAX_BUFFERED && bytes + 1100 > MAX_BUFFERED_BYTES, "{} items, {bytes} bytes", b.len());
    }

    #[test]
    fn the_buffer_is_bounded() {
        let mut b = Buffer::default();
        let mut added = 0;
        for i in 0..(MAX_BUFFERED + 10) {
            let conds: Vec<Cond> = (0..=i % 5).map(|_| Cond::TargetSeen).chain([Cond::TargetIs(Colour::Red)]).collect();
            let mut item = Item::for_colour(Colour::Red);
            item.s_q = conds;
            item.s_q.extend(std::iter::repeat_n(Cond::Carrying, i / 5));
            added += b.add(item, 0, 10) as usize;
        }
        assert_eq!(added, MAX_BUFFERED);
        assert_eq!(b.len(), MAX_BUFFERED);
    }

    /// Received knowledge names what it refuses: the leaf that is not
    /// control, a slot however deep, a condition outside the control task in s_q.
    #[test]
    fn received_knowledge_is_control_only_and_says_which_leaf_is_not() {
        let sq = "<sq><c>(target_seen)<c>(target_is_red)<e>";
        assert_eq!(Item::from_wire(sq, "<a>(pick)").map(|i| i.colour()), Ok(Some(Colour::Red)));
        let no_colour = Item { s_q: vec![Cond::TargetSeen], t_ka: Node::Action(crate::tree::Act::Pick) };
        assert_eq!(no_colour.colour(), None);
        // t_ka: a leaf of another concern, first or deep.
        let e = Item::from_wire(sq, "<sq><a>(pick)<a>(use_answer)<e>").unwrap_err();
        assert_eq!(e, Rejected::NotControl("use_answer".into()));
        assert_eq!(e.to_string(), "`use_answer` is not a leaf of the control task");
        // t_ka: a slot of the layout, at the top or inside a sequence.
        for t_ka in ["<st:T_NK><a>(pick)<e>", "<sq><a>(pick)<st:T_NK><a>(pick)<e><e>"] {
            let e = Item::from_wire(sq, t_ka).unwrap_err();
            assert_eq!(e, Rejected::Slot, "{t_ka}");
            assert_eq!(e.to_string(), "received knowledge may not hold a labelled sub-tree");
        }
        // s_q: a condition of the radio task is named; an action is not a condition.
        let e = Item::from_wire("<sq><c>(target_seen)<c>(querying)<e>", "<a>(pick)").unwrap_err();
        assert_eq!(e, Rejected::NotControl("querying".into()));
        let e = Item::from_wire("<sq><a>(pick)<e>", "<a>(pick)").unwrap_err();
        assert_eq!(e.to_string(), "s_q is not a sequence of conditions");
        assert!(Item::from_wire("<sq", "<a>(pick)").unwrap_err().to_string().starts_with("stringBT error at byte "));
    }

    /// An item whose printed size (under T_NK) is exactly `size` bytes: a
    /// distinct s_q of `k` conditions, the rest filled with picks (16- and
    /// 9-byte leaves reach every size past a small one).
    fn of_size(k: usize, size: usize) -> Item {
        for seen in 0..9 {
            let mut s_q = vec![Cond::Carrying; k / 8];
            s_q.extend(std::iter::repeat_n(Cond::AtDestination, k % 8));
            s_q.extend(std::iter::repeat_n(Cond::TargetSeen, seen));
            s_q.push(Cond::TargetIs(Colour::Yellow));
            let empty = stringbt::print(&Item { s_q: s_q.clone(), t_ka: Node::Sequence(vec![]) }.tree()).len();
            let pick = "<a>(pick)".len();
            if size >= empty && (size - empty).is_multiple_of(pick) {
                let t_ka = Node::Sequence(vec![Node::Action(crate::tree::Act::Pick); (size - empty) / pick]);
                let item = Item { s_q, t_ka };
                assert_eq!(stringbt::print(&item.tree()).len(), size);
                return item;
            }
        }
        panic!("no item of {size} bytes")
    }

    /// The byte cap admits an item that fills it exactly and refuses one byte more.
    #[test]
    fn merged_knowledge_may_fill_the_byte_cap_exactly() {
        for over in [0, 1] {
            let mut k = ignorant();
            let mut bytes = 0;
            let mut i = 0;
            while MAX_ITEM_BYTES - bytes > 2000 {
                let item = of_size(i, 1000);
                assert_eq!(k.merge(&item), Merge::Merged);
                bytes += 1000;
                i += 1;
            }
            let last = of_size(i, MAX_ITEM_BYTES - bytes + over);
            let want = if over == 0 { Merge::Merged } else { Merge::Refused(Refusal::Full) };
            assert_eq!(k.merge(&last), want, "{over} byte(s) over");
            assert_eq!(k.version as usize, i + usize::from(over == 0), "one version per merge");
            assert_eq!(
                Refusal::Full.to_string(),
                format!("knowledge full ({MAX_ITEMS} items or {MAX_ITEM_BYTES} bytes)")
            );
        }
    }

    /// The buffer's byte cap likewise, and `has` finds exactly what it holds.
    #[test]
    fn the_buffer_may_fill_its_byte_cap_exactly_and_knows_what_it_holds() {
        for over in [0, 1] {
            let mut b = Buffer::default();
            let mut i = 0;
            while MAX_BUFFERED_BYTES - b.bytes() > 2400 {
                assert!(b.add(of_size(i, 1200), 0, 10));
                i += 1;
            }
            // Item::bytes counts s_q and t_ka text (no enclosing sequence):
            // find the size under T_NK that gives the bytes wanted.
            let want_bytes = MAX_BUFFERED_BYTES - b.bytes() + over;
            let mut size = want_bytes;
            let last = loop {
                let it = of_size(i, size);
                match it.bytes().cmp(&want_bytes) {
                    std::cmp::Ordering::Equal => break it,
                    std::cmp::Ordering::Greater => size -= 1,
                    std::cmp::Ordering::Less => size += 1,
                }
            };
            let s_q = last.s_q.clone();
            assert_eq!(b.add(last, 0, 10), over == 0, "{over} byte(s) over");
            assert_eq!(b.has(&s_q), over == 0);
            assert!(b.has(&b.items[0].item.s_q.clone()));
            assert!(!b.has(&s_q_for(Colour::Blue)));
        }
    }

    /// Algorithm 1 counts what `merge` refuses, one per refused item.
    #[test]
    fn eu_counts_each_refused_item() {
        let mut k = ignorant();
        for i in 0..MAX_ITEMS {
            assert_eq!(k.merge(&of_size(i, 400)), Merge::Merged);
        }
        let mut b = Buffer::default();
        for c in [Colour::Red, Colour::Green] {
            b.add(Item::for_colour(c), 0, 10);
        }
        assert_eq!(eavesdrop_update(&mut k, &mut b), Outcome { status: Status::Success, merged: 0, refused: 2 });
    }

    /// The compiled tree taken out for a tick is the live tree's, follows a
    /// merge after `refresh`, and is what is put back.
    #[test]
    fn the_compiled_tree_is_the_live_one() {
        let mut k = ignorant();
        let f = k.take_compiled();
        assert_eq!(f, Flat::new(k.live()));
        k.put_compiled(f.clone());
        assert_eq!(k.merge(&Item::for_colour(Colour::Red)), Merge::Merged);
        assert_eq!(k.take_compiled(), f, "not live before refresh");
        k.put_compiled(f.clone());
        k.refresh();
        let g = k.take_compiled();
        assert!(g != f && g == Flat::new(k.live()) && g.len() > f.len(), "the merged tree after refresh");
    }
}
