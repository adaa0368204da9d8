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
    args += ["--set", "meta.last_task_airl.fresh_test_policy=true"]  # its own option group
    code = main(["--import", plugin, "--algo", "last_task_airl", "--out", str(out), *args])
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert res["algos"] == ["last_task_airl"]
    assert res["config"]["meta"]["last_task_airl"] == {"fresh_test_policy": True}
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


def test_a_plug_in_s_option_group_is_set_listed_checked_and_stored(plugin, capsys):
    """``AlgorithmSpec.options``: ``--set meta.NAME.FIELD`` reaches the spec through
    ``configure``, ``--print-config`` lists it, config.json's form loads back equal without
    the module's classes, and a bad value is one line, exit 2, before anything compiles."""
    import importlib

    from experiments.run import main
    from metairl_jax.algorithms.spec import resolve_spec
    from metairl_jax.protocol import ExperimentConfig, apply_sets, from_dict, to_dict

    spec = importlib.import_module(plugin).SPEC
    cfg = apply_sets(ExperimentConfig(), ["meta.last_task_airl.fresh_test_policy=true"])
    assert cfg.meta.options(spec).fresh_test_policy is True
    assert resolve_spec(spec, cfg.meta).policy.fresh_test_policy is True
    default = resolve_spec(spec, ExperimentConfig().meta).policy
    assert default.fresh_test_policy is False  # the spec's own default where nothing is set
    back = from_dict(json.loads(json.dumps(to_dict(cfg))))
    assert back == cfg and hash(back) == hash(cfg)

    base = ["--import", plugin, "--algo", "last_task_airl"]
    assert main([*base, "--print-config"]) == 0
    assert "meta.last_task_airl.fresh_test_policy = False" in capsys.readouterr().out
    for bad, says in (
        ("meta.last_task_airl.fresh_test_policy=maybe", "expected true or false"),
        ("meta.last_task_airl.nope=1", "unknown config field 'nope'"),
        ("meta.no_such_group.x=1", "plug-in groups: last_task_airl"),
    ):
        assert main([*base, "--set", bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and says in err, err


def test_an_option_group_must_be_plain_and_not_shadow_a_built_in_group():
    import dataclasses

    from metairl_jax import algorithms
    from metairl_jax.algorithms import AlgorithmSpec
    from metairl_jax.protocol import ConfigError

    @dataclasses.dataclass(frozen=True)
    class Nested:
        inner: algorithms.MetaAIRLOptions = algorithms.MetaAIRLOptions()

    @dataclasses.dataclass(frozen=True)
    class Plain:
        x: float = 1.0

        def check(self, label):
            if self.x <= 0:
                raise ValueError(f"{label}.x={self.x} must be > 0")

    before = dict(algorithms.ALGORITHMS)
    try:
        with pytest.raises(ValueError, match="MetaConfig field"):
            algorithms.register(AlgorithmSpec("recurrent", options=Plain()))
        with pytest.raises(ValueError, match="plain values"):
            algorithms.register(AlgorithmSpec("toy_nested", options=Nested()))
        with pytest.raises(ValueError, match="dataclass instance"):
            algorithms.register(AlgorithmSpec("toy_class", options=Plain))
        spec = algorithms.register(AlgorithmSpec("toy_plain", options=Plain()))
        cfg = algorithms.MetaConfig().with_options(spec, Plain(x=-1.0))
        # the Python API's check, before anything is traced
        with pytest.raises(ConfigError, match=r"meta\.toy_plain\.x=-1.0 must be > 0"):
            algorithms.base._check_config(spec, cfg)
        with pytest.raises(TypeError, match="Plain"):
            cfg.with_options(spec, Nested())
    finally:
        algorithms.ALGORITHMS.clear()
        algorithms.ALGORITHMS.update(before)
