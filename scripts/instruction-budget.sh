#!/usr/bin/env bash
# Where a robot-step's instructions go in the fast layout, counted by
# callgrind (repeatable whatever the machine does): the same run as the
# instruction goal's (`ikt scale-point --robots 40 --ticks 2000 --threads 1`),
# in the profiling build (its symbols name the parts; it runs the release
# code, a few instructions in 100 000 apart). Each part is a function's
# inclusive count, so nothing is guessed from samples.
#   bash scripts/instruction-budget.sh [ROBOTS] [TICKS]   (needs valgrind; ~1 min after the build)
set -euo pipefail
cd "$(dirname "$0")/.."
robots=${1:-40}
ticks=${2:-2000}
command -v valgrind > /dev/null || { echo "instruction-budget: valgrind is not installed" >&2; exit 1; }
cargo build --profile profiling -p ikt-launch -q
ikt=${IKT:-target/profiling/ikt}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
valgrind --tool=callgrind --dump-instr=no --callgrind-out-file="$dir/cg.out" \
  "$ikt" scale-point --robots "$robots" --ticks "$ticks" --threads 1 > /dev/null 2>&1
python3 - "$dir/cg.out" "$robots" "$ticks" <<'EOF'
import collections, re, sys
path, robots, ticks = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
names, own, calls = {}, collections.Counter(), collections.Counter()
def name(s):
    m = re.match(r"\((\d+)\)(?: (.*))?", s)
    if not m:
        return s
    if m.group(2) is not None:
        names[m.group(1)] = m.group(2)
    return names.get(m.group(1), m.group(1))
fn, in_call, total = None, False, 0
for line in open(path, errors="replace"):
    if line.startswith("fn="):
        fn = name(line[3:].strip())
    elif line.startswith("cfn="):
        name(line[4:].strip())
    elif line.startswith("calls="):
        in_call = True
    elif line[:1].isdigit() or line[:1] in "+-*":
        parts = line.split()
        cost = int(parts[1]) if len(parts) > 1 else 0
        # A call's line carries the callee's inclusive cost; any other, the function's own.
        (calls if in_call else own)[fn] += cost
        in_call = False
    elif line.startswith(("summary:", "totals:")):
        total = int(line.split()[1])
def inclusive(suffix):
    got = [f for f in set(own) | set(calls) if f.endswith(suffix)]
    if len(got) != 1:
        sys.exit(f"instruction-budget: {len(got)} functions end with {suffix!r}")
    return own[got[0]] + calls[got[0]]
steps = robots * ticks
per = lambda n: f"{n / steps:7.0f}"
agent = inclusive("ikt_agent::agent::Agent::on_sample")
tree = inclusive("ikt_bt::tree::Flat::tick")
world = inclusive("<ikt_world::server::WorldRole as ikt_net::driver::Role>::on_run")
sense = inclusive("ikt_world::physics::Physics::sense")
sample = inclusive("ikt_world::world::World::sample")
apply = inclusive("ikt_world::world::World::apply_on")
pump = inclusive("ikt_net::mem::MemBus::pump")
bus = pump - agent - world
rest = total - pump
print(f"instructions a robot-step ({robots} robots, {ticks} ticks, one thread; {total / 1e6:.1f} M in all, {total / steps:.0f} a robot-step)")
print(f"  the agents' steps (Agent::on_sample)             {per(agent)}")
print(f"    of which the tree (Flat::tick)                 {per(tree)}")
print(f"  the world (its role's runs of actions)           {per(world)}")
print(f"    of which the samples (World::sample)           {per(sample)}")
print(f"      of which sensing (Physics::sense)            {per(sense)}")
print(f"    of which applying (World::apply_on)            {per(apply)}")
print(f"  the bus and the drivers between them             {per(bus)}")
print(f"  start and end                                    {per(rest)}")
print(f"with the bus and the drivers at nothing: {(total - bus) / 1e6:.1f} M; the goal: 180 M ({180e6 / steps:.0f} a robot-step)")
EOF
