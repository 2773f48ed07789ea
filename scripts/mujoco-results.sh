#!/usr/bin/env bash
# The laws on MuJoCo beside the built-in plant (README, "MuJoCo"): for each case, a sweep of
# controller.law over paper, naive and exact on the built-in plant, and on MuJoCo with the
# MuJoCo Menagerie Panda's joint armature (0.1 kg·m²) and damping (1 N·m·s/rad) off and on.
# For the Panda cases, also both with the dry friction Gaz et al. identified on a real Panda
# (IEEE RA-L 2019, half the span FI_1 of their sigmoid; scripts/mujoco-plots.py has the values).
# Then panda-circle-mujoco with Ĵ = J (jacobian_error.k = 0), to see what is the Jacobian's.
# Prints Markdown tables: RMS of the position error over the last second, the 2 % settling time
# (— when not reached) and max |τ| of each run. Needs the `mujoco` feature: `source scripts/mujoco.sh` first.
#   bash scripts/mujoco-results.sh [ARMLOOP_BIN] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/armloop}
out=${2:-out/mujoco-results}
root=$(pwd)
mkdir -p "$out"
gaz="[0.273, 0.436, 0.320, 0.640, 0.420, 0.152, 0.282]"
cases="default panda-circle panda-tool ur5-tool ur5-position panda-menagerie"
for c in $cases; do
  src=scenarios/$c.toml
  # Absolute paths, so that the copies may live anywhere.
  sed -e "s|\"\.\./robots/|\"$root/robots/|g" "$src" > "$out/$c.toml"
  if grep -q '^\[plant\]' "$out/$c.toml"; then
    cp "$out/$c.toml" "$out/$c-mujoco.toml"
  else
    printf '\n[plant]\nkind = "mujoco"\n' | cat "$out/$c.toml" - > "$out/$c-mujoco.toml"
  fi
  rm -rf "$out/$c-builtin" "$out/$c-mj"
  if ! grep -q 'kind = "mujoco"' "$out/$c.toml"; then
    "$bin" sweep "$out/$c.toml" --grid controller.law=paper,naive,exact --out "$out/$c-builtin" >/dev/null
  fi
  "$bin" sweep "$out/$c-mujoco.toml" --grid controller.law=paper,naive,exact \
    --grid plant.armature=0,0.1 --grid plant.damping=0,1 --out "$out/$c-mj" >/dev/null
  rm -rf "$out/$c-mjf"
  if grep -q 'robots/panda' "$out/$c.toml"; then
    sed -e "s|^kind = \"mujoco\"|&\nfrictionloss = $gaz|" "$out/$c-mujoco.toml" > "$out/$c-friction.toml"
    "$bin" sweep "$out/$c-friction.toml" --grid controller.law=paper,naive,exact \
      --grid plant.armature=0.1 --grid plant.damping=1 --out "$out/$c-mjf" >/dev/null
  fi
done
rm -rf "$out/exact-jacobian"
"$bin" sweep "$out/panda-circle-mujoco.toml" --grid controller.law=paper,naive,exact \
  --grid jacobian_error.k=0,0.5 --grid plant.damping=0,1 --out "$out/exact-jacobian" >/dev/null
python3 - "$out" $cases <<'PY'
import csv, sys
out, cases = sys.argv[1], sys.argv[2:]
def rows(d):
    try:
        return list(csv.DictReader(open(f"{out}/{d}/results.csv")))
    except FileNotFoundError:
        return []
def cell(r):
    if r is None:
        return "—"
    if r["status"] != "ok":
        return r["status"]
    st = r["settling_time"]
    st = f"{float(st):.2f} s" if st not in ("", "nan") else "—"
    return f'{float(r["rms_last_second"]):.1e} m, {st}, {float(r["max_abs_tau"]):.0f} N·m'
combos = [(0, 0), (0.1, 0), (0, 1), (0.1, 1)]
print("| case | law | built-in | MuJoCo, off | armature 0.1 | damping 1 | both | both + dry friction |")
print("|---|---|---|---|---|---|---|---|")
for c in cases:
    b = {r["controller.law"]: r for r in rows(f"{c}-builtin")}
    m = rows(f"{c}-mj")
    for law in ["paper", "naive", "exact"]:
        pick = lambda a, d: next((r for r in m if r["controller.law"] == law
                                  and float(r["plant.armature"]) == a
                                  and float(r["plant.damping"]) == d), None)
        f = {r["controller.law"]: r for r in rows(f"{c}-mjf")}
        cells = [cell(b.get(law))] + [cell(pick(a, d)) for a, d in combos]
        cells.append(cell(f.get(law)) if f else "n/a")
        print(f"| {c} | {law} | " + " | ".join(cells) + " |")
print()
print("panda-circle-mujoco, RMS over the last second [m]:")
print()
print("| Ĵ | damping | paper | naive | exact | paper ÷ exact |")
print("|---|---|---|---|---|---|")
e = rows("exact-jacobian")
for k in ["0", "0.5"]:
    for d in ["0", "1"]:
        v = {r["controller.law"]: float(r["rms_last_second"]) for r in e
             if r["jacobian_error.k"] == k and r["plant.damping"] == d}
        j = "J" if k == "0" else f"{1 - float(k):g} J"
        print(f"| {j} | {d} | {v['paper']:.2e} | {v['naive']:.2e} | {v['exact']:.2e} | {v['paper'] / v['exact']:.1f} |")
PY
