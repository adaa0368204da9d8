"""Each algorithm's tiny run lowers the ground-truth loss; no re-tracing across chunks."""

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from conftest import SMALL_META as SMALL
from conftest import train_and_test_task
from metairl_jax import algorithms
from metairl_jax.algorithms.spec import resolve_spec


@pytest.fixture(scope="module")
def setup():
    return train_and_test_task("point_mass_friction", 4, 4)


# Five are slow (docs/testing.md says what keeps their paths in CI): the golden record pins a
# tiny PolicyMetaAIRL run, Meta-Attention learns through Meta-RNN's code (and Meta-RNN-reward,
# whose r̂ path and adapter test_context_airl.py keeps),
# test_airl.py::test_airl_learns_point_mass is single-task AIRL's
_SLOW = ("policy_meta_airl", "meta_rnn", "meta_airl", "airl", "meta_rnn_reward")


@pytest.mark.parametrize(
    "algo",
    [pytest.param(a, marks=pytest.mark.slow) if a in _SLOW else a for a in algorithms.ALGORITHMS],
)
def test_tiny_run_lowers_loss(setup, algo):
    env, tr_t, tr_d, te_t, te_d = setup
    spec = algorithms.get(algo)
    ms, _ = jax.jit(lambda k: algorithms.meta_train(spec, SMALL, env, tr_t, tr_d, k))(
        jax.random.PRNGKey(2)
    )
    adapt = jax.jit(algorithms.make_adapt(spec, SMALL, env))
    _, res = adapt(ms, te_t, te_d, 2, jax.random.PRNGKey(3))
    assert res["curve"].shape == (
        SMALL.adapt_timesteps
        // (algorithms.airl_config_for(spec, SMALL).steps_per_iteration(env) * 5)
        + 1,
    )
    zero = float(env.zero_action_loss(te_t))
    # adaptation lowers the loss from where it started, and ends well below zero-action
    assert float(res["loss"]) < float(res["curve"][0]), res["curve"]
    assert float(res["loss"]) < 0.8 * zero, (res["curve"], zero)


# Meta-RNN-reward's is slow (~1.5 min): its adapter's r̂ path runs in CI in
# test_context_airl.py::test_adaptation_reads_the_frozen_reward_of_the_k_demos
@pytest.mark.parametrize(
    "algo",
    ["meta_rnn", pytest.param("meta_rnn_reward", marks=pytest.mark.slow), "meta_attention"],
)
def test_contextual_policies_evaluate_trials(setup, algo):
    env, tr_t, tr_d, te_t, te_d = setup
    spec = algorithms.get(algo)
    ms = algorithms.init_meta_state(spec, SMALL, env, jax.random.PRNGKey(0), 4)
    _, res = jax.jit(algorithms.make_adapt(spec, SMALL, env))(
        ms, te_t, te_d, 1, jax.random.PRNGKey(1)
    )
    assert res["episode_losses"].shape == (SMALL.recurrent.episodes_per_trial,)
    np.testing.assert_allclose(res["loss"], res["episode_losses"][-1])


def test_task_specific_policies_indexed_by_task(setup):
    env, tr_t, tr_d, *_ = setup
    spec = algorithms.get("meta_airl")
    cfg = dataclasses.replace(SMALL, meta_iterations=1)
    ms0 = algorithms.init_meta_state(spec, cfg, env, jax.random.PRNGKey(0), 4)
    chunk = jax.jit(algorithms.make_meta_chunk(spec, cfg, env, 1))
    ms1, _ = chunk(ms0, jax.random.PRNGKey(1), tr_t, tr_d)
    changed = [
        any(
            bool(np.any(a[i] != b[i]))
            for a, b in zip(
                jax.tree.leaves(ms0.policy.params), jax.tree.leaves(ms1.policy.params), strict=True
            )
        )
        for i in range(4)
    ]
    assert sum(changed) == 1  # B = 1: exactly the sampled task's policy was trained


@pytest.mark.parametrize(
    "algo, group, options",
    [
        ("meta_airl", "meta_airl", algorithms.MetaAIRLOptions(reward_step=0.5)),
        ("meta_rnn", "meta_rnn", algorithms.MetaRNNOptions(reward_step=0.5)),
        ("meta_rnn_reward", "meta_rnn_reward", algorithms.MetaRNNRewardOptions(reward_step=0.5)),
    ],
)
def test_an_algorithm_s_own_reward_step_replaces_the_shared_one_for_it_alone(
    setup, algo, group, options
):
    """``meta_airl.reward_step`` (``meta_rnn.reward_step``, ``meta_rnn_reward.reward_step``)
    moves that algorithm's φ as ``reward_step`` would, and no other algorithm's (the paper
    presets: Meta-AIRL's and Meta-RNN-reward's 0.5 on PointMassFriction, Meta-RNN's 0.5)."""
    env, tr_t, tr_d, *_ = setup
    base = dataclasses.replace(SMALL, meta_iterations=1, inner_iterations=1)
    spec = algorithms.get(algo)

    def rewards(**kw):
        cfg = dataclasses.replace(base, **kw)
        ms = algorithms.init_meta_state(spec, cfg, env, jax.random.PRNGKey(0), 4)
        after, _ = jax.jit(algorithms.make_meta_chunk(spec, cfg, env, 1))(
            ms, jax.random.PRNGKey(1), tr_t, tr_d
        )
        return jax.tree.leaves(ms.reward.params), jax.tree.leaves(after.reward.params)

    before, with_own = rewards(reward_step=0.1, **{group: options})
    _, shared_half = rewards(reward_step=0.5)
    chex.assert_trees_all_equal(with_own, shared_half)  # 0.5, not the shared 0.1
    assert any(bool(np.any(a != b)) for a, b in zip(before, with_own, strict=True))
    cfg = dataclasses.replace(base, **{group: options})
    for other in algorithms.ALGORITHMS:  # the step reaches Reptile through the spec
        step = resolve_spec(algorithms.get(other), cfg).reward_step
        assert step == (0.5 if other == algo else None), other


