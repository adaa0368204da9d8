"""Spreading a vmapped batch axis (seeds, tasks, k-shot runs) over devices.

Every batched stage is ``vmap`` over one leading axis of independent runs, so scaling out is
sharding that axis: ``shard_map`` over a 1-D mesh hands each device a contiguous slice and
runs the same vmapped program on it with no communication. The axis is padded to a multiple
of the device count by repeating its first element; padded results are dropped.

On the CPU, ``XLA_FLAGS=--xla_force_host_platform_device_count=N`` makes N host devices, and
their programs run on separate threads: on a 2-core machine 2 devices run ~2× faster than one
(``benchmarks/throughput.py``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

AXIS = "batch"


def make_mesh(n_devices: int | None = None, devices: Sequence | None = None) -> Mesh:
    """A 1-D mesh over the first ``n_devices`` of this process's devices (all if None).

    Local devices only: with several hosts each process runs its own block of seeds.
    """
    devices = list(devices if devices is not None else jax.local_devices())
    if n_devices is not None:
        if not 1 <= n_devices <= len(devices):
            raise ValueError(f"--devices {n_devices}: this machine has {len(devices)} devices")
        devices = devices[:n_devices]
    return Mesh(devices, (AXIS,))


def _pad(x: jax.Array, pad: int) -> jax.Array:
    if pad == 0:
        return x
    return jnp.concatenate([x, jnp.repeat(x[:1], pad, axis=0)], axis=0)


def sharded(
    fn: Callable, n_batched: int, mesh: Mesh | None = None, static_argnums=(), to_host=True
):
    """Jits ``fn(*batched, *shared)`` — already vmapped over the leading axis of its first
    ``n_batched`` arguments — with that axis sharded over ``mesh``; the rest replicated.

    Outputs must all carry the batch axis first; they come back unpadded, as host (numpy)
    arrays — or with ``to_host=False`` as the sharded device arrays, still padded to a
    multiple of the device count.
    """
    mesh = mesh or make_mesh()
    n_dev = mesh.size
    cache: dict = {}

    def build(n_shared: int, statics: tuple):
        def inner(*args):
            full = list(args)
            for i, v in statics:
                full.insert(i, v)
            return fn(*full)

        specs = (P(AXIS),) * n_batched + (P(),) * n_shared
        return jax.jit(
            jax.shard_map(inner, mesh=mesh, in_specs=specs, out_specs=P(AXIS), check_vma=False)
        )

    def call(*args):
        statics = tuple((i, args[i]) for i in static_argnums)
        dyn = [a for i, a in enumerate(args) if i not in static_argnums]
        batched, shared = dyn[:n_batched], dyn[n_batched:]
        size = jax.tree.leaves(batched)[0].shape[0]
        pad = (-size) % n_dev
        batched = [jax.tree.map(lambda x: _pad(x, pad), b) for b in batched]
        key = (len(shared), statics)
        if key not in cache:
            cache[key] = build(len(shared), statics)
        out = cache[key](*batched, *shared)
        if not to_host:
            return out
        # Gather to the host before dropping the padding: slicing a sharded array would be
        # one more cross-device program (on CPU "devices" such collectives can stall when
        # the cores are busy). The outputs of every stage are small (params, metrics).
        return jax.tree.map(lambda x: np.asarray(x)[:size], out)

    return call


def batch_sharding(mesh: Mesh) -> NamedSharding:
    return NamedSharding(mesh, P(AXIS))


def map_runs(fn: Callable, n_batched: int, group: int | None = None) -> Callable:
    """``fn`` over the leading axis of its first ``n_batched`` arguments, the rest shared: one
    ``vmap``, or with ``group``, ``lax.map`` over groups of that many runs (each group
    vmapped), so that only one group's temporaries are alive at a time."""

    def mapped(*args):
        batched, shared = args[:n_batched], args[n_batched:]
        one = lambda b: fn(*b, *shared)  # noqa: E731
        size = jax.tree.leaves(batched)[0].shape[0]
        if group is None or group >= size:
            return jax.vmap(one)(batched)
        return jax.lax.map(one, batched, batch_size=group)

    return mapped


def halving_on_oom(
    build: Callable, group: int | None, per_device: int, log: Callable | None = None
) -> Callable:
    """``call(i, *args)``: the ``i``-th function of ``build(group)`` (a tuple of functions that
    vmap their runs in groups of ``group``). When the device runs out of memory, the group is
    halved, the functions rebuilt and the call repeated, ``log`` saying so: ``run_group`` fits
    the group by XLA's estimate for this process alone, which other processes on the card
    or fragmentation can undercut (docs/design.md, "Adaptation in groups"). A repeat is the
    same call, since the arguments are not donated. A group of one that does not fit raises."""
    state = {"group": group, "fns": build(group)}

    def call(i: int, *args):
        while True:
            try:
                # async dispatch raises a real out-of-memory error only when the result is
                # waited for (an H100 did: docs/design.md, "Adaptation in groups")
                return jax.block_until_ready(state["fns"][i](*args))
            except jax.errors.JaxRuntimeError as e:
                size = state["group"] or per_device
                if "RESOURCE_EXHAUSTED" not in str(e) or size <= 1:
                    raise
                state["group"] = size // 2
                state["fns"] = build(state["group"])
                if log is not None:
                    log(
                        f"out of device memory with {size} runs at a time: "
                        f"retrying with groups of {state['group']}"
                    )

    return call


def device_memory(mesh: Mesh) -> int | None:
    """Bytes one device of ``mesh`` may use: the accelerator's limit, or on the CPU (whose
    devices share the host's memory) the host's memory over the device count."""
    stats = mesh.devices.flat[0].memory_stats() or {}
    if stats.get("bytes_limit"):
        return int(stats["bytes_limit"])
    try:
        host = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):  # no sysconf: no estimate
        return None
    return host // mesh.size


def xla_bytes(mem) -> int:
    """A compiled program's memory by XLA's estimate (``memory_analysis()``): its arguments,
    outputs and temporaries."""
    return mem.argument_size_in_bytes + mem.output_size_in_bytes + mem.temp_size_in_bytes


# Resident memory per run of a vmapped group over XLA's estimate for one unbatched run, on
# the CPU, with margin over what was measured (docs/design.md, "Adaptation in groups").
CPU_MEMORY_SCALE = 4.0


def run_group(
    fn: Callable, one_run: Sequence, n_runs: int, mesh: Mesh, fraction: float = 0.4
) -> tuple[int | None, int]:
    """How many runs of ``fn`` (``one_run``: one run's arguments) one device should vmap at a
    time so that ``n_runs`` runs sharded over ``mesh`` stay within ``fraction`` of its memory:
    ``(None, bytes)`` when all fit at once, else ``(group, bytes)``, with bytes the memory
    counted for one run: XLA's estimate for one unbatched run, times ``CPU_MEMORY_SCALE`` on
    the CPU, where a vmapped group really takes several times its estimate (docs/design.md)."""
    budget = device_memory(mesh)
    if budget is None:  # nothing to fit: no compile for the estimate
        return None, 0
    mem = jax.jit(fn).lower(*one_run).compile().memory_analysis()
    if mem is None:
        return None, 0
    per_run = xla_bytes(mem)
    if mesh.devices.flat[0].platform == "cpu":
        per_run = int(per_run * CPU_MEMORY_SCALE)
    group = int(fraction * budget // max(per_run, 1))
    return (None if group >= -(-n_runs // mesh.size) else max(1, group)), per_run
