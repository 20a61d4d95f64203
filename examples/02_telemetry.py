#!/usr/bin/env python3
"""02: read a run's live telemetry with the Python zenoh client.

The world publishes one JSON frame on ikt/<run>/world/telemetry every
`telemetry_every` ticks. This prints a line per frame with its tick and
ends with the run's last frame.

    python3 -m pip install -r examples/02_requirements.txt
    ikt run scenarios/smoke.toml --set telemetry_every=10 --listen tcp/127.0.0.1:7447 --run demo &
    python3 examples/02_telemetry.py --connect tcp/127.0.0.1:7447 --run demo
"""
import argparse
import json
import sys
import threading
import time

import zenoh


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", required=True, help="endpoint of the run's hub, e.g. tcp/127.0.0.1:7447")
    ap.add_argument("--run", required=True, help="the run name")
    ap.add_argument("--seconds", type=float, default=120, help="give up after this long")
    a = ap.parse_args()

    # As every session of the project: a client, explicit endpoint, no multicast scouting.
    conf = zenoh.Config.from_json5(json.dumps({
        "mode": "client",
        "connect": {"endpoints": [a.connect]},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
    }))
    done = threading.Event()
    frames = 0

    def on_frame(sample):
        nonlocal frames
        try:
            f = json.loads(sample.payload.to_bytes())
        except ValueError:
            print("a frame that is not JSON, skipped", file=sys.stderr)
            return
        frames += 1
        collected = sum(f.get("collected", []))
        print(f"tick {f.get('tick')} robots {len(f.get('robots', []))} collected {collected}", flush=True)
        if f.get("finished"):
            done.set()

    # The hub may still be starting: try for a few seconds.
    deadline = time.monotonic() + 15
    while True:
        try:
            session = zenoh.open(conf)
            break
        except Exception as e:  # zenoh raises its own error type
            if time.monotonic() > deadline:
                print(f"cannot connect to {a.connect}: {e}", file=sys.stderr)
                return 1
            time.sleep(0.2)
    with session as s:
        sub = s.declare_subscriber(f"ikt/{a.run}/world/telemetry", on_frame)
        finished = done.wait(a.seconds)
        sub.undeclare()
    print(f"{frames} frames, run {'finished' if finished else 'not finished'}")
    return 0 if finished and frames > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
