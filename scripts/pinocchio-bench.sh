#!/usr/bin/env bash
# armloop against Pinocchio, side by side in one sitting: builds Pinocchio's C++ bench
# (benches/pinocchio/bench.cpp) from the pip package's headers at -O3, runs it interleaved with
# armloop's criterion benches on the same inputs, and prints the ratio table of README
# ("Speed against Pinocchio"). Not part of `cargo test`; about 4 minutes for 3 rounds, and 2
# more the first time, to build Pinocchio's side.
#
#   bash scripts/pinocchio-bench.sh [rounds]      (3 rounds by default)
#
# Needs: pip (pin==4.1.0, which brings its own Boost and urdfdom libraries), apt (Eigen and the
# urdfdom headers, which the wheel lacks), g++. -march=native is deliberately absent: the
# wheel's libraries are built without it, and mixing the two crashes through Eigen's alignment.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}
out=target/pinocchio-bench
mkdir -p "$out"

python3 -c 'import pinocchio' 2>/dev/null || python3 -m pip install -q pin==4.1.0
prefix=$(python3 -c 'import cmeel, os; print(os.path.join(os.path.dirname(cmeel.__file__), "..", "cmeel.prefix"))' 2>/dev/null ||
  python3 -c 'import pinocchio, os; print(os.path.abspath(os.path.join(os.path.dirname(pinocchio.__file__), "../../../..")))')
prefix=$(cd "$prefix" && pwd)
if [ ! -d /usr/include/eigen3 ] || [ ! -f /usr/include/urdf_model/model.h ]; then
  # As root (CI, this VM); otherwise install libeigen3-dev and liburdfdom-headers-dev first.
  apt-get update -qq && apt-get install -y -qq libeigen3-dev liburdfdom-headers-dev >/dev/null
fi
bin=$out/bench
if [ ! -x "$bin" ] || [ benches/pinocchio/bench.cpp -nt "$bin" ]; then
  echo "building Pinocchio's bench (about 2 minutes)" >&2
  # The definitions Pinocchio's CMake target exports, without PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION:
  # every algorithm is compiled here, from the headers, at -O3.
  g++ -std=c++17 -O3 -DNDEBUG \
    -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 \
    -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DPINOCCHIO_WITH_URDFDOM \
    -I"$prefix/include" -I/usr/include/eigen3 benches/pinocchio/bench.cpp -o "$bin" \
    -L"$prefix/lib" -Wl,-rpath,"$prefix/lib" -lpinocchio_parsers -lpinocchio_default -lurdfdom_model
fi

# The inputs: the first 500 ticks of each closed-loop run, as benches/step.rs takes them.
cargo build --release -q
target/release/armloop sim scenarios/panda-circle.toml --out "$out/panda" >/dev/null
target/release/armloop sim scenarios/ur5-pose.toml --out "$out/ur5_pose" >/dev/null

filter='^(baseline/2x_sincos/f64|(kinematics|rnea|rnea_bias|crba_mass)/(panda|ur5_pose)/f64|controller_step/(panda|ur5_pose)/paper/f64|plant_step/panda/f64)$'
cargo bench -p armloop-bench --bench step --no-run -q
for r in $(seq 1 "$rounds"); do
  echo "round $r of $rounds" >&2
  rm -f "$out/rust.$r" "$out/pin.$r"
  if ! cargo bench -p armloop-bench --bench step -q -- "$filter" --warm-up-time 1 \
    --measurement-time 3 --noplot >"$out/criterion.log" 2>&1; then
    tail -n 20 "$out/criterion.log" >&2
    exit 1
  fi
  for arm in panda ur5_pose; do
    d=target/criterion
    python3 - "$d" "$arm" >>"$out/rust.$r" <<'PY'
import json, sys, os
d, arm = sys.argv[1], sys.argv[2]
names = {"kinematics": f"kinematics_{arm}_f64", "rnea": f"rnea_{arm}_f64", "h": f"rnea_bias_{arm}_f64",
         "crba": f"crba_mass_{arm}_f64", "step": f"controller_step_{arm}_paper_f64"}
if arm == "panda":
    names["plant_step"] = "plant_step_panda_f64"
    names["baseline"] = "baseline_2x_sincos_f64"
for key, dirname in names.items():
    p = os.path.join(d, dirname, "new", "estimates.json")
    print(arm, key, json.load(open(p))["median"]["point_estimate"])
PY
  done
  "$bin" robots/panda/panda.urdf panda_link0 panda_hand "$out/panda/log.csv" 6 \
    panda_finger_joint1 panda_finger_joint2 | sed 's/^/panda /' >>"$out/pin.$r"
  "$bin" robots/ur5/ur5_robot.urdf base_link ee_link "$out/ur5_pose/log.csv" 6 | sed 's/^/ur5_pose /' >>"$out/pin.$r"
done

python3 - "$out" "$rounds" <<'PY' | tee "$out/table.md"
import statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
def read(kind):
    v = {}
    for r in range(1, rounds + 1):
        for line in open(f"{out}/{kind}.{r}"):
            arm, key, x = line.split()
            v.setdefault((arm, key), []).append(float(x))
    return v
rust, pin = read("rust"), read("pin")
rows = [("Panda 6-D paper step vs Pinocchio's task-space step", "panda", "step", 0.5),
        ("UR5 6-D paper step vs the same", "ur5_pose", "step", 0.5),
        ("Panda CRBA, M(q) (Pinocchio: the faster convention)", "panda", "crba", 0.8),
        ("UR5 CRBA", "ur5_pose", "crba", 0.8),
        ("Panda full RNEA, τ(q, q̇, q̈)", "panda", "rnea", None),
        ("Panda h(q, q̇)", "panda", "h", None),
        ("Panda FK + J + J̇q̇ at the tip", "panda", "kinematics", None),
        ("UR5 full RNEA", "ur5_pose", "rnea", None),
        ("UR5 FK + J + J̇q̇", "ur5_pose", "kinematics", None)]
print(f"| | armloop, ns | Pinocchio, ns | ratio (median of {rounds} rounds) | per round | goal |")
print("|---|---|---|---|---|---|")
for label, arm, key, goal in rows:
    a, p = rust[(arm, key)], pin[(arm, key)]
    ratios = [x / y for x, y in zip(a, p)]
    g = "—" if goal is None else f"≤ {goal}× ({'met' if statistics.median(ratios) <= goal else 'not met'})"
    per = " / ".join(f"{x:.2f}" for x in ratios)
    print(f"| {label} | {statistics.median(a):.0f} | {statistics.median(p):.0f} | "
          f"{statistics.median(ratios):.2f}× | {per} | {g} |")
ps = rust[("panda", "plant_step")]
print(f"\nPanda plant step (one 1 ms tick): {statistics.median(ps) / 1000:.1f} µs (goal ≤ 10 µs); "
      f"baseline/2x_sincos {statistics.median(rust[('panda', 'baseline')]):.1f} ns.")
PY
