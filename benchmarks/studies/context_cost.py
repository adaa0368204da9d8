"""What the contextual policies cost: one AIRL iteration of Meta-RNN (GRU), Meta-RNN-reward
(GRU + r̂) and Meta-Attention (causal attention) at a preset's trial batch, for trials of
``--episodes`` episodes of ``--length`` steps: compile seconds, median ms per iteration after
it, and XLA's memory estimate of the compiled program (arguments + temporaries).

    python benchmarks/studies/context_cost.py [--preset paper] [--lengths 100 200] \
        [--out FILE.jsonl]

PointMass's paper trials are 2 × 100 steps; the MuJoCo envs' 2 × 200 (AntVel) are what
``--lengths 200`` sizes (the env stays PointMass: only the trial length matters here).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

import jax  # noqa: E402

from benchmarks._common import append_record, timed  # noqa: E402
from metairl_jax import algorithms  # noqa: E402
from metairl_jax.airl import airl_iteration, init_airl_state, init_reward, make_airl_policy  # noqa: E402
from metairl_jax.demos import optimal_demos  # noqa: E402
from metairl_jax.protocol import preset  # noqa: E402

ALGOS = ("meta_rnn", "meta_rnn_reward", "meta_attention")


def measure(algo: str, cfg, env, repeats: int) -> dict:
    spec = algorithms.get(algo)
    acfg = algorithms.airl_config_for(spec, cfg.meta)
    key = jax.random.PRNGKey(0)
    task = jax.tree.map(lambda x: x[0], env.sample_tasks(key, 1))
    demos = optimal_demos(env, task, key, 10)
    pol = make_airl_policy(acfg, env)
    st = init_airl_state(acfg, pol.init(key), init_reward(acfg, env, key))
    fn = jax.jit(lambda s, k: airl_iteration(acfg, pol, env, s, task, demos, 10, k, True)[0])
    t0 = time.perf_counter()
    compiled = fn.lower(st, key).compile()
    compile_s = time.perf_counter() - t0
    mem = compiled.memory_analysis()
    mib = None
    if mem is not None:
        mib = (mem.argument_size_in_bytes + mem.temp_size_in_bytes) / 2**20
    t, _ = timed(compiled, st, key, repeats=repeats)
    return {
        "algo": algo,
        "trial_steps": acfg.episodes_per_trial * env.episode_length,
        "trials": acfg.ppo.n_envs,
        "generator": acfg.optimizer,
        "compile_s": round(compile_s, 2),
        "iteration_ms": round(t * 1000, 1),
        "memory_mib": None if mib is None else round(mib, 1),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--preset", default="paper")
    p.add_argument("--lengths", type=int, nargs="+", default=[100, 200])
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=None, help="append JSON lines here")
    args = p.parse_args()
    base = preset(args.preset, "point_mass_friction")
    from metairl_jax.envs import make

    meta = dataclasses.replace(base.meta, episodes_per_trial=args.episodes)
    cfg = dataclasses.replace(base, meta=meta)
    print(f"{args.preset} preset, {jax.devices()[0].device_kind}, {os.cpu_count()} CPU cores")
    print("| algo | trial steps | trials | generator | compile s | ms / iteration | MiB |")
    print("|---|---|---|---|---|---|---|")
    for length in args.lengths:
        env = make("point_mass_friction", episode_length=length)
        for algo in ALGOS:
            r = measure(algo, cfg, env, args.repeats)
            print(
                f"| {algo} | {r['trial_steps']} | {r['trials']} | {r['generator']} | "
                f"{r['compile_s']} | {r['iteration_ms']} | {r['memory_mib']} |",
                flush=True,
            )
            if args.out:
                append_record(args.out, {"preset": args.preset, **r})


if __name__ == "__main__":
    main()
