"""The validation sweep's table (benchmarks/validate.py) from hand-made finished runs, and the
command each option runs."""

from __future__ import annotations

import json

import pytest

from benchmarks import validate


def _result(path, algo, scores, zero_shot=None, others=()):
    """A finished run of ``algo`` (and of ``others``, with the same scores)."""
    path.mkdir(parents=True)
    algos = [algo, *others]
    rows = [
        {"algo": a, "k": k, "seed": s, "test_task": 0, "zero_action_loss": 10.0,
         "reference_loss": 0.0, "zero_shot_loss": 10.0 * (1 - (zero_shot or 0.0))}
        for a in algos for s in range(len(scores)) for k in (1, 4)
    ]  # fmt: skip
    e = {"score": {"mean": sum(scores) / len(scores), "std": 0.1}}
    res = {"algos": algos, "config": {"shots": [1, 2, 4]}, "rows": rows,
           "summary": {a: {"1": e, "4": e} for a in algos}}  # fmt: skip
    (path / "results.json").write_text(json.dumps(res))


def test_table_rows_per_option_algorithm_and_k_with_meta_rnn_s_theta_fixed(tmp_path):
    _result(tmp_path / "base", "meta_rnn", [0.9, 0.8], zero_shot=0.5)
    _result(tmp_path / "generator_g", "airl", [0.7, 0.6])
    recs = validate.table(tmp_path, ["base", "generator_g", "reward_s"])  # reward_s not run
    assert [(r["option"], r["algo"], r["k"]) for r in recs] == [
        ("base", "meta_rnn", 1), ("base", "meta_rnn", 4),
        ("generator_g", "airl", 1), ("generator_g", "airl", 4),
    ]  # fmt: skip
    assert recs[0]["theta_fixed"]["mean"] == 0.5 and "theta_fixed" not in recs[2]
    text = validate.write_table(tmp_path, recs, "header")
    assert "| base | meta_rnn | 1 | 0.850 ± 0.100 (θ fixed 0.500 ± 0.000) | — | — | — |" in text
    assert (tmp_path / "table.jsonl").read_text().count("\n") == 4


def _folder(cmd):
    flag = "--resume" if "--resume" in cmd else "--out"
    return cmd[cmd.index(flag) + 1].rsplit("/", 1)[-1]


class _Proc:
    """A stand-in for an option's process: records its command and environment, ends at
    its second poll with ``rc`` (so two can be running at once)."""

    log: list = []

    no_device: dict = {}  # name: how many of its starts find no device

    def __init__(self, cmd, env=None, stdout=None, **kw):
        self.cmd, self.env, self.polls = cmd, env, 0
        name = _folder(cmd)
        self.rc = 1 if name == "replay" else 0
        if _Proc.no_device.get(name, 0) > 0:  # as JAX writes it when the card is full
            _Proc.no_device[name] -= 1
            self.rc = 1
            stdout.write("E1224 platform_util.cc:279] Failed to create stream executor for "
                         "device CUDA:0: : CUDA_ERROR_OUT_OF_MEMORY: out of memory\n")  # fmt: skip
        _Proc.log.append(("start", name, self))

    def poll(self):
        self.polls += 1
        if self.polls < 2:
            return None
        if not hasattr(self, "returncode"):
            self.returncode = self.rc
            name = _folder(self.cmd)
            _Proc.log.append(("end", name, self))
        return self.rc


def _fake_runs(monkeypatch):
    _Proc.log, _Proc.no_device = [], {}
    monkeypatch.setattr(validate.subprocess, "Popen", _Proc)
    monkeypatch.setattr(validate, "POLL_S", 0.0)
    return _Proc.log


def test_a_finished_option_is_kept_and_test_time_options_adapt_from_base(tmp_path, monkeypatch):
    log = _fake_runs(monkeypatch)
    _result(tmp_path / "generator_g", *validate.OPTIONS["generator_g"][1][:1], [0.7],
            others=validate.OPTIONS["generator_g"][1][1:])  # fmt: skip
    rc = validate.main(["--experts", "runs/x", "--out", str(tmp_path),
                        "--options", "generator_g", "frozen_0.9", "replay"])  # fmt: skip
    assert rc == 1  # replay's process failed: the sweep says so
    ran = {name: p.cmd for what, name, p in log if what == "start"}
    assert set(ran) == {"base", "frozen_0.9", "replay"}  # base added, generator_g kept
    # one at a time: each starts after the one before it ended
    assert [(w, n) for w, n, _ in log] == [
        ("start", "base"), ("end", "base"), ("start", "frozen_0.9"), ("end", "frozen_0.9"),
        ("start", "replay"), ("end", "replay"),
    ]  # fmt: skip
    assert ran["frozen_0.9"][ran["frozen_0.9"].index("--meta-from") + 1].endswith("base")
    assert "meta.airl.disc_replay=10000" in ran["replay"]  # 100 PointMass episodes
    assert all(p.env.get("XLA_PYTHON_CLIENT_PREALLOCATE") is None for _, _, p in log)


