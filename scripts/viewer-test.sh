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
# Every server binds port 0 and says where it listens ("viewer at URL"): no
# port is picked here and released for someone else to take.
url_in() { for _ in $(seq 300); do u=$(grep -o 'viewer at http://[0-9.:]*/' "$1" | head -1 | cut -d' ' -f3); [ -n "$u" ] && { echo "$u"; return 0; }; sleep 0.1; done; echo "viewer: no URL in $1" >&2; cat "$1" >&2; exit 1; }
# A long live run (stopped by this script), telemetry every 10 ticks.
"$IKT" run scenarios/paper.toml --set ticks=5000000 --set stop_when_collected=false --view --view-port 0 --quiet --out "$PW/live" </dev/null 2>"$PW/live.log" &
PIDS+=($!)
# A short recorded run of robot groups, with one broken line spliced in, replayed.
"$IKT" run scenarios/groups.toml --set ticks=400 --record --quiet --out "$PW/rec" </dev/null
sed -i '5i {"tick": "this is not a telemetry frame"' "$PW/rec/telemetry.jsonl"
"$IKT" view --replay "$PW/rec" --port 0 >"$PW/rec.url" &
PIDS+=($!)
# 1 000 robots on the in-memory bus, a frame every 10 ticks, replayed.
"$IKT" run scenarios/paper.toml --layout tasks --transport mem --set robots.ignorant=999 --set ticks=500 \
  --set arena.spawn_side=2000 --record --quiet --out "$PW/big" </dev/null
BIG_FRAMES=$(wc -l <"$PW/big/telemetry.jsonl")
"$IKT" view --replay "$PW/big" --port 0 >"$PW/big.url" &
PIDS+=($!)
LIVE=$(url_in "$PW/live.log"); REC=$(url_in "$PW/rec.url"); BIG=$(url_in "$PW/big.url")
mkdir -p target
node "$PW/viewer-test.mjs" "$LIVE" "$REC" target/viewer-screenshot.png 40 "$BIG" "$BIG_FRAMES"
