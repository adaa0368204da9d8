"""The fidelity fixes of docs/reports/fidelity.md that live in the pipeline: demos sampled from the
stochastic expert (and recorded), validation tasks of their own, Table 1's ground-truth row,
the paper presets' settings."""

import dataclasses
import json

import jax
import numpy as np
import pytest

from experiments import pipeline, report
from metairl_jax import protocol
from metairl_jax.expert import expert_policy
from metairl_jax.protocol import ConfigError, preset


def _cfg(**kw):
    base = dataclasses.replace(preset("quick", "point_mass"), n_train_tasks=3, n_test_tasks=2)
    return dataclasses.replace(base, **kw)


def test_validation_tasks_leave_train_and_test_tasks_unchanged(point_mass):
    plain = protocol.sample_all_tasks(_cfg(), point_mass)
    with_val = protocol.sample_all_tasks(_cfg(n_val_tasks=4), point_mass)
    assert with_val.goal_velocity.shape == (9, 2)
    np.testing.assert_array_equal(with_val.goal_velocity[:5], plain.goal_velocity)
    # the validation tasks are new tasks, not copies of the test tasks
    assert (
        not np.isclose(with_val.goal_velocity[5:, None], plain.goal_velocity[None, 3:])
        .all(-1)
        .any()
    )


def test_split_validation_adapts_on_the_validation_tasks(point_mass):
    cfg = _cfg(n_val_tasks=4, eval_split="validation")
    tasks = protocol.sample_all_tasks(cfg, point_mass)
    demos = jax.tree.map(lambda x: x[:, None].repeat(2, 1), tasks)  # any [n, K, ...] pytree
    meta = {"zero_action_loss": list(range(9)), "reference_loss": list(range(9))}
    data = protocol.split_data(
        dataclasses.replace(cfg, train_demos=2, shots=(1, 2)), tasks, demos, meta
    )
    np.testing.assert_array_equal(data.test_tasks.goal_velocity, tasks.goal_velocity[5:])
    zero, _ = data.test_reference()
    assert list(zero) == [5, 6, 7, 8]
    test = protocol.split_data(
        dataclasses.replace(cfg, eval_split="test", shots=(1,)), tasks, demos, meta
    )
    np.testing.assert_array_equal(test.test_tasks.goal_velocity, tasks.goal_velocity[3:5])


def test_split_validation_without_validation_tasks_is_refused():
    with pytest.raises(ConfigError, match="validation tasks"):
        pipeline.validate(_cfg(eval_split="validation"), ("airl",))


def test_demos_are_sampled_from_the_stochastic_expert_by_default(point_mass):
    cfg = _cfg()
    assert cfg.demo_policy == "stochastic"
    tasks = protocol.sample_all_tasks(cfg, point_mass)
    pol = expert_policy(cfg.expert, point_mass)
    pv = jax.vmap(pol.init)(jax.random.split(jax.random.PRNGKey(0), 5))
    key = jax.random.PRNGKey(1)
    sto = protocol.expert_demos(cfg, point_mass, pv, tasks, 3, key)
    det = protocol.expert_demos(
        dataclasses.replace(cfg, demo_policy="deterministic"), point_mass, pv, tasks, 3, key
    )
    # the mean action of a fresh policy is ~0 everywhere; samples have the policy's std
    assert float(np.abs(det.action).max()) < 0.1
    assert float(np.std(sto.action)) > 0.3
    meta = protocol.demo_meta(cfg, point_mass, tasks, np.zeros(5), np.zeros(5), np.zeros(5))
    assert meta["demo_policy"] == "stochastic"


def test_ground_truth_row_of_table1_is_a_fresh_ppo(tiny_pma_run):
    res = json.loads((tiny_pma_run / "results.json").read_text())
    gt = res["reopt_ground_truth"]
    cfg = res["config"]
    assert np.asarray(gt["loss"]).shape == (cfg["seeds"], cfg["n_test_tasks"])
    assert gt["iterations"] == cfg["reopt"]["iterations"]
    assert "fresh PPO" in report.table1(res) and "expert reference" not in report.table1(res)


