"""The validation rule's two parts (benchmarks/validation_rule.py) on hand-made finished runs:
an option decidedly above on the IQM still fails the rule where it fails more runs."""

from __future__ import annotations

import json

from benchmarks import validate, validation_rule


def _run(path, scores_by_k, algo="policy_meta_airl"):
    """A finished run with one row per seed × k of the given scores (one test task)."""
    path.mkdir(parents=True)
    rows = [
        {"algo": algo, "k": k, "seed": s, "test_task": 0, "score": v,
         "zero_action_loss": 10.0, "reference_loss": 0.0}
        for k, scores in scores_by_k.items() for s, v in enumerate(scores)
    ]  # fmt: skip
    e = {"score": {"mean": 0.0, "std": 0.0}}
    clip = path.name == "clip_preset"  # the option differs from its reference in one field
    config = {"shots": sorted(scores_by_k), "meta": {"airl": {"ppo": {"clip_value": clip}}}}
    res = {"algos": [algo], "config": config, "rows": rows,
           "summary": {algo: {str(k): e for k in scores_by_k}}}  # fmt: skip
    (path / "results.json").write_text(json.dumps(res))


REF = [0.80, 0.82, 0.84, 0.86, 0.88, 0.90]


def _sweep(tmp_path, option_k4):
    _run(tmp_path / "clip_preset", {1: REF, 4: REF})
    _run(tmp_path / "clip_value_off", {1: [v + 0.05 for v in REF], 4: option_k4})
    return {v["option"]: v for v in validate.verdicts(tmp_path)}


def test_an_option_decidedly_above_without_more_failures_passes(tmp_path):
    v = _sweep(tmp_path, REF)
    assert set(v) == {"clip_value_off"}  # the preset's own run gets no verdict
    assert v["clip_value_off"]["iqm_passes"] and v["clip_value_off"]["passes"]
    assert v["clip_value_off"]["decided"] == ["policy_meta_airl +0.050"]


def test_one_more_failed_run_at_any_k_keeps_the_preset(tmp_path):
    """One seed far below at k = 4: the k = 1 IQM still passes, the failure part does not."""
    v = _sweep(tmp_path, [*REF[:-1], -3.0])["clip_value_off"]
    assert v["iqm_passes"] and not v["passes"]
    assert v["worse_failures"] == ["policy_meta_airl k=4: 1 vs 0"]


def test_a_failure_the_reference_shares_does_not_count(tmp_path):
    _run(tmp_path / "clip_preset", {1: REF, 4: [*REF[:-1], -2.0]})
    _run(tmp_path / "clip_value_off", {1: [v + 0.05 for v in REF], 4: [*REF[:-1], -3.0]})
    assert validate.verdicts(tmp_path)[0]["passes"]


def test_an_option_below_for_one_algorithm_is_kept(tmp_path):
    _run(tmp_path / "clip_preset", {1: REF})
    _run(tmp_path / "clip_value_off", {1: [v - 0.05 for v in REF]})
    v = validate.verdicts(tmp_path)[0]
    assert not v["iqm_passes"] and not v["passes"] and v["worse_failures"] == []


def test_a_folder_without_finished_options_is_one_clear_line(tmp_path, capsys):
    assert validation_rule.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: folders:"), err


def test_the_stored_rule_table_is_what_the_script_writes():
    """docs/reports/data/validation_rule.md is this script's output on every stored sweep."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    folders = sorted(p for p in (root / "docs/reports/data/validation").iterdir() if p.is_dir())
    stored = (root / "docs/reports/data/validation_rule.md").read_text()
    assert validate.markdown(folders) == stored
