"""Runs on one experts folder share their demos and ground truth (experiments/common.py), and
a resumed run whose demo files stayed behind goes on only if they come out the same."""

from __future__ import annotations

import dataclasses
import json
import shutil
import threading
import time
import types

import jax.numpy as jnp
import numpy as np
import pytest

from experiments import common
from experiments.experiment import _check_same_demos
from metairl_jax.checkpoint import Checkpointer
from metairl_jax.demos import load_demos, save_demos
from metairl_jax.protocol import ConfigError, ExperimentConfig, override
from tests.experiments.cli_helpers import run_cli


def test_the_key_follows_the_data_fields_and_not_the_learning_ones():
    cfg = ExperimentConfig()
    same = [
        override(cfg, "meta.meta_iterations", "7"),
        override(cfg, "meta.airl.use_action", "false"),
        override(cfg, "chunk", "3"),
        dataclasses.replace(cfg, preset="paper", reoptimize_shots=(1, 8)),
    ]
    other = [
        dataclasses.replace(cfg, seeds=20),
        dataclasses.replace(cfg, data_seed=1),
        dataclasses.replace(cfg, n_test_tasks=4),
        override(cfg, "reopt.iterations", "3"),
        override(cfg, "expert.iterations", "3"),
    ]
    assert {common.key(c) for c in same} == {common.key(cfg)}
    assert len({common.key(c) for c in [cfg, *other]}) == 1 + len(other)


def test_a_second_run_waits_for_the_lock(tmp_path):
    order = []
    held = threading.Event()

    def first():
        with common.locked(tmp_path / "c") as ok:
            assert ok
            held.set()
            time.sleep(0.3)
            order.append("first done")

    t = threading.Thread(target=first)
    t.start()
    held.wait()
    with common.locked(tmp_path / "c") as ok:
        order.append("second in")
    t.join()
    assert ok and order == ["first done", "second in"]


def test_a_folder_that_cannot_be_written_shares_nothing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with common.locked(blocker / "common" / "k") as ok:
        assert ok is False
    with common.locked(None) as ok:
        assert ok is False


def test_runs_of_two_algorithms_on_one_experts_folder_share_demos_and_ground_truth(
    tmp_path, capsys, tiny_cli_args, tiny_pma_run
):
    experts = tmp_path / "experts"
    shutil.copytree(tiny_pma_run, experts, ignore=shutil.ignore_patterns("common"))
    runs = {}
    for algo in ("airl", "policy_meta_airl"):
        runs[algo] = tmp_path / algo
        args = ["--algo", algo, "--experts", str(experts), "--out", str(runs[algo])]
        code, err = run_cli([*args, *tiny_cli_args], capsys)
        assert code == 0, err
    first, second = ((runs[a] / "run.log").read_text() for a in runs)
    assert "rolling out demos" in first and "fresh PPO on the true reward" in first
    assert "demos taken from" in second and "rolling out demos" not in second
    assert "ground truth: taken from" in second and "on the true reward" not in second
    names = common.demo_files(runs["airl"])
    assert "demos_seed1.npz" in names and names == common.demo_files(runs["policy_meta_airl"])
    for name in [*names, common.GROUND_TRUTH]:
        a, b = (runs[algo] / name for algo in runs)
        assert a.read_bytes() == b.read_bytes(), name
    (shared,) = (experts / "common").iterdir()
    assert shared.name == common.key(_stored_config(runs["airl"]))
    # a common set whose .npz stayed behind (too big to carry) is not taken: rolled out again
    (shared / "demos_seed1.npz").unlink()
    assert not common.take_demos(shared, tmp_path / "third")
    # a run resumed without its .npz files rolls them out again and checks their digests
    for f in runs["airl"].glob("demos*.npz"):
        f.unlink()
    args = ["--algo", "airl", "--experts", str(experts), "--resume", str(runs["airl"])]
    code, err = run_cli([*args, *tiny_cli_args], capsys)
    assert code == 0, err
    log = (runs["airl"] / "run.log").read_text()
    assert log.count("rolling out demos") == 2 and "airl: already finished, kept" in log
    assert sorted(common.demo_files(runs["airl"])) == names


def _stored_config(run):
    from experiments.rundir import RunDir
    from metairl_jax.protocol import from_dict

    return from_dict(RunDir(run).stored()["config"])


def _demo_pair(folder, sha):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "demos.json").write_text(json.dumps({"sha256": sha}))


def test_demos_rolled_again_must_match_what_the_checkpoints_learned_from(tmp_path):
    logged = []
    ctx = types.SimpleNamespace(out=tmp_path, log=logged.append)
    _demo_pair(tmp_path, "b")
    _check_same_demos(ctx, {"demos.json": "b"})  # the same demos: nothing to say
    _check_same_demos(ctx, {})  # nothing recorded before: a new run
    _check_same_demos(ctx, {"demos.json": "a"})  # other demos, but no checkpoint used them
    assert len(logged) == 1 and "nothing had used them" in logged[0]
    ckpt = Checkpointer(tmp_path / "checkpoints" / "airl_adapt")
    ckpt.save(1, {"x": jnp.zeros(2)})
    ckpt.close()
    with pytest.raises(ConfigError, match="--resume .*differ.*--overwrite"):
        _check_same_demos(ctx, {"demos.json": "a"})


def test_the_demo_digest_names_the_arrays(tmp_path, tiny_pma_run):
    demos, meta = load_demos(tiny_pma_run / "demos")
    save_demos(tmp_path / "again", demos, meta)
    again = json.loads((tmp_path / "again.json").read_text())["sha256"]
    assert again == json.loads((tiny_pma_run / "demos.json").read_text())["sha256"]
    changed = demos._replace(obs=demos.obs.at[0, 0, 0, 0].add(np.float32(1e-3)))
    save_demos(tmp_path / "changed", changed, meta)
    assert json.loads((tmp_path / "changed.json").read_text())["sha256"] != again
