"""What the entry points set up before the science runs: quiet library logging."""

from __future__ import annotations

import logging
import warnings


def quiet() -> None:
    """Silences the libraries' import-time chatter (see shared/STACK.md)."""
    warnings.filterwarnings("ignore", message=".*warp.*")
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    warnings.filterwarnings("ignore", category=UserWarning, module="brax")
    logging.getLogger("absl").setLevel(logging.ERROR)
    logging.getLogger("jax._src.xla_bridge").setLevel(logging.ERROR)
