"""TRPO, the paper's generator optimiser: CG solves, the trust region holds, the line search
rejects cleanly, it reaches the PointMass analytic optimum, and the AIRL loop runs on it."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import stacked_optimal_demos, take
from metairl_jax.airl import AIRLConfig, airl_iterations, init_airl_state, init_reward
from metairl_jax.evaluate import normalized_score, policy_loss
from metairl_jax.policy import GRUPolicy, MLPPolicy
from metairl_jax.ppo import PPOConfig
from metairl_jax.rollout import rollout
from metairl_jax.trpo import (
    TRPOConfig,
    conjugate_gradient,
    gauss_newton_fvp,
    gaussian_kl,
    hessian_fvp,
    init_trpo_state,
    split_value_params,
    trpo_update,
    trust_region_step,
)

PPO = PPOConfig(n_envs=20, lr=3e-3, update_epochs=4, num_minibatches=8)


def test_conjugate_gradient_solves_a_spd_system():
    a = jnp.array([[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]])
    b = jnp.array([1.0, 2.0, 3.0])
    x = conjugate_gradient(lambda v: a @ v, b, 10)  # converges in 3, then the mask holds it
    np.testing.assert_allclose(x, jnp.linalg.solve(a, b), rtol=1e-5)


def test_gaussian_kl_hand_worked():
    # KL(N(0,1) ‖ N(1, e²)) = 1 − 0 + (1 + 1)/(2e²) − ½ per dimension
    kl = gaussian_kl(jnp.zeros(2), jnp.zeros(2), jnp.ones(2), jnp.ones(2))
    np.testing.assert_allclose(kl, 2 * (1 + 2 / (2 * np.e**2) - 0.5), rtol=1e-6)


def test_trust_region_step_on_a_quadratic_lands_on_the_kl_boundary():
    # loss linear (−g·x), KL = ½ xᵀAx: the exact TRPO step is √(2δ / gᵀA⁻¹g)·A⁻¹g
    a = jnp.diag(jnp.array([2.0, 0.5]))
    g = jnp.array([1.0, 1.0])
    cfg = TRPOConfig(max_kl=0.01)
    x, info = trust_region_step(lambda x: -g @ x, lambda x: 0.5 * x @ a @ x, jnp.zeros(2), cfg)
    d = jnp.linalg.solve(a, g)
    np.testing.assert_allclose(x, jnp.sqrt(2 * 0.01 / (g @ d)) * d, rtol=1e-3)
    assert bool(info["accepted"]) and float(info["kl"]) <= 0.01 * (1 + 1e-5)


def test_rejected_line_search_leaves_parameters_unchanged():
    # the linearisation promises a decrease, but every step along it raises the loss
    x0 = jnp.array([0.3, -0.2])
    loss = lambda x: -(x - x0).sum() + 1e4 * ((x - x0) ** 2).sum()  # noqa: E731
    x, info = trust_region_step(loss, lambda x: 0.5 * ((x - x0) ** 2).sum(), x0, TRPOConfig())
    assert not bool(info["accepted"])
    np.testing.assert_array_equal(x, x0)
    assert int(info["backtracks"]) == TRPOConfig().max_backtracks and float(info["kl"]) == 0.0


def test_rejected_step_leaves_the_policy_unchanged(point_mass, pm_tasks):
    """A bound no step can meet (mean KL ≤ −1) rejects every candidate: the policy part
    must come back bit-equal (the value head is still fitted)."""
    pol = MLPPolicy(2, 2, init_log_std=-0.5)
    state = init_trpo_state(PPO, pol.init(jax.random.PRNGKey(0)))
    tr = rollout(pol, state.policy, point_mass, take(pm_tasks, 0), jax.random.PRNGKey(1), 4)
    tcfg = TRPOConfig(max_kl=-1.0)
    update = jax.jit(lambda s, t, k: trpo_update(PPO, tcfg, pol, s, t, t.reward, k))
    new, m = update(state, tr, jax.random.PRNGKey(2))
    assert float(m["accepted"]) == 0.0
    before, after = (
        split_value_params(state.policy.params)[0],
        split_value_params(new.policy.params)[0],
    )
    jax.tree.map(np.testing.assert_array_equal, before, after)
    v0, v1 = split_value_params(state.policy.params)[1], split_value_params(new.policy.params)[1]
    assert not all(jax.tree.leaves(jax.tree.map(lambda a, b: bool((a == b).all()), v0, v1)))


def _train_on_ground_truth(env, task, policy, n_iter, seeds=3, tcfg=TRPOConfig(), ppo=PPO):
    def train(key):
        state = init_trpo_state(ppo, policy.init(key))

        def it(s, k):
            k1, k2 = jax.random.split(k)
            tr = rollout(policy, s.policy, env, task, k1, ppo.n_envs)
            s2, m = trpo_update(ppo, tcfg, policy, s, tr, tr.reward, k2)
            # the KL of the kept step, recomputed from scratch on the batch
            d0 = policy.distribution(
                s.policy.params, s.policy.obs_stats, tr.obs, tr.prev_action, tr.prev_done
            )
            d1 = policy.distribution(
                s2.policy.params, s.policy.obs_stats, tr.obs, tr.prev_action, tr.prev_done
            )
            kl_check = gaussian_kl(d0[0], d0[1], d1[0], d1[1]).mean()
            return s2, {**m, "kl_check": kl_check}

        return jax.lax.scan(it, state, jax.random.split(key, n_iter))

    return jax.jit(jax.vmap(train))(jax.random.split(jax.random.PRNGKey(0), seeds))


def test_trpo_reaches_the_point_mass_optimum_within_the_kl_bound(point_mass, pm_tasks):
    task = take(pm_tasks, 0)
    pol = MLPPolicy(2, 2, init_log_std=-0.5)
    states, m = _train_on_ground_truth(point_mass, task, pol, 150, seeds=2)
    keys = jax.random.split(jax.random.PRNGKey(1), 2)
    loss = jax.vmap(lambda pv, k: policy_loss(pol, pv, point_mass, task, k, n_episodes=4)[-1])(
        states.policy, keys
    )
    score = normalized_score(loss, point_mass.zero_action_loss(task), point_mass.optimal_loss(task))
    assert float(score.min()) > 0.95, score
    # every accepted step within the bound (the stored KL and one recomputed independently)
    accepted = m["accepted"] > 0
    assert float(accepted.mean()) > 0.9
    assert float(jnp.where(accepted, m["kl"], 0).max()) <= TRPOConfig().max_kl
    assert float(jnp.where(accepted, m["kl_check"], 0).max()) <= TRPOConfig().max_kl * 1.001


@pytest.mark.slow  # ~1 min: docs/testing.md
def test_airl_with_trpo_generator_runs_and_vmaps_gru(point_mass, pm_tasks):
    """The GRU policy (Meta-RNN) through the AIRL loop on TRPO, vmapped over 4 tasks."""
    kind = "gru"
    cfg = AIRLConfig(
        ppo=dataclasses.replace(PPO, n_envs=4, num_minibatches=2),
        optimizer="trpo",
        policy_kind=kind,
        episodes_per_trial=2 if kind == "gru" else 1,
    )
    pol = GRUPolicy(2, 2) if kind == "gru" else MLPPolicy(2, 2)
    demos = stacked_optimal_demos(point_mass, pm_tasks, jax.random.PRNGKey(3), 2)
    keys = jax.random.split(jax.random.PRNGKey(4), 4)

    def run(task, d, k):
        st = init_airl_state(cfg, pol.init(k), init_reward(cfg, point_mass, k))
        return airl_iterations(cfg, pol, point_mass, st, task, d, 2, k, 2)

    states, m = jax.jit(jax.vmap(run))(pm_tasks, demos, keys)
    assert m["kl"].shape == (4, 2) and bool(jnp.isfinite(m["loss"]).all())
    assert float(m["accepted"].mean()) > 0.5
    assert float(m["kl"].max()) <= cfg.trpo.max_kl


def test_unknown_generator_optimizer_is_refused(point_mass):
    cfg = AIRLConfig(optimizer="sgd")
    pol = MLPPolicy(2, 2)
    with pytest.raises(ValueError, match="trpo, ppo"):
        init_airl_state(
            cfg,
            pol.init(jax.random.PRNGKey(0)),
            init_reward(cfg, point_mass, jax.random.PRNGKey(0)),
        )


def test_trpo_value_fit_is_not_clipped_in_raw_reward_units(point_mass, pm_tasks):
    """PPO2's value clipping (±clip_eps around the old value per sample) holds a value head
    far from PointMass returns of tens; TRPO's value fit is unclipped and moves it further."""
    from metairl_jax.ppo import init_ppo_state, ppo_update

    pol = MLPPolicy(2, 2, init_log_std=-0.5)
    pv = pol.init(jax.random.PRNGKey(0))
    tr = rollout(pol, pv, point_mass, take(pm_tasks, 0), jax.random.PRNGKey(1), 20)
    k = jax.random.PRNGKey(2)
    trpo_state, _ = jax.jit(
        lambda t: trpo_update(PPO, TRPOConfig(), pol, init_trpo_state(PPO, pv), t, t.reward, k)
    )(tr)
    ppo_state, _ = jax.jit(lambda t: ppo_update(PPO, pol, init_ppo_state(PPO, pv), t, t.reward, k))(
        tr
    )

    def moved(state):
        return float(jnp.abs(pol.value(state.policy, tr.obs) - tr.value).mean())

    # seen: 0.46 (PPO, clipped) vs 2.47 (TRPO) mean |ΔV| after one update from V ≈ 0
    assert moved(trpo_state) > 4 * moved(ppo_state)


