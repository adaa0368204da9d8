"""HalfCheetahVel and AntVel on MuJoCo MJX: goal-velocity locomotion tasks.

One compiled step serves every task: the goal velocity is an array leaf of the task and only
enters the reward. The velocity reported (and rewarded) is the achieved Δ(torso x)/dt over
the ``frame_skip`` physics steps of one env step.

  * HalfCheetahVel: gym's half-cheetah (brax's ``half_cheetah.xml`` with every geom colliding,
    as in gym's and rllab's model), obs = [qpos[1:], qvel] (17), 6-D action in [−1, 1],
    v_g ~ U(0, 2), reward −|v_x − v_g| − 0.05‖a‖², 150 steps.
  * AntVel: the AIRL paper's custom Ant (``assets/custom_ant.xml``: gear 30, friction
    (1.5, 0.5, 0.5), eye geoms), obs = [qpos[2:], qvel, clip(cfrc_ext, −1, 1)] (111), 8-D
    action, v_g ~ U(0, 3), reward −|v_x − v_g| − 0.01‖a‖² − 0.5e-3·Σclip(cfrc_ext, −1, 1)²
    (− 1 while flipped in inverse_rl's model), 200 steps, no early termination.

Each env has named models (``MODELS``; ``make(name, model=...)``): the lineage's, and the
variants measured against it. ``DEFAULT_MODEL`` is the one kept; docs/reports/fidelity.md ("The
MuJoCo models") gives each one's cost per step on the card and its physics check.

Solver settings: Newton with ``iterations=4, ls_iterations=4``, timestep 0.01, frame_skip 5
(dt = 0.05 s, gym's). Speed matters (shared/STACK.md measured 10× between brax's default
line search and ls_iterations=4), but one Newton iteration is too few: under random actions
it produced physically impossible velocities (``benchmarks/studies/mjx_solver.py``, 64 envs × one
episode: HalfCheetah max |v| 7.6 m/s vs 3.9 with 4 iterations, Ant 6.3 vs 1.9) that PPO
exploited, and the expert never learned. 4 iterations cost 2.3× on the CPU (13.2k → 5.6k
env steps/s, both envs) and 2.4× on an H100 (HalfCheetah, 8,192 envs). Initial state: init
qpos + U(−0.1, 0.1), qvel 0.1·N(0, 1), as gym.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from importlib import resources

import jax
import jax.numpy as jnp
import mujoco
from flax import struct
from mujoco import mjx

from .base import EnvState
from .cpu_linalg import use_xla_cholesky_on_cpu
from .models import options as model_options

ASSETS = os.path.join(os.path.dirname(__file__), "assets")


@struct.dataclass
class VelTask:
    goal_velocity: jax.Array  # [] forward goal velocity, m/s


def _cheetah_xml() -> str:
    return str(resources.files("brax.envs") / "assets" / "half_cheetah.xml")


@dataclasses.dataclass(frozen=True)
class MJXVelEnv:
    """A goal-velocity task family on an MJX model (see the module docstring)."""

    name: str
    xml_path: str
    observation_size: int
    action_size: int
    episode_length: int
    goal_range: tuple[float, float]
    ctrl_cost: float
    contact_cost: float = 0.0
    frame_skip: int = 5
    solver_iterations: int = 4
    ls_iterations: int = 4
    init_noise: float = 0.1
    obs_skip_qpos: int = 1  # cheetah drops x; ant drops x, y
    # Model options (see MODELS): RK4 instead of Euler, every body geom touching the floor (the
    # XML's contype otherwise), and a reward of −flip_cost while the torso is below flip_height.
    integrator: str = "euler"  # or "rk4"
    all_geoms_collide: bool = False
    flip_cost: float = 0.0
    flip_height: float = 0.2
    # inverse_rl (ant_env.py:216) charges the control cost on the policy's raw action; the
    # simulator clips it to ctrlrange either way.
    raw_action_cost: bool = False
    model: str = ""  # the MODELS entry these options came from ("" when set by hand)

    def __post_init__(self):
        use_xla_cholesky_on_cpu()  # before any of its programs compiles
        # Build the device model now, outside any trace: built lazily inside jit, its arrays
        # would be tracers that leak into the cache.
        self.mjx_model  # noqa: B018

    @functools.cached_property
    def mj_model(self) -> mujoco.MjModel:
        m = mujoco.MjModel.from_xml_path(self.xml_path)
        m.opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
        m.opt.iterations = self.solver_iterations
        m.opt.ls_iterations = self.ls_iterations
        integrators = {
            "euler": mujoco.mjtIntegrator.mjINT_EULER,
            "rk4": mujoco.mjtIntegrator.mjINT_RK4,
        }
        if self.integrator not in integrators:
            raise ValueError(f"integrator {self.integrator!r}; valid: {', '.join(integrators)}")
        m.opt.integrator = integrators[self.integrator]
        if self.all_geoms_collide:
            body_geoms = m.geom_bodyid > 0  # everything but the world's floor
            m.geom_contype[body_geoms] = 1
        return m

    @functools.cached_property
    def mjx_model(self):
        return mjx.put_model(self.mj_model)

    @property
    def dt(self) -> float:
        return self.frame_skip * float(self.mj_model.opt.timestep)

    def sample_tasks(self, key: jax.Array, n: int) -> VelTask:
        lo, hi = self.goal_range
        return VelTask(jax.random.uniform(key, (n,), minval=lo, maxval=hi))

    def _contact_forces(self, d) -> jax.Array:
        cfrc = getattr(d, "cfrc_ext", None)
        if cfrc is None:
            cfrc = d._impl.cfrc_ext
        return jnp.clip(cfrc, -1.0, 1.0)

    def _obs(self, d) -> jax.Array:
        parts = [d.qpos[self.obs_skip_qpos :], d.qvel]
        if self.contact_cost > 0:
            parts.append(self._contact_forces(d).reshape(-1))
        return jnp.concatenate(parts)

    def _state(self, d, reward, t, velocity, diverged=None) -> EnvState:
        return EnvState(
            obs=jnp.nan_to_num(self._obs(d), nan=0.0, posinf=0.0, neginf=0.0),
            reward=reward,
            terminated=jnp.zeros((), bool) if diverged is None else diverged,
            truncated=t >= self.episode_length,
            t=t,
            physics=d,
            velocity=velocity,
        )

    def reset(self, key: jax.Array, task: VelTask) -> EnvState:
        m = self.mjx_model
        k1, k2 = jax.random.split(key)
        qpos = jnp.asarray(self.mj_model.qpos0) + jax.random.uniform(
            k1, (self.mj_model.nq,), minval=-self.init_noise, maxval=self.init_noise
        )
        qvel = self.init_noise * jax.random.normal(k2, (self.mj_model.nv,))
        d = mjx.make_data(m).replace(qpos=qpos, qvel=qvel)
        d = mjx.forward(m, d)
        if self.contact_cost > 0:
            d = mjx.rne_postconstraint(m, d)
        return self._state(d, jnp.zeros(()), jnp.zeros((), jnp.int32), jnp.zeros(()))

    def physics_step(self, d, ctrl):
        """``frame_skip`` MJX steps with the control held."""
        m = self.mjx_model
        d = d.replace(ctrl=ctrl)
        d = jax.lax.fori_loop(0, self.frame_skip, lambda _, x: mjx.step(m, x), d)
        if self.contact_cost > 0:
            d = mjx.rne_postconstraint(m, d)
        return d

    def reward(self, velocity, action, d, task: VelTask) -> jax.Array:
        """``action``: the policy's raw action when ``raw_action_cost``, else the clipped one."""
        r = -jnp.abs(velocity - task.goal_velocity) - self.ctrl_cost * jnp.sum(action**2)
        if self.contact_cost > 0:
            r = r - self.contact_cost * jnp.sum(self._contact_forces(d) ** 2)
        if self.flip_cost > 0:
            r = r - self.flip_cost * (d.qpos[2] < self.flip_height)
        return r

    def step(self, state: EnvState, action: jax.Array, task: VelTask) -> EnvState:
        a = jnp.clip(action, -1.0, 1.0)
        d0 = state.physics
        d = self.physics_step(d0, a)
        # With one Newton iteration a rare state among thousands of parallel envs can blow up
        # (seen on the GPU at 4,096 envs). Such a step keeps the previous physics, pays the
        # zero-velocity reward and ends the episode as terminated, so auto-reset replaces it
        # and no NaN reaches the observation statistics or the losses.
        ok = jnp.all(jnp.isfinite(d.qpos)) & jnp.all(jnp.isfinite(d.qvel))
        ok = ok & (jnp.max(jnp.abs(d.qvel)) < 1e3)
        d = jax.tree.map(lambda new, old: jnp.where(ok, new, old), d, d0)
        velocity = jnp.where(ok, (d.qpos[0] - d0.qpos[0]) / self.dt, 0.0)
        reward = self.reward(velocity, action if self.raw_action_cost else a, d, task)
        return self._state(d, reward, state.t + 1, velocity, diverged=~ok)

    def zero_action_loss(self, task: VelTask) -> jax.Array:
        """Loss of the zero action over one episode (simulated, fixed initial-state key)."""
        g = jnp.asarray(task.goal_velocity)
        return self._zero_action_losses(g.reshape(-1)).reshape(g.shape)

    @functools.cached_property
    def _zero_action_losses(self):
        # Compiled once per env: op by op, the MJX reset and the scan's setup cost more than
        # compiling them, and every run that rolls out demos calls this.
        def one(goal):
            t = VelTask(goal)
            s = self.reset(jax.random.PRNGKey(0), t)

            def body(s, _):
                s = self.step(s, jnp.zeros(self.action_size), t)
                return s, s.reward

            _, r = jax.lax.scan(body, s, None, length=self.episode_length)
            return -r.sum()

        return jax.jit(jax.vmap(one))


