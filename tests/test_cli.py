"""CLI behaviour: bad input → one clear line and exit 2; tiny runs write their outputs."""

import json
import shutil
import subprocess
import sys

import jax
import numpy as np
import pytest

from experiments.run import main


def _run_cli(args, capsys):
    code = main(args)
    err = capsys.readouterr().err
    return code, err


BAD = [
    (["--algo", "nope"], "unknown algo 'nope'; valid: expert, airl"),
    (["--algo", "airl,nope"], "unknown algo 'nope'"),
    (["--algo", "airl,all"], "'all' and 'expert' cannot be combined"),
    (["--env", "moon"], "unknown env 'moon'; valid envs: point_mass"),
    (["--preset", "gpu"], "preset 'gpu' has no config for env 'point_mass_friction'"),
    (["--preset", "huge"], "unknown preset 'huge'; valid presets: quick, paper"),
    (["--shots", "0,1"], "shots must be positive integers"),
    (["--shots", "a,b"], "--shots must be comma-separated integers"),
    (["--seeds", "0"], "seeds must be a positive integer"),
    (["--seeds", "-3"], "seeds must be a positive integer"),
    (["--tasks", "0"], "tasks must be a positive integer"),
    (["--friction-range", "0,1"], "friction range (0.0, 1.0) must satisfy 0 < low <= high"),
    (["--friction-range", "0.5,1.5"], "must satisfy 0 < low <= high <= 1"),
    (["--friction-range", "x"], "--friction-range must be LOW,HIGH"),
    (["--set", "meta.airl.ppo.n_envs=0"], "meta.airl.ppo.n_envs must be a positive integer"),
    (
        ["--set", "expert.ppo.n_envs=3", "--set", "expert.ppo.num_minibatches=7"],
        "is not divisible into 7 minibatches",
    ),
    (["--set", "meta.bogus=1"], "unknown config field 'bogus'"),
    (["--set", "seeds=many"], "expected an integer"),
    (["--set", "nokey"], "--set takes FIELD=VALUE"),
    (["--set", "reoptimize=1"], "--set reoptimize=1: expected true or false"),
    (
        ["--algo", "meta_rnn", "--set", "meta.rnn_trials=5", "--set", "meta.rnn_minibatches=2"],
        "not divisible by meta.rnn_minibatches",
    ),
    (["--set", "meta.reward_step=0"], "meta.reward_step=0.0 must be in (0, 1]"),
    (["--set", "meta.airl.trpo.fvp=exact"], "meta.airl.trpo.fvp='exact': choose gauss_newton"),
    (["--set", "meta.airl.bptt_unroll=-1"], "meta.airl.bptt_unroll=-1 must be >= 0"),
    (["--set", "expert.restarts=0"], "expert.restarts must be a positive integer"),
    (
        ["--set", "meta.meta_airl_frozen_fraction=1"],
        "meta_airl_frozen_fraction=1.0 must be in [0, 1)",
    ),
    (["--set", "meta.meta_batch=50"], "exceeds the 10 training tasks"),
    (
        ["--algo", "airl", "--set", "meta.adapt_timesteps=100"],
        "meta.adapt_timesteps=100 is below one evaluation block of airl on point_mass_friction",
    ),
]


@pytest.mark.parametrize("args, message", BAD)
def test_bad_input_one_line_exit_2(args, message, capsys, tmp_path):
    out = tmp_path / "run"
    code, err = _run_cli(
        [*args, "--env", "point_mass_friction", "--out", str(out)]
        if "--env" not in args
        else [*args, "--out", str(out)],
        capsys,
    )
    assert code == 2
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and message in lines[0], lines[0]
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())  # nothing written before validation


