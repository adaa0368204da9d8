"""The error every entry point turns into one line and exit 2 (no jax import here, so the
light tools, e.g. ``python -m experiments.rundir``, start fast)."""


class ConfigError(ValueError):
    """A config value that cannot be used; the message names it and the fix."""
