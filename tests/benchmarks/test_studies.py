"""The one-off studies (benchmarks/studies/README.md) still import and print their --help, so
that a documented answer can be rerun; and each has its row in that README."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[2] / "benchmarks" / "studies"
SCRIPTS = sorted(p.name for p in STUDIES.glob("*.py"))


def test_every_study_has_its_row():
    readme = (STUDIES / "README.md").read_text()
    assert SCRIPTS and all(f"| `{name}` |" in readme for name in SCRIPTS)


@pytest.mark.parametrize("name", SCRIPTS)
def test_a_study_prints_its_help(name):
    out = subprocess.run(
        [sys.executable, str(STUDIES / name), "--help"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=STUDIES.parents[1],
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "usage" in out.stdout.lower()


def test_policy_spread_reads_the_last_checkpoint_s_log_std(tmp_path, capsys):
    """The study reads the policy's log std of the last meta-training checkpoint, per seed."""
    import numpy as np
    import orbax.checkpoint as ocp

    sys.path.insert(0, str(STUDIES))
    import policy_spread

    ck = ocp.StandardCheckpointer()
    for step, width in ((5, 0.1), (6, 0.8)):
        tree = {
            "airl": {
                "policy": {"policy": {"params": {"log_std": np.full((2, 3), width)}}},
                "reward": {"params": {"log_std": np.zeros((2, 3))}},  # not the policy's
            }
        }
        ck.save((tmp_path / "checkpoints" / "pemirl" / str(step) / "default").absolute(), tree)
        ck.wait_until_finished()
    step, per_seed = policy_spread.log_std(tmp_path, "pemirl")
    assert step == 6 and np.allclose(per_seed, [0.8, 0.8])
    assert policy_spread.main([str(tmp_path)]) == 0
    assert "2.23" in capsys.readouterr().out  # e^0.8


def test_oom_halving_runs_a_group_that_fits_whole_and_equals_each_run_alone(tmp_path, capsys):
    """Where the group fits (the CPU, tiny runs), it is vmapped whole, once, and each run's
    numbers are its own; the halving itself: tests/library/test_groups.py."""
    import json

    sys.path.insert(0, str(STUDIES))
    import oom_halving

    out = tmp_path / "oom.jsonl"
    assert oom_halving.main(["--runs", "4", "--mib", "1", "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["groups_tried"] == [4] and record["equal_to_runs_alone"] is True
    assert record["runs"] == 4 and record["mib_per_run"] == 1


def test_reopt_by_task_samples_the_run_s_goals_and_fits_the_loss_line(tmp_path, capsys):
    """The study samples the run's test tasks again (their goals are the zero action's loss
    per step, which the run measured) and fits the reoptimised loss per step over v_g: on
    losses made as 0.5 + v_g a step the line is 0.50 + 1.00 · v_g."""
    import json
    import shutil

    sys.path.insert(0, str(STUDIES))
    import reopt_by_task

    run = STUDIES.parents[1] / "docs/reports/data/gpu/h100_run51/half_cheetah_vel_three"
    v_g, env, T = reopt_by_task.goal_velocities(run)
    v_g = [float(v) for v in v_g]
    res = json.loads((run / "results.json").read_text())
    zero = {r["test_task"]: r["zero_action_loss"] / T for r in res["rows"]}
    assert env == "half_cheetah_vel" and T == 150 and len(v_g) == len(zero) == 5
    assert max(abs(zero[t] - v) for t, v in enumerate(v_g)) < 0.05, (zero, v_g)
    shutil.copy(run / "config.json", tmp_path / "config.json")
    rows = [
        {"algo": "airl", "test_task": t, "k": 1, "zero_action_loss": T * v, "loss": T * v,
         "reopt_loss": T * (0.5 + v) + d}
        for t, v in enumerate(v_g) for d in (-3.0, 3.0)
    ]  # fmt: skip
    (tmp_path / "results.json").write_text(json.dumps({"algos": ["airl"], "rows": rows}))
    assert reopt_by_task.main([str(tmp_path)]) == 0
    assert "reoptimised per step ≈ 0.50 + 1.00 · v_g" in capsys.readouterr().out