def test_jobs_run_options_side_by_side_after_base_without_preallocation(tmp_path, monkeypatch):
    """With --jobs 2 the two options start before either ends, only after base (their
    meta-training) has ended, and each process allocates the card's memory as it goes."""
    log = _fake_runs(monkeypatch)
    validate.main(["--experts", "runs/x", "--out", str(tmp_path), "--jobs", "2",
                   "--options", "frozen_0.9", "replay"])  # fmt: skip
    events = [(w, n) for w, n, _ in log]
    assert events[:4] == [
        ("start", "base"), ("end", "base"), ("start", "frozen_0.9"), ("start", "replay"),
    ]  # fmt: skip
    assert sorted(events[4:]) == [("end", "frozen_0.9"), ("end", "replay")]
    assert all(p.env["XLA_PYTHON_CLIENT_PREALLOCATE"] == "false" for w, _, p in log)
    # each process's allocator limit is its share of the card, which also sizes its groups
    assert all(p.env["XLA_PYTHON_CLIENT_MEM_FRACTION"] == "0.450" for w, _, p in log)
    assert (tmp_path / "replay.log").exists()


def test_an_option_cut_after_its_first_algorithm_resumes_rather_than_restarts(
    tmp_path, monkeypatch
):
    """An option of two algorithms whose second failed keeps the first's results: the sweep
    resumes that folder, and counts it done only once both algorithms are in."""
    log = _fake_runs(monkeypatch)
    _result(tmp_path / "context_preset", "meta_rnn_reward", [0.4])
    (tmp_path / "context_preset" / "checkpoints").mkdir()
    _result(tmp_path / "context_step_0.5", "meta_rnn_reward", [0.3], others=["meta_attention"])
    validate.main(["--experts", "runs/x", "--out", str(tmp_path),
                   "--options", "context_preset", "context_step_0.5"])  # fmt: skip
    ran = {name: p.cmd for what, name, p in log if what == "start"}
    assert list(ran) == ["context_preset"]  # context_step_0.5 has both algorithms: kept
    cmd = ran["context_preset"]
    assert cmd[cmd.index("--resume") + 1].endswith("context_preset") and "--overwrite" not in cmd


def test_from_preset_leaves_the_sweep_base_out_of_every_command(tmp_path, monkeypatch):
    """``--from-preset``: the options run on the preset's own generator (the quick preset's
    f − log π), so none of SWEEP_BASE's items is in a command; without it each one is."""
    for flags, base_in in (([], True), (["--from-preset"], False)):
        log = _fake_runs(monkeypatch)
        out = tmp_path / str(base_in)
        validate.main(["--experts", "runs/x", "--out", str(out), "--options", "reward_s", *flags])
        cmd = next(p.cmd for what, _, p in log if what == "start")
        sets = [cmd[i + 1] for i, a in enumerate(cmd) if a == "--set"]
        assert all((item in sets) is base_in for item in validate.SWEEP_BASE), sets
        assert "meta.airl.use_action=false" in sets


def test_jobs_below_one_is_one_clear_line(tmp_path, capsys):
    import pytest

    with pytest.raises(SystemExit) as e:
        validate.main(["--experts", "runs/x", "--out", str(tmp_path), "--jobs", "0"])
    assert e.value.code == 2 and "--jobs must be at least 1, not 0" in capsys.readouterr().err


