# MuJoCo 3.17 for armloop's `mujoco` feature, from the PyPI wheel (no internet at build time
# beyond pip's index): `source scripts/mujoco.sh`, then build with `--features mujoco`.
#
# It installs `mujoco==3.17.0` when Python does not have it, links the wheel's
# `libmujoco.so.3.17.0` as `target/mujoco/lib/libmujoco.so` (mujoco-rs links `libmujoco.so` in
# MUJOCO_DYNAMIC_LINK_DIR), and puts the wheel's folder on LD_LIBRARY_PATH for the binaries.
_armloop_mujoco() {
  local root py dir
  root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
  py=${PYTHON:-python3}
  if ! "$py" -c 'import mujoco, sys; sys.exit(mujoco.__version__ != "3.17.0")' 2>/dev/null; then
    "$py" -m pip install --quiet "mujoco==3.17.0" || return 1
  fi
  dir=$("$py" -c 'import mujoco, os; print(os.path.dirname(mujoco.__file__))') || return 1
  if [ ! -f "$dir/libmujoco.so.3.17.0" ]; then
    echo "scripts/mujoco.sh: no libmujoco.so.3.17.0 in $dir" >&2
    return 1
  fi
  mkdir -p "$root/target/mujoco/lib"
  ln -sf "$dir/libmujoco.so.3.17.0" "$root/target/mujoco/lib/libmujoco.so"
  export MUJOCO_DYNAMIC_LINK_DIR="$root/target/mujoco/lib"
  export LD_LIBRARY_PATH="$dir${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
}
_armloop_mujoco
