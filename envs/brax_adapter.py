"""Any Brax ``PipelineEnv`` on the MJX backend as a task family.

A task family needs tasks as an explicit pytree argument of ``reset`` and ``step`` (envs/base.py),
so that one compiled step serves a vmapped batch of tasks. A Brax env has one fixed system and
one reward; ``BraxTaskFamily`` adds what a task changes:

* ``tasks(key, n)``: the task distribution, a pytree whose leaves lead with ``n``;
* ``reward(task, before, after, action)``: the reward of one transition between two Brax
  ``State``s (``None``: the Brax env's own reward, the same for every task);
* ``system(task, sys)``: the Brax ``System`` (an ``mjx.Model``) with the fields the task
  changes, e.g. ``sys.replace(geom_friction=...)`` (``None``: the model is the same for every
  task).

Each reset and step runs the Brax env on ``system(task, env.sys)``, swapping the system on a
copy of the env inside the trace, as brax's own domain randomisation does
(``brax/training/wrappers.py``, ``DomainRandomizationVmapWrapper``), so every task of a vmapped
batch has its own model. Episodes end at ``episode_length`` steps (truncated) or where the
Brax env reports ``done`` (terminated).

    family = hopper_vel()                       # brax's hopper, forward goal velocity
    envs.register("hopper_vel", hopper_vel, presets_from="half_cheetah_vel")

docs/your-own-env.md shows a family end to end.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from .base import EnvState
from .cpu_linalg import use_xla_cholesky_on_cpu


def _with_system(env, sys):
    """A copy of ``env`` (and of every wrapper down to the Brax env) on ``sys``: the user's env
    keeps its own system."""
    out = copy.copy(env)
    if out is env.unwrapped or not hasattr(env, "env"):
        out.sys = sys
    else:
        out.env = _with_system(env.env, sys)
    return out


def root_velocity(before, after, dt) -> jax.Array:
    """Forward (x) velocity of the first body over one env step."""
    return (after.pipeline_state.x.pos[0, 0] - before.pipeline_state.x.pos[0, 0]) / dt


@dataclasses.dataclass(frozen=True, eq=False)
class BraxTaskFamily:
    """A Brax env (MJX backend) with a task distribution, a task's reward and its model fields
    (the module docstring). ``eq=False``: an env object is its own identity (jit caches)."""

    name: str
    env: Any  # a brax.envs.base.PipelineEnv
    tasks: Callable[[jax.Array, int], Any]
    episode_length: int
    reward: Callable[[Any, Any, Any, jax.Array], jax.Array] | None = None
    system: Callable[[Any, Any], Any] | None = None
    velocity: Callable[[Any, Any, Any], jax.Array] = root_velocity

    def __post_init__(self):
        use_xla_cholesky_on_cpu()  # before any of its programs compiles (MJX's Cholesky)
        if getattr(self.env, "backend", None) != "mjx":
            raise ValueError(
                f"{self.name}: the Brax env must run on the MJX backend (backend='mjx'), "
                f"got {getattr(self.env, 'backend', None)!r}"
            )

    @functools.cached_property
    def observation_size(self) -> int:
        return int(self.env.observation_size)  # brax resets the env to find it: once

    @functools.cached_property
    def action_size(self) -> int:
        return int(self.env.action_size)

    def _env(self, task):
        if self.system is None:
            return self.env
        return _with_system(self.env, self.system(task, self.env.unwrapped.sys))

    def sample_tasks(self, key: jax.Array, n: int) -> Any:
        return self.tasks(key, n)

    def reset(self, key: jax.Array, task: Any) -> EnvState:
        s = self._env(task).reset(key)
        no = jnp.zeros((), bool)
        zero = jnp.zeros(())
        return EnvState(s.obs, zero, no, no, jnp.zeros((), jnp.int32), s, zero)

    def step(self, state: EnvState, action: jax.Array, task: Any) -> EnvState:
        env = self._env(task)
        before = state.physics
        after = env.step(before, action)
        r = after.reward if self.reward is None else self.reward(task, before, after, action)
        t = state.t + 1
        return EnvState(
            after.obs,
            r,
            after.done > 0,
            t >= self.episode_length,
            t,
            after,
            self.velocity(before, after, env.dt),
        )

    def zero_action_loss(self, task: Any) -> jax.Array:
        """Minus the return of one episode of the zero action (reset noise of key 0)."""

        def step(s, _):
            s2 = self.step(s, jnp.zeros(self.action_size), task)
            alive = jnp.logical_not(s.terminated)  # an episode that ended earns nothing more
            return s2, jnp.where(alive, s2.reward, 0.0)

        s0 = self.reset(jax.random.PRNGKey(0), task)
        _, r = jax.lax.scan(step, s0, None, length=self.episode_length)
        return -jnp.sum(r)


@struct.dataclass
class GoalVelocity:
    goal_velocity: jax.Array  # [] forward goal velocity, m/s


def hopper_vel(
    episode_length: int = 200, goal_range=(0.0, 2.0), ctrl_cost: float = 1e-3, **brax_kwargs
) -> BraxTaskFamily:
    """brax's hopper as a goal-velocity family: reward −|v_x − v_g| − ctrl_cost·‖a‖², v_g ~
    U(goal_range). The hopper does not stop when it falls (``terminate_when_unhealthy=False``):
    with a cost per step, an episode cut short would pay less, and falling would win."""
    from brax import envs as brax_envs

    kwargs = {"terminate_when_unhealthy": False, **brax_kwargs}
    env = brax_envs.get_environment("hopper", backend="mjx", **kwargs)
    lo, hi = goal_range

    def tasks(key, n):
        return GoalVelocity(jax.random.uniform(key, (n,), minval=lo, maxval=hi))

    def reward(task, before, after, action):
        v = root_velocity(before, after, env.dt)
        return -jnp.abs(v - task.goal_velocity) - ctrl_cost * jnp.sum(action**2)

    return BraxTaskFamily("hopper_vel", env, tasks, episode_length, reward)


__all__ = ["BraxTaskFamily", "GoalVelocity", "hopper_vel", "root_velocity"]
