"""MJX locomotion on an accelerator: raw stepping, PPO experts, AIRL including learning.

    python benchmarks/studies/mjx_gpu.py --env half_cheetah_vel --out DIR

1. raw env steps/s (random actions, 100-step ``lax.scan``, one task per env) at each
   ``--batches`` size;
2. PPO experts on ``--tasks`` goal velocities, ``--expert-envs`` envs per task: env steps/s
   while training, final deterministic loss vs v_g, zero-action loss, normalised score
   against the zero action;
3. AIRL iterations (rollout + discriminator + PPO) on the experts' demos at a total batch of
   ``--tasks × --airl-envs`` envs: env steps/s including learning, and its ratio to raw
   stepping at the same batch.
Medians over ``--repeats`` timed calls after a compile call. Writes ``DIR/mjx_ENV.json`` and
prints a markdown summary.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import sys
import time
import warnings

warnings.filterwarnings("ignore")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks._common import timed  # noqa: E402
from metairl_jax.airl import (  # noqa: E402
    airl_iterations,
    init_airl_state,
    init_reward,
    make_airl_policy,
)
from metairl_jax.demos import collect_demos  # noqa: E402
from metairl_jax.envs import make  # noqa: E402
from metairl_jax.expert import expert_policy, make_expert  # noqa: E402
from metairl_jax.protocol import preset  # noqa: E402


def raw_steps(env, batch: int, repeats: int) -> float:
    tasks = env.sample_tasks(jax.random.PRNGKey(0), batch)

    @jax.jit
    def run(key):
        states = jax.vmap(env.reset)(jax.random.split(key, batch), tasks)

        def body(s, k):
            a = jax.random.uniform(k, (batch, env.action_size), minval=-1, maxval=1)
            s = jax.vmap(env.step)(s, a, tasks)
            return s, s.reward

        _, r = jax.lax.scan(body, states, jax.random.split(key, 100))
        return r.sum()

    return batch * 100 / timed(run, jax.random.PRNGKey(1), repeats=repeats)[0]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--env", default="half_cheetah_vel")
    p.add_argument("--batches", default="1024,8192")
    p.add_argument("--tasks", type=int, default=8)
    p.add_argument("--expert-envs", type=int, default=128)
    p.add_argument(
        "--expert-iters", type=int, default=100, help="0: no expert stage (AIRL throughput only)"
    )
    p.add_argument("--airl-envs", type=int, default=1024)
    p.add_argument("--airl-iters", type=int, default=5)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=".")
    args = p.parse_args()
    env = make(args.env)
    dev = jax.devices()[0]
    out = {
        "env": args.env,
        "device": dev.device_kind,
        "backend": jax.default_backend(),
        "jax": jax.__version__,
        "platform": platform.platform(),
        "args": vars(args),
    }
    t_start = time.perf_counter()
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"mjx_{args.env}.json")

    def save():  # after every stage: a run cut short by a time limit keeps what it measured
        out["wall_s"] = time.perf_counter() - t_start
        with open(path, "w") as f:
            json.dump(out, f, indent=1)

    out["raw"] = {}
    for b in (int(x) for x in args.batches.split(",")):
        sps = raw_steps(env, b, args.repeats)
        out["raw"][str(b)] = sps
        print(f"raw {args.env} batch {b}: {sps:,.0f} env steps/s", flush=True)
        save()

    # --- PPO experts
    # The gpu preset's expert and AIRL settings (protocol/presets.py), resized.
    gpu = preset("gpu", args.env)
    ecfg = dataclasses.replace(
        gpu.expert,
        ppo=dataclasses.replace(gpu.expert.ppo, n_envs=args.expert_envs),
        iterations=args.expert_iters,
    )
    init, chunk, final_loss = make_expert(ecfg, env)
    tasks = env.sample_tasks(jax.random.PRNGKey(2), args.tasks)
    keys = jax.random.split(jax.random.PRNGKey(3), args.tasks)
    states = jax.jit(jax.vmap(init))(keys)
    if args.expert_iters == 0:  # throughput only: demos from the untrained policies
        out["expert"] = None
        return _airl_stage(args, env, gpu, ecfg, states, tasks, keys, out, save, dev)
    n_chunk = 10
    run_chunk = jax.jit(jax.vmap(lambda s, t, k: chunk(s, t, k, n_chunk)))
    per_chunk = args.tasks * n_chunk * ecfg.steps_per_iteration(env)
    t0 = time.perf_counter()
    states, m = run_chunk(states, tasks, keys)
    jax.block_until_ready(m)
    compile_s = time.perf_counter() - t0
    print(
        f"expert iter {n_chunk}: loss {float(m['loss'][:, -1].mean()):.1f} "
        f"(incl. compile {compile_s:.0f}s)",
        flush=True,
    )
    sps_list, curve = [], [np.asarray(m["loss"]).mean(0)]
    for c in range(1, args.expert_iters // n_chunk):
        t0 = time.perf_counter()
        states, m = run_chunk(states, tasks, jax.vmap(jax.random.fold_in, (0, None))(keys, c))
        jax.block_until_ready(m)
        sps_list.append(per_chunk / (time.perf_counter() - t0))
        curve.append(np.asarray(m["loss"]).mean(0))
        print(
            f"expert iter {(c + 1) * n_chunk}: loss {float(m['loss'][:, -1].mean()):.1f} "
            f"({sps_list[-1]:,.0f} env steps/s)",
            flush=True,
        )
    final = jax.jit(jax.vmap(final_loss))(states, tasks, keys)
    zero = env.zero_action_loss(tasks)
    out["expert"] = {
        "train_steps_s_median": statistics.median(sps_list) if sps_list else None,
        "first_chunk_incl_compile_s": compile_s,
        "goal_velocity": np.asarray(tasks.goal_velocity).tolist(),
        "final_loss": np.asarray(final).tolist(),
        "zero_action_loss": np.asarray(zero).tolist(),
        "loss_curve": np.concatenate(curve).tolist(),
        "env_steps": args.tasks * args.expert_iters * ecfg.steps_per_iteration(env),
    }
    for g, f, z in zip(
        np.asarray(tasks.goal_velocity), np.asarray(final), np.asarray(zero), strict=True
    ):
        print(f"expert v_g={g:.2f}: loss {f:.1f} (zero action {z:.1f})", flush=True)
    save()
    _airl_stage(args, env, gpu, ecfg, states, tasks, keys, out, save, dev)


def _airl_stage(args, env, gpu, ecfg, states, tasks, keys, out, save, dev) -> None:
    """AIRL including learning on 10 demos per task of ``states``' policies."""
    pol = expert_policy(ecfg, env)
    demos = jax.jit(jax.vmap(lambda pv, t, k: collect_demos(pol, pv, env, t, k, 10)))(
        states.policy, tasks, keys
    )
    acfg = dataclasses.replace(
        gpu.meta.airl, ppo=dataclasses.replace(gpu.meta.airl.ppo, n_envs=args.airl_envs)
    )
    apol = make_airl_policy(acfg, env)
    a_states = jax.jit(
        jax.vmap(lambda k: init_airl_state(acfg, apol.init(k), init_reward(acfg, env, k)))
    )(keys)
    airl = jax.jit(
        jax.vmap(
            lambda s, t, d, k: airl_iterations(acfg, apol, env, s, t, d, 10, k, args.airl_iters)
        )
    )
    t_airl, _ = timed(airl, a_states, tasks, demos, keys, repeats=args.repeats)
    batch = args.tasks * args.airl_envs
    airl_sps = batch * env.episode_length * args.airl_iters / t_airl
    raw_same = out["raw"].get(str(batch)) or raw_steps(env, batch, args.repeats)
    out["airl"] = {
        "batch_envs": batch,
        "steps_s": airl_sps,
        "raw_steps_s_same_batch": raw_same,
        "ratio_to_raw": airl_sps / raw_same,
    }
    print(
        f"AIRL incl. learning at {batch} envs: {airl_sps:,.0f} env steps/s; raw at the same "
        f"batch {raw_same:,.0f}; ratio {airl_sps / raw_same:.3f}",
        flush=True,
    )
    save()
    print(f"total {out['wall_s']:.0f}s on {dev.device_kind}")


if __name__ == "__main__":
    main()
