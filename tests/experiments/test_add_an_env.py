"""docs/add-an-env.md's worked example: its code block alone, as a module of its own,
registered through ``--import`` and run end to end by the CLI, then reported."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jax
import numpy as np
import pytest
from cli_helpers import env_plugin_on_path

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "add-an-env.md"


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """The page's module on the path; the env registry and sys.modules as they were after."""
    with env_plugin_on_path(PAGE, "goal_position", tmp_path, monkeypatch):
        yield "goal_position"


def test_the_pages_env_keeps_the_contract(plugin):
    """The page's env: zero-action loss as stated, reward_model equal to step's reward, a
    vmapped step over tasks."""
    import importlib

    from metairl_jax.envs import make

    importlib.import_module(plugin)
    env = make("goal_position")
    tasks = env.sample_tasks(jax.random.PRNGKey(0), 4)
    states = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), 4), tasks)
    total = 0.0
    for _ in range(env.episode_length):
        states = jax.vmap(env.step)(states, np.zeros((4, 2), np.float32), tasks)
        total = total + states.reward
    np.testing.assert_allclose(-total, env.zero_action_loss(tasks), rtol=1e-5)
    a = np.full((4, 2), 0.3, np.float32)
    after = jax.vmap(env.step)(states, a, tasks)
    r, nxt = env.reward_model(states.obs, a, tasks)
    np.testing.assert_allclose(r, after.reward, rtol=1e-6)
    np.testing.assert_allclose(nxt, after.obs, rtol=1e-6)


def test_the_pages_env_runs_through_the_cli_and_is_reported(plugin, tmp_path, tiny_cli_args):
    from experiments.report import main as report
    from experiments.run import main

    out = tmp_path / "run"
    args = [a for a in tiny_cli_args if a != "--no-report"]
    code = main(["--import", plugin, "--env", plugin, "--algo", "airl", "--out", str(out), *args])
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert res["env"] == "goal_position" and res["config"]["env"] == "goal_position"
    assert all(math.isfinite(r["loss"]) for r in res["rows"])
    assert "epic" in res["rows"][0]  # reward_model given: EPIC is scored
    assert "GoalPosition" in (out / "report.md").read_text()
    assert report([str(out)]) == 0


def test_a_plug_in_env_takes_the_presets_of_the_env_it_names(plugin):
    import dataclasses
    import importlib

    from metairl_jax.envs import register
    from metairl_jax.protocol import preset

    importlib.import_module(plugin)
    got, base = preset("quick", "goal_position"), preset("quick", "point_mass")
    assert got.env == "goal_position"
    assert dataclasses.replace(got, env="point_mass") == base
    with pytest.raises(ValueError, match="presets_from"):
        register("other_env", object, presets_from="goal_position")
