#!/usr/bin/env python3
"""The figures of README's "MuJoCo" section, drawn from `armloop sim` runs made here.

  docs/plots/mujoco-panda-circle.png  panda-circle's position error under each law, on the
      built-in plant, on MuJoCo with the URDF's physics, with the MuJoCo Menagerie Panda's
      armature and damping, and with those plus the dry friction Gaz et al. identified;
  docs/plots/contact-table.png        panda-table-mujoco under each law: the error, the task
      frame's height over the table, and the elbow's torque.

Needs matplotlib (`pip install matplotlib`) and a build with the `mujoco` feature:
  source scripts/mujoco.sh && python3 scripts/mujoco-plots.py [ARMLOOP_BIN] [OUT_DIR]
"""
import csv
import os
import re
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target/release/armloop")
OUT = sys.argv[2] if len(sys.argv) > 2 else os.path.join(ROOT, "out/mujoco-plots")
LAWS = ["paper", "naive", "exact"]
# Half the span φ₁ of the sigmoid friction Gaz, Cognetti, Oliva, Robuffo Giordano and De Luca
# identified on a real Panda (IEEE RA-L 2019; the constants FI_1 of their
# FrankaEmikaPandaDynModel), as MuJoCo's symmetric dry friction, N·m.
GAZ_FRICTIONLOSS = "[0.273, 0.436, 0.320, 0.640, 0.420, 0.152, 0.282]"


def scenario(name, law, plant=None):
    """The shipped scenario `name` with `controller.law = law` and, when `plant` is given,
    `[plant]` replaced by a MuJoCo plant with these extra lines."""
    text = open(os.path.join(ROOT, "scenarios", name + ".toml")).read()
    text = text.replace('"../robots/', '"' + ROOT + '/robots/')
    text = re.sub(r'(?m)^law = "\w+"', f'law = "{law}"', text)
    if plant is not None:
        extra = 'kind = "mujoco"\n' + "".join(f"{k} = {v}\n" for k, v in plant.items())
        if re.search(r"(?m)^\[plant\]", text):
            text = re.sub(r'(?m)^\[plant\]\nkind = "mujoco"\n', "[plant]\n" + extra, text)
        else:
            text += "\n[plant]\n" + extra
    return text


def sim(tag, text):
    d = os.path.join(OUT, tag)
    os.makedirs(OUT, exist_ok=True)
    path = d + ".toml"
    open(path, "w").write(text)
    r = subprocess.run([BIN, "sim", path, "--out", d], capture_output=True, text=True)
    if r.returncode not in (0, 1):  # 1: ran, but the arm did not do what was asked
        sys.exit(f"armloop sim {path}: {r.stderr.strip()}")
    with open(os.path.join(d, "log.csv")) as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in ("t", "e_norm", "x3", "tau4", "flags")}


def circle():
    plants = [
        ("built-in plant", None),
        ("MuJoCo, the URDF's physics", {}),
        ("+ armature 0.1, damping 1 (Menagerie)", {"armature": 0.1, "damping": 1.0}),
        ("+ dry friction (Gaz et al. 2019)",
         {"armature": 0.1, "damping": 1.0, "frictionloss": GAZ_FRICTIONLOSS}),
    ]
    fig, axes = plt.subplots(1, 4, figsize=(16, 4), sharey=True)
    for ax, (title, plant) in zip(axes, plants):
        for law in LAWS:
            tag = f"circle-{law}-{plants.index((title, plant))}"
            log = sim(tag, scenario("panda-circle", law, plant))
            ax.semilogy(log["t"], log["e_norm"], label=law, lw=1)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("t [s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("|e| (position and orientation) [m, rad]")
    axes[0].legend(title="law")
    fig.suptitle("panda-circle: the controller believes the URDF and Ĵ = 0.5 J")
    fig.tight_layout()
    fig.savefig(os.path.join(ROOT, "docs/plots/mujoco-panda-circle.png"), dpi=90)


def contact():
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    for law in LAWS:
        log = sim(f"table-{law}", scenario("panda-table-mujoco", law))
        axes[0].plot(log["t"], log["e_norm"], label=law, lw=1)
        axes[1].plot(log["t"], log["x3"], label=law, lw=1)
        axes[2].plot(log["t"], log["tau4"], label=law, lw=1)
        stops = [t for t, f in zip(log["t"], log["flags"]) if f != 0]
        if stops:
            axes[0].axvline(stops[0], ls=":", color="k")
    axes[0].axhline(0.01, ls="--", color="grey", lw=0.8)
    axes[0].text(0.05, 0.011, "tracking.max_error", fontsize=8, color="grey")
    axes[0].set_ylabel("|e| [m, rad]")
    axes[1].axhline(0.41, ls="--", color="grey", lw=0.8)
    axes[1].text(0.05, 0.412, "table top + the 1 cm sphere", fontsize=8, color="grey")
    axes[1].axhline(0.37, ls=":", color="grey", lw=0.8)
    axes[1].text(0.05, 0.372, "reference's end", fontsize=8, color="grey")
    axes[1].set_ylabel("task frame height z [m]")
    axes[2].set_ylabel("τ₄ (elbow) [N·m]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(title="law", fontsize=8)
    fig.suptitle("panda-table-mujoco: the reference goes 3 cm into a table nobody modelled")
    fig.tight_layout()
    fig.savefig(os.path.join(ROOT, "docs/plots/contact-table.png"), dpi=90)


circle()
contact()
print("wrote docs/plots/mujoco-panda-circle.png, docs/plots/contact-table.png")
