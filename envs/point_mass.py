"""PointMass and PointMassFriction: the paper's 2-D goal-velocity environments, in pure jnp.

Dynamics ``x' = x + κ·clip(a, −A, A)`` (κ = 1 for PointMass), observation = position x ∈ R²,
reward ``r = −‖v − v_g‖ − c‖a‖²`` with v = x' − x the velocity achieved, episode 100 steps,
no terminal states (every episode ends by truncation).

Task distributions:
  * PointMass: v_g = r·(cos θ, sin θ), r ~ U[0.5, 1.0], θ ~ U[0, 2π) (an annulus); κ = 1.
  * PointMassFriction: v_g = (0.5, 0) fixed, κ ~ U[κ_lo, κ_hi] (default U[0.1, 1]).
Initial position ~ U[−0.1, 0.1]². Action bound A = 10 ≥ ‖v_g‖/κ_min = 5, so a = v_g/κ is
feasible everywhere.

Optimum (analytic). Per step the agent minimises ‖κa − v_g‖ + c‖a‖². Along v_g with |a| = m,
this is |κm − g| + c m² (g = ‖v_g‖), whose minimiser is m* = min(g/κ, κ/(2c)): the exact
velocity match a = v_g/κ whenever 2c·g ≤ κ², which holds for the defaults (c = 0.01). The
optimal episode loss is ``T·(|κm* − g| + c m*²)``, i.e. ``T·c‖v_g‖²/κ²`` in the matched case.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from .base import EnvState


@struct.dataclass
class PointMassTask:
    """Task parameters: goal velocity ``[2]`` and friction κ ``[]``."""

    goal_velocity: jax.Array
    friction: jax.Array


@dataclasses.dataclass(frozen=True)
class PointMass:
    """Goal-velocity PointMass: tasks differ in v_g only."""

    name: str = "point_mass"
    observation_size: int = 2
    action_size: int = 2
    episode_length: int = 100
    control_cost: float = 0.01
    action_bound: float = 10.0
    goal_speed_range: tuple[float, float] = (0.5, 1.0)
    init_noise: float = 0.1

    def sample_tasks(self, key: jax.Array, n: int) -> PointMassTask:
        k_r, k_th = jax.random.split(key)
        lo, hi = self.goal_speed_range
        r = jax.random.uniform(k_r, (n,), minval=lo, maxval=hi)
        th = jax.random.uniform(k_th, (n,), minval=0.0, maxval=2 * jnp.pi)
        goal = jnp.stack([r * jnp.cos(th), r * jnp.sin(th)], axis=-1)
        return PointMassTask(goal_velocity=goal, friction=jnp.ones((n,)))

    def reset(self, key: jax.Array, task: PointMassTask) -> EnvState:
        pos = jax.random.uniform(key, (2,), minval=-self.init_noise, maxval=self.init_noise)
        zero = jnp.zeros(())
        return EnvState(
            obs=pos,
            reward=zero,
            terminated=jnp.zeros((), bool),
            truncated=jnp.zeros((), bool),
            t=jnp.zeros((), jnp.int32),
            physics=pos,
            velocity=jnp.zeros((2,)),
        )

    def reward(self, velocity: jax.Array, action: jax.Array, task: PointMassTask) -> jax.Array:
        """``−‖v − v_g‖ − c‖a‖²`` on the clipped action."""
        return -jnp.linalg.norm(velocity - task.goal_velocity, axis=-1) - self.control_cost * (
            jnp.sum(action**2, axis=-1)
        )

    def step(self, state: EnvState, action: jax.Array, task: PointMassTask) -> EnvState:
        a = jnp.clip(action, -self.action_bound, self.action_bound)
        velocity = task.friction * a
        pos = state.physics + velocity
        t = state.t + 1
        return EnvState(
            obs=pos,
            reward=self.reward(velocity, a, task),
            terminated=jnp.zeros((), bool),
            truncated=t >= self.episode_length,
            t=t,
            physics=pos,
            velocity=velocity,
        )

    def reward_model(self, obs: jax.Array, action: jax.Array, task: PointMassTask):
        """``(r, s')`` of taking ``action`` in ``obs`` (``[..., 2]``): the observation is the
        whole state, so the true reward is a function of (s, a) through the dynamics — the
        form AIRL's g(s, a) has (EPIC's ground truth, ``metairl_jax.epic``)."""
        a = jnp.clip(action, -self.action_bound, self.action_bound)
        velocity = task.friction[..., None] * a
        return self.reward(velocity, a, task), obs + velocity

    def optimal_action(self, task: PointMassTask) -> jax.Array:
        """The analytic per-step optimum (constant: the reward ignores position)."""
        g = jnp.linalg.norm(task.goal_velocity, axis=-1, keepdims=True)
        kappa = task.friction[..., None]
        m = jnp.minimum(g / kappa, kappa / (2 * self.control_cost))
        return task.goal_velocity / jnp.maximum(g, 1e-12) * m

    def optimal_loss(self, task: PointMassTask) -> jax.Array:
        """Loss (minus return) of the optimal policy over one episode."""
        a = self.optimal_action(task)
        return -self.episode_length * self.reward(task.friction[..., None] * a, a, task)

    def zero_action_loss(self, task: PointMassTask) -> jax.Array:
        return self.episode_length * jnp.linalg.norm(task.goal_velocity, axis=-1)


@dataclasses.dataclass(frozen=True)
class PointMassFriction(PointMass):
    """Friction PointMass: v_g fixed, tasks differ in κ (inferable from dynamics alone)."""

    name: str = "point_mass_friction"
    goal: tuple[float, float] = (0.5, 0.0)
    friction_range: tuple[float, float] = (0.1, 1.0)

    def __post_init__(self):
        lo, hi = self.friction_range
        if not (0.0 < lo <= hi <= 1.0):
            raise ValueError(
                f"friction range ({lo}, {hi}) must satisfy 0 < low <= high <= 1: "
                "κ multiplies the action, so κ <= 0 stops the mass and κ > 1 is not friction"
            )
        g = float(jnp.linalg.norm(jnp.asarray(self.goal)))
        if g / lo > self.action_bound:
            raise ValueError(
                f"the optimum a = v_g/κ = {g / lo:.3g} at κ = {lo} exceeds the action bound "
                f"{self.action_bound}; raise the low end of the friction range"
            )

    def sample_tasks(self, key: jax.Array, n: int) -> PointMassTask:
        lo, hi = self.friction_range
        kappa = jax.random.uniform(key, (n,), minval=lo, maxval=hi)
        goal = jnp.broadcast_to(jnp.asarray(self.goal, jnp.float32), (n, 2))
        return PointMassTask(goal_velocity=goal, friction=kappa)
