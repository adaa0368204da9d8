"""Small checks the config dataclasses' ``check`` methods share; each raises ``ValueError``
with a message that names the field (the CLI turns it into one line and exit 2)."""

from __future__ import annotations


def positive(name: str, v) -> None:
    if not isinstance(v, int) or v <= 0:
        raise ValueError(f"{name} must be a positive integer, got {v!r}")


def choice(name: str, v, options: tuple[str, ...]) -> None:
    if v not in options:
        raise ValueError(f"{name}={v!r}: choose {' or '.join(options)}")


class ConfigError(ValueError):
    """A config value that cannot be used; the message names it and the fix. The CLI prints
    it as one line and exits 2; from Python it is raised before anything compiles."""
