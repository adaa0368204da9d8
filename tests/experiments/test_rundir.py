"""The run folder: its state for the CLI and launchers, the lock against a second writer, and
a write that fails half-way (full disk) leaving the last good results readable."""

import errno
import json
import shutil
import subprocess
import sys

import pytest

from experiments import rundir
from experiments.run import main
from experiments.rundir import RunDir


def test_state_new_cut_finished(tmp_path, tiny_pma_run, capsys):
    assert RunDir(tmp_path / "none").state == "new"
    run = tmp_path / "run"
    shutil.copytree(tiny_pma_run, run)
    assert RunDir(run).state == "finished"
    assert rundir.main([str(run)]) == 0 and capsys.readouterr().out.strip() == "finished"
    (run / "results.json").unlink()  # as a run cut before its first algorithm finished
    assert RunDir(run).state == "cut"
    stored = json.loads((run / "config.json").read_text())
    stored["algos"] = ["airl", "policy_meta_airl"]
    (run / "config.json").write_text(json.dumps(stored))
    shutil.copy(tiny_pma_run / "results.json", run / "results.json")
    assert RunDir(run).state == "cut"  # one of its two algorithms finished


def test_a_second_process_on_the_folder_is_refused(tmp_path, tiny_pma_run, capsys):
    run = tmp_path / "run"
    shutil.copytree(tiny_pma_run, run)
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from experiments.rundir import RunDir; "
            f"RunDir({str(run)!r}).lock(); print('locked', flush=True); sys.stdin.read()",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        code = main(["--resume", str(run), "--no-report"])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1, err
        assert f"run folder {run} is in use by another process" in err
        code = main(["--algo", "airl", "--out", str(run), "--overwrite"])
        assert code == 2 and "in use by another process" in capsys.readouterr().err
        assert (run / "results.json").is_file()  # --overwrite did not remove it
    finally:
        holder.communicate("")
    # the holder's exit released the lock: no stale lock file blocks the next process
    assert main(["--resume", str(run), "--no-report"]) == 0
    assert "policy_meta_airl: already finished, kept" in (run / "run.log").read_text()


def test_a_full_disk_while_writing_results_keeps_the_last_good_ones(
    tmp_path, capsys, tiny_cli_args, monkeypatch
):
    """The second algorithm's results.json write fails half-way (ENOSPC): one error line,
    exit 2, the first algorithm's results.json still whole, no temp file left behind; the
    run resumes to the end once there is room."""
    from metairl_jax import fileio

    real = fileio.atomic_write
    calls = {"results": 0}

    def failing(path, write):
        if path.name == "results.json":
            calls["results"] += 1
            if calls["results"] == 2:

                def half(f):
                    f.write(b'{"rows": [')
                    raise OSError(errno.ENOSPC, "No space left on device", str(path))

                return real(path, half)
        return real(path, write)

    monkeypatch.setattr(fileio, "atomic_write", failing)
    run = tmp_path / "run"
    args = ["--algo", "airl,policy_meta_airl", "--out", str(run), *tiny_cli_args, "--no-report"]
    code = main(args)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert err[-1].startswith("error: ") and "No space left on device" in err[-1], err
    kept = json.loads((run / "results.json").read_text())
    assert kept["algos"] == ["airl"]
    assert not [p for p in run.iterdir() if p.name.endswith(".tmp")]
    assert RunDir(run).state == "cut"
    monkeypatch.setattr(fileio, "atomic_write", real)
    assert main(["--resume", str(run), "--no-report"]) == 0
    done = json.loads((run / "results.json").read_text())
    assert done["algos"] == ["airl", "policy_meta_airl"]
    assert [r for r in done["rows"] if r["algo"] == "airl"] == kept["rows"]


@pytest.mark.parametrize("argv", [[], ["-x", "y"]])
def test_state_command_usage(argv, capsys):
    assert rundir.main(argv) == 2 and "usage" in capsys.readouterr().out


def test_a_run_records_its_code_and_package_versions(tiny_pma_run):
    import jax

    from experiments.results import git_revision

    stored = json.loads((tiny_pma_run / "config.json").read_text())
    assert stored["provenance"]["packages"]["jax"] == jax.__version__
    assert stored["provenance"]["git"] == git_revision()  # None outside a git clone
    machine = json.loads((tiny_pma_run / "timing.json").read_text())["machine"]
    assert machine["packages"]["mujoco-mjx"] and "git" in machine
