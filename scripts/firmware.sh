#!/usr/bin/env bash
# Firmware builds of armloop-controller and the QEMU Cortex-M4 run.
#
# 1. Builds armloop-controller (with armloop-shared) in release, no std, no alloc, for
#    thumbv7em-none-eabihf (Cortex-M4F/M7), thumbv6m-none-eabi (Cortex-M0) and
#    riscv32imac-unknown-none-elf.
# 2. Records golden vectors on the host (`armloop golden`), builds firmware/ for QEMU's
#    mps2-an386, prints its section sizes and runs it: the image compares every torque with the
#    host's, runs a closed loop on the target and counts instructions per step. A mismatch
#    fails this script.
#
# Usage: bash scripts/firmware.sh [--prebuild]
#   --prebuild   only the builds that need no golden vectors (the probe without the Panda, for
#                each target), so that CI can make them while it runs clippy; then exit.
#   FIRMWARE_SIZES=m4   code sizes for thumbv7em only; the Cortex-M0 and RISC-V builds are
#                checked (`cargo check`: the controller compiles for them, no std, no alloc)
#                instead of built. CI's setting; the default, all, measures all three.
#
# Route: where `rustup target list --installed` has the targets, plain `cargo build --target`.
# Otherwise (no internet for rustup) Debian's rustc-web with rust-web-src: RUSTC_BOOTSTRAP=1
# cargo build -Zbuild-std=core, linked by the rustup toolchain's rust-lld.
set -euo pipefail
cd "$(dirname "$0")/.."
TARGETS=(thumbv7em-none-eabihf thumbv6m-none-eabi riscv32imac-unknown-none-elf)
prebuild=false
[ "${1:-}" = --prebuild ] && prebuild=true
sizes=${FIRMWARE_SIZES:-all}
case "$sizes" in
  all) SIZED=("${TARGETS[@]}"); CHECKED=() ;;
  m4) SIZED=(thumbv7em-none-eabihf); CHECKED=(thumbv6m-none-eabi riscv32imac-unknown-none-elf) ;;
  *) echo "FIRMWARE_SIZES: \`$sizes\`: expected all or m4" >&2; exit 2 ;;
esac
say() { echo "== firmware: $*"; }

need_apt=()
command -v qemu-system-arm >/dev/null || need_apt+=(qemu-system-arm)
installed=$(rustup target list --installed 2>/dev/null || true)
route=rustup
for t in "${TARGETS[@]}"; do
  grep -qx "$t" <<<"$installed" || route=build-std
done
if [ "$route" = build-std ]; then
  [ -x /usr/bin/rustc ] || need_apt+=(rustc-web)
  [ -d /usr/lib/rustlib/src/rust/library/core ] || need_apt+=(rust-web-src)
