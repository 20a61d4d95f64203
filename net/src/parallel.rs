//! The fast layout's threads: one work-stealing pool (rayon) shared by the
//! in-memory bus (the agents' steps of a tick) and the world (its per-robot
//! sensing). Work within a tick is independent given its inputs; results are
//! always merged in input order, so every thread count gives the same run.

use rayon::prelude::*;
use std::sync::Arc;

/// How many threads a run steps on. `Pool::one()` is the single-threaded path
/// (no pool, no synchronisation); clones share one pool.
#[derive(Clone, Debug, Default)]
pub struct Pool {
    pool: Option<Arc<rayon::ThreadPool>>,
    /// Fewer items than this are done on the caller's thread.
    min_batch: usize,
}

/// Below this many robots a tick's steps are cheaper on one thread than the
/// hand-over to another costs (`ikt bench --scale` on 2 cores: 2 threads ran
/// 0.88 of one thread's ticks/s at 40 robots, 0.96 at 400, 1.06 at 1 000).
pub const MIN_BATCH: usize = 1000;

impl Pool {
    /// One thread: everything on the caller's.
    pub fn one() -> Pool {
        Pool { pool: None, min_batch: MIN_BATCH }
    }

    /// `threads` threads (1 or 0: the single-threaded path).
    pub fn new(threads: usize) -> Result<Pool, String> {
        if threads <= 1 {
            return Ok(Pool::one());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("ikt-step-{i}"))
            .build()
            .map(|p| Pool { pool: Some(Arc::new(p)), min_batch: MIN_BATCH })
            .map_err(|e| format!("cannot start {threads} threads: {e}"))
    }

    /// Share out batches of `n` items or more (tests: small runs through the threaded path).
    pub fn min_batch(mut self, n: usize) -> Pool {
        self.min_batch = n.max(2);
        self
    }

    /// Would a batch of `n` items be shared out?
    pub fn shares(&self, n: usize) -> bool {
        self.pool.is_some() && n >= self.min_batch
    }

    /// The machine's cores (what `--threads` defaults to).
    pub fn cores() -> usize {
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    }

