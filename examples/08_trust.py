#!/usr/bin/env python3
"""08: speed against the share of liars, per modality, from Python.

scenarios/trust.toml (20 robots in the smoke arena, two honest robots that
know every colour) with 0, 2 or 4 of its ignorant robots replaced by liars
that know every colour and answer with a subtree that takes the colour to
another colour's zone; QRU, EU and EBU without a trust model and with
outcome verification. Each run is `ikt.run(...)` in this process; the mean
speed per point is plotted to a PNG, and wrong updates are printed.

    pip install ./python matplotlib
    python3 examples/08_trust.py --out target/08_trust.png
"""
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt
import pandas as pd

import ikt

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="target/08_trust.png", help="the PNG to write")
    ap.add_argument("--seeds", type=int, default=2)
    a = ap.parse_args()

    rows = []
    for trust in ["none", "outcome"]:
        for liars in [0, 2, 4]:
            for modality in ["QRU", "EU", "EBU"]:
                for seed in range(1, a.seeds + 1):
                    sets = {"robots.group.liars.count": liars, "modality": modality,
                            "model.trust": trust, "ticks": 6000}
                    s = ikt.run(ROOT / "scenarios" / "trust.toml", seed=seed, progress=False, set=sets).summary
                    rows.append({"trust": trust, "share": 100 * liars / s["robots"], "modality": modality,
                                 "speed": s["collected_over_time"], "wrong": s["trust"]["wrong_updates"]})
    df = pd.DataFrame(rows)
    print(df.groupby(["trust", "share", "modality"])[["speed", "wrong"]].mean().round(2).to_string())

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, (trust, g) in zip(axes, df.groupby("trust")):
        for modality, h in g.groupby("modality"):
            m = h.groupby("share")["speed"].mean()
            ax.plot(m.index, m.values, marker="o", label=modality)
        ax.set_title(f"trust = {trust}")
        ax.set_xlabel("liars (% of the swarm)")
    axes[0].set_ylabel("targets collected over time (mean)")
    axes[0].legend()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    print(f"{len(df)} runs · wrote {out}")


if __name__ == "__main__":
    main()