_MODEL_FIELDS = {
    "xml_path",
    "integrator",
    "all_geoms_collide",
    "flip_cost",
    "flip_height",
    "raw_action_cost",
}


def _with_model(name: str, base: dict, model: str | None, kw: dict) -> MJXVelEnv:
    model, opts = model_options(name, model)
    if "xml" in opts:
        opts["xml_path"] = os.path.join(ASSETS, opts.pop("xml"))
    label = "" if _MODEL_FIELDS & kw.keys() else model  # options set by hand name no model
    return MJXVelEnv(**{**base, **opts, "model": label, **kw})


def HalfCheetahVel(model: str | None = None, **kw) -> MJXVelEnv:  # noqa: N802 (a constructor)
    base = dict(
        name="half_cheetah_vel",
        xml_path=_cheetah_xml(),
        observation_size=17,
        action_size=6,
        episode_length=150,
        goal_range=(0.0, 2.0),
        ctrl_cost=0.05,
        obs_skip_qpos=1,
    )
    return _with_model("half_cheetah_vel", base, model, kw)


def AntVel(model: str | None = None, **kw) -> MJXVelEnv:  # noqa: N802
    base = dict(
        name="ant_vel",
        xml_path=os.path.join(ASSETS, "custom_ant.xml"),
        observation_size=111,
        action_size=8,
        episode_length=200,
        goal_range=(0.0, 3.0),
        ctrl_cost=0.01,
        contact_cost=0.5e-3,
        obs_skip_qpos=2,
    )
    return _with_model("ant_vel", base, model, kw)
