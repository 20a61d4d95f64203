#!/usr/bin/env bash
# Instructions per tick of one robot process against one echo process of the
# bare lockstep, each in a live 40-process lockstep (`ikt bench
# --only-processes`), counted by callgrind (repeatable whatever the machine
# does). Robot 0 and echo 0 run under valgrind; the other 39 run as usual.
# Two lengths, and the difference per tick, so start-up cancels out.
#   bash scripts/profile-robot.sh [ROBOTS]      (needs valgrind; ~2 min)
set -euo pipefail
cd "$(dirname "$0")/.."
robots=${1:-40}
command -v valgrind > /dev/null || { echo "profile-robot: valgrind is not installed" >&2; exit 1; }
cargo build --profile profiling -p ikt-launch -q
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
for ticks in 500 2500; do
  IKT_PROFILE_ROBOT0="valgrind --tool=callgrind --callgrind-out-file=$dir/$ticks-%p.out" \
    target/profiling/ikt bench --robots "$robots" --ticks "$ticks" --only-processes > "$dir/bench-$ticks.txt" 2>&1
done
python3 - "$dir" <<'EOF'
import glob, re, subprocess, sys
d = sys.argv[1]
def totals(ticks):
    out = {}
    for f in glob.glob(f"{d}/{ticks}-*.out"):
        text = open(f, errors="replace").read()
        kind = "robot" if re.search(r"^cmd:.* agent ", text, re.M) else "echo"
        total = int(re.search(r"^(?:summary|totals): (\d+)", text, re.M).group(1))
        ann = subprocess.run(["callgrind_annotate", "--inclusive=yes", f], capture_output=True, text=True).stdout
        own = re.search(r"^\s*([\d,]+) .*ikt_agent::agent::Agent::on_sample \[", ann, re.M)
        out[kind] = (total, int(own.group(1).replace(",", "")) if own else 0)
    return out
a, b = totals(500), totals(2500)
for kind in ("robot", "echo"):
    per = (b[kind][0] - a[kind][0]) / 2000
    own = (b[kind][1] - a[kind][1]) / 2000
    extra = f", of which the agent's step (Agent::on_sample) {own:.0f}" if kind == "robot" else ""
    print(f"{kind} process: {per:.0f} instructions per tick{extra}")
print(f"robot / echo: {(b['robot'][0] - a['robot'][0]) / (b['echo'][0] - a['echo'][0]):.2f}")
EOF
