"""The trace tool (experiments/trace.py): one adaptation of a finished run, step by step."""

import json

import numpy as np

from experiments import trace


def test_trace_reruns_one_adaptation_of_a_run_folder(tiny_pma_run, tmp_path, capsys):
    """``experiments.trace`` reruns one (seed, task, k) adaptation of a run folder with the
    run's keys and meta-state: its zero-shot loss is the run's exactly; its final loss is the
    run's up to float rounding (the run vmaps all runs together), which training amplifies;
    bad choices give one error line."""
    out, algo = tiny_pma_run, "policy_meta_airl"
    res = json.loads((out / "results.json").read_text())
    row = next(r for r in res["rows"] if (r["seed"], r["test_task"], r["k"]) == (1, 0, 2))
    args = [str(out), "--algo", algo, "--seed", "1", "--task", "0", "--k", "2"]
    assert trace.main([*args, "--out", str(tmp_path / "t.json")]) == 0
    rows = json.loads((tmp_path / "t.json").read_text())["rows"]
    assert rows[0]["env_steps"] == 0 and len(rows) >= 2
    np.testing.assert_allclose(rows[0]["loss"], row["zero_shot_loss"], rtol=1e-4)
    np.testing.assert_allclose(rows[-1]["loss"], row["loss"], rtol=0.1)
    # a fresh reward normaliser changes f but not the transferred policy's zero-shot loss
    assert trace.main([*args, "--fresh", "reward_stats", "--out", str(tmp_path / "f.json")]) == 0
    fresh = json.loads((tmp_path / "f.json").read_text())["rows"]
    assert fresh[0]["loss"] == rows[0]["loss"] and fresh[0]["f_demos"] != rows[0]["f_demos"]
    # a policy normaliser that forgets its count: same zero-shot policy, then a different run
    assert trace.main([*args, "--fresh", "policy_stats", "--out", str(tmp_path / "p.json")]) == 0
    fresh = json.loads((tmp_path / "p.json").read_text())["rows"]
    assert fresh[0]["loss"] == rows[0]["loss"] and fresh[-1]["loss"] != rows[-1]["loss"]
    capsys.readouterr()
    assert trace.main([*args, "--fresh", "reward,policy"]) == 2
    assert "--fresh 'policy': choose from reward_stats, reward, value" in capsys.readouterr().err
    assert trace.main([*args[:-1], "3"]) == 2
    assert capsys.readouterr().err.strip() == "error: --k 3 is not one of the run's shots (1, 2)"
    assert trace.main([str(tmp_path / "nothing"), "--algo", algo]) == 2
    assert "no readable config.json" in capsys.readouterr().err
