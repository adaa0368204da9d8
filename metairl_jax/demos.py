"""Expert demonstrations: roll out trained experts, save/load as ``.npz`` + JSON, validated.

File format (version 2), two files side by side:
  * ``NAME.npz`` — arrays ``obs [n_tasks, K, T, obs]``, ``action [n_tasks, K, T, act]``,
    ``next_obs [n_tasks, K, T, obs]``, ``terminated [n_tasks, K, T]``, ``reward [n_tasks, K,
    T]`` and ``truncated [n_tasks, K, T]`` (float32 / bool), loaded with ``allow_pickle=False``
    (object arrays are refused, never unpickled). Version 1 files (without ``reward`` and
    ``truncated``) still load: their rewards are NaN (``meta["has_rewards"]`` is false) and
    ``truncated`` is derived (the last step of a row that did not terminate);
  * ``NAME.json`` — ``format_version``, ``env``, ``observation_size``, ``action_size``,
    ``episode_length``, ``n_tasks``, ``n_demos``, ``seed``, ``tasks`` (task parameters as
    lists), ``expert_loss``, ``optimal_loss``, ``zero_action_loss`` (lists, one per task).
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from metairl_jax import inputs
from metairl_jax.fileio import atomic_write
from metairl_jax.policy import PolicyVars
from metairl_jax.rollout import rollout
from metairl_jax.types import Demos

FORMAT_VERSION = 2
READS = (1, 2)  # format versions load_demos accepts
_ARRAYS = ("obs", "action", "next_obs", "terminated")  # every version
_OPTIONAL = ("reward", "truncated")  # version 2


class DemoFileError(ValueError):
    """A demonstration file that cannot be used; the message names the problem."""


def optimal_demos(env, task, key: jax.Array, n_demos: int) -> Demos:
    """``n_demos`` episodes of an env's analytic optimum (``env.optimal_action(task)``, e.g.
    PointMass): ``Demos`` with leaves ``[n_demos, T, ...]``, no PPO needed."""
    inputs.count("n_demos", n_demos)
    inputs.tasks("task", task, env, batched=False)
    a_star = env.optimal_action(task)

    def episode(k):
        def step(s, _):
            s2 = env.step(s, a_star, task)
            return s2, Demos(s.obs, a_star, s2.obs, s2.terminated, s2.reward, s2.truncated)

        _, out = jax.lax.scan(step, env.reset(k, task), None, length=env.episode_length)
        return out

    return jax.vmap(episode)(jax.random.split(key, n_demos))


def collect_demos(policy, pvars: PolicyVars, env, task, key, n_demos: int, *, deterministic=True):
    """``n_demos`` expert episodes of one task: ``Demos`` with leaves ``[n_demos, T, ...]``."""
    inputs.count("n_demos", n_demos)
    inputs.tasks("task", task, env, batched=False)
    traj = rollout(
        policy, pvars, env, task, key, n_demos, n_episodes=1, deterministic=deterministic
    )
    sw = lambda x: jnp.swapaxes(x, 0, 1)  # noqa: E731
    fields = (traj.obs, traj.action, traj.next_obs, traj.terminated, traj.reward, traj.truncated)
    return Demos(*map(sw, fields))


def derived_truncation(terminated: np.ndarray) -> np.ndarray:
    """``truncated`` for rows of fixed-length episodes that lack it: the last step of a row
    that did not terminate there (the time limit)."""
    out = np.zeros(terminated.shape, bool)
    out[..., -1] = ~np.asarray(terminated, bool)[..., -1]
    return out


def _tolist(x) -> Any:
    return np.asarray(x).tolist()


def arrays_digest(arrays: dict[str, np.ndarray]) -> str:
    """sha256 of the arrays' names, dtypes, shapes and bytes: the JSON then says whether a
    demo set rolled out again is the same one (its .npz may stay behind where the .json goes)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_demos(path: str | os.PathLike, demos: Demos, meta: dict) -> tuple[Path, Path]:
    """Writes ``path.npz`` and ``path.json`` atomically (leaves ``[n_tasks, K, T, ...]``)."""
    base = Path(path).with_suffix("")
    arrays = {k: np.asarray(getattr(demos, k)) for k in _ARRAYS + _OPTIONAL}
    arrays["terminated"] = arrays["terminated"].astype(bool)
    if demos.reward is None:  # a source without rewards: stored as NaN, said in the metadata
        arrays["reward"] = np.full(arrays["terminated"].shape, np.nan, np.float32)
    if demos.truncated is None:
        arrays["truncated"] = derived_truncation(arrays["terminated"])
    arrays["truncated"] = arrays["truncated"].astype(bool)
    n_tasks, k, t = arrays["obs"].shape[:3]
    meta = {
        "format_version": FORMAT_VERSION,
        "n_tasks": n_tasks,
        "n_demos": k,
        "episode_length": t,
        "observation_size": arrays["obs"].shape[-1],
        "action_size": arrays["action"].shape[-1],
        "has_rewards": bool(np.all(np.isfinite(arrays["reward"]))),
        **{key: _tolist(v) if hasattr(v, "shape") else v for key, v in meta.items()},
        "sha256": arrays_digest(arrays),
    }
    npz, js = base.with_suffix(".npz"), base.with_suffix(".json")
    atomic_write(npz, lambda f: np.savez(f, **arrays))
    atomic_write(js, lambda f: f.write(json.dumps(meta, indent=1).encode()))
    return npz, js


