#!/usr/bin/env bash
# The PointMass paper grids on one GPU, inside one device call: for each env, the experts
# (trained into runs/pm_exp_ENV unless a carried folder holds them), then every algorithm of
# ALGOS as its own process on those experts, all at once, merged per env; what finished is
# packed into $OUT/pm_TAG.tgz (without demos and checkpoints; the experts as pm_exp_ENV.tgz, to carry
# into the next call so every variant adapts from the same demos).
#
#   bash benchmarks/gpu_point_mass.sh DEADLINE_S TAG [extra run.py flags...]
#
# e.g. the paper preset with its TRPO generator, then the PPO-generator comparison:
#   ALGOS="airl meta_airl policy_meta_airl meta_rnn" bash benchmarks/gpu_point_mass.sh 540 trpo
#   ALGOS="airl policy_meta_airl" bash benchmarks/gpu_point_mass.sh 540 ppo \
#     --set meta.airl.optimizer=ppo
# ENVS (default both PointMass envs) picks the envs; EXTRA_ENV_ALGO adds flags to one run
# (a hyperparameter chosen on validation tasks for that pair only), e.g.
#   EXTRA_point_mass_friction_meta_airl="--set meta.reward_step=0.5 --set meta.policy_step=0.5" A run that cannot finish in one call
# (Meta-RNN): KEEP_STATE=1 packs checkpoints, demos and experts into $OUT/state_TAG.tgz (and
# the compile cache into state_TAG_cache.tgz when under 16 MB); carry them back as
# runs/state_TAG*.tgz (name them in the call's carry) and the next call resumes from them:
#   KEEP_STATE=1 ALGOS=meta_rnn bash benchmarks/gpu_point_mass.sh 560 rnn
set -u
deadline=$1 tag=$2
shift 2
t0=$(date +%s)
: "${OUT:=/tmp/out}"
mkdir -p "$OUT" runs
export PYTHONPATH=$PWD PYTHONUNBUFFERED=1 METAIRL_NO_BAR=1
export JAX_COMPILATION_CACHE_DIR=${JAX_COMPILATION_CACHE_DIR:-$PWD/runs/jax_cache}
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader > "$OUT/card.txt" 2>&1
envs=${ENVS:-point_mass point_mass_friction}
algos=${ALGOS:-airl meta_airl policy_meta_airl meta_rnn}
left() { echo $((deadline - ($(date +%s) - t0))); }
keep=${KEEP_STATE:-0}
for f in "runs/state_$tag.tgz" "runs/state_${tag}_cache.tgz"; do
  if [ -f "$f" ]; then tar xzf "$f" && mv "$f" "$f.done" && echo "unpacked $f"; fi
done
for env in $envs; do
  exp=runs/pm_exp_$env
  if [ ! -f "$exp/experts.json" ]; then
    XLA_PYTHON_CLIENT_MEM_FRACTION=0.3 timeout "$(left)" python -m experiments.run \
      --algo expert --env "$env" --preset paper --seeds 1 --test-tasks 5 --demos 1 \
      --out "$exp" --no-report > "$OUT/experts_$env.log" 2>&1 &
  fi
done
wait
echo "[$(($(date +%s) - t0))s] experts ready: $(ls -d runs/pm_exp_*/experts.json 2> /dev/null | tr '\n' ' ')"
n=$(($(echo $envs | wc -w) * $(echo $algos | wc -w)))
export XLA_PYTHON_CLIENT_MEM_FRACTION=${XLA_PYTHON_CLIENT_MEM_FRACTION:-$(python -c "print(round(0.9 / $n, 3))")}
for env in $envs; do
  for algo in $algos; do
    out=runs/pm_${tag}_$env/$algo
    extra_var=EXTRA_${env}_$algo
    read -r -a extra <<< "${!extra_var:-}"
    mkdir -p "$(dirname "$out")"
    state=$(python -m experiments.rundir "$out")  # new, cut or finished
    if [ "$state" = finished ]; then continue; fi
    if [ "$state" = cut ]; then
      cmd=(python -m experiments.run --resume "$out" --no-report)
    else
      cmd=(python -m experiments.run --algo "$algo" --env "$env" --preset paper
        --experts "runs/pm_exp_$env" --out "$out" --no-report "$@" "${extra[@]}")
    fi
    timeout -s INT -k 20 "$(($(left) - 40))" "${cmd[@]}" > "runs/pm_${tag}_$env/$algo.log" 2>&1 &
  done
done
wait
echo "[$(($(date +%s) - t0))s] algorithms done"
for env in $envs; do
  dir=runs/pm_${tag}_$env
  parts=()
  for algo in $algos; do [ -f "$dir/$algo/results.json" ] && parts+=("$dir/$algo"); done
  echo "$env: finished ${parts[*]:-none}"
  if [ ${#parts[@]} -gt 0 ]; then
    python -m experiments.hosts "$dir" --algos "${parts[@]}" > "$dir/merge.log" 2>&1
  fi
  tar czf "$OUT/pm_${tag}_$env.tgz" --exclude=checkpoints --exclude='demos.npz' \
    --exclude=experts "$dir"
  [ -f "runs/pm_exp_$env/experts.json" ] && tar czf "$OUT/pm_exp_$env.tgz" \
    --exclude=checkpoints --exclude='demos.npz' "runs/pm_exp_$env"
done
if [ "$keep" = 1 ]; then
  state=()
  for env in $envs; do state+=("runs/pm_${tag}_$env" "runs/pm_exp_$env"); done
  tar czf "$OUT/state_$tag.tgz" "${state[@]}" 2> /dev/null
  # a returned file may have 16 MiB: the compile cache comes back on its own, if it fits
  tar czf "$OUT/state_${tag}_cache.tgz" runs/jax_cache 2> /dev/null
  [ "$(stat -c %s "$OUT/state_${tag}_cache.tgz")" -lt 16000000 ] || rm "$OUT/state_${tag}_cache.tgz"
  ls -la "$OUT"/state_*
fi
# a device call returns only a few files: everything in one archive
(cd "$OUT" && tar czf ../pm_out.tgz --exclude='state_*' . && find . -mindepth 1 \
  ! -name 'state_*' -delete && mv ../pm_out.tgz "pm_${tag}.tgz")
ls -la "$OUT"