@pytest.mark.parametrize("kind", ["mlp", "gru"])
def test_gauss_newton_fvp_equals_the_kl_hessian_at_the_old_policy(point_mass, pm_tasks, kind):
    """Jᵀ M J v (one linearised pass) = jvp(grad mean KL)·v at θ_old, through the GRU's BPTT
    too: the CG's products are the same numbers, only cheaper."""
    from jax.flatten_util import ravel_pytree

    pol = (
        GRUPolicy(2, 2, init_log_std=-0.3) if kind == "gru" else MLPPolicy(2, 2, init_log_std=-0.3)
    )
    pv = pol.init(jax.random.PRNGKey(0))
    tr = rollout(
        pol,
        pv,
        point_mass,
        take(pm_tasks, 1),
        jax.random.PRNGKey(1),
        6,
        n_episodes=2 if kind == "gru" else 1,
    )
    pol_part, value_part = split_value_params(pv.params)
    x0, unravel = ravel_pytree(pol_part)

    def dist(x):
        from metairl_jax.trpo import merge_value_params

        params = merge_value_params(unravel(x), value_part)
        mean, log_std, _ = pol.distribution(
            params, pv.obs_stats, tr.obs, tr.prev_action, tr.prev_done
        )
        return mean, log_std

    m0, s0 = jax.lax.stop_gradient(dist(x0))
    kl = lambda x: gaussian_kl(m0, s0, *dist(x)).mean()  # noqa: E731
    v = jax.random.normal(jax.random.PRNGKey(2), x0.shape)
    gn = jax.jit(lambda v: gauss_newton_fvp(dist, x0)[0](v))(v)
    he = jax.jit(lambda v: hessian_fvp(kl, x0)(v))(v)
    assert float(jnp.abs(he).max()) > 1e-3  # not a trivially zero product
    np.testing.assert_allclose(gn, he, rtol=1e-4, atol=1e-6 * float(jnp.abs(he).max()))


