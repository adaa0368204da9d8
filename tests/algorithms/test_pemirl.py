"""PEMIRL (metairl_jax/algorithms/pemirl.py): its env of s ⊕ m, its encoder, its reduction to
AIRL, seeds as a vmapped axis, and an m that tells tasks apart (on the analytic-optimum demos of
PointMass, where a demo's steps show v_g)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from metairl_jax.airl import airl_iterations, demo_log_probs, make_airl_policy
from metairl_jax.algorithms import pemirl as P
from metairl_jax.envs import make
from tests.conftest import SMALL_META, stacked_optimal_demos

ACFG = SMALL_META.airl
OPTS = P.PEMIRLOptions(pretrain_steps=20, encoder_updates=2, info_episodes=1)


@pytest.fixture(scope="module")
def data():
    env = make("point_mass")
    tasks = env.sample_tasks(jax.random.PRNGKey(0), 4)
    return env, tasks, stacked_optimal_demos(env, tasks, jax.random.PRNGKey(1), 3)


def test_the_context_env_is_the_base_env_seen_with_m(data):
    env, tasks, _ = data
    m = jnp.arange(8.0).reshape(4, 2)
    cenv = P.ContextEnv(env, 2)
    ct = P.ContextTask(tasks, m)
    assert cenv.observation_size == env.observation_size + 2
    s = cenv.reset(jax.random.PRNGKey(3), ct)
    i = int(s.physics[0])
    task = jax.tree.map(lambda x: x[i], tasks)
    base = env.reset(jax.random.split(jax.random.PRNGKey(3))[1], task)
    np.testing.assert_array_equal(s.obs, jnp.concatenate([base.obs, m[i]]))
    a = jnp.array([0.3, -0.2])
    after, want = cenv.step(s, a, ct), env.step(base, a, task)
    np.testing.assert_array_equal(after.obs, jnp.concatenate([want.obs, m[i]]))
    assert float(after.reward) == float(want.reward)
    draws = {int(cenv.reset(k, ct).physics[0]) for k in jax.random.split(jax.random.PRNGKey(4), 64)}
    assert draws == {0, 1, 2, 3}  # every task of the mixture is drawn


def test_the_encoder_reads_the_first_k_demos_together(data):
    env, _, demos = data
    params = P.init_encoder(OPTS, env, jax.random.PRNGKey(0))
    one = jax.tree.map(lambda x: x[0], demos)  # [K=3, T]
    mean2, _ = P.encode(OPTS, params, one, 2)

    def shift(x):  # the third demo, beyond k = 2; masks stay as they are
        return x.at[2].set(x[2] + 5.0) if jnp.issubdtype(x.dtype, jnp.floating) else x

    other = jax.tree.map(shift, one)
    np.testing.assert_allclose(P.encode(OPTS, params, other, 2)[0], mean2, rtol=1e-6)
    swapped = jax.tree.map(lambda x: x[jnp.array([1, 0, 2])], one)
    np.testing.assert_allclose(P.encode(OPTS, params, swapped, 2)[0], mean2, rtol=1e-5)
    assert not np.allclose(P.encode(OPTS, params, one, 3)[0], mean2)


def test_a_point_prior_without_information_is_airl_on_s_plus_zero(data):
    """With m ≡ 0 for every task and info_weight 0, a meta-iteration's reward and policy are
    those of AIRL iterations on the mixture of its tasks seen as s ⊕ 0 (same keys)."""
    env, tasks, demos = data
    opts = dataclasses.replace(OPTS, prior="point", info_weight=0.0)
    st = P.init_pemirl(opts, ACFG, env, jax.random.PRNGKey(0), demos)
    key = jax.random.PRNGKey(5)
    got, metrics = jax.jit(P.make_meta_chunk(opts, ACFG, env, 2, 1))(st, key, tasks, demos)

    k_ids, _, _, k_airl, _, _ = jax.random.split(jax.random.split(key, 1)[0], 6)
    ids = jax.random.permutation(k_ids, 4)
    acfg = P.airl_config(ACFG, opts)
    cenv = P.ContextEnv(env, opts.latent_dim)
    m = jnp.zeros((4, opts.latent_dim))
    ct = P.ContextTask(jax.tree.map(lambda x: x[ids], tasks), m)
    pool = P.with_m(jax.tree.map(lambda x: x[ids], demos), m)
    pool = jax.tree.map(lambda x: x.reshape(12, *x.shape[2:]), pool)
    policy = make_airl_policy(acfg, cenv)
    run = jax.jit(lambda s: airl_iterations(acfg, policy, cenv, s, ct, pool, 12, k_airl, 2))
    want, want_m = run(st.airl)
    np.testing.assert_allclose(metrics["loss"][-1], want_m["loss"][-1], rtol=1e-5)
    for a, b in zip(jax.tree.leaves(got.airl.reward), jax.tree.leaves(want.reward), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)


def test_seeds_vmapped_equal_a_loop(data):
    env, tasks, demos = data
    keys = jax.random.split(jax.random.PRNGKey(7), 2)
    init = jax.jit(jax.vmap(lambda k: P.init_pemirl(OPTS, ACFG, env, k, demos)))
    states = init(keys)
    chunk = P.make_meta_chunk(OPTS, ACFG, env, 1, 1)
    batched, _ = jax.jit(jax.vmap(chunk, (0, 0, None, None)))(states, keys, tasks, demos)
    one = jax.jit(chunk)
    for s in range(2):
        alone, _ = one(jax.tree.map(lambda x, s=s: x[s], states), keys[s], tasks, demos)
        for a, b in zip(jax.tree.leaves(batched), jax.tree.leaves(alone), strict=True):
            # a meta-chunk of Adam and TRPO steps amplifies rounding: on the AMD EPYC without
            # AVX-512 one weight of 1,024 differs by 4e-5; a wrong seed would differ entirely
            np.testing.assert_allclose(a[s], b, rtol=1e-3, atol=1e-4)


def test_the_inferred_m_tells_held_out_tasks_apart():
    """A linear probe from m̂ (one demo each) to v_g, fit on the training tasks, reaches
    R² ≥ 0.8 on held-out tasks after pretraining and two meta-iterations of the encoder's own
    terms (BC, KL, information); the untrained encoder's m̂ does not (its random features of
    the demo's steps reach about 0.6). With the discriminator's term as well (the default)
    the code m̂ takes is the one the reward reads, no longer linear in v_g: docs/algorithms/
    pemirl.md gives the probe's R² then."""
    env = make("point_mass")
    tasks = env.sample_tasks(jax.random.PRNGKey(0), 40)
    demos = stacked_optimal_demos(env, tasks, jax.random.PRNGKey(1), 2)
    train, held = slice(0, 30), slice(30, 40)
    tr_t, tr_d = (jax.tree.map(lambda x: x[train], t) for t in (tasks, demos))
    opts = dataclasses.replace(OPTS, pretrain_steps=300, tasks_per_iteration=8, disc_weight=0.0)
    v = np.asarray(tasks.goal_velocity)

    def probe(encoder):
        m = np.asarray(jax.vmap(lambda d: P.encode(opts, encoder, d, 1)[0])(demos))
        x = np.c_[m, np.ones(len(m))]
        w = np.linalg.lstsq(x[train], v[train], rcond=None)[0]
        resid = ((x[held] @ w - v[held]) ** 2).sum()
        return 1 - resid / ((v[held] - v[held].mean(0)) ** 2).sum()

    untrained = dataclasses.replace(opts, pretrain_steps=0)
    st0 = jax.jit(lambda k: P.init_pemirl(untrained, ACFG, env, k, tr_d))(jax.random.PRNGKey(2))
    st = jax.jit(lambda k: P.init_pemirl(opts, ACFG, env, k, tr_d))(jax.random.PRNGKey(2))
    st, _ = jax.jit(P.make_meta_chunk(opts, ACFG, env, 1, 2))(st, jax.random.PRNGKey(3), tr_t, tr_d)
    assert probe(st.encoder) >= 0.8 > probe(st0.encoder)


