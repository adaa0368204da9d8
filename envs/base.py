"""The task-environment contract shared by every env and algorithm.

Task parameters are an explicit pytree argument of ``reset`` and ``step`` (gymnax style), so a
single compiled step serves a whole vmapped batch of tasks:
``jax.vmap(env.step)(states, actions, tasks)``.
"""

from __future__ import annotations

from typing import Any, Protocol

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class EnvState:
    """State of one environment instance (leaves gain leading axes under vmap).

    Attributes:
      obs: observation after the last transition, ``[obs_size]``.
      reward: ground-truth reward of the last transition (0 after reset).
      terminated: the MDP reached a terminal state (potential h(s') := 0 there).
      truncated: the time limit cut the episode (not a terminal state: bootstrap and keep h(s')).
      t: steps taken in the current episode.
      physics: env-specific physical state (position for PointMass, ``mjx.Data`` for MJX envs).
      velocity: velocity achieved by the last transition (Δposition / dt).
    """

    obs: jax.Array
    reward: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    t: jax.Array
    physics: Any
    velocity: jax.Array

    @property
    def done(self) -> jax.Array:
        return jnp.logical_or(self.terminated, self.truncated)


class TaskEnv(Protocol):
    """What every environment provides. Sizes and lengths are static Python ints."""

    name: str
    observation_size: int
    action_size: int
    episode_length: int

    def sample_tasks(self, key: jax.Array, n: int) -> Any:
        """``n`` tasks from the task distribution; every leaf has leading axis ``n``."""

    def reset(self, key: jax.Array, task: Any) -> EnvState:
        """A fresh initial state of one task."""

    def step(self, state: EnvState, action: jax.Array, task: Any) -> EnvState:
        """One transition of one task."""

    def zero_action_loss(self, task: Any) -> jax.Array:
        """Loss (minus episode return) of the policy that always outputs zero."""


def auto_reset_step(
    env: TaskEnv, key: jax.Array, state: EnvState, action: jax.Array, task: Any
) -> tuple[EnvState, EnvState]:
    """Steps, and where the episode ended starts a fresh one from a new initial state.

    Returns:
      (after, carried): ``after`` is the state the transition reached (its ``obs`` is s', its
      flags say how the episode ended); ``carried`` is what the next step starts from: ``after``
      itself, or a fresh reset where ``after.done``.
    """
    after = env.step(state, action, task)
    fresh = env.reset(key, task)
    carried = jax.tree.map(lambda f, a: jnp.where(after.done, f, a), fresh, after)
    return after, carried
