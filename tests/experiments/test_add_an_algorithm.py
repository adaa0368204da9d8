"""docs/add-an-algorithm.md's worked example: its code block alone, as a module of its own,
registered through ``--import`` and run end to end by the CLI, then reported."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from cli_helpers import plugin_on_path

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "add-an-algorithm.md"


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """The page's module on the path; the registry and sys.modules as they were after."""
    from metairl_jax import algorithms

    with plugin_on_path(PAGE, "last_task_airl", tmp_path, monkeypatch, [algorithms.ALGORITHMS]):
        yield "last_task_airl"


def test_the_pages_algorithm_runs_through_the_cli_and_is_reported(
    plugin, tmp_path, tiny_cli_args, tiny_pma_run
):
    from experiments.report import main as report
    from experiments.run import main

    out = tmp_path / "run"
    # the shared tiny run's experts and no reoptimisation: what is new here is the algorithm
    args = [a for a in tiny_cli_args if a != "--no-report"]
    args += ["--experts", str(tiny_pma_run), "--set", "reoptimize=false"]
    code = main(["--import", plugin, "--algo", "last_task_airl", "--out", str(out), *args])
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert res["algos"] == ["last_task_airl"]
    losses = [r["loss"] for r in res["rows"]]
    assert len(losses) == 2 * 2 * 2 and all(math.isfinite(x) for x in losses)  # seeds × tasks × k
    assert "Last-task AIRL" in (out / "report.md").read_text()
    assert report([str(out)]) == 0  # the report rebuilds from the folder, the module loaded


def test_a_spec_registers_once_with_its_label_and_a_name_derived_index():
    """``register`` fills the label and index, refuses a second registration of a name or a
    reserved one, and the derived index is the name's alone."""
    from metairl_jax import algorithms
    from metairl_jax.algorithms import AlgorithmSpec

    before = dict(algorithms.ALGORITHMS)
    try:
        spec = algorithms.register(AlgorithmSpec("toy_a"))
        assert spec.label == "toy_a" and spec.rng_index >= 1000
        assert algorithms.get("toy_a") is spec and "toy_a" in algorithms.names()
        assert "toy_a" in algorithms.names("extension") and "toy_a" not in algorithms.names("paper")
        algorithms.ALGORITHMS.pop("toy_a")
        assert algorithms.register(AlgorithmSpec("toy_a")).rng_index == spec.rng_index
        for bad in ("toy_a", "expert", "all", "not a name"):
            with pytest.raises(ValueError, match="toy_a|expert|all|identifier"):
                algorithms.register(AlgorithmSpec(bad))
        with pytest.raises(ValueError, match="RNG index 0 is airl's"):
            algorithms.register(AlgorithmSpec("toy_b", rng_index=0))
        with pytest.raises(ValueError, match="family"):
            algorithms.register(AlgorithmSpec("toy_c", family="mine"))
    finally:
        algorithms.ALGORITHMS.clear()
        algorithms.ALGORITHMS.update(before)


def test_a_bad_import_is_one_line_and_exit_2(capsys):
    from experiments.run import main

    assert main(["--import", "no_such_module_here", "--algo", "airl"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--import no_such_module_here" in err
