import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import optimal_demos, take
from metairl_jax.envs import auto_reset_step, make, names
from metairl_jax.envs.point_mass import PointMassTask


def test_registry_lists_and_rejects(point_mass):
    assert {"point_mass", "point_mass_friction"} <= set(names())
    assert make("point_mass").name == "point_mass"
    with pytest.raises(ValueError, match="unknown env 'nope'; valid envs: point_mass"):
        make("nope")


def test_point_mass_step_hand_worked(point_mass):
    task = PointMassTask(goal_velocity=jnp.array([0.6, -0.8]), friction=jnp.array(1.0))
    s = point_mass.reset(jax.random.PRNGKey(0), task)
    s = s.replace(obs=jnp.array([1.0, 2.0]), physics=jnp.array([1.0, 2.0]))
    s2 = point_mass.step(s, jnp.array([0.3, 0.4]), task)
    np.testing.assert_allclose(s2.obs, [1.3, 2.4], atol=1e-6)
    np.testing.assert_allclose(s2.velocity, [0.3, 0.4], atol=1e-6)
    # −‖(0.3, 0.4) − (0.6, −0.8)‖ − 0.01·(0.09 + 0.16) = −‖(−0.3, 1.2)‖ − 0.0025
    np.testing.assert_allclose(s2.reward, -np.sqrt(0.09 + 1.44) - 0.0025, atol=1e-6)
    assert int(s2.t) == 1 and not bool(s2.terminated) and not bool(s2.truncated)


def test_friction_step_hand_worked(friction):
    task = PointMassTask(goal_velocity=jnp.array([0.5, 0.0]), friction=jnp.array(0.25))
    s = friction.reset(jax.random.PRNGKey(0), task)
    x0 = s.obs
    s2 = friction.step(s, jnp.array([2.0, 1.0]), task)
    np.testing.assert_allclose(s2.obs - x0, [0.5, 0.25], atol=1e-6)  # x' = x + κa
    np.testing.assert_allclose(s2.reward, -0.25 - 0.01 * 5.0, atol=1e-6)


def test_action_clipped_to_bound(point_mass, pm_tasks):
    task = take(pm_tasks, 0)
    s = point_mass.reset(jax.random.PRNGKey(0), task)
    s2 = point_mass.step(s, jnp.array([100.0, -100.0]), task)
    np.testing.assert_allclose(s2.velocity, [10.0, -10.0])


def test_truncation_not_termination(point_mass, pm_tasks):
    task = take(pm_tasks, 0)
    s = point_mass.reset(jax.random.PRNGKey(0), task)
    for _ in range(point_mass.episode_length):
        s = point_mass.step(s, jnp.zeros(2), task)
    assert bool(s.truncated) and not bool(s.terminated) and bool(s.done)


@pytest.mark.parametrize("env_name", ["point_mass", "point_mass_friction"])
def test_analytic_optimum_matches_rollout_and_beats_perturbations(env_name):
    env = make(env_name)
    tasks = env.sample_tasks(jax.random.PRNGKey(1), 6)
    for i in range(6):
        task = take(tasks, i)
        d = optimal_demos(env, task, jax.random.PRNGKey(i), 1)
        # Re-run the demo's actions to get the return.
        a = env.optimal_action(task)
        s = env.reset(jax.random.PRNGKey(0), task)
        ret = 0.0
        for _ in range(env.episode_length):
            s = env.step(s, a, task)
            ret += float(s.reward)
        np.testing.assert_allclose(-ret, env.optimal_loss(task), rtol=1e-4)
        assert d.action.shape == (1, env.episode_length, 2)
        for eps in ([0.05, 0.0], [0.0, -0.05], [-0.03, 0.03]):
            r_opt = env.reward(task.friction * a, a, task)
            b = a + jnp.asarray(eps)
            assert float(env.reward(task.friction * b, b, task)) < float(r_opt)


def test_zero_action_loss(point_mass, pm_tasks):
    task = take(pm_tasks, 2)
    s = point_mass.reset(jax.random.PRNGKey(0), task)
    ret = 0.0
    for _ in range(point_mass.episode_length):
        s = point_mass.step(s, jnp.zeros(2), task)
        ret += float(s.reward)
    np.testing.assert_allclose(-ret, point_mass.zero_action_loss(task), rtol=1e-5)


def test_task_distributions(point_mass, friction):
    t = point_mass.sample_tasks(jax.random.PRNGKey(0), 500)
    speed = jnp.linalg.norm(t.goal_velocity, axis=-1)
    assert float(speed.min()) >= 0.5 and float(speed.max()) <= 1.0
    assert np.allclose(t.friction, 1.0)
    f = friction.sample_tasks(jax.random.PRNGKey(0), 500)
    assert float(f.friction.min()) >= 0.1 and float(f.friction.max()) <= 1.0
    assert np.allclose(f.goal_velocity, [0.5, 0.0])
    # the optimum v_g/κ is feasible inside the action bound for every sampled κ
    assert float(jnp.abs(friction.optimal_action(f)).max()) <= friction.action_bound


@pytest.mark.parametrize("bad", [(0.0, 1.0), (-0.1, 0.5), (0.5, 1.2), (0.8, 0.3)])
def test_bad_friction_range_rejected(bad):
    with pytest.raises(ValueError, match="friction range"):
        make("point_mass_friction", friction_range=bad)


def test_vmap_over_tasks_equals_loop(friction):
    tasks = friction.sample_tasks(jax.random.PRNGKey(3), 5)
    keys = jax.random.split(jax.random.PRNGKey(4), 5)
    actions = jax.random.normal(jax.random.PRNGKey(5), (5, 2))
    s = jax.vmap(friction.reset)(keys, tasks)
    s2 = jax.vmap(friction.step)(s, actions, tasks)
    for i in range(5):
        si = friction.reset(keys[i], take(tasks, i))
        si2 = friction.step(si, actions[i], take(tasks, i))
        np.testing.assert_allclose(s2.obs[i], si2.obs, rtol=1e-6)
        np.testing.assert_allclose(s2.reward[i], si2.reward, rtol=1e-6)


def test_jit_equals_no_jit(point_mass, pm_tasks):
    task = take(pm_tasks, 1)
    s = point_mass.reset(jax.random.PRNGKey(0), task)
    a = jnp.array([0.2, -0.7])
    ref = point_mass.step(s, a, task)
    got = jax.jit(point_mass.step)(s, a, task)
    np.testing.assert_allclose(ref.obs, got.obs, rtol=1e-6)
    np.testing.assert_allclose(ref.reward, got.reward, rtol=1e-6)


def test_auto_reset_draws_fresh_state(point_mass, pm_tasks):
    task = take(pm_tasks, 0)
    s = point_mass.reset(jax.random.PRNGKey(0), task)
    s = s.replace(t=jnp.array(point_mass.episode_length - 1, jnp.int32))
    after, carried = auto_reset_step(point_mass, jax.random.PRNGKey(9), s, jnp.ones(2), task)
    assert bool(after.truncated)
    np.testing.assert_allclose(after.obs, s.obs + 1.0, rtol=1e-6)  # the real s'
    assert int(carried.t) == 0 and not bool(carried.done)
    fresh = point_mass.reset(jax.random.PRNGKey(9), task)
    np.testing.assert_allclose(carried.obs, fresh.obs)
    # mid-episode it keeps the stepped state
    s_mid = point_mass.reset(jax.random.PRNGKey(0), task)
    after, carried = auto_reset_step(point_mass, jax.random.PRNGKey(9), s_mid, jnp.ones(2), task)
    np.testing.assert_allclose(carried.obs, after.obs)
