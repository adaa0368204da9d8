"""Orbax checkpoints of meta-training state (all seeds at once) and their validation."""

from __future__ import annotations

import contextlib
import logging
import os
from pathlib import Path
from typing import Any

import jax
import numpy as np
import orbax.checkpoint as ocp

# orbax logs every save at INFO through absl; keep user output to our own progress lines.
logging.getLogger("absl").setLevel(logging.WARNING)


@contextlib.contextmanager
def _quiet_orbax():
    """Orbax logs its own error (through absl) before raising; our one-line error says it."""
    absl = logging.getLogger("absl")
    level = absl.level
    absl.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        absl.setLevel(level)


class CheckpointError(ValueError):
    """A checkpoint that cannot be restored; the message names it and the fix."""


class Checkpointer:
    """Keeps the latest ``max_to_keep`` checkpoints of a pytree under ``directory``.

    Orbax writes each step to a temporary folder and renames it when complete, so a run
    killed mid-save leaves the previous step intact.
    """

    def __init__(self, directory: str | os.PathLike, max_to_keep: int = 2):
        self.directory = Path(directory).absolute()
        with _quiet_orbax():  # it reads every step's metadata, damaged ones too
            self._mngr = ocp.CheckpointManager(
                self.directory,
                options=ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True),
            )

    def save(self, step: int, tree: Any) -> None:
        self._mngr.save(step, args=ocp.args.StandardSave(tree))
        self._mngr.wait_until_finished()

    def latest_step(self) -> int | None:
        with _quiet_orbax():
            return self._mngr.latest_step()

    def restore(self, step: int, like: Any) -> Any:
        """Restores ``step`` into the structure, shapes and dtypes of ``like``."""
        abstract = jax.tree.map(ocp.utils.to_shape_dtype_struct, like)
        try:
            with _quiet_orbax():
                restored = self._mngr.restore(step, args=ocp.args.StandardRestore(abstract))
        except Exception as e:  # orbax raises many types for truncated or foreign data
            raise CheckpointError(
                f"checkpoint {self.directory / str(step)} cannot be restored "
                f"({type(e).__name__}: {str(e).splitlines()[0][:200]}); it is truncated or "
                "from another config: delete that folder or start without --resume"
            ) from None
        for a, b in zip(jax.tree.leaves(restored), jax.tree.leaves(like), strict=True):
            if np.shape(a) != np.shape(b):
                raise CheckpointError(
                    f"checkpoint {self.directory / str(step)} holds arrays of other shapes: "
                    "it is from another config"
                )
        # Host arrays: orbax commits them to one device, which a multi-device mesh rejects.
        return jax.tree.map(np.asarray, restored)

    def close(self) -> None:
        self._mngr.close()
