"""A run folder end to end (experiments/experiment.py): interrupts and resume, the NaN guard,
experts reused, meta-training reused (--meta-from)."""

import json
import shutil

import jax
import numpy as np
import pytest
from cli_helpers import run_cli as _run_cli

from metairl_jax.protocol import stage as stages


def test_interrupt_lost_in_a_callback_still_stops_the_run(
    tmp_path, capsys, tiny_cli_args, monkeypatch
):
    """A SIGINT whose ``KeyboardInterrupt`` is dropped where it lands, as in a garbage-collector
    callback (seen on the GPU machine), still stops the run at the next chunk: one line, exit 130,
    checkpoint 1 kept, no results written, the previous handler back."""
    import signal

    from metairl_jax import protocol

    real, chunks = protocol.MetaTrainer.run_chunk, []

    def run_chunk(self, ms, c, n):
        result = real(self, ms, c, n)
        chunks.append(c)
        if c == 0:
            try:
                signal.raise_signal(signal.SIGINT)
            except KeyboardInterrupt:
                pass  # dropped, as Python does inside gc and __del__ callbacks
        return result

    out = tmp_path / "run"
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN under nohup: it must come back as it was
    monkeypatch.setattr(protocol.MetaTrainer, "run_chunk", run_chunk)
    args = ["--algo", "policy_meta_airl", "--out", str(out), *tiny_cli_args, "--no-report"]
    code, err = _run_cli(args, capsys)
    assert code == 130, err
    assert chunks == [0]  # stopped before chunk 1
    assert (out / "checkpoints" / "policy_meta_airl" / "1").is_dir()
    assert not (out / "results.json").exists()
    assert err.strip().splitlines()[-1] == (
        f"interrupted: finished results and checkpoints are kept; continue with --resume {out}"
    )
    assert signal.getsignal(signal.SIGINT) is before


def test_interrupted_expert_training_resumes_to_the_same_experts(tmp_path, capsys, monkeypatch):
    """``--algo expert`` checkpoints after every chunk: a run interrupted after its second
    chunk, resumed, ends with the experts (losses, curves, demos) of an uninterrupted run."""

    from metairl_jax import checkpoint

    args = ["--algo", "expert", "--env", "point_mass", "--seeds", "2", "--tasks", "2"]
    args += ["--test-tasks", "1", "--demos", "1", "--set", "expert.iterations=30"]
    args += ["--set", "expert.ppo.n_envs=4", "--no-report"]  # chunks of 3 iterations
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert _run_cli([*args, "--out", str(whole)], capsys)[0] == 0
    log = (whole / "run.log").read_text()  # progress lines with the bar off (METAIRL_NO_BAR)
    assert "experts: iteration 3/30, " in log and "experts: iteration 30/30, " in log, log

    real, calls = checkpoint.Checkpointer.save, []

    def save(self, step, tree):
        real(self, step, tree)
        calls.append(step)
        if "experts_training" in str(self.directory) and len(calls) == 2:
            raise KeyboardInterrupt

    from metairl_jax import checkpoint

    monkeypatch.setattr(checkpoint.Checkpointer, "save", save)
    code, err = _run_cli([*args, "--out", str(cut)], capsys)
    assert code == 130 and calls == [3, 6] and not (cut / "results.json").exists(), err
    monkeypatch.undo()
    code, err = _run_cli(["--resume", str(cut)], capsys)
    assert code == 0, err
    after = (cut / "run.log").read_text().split("experts: resumed at iteration 6/30")[1]
    assert "iteration 9/30," in after and "iteration 6/30," not in after, after
    a, b = (json.loads((d / "results.json").read_text()) for d in (whole, cut))
    assert a["experts"] == b["experts"] and a["loss_curve"] == b["loss_curve"]
    ta, tb = (json.loads((d / "timing.json").read_text()) for d in (whole, cut))
    assert tb["resumed_at_iteration"] == 6 and tb["env_steps"] * 30 == ta["env_steps"] * 24
    with np.load(whole / "demos.npz") as da, np.load(cut / "demos.npz") as db:
        for k in da.files:
            np.testing.assert_array_equal(da[k], db[k])


def _interrupt_after_save(monkeypatch, stage_dir: str, at: int) -> list[int]:
    """A save after every block, and once a KeyboardInterrupt right after the checkpoint
    ``at`` of the stage kept in ``stage_dir``; returns the steps saved there until then."""
    from metairl_jax import checkpoint

    monkeypatch.setattr(stages, "SAVE_EVERY_S", 0.0)
    real, calls = checkpoint.Checkpointer.save, []

    def save(self, step, tree):
        real(self, step, tree)
        if self.directory.name == stage_dir and at not in calls:
            calls.append(step)
            if step == at:
                raise KeyboardInterrupt

    monkeypatch.setattr(checkpoint.Checkpointer, "save", save)
    return calls


