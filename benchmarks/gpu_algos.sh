#!/usr/bin/env bash
# The four meta-IRL algorithms on one GPU as four concurrent processes (their MJX compiles,
# 40-60 s each, overlap; the GPU interleaves their work), all from one expert run's saved
# experts, then merged into one run folder with the figure and tables.
#
#   bash benchmarks/gpu_algos.sh ENV EXPERTS_DIR OUT [LIMIT_S] [extra run.py flags...]
#
# e.g. (after `python -m experiments.run --algo expert --env half_cheetah_vel --preset gpu
#       --demos 1 --out runs/exp_half_cheetah_vel`):
#   bash benchmarks/gpu_algos.sh half_cheetah_vel runs/exp_half_cheetah_vel runs/gpu_hc 480
set -u
env_name=$1 experts=$2 out=$3 limit=${4:-3000}
shift 4 2>/dev/null || shift $#
mkdir -p "$out"
export XLA_PYTHON_CLIENT_MEM_FRACTION=${XLA_PYTHON_CLIENT_MEM_FRACTION:-0.2}
pids=()
for algo in airl meta_airl policy_meta_airl meta_rnn; do
  timeout "$limit" python -m experiments.run --algo "$algo" --env "$env_name" --preset gpu \
    --experts "$experts" --out "$out/$algo" --no-report "$@" > "$out/$algo.log" 2>&1 &
  pids+=($!)
done
for p in "${pids[@]}"; do wait "$p"; done
done_parts=()
for algo in airl meta_airl policy_meta_airl meta_rnn; do
  [ -f "$out/$algo/results.json" ] && done_parts+=("$out/$algo")
done
echo "finished: ${done_parts[*]:-none}"
[ ${#done_parts[@]} -gt 0 ] && python -m experiments.hosts "$out" --algos "${done_parts[@]}"