def test_impossible_k_with_demo_file(tmp_path, capsys, tiny_cli_args):
    run = tmp_path / "experts"
    code, _ = _run_cli(
        [
            "--algo",
            "expert",
            "--env",
            "point_mass",
            "--tasks",
            "3",
            "--test-tasks",
            "2",
            "--demos",
            "2",
            "--seeds",
            "1",
            "--shots",
            "2",
            "--set",
            "expert.iterations=2",
            "--set",
            "expert.ppo.n_envs=4",
            "--out",
            str(run),
        ],
        capsys,
    )
    assert code == 0
    code, err = _run_cli(
        [
            "--algo",
            "airl",
            "--env",
            "point_mass",
            "--demos",
            str(run / "demos"),
            "--tasks",
            "3",
            "--test-tasks",
            "2",
            "--shots",
            "1,8",
            "--out",
            str(tmp_path / "x"),
        ],
        capsys,
    )
    assert code == 2 and "has 2 demos per task" in err and err.count("\n") == 1


def test_existing_run_folder_not_overwritten(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "results.json").write_text('{"keep": true}')
    (out / "config.json").write_text("{}")
    code, err = _run_cli(["--algo", "airl", "--out", str(out)], capsys)
    assert code == 2 and "--overwrite" in err
    assert json.loads((out / "results.json").read_text()) == {"keep": True}


def test_expert_cli_writes_demos_and_results(tmp_path, capsys):
    out = tmp_path / "exp"
    code, _ = _run_cli(
        [
            "--algo",
            "expert",
            "--env",
            "point_mass",
            "--tasks",
            "3",
            "--seeds",
            "2",
            "--demos",
            "4",
            "--set",
            "expert.iterations=20",
            "--set",
            "expert.ppo.n_envs=8",
            "--out",
            str(out),
        ],
        capsys,
    )
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert len(res["experts"]) == 3 and len(res["experts"][0]["expert_loss"]) == 2
    for t in res["experts"]:
        assert t["optimal_loss"] < t["zero_action_loss"]
        assert all(s <= 1.01 for s in t["normalized_score"])
    from envs import make
    from metairl_jax.demos import load_demos

    demos, meta = load_demos(out / "demos", make("point_mass"))
    assert demos.obs.shape == (3, 4, 100, 2) and meta["n_train"] == 3


def _tensorboard_scalars(folder) -> dict:
    """Reads TFRecord event files (length, crc, Event proto, crc) → {tag: [(step, value)]}."""
    import struct

    from tensorboardX.proto.event_pb2 import Event

    out: dict = {}
    for path in sorted(folder.glob("events.out.tfevents.*")):
        data = path.read_bytes()
        i = 0
        while i < len(data):
            (n,) = struct.unpack("<Q", data[i : i + 8])
            ev = Event.FromString(data[i + 12 : i + 12 + n])
            i += 12 + n + 4
            for v in ev.summary.value:
                out.setdefault(v.tag, []).append((ev.step, v.simple_value))
    return out


@pytest.mark.parametrize("algo", ["policy_meta_airl", "meta_rnn"])
def test_tiny_pipeline_run(tmp_path, capsys, tiny_cli_args, algo, request):
    if algo == "policy_meta_airl":  # shared with test_reproducibility (one run fewer in CI)
        out = request.getfixturevalue("tiny_pma_run")
    else:
        out = tmp_path / algo
        code, err = _run_cli(
            ["--algo", algo, "--out", str(out), *tiny_cli_args, "--tensorboard"], capsys
        )
        assert code == 0, err
    res = json.loads((out / "results.json").read_text())
    scalars = _tensorboard_scalars(out / "tensorboard")
    assert {f"{algo}/meta_train/loss", f"{algo}/adapt/loss", "experts/loss"} <= set(scalars)
    assert [step for step, _ in scalars[f"{algo}/meta_train/loss"]] == [1, 2]  # per chunk
    assert len(res["rows"]) == 2 * 2 * 2  # seeds × test tasks × k
    row = res["rows"][0]
    for key in ("loss", "score", "reopt_loss", "env_steps", "first_episode_loss"):
        assert key in row
    assert (out / "results.csv").read_text().count("\n") == 9
    assert (out / "config.json").exists() and (out / "run.log").exists()
    assert "meta-iter 2/2" in (out / "run.log").read_text()
    if algo == "policy_meta_airl":  # the run folder serves the trace tool's test too
        _check_trace(out, algo, res, tmp_path, capsys)


