"""Several processes (hosts) of one run: the seed split, process flags, waiting for the
others, merging their folders (and the one-folder-per-algorithm merge's config check)."""

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from experiments.hosts import (
    algo_overrides,
    config_differences,
    from_args,
    main,
    mark_done,
    merge_algos,
    merge_timing,
    seed_block,
    wait_for,
)
from metairl_jax.protocol import ConfigError, from_dict, to_dict

ROOT = Path(__file__).resolve().parents[2]
BASE_ENV = {**os.environ, "METAIRL_NO_BAR": "1"}


def test_seed_blocks_are_contiguous_and_differ_by_at_most_one():
    assert [seed_block(5, 2, p) for p in (0, 1)] == [(0, 3), (3, 2)]
    assert [seed_block(3, 3, p) for p in range(3)] == [(0, 1), (1, 1), (2, 1)]
    for seeds, n in ((7, 3), (10, 4), (4, 4)):
        blocks = [seed_block(seeds, n, p) for p in range(n)]
        assert sum(c for _, c in blocks) == seeds
        assert [f for f, _ in blocks] == [sum(c for _, c in blocks[:p]) for p in range(n)]
        assert max(c for _, c in blocks) - min(c for _, c in blocks) <= 1
    with pytest.raises(ConfigError, match="2 seeds cannot be split over 3 processes"):
        seed_block(2, 3, 0)


def test_process_flags_from_arguments_or_environment(monkeypatch):
    args = SimpleNamespace(num_processes=None, process_id=None, coordinator=None)
    assert not from_args(args).multi
    monkeypatch.setenv("METAIRL_NUM_PROCESSES", "2")
    monkeypatch.setenv("METAIRL_PROCESS_ID", "1")
    monkeypatch.setenv("METAIRL_COORDINATOR", "host:1234")
    h = from_args(args)
    assert (h.num_processes, h.process_id, h.coordinator, h.multi) == (2, 1, "host:1234", True)
    with pytest.raises(ConfigError, match="--process-id 2 must be in"):
        from_args(SimpleNamespace(num_processes=2, process_id=2, coordinator="h:1"))
    monkeypatch.delenv("METAIRL_COORDINATOR")
    with pytest.raises(ConfigError, match="needs --coordinator"):
        from_args(args)
    monkeypatch.setenv("METAIRL_PROCESS_ID", "one")
    with pytest.raises(ConfigError, match="METAIRL_PROCESS_ID='one' is not valid"):
        from_args(args)


def test_waiting_for_hosts_names_the_missing_ones_and_the_merge_command(tmp_path):
    mark_done(tmp_path, 0)
    mark_done(tmp_path, 2)
    with pytest.raises(ConfigError) as e:
        wait_for(tmp_path, 3, timeout_s=0.05, poll_s=0.01)
    assert "hosts [1] have not finished" in str(e.value)
    assert f"python -m experiments.hosts {tmp_path}" in str(e.value)
    mark_done(tmp_path, 1)
    wait_for(tmp_path, 3, timeout_s=0.05, poll_s=0.01)  # all done: returns


def test_config_differences_are_dotted_fields_with_the_second_value():
    a = {"seeds": 5, "meta": {"reward_step": 0.1, "airl": {"optimizer": "trpo"}}}
    b = {"seeds": 5, "meta": {"reward_step": 0.5, "airl": {"optimizer": "trpo"}}, "extra": 1}
    assert config_differences(a, b) == {"meta.reward_step": 0.5, "extra": 1}
    assert config_differences(a, a) == {}


