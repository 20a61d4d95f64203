//! The robot's report (its counters and the colours it knows) and whether it
//! changed since it last went to the world. The agent sends it only when it
//! changed; knowing that without comparing it with a copy of the one sent
//! saves reading two reports of a few hundred bytes every tick (with 10 000
//! robots, about three cache misses a robot and tick).

use ikt_wire::counters::{Counters, Source};
use ikt_wire::msg::Report;
use ikt_wire::types::ColourSet;

/// A report that can only be changed through methods that note the change.
#[derive(Clone, Debug)]
pub(crate) struct Tracked {
    report: Report,
    /// Changed since last taken (true at first: the first action carries it).
    changed: bool,
}

impl Default for Tracked {
    fn default() -> Tracked {
        Tracked { report: Report::default(), changed: true }
    }
}

impl Tracked {
    /// The report as it is.
    pub(crate) fn get(&self) -> &Report {
        &self.report
    }

    /// Add `n` to one counter; adding 0 changes nothing.
    pub(crate) fn add(&mut self, n: u64, field: impl FnOnce(&mut Counters) -> &mut u64) {
        if n > 0 {
            let f = field(&mut self.report.counters);
            *f = f.saturating_add(n);
            self.changed = true;
        }
    }

    /// Count `n` sub-trees learned from `source`; 0 changes nothing.
    pub(crate) fn learned(&mut self, source: Source, n: u64) {
        if n > 0 {
            self.report.counters.learned(source, n);
            self.changed = true;
        }
    }

    /// Set a gauge (a counter that goes up and down); changed only if it differs.
    pub(crate) fn set(&mut self, v: u64, field: impl FnOnce(&mut Counters) -> &mut u64) {
        let f = field(&mut self.report.counters);
        if *f != v {
            *f = v;
            self.changed = true;
        }
    }

    /// Set the colours known; changed only if they differ.
    pub(crate) fn set_known(&mut self, known: ColourSet) {
        if self.report.known != known {
            self.report.known = known;
            self.changed = true;
        }
    }

    /// The report to send, if it changed since last taken or `always`.
    /// Whether it changed since last taken (a checkpoint keeps that too).
    pub(crate) fn changed(&self) -> bool {
        self.changed
    }

    /// As it was saved.
    pub(crate) fn restored(report: Report, changed: bool) -> Tracked {
        Tracked { report, changed }
    }

    pub(crate) fn take_if_changed(&mut self, always: bool) -> Option<Report> {
        let send = always || self.changed;
        self.changed = false;
        send.then_some(self.report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ikt_wire::types::Colour;

    #[test]
    fn a_report_goes_once_after_each_change_and_not_for_changes_to_the_same_value() {
        let mut t = Tracked::default();
        assert!(t.take_if_changed(false).is_some(), "the first one goes");
        assert!(t.take_if_changed(false).is_none());
        t.add(0, |c| &mut c.queries);
        t.learned(Source::Query, 0);
        t.set(0, |c| &mut c.buffer_messages);
        t.set_known(ColourSet::default());
        assert!(t.take_if_changed(false).is_none(), "nothing changed");
        assert!(t.take_if_changed(true).is_some(), "unless asked for");
        t.add(2, |c| &mut c.queries);
        assert_eq!(t.take_if_changed(false).map(|r| r.counters.queries), Some(2));
        t.learned(Source::Eavesdrop, 1);
        assert_eq!(t.take_if_changed(false).map(|r| r.counters.updates_total), Some(1));
        t.set(3, |c| &mut c.buffer_messages);
        assert_eq!(t.take_if_changed(false).map(|r| r.counters.buffer_messages), Some(3));
        let mut k = ColourSet::default();
        k.insert(Colour::Red);
        t.set_known(k);
        assert_eq!(t.take_if_changed(false).map(|r| r.known), Some(k));
        assert!(t.take_if_changed(false).is_none());
        assert_eq!(t.get().counters.queries, 2);
    }
}
