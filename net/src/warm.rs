//! Bringing a receiver's state toward the cache before its message comes.
//!
//! With 10 000 robots stepped in turn on one thread, each robot's driver and
//! agent (some 1.7 KB, read and written every step) have left the cache by
//! the time its next sample comes: a dozen last-level misses a step, paid one
//! after another. The in-memory bus knows who is next (samples go out in
//! robot order), so it asks the memory for the next robot's state while the
//! current one steps.

/// Where a receiver's state lies: the lines to prefetch. A plain address,
/// never read through: prefetching memory that has since been freed or
/// reused is harmless (it only warms the cache), so no lifetime ties it to
/// the state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Warm {
    addr: usize,
    len: usize,
}

/// A cache line on the machines this runs on.
const LINE: usize = 64;

/// At most this much is prefetched per receiver (a larger state is warmed from its start).
const MAX_BYTES: usize = 4096;

impl Warm {
    /// The memory `v` lies in.
    pub fn of<T>(v: &T) -> Warm {
        Warm { addr: v as *const T as usize, len: std::mem::size_of::<T>().min(MAX_BYTES) }
    }

    /// How many bytes it names.
    pub(crate) fn len(self) -> usize {
        self.len
    }

    /// Ask for every line of it, without waiting for any.
    #[inline]
    pub fn prefetch(self) {
        let end = self.addr.saturating_add(self.len);
        let mut at = self.addr & !(LINE - 1);
        while at < end {
            line(at);
            let Some(next) = at.checked_add(LINE) else { break };
            at = next;
        }
    }
}

/// Whether receivers' states of `bytes` in all are worth prefetching: when
/// they overflow this machine's last-level cache (as its kernel reports it;
/// 8 MiB where it does not). Below that they stay in the cache from one tick
/// to the next, and a prefetch is instructions for nothing: measured on the
/// development VM (16 MiB), 1-3% slower at 400-2 000 robots, 17% faster at
/// 10 000 (docs/performance.md).
pub fn worth_it(bytes: usize) -> bool {
    static CACHE: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    bytes > *CACHE.get_or_init(|| last_level_cache().unwrap_or(8 << 20))
}

/// The largest cache of cpu0 that sysfs lists, in bytes.
fn last_level_cache() -> Option<usize> {
    let dir = std::fs::read_dir("/sys/devices/system/cpu/cpu0/cache").ok()?;
    dir.filter_map(|e| std::fs::read_to_string(e.ok()?.path().join("size")).ok())
        .filter_map(|s| parse_size(s.trim()))
        .max()
}

/// A sysfs cache size: "16384K", "32M", or bytes.
fn parse_size(s: &str) -> Option<usize> {
    let (digits, unit) = match s.find(|c: char| !c.is_ascii_digit()) {
        Some(i) => s.split_at(i),
        None => (s, ""),
    };
    let n: usize = digits.parse().ok()?;
    let times = match unit {
        "" => 1,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        _ => return None,
    };
    n.checked_mul(times)
}

#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn line(addr: usize) {
    use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
    // SAFETY: a prefetch is a hint that never faults and reads nothing into
    // the program: any address is sound, mapped or not, freed or not. (It is
    // `unsafe` only as a `target_feature` function; SSE is in every x86-64.)
    unsafe { _mm_prefetch::<_MM_HINT_T0>(addr as *const i8) }
}

#[cfg(not(target_arch = "x86_64"))]
#[inline(always)]
fn line(_addr: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_address_can_be_warmed_and_a_large_state_is_capped() {
        let v = [7u8; 10_000];
        let w = Warm::of(&v);
        assert_eq!(w.len, MAX_BYTES);
        w.prefetch();
        // Freed memory, and addresses nothing is mapped at: a hint, never a fault.
        let gone = Warm::of(&*Box::new([0u64; 64]));
        gone.prefetch();
        Warm { addr: 0, len: 256 }.prefetch();
        Warm { addr: usize::MAX - 100, len: 50 }.prefetch();
        Warm { addr: usize::MAX - 10, len: MAX_BYTES }.prefetch();
        assert_eq!(v[9_999], 7);
    }

    #[test]
    fn cache_sizes_as_sysfs_gives_them() {
        assert_eq!(parse_size("16384K"), Some(16 << 20));
        assert_eq!(parse_size("32M"), Some(32 << 20));
        assert_eq!(parse_size("512"), Some(512));
        assert_eq!(parse_size("1G"), Some(1 << 30));
        for bad in ["", "K", "12Q", "-1K", "99999999999999999999K", "4 K"] {
            assert_eq!(parse_size(bad), None, "{bad:?}");
        }
        // A small swarm is never worth it; one far past any cache is.
        assert!(!worth_it(100 * 1808));
        assert!(worth_it(1 << 40));
    }
}
