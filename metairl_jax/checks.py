"""Small checks the config dataclasses' ``check`` methods share; each raises ``ValueError``
with a message that names the field (the CLI turns it into one line and exit 2)."""

from __future__ import annotations

import importlib
from types import ModuleType


def positive(name: str, v) -> None:
    if not isinstance(v, int) or v <= 0:
        raise ValueError(f"{name} must be a positive integer, got {v!r}")


def choice(name: str, v, options: tuple[str, ...]) -> None:
    if v not in options:
        raise ValueError(f"{name}={v!r}: choose {' or '.join(options)}")


def own_step(name: str, v) -> None:
    """An algorithm's own Reptile step: None (the shared ``meta.reward_step``) or in (0, 1]."""
    if v is not None and (isinstance(v, bool) or not 0 < v <= 1):
        raise ValueError(f"{name}={v!r} must be None or in (0, 1]")


class ConfigError(ValueError):
    """A config value that cannot be used; the message names it and the fix. The CLI prints
    it as one line and exits 2; from Python it is raised before anything compiles."""


class MissingDependency(ConfigError, ImportError):
    """An optional module that a requested feature needs is not installed: a ``ConfigError``
    (one line and exit 2 from the CLI) and an ``ImportError`` (what Python callers expect)."""


def optional_module(module: str, feature: str, install: str) -> ModuleType:
    """``module`` imported, else ``MissingDependency`` naming ``feature`` (a flag or a
    function) and the ``pip install`` argument that brings it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingDependency(
            f"{feature} needs {module}, which is not installed: pip install {install}"
        ) from None
