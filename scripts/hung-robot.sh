#!/usr/bin/env bash
# A hung robot, or a hub that stops reading, costs at most `timing.strikes`
# deadlines: `ikt run scenarios/smoke.toml` undisturbed, then with robot 3's
# process stopped (SIGSTOP: it keeps its token, it never acts) once the run
# passes tick 300; then the same through two host hubs (`--hosts 2`) with
# the hub of robots 5-9 stopped. All with a 2 s deadline. Prints the wall
# times and the bound (undisturbed + 4 deadlines + 10 s); exits 1 if a
# stopped run is past it or the wrong robots are recorded dead.
# Usage: bash scripts/hung-robot.sh   (IKT=path/to/ikt for another build)
set -euo pipefail
cd "$(dirname "$0")/.."
IKT=${IKT:-target/release/ikt}
[ -x "$IKT" ] || cargo build --release -q -p ikt-launch
OUT=$(mktemp -d)
SETS=(--set timing.deadline_ms=2000 --set ticks=3000 --set stop_when_collected=false --quiet)
pids=()
cleanup() { for p in "${pids[@]}"; do kill -CONT "$p" 2>/dev/null || true; kill "$p" 2>/dev/null || true; done; rm -rf "$OUT"; }
trap cleanup EXIT
wall() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["wall_seconds"])' "$1/summary.json"; }
field() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1/summary.json" "$2"; }

# stopped NAME PATTERN EXTRA...: run NAME with EXTRA, SIGSTOP the process
# matching PATTERN (with RUN for the run's name) after tick 300; print the line.
stopped() {
  local name=$1 pattern=$2; shift 2
  "$IKT" run scenarios/smoke.toml "${SETS[@]}" "$@" --out "$OUT/$name" --run "$name-$$" &
  local run=$!; pids+=($run)
  # The world writes a time-series row every 100 ticks: wait for tick 300's (bounded).
  for _ in $(seq 600); do
    if [ -f "$OUT/$name/timeseries.csv" ] && grep -q '^300,' "$OUT/$name/timeseries.csv"; then break; fi
    sleep 0.1
  done
  local victim
  victim=$(pgrep -f -- "${pattern//RUN/$name-$$}" | head -1)
  [ -n "$victim" ] || { echo "hung-robot: no process matches ${pattern}" >&2; exit 1; }
  kill -STOP "$victim"; pids+=("$victim")
  local at
  at=$(tail -1 "$OUT/$name/timeseries.csv" | cut -d, -f1)
  wait "$run"
  # Let the stopped process go (it runs in this subshell: the trap cannot see it).
  kill -CONT "$victim" 2>/dev/null || true; kill "$victim" 2>/dev/null || true
  echo "$at $(wall "$OUT/$name") $(field "$OUT/$name" dead_robots | tr -d ' ') $(field "$OUT/$name" struck_out) $(field "$OUT/$name" deadline_misses)"
}

"$IKT" run scenarios/smoke.toml "${SETS[@]}" --out "$OUT/clean" --run "clean-$$"
clean=$(wall "$OUT/clean")
"$IKT" run scenarios/smoke.toml "${SETS[@]}" --hosts 2 --out "$OUT/clean2" --run "clean2-$$"
clean2=$(wall "$OUT/clean2")
status=0
read -r at t dead struck misses < <(stopped robot "agent --run RUN --id 3 ")
bound=$(python3 -c "print(round($clean + 4 * 2 + 10, 2))")
echo "hung-robot: direct: undisturbed ${clean} s; robot 3 stopped after tick ${at}: ${t} s (bound ${bound} s); dead ${dead}, struck out ${struck}, deadline misses ${misses}"
python3 -c "import sys; sys.exit(0 if $t <= $bound and '$dead' == '[3]' else 1)" || status=1
read -r at t dead struck misses < <(stopped hub "host --run RUN .*--robots-from 5 " --hosts 2)
bound=$(python3 -c "print(round($clean2 + 4 * 2 + 10, 2))")
echo "hung-robot: 2 hubs: undisturbed ${clean2} s; the hub of robots 5-9 stopped after tick ${at}: ${t} s (bound ${bound} s); dead ${dead}, struck out ${struck}, deadline misses ${misses}"
python3 -c "import sys; sys.exit(0 if $t <= $bound and '$dead' == '[5,6,7,8,9]' else 1)" || status=1
exit $status
