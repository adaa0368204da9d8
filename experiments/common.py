"""What every run on one set of experts has in common, made once beside the experts.

The demos each seed draws and Table 1's ground-truth PPO depend on the experts and on the
config's data fields, not on the algorithm. Runs of several algorithms on one ``--experts``
folder (``benchmarks/gpu_grid.py`` starts them together on one card) would otherwise each
roll out and train the same things, and on a GPU the rollouts are not even bit-equal, so
the algorithms would not see the same demos (docs/reports/data/gpu/README.md, the first demo
check). The first run makes them in ``EXPERTS/common/KEY/`` under a lock; the others wait for
it and link them into their own folders. ``KEY`` hashes the config less the fields that act only
on learning, so a run with other seeds, tasks or budgets for Table 1 gets its own.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from metairl_jax.protocol import ExperimentConfig, to_dict

# Top-level config fields that neither the demos nor the ground-truth PPO read.
LEARNING_FIELDS = ("meta", "preset", "chunk", "adapt_group", "reoptimize_shots")
DEMOS_DONE = "demos.done"  # written after the demo files, so a half-copied set is never taken
GROUND_TRUTH = "reopt_ground_truth.json"


def key(cfg: ExperimentConfig) -> str:
    fields = {k: v for k, v in to_dict(cfg).items() if k not in LEARNING_FIELDS}
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]


def folder(experts: str | os.PathLike, cfg: ExperimentConfig) -> Path:
    return Path(experts) / "common" / key(cfg)


@contextlib.contextmanager
def locked(common: Path | None) -> Iterator[bool]:
    """Holds ``common``'s lock, waiting for another run that holds it. Yields False (and
    locks nothing) where there is no such folder or it cannot be written: each run then
    makes its own."""
    if common is None:
        yield False
        return
    try:
        common.mkdir(parents=True, exist_ok=True)
        handle = open(common / ".lock", "w")  # noqa: SIM115 (held across the yield)
    except OSError:
        yield False
        return
    with handle:
        fcntl.flock(handle, fcntl.LOCK_EX)  # a signal's KeyboardInterrupt still ends the wait
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def demo_files(run: Path) -> list[str]:
    """The names of a folder's demo set: ``demos.*`` and every seed's ``demos_seedS.*``."""
    return sorted(p.name for p in run.glob("demos*") if p.suffix in (".npz", ".json"))


def _link(src: Path, dst: Path, names: list[str]) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    for name in names:
        target = dst / name
        target.unlink(missing_ok=True)
        try:  # files are replaced by atomic renames, never written in place: a link is safe
            os.link(src / name, target)
        except OSError:
            shutil.copy2(src / name, target)


def take_demos(common: Path, run: Path) -> bool:
    """Links the common demo set into ``run``; False while none is made, or where its .npz
    files were left behind (``benchmarks/gpu_grid.py`` carries no file that big)."""
    names = demo_files(common)
    stems = {
        suffix: {Path(n).stem for n in names if n.endswith(suffix)} for suffix in (".npz", ".json")
    }
    if not (common / DEMOS_DONE).exists() or stems[".npz"] != stems[".json"]:
        return False
    _link(common, run, names)
    return True


def give_demos(run: Path, common: Path) -> None:
    _link(run, common, demo_files(run))
    (common / DEMOS_DONE).write_text(json.dumps({"from": str(run)}))


def take(common: Path, run: Path, name: str) -> bool:
    if not (common / name).exists():
        return False
    _link(common, run, [name])
    return True


def give(run: Path, common: Path, name: str) -> None:
    _link(run, common, [name])
