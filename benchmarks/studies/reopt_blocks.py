"""Table 1's reoptimisation in checkpointed blocks of PPO iterations against one piece: how
far the losses move, and what the blocks cost. Runs the ground-truth row (a fresh PPO on the
true reward per seed × test task, each algorithm's row's program but for the reward) on a
preset's shapes three ways: in one jitted piece as before the blocks (``make_expert``'s
``chunk`` over every iteration), in blocks, and in blocks with a checkpoint after each.

    python benchmarks/studies/reopt_blocks.py --preset quick --env point_mass

Every call builds and compiles its programs, as a run does once per algorithm. Prints the
median wall seconds of each way (``--repeats`` calls), its ratio to one piece, whether its
losses equal one piece's bit for bit, and their largest difference relative to max(|loss|,
1); ``--out`` appends JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import types
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks._common import append_record, timed  # noqa: E402
from metairl_jax.envs import make  # noqa: E402
from metairl_jax.expert import make_expert  # noqa: E402
from metairl_jax.parallel import sharded  # noqa: E402
from metairl_jax.protocol import preset, stage  # noqa: E402
from metairl_jax.protocol.adapt import reoptimize_ground_truth  # noqa: E402
from metairl_jax.protocol.data import grid_index, grid_keys, take  # noqa: E402


def one_piece(cfg, env, data):
    """The ground-truth row as it ran before the blocks: one program, every iteration."""

    def call():
        init, chunk, final_loss = make_expert(cfg.reopt, env)
        _, p_i, _ = grid_index(cfg, 1)

        def one(key, task):
            k1, k2, k3 = jax.random.split(key, 3)
            state, _ = chunk(init(k1), task, k2, cfg.reopt.iterations)
            return final_loss(state, task, k3)

        run = sharded(jax.vmap(one), 2)
        return np.asarray(run(grid_keys(cfg, 15, 0, 1), take(data.test_tasks, p_i)))

    return call


def blocks(cfg, env, data, ckpt: bool):
    def call():
        if not ckpt:
            return np.asarray(reoptimize_ground_truth(cfg, env, data)).reshape(-1)
        with tempfile.TemporaryDirectory() as d:  # a fresh folder: no resume, every save
            out = reoptimize_ground_truth(cfg, env, data, ckpt_dir=Path(d) / "ckpt")
        return np.asarray(out).reshape(-1)

    return call


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--preset", default="quick")
    p.add_argument("--env", default="point_mass")
    p.add_argument("--iterations", type=int, default=None, help="the preset's reopt budget")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=None, help="append one JSON line here")
    args = p.parse_args(argv)
    cfg = preset(args.preset, args.env)
    if args.iterations is not None:
        cfg = dataclasses.replace(
            cfg, reopt=dataclasses.replace(cfg.reopt, iterations=args.iterations)
        )
    env = make(args.env)
    tasks = env.sample_tasks(jax.random.PRNGKey(0), cfg.n_eval_tasks)
    data = types.SimpleNamespace(test_tasks=tasks)  # all the row reads of the run's data
    stage.SAVE_EVERY_S = 0.0  # a checkpoint after every block: the most the blocks can cost
    ways = {
        "one piece": one_piece(cfg, env, data),
        "blocks": blocks(cfg, env, data, ckpt=False),
        "blocks + checkpoints": blocks(cfg, env, data, ckpt=True),
    }
    runs = cfg.seeds * cfg.n_eval_tasks
    print(f"{args.env} {args.preset}: {runs} runs × {cfg.reopt.iterations} PPO iterations")
    base, rec = None, {"env": args.env, "preset": args.preset, "ways": {}}
    for name, fn in ways.items():
        seconds, out = timed(fn, repeats=args.repeats, warmup=False)
        base = (seconds, out) if base is None else base
        same = bool(np.array_equal(out, base[1]))
        moved = float(np.max(np.abs(out - base[1]) / np.maximum(np.abs(base[1]), 1.0)))
        print(
            f"{name:>22}: {seconds:7.2f} s  ×{seconds / base[0]:.2f}  bit-equal: {same}  "
            f"largest difference {moved:.2g}"
        )
        rec["ways"][name] = {
            "median_s": seconds, "ratio": seconds / base[0], "equal": same, "moved": moved,
        }  # fmt: skip
    if args.out:
        append_record(args.out, rec)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