def test_an_option_with_its_own_reference_is_paired_with_it(tmp_path):
    """The contextual policies' step is compared with their preset run, not with ``base``
    (which holds neither): 0.4 higher on every seed is a decided +0.4."""
    for name, scores in (
        ("context_preset", [0.2, 0.3, 0.4]),
        ("context_step_0.5", [0.6, 0.7, 0.8]),
    ):
        _result(tmp_path / name, "meta_attention", scores, zero_shot=0.1)
        res = json.loads((tmp_path / name / "results.json").read_text())
        for row in res["rows"]:
            row["score"] = scores[row["seed"]]
        (tmp_path / name / "results.json").write_text(json.dumps(res))
    recs = validate.table(tmp_path, ["context_preset", "context_step_0.5"])
    mine = [r for r in recs if r["option"] == "context_step_0.5"]
    assert [r["k"] for r in mine] == [1, 4]
    assert all(abs(r["vs_reference"]["iqm_diff"] - 0.4) < 1e-9 for r in mine), mine
    assert all(r["vs_reference"]["sign"] == 1 for r in mine)
    assert all(r["vs_reference"] is None for r in recs if r["option"] == "context_preset")
    for option, reference in validate.REFERENCES.items():  # a reference runs what it is for
        assert set(validate.OPTIONS[option][1]) <= set(validate.OPTIONS[reference][1]), option


@pytest.mark.parametrize(("option", "step"), [("context_preset", 0.1), ("context_step_0.5", 0.5)])
def test_the_contextual_options_move_both_policies_by_the_shared_step(option, step):
    """The contextual options compare the shared φ step (0.1 against 0.5): Meta-RNN-reward's
    own 0.5 on Friction, which the paper preset took from them, does not override it, so the
    options rerun what their records ran."""
    from metairl_jax import algorithms
    from metairl_jax.algorithms.spec import resolve_spec
    from metairl_jax.protocol import apply_sets, preset

    items = [*validate.SWEEP_BASE, *validate.OPTIONS[option][2]]
    cfg = apply_sets(preset("paper", "point_mass_friction"), items).meta
    for algo in validate.OPTIONS[option][1]:
        spec = resolve_spec(algorithms.get(algo), cfg)
        assert (cfg.reward_step if spec.reward_step is None else spec.reward_step) == step, algo
    assert preset("paper", "point_mass_friction").meta.meta_rnn_reward.reward_step == 0.5


def test_an_option_that_changes_nothing_is_marked_a_repeat(tmp_path):
    """An option whose resolved config is its reference's (a step already at the preset's
    value) varied nothing: the table says so beside its paired difference, which is then the
    run-to-run noise of a card (here the rows differ, as on a card without --deterministic)."""
    for name in ("context_preset", "context_step_0.5"):
        _result(tmp_path / name, "meta_attention", [0.2, 0.3], zero_shot=0.1)
        res = json.loads((tmp_path / name / "results.json").read_text())
        for row in res["rows"]:
            row["score"] = 0.1 * row["seed"]
        res["config"]["meta"] = {"reward_step": 0.5}
        (tmp_path / name / "results.json").write_text(json.dumps(res))
    recs = validate.table(tmp_path, ["context_preset", "context_step_0.5"])
    text = validate.write_table(tmp_path, recs, "header")
    assert text.count("nothing was varied") == 2  # k = 1 and 4 of the option, not the preset
    repeat = [ln for ln in text.splitlines() if "nothing was varied" in ln]
    assert all("| +0.000 [+0.000, +0.000] (θ fixed" in ln for ln in repeat), repeat
    same_rows = res["rows"]
    res["rows"] = [dict(r, score=r["score"] + 0.1 * (r["seed"] == 0)) for r in same_rows]
    (tmp_path / "context_step_0.5" / "results.json").write_text(json.dumps(res))
    text = validate.write_table(tmp_path, validate.table(tmp_path, ["context_step_0.5"]), "h")
    assert text.count("nothing was varied") == 2 and "| +0.000 [+0.000" not in text, text
    res["rows"] = same_rows
    res["config"]["meta"]["reward_step"] = 0.1  # now the option differs: compared as usual
    (tmp_path / "context_step_0.5" / "results.json").write_text(json.dumps(res))
    text = validate.write_table(tmp_path, validate.table(tmp_path, ["context_step_0.5"]), "h")
    assert "nothing was varied" not in text and "+0.000 [+0.000, +0.000]" in text


