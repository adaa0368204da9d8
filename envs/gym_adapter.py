"""A gymnasium ``Env`` over one task of a task family, so that SB3, imitation or any gymnasium
code runs on our envs (one instance = one fixed task; the family's vmapped form stays ours).

    from metairl_jax.envs.gym_adapter import GymnasiumEnv
    genv = GymnasiumEnv("point_mass", task_index=3, seed=0)    # or task=a task pytree
    obs, info = genv.reset(seed=1)
    obs, reward, terminated, truncated, info = genv.step(genv.action_space.sample())

``gymnasium.make("metairl/PointMass-v0", task_index=3)`` works after ``import
metairl_jax.envs.gym_adapter`` (the ids: :data:`GYM_IDS`). Needs the ``gym`` extra
(gymnasium). Reset and step are jitted once per env and shared by every instance and task
(the task is an argument); ``info`` holds the task and, after a step, the velocity.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import jax
import numpy as np
from gymnasium import spaces

from .registry import make

GYM_IDS = {
    "metairl/PointMass-v0": "point_mass",
    "metairl/PointMassFriction-v0": "point_mass_friction",
    "metairl/HalfCheetahVel-v0": "half_cheetah_vel",
    "metairl/AntVel-v0": "ant_vel",
}
_JITTED: dict[int, tuple[Any, Any, Any]] = {}  # id → (env kept alive: no id reuse, reset, step)


def _jitted(env) -> tuple[Any, Any]:
    if id(env) not in _JITTED:
        _JITTED[id(env)] = (env, jax.jit(env.reset), jax.jit(env.step))
    return _JITTED[id(env)][1:]


class GymnasiumEnv(gymnasium.Env):
    """One task of ``env`` (a name or one of our env objects) as a gymnasium env.

    ``task``: a task pytree (leaves without the task axis); else task ``task_index`` of
    ``env.sample_tasks(PRNGKey(seed), task_index + 1)``. Episodes end as ours do
    (``terminated`` at a terminal state, ``truncated`` at ``env.episode_length`` steps).
    """

    metadata = {"render_modes": []}

    def __init__(
        self, env="point_mass", task=None, task_index: int = 0, seed: int = 0, **env_kwargs
    ):
        self.env = make(env, **env_kwargs) if isinstance(env, str) else env
        if task is None:
            if isinstance(task_index, bool) or not isinstance(task_index, int) or task_index < 0:
                raise ValueError(f"task_index: expected an integer >= 0, got {task_index!r}")
            tasks = self.env.sample_tasks(jax.random.PRNGKey(seed), task_index + 1)
            task = jax.tree.map(lambda a: a[task_index], tasks)
        self.task = task
        bound = float(getattr(self.env, "action_bound", 1.0))
        self.action_space = spaces.Box(-bound, bound, (self.env.action_size,), np.float32)
        self.observation_space = spaces.Box(
            -np.inf, np.inf, (self.env.observation_size,), np.float32
        )
        self._reset, self._step = _jitted(self.env)
        self._key = jax.random.PRNGKey(seed)
        self._state = None

    def _info(self) -> dict:
        fields = getattr(self.task, "__dataclass_fields__", None)
        if fields is None:
            return {"task": [np.array(x) for x in jax.tree.leaves(self.task)]}
        return {"task": {k: np.array(getattr(self.task, k)) for k in fields}}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        self._key, k = jax.random.split(self._key)
        self._state = self._reset(k, self.task)
        return np.asarray(self._state.obs, np.float32), self._info()

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        self._state = self._step(self._state, np.asarray(action, np.float32), self.task)
        s = self._state
        info = {**self._info(), "velocity": np.asarray(s.velocity)}
        return (
            np.asarray(s.obs, np.float32),
            float(s.reward),
            bool(s.terminated),
            bool(s.truncated),
            info,
        )


for _gym_id, _name in GYM_IDS.items():
    if _gym_id not in gymnasium.registry:
        gymnasium.register(_gym_id, entry_point=GymnasiumEnv, kwargs={"env": _name})