def load_demos(path: str | os.PathLike, env=None) -> tuple[Demos, dict]:
    """Loads and validates a demo file pair; raises ``DemoFileError`` naming the problem.

    Checks: both files exist; JSON parses with every metadata key; format version; env name,
    sizes and episode length match ``env`` (if given); every array present, numeric (no
    object arrays: nothing is unpickled), of the shape the metadata states, and finite.
    """
    base = Path(path).with_suffix("")
    npz, js = base.with_suffix(".npz"), base.with_suffix(".json")
    for p in (npz, js):
        if not p.is_file():
            raise DemoFileError(f"demo file {p} not found (a demo set is NAME.npz + NAME.json)")
    meta = _read_meta(js, npz, env)
    stored = _ARRAYS + (_OPTIONAL if meta["format_version"] >= 2 else ())
    arrays = _read_arrays(npz, stored)
    _check_arrays(npz, arrays, stored, meta)
    n, k, t = meta["n_tasks"], meta["n_demos"], meta["episode_length"]
    if "reward" not in arrays:  # version 1
        arrays["reward"] = np.full((n, k, t), np.nan, np.float32)
        arrays["truncated"] = derived_truncation(arrays["terminated"])
        meta = {**meta, "has_rewards": False}
    demos = Demos(
        jnp.asarray(arrays["obs"], jnp.float32),
        jnp.asarray(arrays["action"], jnp.float32),
        jnp.asarray(arrays["next_obs"], jnp.float32),
        jnp.asarray(arrays["terminated"]),
        jnp.asarray(arrays["reward"], jnp.float32),
        jnp.asarray(arrays["truncated"]),
    )
    return demos, meta


_META_KEYS = (
    "format_version",
    "env",
    "n_tasks",
    "n_demos",
    "episode_length",
    "observation_size",
    "action_size",
)


