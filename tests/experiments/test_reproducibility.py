"""Same seed and config → identical results.json; a SIGKILLed run resumes to the same results."""

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from experiments.run import main
from metairl_jax.checkpoint import Checkpointer

ROOT = Path(__file__).resolve().parents[2]


def _results(path: Path) -> dict:
    return json.loads((path / "results.json").read_text())


def test_same_seed_identical_results(tmp_path, tiny_cli_args, tiny_pma_run, capsys):
    """A second run with the same seed and config (without --tensorboard, which must not change
    anything) gives the shared tiny run's results.json exactly."""
    shutil.copytree(tiny_pma_run, tmp_path / "a", ignore=shutil.ignore_patterns("tensorboard"))
    assert main(["--algo", "policy_meta_airl", "--out", str(tmp_path / "b"), *tiny_cli_args]) == 0
    capsys.readouterr()
    assert _results(tmp_path / "a") == _results(tmp_path / "b")
    # experiments.report rebuilds byte-identical tables from results.json alone ...
    from experiments import report

    a, b = tmp_path / "a", tmp_path / "b"
    (a / "timing.json").unlink()  # results alone
    assert report.main([str(a)]) == 0
    first = {n: (a / n).read_bytes() for n in ("table1.md", "report.md")}
    for n in (*first, "figure3.png", "figure3.pdf", "curves.png"):
        (a / n).unlink()
    assert report.main([str(a)]) == 0
    assert {n: (a / n).read_bytes() for n in first} == first
    for n in ("figure3.png", "figure3.pdf", "curves.png"):
        assert (a / n).stat().st_size > 0, n
    # ... and the same results give the same tables in another run folder.
    (b / "timing.json").unlink()
    assert report.main([str(b)]) == 0
    assert {n: (b / n).read_bytes() for n in first} == first


def _cli(args, env, check=True):
    return subprocess.run(
        [sys.executable, "-m", "experiments.run", *args],
        cwd=ROOT,
        env=env,
        check=check,
        capture_output=True,
        text=True,
    )


def _digest(path: Path) -> dict:
    """sha256 of every file under ``path`` except the append-only run.log."""
    return {
        str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(path.rglob("*"))
        if p.is_file() and p.name != "run.log"
    }


def test_sigkill_mid_checkpoint_then_resume_matches_uninterrupted(tmp_path, tiny_cli_args):
    """Kill -9 while orbax writes checkpoint 2; checkpoint 1 survives, a corrupt or foreign
    checkpoint is refused in one line without touching the run folder, and ``--resume``
    finishes with results identical to an uninterrupted run."""
    args = [
        "--algo",
        "policy_meta_airl",
        *tiny_cli_args,
        "--set",
        "meta.meta_iterations=4",
        "--set",
        "reoptimize=false",  # not what is tested here
    ]
    env = {**os.environ, "METAIRL_NO_BAR": "1", "PYTHONUNBUFFERED": "1"}
    full, cut = tmp_path / "full", tmp_path / "cut"

    def start(out):
        with open(tmp_path / f"{out.name}.stderr", "w") as err:  # a file: no pipe to fill
            return subprocess.Popen(
                [sys.executable, "-m", "experiments.run", *args, "--out", str(out)],
                cwd=ROOT,
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=err,
            )

    # The uninterrupted run goes on beside the one that is killed (CI has 2 cores).
    uninterrupted, proc = start(full), start(cut)
    ckpt = cut / "checkpoints" / "policy_meta_airl"
    saving = ckpt / "2.orbax-checkpoint-tmp"  # orbax's in-progress folder for step 2
    deadline = time.time() + 300
    while time.time() < deadline and not saving.exists() and proc.poll() is None:
        time.sleep(0.002)  # a save lasts ~50 ms
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert saving.exists() and not (ckpt / "2").exists(), "not killed during the save"
    assert (ckpt / "1").is_dir() and not (cut / "results.json").exists()

    # A truncated checkpoint and one from another config: one line, exit 2, nothing changed.
    for name, damage in (("truncated", "truncate"), ("foreign", "foreign")):
        bad = tmp_path / name
        shutil.copytree(cut, bad)
        step1 = bad / "checkpoints" / "policy_meta_airl" / "1"
        if damage == "truncate":
            for f in step1.rglob("*"):
                if f.is_file():
                    f.write_bytes(f.read_bytes()[: len(f.read_bytes()) // 3])
        else:
            shutil.rmtree(bad / "checkpoints" / "policy_meta_airl")
            ck = Checkpointer(bad / "checkpoints" / "policy_meta_airl")
            ck.save(1, {"w": np.zeros((3, 2), np.float32)})
            ck.close()
        before = _digest(bad)
        r = _cli(["--resume", str(bad)], env, check=False)
        assert r.returncode == 2, r.stderr
        # stderr: the run's log lines ("[HH:MM:SS] ...") and exactly one error line.
        err = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith("[")]
        assert len(err) == 1, r.stderr
        assert err[0].startswith("error: policy_meta_airl meta-training: checkpoint"), r.stderr
        assert name != "truncated" or "truncated or from another config" in err[0]
        assert "Traceback" not in r.stderr
        assert _digest(bad) == before

    assert uninterrupted.wait(timeout=600) == 0, (tmp_path / "full.stderr").read_text()
    _cli(["--resume", str(cut)], env)
    assert "resumed meta-training after chunk 1/4" in (cut / "run.log").read_text()
    assert _results(cut) == _results(full)