@pytest.mark.slow  # ~45 s: docs/testing.md
def test_trpo_update_is_the_same_with_either_fvp_and_any_bptt_unroll(point_mass, pm_tasks):
    """The speed options change no number beyond float rounding: Gauss-Newton vs Hessian
    products, and the GRU scan unrolled 1 vs 5 steps, give the same TRPO step."""
    from jax.flatten_util import ravel_pytree

    ppo = dataclasses.replace(PPO, n_envs=4, num_minibatches=2)
    task = take(pm_tasks, 2)
    steps = []
    for fvp, unroll in [("hessian", 1), ("gauss_newton", 5)]:  # both options at once
        pol = GRUPolicy(2, 2, init_log_std=-0.5, unroll=unroll)
        state = init_trpo_state(ppo, pol.init(jax.random.PRNGKey(0)))
        tr = rollout(pol, state.policy, point_mass, task, jax.random.PRNGKey(1), 4, n_episodes=2)
        tcfg = TRPOConfig(fvp=fvp)
        new, m = jax.jit(
            lambda s, t, tcfg=tcfg, pol=pol: trpo_update(
                ppo, tcfg, pol, s, t, t.reward, jax.random.PRNGKey(2)
            )
        )(state, tr)
        assert float(m["accepted"]) == 1.0
        flat = lambda p: ravel_pytree(split_value_params(p)[0])[0]  # noqa: E731
        steps.append(flat(new.policy.params) - flat(state.policy.params))
    size = float(jnp.linalg.norm(steps[0]))
    assert size > 1e-3  # the update did something to compare
    # CG's 10 iterations amplify float32 rounding: seen 1.2e-3 relative (GN vs Hessian; the
    # unrolled scan alone is bit-equal on the CPU)
    assert float(jnp.linalg.norm(steps[1] - steps[0])) < 1e-2 * size


def test_unknown_fvp_is_refused(point_mass, pm_tasks):
    pol = MLPPolicy(2, 2)
    state = init_trpo_state(PPO, pol.init(jax.random.PRNGKey(0)))
    tr = rollout(pol, state.policy, point_mass, take(pm_tasks, 0), jax.random.PRNGKey(1), 2)
    with pytest.raises(ValueError, match="gauss_newton, hessian"):
        trpo_update(PPO, TRPOConfig(fvp="exact"), pol, state, tr, tr.reward, jax.random.PRNGKey(2))
