#!/usr/bin/env bash
# The viewer in a real headless Chromium during a live run, and a replay of a
# recording with a broken line. Installs Debian's chromium and playwright-core
# from npm if it can; says SKIPPED when it cannot (and fails under CI=true).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/skip.sh
IKT=${IKT:-target/release/ikt}
if ! command -v chromium >/dev/null; then
  install /tmp/ikt-apt-chromium.log sh -c 'apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium' || true
fi
command -v chromium >/dev/null || skip viewer "chromium is not installed and cannot be installed here"
command -v node >/dev/null || skip viewer "node is not installed"
PW=$(mktemp -d)
PIDS=()
cleanup() { for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; rm -rf "$PW"; }
trap cleanup EXIT
install "$PW/npm.log" sh -c "cd '$PW' && npm install --no-audit --no-fund playwright-core@1" ||
  skip viewer "playwright-core cannot be installed from npm"
cp scripts/viewer-test.mjs "$PW/"
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
wait_http() { for _ in $(seq 100); do curl -fsS "http://127.0.0.1:$1/" >/dev/null 2>&1 && return 0; sleep 0.1; done; echo "viewer: no server on $1"; exit 1; }
LP=$(port); RP=$(port)
# A long live run (stopped by this script), telemetry every 10 ticks.
"$IKT" run scenarios/paper.toml --set ticks=5000000 --set stop_when_collected=false --view --view-port "$LP" --quiet --out "$PW/live" </dev/null 2>"$PW/live.log" &
PIDS+=($!)
# A short recorded run, with one broken line spliced in, replayed.
"$IKT" run scenarios/smoke.toml --set ticks=400 --record --quiet --out "$PW/rec" </dev/null
sed -i '5i {"tick": "this is not a telemetry frame"' "$PW/rec/telemetry.jsonl"
"$IKT" view --replay "$PW/rec" --port "$RP" >/dev/null &
PIDS+=($!)
# 1 000 robots on the in-memory bus, a frame every 10 ticks, replayed.
BP=$(port)
"$IKT" run scenarios/paper.toml --layout tasks --transport mem --set robots.ignorant=999 --set ticks=500 \
  --set arena.spawn_side=2000 --record --quiet --out "$PW/big" </dev/null
BIG_FRAMES=$(wc -l <"$PW/big/telemetry.jsonl")
"$IKT" view --replay "$PW/big" --port "$BP" >/dev/null &
PIDS+=($!)
wait_http "$LP"; wait_http "$RP"; wait_http "$BP"
mkdir -p target
node "$PW/viewer-test.mjs" "http://127.0.0.1:$LP/" "http://127.0.0.1:$RP/" target/viewer-screenshot.png 40 \
  "http://127.0.0.1:$BP/" "$BIG_FRAMES"
