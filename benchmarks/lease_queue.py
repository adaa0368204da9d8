"""One queue of commands for a whole device lease, run by a process that outlives the call
which starts it: later calls only wait and pack what has finished.

A device call runs at most 10 minutes, and whatever it leaves running is killed when it
returns, except a process detached from the call's process group (``setsid``), which runs
until the machine goes back. A run cut at each call's end pays its start again in the next
call (the demos and the compile: about 150 s of each HalfCheetahVel call,
docs/reports/data/gpu/README.md), so a lease spent as one queue wastes none of it::

    # first call: start the queue (one step per line of the file), then wait and pack
    python benchmarks/lease_queue.py start QUEUE.sh --dir runs/lease
    python benchmarks/lease_queue.py pack --dir runs/lease --wait 540 --out $OUT runs/val
    # each later call, within the machine's idle time of the one before
    python benchmarks/lease_queue.py pack --dir runs/lease --wait 540 --out $OUT runs/val
    # a call that finds less device time left than the lease: end it sooner, then pack
    python benchmarks/lease_queue.py cut --dir runs/lease --in 90

Each non-blank line of QUEUE.sh not starting with ``#`` is one step, run by ``bash -c`` in
the repository root after the one before it ends, whatever its exit status; side-by-side work
goes on one line (``a & b & wait``). ``--dir`` keeps each step's log and exit status and a
``DONE`` file after the last. ``pack`` returns when the queue is done or ``--wait`` seconds
have passed, whichever comes first. It then packs the result files under the given paths
(json, csv, md, logs, figures; no checkpoints), and every file named among them whatever it
is (a grid's ``state_*.tgz``), into ``--out`` as tar parts that a call can bring back, and
prints where each step stands.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._gpu import LEASE_END, LEASE_FILE, tail  # noqa: E402

# what a pack keeps: the records a report is rebuilt from and the launchers' archives
# (gpu_grid.py's state_*.tgz), not the checkpoints a run resumes from
RESULT_SUFFIXES = (".json", ".jsonl", ".csv", ".md", ".log", ".txt", ".out", ".png", ".tgz")
SKIP_DIRS = ("checkpoints", "jax_cache")
PART_BYTES = 15_000_000  # a call brings back files under 16 MiB; raw bytes bound the packed
MAX_PARTS = 4  # a call brings back 8 files and 64 MiB in all: 4 parts and the status file
POLL_S = 2.0


def steps_of(queue: Path) -> list[str]:
    lines = [x.strip() for x in queue.read_text().splitlines()]
    return [x for x in lines if x and not x.startswith("#")]


def start(queue: Path, folder: Path, lease: float | None = None) -> subprocess.Popen:
    """Starts the queue detached from the caller (``setsid``), so that the end of the caller's
    process group does not end it, and returns at once; ``folder`` must not hold another
    queue's record. With ``lease`` (seconds from now) every step sees the lease's end as
    ``$LEASE_END``, which ``gpu_grid.py``'s deadline never passes."""
    steps = steps_of(queue)
    if not steps:
        raise SystemExit(f"error: {queue} has no step (every line is blank or a # comment)")
    if (folder / "steps.json").exists():
        raise SystemExit(f"error: {folder} already holds a queue; give another --dir")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "steps.json").write_text(json.dumps(steps, indent=1))
    if lease is not None:
        (folder / "lease_end").write_text(f"{time.time() + lease:.0f}\n")
    with open(folder / "queue.log", "w") as log:
        return subprocess.Popen(
            # the steps run in the repository root, so the folder is named from anywhere
            [sys.executable, str(Path(__file__).resolve()), "_run", "--dir", str(folder.resolve())],
            cwd=ROOT, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True,
        )  # fmt: skip


def run_steps(folder: Path) -> None:
    """The queue itself: each step after the one before, its log and exit status recorded."""
    steps = json.loads((folder / "steps.json").read_text())
    env = {**os.environ, LEASE_FILE: str(folder / "lease_end")}  # `cut` may write it later
    if (folder / "lease_end").exists():
        env[LEASE_END] = (folder / "lease_end").read_text().strip()
    for i, step in enumerate(steps):
        (folder / f"{i:02d}.started").write_text(f"{time.time():.0f}\n")
        with open(folder / f"{i:02d}.log", "w") as log:
            rc = subprocess.run(
                ["bash", "-c", step], cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
                check=False,
            ).returncode  # fmt: skip
        (folder / f"{i:02d}.rc").write_text(f"{rc}\n")
    (folder / "DONE").write_text(f"{time.time():.0f}\n")


def cut(folder: Path, seconds: float) -> float:
    """Moves the lease's end to ``seconds`` from now, never later than it was: the running
    ``gpu_grid.py`` step stops its runs and packs by then, and the later steps, with under
    4 min left, run nothing. Returns the end (epoch seconds)."""
    end = time.time() + seconds
    mark = folder / "lease_end"
    if mark.exists():
        end = min(end, float(mark.read_text()))
    tmp = mark.with_name(mark.name + ".tmp")
    tmp.write_text(f"{end:.0f}\n")
    tmp.replace(mark)  # whole at once: a step reading it never sees half a number
    return end