    /// Threads this pool steps on.
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// Run `f` on one of the pool's threads (the caller waits), so that the
    /// code driving a run is itself a worker: `map` then shares out work
    /// without waking a thread from outside, and no extra thread competes
    /// for the cores while the idle workers wait for the next batch.
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(p) => p.install(f),
            None => f(),
        }
    }

    /// `f` of every item, in item order, on the pool's threads when there
    /// is more than one (the caller waits).
    pub fn map<T: Sync, R: Send>(&self, items: &[T], f: impl Fn(&T) -> R + Sync + Send) -> Vec<R> {
        match &self.pool {
            Some(p) if self.shares(items.len()) => p.install(|| items.par_iter().map(f).collect()),
            _ => items.iter().map(f).collect(),
        }
    }

    /// `map`, shared out whenever there are threads and two items or more:
    /// for few items that are each much work.
    pub fn map_shared<T: Sync, R: Send>(&self, items: &[T], f: impl Fn(&T) -> R + Sync + Send) -> Vec<R> {
        match &self.pool {
            Some(p) if items.len() > 1 => p.install(|| items.par_iter().with_max_len(1).map(f).collect()),
            _ => items.iter().map(f).collect(),
        }
    }

    /// `map`, each item handed to `f` by value (and so dropped on the
    /// thread that took it, not on the caller's).
    pub fn map_owned<T: Send, R: Send>(&self, items: Vec<T>, f: impl Fn(T) -> R + Sync + Send) -> Vec<R> {
        match &self.pool {
            Some(p) if self.shares(items.len()) => p.install(|| items.into_par_iter().map(f).collect()),
            _ => items.into_iter().map(f).collect(),
        }
    }

    /// `map_owned`, with `beside` run meanwhile as one more piece of the
    /// work (on the caller's thread while the others start on the items);
    /// without sharing out, `beside` first.
    pub fn map_owned_beside<T: Send, R: Send>(
        &self,
        items: Vec<T>,
        beside: impl FnOnce() + Send,
        f: impl Fn(T) -> R + Sync + Send,
    ) -> Vec<R> {
        match &self.pool {
            Some(p) if self.shares(items.len()) => {
                p.install(|| rayon::join(beside, || items.into_par_iter().map(f).collect()).1)
            }
            _ => {
                beside();
                items.into_iter().map(f).collect()
            }
        }
    }

    /// `f` of every index below `n`, its results in index order, on the
    /// pool's threads when there is more than one.
    pub fn map_range<R: Send>(&self, n: usize, f: impl Fn(usize) -> R + Sync + Send) -> Vec<R> {
        match &self.pool {
            Some(p) if self.shares(n) => p.install(|| (0..n).into_par_iter().map(f).collect()),
            _ => (0..n).map(f).collect(),
        }
    }

    /// `f` of every item and its index, in place, its results in item
    /// order, on the pool's threads when there is more than one.
    pub fn map_mut<T: Send, R: Send>(&self, items: &mut [T], f: impl Fn(usize, &mut T) -> R + Sync + Send) -> Vec<R> {
        match &self.pool {
            Some(p) if self.shares(items.len()) => {
                p.install(|| items.par_iter_mut().enumerate().map(|(i, t)| f(i, t)).collect())
            }
            _ => items.iter_mut().enumerate().map(|(i, t)| f(i, t)).collect(),
        }
    }

    /// `f` of the i-th item of each list in place (as far as the shorter
    /// goes), on the pool's threads when there is more than one; the two
    /// halves of each result in two lists, in item order.
    pub fn zip_mut_unzip<T: Send, U: Send, R: Send, S: Send>(
        &self,
        a: &mut [T],
        b: &mut [U],
        f: impl Fn(usize, &mut T, &mut U) -> (R, S) + Sync + Send,
    ) -> (Vec<R>, Vec<S>) {
        match &self.pool {
            Some(p) if self.shares(a.len().min(b.len())) => {
                p.install(|| a.par_iter_mut().zip(b.par_iter_mut()).enumerate().map(|(i, (t, u))| f(i, t, u)).unzip())
            }
            _ => a.iter_mut().zip(b.iter_mut()).enumerate().map(|(i, (t, u))| f(i, t, u)).unzip(),
        }
    }

    /// The index of the first item `f` picks, if any, looked for on the
    /// pool's threads when there is more than one.
    pub fn position<T: Sync>(&self, items: &[T], f: impl Fn(&T) -> bool + Sync + Send) -> Option<usize> {
        match &self.pool {
            Some(p) if self.shares(items.len()) => p.install(|| items.par_iter().position_first(f)),
            _ => items.iter().position(f),
        }
    }

    /// The indices of the items `f` picks, in order, found on the pool's
    /// threads when there is more than one (a serial pass over every item
    /// for the few that need one is then a pass over the few).
    pub fn positions<T: Sync>(&self, items: &[T], f: impl Fn(usize, &T) -> bool + Sync + Send) -> Vec<usize> {
        match &self.pool {
            Some(p) if self.shares(items.len()) => {
                p.install(|| items.par_iter().enumerate().filter(|(i, t)| f(*i, t)).map(|(i, _)| i).collect())
            }
            _ => items.iter().enumerate().filter(|(i, t)| f(*i, t)).map(|(i, _)| i).collect(),
        }
    }

    /// `f` on every item in place, on the pool's threads when there is more
    /// than one (what `f` drops is freed there too).
    pub fn each_mut<T: Send>(&self, items: &mut [T], f: impl Fn(&mut T) + Sync + Send) {
        match &self.pool {
            Some(p) if self.shares(items.len()) => p.install(|| items.par_iter_mut().for_each(f)),
            _ => items.iter_mut().for_each(f),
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
            let p = Pool::new(n).unwrap().min_batch(2);
            assert_eq!(p.threads(), n);
            // Each item on whichever thread: the order is still the input's.
            assert_eq!(p.map(&items, |x| x * x), one, "{n} threads");
            assert_eq!(p.map_owned(items.clone(), |x| x * x), one, "{n} threads, owned");
            assert_eq!(p.map_range(items.len(), |i| items[i] * items[i]), one, "{n} threads, by index");
            let mut squared = items.clone();
            p.each_mut(&mut squared, |x| *x *= *x);
            assert_eq!(squared, one, "{n} threads, in place");
            let mut indexed = items.clone();
            let doubled = p.map_mut(&mut indexed, |i, x| {
                *x *= *x;
                2 * i as u64
            });
            assert_eq!(indexed, one, "{n} threads, in place with the index");
            assert_eq!(doubled, (0..10_000).map(|i| 2 * i).collect::<Vec<u64>>(), "{n} threads, the index");
            let (mut xs, mut ys) = (items.clone(), vec![0u64; items.len() + 3]);
            let (idx, odd) = p.zip_mut_unzip(&mut xs, &mut ys, |i, x, y| {
                *y = *x * *x;
                (i, *x % 2 == 1)
            });
            assert!(ys[..items.len()] == one[..] && ys[items.len()..] == [0; 3], "{n} threads, two lists");
            assert!(idx.iter().enumerate().all(|(k, &i)| k == i), "{n} threads, two lists in order");
            assert!(odd.iter().enumerate().all(|(k, &o)| o == (k % 2 == 1)), "{n} threads, the second halves");
            assert_eq!(p.position(&items, |x| *x > 6_000 && x % 7 == 0), Some(6_006), "{n} threads, position");
            assert_eq!(p.position(&items, |x| *x > 10_000), None, "{n} threads, no position");
            let picked = p.positions(&items, |i, x| i % 3 == 0 && x % 2 == 0);
            assert_eq!(picked, (0..10_000).filter(|i| i % 6 == 0).collect::<Vec<usize>>(), "{n} threads, positions");
        }
        assert_eq!(Pool::new(1).unwrap().threads(), 1);
    }
}
