"""MJX's Cholesky on the CPU backend, lowered to XLA's own op instead of LAPACK's kernel.

MJX factors the mass matrix and the Newton solver's Hessian with ``cho_factor``. On the CPU,
jaxlib lowers that to its LAPACK ``potrf`` FFI kernel, which splits a batch over XLA's
intra-op thread pool (``ParallelBatchMap``) while it already runs on a thread of that pool,
and waits for the parts. When every thread of the pool waits so (two on a 2-core machine),
none is left to run the parts: the program stops, idle, for good. A vmapped MJX rollout of
1,000 HalfCheetah episodes did so on every try; XLA's own Cholesky (expanded into loops by
the compiler) has no such wait (docs/design.md, "MJX on the CPU"). GPUs are untouched.
"""

from __future__ import annotations

import functools

from jax.interpreters import mlir
from jax.lax import linalg


@functools.cache
def use_xla_cholesky_on_cpu() -> bool:
    """Registers XLA's Cholesky as the CPU lowering of ``cholesky_p`` for every program
    compiled from now on, in this process; False where this jax lacks the rule it reuses."""
    try:
        from jax._src.lax.linalg import _cholesky_lowering as rule  # jax's platform-free rule
    except ImportError:
        return False
    mlir.register_lowering(linalg.cholesky_p, rule, platform="cpu")
    return True