def status(folder: Path) -> list[dict]:
    """Each step: its command, and ``queued``, ``running`` or its exit status."""
    steps = json.loads((folder / "steps.json").read_text())
    out = []
    for i, step in enumerate(steps):
        rc, started = folder / f"{i:02d}.rc", folder / f"{i:02d}.started"
        state = (
            f"exit {rc.read_text().strip()}"
            if rc.exists()
            else ("running" if started.exists() else "queued")
        )
        out.append({"step": i, "command": step, "state": state})
    return out


def wait(folder: Path, seconds: float) -> bool:
    """Until the queue is done or ``seconds`` pass; whether it is done."""
    end = time.monotonic() + seconds
    while not (folder / "DONE").exists() and time.monotonic() < end:
        time.sleep(POLL_S)
    return (folder / "DONE").exists()


def result_files(paths: list[Path]) -> list[Path]:
    """The result files under each folder of ``paths``, and each file named there whatever it
    holds (a grid's state archive, say)."""
    files = []
    for path in paths:
        if path.is_file():
            files.append(path)
            continue
        for f in sorted(p for p in path.rglob("*") if p.is_file()):
            if f.suffix in RESULT_SUFFIXES and not set(SKIP_DIRS) & set(f.parts):
                files.append(f)
    # a compile cache only saves time: last, so that no state is left out for want of a part
    return sorted(files, key=lambda f: f.name.endswith("_cache.tgz"))


def pack(paths: list[Path], out: Path, part_bytes: int = PART_BYTES) -> tuple[list, list]:
    """The result files under ``paths`` as tar parts of at most ``part_bytes`` raw bytes each
    in ``out`` (``pack_00.tgz``, ...): ``(parts, left_out)``, where a file bigger than a part
    or beyond the last part is left out and named."""
    out.mkdir(parents=True, exist_ok=True)
    groups: list[list[Path]] = [[]]
    size, left_out = 0, []
    for f in result_files(paths):
        n = f.stat().st_size
        if n > part_bytes:
            left_out.append(f"{f} ({n:,} bytes)")
            continue
        if size + n > part_bytes:
            if len(groups) == MAX_PARTS:
                left_out.append(f"{f} (no part left)")
                continue
            groups.append([])
            size = 0
        groups[-1].append(f)
        size += n
    parts = []
    for i, group in enumerate(g for g in groups if g):
        part = out / f"pack_{i:02d}.tgz"
        with tarfile.open(part, "w:gz") as tar:
            for f in group:
                tar.add(f, arcname=_arcname(f))
        parts.append(part)
    return parts, left_out


def _arcname(f: Path) -> str:
    try:
        return str(f.resolve().relative_to(ROOT))
    except ValueError:  # outside the repository: keep its absolute path, without the root
        return str(f.resolve()).lstrip("/")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="verb", required=True)
    s = sub.add_parser("start", help="start the queue in the background, return at once")
    s.add_argument("queue", type=Path, help="one step per line")
    s.add_argument("--dir", type=Path, default=Path("runs/lease"))
    s.add_argument(
        "--lease", type=float, default=None, metavar="S",
        help="the lease's seconds from now: no gpu_grid.py step runs past them",
    )  # fmt: skip
    k = sub.add_parser("pack", help="wait for the queue, then pack what it finished")
    k.add_argument("paths", nargs="*", type=Path, help="folders or files whose results to pack")
    k.add_argument("--dir", type=Path, default=Path("runs/lease"))
    k.add_argument("--wait", type=float, default=0.0, help="seconds to wait at most")
    k.add_argument("--out", type=Path, required=True)
    c = sub.add_parser("cut", help="end the lease sooner: S seconds from now")
    c.add_argument("--dir", type=Path, default=Path("runs/lease"))
    c.add_argument("--in", dest="seconds", type=float, required=True, metavar="S")
    r = sub.add_parser("_run")
    r.add_argument("--dir", type=Path, required=True)
    args = p.parse_args(argv)
    if args.verb == "start":
        if not args.queue.is_file():
            p.error(f"queue file {args.queue} does not exist")
        if args.lease is not None and args.lease <= 0:
            p.error(f"--lease must be more than 0 seconds, not {args.lease}")
        start(args.queue, args.dir, args.lease)
        print(f"queue of {len(steps_of(args.queue))} steps started; records in {args.dir}")
        return 0
    if args.verb == "_run":
        run_steps(args.dir)
        return 0
    if not (args.dir / "steps.json").exists():
        p.error(f"--dir {args.dir} holds no queue (start one first)")
    if args.verb == "cut":
        if args.seconds < 0:
            p.error(f"--in must be 0 or more seconds, not {args.seconds}")
        end = cut(args.dir, args.seconds)
        print(f"the lease now ends in {end - time.time():.0f} s")
        return 0
    if args.wait < 0:
        p.error(f"--wait must be 0 or more seconds, not {args.wait}")
    done = wait(args.dir, args.wait)
    parts, left_out = pack([args.dir, *args.paths], args.out)
    steps = status(args.dir)
    (args.out / "status.json").write_text(json.dumps({"done": done, "steps": steps}, indent=1))
    print(f"queue {'done' if done else 'still running'}")
    for st in steps:
        print(f"[{st['step']:02d}] {st['state']}: {st['command'][:150]}")
        if st["state"] != "queued":
            print(tail(args.dir / f"{st['step']:02d}.log", n=2))
    for part in parts:
        print(f"{part.name} {part.stat().st_size:,} bytes")
    for item in left_out:
        print(f"left out: {item}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
