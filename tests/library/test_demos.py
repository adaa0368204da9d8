import json

import jax
import numpy as np
import pytest

from conftest import stacked_optimal_demos
from metairl_jax.demos import DemoFileError, load_demos, save_demos, task_dict, tasks_from_meta


@pytest.fixture
def saved(tmp_path, point_mass, pm_tasks):
    demos = stacked_optimal_demos(point_mass, pm_tasks, jax.random.PRNGKey(0), 3)
    meta = {
        "env": "point_mass",
        "seed": 0,
        "tasks": task_dict(pm_tasks),
        "expert_loss": [1.0] * 4,
        "optimal_loss": point_mass.optimal_loss(pm_tasks),
        "reference_loss": [1.0] * 4,
        "zero_action_loss": [2.0] * 4,
        "n_train": 4,
    }
    save_demos(tmp_path / "d", demos, meta)
    return tmp_path / "d", demos


def test_round_trip(saved, point_mass, pm_tasks):
    path, demos = saved
    loaded, meta = load_demos(path, point_mass)
    for a, b in zip(loaded, demos, strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert meta["n_tasks"] == 4 and meta["n_demos"] == 3 and meta["format_version"] == 2
    tasks = tasks_from_meta(point_mass, meta)
    np.testing.assert_allclose(tasks.goal_velocity, pm_tasks.goal_velocity, rtol=1e-6)


def test_demos_carry_the_ground_truth_reward_and_the_time_limit(saved, point_mass, pm_tasks):
    """The stored rewards are the env's: an optimal demo's return is minus the analytic
    optimal loss; PointMass episodes end by the time limit only."""
    path, demos = saved
    loaded, meta = load_demos(path, point_mass)
    returns = np.asarray(loaded.reward).sum(-1)  # [tasks, K]
    want = -np.asarray(point_mass.optimal_loss(pm_tasks))[:, None]
    np.testing.assert_allclose(returns, np.broadcast_to(want, returns.shape), rtol=1e-5)
    trunc = np.asarray(loaded.truncated)
    assert trunc[..., -1].all() and not trunc[..., :-1].any() and meta["has_rewards"]


def test_a_version_1_file_loads_without_rewards_and_with_derived_truncation(saved, point_mass):
    path, demos = saved
    npz, js = path.with_suffix(".npz"), path.with_suffix(".json")
    with np.load(npz, allow_pickle=False) as d:
        old = {k: d[k] for k in ("obs", "action", "next_obs", "terminated")}
    np.savez(npz, **old)
    meta = json.loads(js.read_text())
    meta["format_version"] = 1
    del meta["has_rewards"]
    js.write_text(json.dumps(meta))
    loaded, meta = load_demos(path, point_mass)
    assert np.isnan(np.asarray(loaded.reward)).all() and meta["has_rewards"] is False
    np.testing.assert_array_equal(loaded.truncated, demos.truncated)  # last step, no termination
    np.testing.assert_array_equal(loaded.obs, demos.obs)


def _rewrite(path, **arrays):
    with np.load(path.with_suffix(".npz"), allow_pickle=False) as d:
        data = {k: d[k] for k in d.files}
    data.update(arrays)
    for k in [k for k, v in arrays.items() if v is None]:
        data.pop(k)
    np.savez(path.with_suffix(".npz"), **data)


def _obs(path):
    with np.load(path.with_suffix(".npz")) as d:
        return d["obs"]


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda p: _rewrite(p, obs=_obs(p)[:, :, :50]), "obs has shape"),
        (lambda p: _rewrite(p, action=np.full_like(_obs(p), np.nan)), "NaN or inf"),
        (lambda p: _rewrite(p, obs=np.where(_obs(p) > 0, np.inf, _obs(p))), "NaN or inf"),
        (lambda p: _rewrite(p, next_obs=None), "lacks array 'next_obs'"),
        (lambda p: _rewrite(p, obs=_obs(p).astype(np.int32)), "must be floating point"),
        (lambda p: _rewrite(p, action=np.array([{"x": 1}], dtype=object)), "pickled"),
        (lambda p: p.with_suffix(".npz").write_bytes(b"not a zip"), "not a readable .npz"),
        (lambda p: p.with_suffix(".json").write_text("{bad json"), "not valid JSON"),
        (lambda p: p.with_suffix(".json").unlink(), "not found"),
    ],
)
def test_malformed_files_rejected(saved, point_mass, mutate, message):
    path, _ = saved
    mutate(path)
    with pytest.raises(DemoFileError, match=message):
        load_demos(path, point_mass)


def test_pickle_payload_never_executed(saved, point_mass, tmp_path):
    path, _ = saved
    flag = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (open, (str(flag), "w"))

    arr = np.empty(1, dtype=object)
    arr[0] = Evil()
    with np.load(path.with_suffix(".npz")) as d:
        data = {k: d[k] for k in d.files}
    data["obs"] = arr
    np.savez(path.with_suffix(".npz"), **data)  # savez pickles object arrays
    with pytest.raises(DemoFileError, match="pickled"):
        load_demos(path, point_mass)
    assert not flag.exists()


def test_metadata_checks(saved, point_mass, friction):
    path, _ = saved
    with pytest.raises(DemoFileError, match="is for env 'point_mass', not 'point_mass_friction'"):
        load_demos(path, friction)
    meta = json.loads(path.with_suffix(".json").read_text())
    del meta["n_demos"]
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(DemoFileError, match="lacks keys: n_demos"):
        load_demos(path, point_mass)
    meta["n_demos"], meta["format_version"] = 3, 99
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(DemoFileError, match="format version 99"):
        load_demos(path, point_mass)
