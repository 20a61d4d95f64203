//! The fast layout's threads: one work-stealing pool (rayon) shared by the
//! in-memory bus (the agents' steps of a tick) and the world (its per-robot
//! sensing). Work within a tick is independent given its inputs; results are
//! always merged in input order, so every thread count gives the same run.

use rayon::prelude::*;
use std::sync::Arc;

/// How many threads a run steps on. `Pool::one()` is the single-threaded path
/// (no pool, no synchronisation); clones share one pool.
#[derive(Clone, Debug, Default)]
pub struct Pool(Option<Arc<rayon::ThreadPool>>);

impl Pool {
    /// One thread: everything on the caller's.
    pub fn one() -> Pool {
        Pool(None)
    }

    /// `threads` threads (1 or 0: the single-threaded path).
    pub fn new(threads: usize) -> Result<Pool, String> {
        if threads <= 1 {
            return Ok(Pool(None));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("ikt-step-{i}"))
            .build()
            .map(|p| Pool(Some(Arc::new(p))))
            .map_err(|e| format!("cannot start {threads} threads: {e}"))
    }

    /// The machine's cores (what `--threads` defaults to).
    pub fn cores() -> usize {
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    }

    /// Threads this pool steps on.
    pub fn threads(&self) -> usize {
        self.0.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// `f` of every item, in item order, on the pool's threads when there
    /// is more than one (the caller waits).
    pub fn map<T: Sync, R: Send>(&self, items: &[T], f: impl Fn(&T) -> R + Sync + Send) -> Vec<R> {
        match &self.0 {
            Some(p) if items.len() > 1 => p.install(|| items.par_iter().map(f).collect()),
            _ => items.iter().map(f).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_in_input_order_whatever_the_threads() {
        let items: Vec<u64> = (0..10_000).collect();
        let one = Pool::one().map(&items, |x| x * x);
        for n in [2, 3, 7] {
            let p = Pool::new(n).unwrap();
            assert_eq!(p.threads(), n);
            // Each item on whichever thread: the order is still the input's.
            assert_eq!(p.map(&items, |x| x * x), one, "{n} threads");
        }
        assert_eq!(Pool::new(1).unwrap().threads(), 1);
    }
}
