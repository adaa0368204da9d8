"""The meta-trained policy's action spread: the mean of its state-independent log std, per seed,
read from a run folder's last meta-training checkpoint (no JAX program runs):

    python benchmarks/studies/policy_spread.py RUN_DIR [RUN_DIR ...] [--algo pemirl]

A generator whose reward cannot see what a wide Gaussian costs drifts to a wider one; its
stochastic rollouts then lose more with every meta-iteration (docs/algorithms/pemirl.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def _leaves(tree, path=""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _leaves(v, f"{path}/{k}")
    elif isinstance(tree, list | tuple):
        for i, v in enumerate(tree):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, tree


def log_std(run: Path, algo: str) -> tuple[int, np.ndarray]:
    """(meta-iteration chunk, mean log std per seed) of ``run``'s last ``algo`` checkpoint."""
    import orbax.checkpoint as ocp

    folder = run / "checkpoints" / algo
    steps = (
        sorted(int(p.name) for p in folder.iterdir() if p.name.isdigit()) if folder.is_dir() else []
    )
    if not steps:
        raise SystemExit(f"{folder}: no meta-training checkpoint")
    tree = ocp.StandardCheckpointer().restore((folder / str(steps[-1]) / "default").absolute())
    found = [np.asarray(v) for p, v in _leaves(tree) if p.endswith("/log_std") and "policy" in p]
    if len(found) != 1:
        raise SystemExit(f"{folder}: expected one policy log_std, found {len(found)}")
    a = found[0]
    return steps[-1], a.reshape(a.shape[0], -1).mean(axis=1)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--algo", default="pemirl")
    args = p.parse_args(argv)
    print("| run | checkpoint | mean log std per seed | σ |")
    print("|---|---|---|---|")
    for run in args.runs:
        step, per_seed = log_std(run, args.algo)
        cells = ", ".join(f"{v:.3f}" for v in per_seed)
        print(f"| {run.name} | {step} | {cells} | {np.exp(per_seed).mean():.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
