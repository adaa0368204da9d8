"""What the benchmark scripts share: median timing after a compile call, machine records."""

from __future__ import annotations

import json
import os
import platform
import statistics
import time


def timed(fn, *args, repeats: int = 3, warmup: bool = True):
    """``(median wall seconds, last output)`` of ``repeats`` calls after one compile call
    (``warmup=False``: the caller made it)."""
    import jax

    if warmup:
        jax.block_until_ready(fn(*args))
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def machine() -> dict:
    import jax

    return {
        "cpu_count": os.cpu_count(),
        "platform": platform.platform(),
        "jax": jax.__version__,
        "device": jax.devices()[0].device_kind,
    }


def append_record(path: str, rec: dict) -> None:
    """Appends ``rec`` with the machine and the date as one JSON line to ``path``."""
    full = {**rec, "machine": machine(), "date": time.strftime("%Y-%m-%d")}
    with open(path, "a") as f:
        f.write(json.dumps(full) + "\n")
