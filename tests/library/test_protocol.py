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
