"""CLI behaviour: bad input → one clear line and exit 2; tiny runs write their outputs."""

import importlib.util
import json
import re
import subprocess
import sys

import pytest
from cli_helpers import run_cli as _run_cli

BAD = [
    (["--algo", "nope"], "unknown algo 'nope'; valid: expert, airl"),
    (["--algo", "airl,nope"], "unknown algo 'nope'"),
    (["--algo", "airl,all"], "'all', 'extended' and 'expert' cannot be combined"),
    (["--algo", "extended,meta_rnn"], "'all', 'extended' and 'expert' cannot be combined"),
    (["--env", "moon"], "unknown env 'moon'; valid envs: point_mass"),
    (["--preset", "gpu"], "preset 'gpu' has no config for env 'point_mass_friction'"),
    (["--env", "ant_vel", "--preset", "quick"], "presets of 'ant_vel': paper, gpu"),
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
        ["--algo", "meta_rnn", "--set", "meta.recurrent.trials=5"]
        + ["--set", "meta.recurrent.minibatches=2"],
        "not divisible by meta.recurrent.minibatches",
    ),
    (["--set", "meta.reward_step=0"], "meta.reward_step=0.0 must be in (0, 1]"),
    (["--set", "adapt_group=-1"], "adapt_group must be 0 (fit the memory) or a positive"),
    (["--set", "meta.context.reward=h"], "meta.context.reward='h': choose f or g"),
    (["--set", "meta.context.source=f"], "meta.context.source='f': choose learned or airl"),
    (["--set", "meta.context.airl_timesteps=-5"], "context.airl_timesteps=-5 must be >= 0"),
    (["--set", "meta.recurrent.minibatches=0"], "meta.recurrent.minibatches must be a positive"),
    # a name from before the option groups still works (protocol.RENAMED), checked as the new
    (["--set", "meta.context_source=f"], "meta.context.source='f': choose learned or airl"),
    (
        [
            "--algo",
            "meta_attention",
            "--set",
            "meta.rnn_trials=5",
            "--set",
            "meta.rnn_minibatches=2",
        ],
        "not divisible by meta.recurrent.minibatches",
    ),
    (["--set", "meta.airl.trpo.fvp=exact"], "meta.airl.trpo.fvp='exact': choose gauss_newton"),
    (["--set", "meta.airl.bptt_unroll=-1"], "meta.airl.bptt_unroll=-1 must be >= 0"),
    (["--set", "expert.restarts=0"], "expert.restarts must be a positive integer"),
    (
        ["--set", "meta.meta_airl.frozen_fraction=1"],
        "meta_airl.frozen_fraction=1.0 must be in [0, 1)",
    ),
    (["--set", "meta.meta_airl.policy=all"], "meta.meta_airl.policy='all': choose task_specific"),
    (
        ["--set", "meta.meta_attention.reads_reward=1"],
        "--set meta.meta_attention.reads_reward=1: expected true or false",
    ),
    (["--set", "meta.meta_batch=50"], "exceeds the 10 training tasks"),
    (
        ["--algo", "airl", "--set", "meta.adapt_timesteps=100"],
        "meta.adapt_timesteps=100 is below one evaluation block of airl on point_mass_friction",
    ),
]
if importlib.util.find_spec("wandb") is None:  # wandb is not in the test extra
    BAD.append((["--wandb", "proj"], "--wandb needs wandb, which is not installed: pip install"))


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
    from metairl_jax.demos import load_demos
    from metairl_jax.envs import make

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


class FakeWandb:
    """What the run asks of wandb (not installed in CI): init, per-tag step metrics, logs."""

    def __init__(self):
        self.inits, self.metrics, self.logs, self.finished = [], {}, [], 0

    def init(self, **kw):
        self.inits.append(kw)
        return self

    def define_metric(self, name, step_metric):
        self.metrics[name] = step_metric

    def log(self, d):
        self.logs.append(d)

    def finish(self):
        self.finished += 1


