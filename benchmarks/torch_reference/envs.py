"""gymnasium versions of our envs with the same dynamics, rewards and task parameters.

``PointMassGym`` mirrors ``envs.point_mass.PointMass``/``PointMassFriction`` step for step
(``tests/benchmarks/test_torch_reference.py`` compares every observation and reward);
``HalfCheetahVelGym`` wraps gymnasium's MuJoCo HalfCheetah-v4 with our HalfCheetahVel reward.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class PointMassGym(gym.Env):
    """x' = x + κ·clip(a, −A, A); r = −‖κa − v_g‖ − c‖a‖²; 100 steps, truncation only."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        goal_velocity,
        friction: float = 1.0,
        episode_length: int = 100,
        control_cost: float = 0.01,
        action_bound: float = 10.0,
        init_noise: float = 0.1,
    ):
        self.goal = np.asarray(goal_velocity, np.float32)
        self.friction = np.float32(friction)
        self.episode_length = episode_length
        self.control_cost = np.float32(control_cost)
        self.action_bound = np.float32(action_bound)
        self.init_noise = init_noise
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.action_space = gym.spaces.Box(-action_bound, action_bound, (2,), np.float32)
        self.pos = np.zeros(2, np.float32)
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        n = self.init_noise
        self.pos = self.np_random.uniform(-n, n, 2).astype(np.float32)
        self.t = 0
        return self.pos.copy(), {}

    def set_state(self, pos) -> None:
        """Puts the mass at ``pos`` (tests start both implementations from one state)."""
        self.pos = np.asarray(pos, np.float32).copy()

    def step(self, action):
        a = np.clip(np.asarray(action, np.float32), -self.action_bound, self.action_bound)
        velocity = self.friction * a
        self.pos = (self.pos + velocity).astype(np.float32)
        self.t += 1
        reward = -np.linalg.norm(velocity - self.goal) - self.control_cost * np.sum(a * a)
        truncated = self.t >= self.episode_length
        return self.pos.copy(), float(reward), False, truncated, {}


class HalfCheetahVelGym(gym.Wrapper):
    """gymnasium HalfCheetah-v4 with r = −|v_x − v_g| − 0.05‖a‖² and 150-step episodes.

    Its physics is gymnasium's own model and solver (the native MuJoCo the torch user has),
    not our MJX settings; the task and reward are the same.
    """

    def __init__(self, goal_velocity: float, episode_length: int = 150, ctrl_cost: float = 0.05):
        env = gym.make("HalfCheetah-v4", max_episode_steps=episode_length)
        super().__init__(env)
        self.goal = float(goal_velocity)
        self.ctrl_cost = ctrl_cost

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        a = np.clip(action, -1.0, 1.0)
        reward = -abs(info["x_velocity"] - self.goal) - self.ctrl_cost * float(np.sum(a * a))
        return obs, reward, terminated, truncated, info
