"""The README's GPU results tables are the stored runs' own numbers: each algorithm row of a
"Results (..., one H200)" section equals the row of the report.md that `experiments.hosts` wrote
from that run's results.json, and that report agrees with the results.json it came from."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
NAMES = {
    "airl": "AIRL (single task)",
    "meta_airl": "Meta-AIRL",
    "policy_meta_airl": "PolicyMetaAIRL",
    "meta_rnn": "Meta-RNN",
}
ALL = tuple(NAMES)
# (README heading, results folder, the algorithms its tables hold)
RUNS = [
    (
        "## Results (HalfCheetahVel, gpu preset cut short, one H200)",
        "h200_run9_half_cheetah_vel_algos",
        ALL,
    ),
    ("## Results (AntVel, gpu preset cut short, one H200)", "h200_run12_ant_vel_algos", ALL),
    (
        "### AntVel: PolicyMetaAIRL at the preset's 512,000 test-task steps (run13)",
        "h200_run13_ant_vel_policy_meta_airl_512k",
        ("policy_meta_airl",),
    ),
]
NUM = re.compile(r"[−-]?\d+\.\d+")


def _numbers(cell_row: str) -> list[float]:
    return [float(x.replace("−", "-")) for x in NUM.findall(cell_row)]


def _rows(text: str, heading: str) -> dict[str, list[list[float]]]:
    """Algorithm rows of the tables after ``heading`` up to the next '## ' or '### ' heading:
    for each name, the numbers of each table in order (loss table first, then the score)."""
    body = text[text.index(heading) :]
    ends = [e for e in (body.find("\n## ", 1), body.find("\n### ", 1)) if e > 0]
    body = body[: min(ends)] if ends else body
    rows: dict[str, list[list[float]]] = {n: [] for n in NAMES.values()}
    for line in body.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        name = cells[0].replace("*", "").strip()
        if line.startswith("|") and name in rows and len(cells) == 4:
            rows[name].append(_numbers(line[line.index("|", 1) :]))
    return rows


@pytest.mark.parametrize(("heading", "run", "algos"), RUNS, ids=[r[1] for r in RUNS])
def test_readme_gpu_tables_are_the_stored_results(heading, run, algos):
    folder = ROOT / "benchmarks" / "results" / "gpu" / run
    ours = _rows((ROOT / "README.md").read_text(), heading)
    report = (folder / "report.md").read_text()
    loss, score = _rows(report, "## Loss"), _rows(report, "## Normalised")
    res = json.loads((folder / "results.json").read_text())
    assert sorted(res["algos"]) == sorted(algos)
    for name in NAMES.values():
        if name not in (NAMES[a] for a in algos):
            assert ours[name] == loss[name] == [], name
            continue
        assert len(ours[name]) == 2 and len(ours[name][0]) == 9, (run, name, ours[name])
        assert ours[name] == loss[name] + score[name], (run, name)
    # the report's loss means are those of results.json's rows
    for algo in algos:
        for j, k in enumerate((1, 10, 100)):
            losses = [r["loss"] for r in res["rows"] if r["algo"] == algo and r["k"] == k]
            assert len(losses) == 15  # 5 seeds × 3 test tasks
            assert abs(np.mean(losses) - ours[NAMES[algo]][0][3 * j]) < 0.006, (run, algo, k)