def test_scalars_reach_tensorboard_and_wandb_on_their_own_step_axes(tmp_path, monkeypatch):
    """What a run's ``--tensorboard --wandb`` sinks get: each tag on its own step axis, the same
    values in both, and a W&B run resumed under the run folder's id."""
    from experiments.experiment import wandb_run_id
    from experiments.progress import Scalars

    wandb = FakeWandb()
    monkeypatch.setitem(sys.modules, "wandb", wandb)
    run_id = wandb_run_id(tmp_path)
    s = Scalars(
        tmp_path / "tb", wandb_project="proj", config={"algos": ["meta_rnn"]}, run_id=run_id
    )
    for step, v in ((1, 3.0), (2, 2.5)):
        s("meta_rnn/meta_train/loss", v, step)
    s("meta_rnn/adapt/loss", 9.0, 4000)
    s.close()
    (init,) = wandb.inits
    assert init["project"] == "proj" and init["config"]["algos"] == ["meta_rnn"]
    assert init["resume"] == "allow" and init["id"] == run_id == wandb_run_id(tmp_path)
    scalars = _tensorboard_scalars(tmp_path / "tb")
    for tag in ("meta_rnn/meta_train/loss", "meta_rnn/adapt/loss"):
        assert wandb.metrics[tag] == f"{tag}/step"
        assert [(d[f"{tag}/step"], d[tag]) for d in wandb.logs if tag in d] == scalars[tag]
    assert scalars["meta_rnn/adapt/loss"] == [(4000, 9.0)] and wandb.finished == 1


@pytest.mark.parametrize(
    "algo", ["policy_meta_airl", pytest.param("meta_rnn", marks=pytest.mark.slow)]
)
def test_tiny_pipeline_run(tmp_path, capsys, tiny_cli_args, algo, request, monkeypatch):
    wandb = FakeWandb()
    if algo == "policy_meta_airl":  # shared with test_reproducibility (one run fewer in CI)
        out = request.getfixturevalue("tiny_pma_run")
    else:
        monkeypatch.setitem(sys.modules, "wandb", wandb)
        out = tmp_path / algo
        args = ["--algo", algo, "--out", str(out), *tiny_cli_args, "--tensorboard"]
        code, err = _run_cli([*args, "--wandb", "proj"], capsys)
        assert code == 0, err
    res = json.loads((out / "results.json").read_text())
    scalars = _tensorboard_scalars(out / "tensorboard")
    assert {f"{algo}/meta_train/loss", f"{algo}/adapt/loss", "experts/loss"} <= set(scalars)
    assert [step for step, _ in scalars[f"{algo}/meta_train/loss"]] == [1, 2]  # per chunk
    if algo == "meta_rnn":  # W&B got the same scalars, each tag on its own step axis
        (init,) = wandb.inits
        assert init["project"] == "proj" and init["config"]["algos"] == ["meta_rnn"]
        assert init["resume"] == "allow" and init["id"]  # a resume continues the run
        tag = f"{algo}/meta_train/loss"
        assert wandb.metrics[tag] == f"{tag}/step" and wandb.finished == 1
        logged = [(d[f"{tag}/step"], d[tag]) for d in wandb.logs if tag in d]
        assert logged == scalars[tag]
    assert len(res["rows"]) == 2 * 2 * 2  # seeds × test tasks × k
    row = res["rows"][0]
    for key in ("loss", "score", "reopt_loss", "env_steps", "first_episode_loss"):
        assert key in row
    assert (out / "results.csv").read_text().count("\n") == 9
    assert (out / "config.json").exists() and (out / "run.log").exists()
    log = (out / "run.log").read_text()
    assert "meta-iter 1/2" in log and "meta-iter 2/2" in log  # the first chunk, and the last
    assert re.search(rf"{algo}: initial meta-state \(with any pretraining\) in \d+\.\ds", log)
    assert f"{algo} adapt block 1/" in log and re.search(r"adapt block (\d+)/\1: mean loss", log)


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


@pytest.mark.parametrize("module", ["hosts", "report", "paired"])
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


