"""benchmarks/demo_regen.py: on the CPU demos rolled out again from stored experts are the
same bit for bit, against the run's demos.npz and against a saved rollout."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def test_demos_rolled_out_again_on_the_cpu_are_the_same(tmp_path, tiny_pma_run):
    from benchmarks import demo_regen

    out = tmp_path / "regen.jsonl"
    saved = tmp_path / "again"
    assert demo_regen.main([str(tiny_pma_run), "--out", str(out), "--save", str(saved)]) == 0
    args = [str(tiny_pma_run), "--out", str(out), "--reference", str(saved)]
    assert demo_regen.main(args) == 0
    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(records) == 2 and records[1]["reference"] == str(saved)
    for rec in records:
        assert {"obs", "action", "next_obs"} <= set(rec["diffs"])
        assert all(mx == 0.0 and frac == 0.0 for mx, frac in rec["diffs"].values()), rec
    assert (
        json.loads(saved.with_suffix(".json").read_text())["sha256"]
        == json.loads((tiny_pma_run / "demos.json").read_text())["sha256"]
    )
