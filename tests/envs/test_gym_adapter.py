"""The gymnasium adapter: one task per instance, gymnasium's own checker passes, and the
analytic optimum played through gymnasium's API earns minus the analytic optimal loss."""

import warnings

import jax
import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")  # in the test extra; the `gym` extra for users

from metairl_jax.envs.gym_adapter import GYM_IDS, GymnasiumEnv  # noqa: E402


@pytest.mark.parametrize("name", ["point_mass", "point_mass_friction"])
def test_gymnasium_checker_passes(name):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its advice on unbounded / non-unit boxes
        check_env(GymnasiumEnv(name, task_index=2, seed=1), skip_render_check=True)


def test_the_optimum_through_gymnasium_earns_the_analytic_return(point_mass):
    genv = gymnasium.make("metairl/PointMass-v0", task_index=3, seed=5)
    task = jax.tree.map(lambda a: a[3], point_mass.sample_tasks(jax.random.PRNGKey(5), 4))
    np.testing.assert_array_equal(genv.unwrapped.task.goal_velocity, task.goal_velocity)
    a_star = np.asarray(point_mass.optimal_action(task))
    obs, info = genv.reset(seed=0)
    assert genv.observation_space.contains(obs)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, r, terminated, truncated, info = genv.step(a_star)
        total, steps, done = total + r, steps + 1, terminated or truncated
    assert steps == point_mass.episode_length and truncated and not terminated
    np.testing.assert_allclose(total, -float(point_mass.optimal_loss(task)), rtol=1e-5)
    assert set(GYM_IDS.values()) == {
        "point_mass",
        "point_mass_friction",
        "half_cheetah_vel",
        "ant_vel",
    }


def test_step_before_reset_is_one_clear_error():
    with pytest.raises(RuntimeError, match="call reset"):
        GymnasiumEnv("point_mass").step(np.zeros(2))
