"""docs/your-own-env.md: a Brax env on MJX as a task family (envs/brax_adapter.py). The page's
module alone, as a user would save it: each task steps with its own model and reward, the
user's Brax env keeps its system, and (slow) every algorithm of the paper runs on it through
the CLI; brax's hopper as a goal-velocity family (slow)."""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from cli_helpers import env_plugin_on_path

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "your-own-env.md"


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    with env_plugin_on_path(PAGE, "cart_target", tmp_path, monkeypatch):
        yield "cart_target"


def test_each_task_steps_with_its_own_model_and_reward(plugin):
    """Two tasks of one vmapped step from the same state and action: the pole's mass of each
    (the model field the task sets) changes where the pole goes; the reward is the page's; the
    Brax env's own system is left as it was; the episode ends at episode_length (truncated)."""
    import importlib

    from metairl_jax.envs import make

    importlib.import_module(plugin)
    env = make("cart_target", episode_length=3)
    mass_before = np.asarray(env.env.sys.body_mass)
    tasks = env.sample_tasks(jax.random.PRNGKey(0), 2)
    heavy = tasks.replace(pole_mass=jnp.array([2.5, 7.5]), target=jnp.array([0.3, 0.3]))
    same = tasks.replace(pole_mass=jnp.array([5.0, 5.0]), target=jnp.array([0.3, 0.3]))
    key = jax.random.PRNGKey(1)  # both tasks from one initial state
    a = jnp.full((env.action_size,), 0.7)

    @jax.jit
    @jax.vmap
    def run(t):  # one program: three steps and the zero action's loss
        s, _ = jax.lax.scan(lambda s, _: (env.step(s, a, t), None), env.reset(key, t), None, 3)
        return s, env.zero_action_loss(t)

    (s_heavy, _), (s_same, z) = run(heavy), run(same)
    np.testing.assert_array_equal(s_same.obs[0], s_same.obs[1])  # one model, one path
    pole = slice(1, 2)  # obs = [cart x, pole angle, their velocities]
    assert not np.allclose(s_heavy.obs[0, pole], s_heavy.obs[1, pole])
    np.testing.assert_allclose(
        s_heavy.reward, 1.0 - np.abs(s_heavy.obs[:, 0] - 0.3) - 1e-3 * 0.49, rtol=1e-5
    )
    assert s_heavy.truncated.all() and (s_heavy.t == 3).all()
    np.testing.assert_array_equal(np.asarray(env.env.sys.body_mass), mass_before)
    assert np.isfinite(z).all() and (z < 0).all()  # 1 per step while up: a negative loss


def test_a_non_mjx_brax_env_is_refused_with_one_line():
    from brax import envs as brax_envs

    from metairl_jax.envs.brax_adapter import BraxTaskFamily

    env = brax_envs.get_environment("inverted_pendulum", backend="generalized")
    with pytest.raises(ValueError, match="must run on the MJX backend .* got 'generalized'"):
        BraxTaskFamily("x", env, lambda k, n: None, 10)


@pytest.mark.slow  # MJX programs compile for minutes on a CPU (docs/testing.md)
def test_the_pages_family_runs_every_paper_algorithm_through_the_cli(
    plugin, tmp_path, tiny_cli_args
):
    from experiments.run import main

    out = tmp_path / "run"
    args = [*tiny_cli_args, "--set", "expert.ppo.n_envs=4", "--set", "meta.airl.ppo.n_envs=4"]
    code = main(["--import", plugin, "--env", plugin, "--algo", "all", "--out", str(out), *args])
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert set(res["algos"]) == {"airl", "meta_airl", "policy_meta_airl", "meta_rnn"}
    assert all(np.isfinite(r["loss"]) for r in res["rows"])


@pytest.mark.slow
def test_hopper_is_a_goal_velocity_family(tmp_path, tiny_cli_args):
    """brax's hopper through the adapter: the reward is −|v − v_g| − 1e-3‖a‖² on the root's
    velocity, and a tiny AIRL run finishes through the CLI."""
    from cli_helpers import env_registry_tables

    from experiments.run import main
    from metairl_jax.envs import registry
    from metairl_jax.envs.brax_adapter import hopper_vel

    env = hopper_vel(episode_length=5)
    tasks = env.sample_tasks(jax.random.PRNGKey(0), 2)
    s = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), 2), tasks)
    a = jnp.full((2, env.action_size), 0.2)
    after = jax.jit(jax.vmap(env.step))(s, a, tasks)
    want = -np.abs(after.velocity - tasks.goal_velocity) - 1e-3 * 3 * 0.04
    np.testing.assert_allclose(after.reward, want, rtol=1e-5)
    saved = [(t, dict(t)) for t in env_registry_tables()]
    try:  # the quick preset's PointMass config, which the tiny flags cut to seconds of work
        registry.register("hopper_vel", hopper_vel, presets_from="point_mass")
        out = tmp_path / "hopper"
        args = [*tiny_cli_args, "--set", "expert.ppo.n_envs=4", "--set", "meta.airl.ppo.n_envs=4"]
        assert main(["--env", "hopper_vel", "--algo", "airl", "--out", str(out), *args]) == 0
    finally:
        for t, before in saved:
            t.clear()
            t.update(before)