def test_interrupted_adaptation_resumes_to_the_same_results(
    tmp_path, capsys, monkeypatch, tiny_cli_args, tiny_pma_run
):
    """k-shot adaptation checkpoints between its blocks: a run interrupted after the second
    block's save keeps its finished meta-training and those two blocks, and its resume ends
    with the results of an uninterrupted run (the shared tiny run), counting in timing.json
    only the blocks it ran."""
    calls = _interrupt_after_save(monkeypatch, "policy_meta_airl_adapt", 2)
    cut = tmp_path / "cut"
    code, err = _run_cli(["--algo", "policy_meta_airl", "--out", str(cut), *tiny_cli_args], capsys)
    assert code == 130 and calls == [1, 2] and not (cut / "results.json").exists(), err
    # --stop-after 0: one more block, saved, then a planned stop (a device call's end)
    code, err = _run_cli(["--resume", str(cut), "--stop-after", "0"], capsys)
    assert code == 130 and "stopped: finished results and checkpoints are kept" in err, err
    assert not (cut / "results.json").exists()
    assert _run_cli(["--resume", str(cut)], capsys)[0] == 0
    log = (cut / "run.log").read_text()
    assert "policy_meta_airl: resumed meta-training after chunk 2/2" in log, log
    n = int(log.split("policy_meta_airl: resumed adaptation after block 2/")[1].split(" ")[0])
    assert n > 3 and f"policy_meta_airl: resumed adaptation after block 3/{n}" in log, log
    a, b = (json.loads((d / "results.json").read_text()) for d in (tiny_pma_run, cut))
    assert a == b
    ta, tb = (json.loads((d / "timing.json").read_text())["algos"] for d in (tiny_pma_run, cut))
    ta, tb = ta["policy_meta_airl"], tb["policy_meta_airl"]
    assert tb["resumed_after"] == {"meta_chunk": 2, "adapt_block": 3} and "resumed_after" not in ta
    # ta = 2 seeds × meta steps + 8 runs × adapt steps; each row has meta + adapt steps
    row = a["rows"][0]["env_steps"]
    adapt = (ta["env_steps"] - 2 * row) / 6
    assert adapt > 0 and tb["env_steps"] == round(8 * adapt * (n - 3) / n)
    from experiments import report

    assert report.main([str(cut)]) == 0
    md = (cut / "report.md").read_text()
    assert "| PolicyMetaAIRL * |" in md and "\\* resumed: the times and env steps" in md, md


def test_an_interrupted_reoptimisation_resumes_to_the_same_results(
    tmp_path, capsys, monkeypatch, tiny_cli_args, tiny_pma_run
):
    """Table 1's reoptimisation (minutes of one device call on MuJoCo) checkpoints between
    its blocks of PPO iterations: a run interrupted after its first block's save resumes
    there and ends with the results of an uninterrupted run (the shared tiny run)."""
    calls = _interrupt_after_save(monkeypatch, "policy_meta_airl_reopt", 1)
    cut = tmp_path / "cut"
    args = ["--algo", "policy_meta_airl", "--out", str(cut), *tiny_cli_args, "--no-report"]
    code, err = _run_cli(args, capsys)
    assert code == 130 and calls == [1] and not (cut / "results.json").exists(), err
    assert _run_cli(["--resume", str(cut)], capsys)[0] == 0
    log = (cut / "run.log").read_text()
    assert "policy_meta_airl resumed after 1/2 PPO iterations on the learned rewards" in log, log
    # the adaptation, done before the cut, is restored, not rated at 0 env steps/s
    assert "policy_meta_airl: adaptation restored whole in" in log, log
    assert "(0 env steps/s)" not in log, log
    a, b = (json.loads((d / "results.json").read_text()) for d in (tiny_pma_run, cut))
    assert a == b


def test_reoptimisation_blocks_divide_its_iterations():
    """One compiled program a block: no shorter last block to compile again."""
    from metairl_jax.protocol.adapt import _reopt_block

    for n, want in ((150, 15), (100, 10), (2, 1), (7, 1), (33, 3), (29, 1)):
        assert _reopt_block(n) == want and n % want == 0


