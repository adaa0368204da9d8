"""Single-task AIRL with one generator setting on the paper preset's budget: 4 PointMass tasks ×
2 seeds, 1 analytic-optimum demo each, 1e6 test-task steps, vmapped in one program.

    python benchmarks/studies/generator_check.py --env point_mass --optimizer trpo
    python benchmarks/studies/generator_check.py --env point_mass --optimizer trpo --reward f_log_pi

Prints the mean / min normalised score and the mean score along the adaptation curve; used to
choose the TRPO generator's reward (f, the AIRL paper's f − log π, or g: docs/reports/fidelity.md).
The recheck on the stochastic experts' demos is a validation run: docs/protocol.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from metairl_jax import algorithms  # noqa: E402
from metairl_jax.demos import optimal_demos  # noqa: E402
from metairl_jax.envs import make  # noqa: E402
from metairl_jax.evaluate import normalized_score  # noqa: E402
from metairl_jax.protocol import preset  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="point_mass", choices=("point_mass", "point_mass_friction"))
    p.add_argument("--optimizer", default="trpo", choices=("trpo", "ppo"))
    p.add_argument(
        "--reward",
        default="f",
        choices=("f", "f_log_pi", "g"),
        help="the generator's reward (meta.airl.generator_reward)",
    )
    p.add_argument("--seeds", type=int, default=2)
    args = p.parse_args(argv)
    cfg = preset("paper", args.env)
    env = make(args.env)
    airl = dataclasses.replace(
        cfg.meta.airl, optimizer=args.optimizer, generator_reward=args.reward
    )
    meta = dataclasses.replace(cfg.meta, airl=airl)
    n = 4
    tasks = env.sample_tasks(jax.random.PRNGKey(5), n)
    demos = jax.vmap(lambda t, k: optimal_demos(env, t, k, 1))(
        tasks, jax.random.split(jax.random.PRNGKey(1), n)
    )
    spec = algorithms.get("airl")
    adapt = algorithms.make_adapt(spec, meta, env)
    ms = algorithms.init_meta_state(spec, meta, env, jax.random.PRNGKey(0), 1)
    rep = lambda x: jnp.concatenate([x] * args.seeds)  # noqa: E731
    tt, dd = jax.tree.map(rep, tasks), jax.tree.map(rep, demos)
    t0 = time.perf_counter()
    fn = jax.jit(jax.vmap(lambda t, d, k: adapt(ms, t, d, 1, k)[1]))
    res = jax.block_until_ready(fn(tt, dd, jax.random.split(jax.random.PRNGKey(2), n * args.seeds)))
    wall = time.perf_counter() - t0
    zero, opt = env.zero_action_loss(tt), env.optimal_loss(tt)
    score = normalized_score(res["loss"], zero, opt)
    curve = [
        float(normalized_score(res["curve"][:, i], zero, opt).mean())
        for i in range(0, res["curve"].shape[1], 2)
    ]
    reward = args.reward
    device = jax.devices()[0].device_kind
    print(
        f"{args.env} generator {args.optimizer} reward {reward}: "
        f"score mean {float(score.mean()):.3f} min {float(score.min()):.3f} "
        f"({n * args.seeds} runs × 1e6 steps, {wall:.0f} s incl. compile on {device})"
    )
    print("mean score every 200k steps:", " ".join(f"{c:.3f}" for c in curve))
    return 0


if __name__ == "__main__":
    sys.exit(main())