def test_algos_run_a_part_of_each_option_at_a_given_share_of_the_card(tmp_path, monkeypatch):
    """Two sweeps side by side on one card, each running one of the options' two algorithms
    into its own folder: each command names only its algorithm, a finished part counts as the
    option done, and every process gets the share it was given."""
    log = _fake_runs(monkeypatch)
    _result(tmp_path / "context_step_0.5", "meta_attention", [0.3])  # this part is finished
    validate.main(["--experts", "runs/x", "--out", str(tmp_path), "--jobs", "2",
                   "--card-share", "0.22", "--algos", "meta_attention",
                   "--options", "context_preset", "context_step_0.5"])  # fmt: skip
    ran = {name: p for what, name, p in log if what == "start"}
    assert list(ran) == ["context_preset"]
    cmd = ran["context_preset"].cmd
    assert cmd[cmd.index("--algo") + 1] == "meta_attention"
    assert ran["context_preset"].env["XLA_PYTHON_CLIENT_MEM_FRACTION"] == "0.220"


def test_the_given_share_wins_over_the_environment_s_and_that_over_the_default(
    tmp_path, monkeypatch, capsys
):
    """--card-share replaces a leftover XLA_PYTHON_CLIENT_MEM_FRACTION, saying so; without
    the flag the variable (whoever started the sweeps set it) is kept."""
    monkeypatch.setenv("XLA_PYTHON_CLIENT_MEM_FRACTION", "0.5")
    for flag, share in ((["--card-share", "0.22"], "0.220"), ([], "0.5")):
        log = _fake_runs(monkeypatch)
        validate.main(["--experts", "runs/x", "--out", str(tmp_path / share), "--jobs", "2",
                       *flag, "--options", "generator_g"])  # fmt: skip
        assert {p.env["XLA_PYTHON_CLIENT_MEM_FRACTION"] for _, _, p in log} == {share}
        said = "--card-share 0.22 replaces XLA_PYTHON_CLIENT_MEM_FRACTION=0.5"
        assert (said in capsys.readouterr().out) == bool(flag)


def test_algos_in_no_option_and_a_share_out_of_range_are_one_clear_line(tmp_path, capsys):
    import pytest

    for bad, says in (
        (["--algos", "airl", "--options", "context_preset"], "--algos airl: in none"),
        (["--card-share", "1.5"], "--card-share must be in (0, 1], not 1.5"),
    ):
        with pytest.raises(SystemExit) as e:
            validate.main(["--experts", "runs/x", "--out", str(tmp_path), *bad])
        assert e.value.code == 2 and says in capsys.readouterr().err


def test_an_option_that_finds_no_device_is_started_again(tmp_path, monkeypatch, capsys):
    """A process that could not create the device (the card full for a moment) is started
    again after a wait, up to START_RETRIES times, its log kept; beyond that it has failed.
    A run that fails otherwise (replay here) is not started again."""
    log = _fake_runs(monkeypatch)
    monkeypatch.setattr(validate, "START_WAIT_S", 0.0)
    _Proc.no_device = {"generator_g": 1, "reward_s": validate.START_RETRIES + 1}
    rc = validate.main(["--experts", "runs/x", "--out", str(tmp_path), "--jobs", "3",
                        "--options", "generator_g", "reward_s", "replay"])  # fmt: skip
    starts = [n for w, n, _ in log if w == "start"]
    assert starts.count("generator_g") == 2 and starts.count("replay") == 1
    assert starts.count("reward_s") == validate.START_RETRIES + 1
    out = capsys.readouterr().out
    assert "generator_g: failed" not in out and "reward_s: failed" in out
    assert "replay: failed" in out and rc == 1
    assert "could not create the device" in out
    assert "CUDA_ERROR_OUT_OF_MEMORY" in (tmp_path / "generator_g.log").read_text()


def test_the_sweep_base_leaves_the_card_presets_as_they_are():
    """Every option starts from SWEEP_BASE; at the paper and gpu presets (the card's sweeps)
    that must change no field, so an option is compared with the preset users run. Only the
    quick preset differs (its generator, f − log π, came from a sweep on that base)."""
    from metairl_jax.protocol.config import apply_sets, to_dict
    from metairl_jax.protocol.presets import PRESETS

    for name in ("paper", "gpu"):
        for env, cfg in PRESETS[name].items():
            assert to_dict(apply_sets(cfg, validate.SWEEP_BASE)) == to_dict(cfg), (name, env)
    quick = PRESETS["quick"]["point_mass"]
    assert to_dict(apply_sets(quick, validate.SWEEP_BASE)) != to_dict(quick)