def test_sigterm_stops_like_an_interrupt(tmp_path, capsys, monkeypatch):
    """SIGTERM (a scheduler's pre-emption) takes the interrupt's way out, with exit 143."""
    import signal

    from experiments import run as run_mod

    def fake_run(args):
        signal.raise_signal(signal.SIGTERM)
        raise AssertionError("SIGTERM did not stop the run")

    monkeypatch.setattr(run_mod, "run", fake_run)
    before = signal.getsignal(signal.SIGTERM)
    code, err = _run_cli(["--out", str(tmp_path / "r")], capsys)
    assert code == 143
    assert err.strip() == (
        "terminated (SIGTERM): finished results and checkpoints are kept; continue with "
        f"--resume {tmp_path / 'r'}"
    )
    assert signal.getsignal(signal.SIGTERM) is before


def test_nan_loss_stops_with_one_line_and_keeps_outputs(tmp_path, capsys, tiny_cli_args):
    out = tmp_path / "nan"
    bad_lr = ["--set", "meta.airl.ppo.lr=1e30", "--set", "meta.airl.disc_lr=1e30"]
    code, err = _run_cli(
        ["--algo", "policy_meta_airl", *tiny_cli_args, *bad_lr, "--out", str(out)], capsys
    )
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("[")]
    assert len(lines) == 1 and "NaN/inf in" in lines[0] and "meta-iterations 0-1" in lines[0]
    assert "Traceback" not in err
    assert (out / "demos.npz").is_file() and (out / "config.json").is_file()


