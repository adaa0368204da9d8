#!/usr/bin/env bash
# One device call for one MuJoCo env, made to end inside DEADLINE_S: the PPO experts (unless
# runs/exp_ENV already holds them, carried from an earlier call), then the four meta-IRL
# algorithms through benchmarks/gpu_algos.sh (resumed if runs/gpu_ENV holds cut runs), and
# everything except the demos (rolled out again from the experts) packed into $OUT.
#
#   bash benchmarks/gpu_env.sh ENV DEADLINE_S [extra run.py flags...]
#
# e.g. (session 11) with `.whl` carried, and `runs/exp_half_cheetah` + `runs/gpu_half_cheetah`
# carried back into the next call to resume:
#   bash benchmarks/gpu_env.sh half_cheetah_vel 560 --set expert.iterations=120 \
#     --set meta.meta_iterations=2 --set meta.adapt_timesteps=192000
set -u
env_name=$1 deadline=$2
shift 2
short=${env_name%_vel}
exp=runs/exp_$short out=runs/gpu_$short
source benchmarks/gpu_setup.sh "mujoco.mjx, brax" .whl
mkdir -p "$out"
if [ ! -f "$exp/experts.json" ]; then
  echo "[$(elapsed)s] experts -> $exp"
  XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 timeout -s INT -k 20 $((deadline - 90 - $(elapsed))) \
    python -m experiments.run --algo expert --env "$env_name" --preset gpu --seeds 1 \
    --test-tasks 3 --demos 1 --out "$exp" "$@" > "$out/experts.log" 2>&1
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
echo "[$(elapsed)s] packing"
find runs/exp_"$short" runs/gpu_"$short" -type f ! -name demos.npz -size -15M \
  | tar czf "$OUT/runs_$short.tgz" -T -
ls -la "$OUT"
