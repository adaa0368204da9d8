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
