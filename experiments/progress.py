"""What a run shows while it works: lines in ``run.log`` (and stderr), TensorBoard scalars,
tqdm bars (off with ``METAIRL_NO_BAR=1``, tqdm's own ``TQDM_DISABLE``, or a non-terminal
stderr such as a batch log, where bar frames would fill the file)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from tqdm import tqdm

from experiments.presets import ConfigError


class Scalars:
    """TensorBoard scalars (tensorboardX), or nothing when no folder is given."""

    def __init__(self, path: Path | None = None):
        self.writer = None
        if path is not None:
            try:
                from tensorboardX import SummaryWriter  # optional: only with --tensorboard
            except ImportError:
                raise ConfigError(
                    "--tensorboard needs tensorboardX: pip install tensorboardX"
                ) from None
            self.writer = SummaryWriter(str(path))

    def __call__(self, tag: str, value: float, step: int) -> None:
        if self.writer is not None:
            self.writer.add_scalar(tag, float(value), int(step))
            self.writer.flush()


class Log:
    """Lines to stderr and to ``run.log`` in the run folder; ``scalars`` for TensorBoard."""

    def __init__(self, path: Path, scalars: Scalars | None = None):
        self.path = path
        self.f = open(path, "a")  # noqa: SIM115
        self.scalars = scalars or Scalars()

    def __call__(self, msg: str) -> None:
        line = f"[{time.strftime('%H:%M:%S')}] {msg}"
        print(line, file=sys.stderr, flush=True)
        self.f.write(line + "\n")
        self.f.flush()

    def close(self) -> None:
        self.f.close()


def bars_enabled() -> bool:
    return os.environ.get("METAIRL_NO_BAR") != "1" and sys.stderr.isatty()


def bar(total: int, desc: str):
    # tqdm reads TQDM_* variables only for arguments not given: leave `disable` to a user's
    # TQDM_DISABLE when it is set
    kw = {} if "TQDM_DISABLE" in os.environ else {"disable": not bars_enabled()}
    return tqdm(total=total, desc=desc, unit="it", file=sys.stderr, dynamic_ncols=True, **kw)


def expert_progress(shown, log: Log, lines: int = 10):
    """Expert-training progress: the bar, TensorBoard scalars, and about ``lines`` lines in
    run.log (iteration, env steps/s of the last chunk, mean batch loss). ``sps`` None: the
    first ``n`` iterations were restored from a checkpoint. The count is kept here: a
    disabled bar does not count."""
    total = shown.total
    every = max(1, total // lines)
    state = {"done": 0, "next": every}

    def progress(n, sps, m):
        shown.update(n)
        state["done"] += n
        done = state["done"]
        if sps is None:
            state["next"] = done + every
            log(f"experts: resumed at iteration {done}/{total}, loss {m['loss']:.2f}")
            return
        shown.set_postfix(steps_s=f"{sps:,.0f}", loss=f"{m['loss']:.2f}")
        log.scalars("experts/loss", m["loss"], done)
        if done >= state["next"] or done == total:
            state["next"] = done + every
            log(f"experts: iteration {done}/{total}, {sps:,.0f} env steps/s, loss {m['loss']:.2f}")

    return progress