@pytest.mark.parametrize("algo", ["policy_meta_airl", "meta_rnn", "meta_attention"])
def test_no_retrace_across_meta_iterations(setup, algo):
    env, tr_t, tr_d, *_ = setup
    spec = algorithms.get(algo)
    cfg = dataclasses.replace(SMALL, inner_iterations=1)
    chunk = algorithms.make_meta_chunk(spec, cfg, env, 1)

    @jax.jit
    @chex.assert_max_traces(n=1)
    def step(ms, key):
        return chunk(ms, key, tr_t, tr_d)

    ms = algorithms.init_meta_state(spec, cfg, env, jax.random.PRNGKey(0), 4)
    for i in range(3):
        ms, _ = step(ms, jax.random.PRNGKey(i))
    assert int(ms.iteration) == 3
    chex.clear_trace_counter()


def test_meta_batch_of_four(setup):
    env, tr_t, tr_d, *_ = setup
    spec = algorithms.get("policy_meta_airl")
    cfg = dataclasses.replace(SMALL, meta_batch=4, inner_iterations=1, meta_iterations=1)
    ms, m = jax.jit(lambda k: algorithms.meta_train(spec, cfg, env, tr_t, tr_d, k))(
        jax.random.PRNGKey(0)
    )
    assert np.isfinite(np.asarray(m["loss"])).all()


@pytest.mark.parametrize("fraction, first_block_frozen", [(0.25, True), (0.0, False)])
def test_meta_airl_frozen_reward_phase(setup, fraction, first_block_frozen):
    """``meta_airl.frozen_fraction`` of the adaptation iterations train the policy only."""
    env, tr_t, tr_d, te_t, te_d = setup
    spec = algorithms.get("meta_airl")
    cfg = dataclasses.replace(SMALL, meta_airl=algorithms.MetaAIRLOptions(frozen_fraction=fraction))
    adapter = algorithms.make_adapter(spec, cfg, env)
    assert adapter.n_points == 4  # 20 iterations: 0.25 freezes exactly the first block
    ms = algorithms.init_meta_state(spec, cfg, env, jax.random.PRNGKey(0), 4)
    key = jax.random.PRNGKey(1)
    block = jax.jit(adapter.block)
    s0 = adapter.init(ms, te_t, te_d, 2, key)
    s1, _ = block(s0, te_t, te_d, 2, key, 0)
    s2, _ = block(s1, te_t, te_d, 2, key, 1)

    def same(a, b):
        return all(
            bool(np.all(x == y))
            for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
        )

    assert same(s0.reward.params, s1.reward.params) == first_block_frozen
    assert not same(s1.reward.params, s2.reward.params)  # both learn after the phase
    assert not same(s0.policy.policy.params, s1.policy.policy.params)


def test_adapt_disc_anneal_spans_the_learning_iterations(setup):
    """``adapt_disc_anneal`` decays the test-time discriminator rate to 0 over the iterations
    in which the reward learns: for Meta-AIRL the 3 of 4 after the frozen one, the same as
    ``airl.disc_anneal_iterations=3`` and not 4; meta-training keeps the constant rate."""
    env, _, _, te_t, te_d = setup
    spec = algorithms.get("meta_airl")
    frozen = algorithms.MetaAIRLOptions(frozen_fraction=0.25)
    cfg = dataclasses.replace(SMALL, adapt_timesteps=3200, eval_every=1, meta_airl=frozen)
    ms = algorithms.init_meta_state(spec, cfg, env, jax.random.PRNGKey(0), 4)
    key = jax.random.PRNGKey(1)

    def final_reward(c):
        adapter = algorithms.make_adapter(spec, c, env)
        assert adapter.n_points == 4
        block = jax.jit(adapter.block)
        s = adapter.init(ms, te_t, te_d, 2, key)
        for j in range(adapter.n_points):
            s, _ = block(s, te_t, te_d, 2, key, j)
        return jax.tree.leaves(s.reward.params)

    def with_anneal(n):
        return dataclasses.replace(
            cfg, airl=dataclasses.replace(cfg.airl, disc_anneal_iterations=n)
        )

    annealed = final_reward(dataclasses.replace(cfg, adapt_disc_anneal=True))
    for n, equal in ((3, True), (4, False)):
        other = final_reward(with_anneal(n))
        assert all(np.array_equal(a, b) for a, b in zip(annealed, other, strict=True)) == equal
    # Meta-training's chunk builds its AIRL config without the test-time override.
    chunk_cfg = algorithms.airl_config_for(spec, dataclasses.replace(cfg, adapt_disc_anneal=True))
    assert chunk_cfg.disc_anneal_iterations == 0