def test_paper_presets_follow_the_paper():
    for env in ("point_mass", "point_mass_friction", "half_cheetah_vel", "ant_vel"):
        cfg = preset("paper", env)
        assert cfg.meta.airl.optimizer == "trpo", env  # Appendix 8.1: TRPO for the IRL agents
        assert cfg.expert.ppo.clip_eps == 0.1 or env in ("half_cheetah_vel", "ant_vel")
        assert cfg.n_val_tasks > 0 and cfg.demo_policy == "stochastic"
        assert cfg.reopt.ppo.clip_eps == 0.1 and cfg.reopt.ppo.ent_coef == 0.01  # Appendix
        assert cfg.seed_demos and cfg.meta.recurrent.pooled_stats  # items 19, 17
        # a quarter frozen: population-irl's half was decidedly worse on validation (item 16)
        assert cfg.meta.meta_airl.frozen_fraction == 0.25
        # the Reptile step chosen on validation tasks: 0.1, Meta-AIRL's own 0.5 on Friction
        assert cfg.meta.reward_step == 0.1 or env not in ("point_mass", "point_mass_friction")
        # PEMIRL's TRPO generator without the entropy bonus (its validation, pemirl.md)
        assert cfg.meta.pemirl.entropy_bonus == 0.0, env
        own = cfg.meta.meta_airl.reward_step
        assert own == (0.5 if env == "point_mass_friction" else None), env
        # Meta-RNN-reward's own 0.5 on Friction (decidedly above 0.1 under both readings at
        # 20 seeds); Meta-Attention keeps the shared step (0.5 decidedly below at k = 16)
        own = cfg.meta.meta_rnn_reward.reward_step
        assert own == (0.5 if env == "point_mass_friction" else None), env
        # Meta-RNN's own step for φ: 0.5 on both envs' validation tasks (Friction's at 20 seeds:
        # decidedly better θ fixed, level fine-tuned)
        assert cfg.meta.meta_rnn.reward_step == 0.5, env
    for env in ("half_cheetah_vel", "ant_vel"):
        assert preset("paper", env).reoptimize_shots == (1, 100)  # Table 1 is Ant 100-shot


@pytest.mark.parametrize(
    ("name", "env", "clipped"),
    [
        ("quick", "point_mass", True),
        ("quick", "point_mass_friction", True),
        ("paper", "point_mass", False),
        ("paper", "point_mass_friction", False),
        ("paper", "half_cheetah_vel", False),
        ("gpu", "ant_vel", False),
    ],
)
def test_generator_value_clipping_per_preset(name, env, clipped):
    """Item 3: PPO2's value clipping is in raw reward units. The paper presets' generator
    fits its value unclipped (TRPO; also its PPO, so that a PPO-vs-TRPO comparison differs in
    the policy step alone), the MJX presets scale rewards and do not clip; the quick preset's
    PPO generator clips: unclipped failed more validation runs (docs/protocol.md, "The rule")."""
    cfg = preset(name, env)
    assert cfg.meta.airl.ppo.clip_value is clipped
    assert cfg.expert.ppo.clip_value is (env.startswith("point_mass"))


def test_expert_restarts_keep_the_best_run_per_task(tmp_path):
    """``expert.restarts = 3``: three PPO runs per task; the stored expert of every task is the
    run with the lowest ground-truth loss, its demos rolled out from that run."""
    from experiments.run import main
    from metairl_jax.demos import load_demos

    out = tmp_path / "exp"
    args = ["--algo", "expert", "--env", "point_mass_friction", "--seeds", "1", "--tasks", "3"]
    args += ["--test-tasks", "1", "--demos", "1", "--set", "expert.iterations=4"]
    args += ["--set", "expert.ppo.n_envs=4", "--set", "expert.restarts=3", "--no-report"]
    assert main([*args, "--out", str(out)]) == 0
    info = json.loads((out / "experts.json").read_text())
    tries = np.asarray(info["restart_losses"])
    assert tries.shape == (3, 4)
    assert not np.allclose(tries[0], tries[1])  # the restarts are different runs
    np.testing.assert_allclose(info["expert_loss"], tries.min(0), rtol=1e-6)
    res = json.loads((out / "results.json").read_text())
    assert [e["expert_loss"][0] for e in res["experts"]] == pytest.approx(tries.min(0))
    _, meta = load_demos(out / "demos")
    np.testing.assert_allclose(meta["expert_loss"], tries.min(0), rtol=1e-6)


def test_one_restart_trains_the_experts_as_before(point_mass):
    """``restarts = 1`` keeps the keys as given: the same experts as ``train_experts``."""
    cfg = _cfg()
    cfg = dataclasses.replace(
        cfg,
        expert=dataclasses.replace(
            cfg.expert, iterations=2, ppo=dataclasses.replace(cfg.expert.ppo, n_envs=2)
        ),
    )
    tasks = protocol.sample_all_tasks(cfg, point_mass)
    keys = protocol.data_key(cfg, 1)[None]
    _, final, _ = protocol.train_experts(cfg, point_mass, tasks, keys)
    _, best, _, tries = protocol.train_best_experts(cfg, point_mass, tasks, keys)
    np.testing.assert_array_equal(final, best)
    assert tries.shape == (1, 1, 5)


def test_torch_comparison_fits_the_value_unclipped_like_sb3(point_mass):
    """benchmarks/compare.py's "matched hyperparameters": SB3's PPO has no value clipping
    (clip_range_vf=None), so neither has the JAX side."""
    from benchmarks.compare import MatchedConfig

    assert MatchedConfig().airl(point_mass).ppo.clip_value is False
