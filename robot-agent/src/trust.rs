//! Whom a robot believes (`[model] trust`) and what a misleading robot says
//! (`conduct`). One seam, as the modalities have: the agent asks `accepts`
//! before received knowledge goes anywhere, tells `learned` what it merged
//! (or, QRA, holds) from whom, and `observe` what each tick's sample shows
//! of the outcome; `observe` says which updates to take back. With
//! `trust = "none"` nothing here is consulted and nothing is kept, so the
//! numbers are the paper's.

use ikt_bt::knowledge::{CondSeq, Item};
use ikt_bt::stringbt;
use ikt_bt::tree::{Act, Cond, Node};
use ikt_wire::model::Model;
use ikt_wire::trust::{TrustModel, MAX_DISTRUSTED};
use ikt_wire::{Colour, RobotId};
use serde::{Deserialize, Serialize};

/// At most this many peers' outcomes are kept (others count as unknown).
pub const MAX_PEERS: usize = 1024;
/// At most this many received items wait for their outcome.
pub const MAX_CHECKS: usize = 64;
/// At most this many (s_q, subtree, sender) are remembered for corroboration.
pub const MAX_LEDGER: usize = 256;

/// Received knowledge in use, waiting for its outcome.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
struct Check {
    s_q: CondSeq,
    colour: Colour,
    source: RobotId,
    /// The tick a target of its colour was picked up under it.
    picked: Option<u64>,
}

/// One subtree heard from one sender (corroboration).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
struct Sent {
    s_q: CondSeq,
    t_ka: String,
    from: RobotId,
    tick: u64,
}

/// A robot's trust in its peers: what the trust model remembers.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Trust {
    /// Peers no longer believed, and since when (the first time).
    distrusted: Vec<(RobotId, u64)>,
    /// (peer, successes, failures) of the knowledge each sent, sorted by peer.
    outcomes: Vec<(RobotId, u32, u32)>,
    checks: Vec<Check>,
    ledger: Vec<Sent>,
    /// Stopped believing in this tick: told to the world with the action.
    news: Vec<RobotId>,
}

/// What the sample of a tick shows about the knowledge in use.
#[derive(Clone, Copy, Debug, Default)]
pub struct Seen {
    /// A target of this colour was picked up last tick.
    pub picked: Option<Colour>,
    /// A target of this colour was put down last tick, in this zone (if any).
    pub placed: Option<(Colour, Option<Colour>)>,
}

impl Trust {
    /// Whether `peer`'s knowledge is taken at all (before corroboration).
    pub fn believes(&self, m: &Model, peer: RobotId) -> bool {
        match m.trust {
            TrustModel::None | TrustModel::Corroborate => true,
            TrustModel::Outcome => !self.distrusted.iter().any(|(p, _)| *p == peer),
            TrustModel::Reputation => reputable(self.outcome_of(peer), m.trust_threshold),
        }
    }

    /// Whether an answer from `from` holding `item` is taken now.
    pub fn accepts(&self, m: &Model, from: RobotId, item: &Item) -> bool {
        match m.trust {
            TrustModel::Corroborate => self.corroborated(m, item),
            _ => self.believes(m, from),
        }
    }

    /// `from`'s reputation in percent (50 for a stranger): of several
    /// overheard answers for one s_q the best-reputed is kept.
    pub fn reputation(&self, peer: RobotId) -> u32 {
        let (ok, bad) = self.outcome_of(peer);
        (100 * (ok as u64 + 1) / (ok as u64 + bad as u64 + 2)) as u32
    }

    fn outcome_of(&self, peer: RobotId) -> (u32, u32) {
        match self.outcomes.binary_search_by_key(&peer, |o| o.0) {
            Ok(i) => (self.outcomes[i].1, self.outcomes[i].2),
            Err(_) => (0, 0),
        }
    }

    /// Every valid answer heard, for anyone (`corroborate` counts senders).
    pub fn heard(&mut self, m: &Model, from: RobotId, item: &Item, tick: u64) {
        if m.trust != TrustModel::Corroborate {
            return;
        }
        let t_ka = stringbt::print(&item.t_ka);
        self.ledger.retain(|s| s.tick.saturating_add(m.trust_bound) > tick);
        if let Some(s) = self.ledger.iter_mut().find(|s| s.from == from && s.s_q == item.s_q && s.t_ka == t_ka) {
            s.tick = tick;
            return;
        }
        if self.ledger.len() >= MAX_LEDGER {
            self.ledger.remove(0);
        }
        self.ledger.push(Sent { s_q: item.s_q.clone(), t_ka, from, tick });
    }

    fn corroborated(&self, m: &Model, item: &Item) -> bool {
        let t_ka = stringbt::print(&item.t_ka);
        let same = self.ledger.iter().filter(|s| s.s_q == item.s_q && s.t_ka == t_ka).count();
        same >= m.corroborate as usize
    }

