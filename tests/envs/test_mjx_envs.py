"""MJX locomotion envs on the CPU: small batches, short scans."""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from metairl_jax.envs import make
from metairl_jax.envs.mjx_vel import VelTask

ENVS = ["half_cheetah_vel", "ant_vel"]


@pytest.fixture(scope="module", params=ENVS)
def env(request):
    return make(request.param)


@pytest.fixture(scope="module")
def jitted(env):
    return jax.jit(env.reset), jax.jit(env.step)


def test_shapes_and_task_distribution(env, jitted):
    reset, step = jitted
    tasks = env.sample_tasks(jax.random.PRNGKey(0), 200)
    lo, hi = env.goal_range
    assert float(tasks.goal_velocity.min()) >= lo and float(tasks.goal_velocity.max()) <= hi
    task = VelTask(jnp.asarray(1.0))
    s = reset(jax.random.PRNGKey(1), task)
    assert s.obs.shape == (env.observation_size,)
    s2 = step(s, jnp.zeros(env.action_size), task)
    assert s2.obs.shape == (env.observation_size,) and s2.reward.shape == ()
    assert int(s2.t) == 1 and not bool(s2.terminated)


def test_velocity_is_delta_x_over_dt_and_reward_formula(env, jitted):
    reset, step = jitted
    task = VelTask(jnp.asarray(0.7))
    s = reset(jax.random.PRNGKey(2), task)
    a = jnp.linspace(-1.5, 1.5, env.action_size)  # out-of-range entries are clipped
    s2 = step(s, a, task)
    v = (s2.physics.qpos[0] - s.physics.qpos[0]) / env.dt
    np.testing.assert_allclose(s2.velocity, v, rtol=1e-5)
    ac = np.asarray(a) if env.raw_action_cost else np.clip(np.asarray(a), -1, 1)
    expect = -abs(float(v) - 0.7) - env.ctrl_cost * float((ac**2).sum())
    if env.contact_cost:
        cf = np.clip(np.asarray(s2.obs[-14 * 6 :]), -1, 1)  # obs ends with clip(cfrc_ext)
        expect -= env.contact_cost * float((cf**2).sum())
    np.testing.assert_allclose(s2.reward, expect, rtol=1e-5, atol=1e-6)


def _one_step_and_open_loop(env, step, s, task, n=20):
    """qpos errors against C MuJoCo over ``n`` env steps of random controls: restarted from
    MJX's state and solver warm start each step, and open loop."""
    m = env.mj_model
    d_one, d_open = mujoco.MjData(m), mujoco.MjData(m)
    d_open.qpos[:] = np.asarray(s.physics.qpos)
    d_open.qvel[:] = np.asarray(s.physics.qvel)
    ctrls = np.asarray(
        jax.random.uniform(jax.random.PRNGKey(4), (n, env.action_size), minval=-1, maxval=1)
    )
    one_step, open_loop = [], []
    for c in ctrls:
        d_one.qpos[:] = np.asarray(s.physics.qpos)
        d_one.qvel[:] = np.asarray(s.physics.qvel)
        d_one.qacc_warmstart[:] = np.asarray(s.physics.qacc_warmstart)
        s = step(s, jnp.asarray(c), task)
        d_one.ctrl[:] = c
        d_open.ctrl[:] = c
        for _ in range(env.frame_skip):
            mujoco.mj_step(m, d_one)
            mujoco.mj_step(m, d_open)
        one_step.append(np.abs(np.asarray(s.physics.qpos) - d_one.qpos).max())
        open_loop.append(np.abs(np.asarray(s.physics.qpos) - d_open.qpos).max())
    return one_step, open_loop


