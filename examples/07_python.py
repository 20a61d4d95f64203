#!/usr/bin/env python3
"""07: a small range study from Python with the `ikt` package, plotted with
matplotlib to a PNG.

QRU against EU at three radio ranges, three seeds each, on the smoke
scenario: each run is `ikt.run(...)` in this process; the summaries go into
a pandas DataFrame, and the mean speed (targets collected over time) per
range and modality is plotted.

    pip install ./python matplotlib
    python3 examples/07_python.py --out target/07_python.png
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
    ap.add_argument("--out", default="target/07_python.png", help="the PNG to write")
    ap.add_argument("--seeds", type=int, default=3)
    a = ap.parse_args()

    rows = []
    for comm_range in [150.0, 300.0, 600.0]:
        for modality in ["QRU", "EU"]:
            for seed in range(1, a.seeds + 1):
                r = ikt.run(ROOT / "scenarios" / "smoke.toml", seed=seed, progress=False,
                            set={"comm_range": comm_range, "modality": modality, "ticks": 4000})
                s = r.summary
                rows.append({"comm_range": comm_range, "modality": modality, "seed": seed,
                             "speed": s["collected_over_time"], "queries": s["queries"],
                             "updates": s["updates"]["total"]})
    df = pd.DataFrame(rows)
    table = df.groupby(["comm_range", "modality"])[["speed", "queries", "updates"]].mean().round(2)
    print(table.to_string())

    fig, ax = plt.subplots(figsize=(6, 4))
    for modality, g in df.groupby("modality"):
        m = g.groupby("comm_range")["speed"].agg(["mean", "std"])
        ax.errorbar(m.index, m["mean"], yerr=m["std"], marker="o", capsize=3, label=modality)
    ax.set_xlabel("communication range")
    ax.set_ylabel("targets collected over time (mean)")
    ax.set_title(f"QRU vs EU, smoke scenario, {a.seeds} seeds a point")
    ax.legend()
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    print(f"{len(df)} runs · wrote {out}")


if __name__ == "__main__":
    main()
