#!/usr/bin/env bash
# The four meta-IRL algorithms (or the subset in ALGOS) on one GPU as concurrent processes
# (their MJX compiles, 40-60 s each, overlap; the GPU interleaves their work), all from one
# expert run's saved experts, then merged into one run folder with the figure and tables.
#
#   bash benchmarks/gpu_algos.sh ENV EXPERTS_DIR OUT [LIMIT_S] [extra run.py flags...]
#
# If EXPERTS_DIR holds no experts.json, the experts are trained there first (one seed, the
# preset's training + test tasks: exactly the tasks the algorithms need), e.g.
#   bash benchmarks/gpu_algos.sh half_cheetah_vel runs/exp_half_cheetah_vel runs/gpu_hc 480
# The extra flags go to every run (expert stage included), so `--set expert.…` overrides
# stay consistent with the stored experts.
set -u
env_name=$1 experts=$2 out=$3 limit=${4:-3000}
shift 4 2>/dev/null || shift $#
mkdir -p "$out"
export XLA_PYTHON_CLIENT_MEM_FRACTION=${XLA_PYTHON_CLIENT_MEM_FRACTION:-0.2}
if [ ! -f "$experts/experts.json" ]; then
  n_test=$(python -c "from experiments.presets import preset; print(preset('gpu', '$env_name').n_test_tasks)") || exit 1
  echo "training experts in $experts (1 seed, preset's tasks + $n_test test tasks)"
  XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 python -m experiments.run --algo expert --env "$env_name" \
    --preset gpu --seeds 1 --test-tasks "$n_test" --demos 1 --out "$experts" "$@" \
    > "$out/experts.log" 2>&1 || { echo "expert stage failed: $out/experts.log"; exit 1; }
fi
# An algorithm whose folder holds a run but no results.json (cut by LIMIT_S or the device
# call's end) is resumed from its last meta-training checkpoint; a finished one is kept.
# LIMIT_S sends SIGINT (the run keeps its checkpoints and says how to resume), then kills
# 30 s later. ALGOS (default all four) picks a subset, e.g. ALGOS="airl policy_meta_airl" when
# a device call has time for two.
algos=${ALGOS:-airl meta_airl policy_meta_airl meta_rnn}
pids=()
for algo in $algos; do
  state=$(python -m experiments.rundir "$out/$algo")  # new, cut or finished
  if [ "$state" = finished ]; then
    echo "$algo: finished earlier, kept"
    continue
  elif [ "$state" = cut ]; then
    echo "$algo: resuming $out/$algo"
    timeout -s INT -k 30 "$limit" python -m experiments.run --resume "$out/$algo" --no-report \
      >> "$out/$algo.log" 2>&1 &
  else
    timeout -s INT -k 30 "$limit" python -m experiments.run --algo "$algo" --env "$env_name" \
      --preset gpu --experts "$experts" --out "$out/$algo" --no-report "$@" \
      > "$out/$algo.log" 2>&1 &
  fi
  pids+=($!)
  echo "[$(date +%T)] $algo: process started"  # against its run.log's first line: start-up time
done
for p in "${pids[@]}"; do wait "$p"; done  # (none when all were finished)
done_parts=()
for algo in airl meta_airl policy_meta_airl meta_rnn; do
  [ -f "$out/$algo/results.json" ] && done_parts+=("$out/$algo")
done
echo "finished: ${done_parts[*]:-none}"
[ ${#done_parts[@]} -gt 0 ] && python -m experiments.hosts "$out" --algos "${done_parts[@]}"
