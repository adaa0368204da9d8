"""The device-call launcher (benchmarks/gpu_grid.py) on the CPU with a tiny grid: experts,
algorithms on them, the merge, the archives; a second call keeps what finished, and a kept
state unpacks into a fresh machine's folder."""

import json
import os
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

TINY = ["--tasks", "3", "--test-tasks", "2", "--seeds", "2", "--shots", "1,2"]
TINY += ["--set", "expert.iterations=10", "--set", "expert.ppo.n_envs=4"]
TINY += ["--set", "expert.ppo.num_minibatches=2"]
ALGO_ONLY = ["--set", "meta.meta_iterations=2", "--set", "meta.inner_iterations=2"]
ALGO_ONLY += ["--set", "meta.adapt_timesteps=4000", "--set", "meta.eval_every=2"]
ALGO_ONLY += ["--set", "meta.airl.ppo.n_envs=4", "--set", "meta.airl.ppo.num_minibatches=2"]
ALGO_ONLY += ["--set", "reoptimize=false"]


def _grid(tmp_path: Path, tag: str, *more: str, env=None) -> subprocess.CompletedProcess:
    root = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, str(root / "benchmarks" / "gpu_grid.py"), "--deadline", "600"]
    cmd += ["--tag", tag, "--envs", "point_mass", "--algos", "airl", "policy_meta_airl"]
    cmd += ["--preset", "quick", "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "out")]
    cmd += ["--state-dir", str(tmp_path / "no_state")]  # not the repo's committed state
    cmd += ["--expert-flags", " ".join(TINY), *more, "--", *TINY, *ALGO_ONLY]
    env = {"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin", **(env or {})}
    return subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, env=env, timeout=900)


@pytest.mark.slow  # ~4.5 min on a 2-core CPU: docs/testing.md
def test_a_tiny_grid_runs_merges_packs_and_keeps_what_finished(tmp_path):
    extra = "point_mass:policy_meta_airl=--set meta.reward_step=0.3"
    r = _grid(tmp_path, "t", "--keep-state", "--extra", extra)
    assert r.returncode == 0, r.stdout + r.stderr
    top = tmp_path / "runs" / "pm_t_point_mass"
    merged = json.loads((top / "results.json").read_text())
    assert merged["algos"] == ["airl", "policy_meta_airl"]
    pma = json.loads((top / "policy_meta_airl" / "config.json").read_text())
    assert pma["config"]["meta"]["reward_step"] == 0.3  # --extra reached that run only
    airl = json.loads((top / "airl" / "config.json").read_text())
    assert airl["config"]["meta"]["reward_step"] != 0.3
    with tarfile.open(tmp_path / "out" / "pm_t.tgz") as t:
        names = t.getnames()
    assert "runs/pm_t_point_mass/results.json" in names
    assert "runs/pm_exp_point_mass/experts.json" in names
    assert not [n for n in names if "checkpoints" in n or n.endswith("demos.npz")]
    with tarfile.open(tmp_path / "out" / "state_t.tgz") as t:
        assert any("checkpoints" in n for n in t.getnames())  # what a resume needs
    # a second call on the same folders: everything finished, nothing rerun
    (tmp_path / "out" / "pm_t.tgz").unlink()
    r = _grid(tmp_path, "t")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "experts ready: point_mass" in r.stdout
    log = (top / "airl.log").read_text()
    assert log.count("done:") == 1  # the finished run was not started again
    # the kept state, carried to a fresh machine as runs/state_t.tgz, unpacks there
    fresh = tmp_path / "fresh"
    (fresh / "runs").mkdir(parents=True)
    (tmp_path / "out" / "state_t.tgz").rename(fresh / "runs" / "state_t.tgz")
    r = _grid(fresh, "t")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "unpacked" in r.stdout and (fresh / "runs" / "state_t.tgz.done").is_file()
    assert (fresh / "runs" / "pm_t_point_mass" / "airl" / "results.json").is_file()


def test_a_queue_step_started_with_the_lease_nearly_spent_runs_nothing(tmp_path):
    """A lease queue's later step (``$LEASE_END`` near): one line, exit 0, nothing unpacked."""
    import time

    r = _grid(tmp_path, "t", env={"LEASE_END": f"{time.time() + 30:.0f}"})
    assert r.returncode == 0 and "nothing run" in r.stdout, r.stdout + r.stderr
    assert not (tmp_path / "runs").exists() and not (tmp_path / "out").exists()


