#!/usr/bin/env bash
# One device call for one MuJoCo env, made to end inside DEADLINE_S: the PPO experts (unless
# runs/exp_ENV already holds them, carried from an earlier call), then the four meta-IRL
# algorithms through benchmarks/gpu_algos.sh (resumed if runs/gpu_ENV holds cut runs), and
# everything except the demos (rolled out again from the experts) packed into $OUT.
#
#   bash benchmarks/gpu_env.sh ENV DEADLINE_S [extra run.py flags...]
#
# e.g. with `.whl` carried, and `runs/exp_half_cheetah` + `runs/gpu_half_cheetah`
# carried back into the next call to resume:
#   bash benchmarks/gpu_env.sh half_cheetah_vel 560 --set expert.iterations=120 \
#     --set meta.meta_iterations=2 --set meta.adapt_timesteps=192000
#
# ALSO_EXPERTS="ENV2 [flags...]" trains ENV2's experts (into runs/exp_ENV2) as a fifth process
# beside the four algorithms. A fifth process gets too little of the card (no 12-iteration chunk
# in 460 s: benchmarks/results/gpu/README.md), so give AntVel its own call. Expert training checkpoints
# every chunk, and a folder cut before its experts.json is resumed by the next call.
set -u
env_name=$1 deadline=$2
shift 2
short=${env_name%_vel}
exp=runs/exp_$short out=runs/gpu_$short
source benchmarks/gpu_setup.sh "mujoco.mjx, brax" .whl
# jax's persistent compilation cache: a resumed run on a warm machine (runs/ stays between
# calls) skips the 40-80 s MJX compiles of its first call, so its timing.json counts fewer
# compiles (gpu_compare.sh's benchmarks do not use it)
export JAX_COMPILATION_CACHE_DIR=${JAX_COMPILATION_CACHE_DIR:-$PWD/runs/jax_cache}
mkdir -p "$out"
# experts_cmd ENV DIR [flags...]: the expert run for ENV into DIR, or its resume if DIR holds
# a run cut mid-training (config.json but no experts.json)
experts_cmd() {
  local env=$1 dir=$2
  shift 2
  if [ -f "$dir/config.json" ]; then
    cmd=(python -m experiments.run --resume "$dir")
  else
    cmd=(python -m experiments.run --algo expert --env "$env" --preset gpu --seeds 1
      --test-tasks 3 --demos 1 --out "$dir" "$@")
  fi
}
also_pid="" also_short=""
if [ -n "${ALSO_EXPERTS:-}" ]; then
  read -r also_env also_flags <<< "$ALSO_EXPERTS"
  also_short=${also_env%_vel}
  if [ ! -f "runs/exp_$also_short/experts.json" ]; then
    mkdir -p "runs/gpu_$also_short"
    echo "[$(elapsed)s] $also_env experts -> runs/exp_$also_short (beside the algorithms)"
    # the four algorithms get 0.18 of the card each, this one 0.14
    export XLA_PYTHON_CLIENT_MEM_FRACTION=0.18
    # shellcheck disable=SC2086  # also_flags: separate run.py flags
    experts_cmd "$also_env" "runs/exp_$also_short" $also_flags
    XLA_PYTHON_CLIENT_MEM_FRACTION=0.14 timeout -s INT -k 20 $((deadline - 90 - $(elapsed))) \
      "${cmd[@]}" >> "runs/gpu_$also_short/experts.log" 2>&1 &
    also_pid=$!
  fi
fi
main_frac=0.9
[ -n "$also_pid" ] && main_frac=0.7
if [ ! -f "$exp/experts.json" ]; then
  experts_cmd "$env_name" "$exp" "$@"
  echo "[$(elapsed)s] experts -> $exp: ${cmd[*]}"
  XLA_PYTHON_CLIENT_MEM_FRACTION=$main_frac timeout -s INT -k 20 $((deadline - 90 - $(elapsed))) \
    "${cmd[@]}" >> "$out/experts.log" 2>&1
  tail -n 3 "$out/experts.log"
fi
# gpu_algos.sh kills 30 s after its limit; 30 s more for the merge and the packing
left=$((deadline - 60 - $(elapsed)))
if [ -f "$exp/experts.json" ] && [ "$left" -gt 60 ]; then
  echo "[$(elapsed)s] algorithms -> $out (limit ${left}s)"
  bash benchmarks/gpu_algos.sh "$env_name" "$exp" "$out" "$left" "$@" > "$out/gpu_algos.log" 2>&1
  cat "$out/gpu_algos.log"
  for a in airl meta_airl policy_meta_airl meta_rnn; do
    [ -f "$out/$a.log" ] && { echo "--- $a"; grep -v -i -E "warning|warp" "$out/$a.log" | tail -n 4; }
  done
fi
if [ -n "$also_pid" ]; then
  wait "$also_pid"
  rc=$?
  echo "[$(elapsed)s] $also_env experts: exit $rc"
  tail -n 3 "runs/gpu_$also_short/experts.log"
fi
echo "[$(elapsed)s] packing"
# $OUT takes at most 8 files of 16 MiB each: results and logs in runs_ENV.tgz; the checkpoints
# (6-11 MB per AntVel algorithm: benchmarks/results/gpu/README.md) only of runs cut before their results.json or
# experts.json, one ckpt_ENV_RUN.tgz each, as a next call's resume needs them and a finished
# run does not
for s in $short $also_short; do
  find runs/exp_"$s" runs/gpu_"$s" -type f ! -name demos.npz ! -path '*/checkpoints/*' -size -15M \
    | tar czf "$OUT/runs_$s.tgz" -T -
  for d in runs/exp_"$s" runs/gpu_"$s"/*; do
    if [ -d "$d/checkpoints" ] && [ ! -f "$d/results.json" ] && [ ! -f "$d/experts.json" ]; then
      tar czf "$OUT/ckpt_${s}_$(basename "$d").tgz" "$d/checkpoints"
    fi
  done
done
# the compilation cache when under 10 MB (the carry limit is 64 MiB; .whl is 38): unpacked at
# the repo root and carried as runs/jax_cache, it saves a fresh machine's resume the compiles
if [ -d runs/jax_cache ] && [ "$(du -sm runs/jax_cache | cut -f1)" -lt 10 ]; then
  tar czf "$OUT/jax_cache.tgz" runs/jax_cache
fi
ls -la "$OUT"
