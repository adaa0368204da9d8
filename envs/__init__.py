"""Task-parameterised environments (no learning code here)."""

from .base import EnvState, TaskEnv, auto_reset_step
from .registry import label, make, names, presets_from, register

__all__ = [
    "EnvState",
    "TaskEnv",
    "auto_reset_step",
    "label",
    "make",
    "names",
    "presets_from",
    "register",
]
