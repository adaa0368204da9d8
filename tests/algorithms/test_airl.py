import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import optimal_demos, take
from metairl_jax.airl import (
    AIRLConfig,
    airl_iteration,
    airl_iterations,
    discriminator_loss,
    init_airl_state,
    init_reward,
    make_airl_policy,
    policy_reward,
    reward_net,
    shaped_reward,
)
from metairl_jax.ppo import PPOConfig
from metairl_jax.rollout import rollout
from metairl_jax.types import RunningStats

TINY = AIRLConfig(
    ppo=PPOConfig(n_envs=4, num_minibatches=2, update_epochs=2), disc_updates=2, disc_batch=32
)


def _parts(cfg, rv, o, a, o2):
    return reward_net(cfg).apply(
        rv.params, rv.obs_stats.normalize(o), a, rv.obs_stats.normalize(o2)
    )


def test_shaped_reward_terminal_vs_truncated(point_mass):
    cfg = AIRLConfig()
    rv = init_reward(cfg, point_mass, jax.random.PRNGKey(0))
    o = jnp.array([[0.1, 0.2], [0.3, -0.1]])
    a = jnp.array([[0.5, 0.5], [-0.2, 0.1]])
    o2 = o + a
    g, h, h2 = _parts(cfg, rv, o, a, o2)
    term = jnp.array([False, True])
    f, g_out = shaped_reward(cfg, rv.params, rv.obs_stats, o, a, o2, term)
    np.testing.assert_allclose(g_out, g, rtol=1e-6)
    # non-terminal (incl. truncated): f = g + γ h(s') − h(s); terminal: h(s') := 0
    np.testing.assert_allclose(f[0], g[0] + 0.99 * h2[0] - h[0], rtol=1e-5)
    np.testing.assert_allclose(f[1], g[1] - h[1], rtol=1e-5)


def test_discriminator_loss_hand_worked(point_mass):
    cfg = AIRLConfig()
    rv = init_reward(cfg, point_mass, jax.random.PRNGKey(1))
    key = jax.random.PRNGKey(2)
    mb = lambda k, lp: {  # noqa: E731
        "obs": jax.random.normal(k, (6, 2)),
        "action": jax.random.normal(jax.random.fold_in(k, 1), (6, 2)),
        "next_obs": jax.random.normal(jax.random.fold_in(k, 2), (6, 2)),
        "terminated": jnp.zeros(6, bool),
        "log_pi": jnp.full(6, lp),
    }
    pol, ex = mb(key, -1.0), mb(jax.random.fold_in(key, 9), 0.5)
    loss, acc = discriminator_loss(rv.params, rv.obs_stats, cfg, pol, ex)

    def logit(d):
        f, _ = shaped_reward(
            cfg, rv.params, rv.obs_stats, d["obs"], d["action"], d["next_obs"], d["terminated"]
        )
        return np.asarray(f - d["log_pi"])

    lp, le = logit(pol), logit(ex)
    sig = lambda x: 1 / (1 + np.exp(-x))  # noqa: E731
    expect = 0.5 * (-np.log(sig(le)).mean() - np.log(1 - sig(lp)).mean())
    np.testing.assert_allclose(loss, expect, rtol=1e-5)
    np.testing.assert_allclose(acc, 0.5 * ((le > 0).mean() + (lp < 0).mean()), rtol=1e-6)


def test_policy_reward_choice(point_mass, pm_tasks):
    pol = make_airl_policy(TINY, point_mass)
    pv = pol.init(jax.random.PRNGKey(0))
    tr = rollout(pol, pv, point_mass, take(pm_tasks, 0), jax.random.PRNGKey(1), 2)
    rv = init_reward(TINY, point_mass, jax.random.PRNGKey(2))
    f, g = shaped_reward(
        TINY, rv.params, rv.obs_stats, tr.obs, tr.action, tr.next_obs, tr.terminated
    )
    np.testing.assert_allclose(policy_reward(TINY, rv, tr), f, rtol=1e-6)
    ent = dataclasses.replace(TINY, generator_reward="f_log_pi")
    np.testing.assert_allclose(policy_reward(ent, rv, tr), f - tr.log_prob, rtol=1e-5)
    base = dataclasses.replace(TINY, generator_reward="g")
    np.testing.assert_allclose(policy_reward(base, rv, tr), g, rtol=1e-6)
    assert not np.allclose(g, f)