def test_mjx_matches_mujoco_for_20_steps(env, jitted):
    """MJX against C MuJoCo on the same model, solver settings and controls, for 20 env steps
    (100 physics steps).

    Stated tolerance: (a) one-step agreement to 1e-4 in qpos on at least 18 of the 20 steps;
    (b) the open-loop trajectories agree to 2e-3 for 10 steps (HalfCheetahVel; AntVel's feet
    model too, `python -m pytest -m slow`). inverse_rl's Ant, whose leg capsules and joint
    limits meet the floor together, exits the 4-iteration Newton solve elsewhere than C MuJoCo
    on some steps (even in float64), so its one-step bound is 1e-2 and 1e-4 on 8 of 20 steps;
    its physics check is statistical (benchmarks/model_variants.py: MJX's |v| against native
    MuJoCo's, within 5 %).
    """
    reset, step = jitted
    task = VelTask(jnp.asarray(1.0))
    s = reset(jax.random.PRNGKey(3), task)
    one_step, open_loop = _one_step_and_open_loop(env, step, s, task)
    if env.name == "ant_vel":
        assert max(one_step) <= 1e-2 and sum(e <= 1e-4 for e in one_step) >= 8, one_step
    else:
        assert sum(e <= 1e-4 for e in one_step) >= 18, one_step
        assert max(open_loop[:10]) <= 2e-3, open_loop


@pytest.mark.slow  # two more MJX compiles (~25 s); the default models' check runs in CI
def test_ant_feet_model_matches_mujoco_strictly():
    """Where only the four foot spheres touch the floor, MJX follows C MuJoCo to 1e-4 a step."""
    feet, task = make("ant_vel", model="feet"), VelTask(jnp.asarray(1.0))
    s = jax.jit(feet.reset)(jax.random.PRNGKey(3), task)
    one_step, open_loop = _one_step_and_open_loop(feet, jax.jit(feet.step), s, task)
    assert sum(e <= 1e-4 for e in one_step) >= 18, one_step
    assert max(open_loop[:10]) <= 2e-3, open_loop


def test_native_replay_of_the_model_check_gives_mjxs_velocities():
    """benchmarks/model_variants.py replays MJX's initial states and clipped actions in native
    MuJoCo: before the trajectories part, the velocities it reads agree with MJX's."""
    from benchmarks.model_variants import mjx_rollout, native_velocities

    env = make("ant_vel", model="feet")
    fn, args = mjx_rollout(env, 2, jax.random.PRNGKey(1))
    qpos, qvel, acts, v = (np.asarray(x) for x in fn(*args))
    native = native_velocities(env, qpos, qvel, acts)
    assert native.shape == v.shape == (2, env.episode_length)
    np.testing.assert_allclose(native[:, :5], v[:, :5], atol=2e-3)
    assert np.abs(native - v).max() > 0  # float64 against float32: not the same numbers


