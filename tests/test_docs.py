"""The README's GPU results tables are the stored runs' own numbers: each algorithm row of a
"Results (..., one H200)" section equals the row of the report.md that `experiments.hosts` wrote
from that run's results.json, and that report agrees with the results.json it came from."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
RUNS = {
    "HalfCheetahVel": "h200_run9_half_cheetah_vel_algos",
    "AntVel": "h200_run12_ant_vel_algos",
}
NAMES = ("AIRL (single task)", "Meta-AIRL", "PolicyMetaAIRL", "Meta-RNN")
ALGOS = ("airl", "meta_airl", "policy_meta_airl", "meta_rnn")
NUM = re.compile(r"[−-]?\d+\.\d+")


def _numbers(cell_row: str) -> list[float]:
    return [float(x.replace("−", "-")) for x in NUM.findall(cell_row)]


def _rows(text: str, heading: str) -> dict[str, list[list[float]]]:
    """Algorithm rows of the tables after ``heading`` up to the next '## ' heading: for each
    name, the numbers of each table in order (loss table first, then the score table)."""
    body = text[text.index(heading) :]
    end = body.find("\n## ", 1)
    body = body if end < 0 else body[:end]
    rows: dict[str, list[list[float]]] = {n: [] for n in NAMES}
    for line in body.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        name = cells[0].replace("*", "").strip()
        if line.startswith("|") and name in rows and len(cells) == 4:
            rows[name].append(_numbers(line[line.index("|", 1) :]))
    return rows


@pytest.mark.parametrize("env", sorted(RUNS))
def test_readme_gpu_tables_are_the_stored_results(env):
    folder = ROOT / "benchmarks" / "results" / "gpu" / RUNS[env]
    readme = (ROOT / "README.md").read_text()
    heading = f"## Results ({env}, gpu preset cut short, one H200)"
    ours = _rows(readme, heading)
    report = (folder / "report.md").read_text()
    loss, score = _rows(report, "## Loss"), _rows(report, "## Normalised")
    for n in NAMES:
        assert len(ours[n]) == 2 and len(ours[n][0]) == 9, (env, n, ours[n])
        assert ours[n] == loss[n] + score[n], (env, n)
    # the report's loss means are those of results.json's rows
    res = json.loads((folder / "results.json").read_text())
    for algo, name in zip(ALGOS, NAMES, strict=True):
        for j, k in enumerate((1, 10, 100)):
            losses = [r["loss"] for r in res["rows"] if r["algo"] == algo and r["k"] == k]
            assert len(losses) == 15  # 5 seeds × 3 test tasks
            mean = ours[name][0][3 * j]
            assert abs(np.mean(losses) - mean) < 0.006, (env, algo, k)