def test_interrupt_lost_in_a_callback_still_stops_the_run(
    tmp_path, capsys, tiny_cli_args, monkeypatch
):
    """A SIGINT whose ``KeyboardInterrupt`` is dropped where it lands, as in a garbage-collector
    callback (seen on the GPU machine), still stops the run at the next chunk: one line, exit 130,
    checkpoint 1 kept, no results written, the previous handler back."""
    import signal

    from experiments import pipeline

    real, chunks = pipeline.MetaTrainer.run_chunk, []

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
    monkeypatch.setattr(pipeline.MetaTrainer, "run_chunk", run_chunk)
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
    import numpy as np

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


def test_interrupted_adaptation_resumes_to_the_same_results(
    tmp_path, capsys, monkeypatch, tiny_cli_args, tiny_pma_run
):
    """k-shot adaptation checkpoints between its blocks: a run interrupted after the second
    block's save keeps its finished meta-training and those two blocks, and its resume ends
    with the results of an uninterrupted run (the shared tiny run), counting in timing.json
    only the blocks it ran."""
    from experiments import pipeline
    from metairl_jax import checkpoint

    monkeypatch.setattr(pipeline, "ADAPT_SAVE_EVERY_S", 0.0)  # a save after every block
    real, calls = checkpoint.Checkpointer.save, []

    def save(self, step, tree):
        real(self, step, tree)
        if self.directory.name == "policy_meta_airl_adapt":
            calls.append(step)
            if step == 2:
                raise KeyboardInterrupt

    monkeypatch.setattr(checkpoint.Checkpointer, "save", save)
    cut = tmp_path / "cut"
    code, err = _run_cli(["--algo", "policy_meta_airl", "--out", str(cut), *tiny_cli_args], capsys)
    assert code == 130 and calls == [1, 2] and not (cut / "results.json").exists(), err
    monkeypatch.setattr(checkpoint.Checkpointer, "save", real)
    assert _run_cli(["--resume", str(cut)], capsys)[0] == 0
    log = (cut / "run.log").read_text()
    assert "policy_meta_airl: resumed meta-training after chunk 2/2" in log, log
    n = int(log.split("policy_meta_airl: resumed adaptation after block 2/")[1].split(" ")[0])
    assert n > 2, log
    a, b = (json.loads((d / "results.json").read_text()) for d in (tiny_pma_run, cut))
    assert a == b
    ta, tb = (json.loads((d / "timing.json").read_text())["algos"] for d in (tiny_pma_run, cut))
    ta, tb = ta["policy_meta_airl"], tb["policy_meta_airl"]
    assert tb["resumed_after"] == {"meta_chunk": 2, "adapt_block": 2} and "resumed_after" not in ta
    # ta = 2 seeds × meta steps + 8 runs × adapt steps; each row has meta + adapt steps
    row = a["rows"][0]["env_steps"]
    adapt = (ta["env_steps"] - 2 * row) / 6
    assert adapt > 0 and tb["env_steps"] == round(8 * adapt * (n - 2) / n)
    from experiments import report

    assert report.main([str(cut)]) == 0
    md = (cut / "report.md").read_text()
    assert "| PolicyMetaAIRL * |" in md and "\\* resumed: the times and env steps" in md, md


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


