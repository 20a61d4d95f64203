#!/usr/bin/env bash
# Several machines, simulated with Linux network namespaces joined by veth
# pairs (TCP between the namespaces' own addresses):
#   1. direct: the world-server in ns "w", robots 0-4 in ns "a", 5-9 in ns "b";
#   2. routed: a zenoh router (`ikt router`, standing in for zenohd) in ns "w",
#      the world-server and robots 0-4 in ns "a", robots 5-9 in ns "b";
#   3. and 4. the same two over TLS (`--tls`: mutual authentication, access
#      control at the hub), with certificates naming the hub's addresses;
#   5. and 6. host hubs: the world-server (`--hubs`) in ns "w", one `ikt host`
#      in ns "a" (robots 0-4, which it starts, connected to it on a's loopback)
#      and one in ns "b" (5-9), plain and over TLS.
# Each run must give the same numbers as the same scenario and seed in one
# process on the in-memory bus. Needs root and `ip netns`; skips otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."
IKT=${IKT:-target/release/ikt}
SCEN=scenarios/smoke.toml
SETS=(--set ticks=3000 --set modality=EBU)
TAG=ikt$$
W=$TAG-w A=$TAG-a B=$TAG-b
PIDS=()

cleanup() {
  for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  for n in $W $A $B; do ip netns del "$n" 2>/dev/null || true; done
  rm -rf "$OUT"
}
OUT=$(mktemp -d)
trap cleanup EXIT

. scripts/skip.sh
ip netns add "$W" 2>/dev/null || skip multihost "cannot create network namespaces here: need root and iproute2"
ip netns add "$A"; ip netns add "$B"
for n in $W $A $B; do ip -n "$n" link set lo up; done
# w <-> a on 10.203.1.0/24, w <-> b on 10.203.2.0/24; a <-> b via w's forwarding.
ip link add "$TAG-wa" netns "$W" type veth peer name "$TAG-aw" netns "$A"
ip link add "$TAG-wb" netns "$W" type veth peer name "$TAG-bw" netns "$B"
ip -n "$W" addr add 10.203.1.1/24 dev "$TAG-wa"; ip -n "$A" addr add 10.203.1.2/24 dev "$TAG-aw"
ip -n "$W" addr add 10.203.2.1/24 dev "$TAG-wb"; ip -n "$B" addr add 10.203.2.2/24 dev "$TAG-bw"
for l in "$W $TAG-wa" "$W $TAG-wb" "$A $TAG-aw" "$B $TAG-bw"; do set -- $l; ip -n "$1" link set "$2" up; done
ip -n "$A" route add 10.203.2.0/24 via 10.203.1.1
ip -n "$B" route add 10.203.1.0/24 via 10.203.2.1
ip netns exec "$W" sysctl -qw net.ipv4.ip_forward=1

"$IKT" run $SCEN "${SETS[@]}" --layout tasks --transport mem --quiet --out "$OUT/mem"

wait_all() { # pids: robots end by themselves after the final sample
  local end=$((SECONDS + 20))
  for p in "$@"; do
    while kill -0 "$p" 2>/dev/null; do
      [ $SECONDS -lt $end ] || { echo "multihost: robot launcher $p did not end"; exit 1; }
      sleep 0.1
    done
    wait "$p" || { echo "multihost: robot launcher $p failed"; exit 1; }
  done
}

wait_ready() { # fifo
  local line
  if ! read -r -t 30 line <"$1" || [ "${line%% *}" != READY ]; then echo "multihost: no READY"; exit 1; fi
}

compare() { # dir
  "$IKT" same "$OUT/mem" "$1" >/dev/null || { echo "multihost: results differ in $1"; exit 1; }
}

# direct RUN SCHEME [--tls DIR]: world in w, robots 0-4 in a, 5-9 in b
direct() {
  local run=$1 sch=$2; shift 2
  rm -f "$OUT/w.fifo"; mkfifo "$OUT/w.fifo"
  ip netns exec "$W" "$IKT" world $SCEN "${SETS[@]}" --run "$run" --listen "$sch/10.203.1.1:7447" --listen "$sch/10.203.2.1:7447" \
    --out "$OUT/$run" "$@" >"$OUT/w.fifo" &
  WPID=$!; PIDS+=($WPID)
  exec 3<"$OUT/w.fifo"; wait_ready /dev/fd/3
  ip netns exec "$A" "$IKT" run $SCEN "${SETS[@]}" --run "$run" --connect "$sch/10.203.1.1:7447" --robots-from 0 --robots-to 4 --quiet "$@" & R1=$!; PIDS+=($R1)
  ip netns exec "$B" "$IKT" run $SCEN "${SETS[@]}" --run "$run" --connect "$sch/10.203.2.1:7447" --robots-from 5 --robots-to 9 --quiet "$@" & R2=$!; PIDS+=($R2)
  cat <&3 >/dev/null & PIDS+=($!)
  wait $WPID
  wait_all $R1 $R2
  exec 3<&-
  compare "$OUT/$run"
}