def test_undiscounted_shaping_is_g_plus_the_potential_difference(point_mass, pm_tasks):
    """shaping_gamma="one" (inverse_rl's default): f = g + h(s') − h(s) on non-terminal steps,
    f = g − h(s) on terminal ones; "discount" weighs h(s') by the generator's γ."""
    pol = make_airl_policy(TINY, point_mass)
    tr = rollout(
        pol,
        pol.init(jax.random.PRNGKey(0)),
        point_mass,
        take(pm_tasks, 0),
        jax.random.PRNGKey(1),
        2,
    )
    rv = init_reward(TINY, point_mass, jax.random.PRNGKey(2))
    one = dataclasses.replace(TINY, shaping_gamma="one")
    term = jnp.zeros_like(tr.terminated).at[-1].set(True)
    f1, g = shaped_reward(one, rv.params, rv.obs_stats, tr.obs, tr.action, tr.next_obs, term)
    fd, _ = shaped_reward(TINY, rv.params, rv.obs_stats, tr.obs, tr.action, tr.next_obs, term)
    _, h, h_next = reward_net(TINY).apply(
        rv.params, rv.obs_stats.normalize(tr.obs), tr.action, rv.obs_stats.normalize(tr.next_obs)
    )
    mask = 1.0 - term.astype(g.dtype)
    np.testing.assert_allclose(f1, g + mask * h_next - h, rtol=1e-5, atol=1e-6)
    gamma = TINY.ppo.gamma
    np.testing.assert_allclose(fd, g + gamma * mask * h_next - h, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(f1[-1], (g - h)[-1], rtol=1e-5, atol=1e-6)


def test_frozen_reward_is_not_updated(point_mass, pm_tasks):
    task = take(pm_tasks, 0)
    demos = optimal_demos(point_mass, task, jax.random.PRNGKey(0), 2)
    pol = make_airl_policy(TINY, point_mass)
    s = init_airl_state(
        TINY, pol.init(jax.random.PRNGKey(1)), init_reward(TINY, point_mass, jax.random.PRNGKey(2))
    )
    frozen, _ = airl_iteration(
        TINY, pol, point_mass, s, task, demos, 2, jax.random.PRNGKey(3), False
    )
    moved, _ = airl_iteration(TINY, pol, point_mass, s, task, demos, 2, jax.random.PRNGKey(3))
    same = jax.tree.map(lambda a, b: bool(jnp.all(a == b)), frozen.reward, s.reward)
    assert all(jax.tree.leaves(same))
    diff = jax.tree.map(lambda a, b: bool(jnp.any(a != b)), moved.reward.params, s.reward.params)
    assert any(jax.tree.leaves(diff))


def test_disc_anneal_stops_the_reward(point_mass, pm_tasks):
    """disc_anneal_iterations=1: the first iteration moves g and h, the second cannot."""
    task = take(pm_tasks, 0)
    demos = optimal_demos(point_mass, task, jax.random.PRNGKey(0), 2)
    cfg = dataclasses.replace(TINY, disc_anneal_iterations=1)
    pol = make_airl_policy(cfg, point_mass)
    s0 = init_airl_state(
        cfg, pol.init(jax.random.PRNGKey(1)), init_reward(cfg, point_mass, jax.random.PRNGKey(2))
    )
    step = jax.jit(lambda s, k: airl_iteration(cfg, pol, point_mass, s, task, demos, 2, k)[0])
    s1 = step(s0, jax.random.PRNGKey(3))
    s2 = step(s1, jax.random.PRNGKey(4))
    moved = jax.tree.map(lambda a, b: bool(jnp.any(a != b)), s1.reward.params, s0.reward.params)
    assert all(jax.tree.leaves(moved))
    still = jax.tree.map(lambda a, b: bool(jnp.all(a == b)), s2.reward.params, s1.reward.params)
    # (with the constant rate an iteration moves it: test_frozen_reward_is_not_updated)
    assert all(jax.tree.leaves(still))
    assert int(s2.reward_opt[-1].count) == 2 * cfg.disc_updates


def test_only_first_k_demos_are_used(point_mass, pm_tasks):
    """Demos beyond n_demos never influence the update (k-shot with one compiled function)."""
    task = take(pm_tasks, 0)
    d = optimal_demos(point_mass, task, jax.random.PRNGKey(0), 3)
    poisoned = d._replace(action=d.action.at[1:].set(50.0))
    pol = make_airl_policy(TINY, point_mass)
    s = init_airl_state(
        TINY, pol.init(jax.random.PRNGKey(1)), init_reward(TINY, point_mass, jax.random.PRNGKey(2))
    )
    a, _ = airl_iteration(TINY, pol, point_mass, s, task, d, 1, jax.random.PRNGKey(3))
    b, _ = airl_iteration(TINY, pol, point_mass, s, task, poisoned, 1, jax.random.PRNGKey(3))
    for x, y in zip(
        jax.tree.leaves(a.reward.params), jax.tree.leaves(b.reward.params), strict=True
    ):
        np.testing.assert_allclose(x, y, rtol=1e-6)


def test_vmapped_meta_batch_equals_sequential(point_mass):
    tasks = point_mass.sample_tasks(jax.random.PRNGKey(5), 4)
    demos = jax.vmap(lambda t, k: optimal_demos(point_mass, t, k, 2))(
        tasks, jax.random.split(jax.random.PRNGKey(6), 4)
    )
    pol = make_airl_policy(TINY, point_mass)
    s = init_airl_state(
        TINY, pol.init(jax.random.PRNGKey(1)), init_reward(TINY, point_mass, jax.random.PRNGKey(2))
    )
    keys = jax.random.split(jax.random.PRNGKey(7), 4)

    def run(task, d, k):
        return airl_iterations(TINY, pol, point_mass, s, task, d, 2, k, 2)

    run_j = jax.jit(run)
    batched, bm = jax.jit(jax.vmap(run))(tasks, demos, keys)
    for i in range(4):
        one, m = run_j(take(tasks, i), take(demos, i), keys[i])
        for x, y in zip(jax.tree.leaves(take(batched, i)), jax.tree.leaves(one), strict=True):
            np.testing.assert_allclose(x, y, rtol=2e-4, atol=2e-5)
        np.testing.assert_allclose(bm["loss"][i], m["loss"], rtol=2e-4)


def test_airl_learns_point_mass(point_mass, pm_tasks):
    """Single-task AIRL from one analytic-optimal demo lowers the ground-truth loss a lot."""
    from metairl_jax.evaluate import policy_loss

    cfg = AIRLConfig()
    task = take(pm_tasks, 1)
    d = optimal_demos(point_mass, task, jax.random.PRNGKey(0), 1)
    pol = make_airl_policy(cfg, point_mass)
    s = init_airl_state(
        cfg, pol.init(jax.random.PRNGKey(1)), init_reward(cfg, point_mass, jax.random.PRNGKey(2))
    )
    before = policy_loss(pol, s.policy.policy, point_mass, task, jax.random.PRNGKey(3))[-1]
    s, _ = jax.jit(lambda s, k: airl_iterations(cfg, pol, point_mass, s, task, d, 1, k, 60))(
        s, jax.random.PRNGKey(4)
    )
    after = policy_loss(pol, s.policy.policy, point_mass, task, jax.random.PRNGKey(3))[-1]
    zero = point_mass.zero_action_loss(task)
    assert float(after) < 0.3 * float(zero), (before, after, zero)


@pytest.mark.parametrize("flags", [(True, True, False), (False, True, False), (True, False, True)])
def test_reward_input_flags(point_mass, flags):
    us, ua, un = flags
    cfg = AIRLConfig(use_state=us, use_action=ua, use_next_state=un)
    rv = init_reward(cfg, point_mass, jax.random.PRNGKey(0))
    o = jnp.ones((3, 2))
    f, g = shaped_reward(cfg, rv.params, RunningStats.create(2), o, o, o, jnp.zeros(3, bool))
    assert f.shape == g.shape == (3,)


def test_replay_keeps_half_of_each_batch_and_feeds_half_of_each_minibatch(point_mass, pm_tasks):
    """disc_replay (inverse_rl's fusion): the buffer takes a random half of every batch, FIFO
    up to its size; the discriminator draws half of a policy minibatch from its filled rows,
    and all from the current batch while it is empty. Off, the state carries no buffer."""
    from metairl_jax.airl import _with_replay

    task = take(pm_tasks, 0)
    demos = optimal_demos(point_mass, task, jax.random.PRNGKey(0), 2)
    n = TINY.ppo.n_envs * point_mass.episode_length
    cfg = dataclasses.replace(TINY, disc_replay=n)  # room for two half-batches
    pol = make_airl_policy(cfg, point_mass)
    s = init_airl_state(
        cfg,
        pol.init(jax.random.PRNGKey(1)),
        init_reward(cfg, point_mass, jax.random.PRNGKey(2)),
        action_size=point_mass.action_size,
    )
    assert init_airl_state(TINY, s.policy.policy, s.reward).replay is None
    fill = []
    for i in range(3):
        s, _ = airl_iteration(cfg, pol, point_mass, s, task, demos, 2, jax.random.PRNGKey(10 + i))
        fill.append((int(s.replay.filled), int(s.replay.pos)))
    assert fill == [(n // 2, n // 2), (n, 0), (n, n // 2)]
    # the stored rows are real observations, not the zeros the buffer starts with
    stored = np.asarray(s.replay.obs)
    assert np.isfinite(stored).all() and np.abs(stored).sum(axis=1).min() > 0
    with pytest.raises(ValueError, match="action_size"):
        init_airl_state(cfg, s.policy.policy, s.reward)

    rows = {"obs": jnp.zeros((10, 1))}
    old = {"obs": jnp.ones((6, 1))}
    _, draw = _with_replay(rows, old, jnp.asarray(4))
    idx = np.asarray(draw(jax.random.PRNGKey(0), 64))
    assert (idx[:32] < 10).all() and ((idx[32:] >= 10) & (idx[32:] < 14)).all()
    _, draw_empty = _with_replay(rows, old, jnp.asarray(0))
    assert (np.asarray(draw_empty(jax.random.PRNGKey(0), 64)) < 10).all()


def test_replay_needs_an_mlp_policy():
    with pytest.raises(ValueError, match="disc_replay=100: a replay needs an MLP policy"):
        dataclasses.replace(TINY, disc_replay=100, policy_kind="gru").check()