def test_the_deadline_never_passes_the_lease(monkeypatch):
    import time

    from benchmarks._gpu import Deadline

    monkeypatch.delenv("LEASE_END", raising=False)
    assert 590 < Deadline(600).left() <= 600
    monkeypatch.setenv("LEASE_END", f"{time.time() + 100:.0f}")
    assert 95 < Deadline(600).left() <= 101 and 40 < Deadline(50).left() <= 50


def test_a_running_deadline_follows_the_lease_file_when_it_is_cut(tmp_path, monkeypatch):
    """``$LEASE_FILE`` is read at each look (``lease_queue.py cut`` rewrites it); before a
    cut it may not exist, and the deadline is then its own."""
    import time

    from benchmarks._gpu import Deadline

    monkeypatch.delenv("LEASE_END", raising=False)
    mark = tmp_path / "lease_end"
    monkeypatch.setenv("LEASE_FILE", str(mark))
    d = Deadline(600)
    assert 590 < d.left() <= 600
    mark.write_text(f"{time.time() + 30:.0f}\n")
    assert 25 < d.left() <= 31
    mark.write_text("")  # not a number: ignored (cut writes the file whole, by a rename)
    assert 590 < d.left() <= 600


def _cut_run(folder, payload: bytes) -> None:
    """A begun, unfinished run folder: a config, a checkpoint, no results."""
    (folder / "checkpoints").mkdir(parents=True)
    (folder / "checkpoints" / "state.bin").write_bytes(payload)
    (folder / "config.json").write_text("{}")


def test_a_state_too_big_for_one_archive_comes_back_in_parts_that_unpack(tmp_path, monkeypatch):
    """MuJoCo checkpoints do not fit one returned file: the state splits into parts of whole
    runs, each under the limit, and a fresh machine unpacks every part."""
    import os

    from benchmarks import gpu_grid

    monkeypatch.setattr(gpu_grid, "MAX_RETURNED", 30_000)
    runs = tmp_path / "runs"
    top = runs / "mj_t_ant_vel"
    for algo in ("airl", "meta_airl", "meta_rnn"):
        _cut_run(top / algo, os.urandom(12_000))
    out = tmp_path / "out"
    out.mkdir()
    gpu_grid._pack_state(out, "t", [top], tmp_path, slots=7)
    parts = sorted(p.name for p in out.iterdir())
    assert "state_t.tgz" not in parts and len(parts) >= 2, parts
    assert all((out / p).stat().st_size < 30_000 for p in parts)
    fresh = tmp_path / "fresh" / "runs"
    fresh.mkdir(parents=True)
    for p in parts:
        (out / p).rename(fresh / p)
    gpu_grid._unpack_state(fresh, "t")
    for algo in ("airl", "meta_airl", "meta_rnn"):
        got = fresh / "mj_t_ant_vel" / algo / "checkpoints" / "state.bin"
        assert got.read_bytes() == (top / algo / "checkpoints" / "state.bin").read_bytes()


def test_a_cut_run_leaves_out_the_resume_points_of_the_algorithms_it_finished(tmp_path):
    """One process running several algorithms is cut in the second: the first one's results
    are kept, so its adaptation, reoptimisation and context checkpoints, its older
    meta-training step and the finished ground-truth row's checkpoint are dead weight and stay
    behind; its last meta-training step (the meta-learned parameters) and
    the cut one's checkpoints all come back."""
    import tarfile

    from benchmarks import gpu_grid

    run = tmp_path / "runs" / "mj_t_half_cheetah_vel" / "all"
    ckpts = run / "checkpoints"
    for d in (
        "meta_airl", "meta_airl_adapt", "meta_airl_reopt", "meta_airl_context_0",
        "meta_rnn", "meta_rnn_adapt", "meta_rnn_reopt", "ground_truth_reopt",
    ):  # fmt: skip
        for step in ("9", "10"):  # orbax keeps the last two steps of each
            (ckpts / d / step).mkdir(parents=True)
            (ckpts / d / step / "state.bin").write_bytes(b"x" * 100)
    (run / "config.json").write_text('{"algos": ["meta_airl", "meta_rnn"]}')
    (run / "reopt_ground_truth.json").write_text("{}")  # Table 1's ground-truth row is done
    (run / "results.json").write_text('{"algos": ["meta_airl"]}')
    out = tmp_path / "out"
    out.mkdir()
    gpu_grid._pack_state(out, "t", [run.parent], tmp_path, slots=3)
    names = {n for p in out.iterdir() for n in tarfile.open(p).getnames()}
    got = {"/".join(n.split("/")[4:6]) for n in names if n.endswith("/state.bin")}
    # the finished one's meta-learned parameters are its last step; the cut one keeps both
    want = {"meta_airl/10", "meta_rnn/9", "meta_rnn/10", "meta_rnn_adapt/9", "meta_rnn_adapt/10"}
    want |= {"meta_rnn_reopt/9", "meta_rnn_reopt/10"}
    assert got == want, names
    assert "runs/mj_t_half_cheetah_vel/all/results.json" in names