def _read_meta(js: Path, npz: Path, env) -> dict:
    """The metadata of a demo file pair, checked for its keys, version and ``env``."""
    try:
        meta = json.loads(js.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DemoFileError(f"demo metadata {js} is not valid JSON: {e}") from None
    if not isinstance(meta, dict):
        raise DemoFileError(f"demo metadata {js} must be a JSON object")
    missing = [k for k in _META_KEYS if k not in meta]
    if missing:
        raise DemoFileError(f"demo metadata {js} lacks keys: {', '.join(missing)}")
    if meta["format_version"] not in READS:
        raise DemoFileError(
            f"demo file {npz} has format version {meta['format_version']}, "
            f"this version reads {', '.join(map(str, READS))}"
        )
    if env is not None:
        if meta["env"] != env.name:
            raise DemoFileError(f"demo file {npz} is for env {meta['env']!r}, not {env.name!r}")
        for key, want in (
            ("observation_size", env.observation_size),
            ("action_size", env.action_size),
            ("episode_length", env.episode_length),
        ):
            if meta[key] != want:
                raise DemoFileError(f"demo file {npz}: {key} is {meta[key]}, env has {want}")
    return meta


def _read_arrays(npz: Path, stored) -> dict:
    """The ``stored`` arrays of ``npz``, never unpickled."""
    if not zipfile.is_zipfile(npz):
        raise DemoFileError(f"demo file {npz} is not a readable .npz archive")
    try:
        with np.load(npz, allow_pickle=False) as data:
            arrays = {}
            for k in stored:
                if k not in data.files:
                    raise DemoFileError(f"demo file {npz} lacks array {k!r}")
                arrays[k] = data[k]
    except DemoFileError:
        raise
    except ValueError as e:  # object arrays would need pickle: refused
        raise DemoFileError(f"demo file {npz} holds a non-numeric (pickled) array: {e}") from None
    except (OSError, zipfile.BadZipFile, EOFError) as e:
        raise DemoFileError(f"demo file {npz} is not a readable .npz archive: {e}") from None
    return arrays


def _check_arrays(npz: Path, arrays: dict, stored, meta: dict) -> None:
    """Every array of the shape the metadata states, of its dtype, and finite."""
    n, k, t = meta["n_tasks"], meta["n_demos"], meta["episode_length"]
    shapes = {
        "obs": (n, k, t, meta["observation_size"]),
        "action": (n, k, t, meta["action_size"]),
        "next_obs": (n, k, t, meta["observation_size"]),
        "terminated": (n, k, t),
        "reward": (n, k, t),
        "truncated": (n, k, t),
    }
    for name in stored:
        a, shape = arrays[name], shapes[name]
        if a.shape != shape:
            raise DemoFileError(f"demo file {npz}: {name} has shape {a.shape}, expected {shape}")
        if name in ("terminated", "truncated"):
            if a.dtype != bool:
                raise DemoFileError(f"demo file {npz}: {name} must be bool, not {a.dtype}")
            continue
        if not np.issubdtype(a.dtype, np.floating):
            raise DemoFileError(f"demo file {npz}: {name} must be floating point, not {a.dtype}")
        if name == "reward" and not meta.get("has_rewards", True):
            continue  # NaN by design: a source without rewards
        if not np.all(np.isfinite(a)):
            raise DemoFileError(f"demo file {npz}: {name} has NaN or inf values")


def tasks_from_meta(env, meta: dict):
    """Rebuilds the task pytree stored in demo metadata (``tasks``: field → list)."""
    template = env.sample_tasks(jax.random.PRNGKey(0), 1)
    stored = meta.get("tasks")
    if not isinstance(stored, dict):
        raise DemoFileError("demo metadata lacks the 'tasks' parameters")
    fields = {}
    for name in template.__dataclass_fields__:
        if name not in stored:
            raise DemoFileError(f"demo metadata 'tasks' lacks field {name!r}")
        arr = np.asarray(stored[name], np.float32)
        want = (meta["n_tasks"], *getattr(template, name).shape[1:])
        if arr.shape != want:
            raise DemoFileError(
                f"demo metadata task field {name!r} has shape {arr.shape}, expected {want}"
            )
        fields[name] = jnp.asarray(arr)
    return type(template)(**fields)


def task_dict(task) -> dict:
    return {k: _tolist(getattr(task, k)) for k in task.__dataclass_fields__}
