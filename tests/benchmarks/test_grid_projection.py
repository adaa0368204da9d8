"""The paper-grid projection's arithmetic on two hand-made cut runs."""

from __future__ import annotations

import json

import pytest

from benchmarks.grid_projection import project


def _run(path, meta, data_s, algos):
    path.mkdir()
    cfg = {"env": "point_mass", "preset": "paper", "meta": meta}
    (path / "config.json").write_text(json.dumps({"config": cfg}))
    (path / "timing.json").write_text(json.dumps({"data_s": data_s, "algos": algos}))
    return path


def test_projection_scales_meta_training_and_adaptation_only(tmp_path):
    meta = {"meta_iterations": 5, "adapt_timesteps": 100_000}
    cold = _run(
        tmp_path / "c", meta, 600.0, {"x": {"wall_s": 130.0, "meta_train_s": 30.0, "adapt_s": 60.0}}
    )
    warm = _run(
        tmp_path / "w", meta, 50.0, {"x": {"wall_s": 100.0, "meta_train_s": 20.0, "adapt_s": 50.0}}
    )
    res = project(cold, warm)
    assert res["meta_scale"] == 20 and res["adapt_scale"] == 10  # the paper's 100 and 1e6
    a = res["algos"]["x"]
    assert a["meta_train_s"] == pytest.approx(400.0) and a["adapt_s"] == pytest.approx(500.0)
    assert a["rest_s"] == pytest.approx(30.0) and a["compile_s"] == pytest.approx(30.0)
    assert res["total_s"] == pytest.approx(600.0 + 400 + 500 + 30 + 30)  # the cold run's data


def test_runs_with_different_budgets_are_refused(tmp_path):
    a = _run(tmp_path / "a", {"meta_iterations": 5, "adapt_timesteps": 1}, 1.0, {})
    b = _run(tmp_path / "b", {"meta_iterations": 6, "adapt_timesteps": 1}, 1.0, {})
    with pytest.raises(SystemExit, match="same env and meta"):
        project(a, b)