def test_the_state_leaves_out_finished_checkpoints_and_what_cannot_come_back(
    tmp_path, monkeypatch, capsys
):
    """A finished run needs only its results to be kept, so its checkpoints stay behind; its
    results come first, and parts beyond the files a call returns are named, not written."""
    import os
    import tarfile

    from benchmarks import gpu_grid

    monkeypatch.setattr(gpu_grid, "MAX_RETURNED", 30_000)
    top = tmp_path / "runs" / "pm_t_point_mass"
    done = top / "airl"
    _cut_run(done, os.urandom(16_000))
    (done / "config.json").write_text('{"algos": ["airl"]}')
    (done / "results.json").write_text('{"algos": ["airl"]}')
    (done / ".lock").write_text("123")
    for algo in ("meta_rnn", "meta_attention", "meta_rnn_reward"):
        _cut_run(top / algo, os.urandom(16_000))
    out = tmp_path / "out"
    out.mkdir()
    gpu_grid._pack_state(out, "t", [top], tmp_path, slots=2)
    parts = sorted(out.iterdir())
    assert [p.name for p in parts] == ["state_t_00.tgz", "state_t_01.tgz"]
    names = [n for p in parts for n in tarfile.open(p).getnames()]
    assert "runs/pm_t_point_mass/airl/results.json" in names
    assert not any(n.startswith("runs/pm_t_point_mass/airl/checkpoints") for n in names)
    assert not any(n.endswith(".lock") for n in names)
    cut = {a for a in ("meta_rnn", "meta_attention", "meta_rnn_reward")
           if f"runs/pm_t_point_mass/{a}/checkpoints/state.bin" in names}  # fmt: skip
    assert len(cut) == 2, names  # two parts of one cut run each; the third is named
    (missing,) = {"meta_rnn", "meta_attention", "meta_rnn_reward"} - cut
    said = capsys.readouterr().out
    assert "state_t_02.tgz: not packed" in said and f"pm_t_point_mass/{missing}" in said, said


def _finished_run(folder, algos) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.json").write_text(json.dumps({"algos": algos}))
    (folder / "results.json").write_text(json.dumps({"algos": algos}))


