//! The robot's report (its counters and the colours it knows) and whether it
//! changed since it last went to the world. The agent sends it only when it
//! changed; knowing that without comparing it with a copy of the one sent
//! saves reading two reports of a few hundred bytes every tick (with 10 000
//! robots, about three cache misses a robot and tick).

use ikt_wire::counters::{Counters, Source};
use ikt_wire::msg::Report;
use ikt_wire::types::ColourSet;

/// A report that can only be changed through methods that note the change.
// What a step reads of it every tick comes first (`repr(C)`): the flag, and
// the values set every step (the buffer's gauges, the known colours), kept
// here too. In the report they lie three lines apart, and with 10 000 robots
// each line is a cache miss a robot and tick; a step that changes none of
// them reads this one line.
#[derive(Clone, Debug)]
#[repr(C)]
pub(crate) struct Tracked {
    /// Changed since last taken (true at first: the first action carries it).
    changed: bool,
    /// `report.known`.
    known: ColourSet,
    /// `report`'s `buffer_messages` and `buffer_bytes`, set only by `set_buffer`.
    buffer: [u64; 2],
    report: Report,
}

impl Default for Tracked {
    fn default() -> Tracked {
        Tracked::restored(Report::default(), true)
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

    /// Set the buffer's gauges (messages, bytes held); changed only if they differ.
    pub(crate) fn set_buffer(&mut self, messages: u64, bytes: u64) {
        if self.buffer != [messages, bytes] {
            self.buffer = [messages, bytes];
            self.report.counters.buffer_messages = messages;
            self.report.counters.buffer_bytes = bytes;
            self.changed = true;
        }
    }

    /// Set the colours known; changed only if they differ.
    pub(crate) fn set_known(&mut self, known: ColourSet) {
        if self.known != known {
            self.known = known;
            self.report.known = known;
            self.changed = true;
        }
    }

    /// Whether it changed since last taken (a checkpoint keeps that too).
    pub(crate) fn changed(&self) -> bool {
        self.changed
    }

    /// As it was saved.
    pub(crate) fn restored(report: Report, changed: bool) -> Tracked {
        let c = &report.counters;
        Tracked { changed, known: report.known, buffer: [c.buffer_messages, c.buffer_bytes], report }
    }

    /// The report to send, if it changed since last taken or `always`.
    pub(crate) fn take_if_changed(&mut self, always: bool) -> Option<Report> {
        debug_assert_eq!(
            (self.known, self.buffer),
            (self.report.known, [self.report.counters.buffer_messages, self.report.counters.buffer_bytes]),
            "the gauges go through set_buffer only"
        );
        let send = always || self.changed;
        self.changed = false;
        // Not `send.then_some(self.report)`: that copies the report (and
        // reads its cold lines) every step, sent or not.
        if send {
            Some(self.report)
        } else {
            None
        }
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
        t.set_buffer(0, 0);
        t.set_known(ColourSet::default());
        assert!(t.take_if_changed(false).is_none(), "nothing changed");
        assert!(t.take_if_changed(true).is_some(), "unless asked for");
        t.add(2, |c| &mut c.queries);
        assert_eq!(t.take_if_changed(false).map(|r| r.counters.queries), Some(2));
        t.learned(Source::Eavesdrop, 1);
        assert_eq!(t.take_if_changed(false).map(|r| r.counters.updates_total), Some(1));
        t.set_buffer(3, 0);
        assert_eq!(t.take_if_changed(false).map(|r| r.counters.buffer_messages), Some(3));
        t.set_buffer(3, 40);
        assert_eq!(t.take_if_changed(false).map(|r| r.counters.buffer_bytes), Some(40));
        t.set_buffer(3, 40);
        assert!(t.take_if_changed(false).is_none(), "the same gauges");
        // Restored with gauges: setting them again to the same is no change.
        let mut r = Tracked::restored(*t.get(), false);
        r.set_buffer(3, 40);
        r.set_known(ColourSet::default());
        assert!(r.take_if_changed(false).is_none());
        let mut k = ColourSet::default();
        k.insert(Colour::Red);
        t.set_known(k);
        assert_eq!(t.take_if_changed(false).map(|r| r.known), Some(k));
        assert!(t.take_if_changed(false).is_none());
        assert_eq!(t.get().counters.queries, 2);
    }
}
