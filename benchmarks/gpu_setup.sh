# Sourced by the device-call scripts (gpu_env.sh, gpu_compare.sh):
#   source benchmarks/gpu_setup.sh "IMPORTS" WHEEL_DIR...
# Writes the card, core count and versions to $OUT/card.txt and installs the carried wheels
# (WHEEL_DIR/*.whl) unless python can already import IMPORTS (the device image lacks them).
t0=$(date +%s)
elapsed() { echo $(($(date +%s) - t0)); }
: "${OUT:=/tmp/out}"
mkdir -p "$OUT"
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv; nproc; } > "$OUT/card.txt" 2>&1
_imports=$1
shift
if ! python -c "import $_imports" 2> /dev/null; then
  _wheels=()
  for d in "$@"; do _wheels+=("$d"/*.whl); done
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
    --target /tmp/site "${_wheels[@]}" > "$OUT/pip.log" 2>&1 || { cat "$OUT/pip.log"; exit 1; }
  export PYTHONPATH=/tmp/site:$PWD
fi
export PYTHONUNBUFFERED=1 METAIRL_NO_BAR=1
python -c "import jax, mujoco; print(jax.__version__, mujoco.__version__, jax.devices())" \
  >> "$OUT/card.txt" 2>&1
echo "[$(elapsed)s] $(tr '\n' ' ' < "$OUT/card.txt")"
