#!/usr/bin/env bash
# The serial share of a fast-layout tick on two threads: `perf record` of
# `ikt scale-point` (10 000 robots by default), then, over the steady part of
# the run (from 0.3 s after the first tick), the samples of the driving thread
# outside the pool's work (the world taking actions and applying them, the
# bus's queue, subscription changes) against all samples inside it, on
# either thread. Amdahl's bound for two threads follows: 1 / (s + (1 - s) / 2).
# Timings move with the machine; the share moves far less. The serial
# samples are then shared out by what they were doing.
#   bash scripts/serial-share.sh [ROBOTS] [TICKS]   (needs perf; ~1 min)
#   IKT=path/to/ikt bash scripts/serial-share.sh   (another build, e.g. the one before a change;
#     without the profiling build's debug info, inlined frames go unnamed and
#     the breakdown puts them under "the rest")
#   SETS="model.motion=sequential" bash scripts/serial-share.sh   (scenario keys, as `--set`)
set -euo pipefail
cd "$(dirname "$0")/.."
robots=${1:-10000}
ticks=${2:-400}
command -v perf > /dev/null || { echo "serial-share: perf is not installed" >&2; exit 1; }
ikt=${IKT:-target/profiling/ikt}
[ -n "${IKT:-}" ] || cargo build --profile profiling -p ikt-launch -q
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
perf record -q -e cpu-clock -F 1000 --call-graph dwarf,16384 -o "$dir/perf.data" \
  "$ikt" scale-point --robots "$robots" --ticks "$ticks" --threads 2 ${SETS:+$(printf -- '--set %s ' $SETS)} > /dev/null 2>&1
perf script -i "$dir/perf.data" -F comm,time,ip,sym 2> /dev/null > "$dir/perf.txt"
python3 - "$dir/perf.txt" <<'EOF'
import collections, sys
samples, cur = [], None
for line in open(sys.argv[1], errors="replace"):
    if not line.strip():
        if cur:
            samples.append(cur)
        cur = None
    elif not line.startswith((" ", "\t")):
        p = line.split()
        cur = (p[0], float(p[1].rstrip(":")), [])
    elif cur is not None:
        cur[2].append(line.strip().split(None, 1)[-1])
if cur:
    samples.append(cur)
ticking = [t for _, t, fr in samples if any("Barrier::start_tick" in f for f in fr)]
if not ticking:
    sys.exit("serial-share: no tick in the profile (is the profiling build's symbol table there?)")
lo, hi = min(ticking) + 0.3, max(ticking)
# Any parallel iterator's work is the pool's (its maps, and the frees it
# does in place), on whichever thread runs it.
def pooled(fr):
    return any("deliver_parallel" in f or "MapFolder" in f or "bridge_producer_consumer" in f for f in fr)
n = collections.Counter()
for comm, t, fr in samples:
    if lo < t < hi and comm.startswith("ikt-step"):
        n["pool" if pooled(fr) else comm] += 1
driving = max((c for c in n if c != "pool"), key=lambda c: n[c])
s = n[driving] / (n[driving] + n["pool"])
print(f"samples: {dict(n)}")
print(f"serial share {s:.3f} (the driving thread outside the pool); two threads at best {1 / (s + (1 - s) / 2):.2f}x")
# What the driving thread does alone, by the first of these its frames hold
# (the next tick's start and the apply run inside the barrier's take).
parts = [
    ("starting the next tick", ("Barrier::start_tick",)),
    ("applying the actions", ("World::apply_on",)),
    ("taking the actions in order", ("Barrier::take", "take_in_order")),
    ("subscription changes", ("MemBus::apply_changes",)),
    ("radio to the cells' subscribers", ("Subs::deliver",)),
]
by = collections.Counter()
for comm, t, fr in samples:
    if lo < t < hi and comm == driving and not pooled(fr):
        by[next((name for name, marks in parts if any(m in f for f in fr for m in marks)), "the bus's loop, the rest")] += 1
total = sum(by.values())
for name, k in by.most_common():
    print(f"  {name}: {k / total:.0%} ({k} samples)")
EOF
