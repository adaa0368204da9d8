"""Same seed and config → identical results.json; a SIGKILLed run resumes to the same results."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from experiments.run import main

ROOT = Path(__file__).resolve().parents[1]


def _results(path: Path) -> dict:
    return json.loads((path / "results.json").read_text())


def test_same_seed_identical_results(tmp_path, tiny_cli_args, capsys):
    for name in ("a", "b"):
        assert (
            main(["--algo", "policy_meta_airl", "--out", str(tmp_path / name), *tiny_cli_args]) == 0
        )
    capsys.readouterr()
    assert _results(tmp_path / "a") == _results(tmp_path / "b")


def test_sigkill_then_resume_matches_uninterrupted(tmp_path, tiny_cli_args):
    args = ["--algo", "policy_meta_airl", *tiny_cli_args, "--set", "meta.meta_iterations=4"]
    env = {**os.environ, "METAIRL_NO_BAR": "1", "PYTHONUNBUFFERED": "1"}
    full, cut = tmp_path / "full", tmp_path / "cut"
    subprocess.run(
        [sys.executable, "-m", "experiments.run", *args, "--out", str(full)],
        cwd=ROOT,
        env=env,
        check=True,
        capture_output=True,
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", "experiments.run", *args, "--out", str(cut)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    ckpt = cut / "checkpoints" / "policy_meta_airl"
    deadline = time.time() + 300
    while time.time() < deadline and not (ckpt / "1").is_dir():
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (ckpt / "1").is_dir(), "the run never wrote its first checkpoint"
    assert not (cut / "results.json").exists(), "killed too late: the run had finished"
    subprocess.run(
        [sys.executable, "-m", "experiments.run", "--resume", str(cut)],
        cwd=ROOT,
        env=env,
        check=True,
        capture_output=True,
    )
    assert "resumed meta-training" in (cut / "run.log").read_text()
    assert _results(cut) == _results(full)
