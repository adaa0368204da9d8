"""Our demonstrations (``Demos`` or a saved ``.npz`` + ``.json`` set) as imitation trajectories."""

from __future__ import annotations

from imitation.data.types import Trajectory

from metairl_jax.interop import to_imitation


def demos_to_trajectories(demos, task_index: int | None = None) -> list[Trajectory]:
    """``Demos`` of one task (leaves ``[K, T, ...]``), or of many (``[n, K, T, ...]``) with
    ``task_index``, as imitation ``Trajectory`` objects (obs ``[T+1]``, acts ``[T]``), one per
    episode (``metairl_jax.interop.to_imitation`` without rewards: AIRL must not see them)."""
    return to_imitation(demos, task_index, with_rewards=False)


def load_trajectories(path: str, env, task_index: int) -> list[Trajectory]:
    """Reads a demo set saved by ``experiments.run`` (validated, never unpickled)."""
    from metairl_jax.demos import load_demos

    demos, _ = load_demos(path, env)
    return demos_to_trajectories(demos, task_index)