def test_expert_only_run_feeds_algorithms(tmp_path, capsys, tiny_cli_args):
    """The GPU workflow (benchmarks/gpu_grid.py): ``--algo expert --seeds 1`` with the
    algorithms' test tasks stores experts that ``--experts`` accepts; with other test tasks
    the mismatch is one line that says which flag to give."""
    experts = tmp_path / "experts"
    expert_args = ["--algo", "expert", "--env", "point_mass", "--seeds", "1", "--demos", "1"]
    expert_args += ["--tasks", "3", "--set", "expert.iterations=10"]
    expert_args += ["--set", "expert.ppo.n_envs=4", "--set", "expert.ppo.num_minibatches=2"]
    expert_args += ["--out"]  # as tiny_cli_args
    code, err = _run_cli([*expert_args, str(experts), "--test-tasks", "2"], capsys)
    assert code == 0, err
    res = json.loads((experts / "results.json").read_text())
    assert len(res["experts"]) == 5 and len(res["experts"][0]["expert_loss"]) == 1
    assert (experts / "experts.md").read_text().count("\n| ") == 5  # one row per task
    assert (experts / "experts.png").is_file() and not (experts / "figure3.png").exists()
    # What `--algo airl --experts DIR` does first (the rest is test_experts_reused_...).
    from experiments.pipeline import load_experts
    from experiments.run import build_parser, config_from_args
    from metairl_jax.envs import make

    cfg, _, _ = config_from_args(build_parser().parse_args(["--algo", "airl", *tiny_cli_args]))
    pv, loss = load_experts(cfg, make("point_mass"), experts)
    assert loss.tolist() == pytest.approx([t["expert_loss"][0] for t in res["experts"]])
    assert all(leaf.shape[0] == 5 for leaf in jax.tree.leaves(pv))
    run = tmp_path / "airl"
    args = ["--algo", "airl", "--experts", str(experts), *tiny_cli_args, "--test-tasks", "3"]
    code, err = _run_cli([*args, "--out", str(run)], capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert "n_tasks=5, this run needs n_tasks=6" in err and "--test-tasks" in err, err
    assert not run.exists()


@pytest.mark.slow  # ~1.7 min: docs/testing.md
def test_experts_reused_give_identical_results(tmp_path, capsys, tiny_cli_args):
    """A run that trained experts saves them; ``--experts`` on that folder skips training and
    rolls out the same demos, so the algorithm's results are identical."""
    first, second = tmp_path / "first", tmp_path / "second"
    code, err = _run_cli(["--algo", "airl", "--out", str(first), *tiny_cli_args], capsys)
    assert code == 0, err
    assert (first / "experts.json").is_file() and (first / "experts").is_dir()
    assert "] experts: iteration" in (first / "run.log").read_text()  # what training logs
    args = ["--algo", "airl", "--experts", str(first), "--out", str(second), *tiny_cli_args]
    code, err = _run_cli(args, capsys)
    assert code == 0, err
    log = (second / "run.log").read_text()
    assert "experts restored from" in log and "] experts: iteration" not in log
    a, b = (json.loads((d / "results.json").read_text()) for d in (first, second))
    assert a["rows"] == b["rows"]

    with np.load(first / "demos.npz") as da, np.load(second / "demos.npz") as db:
        for k in da.files:
            np.testing.assert_array_equal(da[k], db[k])

    # Another algorithm from the same experts, merged with the first run's folder.
    third = tmp_path / "third"
    code, err = _run_cli(
        ["--algo", "meta_rnn", "--env", "point_mass", "--experts", str(first), "--out", str(third)]
        + tiny_cli_args,
        capsys,
    )
    assert code == 0, err
    from experiments import hosts

    merged_dir = tmp_path / "merged"
    assert hosts.main([str(merged_dir), "--algos", str(third), str(first)]) == 0
    merged = json.loads((merged_dir / "results.json").read_text())
    c = json.loads((third / "results.json").read_text())
    assert merged["algos"] == ["airl", "meta_rnn"]  # registry order, whatever the order given
    assert merged["rows"] == a["rows"] + c["rows"]
    assert merged["summary"] == {**a["summary"], **c["summary"]}
    assert (merged_dir / "figure3.png").is_file() and (merged_dir / "table1.md").is_file()
    capsys.readouterr()
    assert hosts.main([str(tmp_path / "m2"), "--algos", str(first), str(second)]) == 2
    assert "share algorithms" in capsys.readouterr().err
    # A folder from before a config field existed merges as if it had the field's default.
    old = tmp_path / "old"
    shutil.copytree(first, old, ignore=shutil.ignore_patterns("experts", "checkpoints"))
    old_res = json.loads((old / "results.json").read_text())
    del old_res["config"]["meta"]["adapt_disc_anneal"]
    (old / "results.json").write_text(json.dumps(old_res))
    assert hosts.main([str(tmp_path / "m3"), "--algos", str(old), str(third)]) == 0
    m3 = json.loads((tmp_path / "m3" / "results.json").read_text())
    assert m3["config"]["meta"]["adapt_disc_anneal"] is False and m3["rows"] == merged["rows"]
    # an algorithm's own meta.* hyperparameter merges, recorded per algorithm (and reported)
    # (and an option group named after an algorithm is that algorithm's setting alone)
    old_res["config"]["meta"]["adapt_disc_anneal"] = True
    own_step = c["config"]["meta"]["meta_rnn"]["reward_step"]
    old_res["config"]["meta"]["meta_rnn"]["reward_step"] = 0.3 if own_step != 0.3 else 0.4
    (old / "results.json").write_text(json.dumps(old_res))
    assert hosts.main([str(tmp_path / "m4"), "--algos", str(old), str(third)]) == 0
    m4 = json.loads((tmp_path / "m4" / "results.json").read_text())
    assert m4["algo_overrides"] == {
        "airl": {"meta.adapt_disc_anneal": True},
        "meta_rnn": {"meta.adapt_disc_anneal": False, "meta.meta_rnn.reward_step": own_step},
    }
    assert (
        "AIRL (single task) meta.adapt_disc_anneal=True"
        in (tmp_path / "m4" / "report.md").read_text()
    )
    # only the algorithm whose own group differs is listed: the others have no entry
    old_res["config"]["meta"]["adapt_disc_anneal"] = c["config"]["meta"]["adapt_disc_anneal"]
    (old / "results.json").write_text(json.dumps(old_res))
    assert hosts.main([str(tmp_path / "m4b"), "--algos", str(old), str(third)]) == 0
    m4b = json.loads((tmp_path / "m4b" / "results.json").read_text())
    assert m4b["algo_overrides"] == {"meta_rnn": {"meta.meta_rnn.reward_step": own_step}}
    old_res["config"]["data_seed"] = 7  # a difference in the data still refuses
    (old / "results.json").write_text(json.dumps(old_res))
    assert hosts.main([str(tmp_path / "m5"), "--algos", str(old), str(third)]) == 2
    assert "config differs" in capsys.readouterr().err
    # Reference losses summed in another order (two processes on one GPU) still merge; a
    # real difference in the experts refuses.
    old_res = json.loads((first / "results.json").read_text())
    for scale, code in ((1 + 3e-5, 0), (1.01, 2)):  # 1.9e-5 seen on AntVel
        zero = old_res["experts"]["zero_action_loss"]
        old_res["experts"]["zero_action_loss"] = [z * scale for z in zero]
        (old / "results.json").write_text(json.dumps(old_res))
        old_res["experts"]["zero_action_loss"] = zero
        merged_to = tmp_path / f"m5-{code}"
        assert hosts.main([str(merged_to), "--algos", str(old), str(third)]) == code
    assert "experts differ from" in capsys.readouterr().err

    # Mismatches and damage: one line naming the problem, nothing written.
    bad = [
        (["--data-seed", "3"], "stored experts have data_seed=0, this run needs data_seed=3"),
        (["--tasks", "4"], "n_train_tasks=3"),
        (["--set", "expert.ppo.lr=0.5"], "another expert config"),
        (["--demos", str(first / "demos")], "--experts and --demos PATH exclude each other"),
    ]
    for extra, message in bad:
        out = tmp_path / "bad"
        code, err = _run_cli(
            ["--algo", "airl", "--experts", str(first), "--out", str(out), *tiny_cli_args, *extra],
            capsys,
        )
        assert code == 2 and err.count("\n") == 1 and message in err, err
        assert not out.exists()
    (first / "experts.json").write_text("{not json")
    code, err = _run_cli(args[: -len(tiny_cli_args)] + ["--overwrite", *tiny_cli_args], capsys)
    assert code == 2 and "experts.json is unreadable" in err and err.count("\n") == 1, err
    code, err = _run_cli(
        ["--algo", "airl", "--experts", str(tmp_path), "--out", str(tmp_path / "x")], capsys
    )
    assert code == 2 and "no experts.json and experts/ there" in err, err


@pytest.mark.slow  # ~1.8 min: docs/testing.md
def test_meta_from_reuses_a_finished_meta_training(tmp_path, capsys, tiny_cli_args):
    """``--meta-from`` adapts from another run's final meta-state: with the same config it
    gives that run's results without meta-training again; on validation tasks it adapts there;
    a difference that acts on meta-training is one line naming the field."""
    base = ["--algo", "policy_meta_airl", *tiny_cli_args, "--val-tasks", "2"]
    first = tmp_path / "first"
    assert _run_cli([*base, "--out", str(first)], capsys)[0] == 0
    again = tmp_path / "again"
    args = [*base, "--experts", str(first), "--meta-from", str(first), "--out", str(again)]
    code, err = _run_cli(args, capsys)
    assert code == 0, err
    assert "meta-training restored from" in (again / "run.log").read_text()
    a, b = (json.loads((d / "results.json").read_text()) for d in (first, again))
    assert a["rows"] == b["rows"]
    assert not (again / "checkpoints" / "policy_meta_airl").exists()  # no meta-training
    val = tmp_path / "val"
    args = [*base, "--experts", str(first), "--meta-from", str(first), "--split", "validation"]
    code, err = _run_cli([*args, "--out", str(val)], capsys)
    assert code == 0, err
    v = json.loads((val / "results.json").read_text())
    assert v["config"]["eval_split"] == "validation" and v["rows"] != a["rows"]
    bad = tmp_path / "bad"
    args = [*base, "--meta-from", str(first), "--set", "meta.reward_step=0.3"]
    code, err = _run_cli([*args, "--out", str(bad)], capsys)
    assert code == 2 and err.count("\n") == 1 and "meta.reward_step" in err, err
    assert not bad.exists()
    code, err = _run_cli([*base, "--meta-from", str(tmp_path / "none"), "--out", str(bad)], capsys)
    assert code == 2 and "not a readable run folder" in err, err
    # a run cut in its meta-training cannot be a source
    shutil.rmtree(first / "checkpoints" / "policy_meta_airl")
    code, err = _run_cli([*base, "--meta-from", str(first), "--out", str(bad)], capsys)
    assert code == 2 and "has not finished meta-training" in err, err


def test_adaptation_in_groups_gives_the_same_results(tmp_path, capsys, tiny_cli_args, tiny_pma_run):
    """``adapt_group`` (how many runs a device vmaps at once, for memory) changes no result
    beyond float32 rounding: one run at a time reproduces the shared tiny run's adaptation."""
    out = tmp_path / "grouped"
    args = ["--algo", "policy_meta_airl", *tiny_cli_args, "--experts", str(tiny_pma_run)]
    args += ["--meta-from", str(tiny_pma_run), "--set", "adapt_group=1", "--out", str(out)]
    code, err = _run_cli(args, capsys)
    assert code == 0, err
    assert "vmapped in groups of 1 to fit the device's memory" in (out / "run.log").read_text()
    a, b = (json.loads((d / "results.json").read_text()) for d in (tiny_pma_run, out))
    assert len(a["rows"]) == len(b["rows"]) > 0
    for ra, rb in zip(a["rows"], b["rows"], strict=True):
        assert ra.keys() == rb.keys()
        # before any adaptation step the two programs agree to float32 rounding ...
        np.testing.assert_allclose(rb["curve"][:2], ra["curve"][:2], rtol=1e-4, atol=1e-4)
        for k in ra:  # ... which training then grows (~1e-3 relative by the last block)
            if isinstance(ra[k], (float, list)):
                np.testing.assert_allclose(rb[k], ra[k], rtol=1e-2, atol=1e-2, err_msg=k)
            else:
                assert ra[k] == rb[k], k


@pytest.mark.slow  # ~3.7 min on a 2-core CPU: docs/testing.md
def test_single_task_airl_context_resumes_without_refitting(
    tmp_path, capsys, monkeypatch, tiny_cli_args, tiny_pma_run
):
    """``--set meta.context.source=airl`` end to end: the training tasks' single-task AIRL runs
    once; a run interrupted in meta-training resumes from its checkpoint without running it
    again; one interrupted in the test-time single-task AIRL resumes that stage where it
    stopped; the curves start after the test-time single-task AIRL's steps."""
    from metairl_jax import checkpoint, protocol

    real, calls = checkpoint.Checkpointer.save, []

    def save(self, step, tree):
        real(self, step, tree)
        if self.directory.name == "meta_rnn_reward":
            calls.append(step)
            raise KeyboardInterrupt

    args = ["--algo", "meta_rnn_reward", *tiny_cli_args, "--set", "meta.context.source=airl"]
    args += ["--set", "meta.context.airl_timesteps=1600"]  # 4 iterations of 4 × 100 steps
    args += ["--env", "point_mass", "--experts", str(tiny_pma_run), "--set", "reoptimize=false"]
    out = tmp_path / "run"
    monkeypatch.setattr(checkpoint.Checkpointer, "save", save)
    code, err = _run_cli([*args, "--out", str(out)], capsys)
    assert code == 130 and calls == [1], err
    monkeypatch.setattr(checkpoint.Checkpointer, "save", real)

    def no_init(*_, **__):
        raise AssertionError("the resumed run recomputed the initial meta-state")

    monkeypatch.setattr(protocol.MetaTrainer, "init", no_init)
    # the test-time single-task AIRL is a checkpointed stage too: cut it after 2 of its 4
    # iterations (a checkpoint after each here), then resume it from there
    monkeypatch.setattr(stages, "SAVE_EVERY_S", 0.0)
    calls.clear()

    def save_adapt(self, step, tree):
        real(self, step, tree)
        if self.directory.name == "meta_rnn_reward_context_adapt" and step == 2:
            calls.append(step)
            raise KeyboardInterrupt

    monkeypatch.setattr(checkpoint.Checkpointer, "save", save_adapt)
    code, err = _run_cli(["--resume", str(out)], capsys)
    assert code == 130 and calls == [2], err
    monkeypatch.setattr(checkpoint.Checkpointer, "save", real)
    code, err = _run_cli(["--resume", str(out)], capsys)
    assert code == 0, err
    log = (out / "run.log").read_text()
    assert log.count("single-task AIRL on each of 3 training tasks (1,600 steps each") == 1, log
    assert "meta_rnn_reward: resumed meta-training after chunk 1/2" in log, log
    assert "single-task AIRL (k demos): resumed after iteration 2/4" in log, log
    assert log.count("single-task AIRL (k demos): iteration 1/4") == 1, log  # not rerun
    res = json.loads((out / "results.json").read_text())
    steps = res["curves"]["meta_rnn_reward"]["steps"]
    assert steps[0] == 1600 and steps[1] - steps[0] == 2 * 2 * 100  # 2 trials of 2 episodes
    assert all(np.isfinite(r["loss"]) for r in res["rows"])
    # per row: meta-training 2 iterations × 2 inner × 400 steps + 3 training tasks' 1,600-step
    # AIRL; adaptation 1,600 + 4,000 steps
    assert {r["env_steps"] for r in res["rows"]} == {1600 + 3 * 1600 + 1600 + 4000}
    # the last process restored meta-training and half the single-task AIRL: it ran the
    # other 2 of its 4 iterations (800 steps) and all 4,000 adaptation steps of 8 runs
    timing = json.loads((out / "timing.json").read_text())["algos"]["meta_rnn_reward"]
    assert timing["env_steps"] == 8 * (800 + 4000)