fi
if [ ${#need_apt[@]} -gt 0 ]; then
  say "installing ${need_apt[*]} (apt-get)"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

build=(cargo build --release)
if [ "$route" = build-std ]; then
  lld=$(ls "$HOME"/.rustup/toolchains/*/lib/rustlib/x86_64-unknown-linux-gnu/bin/rust-lld 2>/dev/null | head -n 1 || true)
  [ -n "$lld" ] || lld=$(command -v ld.lld || command -v rust-lld || true)
  [ -n "$lld" ] || { echo "no rust-lld or ld.lld found" >&2; exit 1; }
  say "targets not installed in rustup: Debian rustc ($(/usr/bin/rustc --version)) with -Zbuild-std=core, linker $lld"
  export RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1
  export CARGO_TARGET_THUMBV7EM_NONE_EABIHF_LINKER="$lld"
  build+=(-Zbuild-std=core)
else
  say "targets installed in rustup: plain cargo build --target"
fi

# One target directory for every firmware build (the probe's and the image's): core, its
# builtins and the dependencies are built once per target, not once per workspace.
fw_target="$PWD/target/firmware"
check=("${build[@]}")
check[1]=check
for t in "${CHECKED[@]}"; do
  say "armloop-controller checked for $t (the probe, no std, no alloc; FIRMWARE_SIZES=all builds it)"
  (cd firmware/size-probe && "${check[@]}" --target "$t" --quiet --target-dir "$fw_target")
done
for t in "${SIZED[@]}"; do
  say "the probe for $t"
  (cd firmware/size-probe && "${build[@]}" --target "$t" --quiet --target-dir "$fw_target")
done
# The image's own dependencies (the image itself needs the golden vectors).
say "the QEMU image's dependencies"
(cd firmware && "${build[@]}" --quiet --target-dir "$fw_target" \
  -p cortex-m -p cortex-m-rt -p cortex-m-semihosting -p armloop-controller)
if $prebuild; then
  say "prebuilt"
  exit 0
fi
say "golden vectors and the Panda's chain from the host"
# The dev profile's binary: the one `cargo test` has built already (float results do not
# depend on the optimisation level: Rust never contracts or reorders float operations).
mkdir -p firmware/golden
# ARMLOOP_BIN: a host binary already built (CI passes the one `cargo test` built); else the
# dev build.
(unset RUSTC RUSTC_BOOTSTRAP
 armloop=${ARMLOOP_BIN:-}
 if [ -z "$armloop" ]; then cargo build --quiet --bin armloop; armloop=target/debug/armloop; fi
 "$armloop" golden firmware/golden/vectors.rs
 "$armloop" model robots/panda/panda.urdf --base panda_link0 \
   --tip panda_hand --rust > firmware/golden/panda_chain.rs
 "$armloop" model robots/ur5/ur5_robot.urdf --base base_link \
   --tip ee_link --rust > firmware/golden/ur5_chain.rs)

say "code size of the controller step per target (firmware/size-probe)"
# Sums the sizes of the armloop functions of one build of the probe: "f32 f64" on stdout.
step_sizes() {
  readelf -sW "$fw_target/$1/release/libarmloop_size_probe.a" | python3 -c '
import sys
size = {"f32": 0, "f64": 0}
for line in sys.stdin:
    f = line.split()
    if len(f) < 8 or f[3] != "FUNC" or "armloop" not in f[7]:
        continue
    name, n = f[7], int(f[2])
    if name in ("armloop_step_f32", "armloop_step_panda_f32", "armloop_panda_chain_f32") or any(k in name for k in ("Inversef", "Controllerf", "Trigf", "realf", "Chainf", "taskf")):
        size["f32"] += n
    elif name == "armloop_step_f64" or any(k in name for k in ("Inversed", "Controllerd", "Trigd", "reald")):
        size["f64"] += n
print(size["f32"], size["f64"])
'
}
for t in "${SIZED[@]}"; do
  # The probe builds armloop-controller (and armloop-shared) for the target, no std, no alloc.
  (cd firmware/size-probe && "${build[@]}" --target "$t" --quiet --target-dir "$fw_target")
  read -r f32 f64 < <(step_sizes "$t")
  # The same probe with the Panda's 6-D f32 step and its chain from the generated consts: this
  # is where the Panda step builds for every target; its size is what it adds.
  (cd firmware/size-probe && "${build[@]}" --target "$t" --quiet --features panda --target-dir "$fw_target")
  read -r f32p _ < <(step_sizes "$t")
  echo "step code size $t: f32 $f32 B, f64 $f64 B (armloop functions only; libm and soft-float helpers not counted); the Panda's 6-D f32 step and its chain's construction add $((f32p - f32)) B"
done

say "QEMU image for mps2-an386"
(cd firmware && "${build[@]}" --target-dir "$fw_target")
elf=$fw_target/thumbv7em-none-eabihf/release/armloop-firmware
readelf -SW "$elf" | python3 -c '
import sys
sizes = {}
for line in sys.stdin:
    f = line.replace("[ ", "[").split()
    for i, w in enumerate(f):
        if w in (".text", ".rodata", ".data", ".bss"):
            sizes[w] = int(f[i + 4], 16)
print("sizes (bytes): " + "  ".join(f"{k} {sizes.get(k, 0)}" for k in (".text", ".rodata", ".data", ".bss")))
'

say "running on qemu-system-arm -machine mps2-an386 -icount shift=0"
timeout 300 qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
  -semihosting-config enable=on,target=native -icount shift=0 -kernel "$elf"
say "ok"
