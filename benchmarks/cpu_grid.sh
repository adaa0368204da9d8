#!/usr/bin/env bash
# The PointMass paper-preset grid on a CPU, one algorithm after another (benchmarks/gpu_grid.py
# starts them all at once, for a GPU's memory), within SECONDS: every run checkpoints and is
# resumed by the next call, so the grid can be spread over several calls until all finish.
#
#   benchmarks/cpu_grid.sh SECONDS ENV [ALGO ...]     # default: all six algorithms
#
# Folders: experts in runs/cpu_exp_ENV, algorithms in runs/cpu_paper_ENV/ALGO, and the merged
# results of the finished ones in runs/cpu_paper_ENV (results.json, report.md).
set -u
cd "$(dirname "$0")/.."
stop=$(($(date +%s) + $1))
env=$2
shift 2
algos=("$@")
[ ${#algos[@]} -gt 0 ] || algos=(airl meta_airl policy_meta_airl meta_rnn meta_rnn_reward meta_attention)
extra=()
# Meta-AIRL's Reptile steps on PointMassFriction were chosen on validation tasks (docs/protocol.md)
[ "$env" = point_mass_friction ] &&
    extra=(--extra "point_mass_friction:meta_airl=--set meta.reward_step=0.5 --set meta.policy_step=0.5")
for a in "${algos[@]}"; do
    left=$((stop - $(date +%s)))
    [ $left -ge 120 ] || break
    python benchmarks/gpu_grid.py --deadline $left --tag paper --prefix cpu --envs "$env" \
        --algos "$a" "${extra[@]}" --out /tmp/cpu_grid_out
done
top=runs/cpu_paper_$env
done_=()
for a in "${algos[@]}"; do [ -f "$top/$a/results.json" ] && done_+=("$top/$a"); done
[ ${#done_[@]} -gt 0 ] && python -m experiments.hosts "$top" --algos "${done_[@]}" && python -m experiments.report "$top"
exit 0