def test_zero_shot_then_fine_tuning_run_on_one_test_task(data):
    env, tasks, demos = data
    st = P.init_pemirl(OPTS, ACFG, env, jax.random.PRNGKey(0), demos)
    ad = P.make_adapter(OPTS, ACFG, env, eval_every=1, eval_episodes=2)
    task, d = jax.tree.map(lambda x: x[0], tasks), jax.tree.map(lambda x: x[0], demos)
    s = jax.jit(ad.init)(st, task, d, 2, jax.random.PRNGKey(1))
    np.testing.assert_allclose(s.m, P.encode(OPTS, st.encoder, d, 2)[0], rtol=1e-5)  # jit vs not
    zero = jax.jit(ad.evaluate)(s, task, jax.random.PRNGKey(2), 0)
    s2, train = jax.jit(ad.block)(s, task, d, 2, jax.random.PRNGKey(2), 0)
    assert zero.shape == (1,) and train.shape == (1,) and np.isfinite(train).all()
    changed = [
        not np.allclose(a, b)
        for a, b in zip(
            jax.tree.leaves(s.airl.reward), jax.tree.leaves(s2.airl.reward), strict=True
        )
    ]
    assert any(changed)  # fine-tuning moves the reward; m̂ stays
    np.testing.assert_array_equal(s2.m, s.m)
    # what reoptimisation and EPIC read (the protocol's learned_reward): r(·, m̂) on the env's
    # own transitions, with m̂ appended as the reward saw it, so another m̂ gives another reward
    cfg = dataclasses.replace(SMALL_META, pemirl=OPTS)
    f, g = P.SPEC.trainer.learned_reward(P.SPEC, cfg, s2)(*(x[0] for x in d[:4]))
    assert f.shape == d.obs.shape[1:2] and np.isfinite([f, g]).all()
    f_other, _ = P.SPEC.trainer.learned_reward(P.SPEC, cfg, s2._replace(m=s2.m + 1.0))(
        *(x[0] for x in d[:4])
    )
    assert not np.allclose(f, f_other)


