"""Does PEMIRL's m̂ stay a linear code of the task through meta-training? A linear probe from
m̂ (one demo each) to PointMass's v_g, fit on 30 training tasks and scored (R²) on 10 held-out
ones, after pretraining and after each count of meta-iterations, with and without the
discriminator's term in the encoder's steps (``disc_weight``):

    python benchmarks/studies/pemirl_probe.py [--iterations 2 6 12] [--disc-weight 0 1]

The setting is tests/algorithms/test_pemirl.py's probe test (the small test config, 8 tasks
per meta-iteration, analytic-optimum demos).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from metairl_jax.algorithms import pemirl as P  # noqa: E402
from metairl_jax.envs import make  # noqa: E402
from tests.conftest import SMALL_META, stacked_optimal_demos  # noqa: E402


def probe_r2(opts, encoder, demos, v, train, held) -> float:
    m = np.asarray(jax.vmap(lambda d: P.encode(opts, encoder, d, 1)[0])(demos))
    x = np.c_[m, np.ones(len(m))]
    w = np.linalg.lstsq(x[train], v[train], rcond=None)[0]
    resid = ((x[held] @ w - v[held]) ** 2).sum()
    return float(1 - resid / ((v[held] - v[held].mean(0)) ** 2).sum())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--iterations", type=int, nargs="+", default=[2, 6, 12])
    p.add_argument("--disc-weight", type=float, nargs="+", default=[0.0, 1.0])
    args = p.parse_args(argv)
    env = make("point_mass")
    tasks = env.sample_tasks(jax.random.PRNGKey(0), 40)
    demos = stacked_optimal_demos(env, tasks, jax.random.PRNGKey(1), 2)
    train, held = slice(0, 30), slice(30, 40)
    tr_t, tr_d = (jax.tree.map(lambda x: x[train], t) for t in (tasks, demos))
    v = np.asarray(tasks.goal_velocity)
    acfg = SMALL_META.airl
    base = P.PEMIRLOptions(pretrain_steps=300, encoder_updates=2, info_episodes=1)
    for w in args.disc_weight:
        opts = dataclasses.replace(base, tasks_per_iteration=8, disc_weight=w)
        st = jax.jit(lambda k, o=opts: P.init_pemirl(o, acfg, env, k, tr_d))(jax.random.PRNGKey(2))
        line = [f"pretrained {probe_r2(opts, st.encoder, demos, v, train, held):.3f}"]
        for n in args.iterations:
            chunk = jax.jit(P.make_meta_chunk(opts, acfg, env, 1, n))
            after, _ = chunk(st, jax.random.PRNGKey(3), tr_t, tr_d)
            line.append(
                f"{n} meta-iterations {probe_r2(opts, after.encoder, demos, v, train, held):.3f}"
            )
        print(f"disc_weight {w}: R² " + ", ".join(line), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
