"""Env names → constructors, with one clear error for an unknown name."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from .point_mass import PointMass, PointMassFriction


def _mjx_vel(env: str):
    """``envs.mjx_vel``, which loads mujoco and brax: only for a MuJoCo env, and a broken
    install is one clear error naming the missing module, not a traceback from deep inside."""
    try:  # by name: ``from . import`` would return a loaded module without importing it
        mjx_vel = importlib.import_module(f"{__package__}.mjx_vel")
    except ModuleNotFoundError as e:
        if (e.name or "").split(".")[0] not in ("mujoco", "brax"):
            raise
        raise ModuleNotFoundError(
            f"env {env!r} needs {e.name}, which is not installed: pip install mujoco-mjx brax",
            name=e.name,
        ) from None
    return mjx_vel


def _half_cheetah_vel(**kw: Any):
    return _mjx_vel("half_cheetah_vel").HalfCheetahVel(**kw)


def _ant_vel(**kw: Any):
    return _mjx_vel("ant_vel").AntVel(**kw)


_REGISTRY: dict[str, Callable[..., Any]] = {
    "point_mass": PointMass,
    "point_mass_friction": PointMassFriction,
    "half_cheetah_vel": _half_cheetah_vel,
    "ant_vel": _ant_vel,
}
# a plug-in env's presets: those of this built-in env, its env name replaced
_PRESET_BASE: dict[str, str] = {}
# the names tables and figures show
_LABELS = {
    "point_mass": "PointMass",
    "point_mass_friction": "PointMassFriction",
    "half_cheetah_vel": "HalfCheetahVel",
    "ant_vel": "AntVel",
}


def register(
    name: str,
    make_fn: Callable[..., Any],
    label: str | None = None,
    presets_from: str = "point_mass",
) -> None:
    """Adds a task family: ``make_fn(**kwargs)`` builds it (a plug-in module's import calls
    this; the CLI's ``--import MODULE`` loads one). Its presets are ``presets_from``'s (the
    budgets of a built-in env of like size; ``--set`` changes any of them)."""
    if not name.isidentifier():
        raise ValueError(f"env name {name!r} must be an identifier")
    if name in _REGISTRY:
        raise ValueError(f"env {name!r} is already registered")
    if presets_from not in _REGISTRY or presets_from in _PRESET_BASE:
        raise ValueError(f"presets_from={presets_from!r}: name a built-in env")
    _REGISTRY[name] = make_fn
    _LABELS[name] = label or name
    _PRESET_BASE[name] = presets_from


def presets_from(name: str) -> str:
    """The env whose presets ``name`` runs with (itself for a built-in env)."""
    return _PRESET_BASE.get(name, name)


def names() -> list[str]:
    """Every registered env name."""
    return list(_REGISTRY)


def label(name: str) -> str:
    """The name tables and figures show (the name itself for an env this install lacks)."""
    return _LABELS.get(name, name)


def make(name: str, **kwargs: Any):
    """Builds the env called ``name``; ``kwargs`` override its dataclass fields."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; valid envs: {', '.join(names())}")
    cls = _REGISTRY[name]
    fields = getattr(cls, "__dataclass_fields__", None)
    unknown = sorted(set(kwargs) - set(fields)) if fields is not None else []
    if unknown:
        raise ValueError(
            f"{name} has no field {', '.join(map(repr, unknown))}; its fields: {', '.join(fields)}"
        )
    return cls(**kwargs)