def test_experts_with_validation_but_no_test_tasks_get_a_note_before_training(capsys):
    """Such experts lack the test tasks' experts that a test or validation run needs; the note
    comes before the (long) training, and a run with both splits gets none."""
    from experiments.run import main

    assert main(["--algo", "expert", "--val-tasks", "5", "--print-config"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("note:") and "add --test-tasks N" in err
    assert (
        main(["--algo", "expert", "--val-tasks", "5", "--test-tasks", "5", "--print-config"]) == 0
    )
    assert "note:" not in capsys.readouterr().err


def test_print_config_lists_every_set_field_and_touches_no_disk(tmp_path, capsys):
    from experiments.run import main

    out = tmp_path / "never"
    args = ["--preset", "paper", "--env", "point_mass", "--set", "meta.reward_step=0.3"]
    code = main([*args, "--print-config", "--out", str(out)])
    listing = capsys.readouterr().out.splitlines()
    assert code == 0 and not out.exists()
    assert "meta.reward_step = 0.3" in listing and "meta.airl.optimizer = 'trpo'" in listing
    from metairl_jax.protocol import apply_sets, preset

    cfg = preset("paper", "point_mass")
    for line in listing:  # every listed name is one --set accepts
        field, _, value = line.partition(" = ")
        if not value.startswith(("(", "[", "None")):
            apply_sets(cfg, [f"{field}={value.strip(chr(39))}"])


@pytest.mark.parametrize("env, want", [("point_mass", "quick"), ("half_cheetah_vel", "gpu")])
def test_without_preset_an_env_gets_its_smallest(env, want, capsys):
    """The quick preset covers only the PointMass envs: a MuJoCo env alone runs, on gpu."""
    from experiments.run import main

    assert main(["--algo", "airl", "--env", env, "--print-config"]) == 0
    assert f"preset = '{want}'" in capsys.readouterr().out.splitlines()


def test_the_metairl_console_script_dispatches(tiny_pma_run, capsys):
    from pathlib import Path

    import tomllib

    from experiments import cli

    root = Path(__file__).resolve().parents[2]
    scripts = tomllib.loads((root / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"metairl": "metairl_jax.experiments.cli:main"}  # the wheel's name
    assert cli.main(["state", str(tiny_pma_run)]) == 0
    assert capsys.readouterr().out.strip() == "finished"
    assert cli.main([]) == 2 and "usage: metairl COMMAND" in capsys.readouterr().out
    assert cli.main(["fly"]) == 2 and "unknown command 'fly'" in capsys.readouterr().err
    assert cli.main(["paired", str(tiny_pma_run), str(tiny_pma_run)]) == 0  # a run with itself
    assert "| PolicyMetaAIRL | 1 |" in capsys.readouterr().out
    p = subprocess.run(
        [sys.executable, "-m", "experiments.cli", "run", "--help"],
        capture_output=True,
        text=True,
        cwd=root,
    )
    assert p.returncode == 0 and "--print-config" in p.stdout


def test_algo_sets_and_contextual_defaults():
    """``all`` is the paper's four, ``extended`` every registered algorithm in one order, each
    with its fixed RNG index; the contextual algorithms default to PointMassFriction."""
    from experiments.run import build_parser, config_from_args
    from metairl_jax import algorithms

    PAPER_ALGOS = ("airl", "meta_airl", "policy_meta_airl", "meta_rnn")
    ALL_ALGOS = (*PAPER_ALGOS, "meta_rnn_reward", "meta_attention", "pemirl")

    def parsed(*a):
        cfg, algos, _ = config_from_args(build_parser().parse_args(list(a)))
        return cfg.env, algos

    assert parsed("--algo", "all") == ("point_mass", PAPER_ALGOS)
    assert parsed("--algo", "extended") == ("point_mass", ALL_ALGOS)
    # the indices the stored results were drawn with
    assert [algorithms.get(a).rng_index for a in ALL_ALGOS] == list(range(7))
    for a in ("meta_rnn", "meta_rnn_reward", "meta_attention"):
        assert parsed("--algo", a) == ("point_mass_friction", (a,))
    assert parsed("--algo", "meta_attention,airl")[1] == ("airl", "meta_attention")


def test_a_failing_report_is_one_line_and_keeps_the_results(
    tiny_pma_run, tmp_path, capsys, monkeypatch
):
    import shutil

    from experiments import report

    run = tmp_path / "run"
    shutil.copytree(tiny_pma_run, run)
    before = (run / "results.json").read_text()

    def broken(out):
        raise IndexError("list index out of range")

    monkeypatch.setattr(report, "build", broken)
    code, err = _run_cli(["--resume", str(run)], capsys)
    errors = [ln for ln in err.splitlines() if ln.startswith("error: ")]
    tracebacks = [ln for ln in err.splitlines() if ln.startswith("Traceback")]
    assert code == 2 and len(errors) == 1 and not tracebacks, err
    assert "the report failed (IndexError" in errors[0] and "experiments.report" in errors[0]
    assert (run / "results.json").read_text() == before


def test_a_mujoco_env_without_mujoco_is_one_line_exit_2(
    monkeypatch, capsys, tmp_path, tiny_cli_args
):
    """An install without the MJX wheels (a bare GPU image): one line naming the module,
    whether or not an earlier test of this process loaded the MuJoCo envs."""
    import sys

    from metairl_jax.envs import make

    make("ant_vel")  # loaded before, as in a test process that ran the MuJoCo tests
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now fails, as uninstalled
    for name in [m for m in sys.modules if m.endswith("envs.mjx_vel")]:  # envs., metairl_jax.envs.
        monkeypatch.delitem(sys.modules, name)
    out = tmp_path / "run"
    args = ["--algo", "expert", "--env", "ant_vel", "--preset", "paper", *tiny_cli_args]
    code, err = _run_cli([*args, "--out", str(out)], capsys)  # tiny: were it to train
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert code == 2 and len(lines) == 1, err
    assert "'ant_vel' needs mujoco" in lines[0] and "pip install" in lines[0], lines[0]
    assert not out.exists() or not any(out.iterdir())