def _check_trace(out, algo, res, tmp_path, capsys):
    """``experiments.trace`` reruns one (seed, task, k) adaptation of a run folder with the
    run's keys and meta-state: its zero-shot loss is the run's exactly; its final loss is the
    run's up to float rounding (the run vmaps all runs together), which training amplifies;
    bad choices give one error line."""
    from experiments import trace

    row = next(r for r in res["rows"] if (r["seed"], r["test_task"], r["k"]) == (1, 0, 2))
    args = [str(out), "--algo", algo, "--seed", "1", "--task", "0", "--k", "2"]
    assert trace.main([*args, "--out", str(tmp_path / "t.json")]) == 0
    rows = json.loads((tmp_path / "t.json").read_text())["rows"]
    assert rows[0]["env_steps"] == 0 and len(rows) >= 2
    np.testing.assert_allclose(rows[0]["loss"], row["zero_shot_loss"], rtol=1e-4)
    np.testing.assert_allclose(rows[-1]["loss"], row["loss"], rtol=0.1)
    # a fresh reward normaliser changes f but not the transferred policy's zero-shot loss
    assert trace.main([*args, "--fresh", "reward_stats", "--out", str(tmp_path / "f.json")]) == 0
    fresh = json.loads((tmp_path / "f.json").read_text())["rows"]
    assert fresh[0]["loss"] == rows[0]["loss"] and fresh[0]["f_demos"] != rows[0]["f_demos"]
    # a policy normaliser that forgets its count: same zero-shot policy, then a different run
    assert trace.main([*args, "--fresh", "policy_stats", "--out", str(tmp_path / "p.json")]) == 0
    fresh = json.loads((tmp_path / "p.json").read_text())["rows"]
    assert fresh[0]["loss"] == rows[0]["loss"] and fresh[-1]["loss"] != rows[-1]["loss"]
    capsys.readouterr()
    assert trace.main([*args, "--fresh", "reward,policy"]) == 2
    assert "--fresh 'policy': choose from reward_stats, reward, value" in capsys.readouterr().err
    assert trace.main([*args[:-1], "3"]) == 2
    assert capsys.readouterr().err.strip() == "error: --k 3 is not one of the run's shots (1, 2)"
    assert trace.main([str(tmp_path / "nothing"), "--algo", algo]) == 2
    assert "no readable config.json" in capsys.readouterr().err


