import chex
import jax
import jax.numpy as jnp
import numpy as np

from conftest import take
from metairl_jax.envs import make
from metairl_jax.evaluate import normalized_score
from metairl_jax.expert import ExpertConfig, expert_policy, make_expert, make_expert_train
from metairl_jax.ppo import PPOConfig, gae
from metairl_jax.rollout import rollout


def test_gae_hand_worked_truncation_bootstraps_termination_does_not():
    g, lam = 0.9, 0.5
    r = jnp.array([[1.0], [2.0], [3.0]])
    v = jnp.array([[0.5], [1.0], [1.5]])
    nv = jnp.array([[1.0], [1.5], [4.0]])
    ends = jnp.array([[False], [False], [True]])
    # truncated at t=2: δ2 = 3 + 0.9·4 − 1.5 = 5.1
    adv, tgt = gae(r, v, nv, jnp.zeros_like(ends), ends, gamma=g, lam=lam)
    d2 = 3 + 0.9 * 4 - 1.5
    d1 = 2 + 0.9 * 1.5 - 1.0
    d0 = 1 + 0.9 * 1.0 - 0.5
    a2, a1 = d2, d1 + g * lam * d2
    a0 = d0 + g * lam * a1
    np.testing.assert_allclose(adv[:, 0], [a0, a1, a2], rtol=1e-6)
    np.testing.assert_allclose(tgt, adv + v, rtol=1e-6)
    # terminated at t=2: no bootstrap from V(s')
    adv_t, _ = gae(r, v, nv, ends, ends, gamma=g, lam=lam)
    np.testing.assert_allclose(adv_t[2, 0], 3 - 1.5, rtol=1e-6)
    # a cut in the middle stops the recursion
    cut = jnp.array([[True], [False], [True]])
    adv_c, _ = gae(r, v, nv, jnp.zeros_like(cut), cut, gamma=g, lam=lam)
    np.testing.assert_allclose(adv_c[0, 0], d0, rtol=1e-6)


def test_rollout_shapes_and_deterministic_mean(point_mass, pm_tasks):
    cfg = ExpertConfig()
    pol = expert_policy(cfg, point_mass)
    pv = pol.init(jax.random.PRNGKey(0))
    tr = rollout(pol, pv, point_mass, take(pm_tasks, 0), jax.random.PRNGKey(1), 3)
    assert tr.obs.shape == (100, 3, 2) and tr.action.shape == (100, 3, 2)
    assert tr.reward.shape == (100, 3) and bool(tr.truncated[-1].all())
    np.testing.assert_allclose(tr.next_obs[:-1], tr.obs[1:], rtol=1e-6)
    det = rollout(
        pol,
        pv,
        point_mass,
        take(pm_tasks, 0),
        jax.random.PRNGKey(1),
        3,
        n_episodes=1,
        deterministic=True,
    )
    mean = pol.net.apply(pv.params, pv.obs_stats.normalize(det.obs))[0]
    np.testing.assert_allclose(det.action, mean, rtol=1e-5, atol=1e-6)


def _ci_expert(env, n_tasks=4, iterations=150):
    cfg = ExpertConfig(iterations=iterations)
    tasks = env.sample_tasks(jax.random.PRNGKey(0), n_tasks)
    train = jax.jit(jax.vmap(make_expert_train(cfg, env), in_axes=(None, 0)))
    _, m = train(jax.random.PRNGKey(1), tasks)
    return normalized_score(m["eval_loss"], env.zero_action_loss(tasks), env.optimal_loss(tasks))


def test_expert_point_mass_ci_budget():
    score = _ci_expert(make("point_mass"))
    assert float(score.min()) >= 0.95, score


def test_expert_friction_ci_budget():
    score = _ci_expert(make("point_mass_friction"), iterations=200)
    assert float(score.min()) >= 0.95, score


def test_expert_vmaps_over_seeds_and_tasks(point_mass, pm_tasks):
    cfg = ExpertConfig(iterations=3, ppo=PPOConfig(n_envs=4, num_minibatches=2))
    train = make_expert_train(cfg, point_mass)
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    _, m = jax.jit(jax.vmap(jax.vmap(train, in_axes=(None, 0)), in_axes=(0, None)))(keys, pm_tasks)
    assert m["loss"].shape == (2, 4, 3)
    # the (seed 1, task 2) entry equals a run of that pair alone
    _, m1 = jax.jit(train)(keys[1], take(pm_tasks, 2))
    np.testing.assert_allclose(m["loss"][1, 2], m1["loss"], rtol=2e-4)


def test_no_retrace_across_ppo_chunks(point_mass, pm_tasks):
    cfg = ExpertConfig(iterations=4, ppo=PPOConfig(n_envs=4, num_minibatches=2))
    init, chunk, _ = make_expert(cfg, point_mass)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def step(state, key):
        return chunk(state, take(pm_tasks, 0), key, 2)

    state = init(jax.random.PRNGKey(0))
    for i in range(3):
        state, _ = step(state, jax.random.PRNGKey(i))
    chex.clear_trace_counter()


def test_jit_equals_no_jit_ppo(point_mass, pm_tasks):
    cfg = ExpertConfig(iterations=2, ppo=PPOConfig(n_envs=2, num_minibatches=2, update_epochs=1))
    train = make_expert_train(cfg, point_mass)
    _, a = train(jax.random.PRNGKey(0), take(pm_tasks, 0))
    _, b = jax.jit(train)(jax.random.PRNGKey(0), take(pm_tasks, 0))
    np.testing.assert_allclose(a["loss"], b["loss"], rtol=1e-4)
