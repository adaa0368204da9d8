"""metairl-jax: meta inverse reinforcement learning, vmapped over tasks and seeds.

    import metairl_jax as mj

    env = mj.make_env("point_mass")
    spec = mj.get_algorithm("policy_meta_airl")
    meta_state, _ = mj.meta_train(spec, mj.MetaConfig(), env, tasks, demos, key)
    _, res = mj.make_adapt(spec, mj.MetaConfig(), env)(meta_state, task, task_demos, 1, key)

The names below load on first use (so ``import metairl_jax`` stays light for tools that need
one submodule); each is also importable from the submodule named beside it.
"""

from __future__ import annotations

import importlib
import os

__version__ = "0.1.0"

# An uninstalled checkout (only PYTHONPATH=the repo root, as on a device machine): its envs/
# and experiments/ folders are this package's envs and experiments, as the wheel installs them.
_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if not os.path.isdir(os.path.join(__path__[0], "envs")) and os.path.isfile(
    os.path.join(_ROOT, "envs", "__init__.py")
):
    __path__.append(_ROOT)

_API = {
    # environments (metairl_jax.envs: the checkout's envs/): task families, analytic optima
    "make_env": ("metairl_jax.envs", "make"),
    "env_names": ("metairl_jax.envs", "names"),
    # configs: frozen dataclasses
    "PPOConfig": ("metairl_jax.ppo", "PPOConfig"),
    "TRPOConfig": ("metairl_jax.trpo", "TRPOConfig"),
    "AIRLConfig": ("metairl_jax.airl", "AIRLConfig"),
    "ExpertConfig": ("metairl_jax.expert", "ExpertConfig"),
    "MetaConfig": ("metairl_jax.algorithms", "MetaConfig"),
    # the protocol (metairl_jax.protocol): presets, experts, seeds × tasks × k grids
    "ExperimentConfig": ("metairl_jax.protocol", "ExperimentConfig"),
    "preset": ("metairl_jax.protocol", "preset"),
    "run_grid": ("metairl_jax.protocol", "run_grid"),
    # the algorithms: specs, meta-training, k-shot adaptation
    "ALGORITHMS": ("metairl_jax.algorithms", "ALGORITHMS"),
    "get_algorithm": ("metairl_jax.algorithms", "get"),
    "AlgorithmSpec": ("metairl_jax.algorithms", "AlgorithmSpec"),
    "meta_train": ("metairl_jax.algorithms", "meta_train"),
    "make_adapt": ("metairl_jax.algorithms", "make_adapt"),
    "make_adapter": ("metairl_jax.algorithms", "make_adapter"),
    "make_expert": ("metairl_jax.expert", "make_expert"),
    # demos and their files
    "Demos": ("metairl_jax.types", "Demos"),
    "optimal_demos": ("metairl_jax.demos", "optimal_demos"),
    "collect_demos": ("metairl_jax.demos", "collect_demos"),
    "save_demos": ("metairl_jax.demos", "save_demos"),
    "load_demos": ("metairl_jax.demos", "load_demos"),
    # interop: episode dicts, imitation trajectories, Minari datasets, gymnasium envs
    "demos_to_episodes": ("metairl_jax.interop", "demos_to_episodes"),
    "episodes_to_demos": ("metairl_jax.interop", "episodes_to_demos"),
    "to_imitation": ("metairl_jax.interop", "to_imitation"),
    "from_imitation": ("metairl_jax.interop", "from_imitation"),
    "to_minari": ("metairl_jax.interop", "to_minari"),
    "from_minari": ("metairl_jax.interop", "from_minari"),
    "GymnasiumEnv": ("metairl_jax.envs.gym_adapter", "GymnasiumEnv"),
    # any Brax PipelineEnv on MJX, with what a task changes, as a task family
    "BraxTaskFamily": ("metairl_jax.envs.brax_adapter", "BraxTaskFamily"),
    # evaluation
    "policy_loss": ("metairl_jax.evaluate", "policy_loss"),
    "normalized_score": ("metairl_jax.evaluate", "normalized_score"),
}

# names whose module needs an optional extra: (the module it imports, what pip installs)
_EXTRAS = {"GymnasiumEnv": ("gymnasium", "'metairl-jax[gym]'")}

# submodules reachable as attributes (``mj.protocol.adapt_all``) without an import of their own
_SUBMODULES = ("algorithms", "protocol")


__all__ = ["__version__", *_API, *_SUBMODULES]


def __getattr__(name: str):
    if name in _SUBMODULES:
        return importlib.import_module(f"metairl_jax.{name}")
    if name not in _API:
        raise AttributeError(f"module 'metairl_jax' has no attribute {name!r}")
    module, attr = _API[name]
    if name in _EXTRAS:  # one line naming the extra, not a traceback from inside the module
        from metairl_jax.checks import optional_module

        optional_module(_EXTRAS[name][0], f"mj.{name}", _EXTRAS[name][1])
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value  # the next lookup skips this function
    return value


def __dir__():
    return sorted(__all__)