# routed RUN SCHEME [--tls DIR]: router in w, world and robots 0-4 in a, 5-9 in b
routed() {
  local run=$1 sch=$2; shift 2
  local guard=()
  [ $# -eq 0 ] || guard=(--run "$run" --robots 10)
  rm -f "$OUT/r.fifo"; mkfifo "$OUT/r.fifo"
  ip netns exec "$W" "$IKT" router --listen "$sch/10.203.1.1:7448" --listen "$sch/10.203.2.1:7448" "$@" "${guard[@]}" >"$OUT/r.fifo" &
  RPID=$!; PIDS+=($RPID)
  exec 4<"$OUT/r.fifo"; wait_ready /dev/fd/4
  rm -f "$OUT/w.fifo"; mkfifo "$OUT/w.fifo"
  ip netns exec "$A" "$IKT" world $SCEN "${SETS[@]}" --run "$run" --connect "$sch/10.203.1.1:7448" --out "$OUT/$run" "$@" >"$OUT/w.fifo" &
  WPID=$!; PIDS+=($WPID)
  exec 3<"$OUT/w.fifo"; wait_ready /dev/fd/3
  ip netns exec "$A" "$IKT" run $SCEN "${SETS[@]}" --run "$run" --connect "$sch/10.203.1.1:7448" --robots-from 0 --robots-to 4 --quiet "$@" & R1=$!; PIDS+=($R1)
  ip netns exec "$B" "$IKT" run $SCEN "${SETS[@]}" --run "$run" --connect "$sch/10.203.2.1:7448" --robots-from 5 --robots-to 9 --quiet "$@" & R2=$!; PIDS+=($R2)
  cat <&3 >/dev/null & PIDS+=($!)
  wait $WPID
  wait_all $R1 $R2
  exec 3<&- 4<&-
  compare "$OUT/$run"
  kill -TERM $RPID; wait $RPID 2>/dev/null || true
}

# hubs RUN SCHEME [--tls DIR]: world in w, a hub with robots 0-4 in a, one with 5-9 in b
hubs() {
  local run=$1 sch=$2; shift 2
  rm -f "$OUT/w.fifo"; mkfifo "$OUT/w.fifo"
  ip netns exec "$W" "$IKT" world $SCEN "${SETS[@]}" --run "$run" --hub-ranges 0-4,5-9 --listen "$sch/10.203.1.1:7447" --listen "$sch/10.203.2.1:7447" \
    --out "$OUT/$run" "$@" >"$OUT/w.fifo" &
  WPID=$!; PIDS+=($WPID)
  exec 3<"$OUT/w.fifo"; wait_ready /dev/fd/3
  ip netns exec "$A" "$IKT" host --run "$run" --connect "$sch/10.203.1.1:7447" --robots-from 0 --robots-to 4 "$@" >/dev/null & H1=$!; PIDS+=($H1)
  ip netns exec "$B" "$IKT" host --run "$run" --connect "$sch/10.203.2.1:7447" --robots-from 5 --robots-to 9 "$@" >/dev/null & H2=$!; PIDS+=($H2)
  cat <&3 >/dev/null & PIDS+=($!)
  wait $WPID
  wait_all $H1 $H2
  exec 3<&-
  compare "$OUT/$run"
}

direct mh1 tcp
echo "multihost: direct (world in ns w, robots in ns a and b) matches the in-memory run"
routed mh2 tcp
echo "multihost: routed (router in ns w, world and robots 0-4 in ns a, robots 5-9 in ns b) matches the in-memory run"
"$IKT" certs "$OUT/certs" --robots 10 --hub 0-4 --hub 5-9 --host 10.203.1.1 --host 10.203.2.1 >/dev/null
direct mh3 tls --tls "$OUT/certs"
echo "multihost: direct over TLS (mutual authentication, access control in the world) matches the in-memory run"
routed mh4 tls --tls "$OUT/certs"
echo "multihost: routed over TLS (access control in the router) matches the in-memory run"
hubs mh5 tcp
echo "multihost: host hubs (world in ns w, a hub and its robots in each of ns a and b) match the in-memory run"
hubs mh6 tls --tls "$OUT/certs"
echo "multihost: host hubs over TLS (hub certificates, access control in the world and in each hub) match the in-memory run"
echo "multihost: 6 passed, 0 failed"
