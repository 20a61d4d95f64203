//! Equal immutable values shared within a process: one copy of each, held
//! by everyone who asked for an equal one.
//!
//! With 10 000 robots in one process, a value every robot reads every step
//! (its compiled tree, its setup) costs a cache miss a step when each robot
//! has its own copy, and none when the few distinct values are shared. The
//! table holds weak references: a value nobody holds any more is freed, and
//! its entry goes at the next sweep.

use std::borrow::Borrow;
use std::collections::HashMap;
use std::hash::{DefaultHasher, Hash, Hasher};
use std::sync::{Arc, Mutex, Weak};

/// A process-wide table of shared values of type `T`, by a hash of their
/// contents (see [`Interner::share`]). Made `const`, for a `static`.
pub struct Interner<T: ?Sized> {
    table: Mutex<Option<Table<T>>>,
}

struct Table<T: ?Sized> {
    by_hash: HashMap<u64, Vec<Weak<T>>>,
    entries: usize,
    /// Sweep the dead entries when `entries` reaches this.
    sweep_at: usize,
}

/// A hash of anything hashable, for [`Interner::share`]'s key.
pub fn hash_of(v: &impl Hash) -> u64 {
    let mut h = DefaultHasher::new();
    v.hash(&mut h);
    h.finish()
}

impl<T: ?Sized + PartialEq> Interner<T> {
    /// An empty table.
    pub const fn new() -> Interner<T> {
        Interner { table: Mutex::new(None) }
    }

    /// The one shared value equal to `value`, made from it if none is
    /// alive. `key` is any hash of the contents: equal values must give
    /// equal keys (values of one key are told apart by `==`, so a value
    /// unequal to itself, such as one holding a NaN, is never shared).
    pub fn share<V: Borrow<T> + Into<Arc<T>>>(&self, key: u64, value: V) -> Arc<T> {
        // A poisoned table still holds valid entries (each is checked before use).
        let mut guard = self.table.lock().unwrap_or_else(|e| e.into_inner());
        let t = guard.get_or_insert_with(|| Table { by_hash: HashMap::new(), entries: 0, sweep_at: 1024 });
        let bucket = t.by_hash.entry(key).or_default();
        let before = bucket.len();
        bucket.retain(|w| w.strong_count() > 0);
        let found = bucket.iter().find_map(|w| w.upgrade().filter(|a| **a == *value.borrow()));
        let arc = found.unwrap_or_else(|| {
            let a = value.into();
            bucket.push(Arc::downgrade(&a));
            a
        });
        t.entries = t.entries + bucket.len() - before;
        if t.entries >= t.sweep_at {
            // Bounded by twice the live values: each sweep leaves only live ones.
            t.by_hash.retain(|_, b| {
                b.retain(|w| w.strong_count() > 0);
                !b.is_empty()
            });
            t.entries = t.by_hash.values().map(Vec::len).sum();
            t.sweep_at = (2 * t.entries).max(1024);
        }
        arc
    }

    /// Entries in the table, dead ones not yet swept included.
    pub fn entries(&self) -> usize {
        self.table.lock().unwrap_or_else(|e| e.into_inner()).as_ref().map_or(0, |t| t.entries)
    }
}

impl<T: ?Sized + PartialEq> Default for Interner<T> {
    fn default() -> Self {
        Interner::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_values_are_one_and_a_dropped_one_is_made_again() {
        let table: Interner<[u32]> = Interner::new();
        let share = |v: Vec<u32>| table.share(hash_of(&v), v);
        let a = share(vec![1, 2, 3]);
        let b = share(vec![1, 2, 3]);
        let c = share(vec![4]);
        assert!(Arc::ptr_eq(&a, &b));
        assert!(!Arc::ptr_eq(&a, &c));
        drop((a, b));
        // Freed with its last holder; an equal one later is a new value.
        let d = share(vec![1, 2, 3]);
        assert_eq!(*d, [1, 2, 3]);
        assert_eq!(Arc::strong_count(&d), 1);
    }

    #[test]
    fn one_key_for_unequal_values_keeps_them_apart() {
        // Every value under one key: told apart by equality alone.
        let table: Interner<[u32]> = Interner::new();
        let a = table.share(7, vec![1]);
        let b = table.share(7, vec![2]);
        assert_eq!((&*a, &*b), (&[1][..], &[2][..]));
        assert!(Arc::ptr_eq(&a, &table.share(7, vec![1])));
    }

    #[test]
    fn a_nan_is_never_shared_and_dead_entries_are_swept() {
        let table: Interner<f64> = Interner::new();
        let a = table.share(0, f64::NAN);
        let b = table.share(0, f64::NAN);
        assert!(!Arc::ptr_eq(&a, &b));
        drop((a, b));
        // Many values made and dropped: the table stays bounded.
        for i in 0..5000u64 {
            drop(table.share(i, i as f64));
        }
        assert!(table.entries() <= 2048, "{} entries", table.entries());
    }
}
