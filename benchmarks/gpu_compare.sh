#!/usr/bin/env bash
# The GPU comparison table of benchmarks/README.md in one device call, made to end inside DEADLINE_S: the JAX side on the
# card against the torch reference (imitation + SB3, SubprocVecEnv) on the same machine's CPU
# cores, for HalfCheetahVel (experts trained first, 120 PPO iterations) and then
# PointMass. Logs and compare.jsonl records land in $OUT.
#
#   bash benchmarks/gpu_compare.sh DEADLINE_S [hc] [pm]   # needs .whl and .whl_bench carried
#
# HalfCheetahVel takes ≈ 480 s on an H100 (experts 230, JAX side with its two MJX compiles
# ≈ 190, torch 10 rounds ≈ 50); PointMass ≈ 190 s (two torch seeds of 70 s). REPEATS=1 (timed
# runs per JAX measurement after the compile; default 3) saves ≈ 35 s; EXPERT_ITERS (default
# 120) sets the experts' PPO iterations.
set -u
deadline=$1
shift
parts=${*:-hc pm}
source benchmarks/gpu_setup.sh "mujoco.mjx, brax, imitation, torch" .whl .whl_bench
exp=runs/exp_hc
if [[ $parts == *hc* ]] && [ ! -f "$exp/demos.npz" ]; then
  echo "[$(elapsed)s] HalfCheetahVel experts -> $exp"
  XLA_PYTHON_CLIENT_MEM_FRACTION=0.9 python -m experiments.run --algo expert \
    --env half_cheetah_vel --preset gpu --seeds 1 --test-tasks 3 --demos 4 --out "$exp" \
    --set expert.iterations="${EXPERT_ITERS:-120}" > "$OUT/experts_hc.log" 2>&1
  grep -E "experts:" "$OUT/experts_hc.log"
fi
clean() { tr '\r' '\n' | grep --line-buffered -v -E "round: |settotalmass|warp"; }
if [[ $parts == *hc* ]]; then
  echo "[$(elapsed)s] HalfCheetahVel comparison"
  timeout -s INT -k 10 $((deadline - 10 - $(elapsed))) python benchmarks/compare.py \
    --env half_cheetah_vel --demos "$exp/demos" --vec subproc --torch-seeds 1 \
    --timesteps 100000 --no-scaling --repeats "${REPEATS:-3}" --out "$OUT/compare_hc.jsonl" 2>&1 \
    | clean | tee "$OUT/compare_hc.log"
  cp "$exp/results.json" "$OUT/experts_hc_results.json" 2> /dev/null
fi
if [[ $parts == *pm* ]] && [ $((deadline - $(elapsed))) -gt 190 ]; then
  echo "[$(elapsed)s] PointMass comparison"
  timeout -s INT -k 10 $((deadline - 10 - $(elapsed))) python benchmarks/compare.py \
    --env point_mass --vec subproc --torch-seeds 2 --no-scaling --repeats "${REPEATS:-3}" \
    --out "$OUT/compare_pm.jsonl" 2>&1 | clean | tee "$OUT/compare_pm.log"
fi
# the experts (not their demos, rolled out again from them) for later calls' --experts
[ -d "$exp" ] && find "$exp" -type f ! -name demos.npz | tar czf "$OUT/exp_hc.tgz" -T -
echo "[$(elapsed)s] done"