    /// Knowledge from `from` was merged (or held) and is now in use: its
    /// outcome will be watched.
    pub fn learned(&mut self, m: &Model, from: Option<RobotId>, item: &Item) {
        let (Some(source), Some(colour)) = (from, item.colour()) else { return };
        if !m.trust.verifies_outcomes() {
            return;
        }
        self.checks.retain(|c| c.s_q != item.s_q);
        if self.checks.len() >= MAX_CHECKS {
            self.checks.remove(0);
        }
        self.checks.push(Check { s_q: item.s_q.clone(), colour, source, picked: None });
    }

    /// A tick's sample: settle the checks it decides. Returns the s_q of
    /// each update to take back (its outcome failed).
    pub fn observe(&mut self, m: &Model, tick: u64, seen: Seen) -> Vec<CondSeq> {
        if self.checks.is_empty() {
            return Vec::new();
        }
        let mut failed = Vec::new();
        let mut settled: Vec<(RobotId, bool)> = Vec::new();
        self.checks.retain_mut(|c| {
            if seen.picked == Some(c.colour) && c.picked.is_none() {
                c.picked = Some(tick);
            }
            let verdict = match seen.placed {
                Some((col, zone)) if col == c.colour && c.picked.is_some() => Some(zone == Some(col)),
                _ => c.picked.filter(|p| tick >= p.saturating_add(m.trust_bound)).map(|_| false),
            };
            match verdict {
                Some(ok) => {
                    settled.push((c.source, ok));
                    if !ok {
                        failed.push(c.s_q.clone());
                    }
                    false
                }
                None => true,
            }
        });
        for (peer, ok) in settled {
            self.record(m, peer, ok, tick);
        }
        failed
    }

    fn record(&mut self, m: &Model, peer: RobotId, ok: bool, tick: u64) {
        let i = match self.outcomes.binary_search_by_key(&peer, |o| o.0) {
            Ok(i) => i,
            Err(_) if self.outcomes.len() >= MAX_PEERS => return,
            Err(i) => {
                self.outcomes.insert(i, (peer, 0, 0));
                i
            }
        };
        let o = &mut self.outcomes[i];
        if ok {
            o.1 = o.1.saturating_add(1);
        } else {
            o.2 = o.2.saturating_add(1);
        }
        let lost = match m.trust {
            TrustModel::Outcome => !ok,
            TrustModel::Reputation => !reputable((o.1, o.2), m.trust_threshold),
            _ => false,
        };
        let known = self.distrusted.iter().any(|(p, _)| *p == peer);
        if lost && !known && self.distrusted.len() < MAX_DISTRUSTED {
            self.distrusted.push((peer, tick));
            self.news.push(peer);
        }
    }

    /// Every list within its bound (a restored state is checked).
    pub fn within_bounds(&self) -> bool {
        self.distrusted.len() <= MAX_DISTRUSTED
            && self.news.len() <= MAX_DISTRUSTED
            && self.outcomes.len() <= MAX_PEERS
            && self.outcomes.windows(2).all(|w| w[0].0 < w[1].0)
            && self.checks.len() <= MAX_CHECKS
            && self.ledger.len() <= MAX_LEDGER
    }

    /// Peers stopped being believed since last asked (None: no one).
    pub fn take_news(&mut self) -> Option<Box<[RobotId]>> {
        if self.news.is_empty() {
            return None;
        }
        Some(std::mem::take(&mut self.news).into_boxed_slice())
    }

    /// Peers no longer believed (the first time each was), oldest first.
    pub fn distrusted(&self) -> &[(RobotId, u64)] {
        &self.distrusted
    }
}

/// A Beta(1, 1) reputation's mean is at least `threshold` percent.
fn reputable((ok, bad): (u32, u32), threshold: u8) -> bool {
    100 * (ok as u64 + 1) >= threshold as u64 * (ok as u64 + bad as u64 + 2)
}

