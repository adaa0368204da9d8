"""A paper grid inside one device call: experts per env, then every algorithm as its own process
on those experts, all at once on one card, each cut at the deadline and resumable; merged per
env and packed for the trip back (a device call returns only a few files of ≤ 16 MiB).

    python benchmarks/gpu_grid.py --deadline 540 --tag trpo \\
        --algos airl meta_airl policy_meta_airl meta_rnn [-- extra run.py flags]

Each run folder's state (new, cut, finished) comes from ``experiments.rundir``: a finished run
is kept, a cut one resumed with ``--resume``, a new one started. ``--keep-state`` packs run
folders with their checkpoints and demos into ``$OUT/state_TAG.tgz`` (and the compile cache
into ``state_TAG_cache.tgz`` when it fits); carry them back as ``runs/state_TAG*.tgz`` and the
next call continues from them. ``--extra ENV:ALGO='--set ...'`` adds flags to one run (a
hyperparameter chosen on validation tasks for that pair only). On a CPU the same command runs
the same programs, slower (tests/test_gpu_grid.py runs a tiny grid).
"""

from __future__ import annotations

import argparse
import os
import shlex
import signal
import subprocess
import sys
import tarfile
import time
from pathlib import Path

from experiments.presets import preset
from experiments.rundir import CUT, FINISHED, RunDir

ENVS = ("point_mass", "point_mass_friction")
ALGOS = ("airl", "meta_airl", "policy_meta_airl", "meta_rnn")
GRACE_S = 40  # a cut process gets SIGINT this long before the deadline, to checkpoint and exit
KILL_AFTER_S = 20  # then SIGKILL, if it is still compiling (it cannot stop mid-compile)
MAX_RETURNED = 16_000_000  # bytes: a device call returns no bigger file


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python benchmarks/gpu_grid.py", description=__doc__)
    p.add_argument("--deadline", type=float, required=True, help="seconds for the whole call")
    p.add_argument("--tag", required=True, help="names runs/pm_TAG_ENV/ALGO and the archives")
    p.add_argument("--envs", nargs="+", default=list(ENVS))
    p.add_argument("--algos", nargs="+", default=list(ALGOS))
    p.add_argument("--preset", default="paper")
    p.add_argument("--runs", default="runs", help="where the run folders live")
    p.add_argument("--out", default=os.environ.get("OUT", "/tmp/out"), help="what goes back")
    p.add_argument("--keep-state", action="store_true", help="pack checkpoints to carry back")
    p.add_argument("--extra", action="append", default=[], metavar="ENV:ALGO=FLAGS")
    p.add_argument(
        "--expert-flags", default="", help="flags for the expert runs (default: the preset's)"
    )
    p.add_argument("run_flags", nargs=argparse.REMAINDER, help="after --: flags for every run")
    return p


def _extras(items: list[str]) -> dict[tuple[str, str], list[str]]:
    out = {}
    for item in items:
        pair, _, flags = item.partition("=")
        env, _, algo = pair.partition(":")
        if not (env and algo and flags):
            raise SystemExit(f"error: --extra {item!r}: write ENV:ALGO='--set FIELD=VALUE ...'")
        out[(env, algo)] = shlex.split(flags)
    return out


class Deadline:
    def __init__(self, seconds: float):
        self.end = time.monotonic() + seconds

    def left(self) -> float:
        return self.end - time.monotonic()


def _start(cmd: list[str], log: Path, env: dict) -> subprocess.Popen:
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as f:
        return subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, env=env)


def _wait_all(procs: list[subprocess.Popen], stop_at: float) -> None:
    """Waits for ``procs``; at ``stop_at`` (monotonic) SIGINT to the rest, SIGKILL later."""
    while any(p.poll() is None for p in procs) and time.monotonic() < stop_at:
        time.sleep(1.0)
    alive = [p for p in procs if p.poll() is None]
    for p in alive:
        p.send_signal(signal.SIGINT)
    kill_at = time.monotonic() + KILL_AFTER_S
    while any(p.poll() is None for p in alive) and time.monotonic() < kill_at:
        time.sleep(0.5)
    for p in alive:
        if p.poll() is None:
            p.kill()
            p.wait()


def _unpack_state(runs: Path, tag: str) -> None:
    for name in (f"state_{tag}.tgz", f"state_{tag}_cache.tgz"):
        f = runs / name
        if f.is_file():
            with tarfile.open(f) as t:
                try:
                    t.extractall(runs.absolute().parent, filter="tar")
                except TypeError:  # a Python without extraction filters
                    t.extractall(runs.absolute().parent)
            f.rename(f.with_name(f.name + ".done"))
            print(f"unpacked {f}", flush=True)


def _pack(path: Path, folders: list[Path], base: Path, skip=("checkpoints", "demos.npz")):
    def keep(info: tarfile.TarInfo):
        parts = Path(info.name).parts
        return None if any(s in parts for s in skip) else info

    with tarfile.open(path, "w:gz") as t:
        for d in folders:
            if d.exists():
                t.add(d, arcname=str(d.relative_to(base)), filter=keep if skip else None)