def test_the_reward_takes_the_inputs_asked_for(data):
    """``reward_inputs="state"`` gives r(s, m) (the public code's state-only reward);
    ``"airl"`` the inputs of meta.airl, here g(s, a): only it changes with the action."""
    env, _, demos = data
    assert ACFG.use_action
    obs, nxt = jnp.full((5, env.observation_size), 0.3), jnp.full((5, env.observation_size), 0.5)
    term = jnp.zeros((5,))
    out = {}
    for inputs in P.REWARD_INPUTS:
        opts = dataclasses.replace(OPTS, reward_inputs=inputs)
        st = P.init_pemirl(opts, ACFG, env, jax.random.PRNGKey(0), demos)
        reward = P.learned_reward(opts, ACFG, P.AdaptState(st.airl, jnp.ones(opts.latent_dim)))
        a0, a1 = jnp.zeros((5, env.action_size)), jnp.ones((5, env.action_size))
        out[inputs] = [np.asarray(reward(obs, a, nxt, term)[1]) for a in (a0, a1)]
    np.testing.assert_array_equal(*out["state"])
    assert not np.allclose(*out["airl"])


def _encoder_grad(opts, data):
    """The gradient of ``encoder_loss`` for the encoder after pretraining, on a batch of the
    data's demos (π's "episodes" are the demos too: any transitions of the tasks do)."""
    env, _, demos = data
    st = jax.jit(lambda k: P.init_pemirl(opts, ACFG, env, k, demos))(jax.random.PRNGKey(0))
    acfg = P.airl_config(ACFG, opts)
    policy = make_airl_policy(acfg, P.ContextEnv(env, opts.latent_dim))
    one = jax.tree.map(lambda x: x[:, :1], demos)
    m = jax.vmap(lambda d: P.encode(opts, st.encoder, d, 1)[0])(one)
    log_pi = jax.vmap(lambda d, mi: demo_log_probs(policy, st.airl.policy.policy, P.with_m(d, mi)))(
        demos, m
    )
    batch = P.EncoderBatch(one, m, demos, log_pi, demos)

    def loss(params):
        return P.encoder_loss(
            opts, acfg, policy, st.airl, st.encoder, params, batch, jax.random.PRNGKey(3)
        )[0]

    return jax.jit(jax.grad(loss))(st.encoder.params)


QUIET = dataclasses.replace(OPTS, imitation_weight=0.0, kl_weight=0.0, info_weight=0.0)


def test_the_discriminator_term_alone_moves_the_encoder(data):
    """With BC, the KL and the information term weighted 0, the encoder's gradient is the
    discriminator's loss through m (``disc_weight``, the public code's cent_loss on q): none
    without it."""
    off = _encoder_grad(dataclasses.replace(QUIET, disc_weight=0.0), data)
    assert all(not np.any(g) for g in jax.tree.leaves(off))
    on = _encoder_grad(dataclasses.replace(QUIET, disc_weight=1.0), data)
    assert any(np.abs(g).max() > 1e-6 for g in jax.tree.leaves(on))


