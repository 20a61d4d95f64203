#!/usr/bin/env bash
# Build and run every example, checking what each prints (CI runs this).
# 07 needs the ikt Python package and 02 the Python zenoh client; each is
# installed into a venv when pip can reach PyPI (SKIPPED otherwise).
set -euo pipefail
cd "$(dirname "$0")/.."
IKT=${IKT:-target/release/ikt}
cargo build --release -p ikt-examples --examples -q
check() { # name pattern
  local out
  out=$(cargo run --release -q -p ikt-examples --example "$1")
  echo "$out" | sed "s/^/  $1: /"
  grep -q "$2" <<<"$out" || { echo "examples: $1 did not print '$2'"; exit 1; }
}
check 01_run_in_memory "same numbers twice: yes"
check 03_custom_leaves "tick 2: Success after target_seen=true, target_is_red=true, pick, dest_red"
check 04_new_study "Verdict:"
check 05_two_hosts "same numbers as the in-memory run: yes"
check 06_groot2_tree "spread under every modality: yes"

# 07: a range study from Python, plotted with matplotlib.
. scripts/python-env.sh
PNG=target/07_python.png
rm -f "$PNG"
"$PYVENV/bin/python" examples/07_python.py --out "$PNG" | sed 's/^/  07_python: /'
[ -s "$PNG" ] || { echo "examples: 07 wrote no PNG"; exit 1; }
# 08: speed against the share of liars, from Python.
PNG=target/08_trust.png
rm -f "$PNG"
"$PYVENV/bin/python" examples/08_trust.py --out "$PNG" | tail -3 | sed 's/^/  08_trust: /'
[ -s "$PNG" ] || { echo "examples: 08 wrote no PNG"; exit 1; }

# 02: the Python telemetry reader against a real run.
VENV=${IKT_PY_VENV:-target/py-zenoh}
. scripts/skip.sh
if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c "import zenoh" 2>/dev/null; then
  install /tmp/ikt-pip-zenoh.log sh -c "python3 -m venv '$VENV' && '$VENV/bin/pip' install -q -r examples/02_requirements.txt" || true
fi
if ! "$VENV/bin/python" -c "import zenoh" 2>/dev/null; then
  echo "examples: 7 passed, 1 skipped"
  skip "  02_telemetry" "the Python zenoh client could not be installed from PyPI"
fi
OUT=$(mktemp -d)
# Port 0: the world binds a free port and the run says which ("world at ...").
"$IKT" run scenarios/smoke.toml --set ticks=20000 --set telemetry_every=20 --set stop_when_collected=false \
  --listen "tcp/127.0.0.1:0" --run ex02 --quiet --out "$OUT/run" 2>"$OUT/run.log" &
RUN=$!
trap 'kill $RUN 2>/dev/null || true; rm -rf "$OUT"' EXIT
EP=""
for _ in $(seq 300); do EP=$(sed -n 's/^world at //p' "$OUT/run.log" | head -1); [ -n "$EP" ] && break; sleep 0.1; done
[ -n "$EP" ] || { echo "examples: the run never said where its world listens"; cat "$OUT/run.log"; exit 1; }
"$VENV/bin/python" examples/02_telemetry.py --connect "$EP" --run ex02 --seconds 120 >"$OUT/frames.txt"
wait $RUN
head -3 "$OUT/frames.txt" | sed 's/^/  02_telemetry: /'
tail -1 "$OUT/frames.txt" | sed 's/^/  02_telemetry: /'
grep -q "run finished" "$OUT/frames.txt" || { echo "examples: 02 saw no end of run"; exit 1; }
[ "$(grep -c '^tick ' "$OUT/frames.txt")" -ge 100 ] || { echo "examples: 02 saw too few frames"; exit 1; }
echo "examples: 8 passed"
