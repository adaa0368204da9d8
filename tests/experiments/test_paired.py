"""experiments.paired: two runs one option apart, compared on the same seeds, tasks and demos."""

import json

import numpy as np
import pytest

from experiments.paired import compare, main, table
from metairl_jax.protocol import ConfigError


def _run(shift: float = 0.0, **config) -> dict:
    rng = np.random.default_rng(0)  # the same draw for both runs: the cells are paired
    rows = [
        {"algo": "airl", "seed": s, "test_task": p, "k": k, "score": float(v) + shift}
        for k in (1, 16)
        for s in range(6)
        for p, v in enumerate(rng.normal(0.8, 0.1, 4))
    ]
    cfg = {"shots": [1, 16], "data_seed": 0, "meta": {"reward_step": 0.1}, **config}
    return {"config": cfg, "experts": {"expert_loss": [1.0, 2.0]}, "algos": ["airl"], "rows": rows}


def test_a_shift_in_every_cell_is_decided_and_a_copy_is_not():
    lower = compare(_run(), _run(0.25, meta={"reward_step": 0.5}))
    assert [(r["algo"], r["k"]) for r in lower] == [("airl", 1), ("airl", 16)]
    assert all(r["decided"] and r["sign"] == -1 for r in lower)
    assert lower[0]["iqm_diff"] == pytest.approx(-0.25)
    assert lower[0]["poi"] < 0.5
    same = compare(_run(), _run())
    assert not any(r["decided"] for r in same) and same[0]["iqm_diff"] == 0.0
    assert "**-0.250 [" in table(lower, "score", ("a", "b"))


def test_runs_that_are_not_paired_are_refused():
    with pytest.raises(ConfigError, match="differ in data_seed"):
        compare(_run(), _run(data_seed=1))
    other = _run()
    other["experts"] = {"expert_loss": [1.0, 2.5]}
    with pytest.raises(ConfigError, match="experts"):
        compare(_run(), other)
    with pytest.raises(ConfigError, match="--field 'loss'"):
        compare(_run(), _run(), "loss")


def test_the_command_prints_the_table_or_one_error_line(tmp_path, capsys):
    for name, run in (("a", _run()), ("b", _run(0.25))):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(run))
    assert main([str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    assert "| AIRL (single task) | 1 |" in capsys.readouterr().out
    assert main([str(tmp_path / "a"), str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "not found" in err[0]
    assert main([str(tmp_path / "a"), str(tmp_path / "b"), "--field", "reopt_score"]) == 2
    assert "no algorithm and k with reopt_score" in capsys.readouterr().err
