"""EPIC (metairl_jax/epic.py): 0 for a reward and its potential-shaped, positively rescaled
copy; 1 for its negation; clearly > 0 for an unrelated reward; on PointMass's own reward."""

import jax
import jax.numpy as jnp
import numpy as np

from metairl_jax.epic import epic_distance, pearson_distance

GAMMA = 0.99


def _coverage(key, n=256, m=64, obs=2, act=2):
    ks = jax.random.split(key, 5)
    s = jax.random.uniform(ks[0], (n, obs), minval=-1, maxval=1)
    a = jax.random.normal(ks[1], (n, act))
    s2 = s + 0.1 * a + 0.01 * jax.random.normal(ks[2], (n, obs))
    return (
        s,
        a,
        s2,
        jax.random.uniform(ks[3], (m, obs), minval=-1, maxval=1),
        jax.random.normal(ks[4], (m, act)),
    )


def point_mass_reward(goal):
    def r(s, a, s2):
        return -jnp.linalg.norm((s2 - s) - goal, axis=-1) - 0.01 * (a * a).sum(-1)

    return r


def test_shaping_and_positive_scale_are_invisible_and_negation_is_not():
    s, a, s2, ds, da = _coverage(jax.random.PRNGKey(0))
    r = point_mass_reward(jnp.array([0.3, -0.2]))

    def phi(x):
        return jnp.sin(3 * x[:, 0]) + x[:, 1] ** 2  # any potential

    shaped = lambda s_, a_, s2_: 2.5 * r(s_, a_, s2_) + GAMMA * phi(s2_) - phi(s_)  # noqa: E731
    key = jax.random.PRNGKey(1)
    d = float(
        epic_distance(
            r, shaped, s, a, s2, state_samples=ds, action_samples=da, gamma=GAMMA, key=key
        )
    )
    assert d < 1e-3, d
    # shaping alone moves the raw rewards' Pearson distance a lot: EPIC is what removes it
    assert float(pearson_distance(r(s, a, s2), shaped(s, a, s2))) > 0.05
    neg = lambda s_, a_, s2_: -r(s_, a_, s2_)  # noqa: E731
    np.testing.assert_allclose(
        float(
            epic_distance(
                r, neg, s, a, s2, state_samples=ds, action_samples=da, gamma=GAMMA, key=key
            )
        ),
        1.0,
        atol=1e-4,
    )


def test_an_unrelated_reward_is_far_and_another_goal_in_between():
    s, a, s2, ds, da = _coverage(jax.random.PRNGKey(2))
    key = jax.random.PRNGKey(3)
    r = point_mass_reward(jnp.array([0.3, -0.2]))
    w = jax.random.normal(jax.random.PRNGKey(4), (2,))
    unrelated = lambda s_, a_, s2_: jnp.cos(5 * s_ @ w) * s2_[:, 0]  # noqa: E731
    far = float(
        epic_distance(
            r, unrelated, s, a, s2, state_samples=ds, action_samples=da, gamma=GAMMA, key=key
        )
    )
    near = float(
        epic_distance(
            r,
            point_mass_reward(jnp.array([0.25, -0.2])),
            s,
            a,
            s2,
            state_samples=ds,
            action_samples=da,
            gamma=GAMMA,
            key=key,
        )
    )
    other = float(
        epic_distance(
            r,
            point_mass_reward(jnp.array([-0.3, 0.2])),
            s,
            a,
            s2,
            state_samples=ds,
            action_samples=da,
            gamma=GAMMA,
            key=key,
        )
    )
    assert 0.0 < near < other and far > 0.3, (near, other, far)


def test_epic_vmaps_over_reward_parameters():
    s, a, s2, ds, da = _coverage(jax.random.PRNGKey(5))
    goals = jnp.array([[0.3, -0.2], [0.3, -0.2], [-0.3, 0.2]])
    r = point_mass_reward(goals[0])
    d = jax.jit(
        jax.vmap(
            lambda g: epic_distance(
                r,
                point_mass_reward(g),
                s,
                a,
                s2,
                state_samples=ds,
                action_samples=da,
                gamma=GAMMA,
                key=jax.random.PRNGKey(0),
            )
        )
    )(goals)
    assert d.shape == (3,) and float(d[0]) < 1e-3 < float(d[2])


def test_ground_truth_distance_on_point_mass_coverage():
    """``ground_truth_distance`` on the documented coverage (the task's demos): ~0 for the true
    reward shaped and rescaled, ~1 for its negation, in between for a wrong goal; the coverage
    transitions follow the env's dynamics."""
    from conftest import take
    from metairl_jax.demos import optimal_demos
    from metairl_jax.envs import make
    from metairl_jax.epic import coverage, ground_truth_distance

    env = make("point_mass")
    tasks = env.sample_tasks(jax.random.PRNGKey(0), 2)
    task, other = take(tasks, 0), take(tasks, 1)
    demos = optimal_demos(env, task, jax.random.PRNGKey(1), 3)
    key = jax.random.PRNGKey(2)
    obs, action, next_obs, s_samples, a_samples = coverage(env, task, demos, key)
    np.testing.assert_allclose(next_obs, obs + jnp.clip(action, -10, 10), rtol=1e-6)
    assert s_samples.shape[1] == obs.shape[1] and a_samples.shape[1] == action.shape[1]

    def truth_of(t, scale=1.0, sign=1.0):
        def r(s, a, s2):
            base = env.reward_model(s, a, t)[0]
            return sign * scale * base + GAMMA * jnp.sin(s2).sum(-1) - jnp.sin(s).sum(-1)

        return r

    same = ground_truth_distance(env, task, demos, truth_of(task, 3.0), GAMMA, key)
    neg = ground_truth_distance(env, task, demos, truth_of(task, sign=-1.0), GAMMA, key)
    wrong = ground_truth_distance(env, task, demos, truth_of(other), GAMMA, key)
    assert float(same) < 1e-2, same
    assert float(neg) > 0.99, neg
    assert 0.05 < float(wrong) < 0.95, wrong