def test_the_demo_information_term_narrows_q(data):
    """The public code's reading of the information term, −log q(m | τ_E) at m ~ q(m | τ_E)
    (reparameterised), has gradient exactly info_weight on each log σ of q: it narrows q,
    against the KL's pull toward σ = 1. The log-std head's bias shows it, over the KL's own."""
    kl = dataclasses.replace(QUIET, kl_weight=0.1, disc_weight=0.0)
    demo = dataclasses.replace(kl, info_weight=0.1, info_target="demo")
    bias = [g["params"]["Dense_3"]["bias"] for g in (_encoder_grad(o, data) for o in (kl, demo))]
    np.testing.assert_allclose(bias[1] - bias[0], 0.1, rtol=1e-4)


def test_options_check_their_fields():
    P.PEMIRLOptions().check()
    with pytest.raises(ValueError, match="meta.pemirl.prior='flat': choose normal or point"):
        P.PEMIRLOptions(prior="flat").check()
    with pytest.raises(ValueError, match="meta.pemirl.latent_dim must be a positive integer"):
        P.PEMIRLOptions(latent_dim=0).check()
    with pytest.raises(ValueError, match="meta.pemirl.info_weight=-1 must be >= 0"):
        P.PEMIRLOptions(info_weight=-1).check()
    with pytest.raises(ValueError, match="meta.pemirl.reward_inputs='sa': choose state or airl"):
        P.PEMIRLOptions(reward_inputs="sa").check()
    with pytest.raises(ValueError, match="meta.pemirl.disc_weight=-1 must be >= 0"):
        P.PEMIRLOptions(disc_weight=-1).check()
    for bad in (0, 2.5, True, "4"):
        with pytest.raises(ValueError, match="meta.pemirl.ppo_epochs must be None or a positive"):
            P.PEMIRLOptions(ppo_epochs=bad).check()


def test_its_own_epochs_are_the_shared_field_set_for_it_alone():
    """``ppo_epochs`` gives PEMIRL's generator the AIRL config that ``meta.airl.ppo.update_epochs``
    would (so a PEMIRL-only option runs what the shared one ran for it); None keeps meta.airl's."""
    ten = dataclasses.replace(ACFG, ppo=dataclasses.replace(ACFG.ppo, update_epochs=10))
    four = dataclasses.replace(ACFG, ppo=dataclasses.replace(ACFG.ppo, update_epochs=4))
    own = P.airl_config(ten, dataclasses.replace(OPTS, ppo_epochs=4))
    assert own == P.airl_config(four, OPTS)
    assert P.airl_config(ten, OPTS).ppo.update_epochs == 10


@pytest.mark.slow  # ~165 s on the 2-core CPU; docs/testing.md lists what keeps its path in CI
def test_the_cli_runs_it_with_table1_and_epic(tmp_path, tiny_cli_args, tiny_pma_run):
    """``--algo pemirl`` through the shared protocol: rows with both readings (zero-shot and
    fine-tuned), Table 1's reoptimisation of r(·, m̂) and EPIC, on the tiny run's experts; the
    report shows the zero-shot reading as its own row."""
    import json

    from experiments.run import main

    out = tmp_path / "pemirl"
    args = [a for a in tiny_cli_args if a != "--no-report"] + ["--experts", str(tiny_pma_run)]
    args += ["--set", "meta.pemirl.pretrain_steps=10", "--set", "meta.pemirl.encoder_updates=1"]
    assert main(["--algo", "pemirl", "--out", str(out), *args]) == 0
    res = json.loads((out / "results.json").read_text())
    rows = [r for r in res["rows"] if r["algo"] == "pemirl"]
    assert len(rows) == 2 * 2 * 2  # seeds × test tasks × k
    for r in rows:
        assert np.isfinite([r["zero_shot_loss"], r["loss"], r["epic"]]).all()
    assert np.isfinite([r["reopt_loss"] for r in rows if r["k"] == 1]).all()
    report = (out / "report.md").read_text()
    assert "| PEMIRL, θ fixed |" in report and "PEMIRL too: the task inferred" in report