def test_merged_settings_list_an_algorithm_s_own_option_group_for_it_alone():
    """A merged report's per-algorithm settings: a shared meta.* field that differs is listed
    for every algorithm; a group named after an algorithm (meta.meta_rnn.*) only for it."""
    first = {"meta": {"reward_step": 0.1, "meta_rnn": {"reward_step": 0.5}}}
    rnn_none = {"meta": {"reward_step": 0.1, "meta_rnn": {"reward_step": None}}}
    configs = {"airl": first, "meta_attention": rnn_none, "meta_rnn": first}
    assert algo_overrides(first, configs) == {}  # only Meta-RNN reads it, and it agrees
    configs["meta_rnn"] = rnn_none
    assert algo_overrides(first, configs) == {"meta_rnn": {"meta.meta_rnn.reward_step": None}}
    shared = {"meta": {"reward_step": 0.5, "meta_rnn": {"reward_step": 0.5}}}
    configs = {"airl": first, "meta_airl": shared}
    assert algo_overrides(first, configs) == {
        "airl": {"meta.reward_step": 0.1},
        "meta_airl": {"meta.reward_step": 0.5},
    }
    # meta.airl is every IRL generator's AIRL config, not AIRL's own; a plug-in's group is its own
    sa = {"meta": {"airl": {"use_action": True}, "last_task": {"fresh": False}}}
    s_only = {"meta": {"airl": {"use_action": False}, "last_task": {"fresh": True}}}
    got = algo_overrides(sa, {"airl": sa, "policy_meta_airl": s_only, "last_task": s_only})
    assert got == {
        "airl": {"meta.airl.use_action": True},
        "policy_meta_airl": {"meta.airl.use_action": False},
        "last_task": {"meta.airl.use_action": False, "meta.last_task.fresh": True},
    }


def test_merge_lists_only_the_algorithms_with_their_own_settings(tmp_path):
    """One folder per algorithm, the first with no setting of its own (AIRL beside a Meta-RNN
    at another step): the merge records the Meta-RNN's alone and does not fail on AIRL's."""
    src = ROOT / "docs/reports/data/validation/paper_point_mass_meta_rnn/meta_rnn_preset"
    res = json.loads((src / "results.json").read_text())
    res["config"] = to_dict(from_dict(res["config"]))  # the record predates meta.meta_rnn
    timing = json.loads((src / "timing.json").read_text())
    airl = {**res, "algos": ["airl"], "curves": {"airl": res["curves"]["meta_rnn"]}}
    airl["rows"] = [{**row, "algo": "airl"} for row in res["rows"]]
    rnn = json.loads(json.dumps(res))
    step = rnn["config"]["meta"]["meta_rnn"]["reward_step"]
    rnn["config"]["meta"]["meta_rnn"]["reward_step"] = 0.3 if step != 0.3 else 0.4
    for name, r in (("airl", airl), ("meta_rnn", rnn)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(r))
        t = {**timing, "algos": {name: next(iter(timing["algos"].values()))}}
        (tmp_path / name / "timing.json").write_text(json.dumps(t))
    merged = merge_algos(tmp_path / "m", [tmp_path / "airl", tmp_path / "meta_rnn"], report=False)
    assert merged["algos"] == ["airl", "meta_rnn"]
    want = {"meta.meta_rnn.reward_step": rnn["config"]["meta"]["meta_rnn"]["reward_step"]}
    assert merged["algo_overrides"] == {"meta_rnn": want}
    assert len(merged["rows"]) == 2 * len(res["rows"])


def test_host_timings_merge_with_a_resumed_host():
    """Hosts' timings merge as the longest time and the summed env steps; a host that was
    resumed (its timing says after which meta-chunk and adaptation block) does not break the
    merge, and the merged timing says which host it was."""
    fresh = {"meta_train_s": 10.0, "adapt_s": 4.0, "wall_s": 14.0, "env_steps": 1000}
    resumed = {"meta_train_s": 3.0, "adapt_s": 5.0, "wall_s": 8.0, "env_steps": 600}
    resumed["resumed_after"] = {"meta_chunk": 2, "adapt_block": 0}
    after = resumed["resumed_after"]
    for parts, who in (([fresh, resumed], [None, after]), ([resumed, fresh], [after, None])):
        m = merge_timing(parts)
        assert (m["meta_train_s"], m["adapt_s"], m["wall_s"]) == (10.0, 5.0, 14.0)
        assert m["env_steps"] == 1600 and m["resumed_after"] == who
    assert "resumed_after" not in merge_timing([fresh, fresh])