def test_seeds_with_their_own_demos_leave_results_and_experts_first_in_the_state(
    tmp_path, monkeypatch, capsys
):
    """Each of 20 seeds draws its own demos (``demos_seedN.npz`` in every run folder): a
    finished run's demos and checkpoints never travel, the experts' parameters come before the
    cut runs, and what the call cannot return is a cut run, named (a device call once lost the
    finished results and the experts behind 70 MB of finished runs' demos)."""
    import os

    from benchmarks import gpu_grid

    monkeypatch.setattr(gpu_grid, "MAX_RETURNED", 30_000)
    runs = tmp_path / "runs"
    top = runs / "pm_t_point_mass"
    for algo in ("airl", "pemirl"):
        _finished_run(top / algo, [algo])
        for seed in range(3):
            (top / algo / f"demos_seed{seed}.npz").write_bytes(os.urandom(9_000))
            (top / algo / f"demos_seed{seed}.json").write_text("{}")
        _cut_run(top / algo, os.urandom(9_000))  # a finished run's checkpoints stay behind
        _finished_run(top / algo, [algo])
    for algo in ("meta_rnn", "meta_rnn_reward"):
        _cut_run(top / algo, os.urandom(25_500))  # one part each
    experts = runs / "pm_exp_point_mass"
    _finished_run(experts, ["expert"])
    (experts / "experts.json").write_text("{}")
    (experts / "experts").mkdir()
    (experts / "experts" / "params.npz").write_bytes(os.urandom(2_000))
    (experts / "checkpoints").mkdir()
    (experts / "checkpoints" / "ppo.bin").write_bytes(os.urandom(9_000))
    out = tmp_path / "out"
    out.mkdir()
    gpu_grid._pack_state(out, "t", [top, experts], tmp_path, slots=2)
    names = [n for p in sorted(out.iterdir()) for n in tarfile.open(p).getnames()]
    for algo in ("airl", "pemirl"):
        assert f"runs/pm_t_point_mass/{algo}/results.json" in names
        assert f"runs/pm_t_point_mass/{algo}/demos_seed0.json" in names
    assert "runs/pm_exp_point_mass/experts/params.npz" in names
    assert not [n for n in names if "demos_seed" in n and n.endswith(".npz")], names
    assert not [n for n in names if n.startswith("runs/pm_exp_point_mass/checkpoints")], names
    packed_cut = [a for a in ("meta_rnn", "meta_rnn_reward")
                  if f"runs/pm_t_point_mass/{a}/checkpoints/state.bin" in names]  # fmt: skip
    assert len(packed_cut) == 1, names
    assert "not packed" in capsys.readouterr().out
    # the results archive leaves out every demo file, per seed too
    gpu_grid._pack(out / "r.tgz", [top, experts], tmp_path)
    got = tarfile.open(out / "r.tgz").getnames()
    assert "runs/pm_t_point_mass/pemirl/results.json" in got
    assert not [n for n in got if n.endswith(".npz") and "demos" in n], got


