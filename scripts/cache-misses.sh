#!/usr/bin/env bash
# Simulated cache misses a robot-step at 10 000 robots, one thread
# (`valgrind --tool=cachegrind`, repeatable whatever the machine does), under
# two last-level caches: 2 MiB, and this machine's own L3 as its kernel
# reports it. A layout change can gain in one and not in the other; timed,
# alternated pairs decide (docs/performance.md). Each figure is the difference
# of an 80- and a 40-tick run, so start-up and tick 0 cancel out.
#   bash scripts/cache-misses.sh [IKT]   (needs valgrind; ~2 min after the build)
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind > /dev/null || { echo "cache-misses: valgrind is not installed" >&2; exit 1; }
if [ $# -ge 1 ]; then
  ikt=$1
else
  cargo build --release -p ikt-launch -q
  ikt=target/release/ikt
fi
[ -x "$ikt" ] || { echo "cache-misses: $ikt is not an executable ikt" >&2; exit 2; }
robots=10000
l3=/sys/devices/system/cpu/cpu0/cache/index3
own=""
if [ -r "$l3/size" ] && [ -r "$l3/ways_of_associativity" ] && [ -r "$l3/coherency_line_size" ]; then
  kib=$(tr -dc 0-9 < "$l3/size")
  ways=$(cat "$l3/ways_of_associativity")
  line=$(cat "$l3/coherency_line_size")
  # cachegrind takes a power of two of sets: round down to one (a 30 MiB L3 is simulated as 16 MiB).
  sets=$((kib * 1024 / (ways * line)))
  p=1
  while [ $((p * 2)) -le "$sets" ]; do p=$((p * 2)); done
  [ "$p" -ne "$sets" ] && echo "this machine's L3 ($kib KiB, $ways-way) simulated with $p sets, not $sets"
  own="$((p * ways * line)),$ways,$line"
fi
dir=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2> /dev/null || true; done
  rm -rf "$dir"
}
trap cleanup EXIT
# One model at a time, its two runs side by side.
count() {
  local ll=$1 tag=$2
  pids=()
  for ticks in 40 80; do
    valgrind --tool=cachegrind --cache-sim=yes --LL="$ll" --cachegrind-out-file="$dir/$tag-$ticks.out" \
      "$ikt" scale-point --robots "$robots" --ticks "$ticks" --threads 1 > "$dir/$tag-$ticks.log" 2>&1 &
    pids+=($!)
  done
  for i in "${!pids[@]}"; do
    if ! wait "${pids[$i]}"; then
      echo "cache-misses: the run under --LL=$ll failed; its last lines:" >&2
      tail -5 "$dir/$tag-$(( (i + 1) * 40 )).log" >&2
      exit 1
    fi
  done
  pids=()
  python3 - "$dir/$tag-40.out" "$dir/$tag-80.out" "$robots" "$ll" <<'EOF'
import sys
def totals(path):
    events = None
    for line in open(path):
        if line.startswith("events:"):
            events = line.split()[1:]
        if line.startswith("summary:"):
            return dict(zip(events, map(int, line.split()[1:])))
    sys.exit(f"cache-misses: no summary in {path}")
a, b = totals(sys.argv[1]), totals(sys.argv[2])
steps = int(sys.argv[3]) * 40
d = {k: (b[k] - a[k]) / steps for k in a}
size, ways, line = sys.argv[4].split(",")
print(f"last level {int(size) // 1024} KiB, {ways}-way: {d['Ir']:.0f} instructions, "
      f"{d['DLmr'] + d['DLmw']:.1f} last-level misses ({d['DLmr']:.1f} reads, {d['DLmw']:.1f} writes), "
      f"{d['D1mr'] + d['D1mw']:.1f} L1 data misses and {d['I1mr']:.1f} L1 instruction misses a robot-step")
EOF
}
echo "cache-misses: $ikt scale-point --robots $robots, one thread, ticks 80 - 40"
count 2097152,16,64 two
if [ -n "$own" ]; then
  count "$own" own
else
  echo "this machine's L3 is not listed under $l3: the 2 MiB model only"
fi