def test_meta_rnn_s_normaliser_pools_the_training_tasks(setup):
    """Meta-RNN (β = 1): after meta-training its normaliser holds every inner run's samples
    (count = meta_iterations × inner_iterations batches), not the last task's capped at one
    batch; the test-time start has the pooled mean and variance with the capped count. With
    ``recurrent.pooled_stats=False`` an update leaves the count at the cap and the mean the last
    run's (the old ~last-task normaliser); the pooling's arithmetic: test_reptile.py."""
    env, tr_t, tr_d, te_t, te_d = setup
    spec = algorithms.get("meta_rnn")
    cap = algorithms.transfer_stats_count(spec, SMALL, env)
    ms = jax.jit(lambda k: algorithms.meta_train(spec, SMALL, env, tr_t, tr_d, k))(
        jax.random.PRNGKey(2)
    )[0]
    runs = SMALL.meta_iterations * SMALL.meta_batch * SMALL.inner_iterations
    assert float(ms.policy.obs_stats.count) == pytest.approx(runs * cap, rel=1e-5)
    adapter = algorithms.make_adapter(spec, SMALL, env)
    st = adapter.init(ms, te_t, te_d, 2, jax.random.PRNGKey(5))
    assert float(st.policy.policy.obs_stats.count) == pytest.approx(cap)
    np.testing.assert_allclose(st.policy.policy.obs_stats.mean, ms.policy.obs_stats.mean)
    last = ms.policy.replace(obs_stats=ms.policy.obs_stats.update(jnp.ones((50, 2)) * 3.0))
    local = jax.tree.map(lambda x: x[None], last)
    old_cfg = dataclasses.replace(
        SMALL, recurrent=dataclasses.replace(SMALL.recurrent, pooled_stats=False)
    )
    old = spec.policy.update(ms.policy, local, jnp.zeros(1, int), old_cfg, cap)
    assert float(old.obs_stats.count) == pytest.approx(cap)
    np.testing.assert_allclose(old.obs_stats.mean, last.obs_stats.mean)


# Meta-RNN transfers θ_G through the same global-policy branch as PolicyMetaAIRL (β = 1).
@pytest.mark.parametrize("algo", ["meta_airl", "policy_meta_airl"])
def test_transferred_normalisers_carry_a_capped_count(setup, algo):
    """Reptile interpolates mean/var but not the evidence count: after meta-training every
    transferred normaliser's count is one AIRL batch (MetaConfig.transfer_stats_batches = 1),
    not the ~meta_iterations × inner_iterations batches interpolation accumulated."""
    env, tr_t, tr_d, te_t, te_d = setup
    spec = algorithms.get(algo)
    ms, _ = jax.jit(lambda k: algorithms.meta_train(spec, SMALL, env, tr_t, tr_d, k))(
        jax.random.PRNGKey(2)
    )
    cap = algorithms.transfer_stats_count(spec, SMALL, env)
    assert cap == SMALL.transfer_stats_batches * algorithms.airl_config_for(
        algorithms.base.resolve_spec(spec, SMALL), SMALL
    ).steps_per_iteration(env)
    assert float(ms.reward.obs_stats.count) == pytest.approx(cap)
    if algo != "meta_airl":  # Meta-AIRL's task-specific policies are not transferred
        assert float(ms.policy.obs_stats.count) == pytest.approx(cap)
    # the test-time start is capped too
    adapter = algorithms.make_adapter(spec, SMALL, env)
    st = adapter.init(ms, te_t, te_d, 2, jax.random.PRNGKey(5))
    assert float(st.reward.obs_stats.count) == pytest.approx(cap)


def test_every_option_group_is_named_either_one_algorithm_s_own_or_shared():
    """A merged report lists a group's differences only for its owner (experiments.hosts), so
    each group of MetaConfig says which it is: an algorithm's own is named after it."""
    import dataclasses

    from metairl_jax import algorithms
    from metairl_jax.algorithms.config import OWN_GROUPS, MetaConfig, group_owner

    groups = [f.name for f in dataclasses.fields(MetaConfig) if dataclasses.is_dataclass(f.default)]
    shared = {"airl", "recurrent", "context"}  # read by several algorithms
    assert set(groups) == set(OWN_GROUPS) | shared
    assert set(OWN_GROUPS) <= set(algorithms.names())
    assert [group_owner(g) for g in sorted(shared)] == [None, None, None]
    assert group_owner("a_plug_in") == "a_plug_in"