def test_pack_takes_relative_run_folders(tmp_path, monkeypatch):
    """The default ``--runs runs`` is relative to the working folder; the archive names are
    still relative to the folder above it (a device call once lost its results to this)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from benchmarks.gpu_grid import _pack

    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs" / "pm_x" / "checkpoints").mkdir(parents=True)
    (tmp_path / "runs" / "pm_x" / "results.json").write_text("{}")
    (tmp_path / "runs" / "pm_x" / "checkpoints" / "1").write_text("")
    _pack(tmp_path / "a.tgz", [Path("runs") / "pm_x"], Path("runs").absolute().parent)
    with tarfile.open(tmp_path / "a.tgz") as t:
        assert sorted(t.getnames()) == ["runs/pm_x", "runs/pm_x/results.json"]


def test_demo_files_too_big_to_come_back_stay_behind_with_their_json(tmp_path, monkeypatch, capsys):
    """MuJoCo's demos (72 MB a seed) never fit a returned file: they are left out, the .json
    that records their digest is kept, and small demo files still travel."""
    import os

    from benchmarks import gpu_grid

    monkeypatch.setattr(gpu_grid, "BIG_DEMOS", 10_000)
    run = tmp_path / "runs" / "mj_t_half_cheetah_vel" / "airl"
    _cut_run(run, os.urandom(1_000))
    (run / "demos_seed1.npz").write_bytes(os.urandom(20_000))
    (run / "demos_seed1.json").write_text('{"sha256": "x"}')
    (run / "demos.npz").write_bytes(os.urandom(5_000))
    out = tmp_path / "out"
    out.mkdir()
    gpu_grid._pack_state(out, "t", [run.parent], tmp_path, slots=3)
    names = tarfile.open(out / "state_t.tgz").getnames()
    base = "runs/mj_t_half_cheetah_vel/airl/"
    assert base + "demos_seed1.json" in names and base + "demos.npz" in names
    assert base + "demos_seed1.npz" not in names and base + "checkpoints/state.bin" in names
    assert "1 demo files (20,000 bytes) left out" in capsys.readouterr().out
    assert gpu_grid._size(run) == sum(
        f.stat().st_size for f in run.rglob("*") if f.is_file() and f.name != "demos_seed1.npz"
    )


def test_big_demos_linked_into_a_run_stay_behind_and_the_state_unpacks(
    tmp_path, monkeypatch, capsys
):
    """A run's demos are hard links to the experts' common ones: a big one stays behind under
    both names, so the archive has no link to a member it lacks and unpacks on a fresh machine."""
    from benchmarks import gpu_grid

    monkeypatch.setattr(gpu_grid, "BIG_DEMOS", 10_000)
    common = tmp_path / "runs" / "mj_exp_x" / "common" / "k"
    common.mkdir(parents=True)
    (common / "demos.npz").write_bytes(os.urandom(20_000))
    (common / "demos.json").write_text('{"sha256": "x"}')
    run = tmp_path / "runs" / "mj_t_x" / "airl"
    run.mkdir(parents=True)
    for name in ("demos.npz", "demos.json"):
        os.link(common / name, run / name)
    gpu_grid._pack(tmp_path / "s.tgz", [tmp_path / "runs"], tmp_path, results_only=False)
    assert "1 demo files (20,000 bytes) left out" in capsys.readouterr().out  # the link: none
    names = tarfile.open(tmp_path / "s.tgz").getnames()
    assert "runs/mj_t_x/airl/demos.json" in names
    assert not [n for n in names if n.endswith("demos.npz")]
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    gpu_grid._extract(tmp_path / "s.tgz", fresh / "runs")  # raised KeyError on the dangling link
    assert (fresh / "runs/mj_t_x/airl/demos.json").read_text() == '{"sha256": "x"}'
    gpu_grid._extract(tmp_path / "s.tgz", fresh / "elsewhere")  # the links follow the rename
    for folder in ("mj_t_x/airl", "mj_exp_x/common/k"):
        assert (fresh / "elsewhere" / folder / "demos.json").read_text() == '{"sha256": "x"}'


def test_deterministic_asks_xla_for_deterministic_kernels():
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from benchmarks import gpu_grid

    args = gpu_grid.build_parser().parse_args(["--deadline", "1", "--tag", "t", "--deterministic"])
    base = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    env = gpu_grid.run_env(Path("runs"), deterministic=args.deterministic, base=base)
    assert env["XLA_FLAGS"].split() == [base["XLA_FLAGS"], "--xla_gpu_deterministic_ops=true"]
    assert "XLA_FLAGS" not in gpu_grid.run_env(Path("runs"), deterministic=False, base={})


def test_committed_state_fills_in_only_what_the_runs_folder_lacks(tmp_path):
    """A fresh checkout's grid starts from the state committed under benchmarks/results/gpu/state:
    run folders missing from --runs are unpacked; one already there (a warm machine's, newer)
    is left as it is, and the committed archives stay in place."""
    from benchmarks import gpu_grid

    runs = tmp_path / "a" / "runs"
    top = runs / "pm_t_point_mass"
    _cut_run(top / "meta_rnn", b"old")
    done = top / "airl"
    done.mkdir(parents=True)
    (done / "config.json").write_text("{}")
    (done / "results.json").write_text('{"algos": ["airl"]}')
    experts = runs / "pm_exp_point_mass"
    experts.mkdir()
    (experts / "config.json").write_text("{}")
    (experts / "experts.json").write_text("{}")
    (runs / "pm_exp_point_mass.log").write_text("log")
    out = tmp_path / "out"
    out.mkdir()
    gpu_grid._pack_state(
        out, "t", [top, experts, runs / "pm_exp_point_mass.log"], tmp_path / "a", 7
    )
    committed = tmp_path / "clone" / "state"
    committed.mkdir(parents=True)
    for p in out.iterdir():
        p.rename(committed / p.name)
    fresh = tmp_path / "b" / "runs"
    _cut_run(fresh / "pm_t_point_mass" / "meta_rnn", b"newer")  # the warm machine's own
    gpu_grid._unpack_state(fresh, "t", committed)
    assert (fresh / "pm_t_point_mass" / "airl" / "results.json").is_file()
    assert (fresh / "pm_exp_point_mass" / "experts.json").is_file()
    assert (fresh / "pm_exp_point_mass.log").read_text() == "log"
    kept = fresh / "pm_t_point_mass" / "meta_rnn" / "checkpoints" / "state.bin"
    assert kept.read_bytes() == b"newer"
    assert sorted(os.listdir(committed)) == ["state_t.tgz"]
    # a new grid (another tag) on those experts: only --state-from t brings t's folders
    newer = tmp_path / "c" / "runs"
    gpu_grid._unpack_state(newer, "u", committed)
    assert not newer.exists() or not any(newer.iterdir())
    gpu_grid._unpack_state(newer, "u", committed, also=["t"])
    assert (newer / "pm_exp_point_mass" / "experts.json").is_file()
    # a --runs of another name gets the folders packed from runs/, and nothing beside it
    other = tmp_path / "d" / "my_runs"
    gpu_grid._unpack_state(other, "t", committed)
    assert (other / "pm_t_point_mass" / "airl" / "results.json").is_file()
    assert (other / "pm_exp_point_mass.log").read_text() == "log"
    assert sorted(os.listdir(tmp_path / "d")) == ["my_runs"]


@pytest.mark.slow  # ~5 min on a 2-core CPU: three tiny grids (docs/testing.md)
def test_a_cut_grid_committed_continues_from_a_fresh_clone_to_the_uninterrupted_results(
    tmp_path,
):
    """The grid state outlives a checkout: a call whose runs stop after one chunk
    (--stop-after 0: the experts after their first iteration, so no algorithm starts) packs
    its state; committed to a git repo and cloned afresh (no runs/), the next call unpacks it
    from the clone's state folder, resumes the cut experts, runs the algorithms on them and
    ends with the results of an uninterrupted grid, here run with --one-process (the
    algorithms one after another in one process, in one folder) to the same numbers."""
    whole = tmp_path / "whole"
    whole.mkdir()
    r = _grid(whole, "t", "--one-process")
    assert r.returncode == 0, r.stdout + r.stderr
    cut = tmp_path / "cut"
    cut.mkdir()
    r = _grid(cut, "t", "--keep-state", "--stop-after", "0")
    assert r.returncode == 0, r.stdout + r.stderr
    assert not (cut / "runs" / "pm_exp_point_mass" / "experts.json").exists()
    assert "experts ready: none" in r.stdout, r.stdout
    repo = tmp_path / "repo"
    state = repo / "benchmarks" / "results" / "gpu" / "state"
    state.mkdir(parents=True)
    for p in (cut / "out").glob("state_t*.tgz"):
        p.rename(state / p.name)
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "init.defaultBranch=main"]
    for cmd in (["init", "-q"], ["add", "-A"], ["commit", "-qm", "state"]):
        subprocess.run([*git, *cmd], cwd=repo, check=True, capture_output=True)
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(repo), str(clone)], check=True, capture_output=True)
    assert not (clone / "runs").exists()
    r = _grid(clone, "t", "--state-dir", str(clone / "benchmarks" / "results" / "gpu" / "state"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "unpacked the committed state_t" in r.stdout, r.stdout
    log = (clone / "runs" / "pm_exp_point_mass" / "run.log").read_text()
    assert "experts: resumed at iteration 1/10" in log, log
    assert (whole / "runs" / "pm_t_point_mass" / "all" / "results.json").is_file()
    a, b = (
        json.loads((d / "runs" / "pm_t_point_mass" / "results.json").read_text())
        for d in (whole, clone)
    )  # each merged by experiments.hosts: from the one folder, and from one per algorithm
    assert a["algos"] == b["algos"] == ["airl", "policy_meta_airl"]
    assert a["rows"] == b["rows"] and a["curves"] == b["curves"]


def test_wheels_a_grid_beside_installed_are_used_not_installed_again(tmp_path):
    """Two grids side by side: the second finds the first's install in the site folder and
    puts it on its path instead of installing over it (that broke both); with neither an
    install nor wheels it says so."""
    from benchmarks._gpu import install_wheels

    site = tmp_path / "site"
    (site / "carried_mod_xyz").mkdir(parents=True)
    (site / "carried_mod_xyz" / "__init__.py").write_text("")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    empty = tmp_path / "no_wheels"
    empty.mkdir()
    install_wheels([str(empty)], "carried_mod_xyz", env, tmp_path / "pip.log", site=site)
    assert env["PYTHONPATH"].split(os.pathsep)[0] == str(site)
    assert not (tmp_path / "pip.log").exists()  # nothing installed
    env.pop("PYTHONPATH")
    with pytest.raises(SystemExit, match="no wheels in"):
        install_wheels([str(empty)], "other_mod_xyz", env, tmp_path / "pip.log", site=site)
