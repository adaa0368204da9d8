"""What the device-call launchers share (benchmarks/gpu_grid.py, benchmarks/gpu_compare.py): a
deadline, child processes cut at it, the carried wheels, the machine record."""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

SITE = Path("/tmp/site")  # where the carried wheels install for the runs
KILL_AFTER_S = (
    20  # SIGKILL this long after SIGINT, if a child is still compiling (it cannot stop mid-compile)
)


LEASE_END = "LEASE_END"  # set by benchmarks/lease_queue.py for its steps: the lease's end
# and the file it comes from, read again at each look: `lease_queue.py cut` moves it earlier
# when a later call finds less device time left than the lease was started with
LEASE_FILE = "LEASE_FILE"


class Deadline:
    """``seconds`` from now, but never past the lease's end (epoch seconds) where a lease queue
    set one, ``$LEASE_END`` or, read at each look, the file ``$LEASE_FILE``: a step that
    starts late in the lease stops with the lease, and one running stops when it is cut."""

    def __init__(self, seconds: float):
        lease = os.environ.get(LEASE_END)
        if lease:
            seconds = min(seconds, float(lease) - time.time())
        self.end = time.monotonic() + seconds
        self._file = os.environ.get(LEASE_FILE)

    def left(self) -> float:
        left = self.end - time.monotonic()
        if self._file:
            try:
                left = min(left, float(Path(self._file).read_text()) - time.time())
            except (OSError, ValueError):  # no cut yet, or no number in it
                pass
        return left


def start(cmd: list[str], log: Path, env: dict) -> subprocess.Popen:
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as f:
        return subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, env=env)


def wait_all(procs: list[subprocess.Popen], deadline: Deadline, margin: float) -> None:
    """Waits for ``procs``; once ``deadline`` is ``margin`` seconds off (it may be moved
    earlier meanwhile), SIGINT to the rest, SIGKILL later."""
    while any(p.poll() is None for p in procs) and deadline.left() > margin:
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


def install_wheels(dirs: list[str], imports: str, env: dict, log: Path, site: Path = SITE) -> None:
    """Puts the wheels of ``dirs`` on the runs' PYTHONPATH unless ``imports`` already work.
    Under a lock, and first trying what ``site`` holds: two grids started side by side each
    installed into it and broke the other's install."""
    if not dirs:
        return
    probe = [sys.executable, "-c", f"import {imports}"]
    if subprocess.run(probe, capture_output=True, env=env, check=False).returncode == 0:
        return
    path = os.pathsep.join(p for p in (str(site), env.get("PYTHONPATH")) if p)
    with_site = {**env, "PYTHONPATH": path}
    site.parent.mkdir(parents=True, exist_ok=True)
    with open(site.with_name(site.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        done = (
            site.is_dir()
            and subprocess.run(probe, capture_output=True, env=with_site, check=False).returncode
            == 0
        )
        if not done:
            wheels = [str(w) for d in dirs for w in sorted(Path(d).glob("*.whl"))]
            if not wheels:
                raise SystemExit(
                    f"error: no wheels in {' '.join(dirs)} and `import {imports}` fails"
                )
            cmd = [sys.executable, "-m", "pip", "install", "-q", "--no-index", "--no-deps"]
            cmd += ["--no-compile", "--no-cache-dir", "--upgrade", "--target", str(site), *wheels]
            with open(log, "w") as f:
                if subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, check=False).returncode:
                    raise SystemExit(f"error: installing the wheels failed: {log}")
    env["PYTHONPATH"] = path


def machine_card(env: dict) -> str:
    """The card, the core count and the versions, for card.txt."""
    query = ["nvidia-smi", "--query-gpu=name,memory.total,driver_version", "--format=csv,noheader"]
    try:
        card = subprocess.run(query, capture_output=True, text=True, check=False).stdout
    except FileNotFoundError:
        card = "no nvidia-smi: a CPU machine\n"
    probe = "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__)"
    versions = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=False
    )
    return f"{card}cores {os.cpu_count()}\n{versions.stdout or versions.stderr[-300:]}"


def tail(log: Path, n: int = 3) -> str:
    """The last ``n`` lines of a run's log without library warnings (for the call's output)."""
    if not log.is_file():
        return "(no log)"
    lines = log.read_text(errors="replace").replace("\r", "\n").splitlines()
    lines = [x for x in lines if x.strip() and "warning" not in x.lower()]
    return "\n".join(lines[-n:])