def run_grid(args) -> int:
    deadline = Deadline(args.deadline)
    runs, out = Path(args.runs), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs.mkdir(parents=True, exist_ok=True)
    base = runs.absolute().parent
    extras = _extras(args.extra)
    flags = [f for f in args.run_flags if f != "--"]
    env = dict(os.environ, PYTHONUNBUFFERED="1", METAIRL_NO_BAR="1")
    env.setdefault("JAX_COMPILATION_CACHE_DIR", str((runs / "jax_cache").absolute()))
    py = [sys.executable, "-m", "experiments.run"]
    _unpack_state(runs, args.tag)
    t0 = time.monotonic()
    query = ["nvidia-smi", "--query-gpu=name,memory.total", "--format=csv,noheader"]
    try:
        card = subprocess.run(query, capture_output=True, text=True, check=False).stdout
    except FileNotFoundError:
        card = "no nvidia-smi: a CPU machine\n"
    (out / "card.txt").write_text(card)

    # experts, one process per env, a third of the card each at most
    procs = []
    for e in args.envs:
        exp = runs / f"pm_exp_{e}"
        state = RunDir(exp).state
        if state == FINISHED:
            continue
        if state == CUT:
            cmd = py + ["--resume", str(exp), "--no-report"]
        else:  # the preset's test tasks, so that the algorithms' runs accept these experts
            n_test = preset(args.preset, e).n_test_tasks
            cmd = py + [
                "--algo", "expert", "--env", e, "--preset", args.preset, "--seeds", "1",
                "--test-tasks", str(n_test), "--demos", "1", "--out", str(exp), "--no-report",
                *shlex.split(args.expert_flags),
            ]  # fmt: skip
        mem = {"XLA_PYTHON_CLIENT_MEM_FRACTION": "0.3"}
        procs.append(_start(cmd, runs / f"pm_exp_{e}.log", {**env, **mem}))
    _wait_all(procs, deadline.end - GRACE_S)
    ready = [e for e in args.envs if RunDir(runs / f"pm_exp_{e}").state == FINISHED]
    print(f"[{time.monotonic() - t0:.0f}s] experts ready: {' '.join(ready) or 'none'}", flush=True)

    # every algorithm of every env with experts, at once, the card's memory split between them
    pairs = [(e, a) for e in ready for a in args.algos]
    mem = env.get("XLA_PYTHON_CLIENT_MEM_FRACTION") or f"{0.9 / max(len(pairs), 1):.3f}"
    procs = []
    for e, a in pairs:
        folder = runs / f"pm_{args.tag}_{e}" / a
        state = RunDir(folder).state
        if state == FINISHED:
            continue
        if state == CUT:
            cmd = py + ["--resume", str(folder), "--no-report"]
        else:
            cmd = py + [
                "--algo", a, "--env", e, "--preset", args.preset, "--experts",
                str(runs / f"pm_exp_{e}"), "--out", str(folder), "--no-report",
                *flags, *extras.get((e, a), []),
            ]  # fmt: skip
        log = runs / f"pm_{args.tag}_{e}" / f"{a}.log"
        procs.append(_start(cmd, log, {**env, "XLA_PYTHON_CLIENT_MEM_FRACTION": mem}))
    _wait_all(procs, deadline.end - GRACE_S)
    print(f"[{time.monotonic() - t0:.0f}s] algorithms done", flush=True)

    # merge what finished, pack results (no checkpoints, no demos) and the experts' records
    packed = []
    for e in args.envs:
        top = runs / f"pm_{args.tag}_{e}"
        parts = [str(top / a) for a in args.algos if RunDir(top / a).state == FINISHED]
        print(f"{e}: finished {' '.join(parts) or 'none'}", flush=True)
        if parts:
            with open(top / "merge.log", "w") as f:
                subprocess.run(
                    [sys.executable, "-m", "experiments.hosts", str(top), "--algos", *parts],
                    stdout=f, stderr=subprocess.STDOUT, env=env, check=False,
                )  # fmt: skip
        packed += [top, runs / f"pm_exp_{e}", runs / f"pm_exp_{e}.log"]
    if args.keep_state:
        state = out / f"state_{args.tag}.tgz"
        _pack(state, packed, base, skip=())
        cache = out / f"state_{args.tag}_cache.tgz"
        _pack(cache, [runs / "jax_cache"], base, skip=())
        if cache.stat().st_size >= MAX_RETURNED:
            cache.unlink()
    _pack(out / f"pm_{args.tag}.tgz", packed, base)
    for f in sorted(out.iterdir()):
        print(f"{f.name} {f.stat().st_size:,} bytes", flush=True)
    return 0


def main(argv=None) -> int:
    return run_grid(build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
