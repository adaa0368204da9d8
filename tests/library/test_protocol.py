"""``metairl_jax.protocol.run_grid``: the whole protocol in memory gives the numbers the CLI's
run folder holds for the same config (the same functions, keys and programs), and a bad config
is one ``ConfigError`` before anything compiles."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import metairl_jax as mj
from metairl_jax import protocol


def test_run_grid_gives_the_cli_runs_numbers(tiny_pma_run):
    stored = json.loads((tiny_pma_run / "results.json").read_text())
    cfg, stored = protocol.from_dict(stored["config"]), stored["rows"]
    result = mj.run_grid(cfg, (mj.get_algorithm("policy_meta_airl"),))
    loss = result.adapt["policy_meta_airl"]["loss"]
    assert loss.shape == (cfg.seeds, cfg.n_test_tasks, len(cfg.shots))
    scores = result.scores("policy_meta_airl")
    reopt = result.reopt["policy_meta_airl"]
    assert len(stored) == loss.size
    for row in stored:
        s, p, i = row["seed"] - cfg.first_seed, row["test_task"], cfg.shots.index(row["k"])
        np.testing.assert_allclose(loss[s, p, i], row["loss"], rtol=1e-5)
        np.testing.assert_allclose(scores[s, p, i], row["score"], rtol=1e-4, atol=1e-6)
        if row.get("reopt_loss") is not None:
            r = cfg.reoptimize_shots.index(row["k"])
            np.testing.assert_allclose(reopt[s, p, r], row["reopt_loss"], rtol=1e-5)


def test_a_bad_config_is_one_config_error_before_any_compile(point_mass):
    cfg = protocol.preset("quick", "point_mass")
    spec = mj.get_algorithm("airl")
    for bad, field in (
        (dataclasses.replace(cfg, seeds=0), "seeds"),
        (dataclasses.replace(cfg, shots=(1, 0)), "shots"),
        (
            dataclasses.replace(cfg, meta=dataclasses.replace(cfg.meta, adapt_timesteps=10)),
            "budget|adapt",
        ),
    ):
        with pytest.raises(protocol.ConfigError, match=field):
            protocol.check_run(bad, (spec,), point_mass)


def test_reference_losses_take_an_env_whose_zero_action_loss_is_of_one_task():
    """envs/base.py's protocol: ``zero_action_loss`` and ``optimal_loss`` are of one task (the
    Brax adapter's is); the protocol vmaps them over a run's tasks."""
    import jax
    import jax.numpy as jnp

    from metairl_jax.protocol.experts import reference_losses

    class OneTask:  # no optimal_loss: the experts are the reference
        name = "one_task"

        def zero_action_loss(self, task):
            assert task.goal_velocity.shape == (2,), "called with a batch"
            return jnp.sum(task.goal_velocity)

    class WithOptimum(OneTask):
        def optimal_loss(self, task):
            assert task.goal_velocity.shape == (2,), "called with a batch"
            return jnp.max(task.goal_velocity)

    tasks = mj.make_env("point_mass").sample_tasks(jax.random.PRNGKey(0), 3)
    v = np.asarray(tasks.goal_velocity)
    zero, ref = reference_losses(OneTask(), tasks, np.arange(3.0))
    np.testing.assert_allclose(zero, v.sum(1), rtol=1e-6)
    np.testing.assert_array_equal(ref, np.arange(3.0))
    np.testing.assert_allclose(reference_losses(WithOptimum(), tasks, None)[1], v.max(1))
