#!/usr/bin/env python3
"""The sensor study's figure (docs/sensors.md), from the sweeps `scripts/sensor-study.sh` left.

  docs/plots/sensor-study.png  RMS error against delay, per observer and law, 17-bit encoders,
      for the 2-link arm (k = 0.6), the Panda and the UR5 with an unknown tool; a run the
      safety layer stopped is an x at the top.

Needs matplotlib:  bash scripts/sensor-study.sh && python3 scripts/sensor-plots.py [OUT_DIR]
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "out/sensor-study")
CASES = [("default", "2-link, k = 0.6"), ("panda-tool", "Panda, unknown tool"),
         ("ur5-tool", "UR5, unknown tool")]
LAWS = {"paper": "tab:blue", "naive": "tab:orange", "exact": "tab:green"}
OBSERVERS = {"model": "-", "kalman": "--", "difference": ":"}

fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
for ax, (case, title) in zip(axes, CASES):
    rows = list(csv.DictReader(open(os.path.join(OUT, case, "results.csv"))))
    top = max(float(r["rms_last_second"]) for r in rows if r["status"] == "ok") * 3
    for law, colour in LAWS.items():
        for obs, style in OBSERVERS.items():
            pts = sorted((int(r["sensors.delay"]), r) for r in rows
                         if float(r["sensors.counts"]) == 131072.0
                         and r["sensors.observer"] == obs and r["controller.law"] == law)
            xs = [d for d, r in pts if r["status"] == "ok"]
            ys = [float(r["rms_last_second"]) for d, r in pts if r["status"] == "ok"]
            ax.semilogy(xs, ys, style, color=colour, marker="o", ms=4,
                        label=f"{law}, {obs}")
            stops = [d for d, r in pts if r["status"] != "ok"]
            ax.plot(stops, [top] * len(stops), "x", color=colour, ms=8)
    ax.set_title(title, fontsize=10)
    ax.set_xticks([0, 1, 2])
    ax.set_xlabel("delay [samples]")
    ax.grid(True, which="both", alpha=0.3)
axes[0].set_ylabel("RMS position error, last second [m]  (x: safe stop)")
axes[2].legend(fontsize=7, ncol=1, loc="lower right")
fig.suptitle("17-bit encoders, the drive's velocity, a task-space tracker: each law on each observer")
fig.tight_layout()
fig.savefig(os.path.join(ROOT, "docs/plots/sensor-study.png"), dpi=90)
print("wrote docs/plots/sensor-study.png")