# Slow on 2 CPU cores (~40 s per env, MJX compiles of the vmapped and the single step); the
# vmap-over-tasks property runs in CI on the PointMass envs (tests/envs/test_envs.py).
@pytest.mark.slow
def test_vmapped_tasks_equal_looped(env, jitted):
    reset, step = jitted
    tasks = VelTask(jnp.array([0.0, 1.0, 2.5]))
    keys = jax.random.split(jax.random.PRNGKey(5), 3)
    a = jnp.full((3, env.action_size), 0.5)
    s = jax.jit(jax.vmap(env.reset))(keys, tasks)
    s2 = jax.jit(jax.vmap(env.step))(s, a, tasks)
    for i in range(3):
        ti = VelTask(tasks.goal_velocity[i])
        si2 = step(reset(keys[i], ti), a[i], ti)
        np.testing.assert_allclose(s2.reward[i], si2.reward, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(s2.obs[i], si2.obs, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("model", ["inverse_rl", "feet"])
def test_custom_ant_model(model):
    """Both Ant XMLs: gear 30, friction (1.5, 0.5, 0.5), the 111-D observation's 14 bodies.
    inverse_rl's has its six eye and brow capsules of density 5 (3.5 % of the torso's mass) and
    no foot spheres; the feet model's two eyes are light."""
    m = make("ant_vel", model=model).mj_model
    gears = m.actuator_gear[:, 0]
    assert np.allclose(gears, 30.0) and m.nbody == 14
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(m.ngeom)]
    torso = names.index("torso_geom")
    np.testing.assert_allclose(m.geom_friction[torso], [1.5, 0.5, 0.5])
    assert m.opt.iterations == 4 and m.opt.ls_iterations == 4
    if model == "inverse_rl":
        eyes = [n for n in names if n.startswith(("eye", "brow"))]
        assert len(eyes) == 6 and not any(n.endswith("_foot") for n in names)
        # inertiafromgeom: the torso body's mass is the sphere's plus the eyes'
        sphere = 5.0 * 4 / 3 * np.pi * 0.25**3
        assert m.body_mass[1] / sphere - 1 == pytest.approx(0.035, abs=0.005)
    else:
        assert "left_eye" in names and "right_eye" in names
        assert sum(n.endswith("_foot") for n in names) == 4


def test_inverse_rl_ant_options():
    """The CustomAnt options: RK4, every body geom colliding with the floor (feet alone in the
    XML), and the −1 flip penalty below torso height 0.2 (none when upright)."""
    plain = make("ant_vel", model="feet").mj_model
    assert plain.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert int((plain.geom_contype == 1).sum()) == 4
    env = make("ant_vel", model="inverse_rl")
    assert env.model == "inverse_rl" and env.raw_action_cost
    m = env.mj_model
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    body = m.geom_bodyid > 0  # every body geom meets the floor, none meets another
    assert (m.geom_contype[body] == 1).all() and (m.geom_conaffinity[body] == 0).all()
    assert m.geom_conaffinity[0] == 1
    with pytest.raises(ValueError, match="euler, rk4"):
        _ = make("ant_vel", integrator="verlet").mj_model
    task = VelTask(jnp.asarray(1.0))
    d = jax.jit(env.reset)(jax.random.PRNGKey(0), task).physics
    a, v = jnp.zeros(8), jnp.asarray(1.0)
    upright = float(env.reward(v, a, d, task))
    flipped = float(env.reward(v, a, d.replace(qpos=d.qpos.at[2].set(0.1)), task))
    assert float(d.qpos[2]) > 0.2 and flipped == pytest.approx(upright - 1.0)


def test_diverged_physics_terminates_and_stays_finite(env, jitted):
    reset, step = jitted
    task = VelTask(jnp.asarray(1.0))
    s = reset(jax.random.PRNGKey(6), task)
    wild = s.replace(physics=s.physics.replace(qvel=s.physics.qvel.at[:].set(1e4)))
    s2 = step(wild, jnp.zeros(env.action_size), task)
    assert bool(s2.terminated)
    assert bool(jnp.isfinite(s2.obs).all()) and bool(jnp.isfinite(s2.reward))
    assert not bool(step(s, jnp.zeros(env.action_size), task).terminated)


def test_expert_quality_without_an_optimum_is_the_zero_action_fraction():
    """MJX envs have no analytic optimum, so the experts are their own reference (score 1 by
    definition; a near-zero-action expert made it 0/0): the log gives loss / zero-action."""
    from metairl_jax.protocol import expert_quality

    loss, zero = np.array([[3.0, 20.0, 9.6]]), np.array([30.0, 200.0, 9.6])
    phrase = expert_quality(make("half_cheetah_vel"), loss, zero, loss[0])
    assert phrase == (
        "loss / zero-action loss median 0.100, max 1.000; on 1 of 3 tasks the experts are "
        "within 5% of the zero action, so normalised scores there are not meaningful "
        "(train the experts longer)"
    )
    good = expert_quality(make("half_cheetah_vel"), loss[:, :2], zero[:2], loss[0, :2])
    assert good == "loss / zero-action loss median 0.100, max 0.100"
    pm = make("point_mass")
    assert expert_quality(pm, np.array([2.0]), np.array([10.0]), np.array([0.0])).startswith(
        "normalised score min 0.800"
    )


@pytest.mark.parametrize("preset", ["gpu", "paper"])
def test_mjx_presets_fill_their_adaptation_budget(env, preset):
    """Test-time AIRL runs whole ``eval_every`` blocks: the gpu preset's 20 iterations and the
    paper's 100 (≤ 1e6 steps) must come out for both envs, whose episodes differ (AntVel's
    384,000 steps once gave only 10)."""
    from experiments.pipeline import check_adaptation_budget
    from metairl_jax import algorithms
    from metairl_jax.protocol import preset as get_preset

    ALL_ALGOS = algorithms.names()

    cfg = get_preset(preset, env.name)
    notes = check_adaptation_budget(cfg, env, ALL_ALGOS)
    for algo in ALL_ALGOS:
        n = algorithms.make_budget(algorithms.get(algo), cfg.meta, env).adapt_iterations
        assert n == {"gpu": 20, "paper": 100}[preset], (algo, n)
    assert cfg.meta.adapt_timesteps <= 1_000_000
    # the gpu preset's budget is whole blocks; the paper's 1e6 is a cap (100 of ~104 iterations)
    assert (notes == []) == (preset == "gpu"), notes
    # a budget that is not is run rounded down, and the run's log says so
    odd = dataclasses.replace(cfg, meta=dataclasses.replace(cfg.meta, adapt_timesteps=384_000))
    per_iter = algorithms.airl_config_for(algorithms.get("airl"), cfg.meta).steps_per_iteration(env)
    whole = 384_000 // per_iter // cfg.meta.eval_every * cfg.meta.eval_every * per_iter
    notes = check_adaptation_budget(odd, env, ("airl",))
    if whole == 384_000:
        assert notes == []
    else:
        assert notes == [
            f"airl: meta.adapt_timesteps=384,000 rounds down to {whole:,} steps "
            f"({whole // per_iter} AIRL iterations of {per_iter:,} steps in whole blocks of "
            f"meta.eval_every={cfg.meta.eval_every})"
        ]


@pytest.mark.slow  # ~37 s on 2 CPU cores: a compile-time guard, run with -m slow
def test_zero_action_loss_is_one_compiled_program():
    """The zero-action loss (each run's score bound) equals the return of zero actions stepped
    one by one, and is one compiled program: run op by op it cost 43 s per run for 13
    HalfCheetah tasks on the 2-core CPU."""
    from metairl_jax.envs.mjx_vel import HalfCheetahVel

    env = HalfCheetahVel(episode_length=4)
    goals = jnp.asarray([0.3, 1.7])
    z = env.zero_action_loss(VelTask(goals))
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    s, ret = reset(jax.random.PRNGKey(0), VelTask(goals[1])), 0.0
    for _ in range(env.episode_length):
        s = step(s, jnp.zeros(env.action_size), VelTask(goals[1]))
        ret += float(s.reward)
    np.testing.assert_allclose(float(z[1]), -ret, rtol=1e-5)
    assert env.zero_action_loss(VelTask(jnp.asarray([0.1, 0.2]))).shape == (2,)
    assert env._zero_action_losses._cache_size() == 1  # compiled once, not re-traced


def _contact_term(env, s, task):
    """The AntVel reward's contact part, −contact_cost·Σclip(cfrc_ext)², read off the reward
    (velocity = goal and zero action make every other term 0)."""
    return -float(env.reward(task.goal_velocity, jnp.zeros(env.action_size), s.physics, task))


def test_ant_contact_cost_against_forces_computed_by_mujoco():
    """The contact cost uses the external (contact) forces on the bodies: checked against
    C MuJoCo's own cfrc_ext of the same state (mj_forward + mj_rnePostConstraint), not against
    the observation; zero with the ant in the air, non-zero with its feet on the floor."""
    env = make("ant_vel")
    task = VelTask(jnp.asarray(0.5))
    step = jax.jit(env.step)
    s = jax.jit(env.reset)(jax.random.PRNGKey(0), task)
    m = env.mj_model

    def mujoco_cost(state):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = np.asarray(state.physics.qpos), np.asarray(state.physics.qvel)
        mujoco.mj_forward(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        return env.contact_cost * float(np.sum(np.clip(d.cfrc_ext, -1, 1) ** 2)), d.ncon

    # in the air: torso lifted 2 m, nothing touches the floor
    air = s.replace(physics=s.physics.replace(qpos=s.physics.qpos.at[2].add(2.0)))
    air = step(air, jnp.zeros(env.action_size), task)
    cost, ncon = mujoco_cost(air)
    assert ncon == 0 and cost == 0.0 and _contact_term(env, air, task) == 0.0
    # standing: let it settle on its feet for 30 env steps
    for _ in range(30):
        s = step(s, jnp.zeros(env.action_size), task)
    cost, ncon = mujoco_cost(s)
    assert ncon >= 1 and cost > 0
    np.testing.assert_allclose(_contact_term(env, s, task), cost, rtol=0.05)


def test_named_models_are_the_lineages():
    """HalfCheetahVel's default is gym's model (every geom meets the floor; brax's XML lets the
    torso and shins through) and AntVel's is inverse_rl's; options set by hand name no model."""
    from metairl_jax.envs.models import DEFAULT_MODEL, MODELS

    names = lambda m: [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) for i in range(m.ngeom)]  # noqa: E731
    gym, brax = make("half_cheetah_vel"), make("half_cheetah_vel", model="brax")
    assert gym.model == DEFAULT_MODEL["half_cheetah_vel"] == "gym"
    body = gym.mj_model.geom_bodyid > 0
    assert (gym.mj_model.geom_contype[body] == 1).all()
    passing = {
        n for n, c in zip(names(brax.mj_model), brax.mj_model.geom_contype, strict=True) if c == 0
    }
    assert passing == {"floor", "torso", "bshin", "fshin"}
    ant = make("ant_vel")
    assert ant.model == DEFAULT_MODEL["ant_vel"] and ant.model in MODELS["ant_vel"]
    assert make("ant_vel", integrator="euler").model == ""
    with pytest.raises(ValueError, match="unknown model 'mujoco'; valid: gym, brax"):
        make("half_cheetah_vel", model="mujoco")


def test_control_cost_on_the_raw_action_in_inverse_rls_ant(env, jitted):
    """inverse_rl charges 0.01‖a‖² on the policy's action before the simulator clips it: an
    action of 3 costs 9× one of 1, with the same physics; gym's cheetah charges both alike."""
    reset, step = jitted
    task = VelTask(jnp.asarray(1.0))
    s = reset(jax.random.PRNGKey(0), task)
    one = step(s, jnp.ones(env.action_size), task)
    three = step(s, 3 * jnp.ones(env.action_size), task)
    np.testing.assert_allclose(one.physics.qpos, three.physics.qpos)
    zero = jnp.zeros(env.action_size)

    def cost(st):
        return float(env.reward(st.velocity, zero, st.physics, task) - st.reward)

    assert env.raw_action_cost == (env.name == "ant_vel")
    ratio = 9.0 if env.raw_action_cost else 1.0
    assert cost(three) == pytest.approx(ratio * cost(one), rel=1e-4)
    assert cost(one) == pytest.approx(env.ctrl_cost * env.action_size, rel=1e-4)


def test_an_mjx_env_lowers_cholesky_to_xla_s_op_on_the_cpu():
    """After an MJX env is built, Cholesky compiles for the CPU to XLA's own op, not to
    LAPACK's potrf kernel, which stopped a 1,000-episode rollout for good (envs/cpu_linalg.py)."""
    make("half_cheetah_vel")
    x = jnp.eye(3)[None].repeat(4, 0)
    text = jax.jit(jnp.linalg.cholesky).lower(x).as_text()
    assert "stablehlo.cholesky" in text and "potrf" not in text
    np.testing.assert_allclose(jax.jit(jnp.linalg.cholesky)(4.0 * x), 2.0 * x)


_BIG_ROLLOUT = """
import jax
jax.config.update("jax_num_cpu_devices", 1)
from metairl_jax.envs import make
from metairl_jax.expert import expert_policy
from metairl_jax.protocol.experts import expert_demos
from metairl_jax.protocol.presets import preset
cfg, env = preset("paper", "half_cheetah_vel"), make("half_cheetah_vel")
tasks = env.sample_tasks(jax.random.PRNGKey(0), 10)
pv = jax.vmap(expert_policy(cfg.expert, env).init)(jax.random.split(jax.random.PRNGKey(1), 10))
print(expert_demos(cfg, env, pv, tasks, 100, jax.random.PRNGKey(2)).obs.shape)
"""


@pytest.mark.slow  # an MJX compile and 150,000 CPU env steps, ~1.5 min
def test_a_thousand_episode_rollout_on_one_cpu_device_finishes():
    """10 tasks × 100 demos of HalfCheetahVel in one vmapped program: with LAPACK's Cholesky
    it stopped, idle, on every try on a 2-core machine; it must finish."""
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-c", _BIG_ROLLOUT], capture_output=True, text=True, timeout=600
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "(10, 100, 150, 17)" in r.stdout