def test_help_explains_flags():
    p = subprocess.run(
        [sys.executable, "-m", "experiments.run", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    for flag in (
        "--algo",
        "--env",
        "--preset",
        "--shots",
        "--seeds",
        "--demos",
        "--resume",
        "--overwrite",
        "--set",
        "--friction-range",
    ):
        assert flag in p.stdout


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
    """The GPU workflow (benchmarks/gpu_algos.sh): ``--algo expert --seeds 1`` with the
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
    from envs import make
    from experiments.pipeline import load_experts
    from experiments.run import build_parser, config_from_args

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


def test_experts_reused_give_identical_results(tmp_path, capsys, tiny_cli_args):
    """A run that trained experts saves them; ``--experts`` on that folder skips training and
    rolls out the same demos, so the algorithm's results are identical."""
    first, second = tmp_path / "first", tmp_path / "second"
    code, err = _run_cli(["--algo", "airl", "--out", str(first), *tiny_cli_args], capsys)
    assert code == 0, err
    assert (first / "experts.json").is_file() and (first / "experts").is_dir()
    args = ["--algo", "airl", "--experts", str(first), "--out", str(second), *tiny_cli_args]
    code, err = _run_cli(args, capsys)
    assert code == 0, err
    log = (second / "run.log").read_text()
    assert "experts restored from" in log and "experts (" not in log
    a, b = (json.loads((d / "results.json").read_text()) for d in (first, second))
    assert a["rows"] == b["rows"]
    import numpy as np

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
    assert merged["algos"] == ["airl", "meta_rnn"]  # ALL_ALGOS order, whatever the order given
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
    old_res["config"]["meta"]["adapt_disc_anneal"] = True  # a real difference still refuses
    (old / "results.json").write_text(json.dumps(old_res))
    assert hosts.main([str(tmp_path / "m4"), "--algos", str(old), str(third)]) == 2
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


def test_report_curve_table_reads_the_curves():
    """The report's adaptation-speed table: the curves' values at 0, ~10 %, ~30 % and 100 % of
    the budget, for the smallest and largest k."""
    from experiments.report import curve_table

    steps = [0, 100, 200, 300, 400, 500, 600, 700, 800, 900, 1000]
    res = {
        "config": {"shots": [1, 4, 16]},
        "algos": ["airl", "meta_rnn"],
        "curves": {
            a: {
                "steps": steps,
                "loss": {str(k): [k + o + i for i in range(11)] for k in (1, 4, 16)},
            }
            for a, o in (("airl", 0.0), ("meta_rnn", 0.5))
        },
    }
    text = curve_table(res)
    assert "| algorithm | 0 | 100 | 300 | 1,000 |" in text
    assert "| AIRL (single task) | 1.00 | 2.00 | 4.00 | 11.00 |" in text
    assert "| Meta-RNN | 16.50 | 17.50 | 19.50 | 26.50 |" in text  # k = 16 block
    assert "k = 4" not in text


def test_expert_only_report_tables_and_plots_the_experts(tmp_path):
    """An expert-only run folder's report: per task sorted by the one scalar task parameter,
    the seed-mean expert loss against the zero action, test tasks starred; the figure is a
    PNG and no meta-IRL figure is attempted. A non-scalar task falls back to the task index."""
    from experiments import report

    rows = [
        {
            "task": i,
            "goal_velocity": v,
            "expert_loss": e,
            "zero_action_loss": z,
            "optimal_loss": 0.0,
            "normalized_score": [1.0] * len(e),
        }
        for i, (v, e, z) in enumerate(
            ((1.0, [1.0, 3.0], 10.0), (0.5, [1.0, 1.0], 5.0), (2.0, [8.0, 8.0], 16.0))
        )
    ]
    res = {
        "env": "ant_vel",
        "algos": ["expert"],
        "config": {"n_train_tasks": 2},
        "experts": rows,
        "loss_curve": [5.0, 4.0, 3.0],
    }
    text = report.experts_table(res)
    lines = [ln for ln in text.splitlines() if ln.startswith("| ") and ln[2].isdigit()]
    assert lines == [
        "| 0.50 | 1.0 | 5.0 | 0.200 |",
        "| 1.00 | 2.0 | 10.0 | 0.200 |",
        "| 2.00* | 8.0 | 16.0 | 0.500 |",
    ], text
    assert "median 0.200, max 0.500" in text
    (tmp_path / "results.json").write_text(json.dumps(res))
    report.build(tmp_path)
    assert (tmp_path / "experts.png").read_bytes()[:4] == b"\x89PNG"
    assert not (tmp_path / "figure3.png").exists()
    for r in rows:
        r["goal"] = [r.pop("goal_velocity"), 0.0]
    assert report.experts_table(res).splitlines()[0].startswith("| task |")


def test_table1_without_reoptimisation_says_so():
    """A run without reoptimisation (the gpu preset's) gets a sentence, not an empty table."""
    from experiments.report import table1

    res = {"config": {"reoptimize": False, "reoptimize_shots": [1]}, "env": "point_mass"}
    assert table1(res).startswith("No reoptimisation in this run") and "|" not in table1(res)


def test_set_parses_booleans_in_any_case():
    from experiments.presets import apply_sets, preset

    cfg = preset("quick", "point_mass")
    for value, want in (("false", False), ("False", False), ("TRUE", True), ("true", True)):
        assert apply_sets(cfg, [f"reoptimize={value}"]).reoptimize is want


@pytest.mark.parametrize("module", ["hosts", "report"])
def test_help_of_the_other_entry_points_touches_no_disk(module, tmp_path, monkeypatch, capsys):
    """``python -m experiments.hosts --help`` made a folder named ``--help``; ``report --help``
    read ``--help`` as a run folder."""
    import importlib

    mod = importlib.import_module(f"experiments.{module}")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        mod.main(["--help"])
    assert exit_.value.code == 0
    assert f"python -m experiments.{module}" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []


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
