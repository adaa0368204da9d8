"""What the entry points set up before the science runs: quiet library logging, one XLA
CPU device per core, and a persistent compilation cache."""

from __future__ import annotations

import logging
import os
import warnings
from pathlib import Path

import jax


def use_all_cpu_cores() -> None:
    """One XLA host device per core, so that every batched stage shards its runs over them
    on the CPU (metairl_jax/parallel.py). An explicit XLA_FLAGS count wins; after jax's
    backends started (a script that already ran jax) the count they started with stays."""
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    try:
        jax.config.update("jax_num_cpu_devices", os.cpu_count() or 1)
    except RuntimeError:
        pass


CACHE_ENV = "METAIRL_COMPILE_CACHE"  # a folder, or "0" for no persistent cache


def default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "metairl_jax" / "xla"


def _creatable(path: Path) -> bool:
    """Whether ``path`` is, or can become, a writable folder (jax creates it at the first
    compile; nothing is written before, so ``--print-config`` touches no disk)."""
    while not path.exists():
        if path.parent == path:
            return False
        path = path.parent
    return path.is_dir() and os.access(path, os.W_OK)


def use_compile_cache() -> Path | None:
    """jax's persistent compilation cache, so a rerun of a command loads its programs instead
    of compiling them again (on the CPU they are ~40 s of the quick main command:
    docs/reports/benchmarks.md#the-readmes-main-command). Where: ``$METAIRL_COMPILE_CACHE``, else
    jax's own ``JAX_COMPILATION_CACHE_DIR``, else ``~/.cache/metairl_jax/xla``; "0" turns it
    off. Returns the folder, or None when off or not writable (the run goes on without it)."""
    setting = os.environ.get(CACHE_ENV, "")
    if setting == "0":
        return None
    if not setting and jax.config.jax_compilation_cache_dir:
        return Path(jax.config.jax_compilation_cache_dir)  # the user's own jax setting wins
    path = Path(setting) if setting else default_cache_dir()
    if not _creatable(path):
        return None
    # no size limit (jax's default): jax evicts only with the filelock package installed
    jax.config.update("jax_compilation_cache_dir", str(path))
    return path


def quiet() -> None:
    """Silences the libraries' import-time chatter (see shared/STACK.md)."""
    warnings.filterwarnings("ignore", message=".*warp.*")
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    warnings.filterwarnings("ignore", category=UserWarning, module="brax")
    logging.getLogger("absl").setLevel(logging.ERROR)
    logging.getLogger("jax._src.xla_bridge").setLevel(logging.ERROR)
