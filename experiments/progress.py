"""What a run shows while it works: lines in ``run.log`` (and stderr), scalars for TensorBoard
and Weights & Biases, tqdm bars (off with ``METAIRL_NO_BAR=1``, tqdm's own ``TQDM_DISABLE``, or
a non-terminal stderr such as a batch log, where bar frames would fill the file)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from tqdm import tqdm

from metairl_jax.checks import optional_module


def check_sinks(tensorboard: bool = False, wandb_project: str | None = None) -> None:
    """Fails with one line, before a run folder is written, when a requested logger is
    missing."""
    if tensorboard:
        optional_module("tensorboardX", "--tensorboard", "tensorboardX")
    if wandb_project is not None:
        optional_module("wandb", "--wandb", "wandb")


class Scalars:
    """Scalars to TensorBoard (tensorboardX, into ``path``) and/or Weights & Biases (project
    ``wandb_project``; ``WANDB_ENTITY``, ``WANDB_MODE=offline`` etc. as wandb reads them), or
    nowhere. Each tag keeps its own step axis (meta-iteration, test-task env steps): W&B gets
    it as the tag's ``/step`` metric, since its own step must only grow across all tags."""

    def __init__(
        self,
        path: Path | None = None,
        wandb_project: str | None = None,
        run_name: str | None = None,
        config: dict | None = None,
        run_id: str | None = None,
    ):
        self.writer = self.wandb = None
        self._defined: set[str] = set()
        if path is not None:
            tbx = optional_module("tensorboardX", "--tensorboard", "tensorboardX")
            self.writer = tbx.SummaryWriter(str(path))
        if wandb_project is not None:
            wandb = optional_module("wandb", "--wandb", "wandb")
            # a resumed run continues the same W&B run (the id comes from the run folder)
            self.wandb = wandb.init(
                project=wandb_project, name=run_name, id=run_id, config=config, resume="allow"
            )

    def __call__(self, tag: str, value: float, step: int) -> None:
        if self.writer is not None:
            self.writer.add_scalar(tag, float(value), int(step))
            self.writer.flush()
        if self.wandb is not None:
            if tag not in self._defined:
                self.wandb.define_metric(tag, step_metric=f"{tag}/step")
                self._defined.add(tag)
            self.wandb.log({tag: float(value), f"{tag}/step": int(step)})

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        if self.wandb is not None:
            self.wandb.finish()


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
        self.scalars.close()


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


class ContextProgress:
    """Progress of a separate single-task AIRL stage (``protocol.fit_contexts``): the bar and
    about ``lines`` lines in run.log; ``restored`` keeps the iterations a resume restored (the
    process did not run them)."""

    def __init__(self, log: Log, name: str, lines: int = 10):
        self.log, self.name, self.lines = log, name, lines
        self.restored, self.shown, self.next, self.done, self.total = 0, None, 0, 0, 0

    def ran(self) -> float:
        """The fraction of the stage this process ran (0 before it started)."""
        return (self.total - self.restored) / self.total if self.total else 0.0

    def __call__(self, done: int, total: int, sps: float | None) -> None:
        self.total = total
        if self.shown is None:
            self.shown = bar(total, self.name)
        every = max(1, total // self.lines)
        self.shown.update(done - self.done)  # counted here: a disabled bar does not count
        self.done = done
        if sps is None:
            self.restored, self.next = done, done + every
            self.log(f"{self.name}: resumed after iteration {done}/{total}")
        else:
            self.shown.set_postfix(steps_s=f"{sps:,.0f}")
            if done >= self.next or done == total:
                self.next = done + every
                self.log(f"{self.name}: iteration {done}/{total}, {sps:,.0f} env steps/s")
        if done == total:
            self.shown.close()
