"""Our demonstrations (``Demos`` or a saved ``.npz`` + ``.json`` set) as imitation trajectories."""

from __future__ import annotations

import numpy as np
from imitation.data.types import Trajectory


def demos_to_trajectories(demos, task_index: int | None = None) -> list[Trajectory]:
    """``Demos`` of one task (leaves ``[K, T, ...]``), or of many (``[n, K, T, ...]``) with
    ``task_index``, as K imitation ``Trajectory`` objects (obs ``[T+1]``, acts ``[T]``)."""
    obs, act, nxt = (np.asarray(x) for x in (demos.obs, demos.action, demos.next_obs))
    if task_index is not None:
        obs, act, nxt = obs[task_index], act[task_index], nxt[task_index]
    if obs.ndim != 3:
        raise ValueError(f"expected demos of one task [K, T, obs], got obs of shape {obs.shape}")
    return [
        Trajectory(
            obs=np.concatenate([obs[i], nxt[i, -1:]], 0).astype(np.float32),
            acts=act[i].astype(np.float32),
            infos=None,
            terminal=True,
        )
        for i in range(obs.shape[0])
    ]


def load_trajectories(path: str, env, task_index: int) -> list[Trajectory]:
    """Reads a demo set saved by ``experiments.run`` (validated, never unpickled)."""
    from metairl_jax.demos import load_demos

    demos, _ = load_demos(path, env)
    return demos_to_trajectories(demos, task_index)
