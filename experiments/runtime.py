"""What the entry points set up before the science runs: quiet library logging, and one XLA
CPU device per core."""

from __future__ import annotations

import logging
import os
import warnings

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


def quiet() -> None:
    """Silences the libraries' import-time chatter (see shared/STACK.md)."""
    warnings.filterwarnings("ignore", message=".*warp.*")
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    warnings.filterwarnings("ignore", category=UserWarning, module="brax")
    logging.getLogger("absl").setLevel(logging.ERROR)
    logging.getLogger("jax._src.xla_bridge").setLevel(logging.ERROR)
