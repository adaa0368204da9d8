"""A run folder: its config, its state (new, cut, finished) and a lock while a process writes it.

Every file in it is written atomically (metairl_jax/fileio.py) and every checkpoint by orbax's
rename-when-complete, so a process killed or a disk filled half-way through a write leaves the
last good checkpoint and results readable; a second process on the same folder is refused
with one line instead of interleaving its writes.

``python -m experiments.rundir DIR`` prints the state (for launchers: benchmarks/*.sh).
"""

from __future__ import annotations

import dataclasses
import errno
import fcntl
import json
import os
import shutil
import sys
from pathlib import Path
from typing import Any

from metairl_jax.checks import ConfigError
from metairl_jax.fileio import atomic_write_json

NEW, CUT, FINISHED = "new", "cut", "finished"


@dataclasses.dataclass
class RunDir:
    path: Path
    _lock_fd: int | None = None

    def __post_init__(self):
        self.path = Path(self.path)

    # -- what is in it ---------------------------------------------------------------------
    @property
    def config_path(self) -> Path:
        return self.path / "config.json"

    def stored(self) -> dict:
        """config.json's contents: the config (a dict: ``presets.from_dict`` makes it an
        ExperimentConfig), the algorithms and the data sources."""
        if not self.config_path.is_file():
            raise ConfigError(f"{self.path}: no config.json there (not a run folder)")
        try:
            stored = json.loads(self.config_path.read_text())
            if not isinstance(stored["config"], dict):
                raise TypeError("its config is not a mapping")
            stored["algos"] = tuple(stored["algos"])
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            raise ConfigError(f"{self.path}: config.json is unreadable ({e!r})") from None
        return stored

    def finished_algos(self) -> tuple[str, ...]:
        res = self.path / "results.json"
        if not res.is_file():
            return ()
        try:
            return tuple(json.loads(res.read_text())["algos"])
        except (json.JSONDecodeError, KeyError, TypeError):
            return ()

    @property
    def state(self) -> str:
        """``new``: no config yet; ``finished``: results of every algorithm it runs;
        ``cut``: begun, not finished (``--resume`` continues it)."""
        if not self.config_path.is_file():
            return NEW
        try:
            algos = json.loads(self.config_path.read_text())["algos"]
        except (json.JSONDecodeError, KeyError, TypeError):
            return CUT
        done = self.finished_algos()
        if algos == ["expert"]:
            return FINISHED if (self.path / "experts.json").is_file() and done else CUT
        return FINISHED if done and all(a in done for a in algos) else CUT

    # -- creating and locking --------------------------------------------------------------
    def create(self, overwrite: bool = False) -> RunDir:
        """An empty run folder at ``path``; refuses to replace one unless ``overwrite``, and
        never replaces a folder that is not a run folder."""
        if self.path.exists() and any(self.path.iterdir()):
            if not overwrite:
                raise ConfigError(
                    f"run folder {self.path} already holds files; pass --overwrite to replace "
                    f"it or --resume {self.path} to continue it"
                )
            if not self.config_path.exists():
                raise ConfigError(
                    f"refusing to --overwrite {self.path}: it holds files but no config.json, "
                    "so it is not a run folder; choose another --out"
                )
            probe = RunDir(self.path).lock()  # not while another process writes it
            shutil.rmtree(self.path)
            probe.unlock()
        self.path.mkdir(parents=True, exist_ok=True)
        return self

    def write_config(self, config: dict, algos, **sources: Any) -> None:
        atomic_write_json(self.config_path, {"config": config, "algos": list(algos), **sources})

    def lock(self) -> RunDir:
        """Holds ``.lock`` in the folder until ``unlock`` or the process ends (the OS drops
        an advisory lock of a killed process, so no stale lock is left)."""
        self.path.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            os.close(fd)
            if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise ConfigError(
                    f"run folder {self.path} is in use by another process; wait for it or "
                    "choose another --out"
                ) from None
            raise
        self._lock_fd = fd  # nothing written: a refused or failed process changes no file
        return self

    def unlock(self) -> None:
        if self._lock_fd is not None:
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1 or argv[0].startswith("-"):
        print("usage: python -m experiments.rundir RUN_DIR  (prints new, cut or finished)")
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    print(RunDir(Path(argv[0])).state)
    return 0


if __name__ == "__main__":
    sys.exit(main())
