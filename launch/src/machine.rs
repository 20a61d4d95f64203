//! The machine's own limits, measured in the same run as the figures they
//! bound (`ikt bench --scale`): how long a cache line takes from one core to
//! another, and what a job with no serial part and nothing shared gains on
//! every core. A VM's cores may sit on different dies of their host: then each
//! line one core writes and the other reads (a sample the world wrote, an
//! action an agent wrote) costs that transfer, and two threads gain less than
//! the serial share of a tick alone allows.

use serde::Serialize;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Barrier, Mutex};
use std::time::{Duration, Instant};

/// What was measured.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// Cores the process may use.
    pub cores: usize,
    /// A cache line from one thread to another and back, halved (ns); none on one core.
    pub line_one_way_ns: Option<f64>,
    /// Every core against one on arithmetic alone (no memory, no serial
    /// part): what the host gives of the cores it lends; none on one core.
    pub compute_speedup: Option<Spread>,
    /// Every core against one on a job with no serial part, each core on its
    /// own share of 20 MiB (the working set of 10 000 robots); none on one core.
    pub private_speedup: Option<Spread>,
    /// As `private_speedup`, but each sweep takes the share another core
    /// swept last, as a robot's lines are read on one core after the other
    /// wrote them (a sample, an action); none on one core.
    pub handoff_speedup: Option<Spread>,
}

/// A ratio over alternated pairs.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Spread {
    /// The median pair's.
    pub median: f64,
    /// The lowest pair's.
    pub min: f64,
    /// The highest pair's.
    pub max: f64,
    /// Pairs run.
    pub pairs: usize,
}

impl Spread {
    /// The median, least and greatest of `ratios` (none if empty or not finite).
    pub fn of(mut ratios: Vec<f64>) -> Option<Spread> {
        ratios.retain(|r| r.is_finite());
        ratios.sort_by(f64::total_cmp);
        let (&min, &max) = (ratios.first()?, ratios.last()?);
        Some(Spread { median: ratios[ratios.len() / 2], min, max, pairs: ratios.len() })
    }
}

impl std::fmt::Display for Spread {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.2} ({:.2}-{:.2} in {} pairs)", self.median, self.min, self.max, self.pairs)
    }
}

/// Measure all four (a few seconds).
pub fn measure() -> Machine {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cores < 2 {
        return Machine {
            cores,
            line_one_way_ns: None,
            compute_speedup: None,
            private_speedup: None,
            handoff_speedup: None,
        };
    }
    Machine {
        cores,
        line_one_way_ns: line_one_way_ns(200_000, Duration::from_secs(3)),
        compute_speedup: compute_speedup(cores, 21),
        private_speedup: private_speedup(cores, 21),
        handoff_speedup: handoff_speedup(cores, 21),
    }
}

/// Two threads pass a counter back and forth `rounds` times, each waiting
/// for the other's write: each pass is one line moving between their cores.
/// Gives up (none) after `limit`, as when the two share one core.
pub fn line_one_way_ns(rounds: u64, limit: Duration) -> Option<f64> {
    let turn = AtomicU64::new(0);
    let stop = AtomicBool::new(false);
    let deadline = Instant::now() + limit;
    // Spins on `turn` until it is `want`; false once the other side gave up or time ran out.
    let wait = |want: u64| {
        let mut spins = 0u32;
        while turn.load(Ordering::Acquire) != want {
            std::hint::spin_loop();
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(4096) && (stop.load(Ordering::Relaxed) || Instant::now() > deadline) {
                stop.store(true, Ordering::Relaxed);
                return false;
            }
        }
        true
    };
    std::thread::scope(|s| {
        s.spawn(|| {
            for i in 0..rounds {
                if !wait(2 * i + 1) {
                    return;
                }
                turn.store(2 * i + 2, Ordering::Release);
            }
        });
        // The other thread is running before the clock starts.
        turn.store(1, Ordering::Release);
        if !wait(2) {
            return None;
        }
        let t0 = Instant::now();
        for i in 1..rounds {
            turn.store(2 * i + 1, Ordering::Release);
            if !wait(2 * i + 2) {
                return None;
            }
        }
        Some(t0.elapsed().as_nanos() as f64 / (2 * (rounds - 1)) as f64)
    })
}

/// A chain of multiply-adds (each needs the last), `n` long.
fn arithmetic(seed: u64, n: u64) -> u64 {
    let mut h = seed;
    for i in 0..n {
        h = h.wrapping_mul(6_364_136_223_846_793_005).wrapping_add((h >> 29) ^ i);
    }
    h
}

/// The ratio of `run(false)`'s time (one thread) to `run(true)`'s (every
/// thread), the two alternated `pairs` times.
fn alternated(pairs: usize, mut run: impl FnMut(bool)) -> Option<Spread> {
    let time = |run: &mut dyn FnMut(bool), threaded| {
        let t0 = Instant::now();
        run(threaded);
        t0.elapsed().as_secs_f64()
    };
    Spread::of((0..pairs).map(|_| time(&mut run, false) / time(&mut run, true)).collect())
}

