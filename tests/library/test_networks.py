import jax
import jax.numpy as jnp
import numpy as np
import pytest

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


def _trial_inputs(key, T=12, N=3, obs=2, act=2):
    k1, k2, k3 = jax.random.split(key, 3)
    o = jax.random.normal(k1, (T, N, obs))
    pa = jax.random.normal(k2, (T, N, act))
    pd = jnp.zeros((T, N)).at[0].set(1.0).at[T // 2].set(1.0)
    pr = jax.random.normal(k3, (T, N))
    return o, pa, pd, pr


@pytest.mark.parametrize("reward_input", [False, True])
def test_attention_policy_is_causal(reward_input):
    """An action (mean) and value at step t never depend on inputs of a later step: their
    Jacobian with respect to every later step's inputs is exactly 0, and not 0 for earlier
    steps (the policy does read its history)."""
    from metairl_jax.policy import AttentionPolicy

    T = 12
    p = AttentionPolicy(2, 2, context_length=T, reward_input=reward_input)
    pv = p.init(jax.random.PRNGKey(0))
    o, pa, pd, pr = _trial_inputs(jax.random.PRNGKey(1), T)

    def out(o, pa, pr, t):
        mean, _, value = p.distribution(pv.params, pv.obs_stats, o, pa, pd, pr)
        return jnp.concatenate([mean[t].ravel(), value[t].ravel()])

    for t in (0, 5, T - 2):
        jac = jax.jacobian(out, argnums=(0, 1, 2))(o, pa, pr, t)
        for j in jac:  # [outputs, T, N, ...]
            later = np.abs(np.asarray(j)[:, t + 1 :]).max()
            assert later == 0.0, (t, later)
        if t > 0:
            assert np.abs(np.asarray(jac[0])[:, :t]).max() > 0  # reads earlier observations
    if reward_input:
        jr = np.asarray(jax.jacobian(out, argnums=2)(o, pa, pr, T - 2))
        assert np.abs(jr[:, : T - 1]).max() > 0  # and the reward inputs


@pytest.mark.parametrize("reward_input", [False, True])
def test_attention_steps_equal_the_whole_trial(reward_input):
    """Stepping with the key/value cache (rollouts) gives the same means and values as the
    whole-trial attention (PPO/TRPO's re-evaluation), to float tolerance."""
    from metairl_jax.policy import AttentionPolicy

    T, N = 10, 3
    p = AttentionPolicy(2, 2, context_length=T, reward_input=reward_input)
    pv = p.init(jax.random.PRNGKey(2))
    o, pa, pd, pr = _trial_inputs(jax.random.PRNGKey(3), T, N)
    mean, log_std, value = p.distribution(
        pv.params, pv.obs_stats, o, pa, pd, pr if reward_input else None
    )
    carry = p.initial_carry(N)
    means, values = [], []
    for t in range(T):
        carry, m, _, v = p.net.apply(
            pv.params, carry, o[t], pa[t], pd[t], pr[t] if reward_input else None, method="step"
        )
        means.append(m)
        values.append(v)
    np.testing.assert_allclose(np.stack(means), mean, atol=1e-5)
    np.testing.assert_allclose(np.stack(values), value, atol=1e-5)


@pytest.mark.parametrize("kind", ["gru", "attention"])
def test_reward_conditioned_policy_reads_the_reward(kind):
    """With ``reward_input`` a different r̂ history changes the later actions; a rollout
    without a reward function is refused."""
    from metairl_jax.envs import make
    from metairl_jax.policy import make_policy

    T = 8
    p = make_policy(kind, 2, 2, reward_input=True, context_length=T)
    pv = p.init(jax.random.PRNGKey(4))
    o, pa, pd, pr = _trial_inputs(jax.random.PRNGKey(5), T)
    m1 = p.distribution(pv.params, pv.obs_stats, o, pa, pd, pr)[0]
    m2 = p.distribution(pv.params, pv.obs_stats, o, pa, pd, pr + 1.0)[0]
    assert np.abs(np.asarray(m1 - m2)).max() > 1e-6
    with pytest.raises(ValueError, match="prev_reward"):
        p.distribution(pv.params, pv.obs_stats, o, pa, pd, None)
    env = make("point_mass")
    task = take(env.sample_tasks(jax.random.PRNGKey(0), 1), 0)
    with pytest.raises(ValueError, match="context_reward"):
        rollout(p, pv, env, task, jax.random.PRNGKey(0), 2)
    # with one, r̂ of step t is the previous transition's reward (0 at the trial's start)
    traj = rollout(
        p,
        pv,
        env,
        task,
        jax.random.PRNGKey(0),
        2,
        context_reward=lambda s, a, s2, d: -jnp.sum((s2 - s) ** 2, -1),
    )
    np.testing.assert_allclose(traj.prev_reward[0], 0.0)
    expect = -jnp.sum((traj.next_obs[:-1] - traj.obs[:-1]) ** 2, -1)
    np.testing.assert_allclose(traj.prev_reward[1:], expect, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    ("flags", "reads"),
    [
        ((True, True, False), {"obs", "action"}),  # g(s, a): the default
        ((True, False, False), {"obs"}),  # g(s): inverse_rl's state_only
        ((True, False, True), {"obs", "next_obs"}),  # g(s, s'): action-free
    ],
)
def test_reward_inputs_are_the_ones_asked_for(flags, reads):
    """g reads exactly the inputs its flags name (the lineage's state-only reward ignores the
    action); h reads the state alone whatever the flags."""
    from metairl_jax.networks import RewardNet

    net = RewardNet((8,), *flags)
    o, a, o2 = jnp.ones((3, 2)), jnp.ones((3, 2)), jnp.ones((3, 2))
    params = net.init(jax.random.PRNGKey(0), o, a, o2)
    g0, h0, _ = net.apply(params, o, a, o2)
    for name, args in (
        ("obs", (o * 2, a, o2)),
        ("action", (o, a * 2, o2)),
        ("next_obs", (o, a, o2 * 2)),
    ):
        g, h, _ = net.apply(params, *args)
        assert (not np.allclose(g, g0)) == (name in reads), name
        assert (not np.allclose(h, h0)) == (name == "obs"), name
