"""Checks of what the public functions are given, run before anything compiles.

Each raises one ``ConfigError`` (a ``ValueError``; ``InputTypeError`` is also a
``TypeError``) that names the argument and what was expected, so that a wrong shape, a count
that does not match or a NaN fails at the call with one line rather than deep inside jax, or
not at all. Shapes are checked on tracers too (a call under ``jit`` or ``vmap``); the values
(finite, k in range) only where they are concrete.
"""

from __future__ import annotations

import functools
from typing import Any

import jax
import numpy as np

from metairl_jax.checks import ConfigError

DEMO_FIELDS = ("obs", "action", "next_obs", "terminated")


class InputTypeError(ConfigError, TypeError):
    """An argument of the wrong kind (not a ``Demos``, a task that is not the env's pytree)."""


def _concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _shape(x) -> tuple:
    return tuple(np.shape(x))


@functools.lru_cache(maxsize=64)
def _task_shapes(env) -> Any:
    one = jax.eval_shape(lambda k: env.sample_tasks(k, 1), jax.random.PRNGKey(0))
    return jax.tree.map(lambda s: s.shape[1:], one)


def task_shapes(env) -> Any:
    """The env's task pytree of one task, as shapes (``jax.eval_shape``: nothing runs)."""
    try:
        return _task_shapes(env)
    except TypeError:  # an env that is not hashable
        return _task_shapes.__wrapped__(env)


def tasks(name: str, value, env, *, batched: bool) -> int | None:
    """``value`` is the env's task pytree, with one leading task axis if ``batched``: returns
    that axis' length (None for one task). A wrapper env without ``sample_tasks`` (an
    algorithm's env of s ⊕ m) is not checked."""
    if not hasattr(env, "sample_tasks"):
        return None
    want = task_shapes(env)
    want_def = jax.tree.structure(want, is_leaf=lambda s: isinstance(s, tuple))
    try:
        got_def = jax.tree.structure(value)
        same = got_def == want_def
    except Exception:  # noqa: BLE001 (anything that is not a pytree)
        same = False
    if not same:
        raise InputTypeError(
            f"{name}: expected {env.name}'s task pytree ({env.name}.sample_tasks(key, n)"
            f"{'' if batched else '[i]'}), got {type(value).__name__}"
        )
    leaves = jax.tree.leaves(value)
    wants = jax.tree.leaves(want, is_leaf=lambda s: isinstance(s, tuple))
    n = None
    for leaf, w in zip(leaves, wants, strict=True):
        s = _shape(leaf)
        lead = s[: len(s) - len(w)]
        if s[len(lead) :] != w or len(lead) != int(batched):
            form = "[n_tasks, ...]: several tasks" if batched else "one task, no task axis"
            raise ConfigError(f"{name}: expected {form} (a leaf of shape {w}), got shape {s}")
        if batched:
            if n is not None and lead[0] != n:
                raise ConfigError(f"{name}: its leaves disagree on the number of tasks")
            n = lead[0]
    return n


def demos(name: str, value, env, *, leading: int) -> tuple[int, ...]:
    """``value`` is a ``Demos`` of ``env`` with ``leading`` axes before ``[T, ...]`` (2 for
    ``[n_tasks, K, T]``, 1 for one task's ``[K, T]``): returns those axes' lengths."""
    if not all(hasattr(value, f) for f in DEMO_FIELDS):
        got = type(value).__name__
        raise InputTypeError(f"{name}: expected a Demos (metairl_jax.Demos), got {got}")
    form = {1: "[K, T, ...]", 2: "[n_tasks, K, T, ...]"}.get(leading, f"{leading} axes, T")
    obs = _shape(value.obs)
    T = env.episode_length
    if len(obs) != leading + 2 or obs[-1] != env.observation_size or obs[-2] != T:
        raise ConfigError(
            f"{name}.obs: expected {form} with T = {T} steps and {env.observation_size} "
            f"observation entries ({env.name}), got shape {obs}"
        )
    expect = {
        "next_obs": obs,
        "action": (*obs[:-1], env.action_size),
        "terminated": obs[:-1],
    }
    for field, want in expect.items():
        got = _shape(getattr(value, field))
        if got != want:
            raise ConfigError(f"{name}.{field}: expected shape {want}, got {got}")
    for field in ("obs", "action", "next_obs"):
        x = getattr(value, field)
        if not np.issubdtype(np.dtype(x.dtype), np.floating):
            raise ConfigError(f"{name}.{field}: expected floating-point values, got {x.dtype}")
        if _concrete(x) and not np.isfinite(np.asarray(x)).all():
            bad = np.argwhere(~np.isfinite(np.asarray(x)))[0]
            raise ConfigError(f"{name}.{field}: not finite at index {tuple(int(i) for i in bad)}")
    return obs[:leading]


def same_count(name: str, n: int, other: str, m: int) -> None:
    if n != m:
        raise ConfigError(f"{name}: {n} tasks, but {other} has {m}: one demo set per task")


def shots(name: str, k, available: int) -> None:
    """k demos of the ``available`` ones (checked where k is concrete)."""
    if not _concrete(k):
        return
    if np.ndim(k) != 0 or not np.issubdtype(np.asarray(k).dtype, np.integer):
        raise ConfigError(f"{name}: expected an integer number of demos, got {k!r}")
    if not 1 <= int(k) <= available:
        raise ConfigError(f"{name}={int(k)}: expected 1 to {available} (the demos given)")


def count(name: str, n, *, minimum: int = 1) -> None:
    """A positive Python integer (a number of demos, episodes, tasks)."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < minimum:
        raise ConfigError(f"{name}: expected an integer >= {minimum}, got {n!r}")


__all__ = ["InputTypeError", "count", "demos", "same_count", "shots", "task_shapes", "tasks"]