@pytest.mark.slow  # three CLI runs in subprocesses, ~2 min on 2 cores (docs/testing.md)
def test_two_hosts_split_seeds_and_host_0_merges(tmp_path, tiny_cli_args):
    """Two processes under jax.distributed on this machine (one device each) split 3 seeds
    2 + 1; host 0 merges their results into the same rows as a one-process run."""
    import socket

    with socket.socket() as s:
        s.bind(("localhost", 0))
        port = s.getsockname()[1]
    args = ["--algo", "policy_meta_airl", *tiny_cli_args, "--seeds", "3"]
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=1"
    env1 = {**BASE_ENV, "XLA_FLAGS": flags}
    multi = tmp_path / "multi"
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "experiments.run",
                *args,
                "--out",
                str(multi),
                "--num-processes",
                "2",
                "--process-id",
                str(p),
                "--coordinator",
                f"localhost:{port}",
            ],
            cwd=ROOT,
            env=env1,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for p in (0, 1)
    ]
    outs = [p.communicate(timeout=600) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    single = tmp_path / "single"
    r = subprocess.run(
        [sys.executable, "-m", "experiments.run", *args, "--out", str(single)],
        cwd=ROOT,
        env=env1,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    shard = [json.loads((multi / f"host-{p}" / "results.json").read_text()) for p in (0, 1)]
    assert {row["seed"] for row in shard[0]["rows"]} == {0, 1}
    assert {row["seed"] for row in shard[1]["rows"]} == {2}
    merged = json.loads((multi / "results.json").read_text())
    ref = json.loads((single / "results.json").read_text())
    assert merged["config"]["seeds"] == 3 and merged["hosts"] == 2
    assert (multi / "results.csv").is_file()
    assert len(merged["rows"]) == len(ref["rows"]) == 3 * 2 * 2
    for a, b in zip(merged["rows"], ref["rows"], strict=True):
        assert (a["seed"], a["test_task"], a["k"]) == (b["seed"], b["test_task"], b["k"])
        # as in the 8-device test: equal meta-training, adaptation within rounding growth
        np.testing.assert_allclose(a["zero_shot_loss"], b["zero_shot_loss"], rtol=1e-5)
        np.testing.assert_allclose(a["loss"], b["loss"], rtol=0.1)
    assert set(merged["summary"]) == {"policy_meta_airl"}


def test_a_later_folder_replaces_an_algorithm_only_when_asked(tmp_path, capsys):
    """An algorithm rerun alone on the same experts (a preset value of its own changed) takes
    the place of its rows in a folder of several with ``--replace``; without it the shared
    algorithm is refused in one line. The others' rows, curves and times stay as they were."""
    src = ROOT / "docs/reports/data/validation/paper_point_mass_meta_rnn/meta_rnn_preset"
    res = json.loads((src / "results.json").read_text())
    res["config"] = to_dict(from_dict(res["config"]))
    timing = json.loads((src / "timing.json").read_text())
    one = next(iter(timing["algos"].values()))
    both = {**res, "algos": ["airl", "meta_rnn"]}
    both["rows"] = [{**row, "algo": a} for a in ("airl", "meta_rnn") for row in res["rows"]]
    both["curves"] = {a: res["curves"]["meta_rnn"] for a in ("airl", "meta_rnn")}
    again = json.loads(json.dumps(res))
    again["config"]["meta"]["meta_rnn"]["reward_step"] = 0.3
    again["rows"] = [{**row, "loss": row["loss"] + 1.0} for row in again["rows"]]
    for name, r, algos in (("both", both, ("airl", "meta_rnn")), ("rnn", again, ("meta_rnn",))):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(r))
        t = {**timing, "algos": {a: {**one, "wall_s": float(len(name))} for a in algos}}
        (tmp_path / name / "timing.json").write_text(json.dumps(t))
    parts = [str(tmp_path / "both"), str(tmp_path / "rnn")]
    assert main([str(tmp_path / "m"), "--algos", *parts]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "meta_rnn" in err and "--replace" in err, err
    merged = merge_algos(tmp_path / "m", [Path(p) for p in parts], report=False, replace=True)
    assert merged["algos"] == ["airl", "meta_rnn"]
    assert len(merged["rows"]) == 2 * len(res["rows"])
    mine = {(r["seed"], r["test_task"], r["k"]): r["loss"] for r in res["rows"]}
    for row in merged["rows"]:
        want = mine[(row["seed"], row["test_task"], row["k"])] + (row["algo"] == "meta_rnn")
        assert row["loss"] == want, row
    assert merged["algo_overrides"] == {"meta_rnn": {"meta.meta_rnn.reward_step": 0.3}}
    got = json.loads((tmp_path / "m" / "timing.json").read_text())["algos"]
    assert (got["airl"]["wall_s"], got["meta_rnn"]["wall_s"]) == (4.0, 3.0)
