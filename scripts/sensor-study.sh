#!/usr/bin/env bash
# The laws on what an arm measures (docs/sensors.md): for the 2-link arm (k = 0.6), the
# Panda and the UR5 with an unknown tool, a sweep of encoder resolution (14, 17, 20 bits),
# delay (0, 1, 2 samples), observer (model, kalman, difference) and law (paper, naive, exact),
# with the drive's velocity and a task-space tracker. Prints Markdown tables per case: RMS of
# the position error over the last second, or how the run ended; and the torque noise (RMS of
# the applied torque's change per tick over the last second) with the 17-bit encoder.
#   bash scripts/sensor-study.sh [ARMLOOP_BIN] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/armloop}
out=${2:-out/sensor-study}
root=$(pwd)
mkdir -p "$out"
cases="default panda-tool ur5-tool"
for c in $cases; do
  sed -e "s|\"\.\./robots/|\"$root/robots/|g" "scenarios/$c.toml" > "$out/$c.toml"
  printf '\n[sensors]\n' >> "$out/$c.toml"
  rm -rf "$out/$c"
  "$bin" sweep "$out/$c.toml" --grid sensors.counts=16384,131072,1048576 \
    --grid sensors.delay=0,1,2 --grid sensors.observer=model,kalman,difference \
    --grid controller.law=paper,naive,exact --out "$out/$c" >/dev/null
done
python3 - "$out" $cases <<'PY'
import csv, sys
out, cases = sys.argv[1], sys.argv[2:]
bits = {"16384": 14, "131072": 17, "1048576": 20}
for c in cases:
    rows = list(csv.DictReader(open(f"{out}/{c}/results.csv")))
    print(f"\n{c}: RMS over the last second [m] (paper / naive / exact)\n")
    print("| bits | delay | model | kalman | difference |")
    print("|---|---|---|---|---|")
    def cell(counts, d, obs):
        v = []
        for law in ["paper", "naive", "exact"]:
            r = next(r for r in rows if float(r["sensors.counts"]) == float(counts)
                     and r["sensors.delay"] == d and r["sensors.observer"] == obs
                     and r["controller.law"] == law)
            v.append(f'{float(r["rms_last_second"]):.1e}' if r["status"] == "ok"
                     else r["status"].split(" at ")[0].replace("safe stop", "stop"))
        return " / ".join(v)
    for counts in ["16384", "131072", "1048576"]:
        for d in ["0", "1", "2"]:
            print(f"| {bits[counts]} | {d} | " + " | ".join(cell(counts, d, o) for o in ["model", "kalman", "difference"]) + " |")
    print(f"\n{c}: torque noise [N·m per tick], 17-bit encoders (paper / naive / exact)\n")
    print("| delay | model | kalman | difference |")
    print("|---|---|---|---|")
    for d in ["0", "1", "2"]:
        cells = []
        for obs in ["model", "kalman", "difference"]:
            v = []
            for law in ["paper", "naive", "exact"]:
                r = next(r for r in rows if float(r["sensors.counts"]) == 131072.0
                         and r["sensors.delay"] == d and r["sensors.observer"] == obs
                         and r["controller.law"] == law)
                v.append(f'{float(r["tau_noise"]):.2g}' if r["status"] == "ok" else "stop")
            cells.append(" / ".join(v))
        print(f"| {d} | " + " | ".join(cells) + " |")
    stops = [r for r in rows if r["status"] != "ok" and r["controller.law"] != "paper"]
    print(f"\nSafe stops of the naive and exact laws in {c}: {len(stops)} of {2 * 27}.")
PY
