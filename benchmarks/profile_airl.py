"""Where one AIRL iteration's time goes on this machine: rollout, PPO update, one epoch's
minibatch shuffle (jax's permutation and ours, which gives the same indices), whole iteration.

    python benchmarks/profile_airl.py [--env point_mass]

Uses ``compare.MatchedConfig`` (batch 10,000, 4 epochs × 20 minibatches). Medians of 5 calls
after a compile call, in ms.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import warnings

warnings.filterwarnings("ignore")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import jax  # noqa: E402

from benchmarks._common import timed  # noqa: E402
from benchmarks.compare import MatchedConfig  # noqa: E402
from envs import make  # noqa: E402
from metairl_jax.airl import (  # noqa: E402
    airl_iteration,
    init_airl_state,
    init_reward,
    make_airl_policy,
)
from metairl_jax.demos import optimal_demos  # noqa: E402
from metairl_jax.ppo import ppo_update  # noqa: E402
from metairl_jax.rollout import rollout  # noqa: E402
from metairl_jax.shuffle import permutation  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--env", default="point_mass")
    args = p.parse_args()
    env, cfg = make(args.env), MatchedConfig()
    acfg = cfg.airl(env)
    key = jax.random.PRNGKey(0)
    task = jax.tree.map(lambda x: x[0], env.sample_tasks(key, 1))
    demos = optimal_demos(env, task, key, 10)
    pol = make_airl_policy(acfg, env)
    st = init_airl_state(acfg, pol.init(key), init_reward(acfg, env, key))
    n = acfg.ppo.n_envs
    traj = jax.jit(lambda k: rollout(pol, st.policy.policy, env, task, k, n))(key)

    def ppo(c):
        return jax.jit(lambda k: ppo_update(c, pol, st.policy, traj, traj.reward, k)[0])

    fns = {
        "rollout (100 envs × 100 steps)": jax.jit(
            lambda k: rollout(pol, st.policy.policy, env, task, k, n)
        ),
        "PPO update (4 epochs × 20 minibatches)": ppo(acfg.ppo),
        "PPO update (4 epochs × 4 minibatches)": ppo(
            dataclasses.replace(acfg.ppo, num_minibatches=4)
        ),
        f"shuffle of {n * env.episode_length:,} steps, jax.random.permutation": jax.jit(
            lambda k: jax.random.permutation(k, n * env.episode_length)
        ),
        f"shuffle of {n * env.episode_length:,} steps, metairl_jax.shuffle": jax.jit(
            lambda k: permutation(k, n * env.episode_length)
        ),
        "whole AIRL iteration": jax.jit(
            lambda k: airl_iteration(acfg, pol, env, st, task, demos, 10, k, True)[0]
        ),
    }
    print(f"{args.env}, {jax.devices()[0].device_kind}, {os.cpu_count()} CPU cores")
    for name, f in fns.items():
        t, _ = timed(f, key, repeats=5)
        print(f"{name}: {t * 1000:.1f} ms", flush=True)


if __name__ == "__main__":
    main()
