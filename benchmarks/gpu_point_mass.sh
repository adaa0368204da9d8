#!/usr/bin/env bash
# The PointMass paper grids inside one device call: benchmarks/gpu_grid.py (see there), with
# the environment variables the records in docs/ were made with:
#
#   [ALGOS="a b"] [ENVS="e f"] [KEEP_STATE=1] [EXTRA_ENV_ALGO="flags"] \
#     bash benchmarks/gpu_point_mass.sh DEADLINE_S TAG [extra run.py flags...]
#
# e.g. the paper preset with its TRPO generator, Meta-AIRL on Friction at its validated step:
#   EXTRA_point_mass_friction_meta_airl="--set meta.reward_step=0.5 --set meta.policy_step=0.5" \
#     ALGOS="airl meta_airl policy_meta_airl meta_rnn" bash benchmarks/gpu_point_mass.sh 540 trpo
set -eu
deadline=$1 tag=$2
shift 2
export PYTHONPATH=$PWD${PYTHONPATH:+:$PYTHONPATH}
args=(--deadline "$deadline" --tag "$tag")
[ -n "${ENVS:-}" ] && args+=(--envs $ENVS)
[ -n "${ALGOS:-}" ] && args+=(--algos $ALGOS)
[ "${KEEP_STATE:-0}" = 1 ] && args+=(--keep-state)
for env in ${ENVS:-point_mass point_mass_friction}; do
  for algo in ${ALGOS:-airl meta_airl policy_meta_airl meta_rnn}; do
    var=EXTRA_${env}_$algo
    [ -n "${!var:-}" ] && args+=(--extra "$env:$algo=${!var}")
  done
done
exec python benchmarks/gpu_grid.py "${args[@]}" -- "$@"