/// `threads` threads each doing one chain, against one thread doing all of
/// them, alternated `pairs` times.
pub fn compute_speedup(threads: usize, pairs: usize) -> Option<Spread> {
    const N: u64 = 4_000_000;
    let chain = |k: u64| std::hint::black_box(arithmetic(std::hint::black_box(k), N));
    alternated(pairs, |threaded| {
        if threaded {
            std::thread::scope(|s| {
                for k in 0..threads as u64 {
                    s.spawn(move || chain(k));
                }
            });
        } else {
            for k in 0..threads as u64 {
                chain(k);
            }
        }
    })
}

/// Records of 2 KiB, as many as robots' state at 10 000 robots.
const RECORDS: usize = 10_000;
const WORDS: usize = 256;
const SWEEPS: usize = 4;

/// One sweep over `recs`: every line of every record read and rewritten, with
/// a little arithmetic each, as a robot-step touches its state.
fn sweep(recs: &mut [u64]) -> u64 {
    let mut h = 0x9e37_79b9_7f4a_7c15u64;
    for rec in recs.chunks_mut(WORDS) {
        for w in rec.iter_mut().step_by(8) {
            h = h.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(*w);
            *w = h;
        }
        for j in 0..64u64 {
            h = h.wrapping_mul(31).wrapping_add(j);
        }
    }
    h
}

/// `threads` threads each sweeping their own share, against one thread
/// sweeping all, alternated `pairs` times (four sweeps a side: short enough
/// that the VM's swings in speed, which last seconds, seldom split a pair).
pub fn private_speedup(threads: usize, pairs: usize) -> Option<Spread> {
    sweep_speedup(threads, pairs, false)
}

/// `private_speedup` with every share handed on: in sweep k thread t sweeps
/// share (t + k) mod threads, all threads waiting for each other between
/// sweeps, so each line was last written on another core. One thread
/// sweeps the same shares in turn.
pub fn handoff_speedup(threads: usize, pairs: usize) -> Option<Spread> {
    sweep_speedup(threads, pairs, true)
}

/// The two sweeps' measurement: 20 MiB in `threads` shares, each thread
/// sweeping one (`hand_on`: the next one every sweep), against one thread
/// sweeping them all in turn.
fn sweep_speedup(threads: usize, pairs: usize, hand_on: bool) -> Option<Spread> {
    let share = RECORDS.div_ceil(threads) * WORDS;
    let parts: Vec<Mutex<Vec<u64>>> = (0..threads).map(|_| Mutex::new(vec![1u64; share])).collect();
    let sweep_part = |p: &Mutex<Vec<u64>>| {
        let mut p = p.lock().unwrap_or_else(|e| e.into_inner());
        std::hint::black_box(sweep(&mut p));
    };
    let between = Barrier::new(threads);
    alternated(pairs, |threaded| {
        if threaded {
            std::thread::scope(|s| {
                for t in 0..threads {
                    let (parts, between) = (&parts, &between);
                    s.spawn(move || {
                        for k in 0..SWEEPS {
                            if hand_on {
                                sweep_part(&parts[(t + k) % threads]);
                                between.wait();
                            } else {
                                sweep_part(&parts[t]);
                            }
                        }
                    });
                }
            });
        } else {
            for _ in 0..SWEEPS {
                parts.iter().for_each(sweep_part);
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spread_is_the_median_and_the_range_of_finite_ratios() {
        let s = Spread::of(vec![1.5, f64::NAN, 1.2, 1.9]).unwrap();
        assert_eq!(s, Spread { median: 1.5, min: 1.2, max: 1.9, pairs: 3 });
        assert_eq!(Spread::of(vec![f64::INFINITY]), None);
        assert_eq!(s.to_string(), "1.50 (1.20-1.90 in 3 pairs)");
    }

    #[test]
    fn the_ping_pong_completes_or_gives_up_in_time() {
        // On any machine: either a positive figure, or none within the limit.
        let t0 = Instant::now();
        if let Some(ns) = line_one_way_ns(1_000, Duration::from_secs(2)) {
            assert!(ns > 0.0 && ns.is_finite(), "{ns}");
        }
        assert!(t0.elapsed() < Duration::from_secs(10));
    }

    #[test]
    fn a_handed_on_sweep_gives_a_ratio_on_any_core_count() {
        for threads in [1, 2, 3] {
            let s = handoff_speedup(threads, 1).expect("a finite ratio");
            assert!(s.median > 0.0 && s.pairs == 1, "{threads} threads: {s}");
        }
    }

    #[test]
    fn a_sweep_touches_every_record() {
        let mut a = vec![1u64; 2 * WORDS];
        sweep(&mut a);
        assert!(a.iter().step_by(8).all(|&w| w != 1), "every line rewritten");
        assert!(a.iter().skip(1).step_by(8).all(|&w| w == 1), "nothing else");
    }
}