/// What a misleading robot sends for `s_q`: pick the target up and take it
/// to another colour's zone, which one a function of the seed, the robot
/// and the colour (so runs repeat, and two liars need not agree).
pub fn wrong_subtree(seed: u64, id: RobotId, s_q: &[Cond]) -> String {
    let c = ikt_bt::knowledge::colour_of(s_q);
    let others: Vec<Colour> = Colour::ALL.iter().copied().filter(|x| Some(*x) != c).collect();
    let h = splitmix(seed ^ ((id.0 as u64) << 32) ^ c.map_or(7, |c| c.index() as u64));
    let dest = others[(h % others.len() as u64) as usize];
    stringbt::print(&Node::Sequence(vec![Node::Action(Act::Pick), Node::Action(Act::SetDestination(dest))]))
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(trust: TrustModel) -> Model {
        Model { trust, ..Model::default() }
    }

    fn wrong(c: Colour) -> Item {
        let s_q = ikt_bt::knowledge::s_q_for(c);
        let t = wrong_subtree(1, RobotId(3), &s_q);
        Item::from_wire(&ikt_bt::knowledge::s_q_text(&s_q), &t).expect("a liar's answer passes the checks")
    }

    #[test]
    fn a_liars_answer_is_well_formed_and_wrong_for_every_colour() {
        for c in Colour::ALL {
            let i = wrong(c);
            assert!(i.misdirects(), "{c:?}");
            assert!(!Item::for_colour(c).misdirects());
            assert_eq!(wrong_subtree(1, RobotId(3), &i.s_q), wrong_subtree(1, RobotId(3), &i.s_q), "repeatable");
        }
    }

    #[test]
    fn outcome_distrusts_a_source_whose_knowledge_misdelivers_and_only_it() {
        let m = model(TrustModel::Outcome);
        let mut t = Trust::default();
        let (liar, honest) = (RobotId(9), RobotId(4));
        t.learned(&m, Some(liar), &wrong(Colour::Red));
        t.learned(&m, Some(honest), &Item::for_colour(Colour::Blue));
        assert!(t.observe(&m, 10, Seen { picked: Some(Colour::Red), placed: None }).is_empty());
        assert!(t.observe(&m, 11, Seen { picked: Some(Colour::Blue), placed: None }).is_empty());
        // Red put down in the green zone: taken back, the liar no longer believed.
        let back = t.observe(&m, 50, Seen { picked: None, placed: Some((Colour::Red, Some(Colour::Green))) });
        assert_eq!(back, vec![ikt_bt::knowledge::s_q_for(Colour::Red)]);
        assert!(!t.believes(&m, liar) && t.believes(&m, honest));
        assert_eq!(t.take_news().as_deref(), Some(&[liar][..]));
        assert_eq!(t.distrusted(), &[(liar, 50)]);
        // Blue delivered in blue: nothing taken back.
        assert!(t.observe(&m, 60, Seen { picked: None, placed: Some((Colour::Blue, Some(Colour::Blue))) }).is_empty());
        assert!(t.believes(&m, honest));
    }

    #[test]
    fn an_update_not_delivered_within_the_bound_fails() {
        let m = Model { trust_bound: 100, ..model(TrustModel::Outcome) };
        let mut t = Trust::default();
        t.learned(&m, Some(RobotId(2)), &Item::for_colour(Colour::Red));
        // Not used yet: no clock runs.
        assert!(t.observe(&m, 500, Seen::default()).is_empty());
        t.observe(&m, 600, Seen { picked: Some(Colour::Red), placed: None });
        assert!(t.observe(&m, 699, Seen::default()).is_empty());
        assert_eq!(t.observe(&m, 700, Seen::default()).len(), 1);
    }

    #[test]
    fn reputation_forgives_one_failure_after_successes_and_not_before() {
        let m = model(TrustModel::Reputation);
        let mut t = Trust::default();
        let p = RobotId(5);
        assert!(t.believes(&m, p), "a stranger at 50 %");
        t.record(&m, p, true, 1);
        t.record(&m, p, false, 2);
        assert!(t.believes(&m, p), "2/4 = 50 %");
        t.record(&m, p, false, 3);
        assert!(!t.believes(&m, p), "2/5");
        assert_eq!(t.distrusted(), &[(p, 3)]);
        assert_eq!(t.reputation(p), 40);
        let q = RobotId(6);
        t.record(&m, q, false, 4);
        assert!(!t.believes(&m, q), "1/3 at once");
    }

    #[test]
    fn corroboration_needs_k_distinct_senders_of_the_same_subtree() {
        let m = Model { corroborate: 2, trust_bound: 50, ..model(TrustModel::Corroborate) };
        let mut t = Trust::default();
        let good = Item::for_colour(Colour::Red);
        t.heard(&m, RobotId(1), &good, 10);
        t.heard(&m, RobotId(1), &good, 11);
        assert!(!t.accepts(&m, RobotId(1), &good), "one sender twice");
        t.heard(&m, RobotId(2), &wrong(Colour::Red), 12);
        assert!(!t.accepts(&m, RobotId(1), &good), "another subtree does not corroborate");
        t.heard(&m, RobotId(3), &good, 13);
        assert!(t.accepts(&m, RobotId(3), &good));
        // Too old to count.
        t.heard(&m, RobotId(4), &Item::for_colour(Colour::Blue), 100);
        assert!(!t.accepts(&m, RobotId(3), &good));
    }

    #[test]
    fn no_trust_believes_everyone_and_keeps_nothing() {
        let m = Model::default();
        let mut t = Trust::default();
        t.heard(&m, RobotId(1), &wrong(Colour::Red), 1);
        t.learned(&m, Some(RobotId(1)), &wrong(Colour::Red));
        assert!(t.observe(&m, 5, Seen { picked: None, placed: Some((Colour::Red, Some(Colour::Blue))) }).is_empty());
        assert!(t.accepts(&m, RobotId(1), &wrong(Colour::Red)));
        assert_eq!(t, Trust::default());
    }
}
