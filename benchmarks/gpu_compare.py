"""The GPU comparison table of docs/reports/benchmarks.md in one device call, made to end inside the
deadline: the JAX side on the card against the torch reference (imitation + SB3,
SubprocVecEnv) on the same machine's CPU cores, for HalfCheetahVel (experts trained first) and
then PointMass. Logs and compare.jsonl records land in $OUT.

    python benchmarks/gpu_compare.py --deadline 565 --parts hc pm \\
        --wheels .whl --wheels .whl_bench      # both wheel folders carried

HalfCheetahVel takes ≈ 480 s on an H100 (experts 230, JAX side with its two MJX compiles
≈ 190, torch 10 rounds ≈ 50); PointMass ≈ 190 s (two torch seeds of 70 s). ``--repeats 1``
(timed runs per JAX measurement after the compile) saves ≈ 35 s.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tarfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._gpu import Deadline, install_wheels, machine_card  # noqa: E402

PM_SECONDS = 190  # what the PointMass part needs (two torch seeds): skipped with less left


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python benchmarks/gpu_compare.py", description=__doc__)
    p.add_argument("--deadline", type=float, required=True, help="seconds for the whole call")
    p.add_argument("--parts", nargs="+", choices=("hc", "pm"), default=["hc", "pm"])
    p.add_argument(
        "--experts", default="runs/exp_hc", help="HalfCheetahVel experts (trained here if absent)"
    )
    p.add_argument("--expert-iterations", type=int, default=120)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=os.environ.get("OUT", "/tmp/out"))
    p.add_argument("--wheels", action="append", default=[], metavar="DIR")
    return p


def _run(cmd: list[str], log: Path, env: dict, seconds: float) -> int:
    """``cmd`` with its output to ``log`` and this terminal; SIGINT after ``seconds``."""
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True)
    timer = threading.Timer(max(seconds, 1.0), p.send_signal, [signal.SIGINT])
    timer.start()
    with open(log, "w") as f:
        for line in p.stdout:  # the torch side's progress lines use \r: keep the log readable
            for part in line.replace("\r", "\n").splitlines(keepends=True):
                if "round: " not in part and "settotalmass" not in part:
                    f.write(part)
                    print(part, end="", flush=True)
    timer.cancel()
    return p.wait()


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    deadline, out = Deadline(args.deadline), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONUNBUFFERED="1", METAIRL_NO_BAR="1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    install_wheels(args.wheels, "mujoco.mjx, brax, imitation, torch", env, out / "pip.log")
    (out / "card.txt").write_text(machine_card(env))
    print((out / "card.txt").read_text().strip().replace("\n", " | "), flush=True)
    py, compare = [sys.executable], [sys.executable, str(ROOT / "benchmarks" / "compare.py")]
    exp = Path(args.experts)
    if "hc" in args.parts:
        if not (exp / "demos.npz").is_file():
            cmd = py + ["-m", "experiments.run", "--algo", "expert", "--env", "half_cheetah_vel"]
            cmd += ["--preset", "gpu", "--seeds", "1", "--test-tasks", "3", "--demos", "4"]
            cmd += ["--out", str(exp), "--set", f"expert.iterations={args.expert_iterations}"]
            mem = {"XLA_PYTHON_CLIENT_MEM_FRACTION": "0.9"}
            _run(cmd, out / "experts_hc.log", {**env, **mem}, deadline.left() - 10)
        cmd = compare + ["--env", "half_cheetah_vel", "--demos", str(exp / "demos")]
        cmd += ["--vec", "subproc", "--torch-seeds", "1", "--timesteps", "100000", "--no-scaling"]
        cmd += ["--repeats", str(args.repeats), "--out", str(out / "compare_hc.jsonl")]
        _run(cmd, out / "compare_hc.log", env, deadline.left() - 10)
        if (exp / "results.json").is_file():
            shutil.copy(exp / "results.json", out / "experts_hc_results.json")
    if "pm" in args.parts and deadline.left() > PM_SECONDS:
        cmd = compare + ["--env", "point_mass", "--vec", "subproc", "--torch-seeds", "2"]
        cmd += [
            "--no-scaling",
            "--repeats",
            str(args.repeats),
            "--out",
            str(out / "compare_pm.jsonl"),
        ]
        _run(cmd, out / "compare_pm.log", env, deadline.left() - 10)
    if exp.is_dir():  # the experts without their demos (rolled out again) for later --experts
        with tarfile.open(out / "exp_hc.tgz", "w:gz") as t:
            t.add(exp, filter=lambda i: None if i.name.endswith("demos.npz") else i)
    return 0


if __name__ == "__main__":
    sys.exit(main())
