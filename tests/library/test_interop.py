"""Demos to and from episode dicts, imitation trajectories and Minari datasets: every field
survives the round trip, episodes split where an env reset inside a demo row, and lengths the
fixed-shape Demos cannot hold are refused by name."""

import sys
import types
from dataclasses import dataclass

import jax
import numpy as np
import pytest

from metairl_jax import interop
from metairl_jax.demos import optimal_demos
from metairl_jax.types import Demos


@pytest.fixture(scope="module")
def demos(point_mass, pm_tasks):
    task = jax.tree.map(lambda a: a[0], pm_tasks)
    return optimal_demos(point_mass, task, jax.random.PRNGKey(0), 3)


def _equal(a: Demos, b: Demos):
    for name, x, y in zip(Demos._fields, a, b, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)


def test_episode_dicts_round_trip(demos, point_mass, pm_tasks):
    eps = interop.demos_to_episodes(demos)
    assert len(eps) == 3
    t = point_mass.episode_length
    assert eps[0]["observations"].shape == (t + 1, point_mass.observation_size)
    assert eps[0]["truncations"][-1] and not eps[0]["terminations"].any()
    ret = -float(point_mass.optimal_loss(jax.tree.map(lambda a: a[0], pm_tasks)))
    np.testing.assert_allclose(eps[0]["rewards"].sum(), ret, rtol=1e-5)
    _equal(interop.episodes_to_demos(eps, t), demos)


def test_a_row_that_terminated_early_splits_and_short_episodes_are_refused():
    obs = np.arange(6 * 2, dtype=np.float32).reshape(1, 6, 2)
    term = np.zeros((1, 6), bool)
    term[0, 3] = True  # the env terminated at step 3 and reset inside the row
    d = Demos(obs, np.ones((1, 6, 1), np.float32), obs + 100, term, np.ones((1, 6)), None)
    eps = interop.demos_to_episodes(d)
    assert [len(e["actions"]) for e in eps] == [4, 2]
    assert eps[0]["terminations"][-1] and not eps[0]["truncations"].any()
    assert eps[1]["truncations"][-1] and not eps[1]["terminations"].any()  # its data ran out
    np.testing.assert_array_equal(eps[0]["observations"][-1], obs[0, 3] + 100)  # next_obs
    with pytest.raises(ValueError, match="episode 0 has 4 steps .* need 6 steps"):
        interop.episodes_to_demos(eps, 6)
    with pytest.raises(ValueError, match="one task"):
        interop.demos_to_episodes(Demos(obs[None], obs[None], obs[None], term[None]))


@pytest.fixture
def imitation_types(monkeypatch):
    """imitation's trajectory types; a stand-in with their fields where it is not installed
    (it needs torch: the `imitation` extra)."""
    try:
        from imitation.data import types as real

        return real
    except ImportError:
        pass

    @dataclass(frozen=True)
    class Trajectory:
        obs: np.ndarray
        acts: np.ndarray
        infos: object
        terminal: bool

    @dataclass(frozen=True)
    class TrajectoryWithRew(Trajectory):
        rews: np.ndarray = None

    mod = types.ModuleType("imitation.data.types")
    mod.Trajectory, mod.TrajectoryWithRew = Trajectory, TrajectoryWithRew
    for name in ("imitation", "imitation.data"):
        monkeypatch.setitem(sys.modules, name, types.ModuleType(name))
    monkeypatch.setitem(sys.modules, "imitation.data.types", mod)
    return mod


def test_imitation_trajectories_round_trip(demos, point_mass, imitation_types):
    trajs = interop.to_imitation(demos)
    assert len(trajs) == 3 and all(isinstance(t, imitation_types.TrajectoryWithRew) for t in trajs)
    assert trajs[0].obs.shape[0] == trajs[0].acts.shape[0] + 1 and not trajs[0].terminal
    _equal(interop.from_imitation(trajs, point_mass.episode_length), demos)
    plain = interop.to_imitation(demos, with_rewards=False)
    assert type(plain[0]) is imitation_types.Trajectory
    back = interop.from_imitation(plain, point_mass.episode_length)
    assert np.isnan(back.reward).all()
    np.testing.assert_array_equal(back.obs, demos.obs)


def test_minari_dataset_round_trip(demos, point_mass, tmp_path, monkeypatch):
    minari = pytest.importorskip("minari")  # in the test extra; optional for users
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    ds = interop.to_minari(demos, "metairl/pointmass-test-v0", point_mass, author="tests")
    assert ds.total_episodes == 3 and ds.total_steps == 3 * point_mass.episode_length
    again = minari.load_dataset("metairl/pointmass-test-v0")
    back = interop.from_minari(again, point_mass.episode_length)
    for name in Demos._fields:
        np.testing.assert_allclose(
            np.asarray(getattr(back, name), np.float64),
            np.asarray(getattr(demos, name), np.float64),
            rtol=1e-6,
            err_msg=name,
        )


def test_a_missing_optional_module_is_one_error_of_both_kinds():
    """One helper for every optional extra: a ConfigError (the CLI's one line) that is also an
    ImportError (what a Python caller catches), naming the feature and the install."""
    from metairl_jax.checks import ConfigError, MissingDependency, optional_module

    with pytest.raises(MissingDependency) as e:
        optional_module("no_such_module_xyz", "--feature", "'metairl-jax[extra]'")
    assert isinstance(e.value, ConfigError) and isinstance(e.value, ImportError)
    want = "--feature needs no_such_module_xyz, which is not installed: pip install"
    assert str(e.value) == want + " 'metairl-jax[extra]'"
    assert optional_module("json", "--x", "x").dumps([1]) == "[1]"
