import jax
import jax.numpy as jnp
import numpy as np

from conftest import take
from metairl_jax.networks import gaussian_entropy, gaussian_log_prob
from metairl_jax.policy import GRUPolicy, MLPPolicy
from metairl_jax.rollout import rollout
from metairl_jax.types import RunningStats


def test_running_stats_match_numpy():
    x = np.random.default_rng(0).normal(3.0, 2.0, (3, 50, 2))
    s = RunningStats.create(2)
    for chunk in x:
        s = s.update(jnp.asarray(chunk))
    flat = x.reshape(-1, 2)
    np.testing.assert_allclose(s.mean, flat.mean(0), rtol=1e-4)
    np.testing.assert_allclose(s.var, flat.var(0), rtol=1e-3)


def test_gaussian_log_prob_hand_worked():
    lp = gaussian_log_prob(jnp.zeros(2), jnp.log(jnp.array([1.0, 2.0])), jnp.array([1.0, 2.0]))
    expect = -0.5 - 0.5 * np.log(2 * np.pi) + (-0.5 - np.log(2) - 0.5 * np.log(2 * np.pi))
    np.testing.assert_allclose(lp, expect, rtol=1e-6)
    np.testing.assert_allclose(gaussian_entropy(jnp.zeros(1)), 0.5 * np.log(2 * np.pi * np.e))


def test_mlp_policy_shapes():
    p = MLPPolicy(2, 2)
    pv = p.init(jax.random.PRNGKey(0))
    lp, ent, v = p.evaluate(
        pv.params, pv.obs_stats, jnp.zeros((5, 3, 2)), jnp.zeros((5, 3, 2)), None, None
    )
    assert lp.shape == ent.shape == v.shape == (5, 3)


def test_gru_hidden_carried_within_trial_reset_between(friction):
    """Evaluating a 2-episode trial in one scan equals stepping it with the carried hidden
    state, and differs from resetting the hidden state at the episode boundary; a new trial
    starts from zeros."""
    pol = GRUPolicy(2, 2)
    pv = pol.init(jax.random.PRNGKey(0))
    task = take(friction.sample_tasks(jax.random.PRNGKey(1), 1), 0)
    tr = rollout(pol, pv, friction, task, jax.random.PRNGKey(2), 3, n_episodes=2)
    T = friction.episode_length
    assert tr.obs.shape == (2 * T, 3, 2)
    # the trial's second episode starts from a reset position with d_{t-1} = 1
    assert bool((tr.prev_done[T] == 1).all()) and bool((tr.prev_done[1:T] == 0).all())
    lp, _, _ = pol.evaluate(
        pv.params, pv.obs_stats, tr.obs, tr.action, tr.prev_action, tr.prev_done
    )
    np.testing.assert_allclose(lp, tr.log_prob, rtol=1e-4, atol=1e-4)
    # resetting h at the boundary (treating episode 2 as a new trial) changes the outputs
    lp2, _, _ = pol.evaluate(
        pv.params, pv.obs_stats, tr.obs[T:], tr.action[T:], tr.prev_action[T:], tr.prev_done[T:]
    )
    assert float(jnp.abs(lp2 - tr.log_prob[T:]).max()) > 1e-4
    # every trial (column) starts from the zero hidden state: column order does not matter
    perm = jnp.array([2, 0, 1])
    lp_p, _, _ = pol.evaluate(
        pv.params,
        pv.obs_stats,
        tr.obs[:, perm],
        tr.action[:, perm],
        tr.prev_action[:, perm],
        tr.prev_done[:, perm],
    )
    np.testing.assert_allclose(lp_p, lp[:, perm], rtol=1e-5, atol=1e-5)
