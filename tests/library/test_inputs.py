"""The public functions check what they are given before anything compiles
(metairl_jax/inputs.py): one ConfigError (a ValueError; InputTypeError also a TypeError) that
names the argument and what was expected."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import metairl_jax as mj
from metairl_jax.algorithms import MetaAIRLOptions, MetaRNNOptions, MetaRNNRewardOptions
from metairl_jax.checks import ConfigError, MissingDependency
from metairl_jax.inputs import InputTypeError


@pytest.fixture(scope="module")
def pm():
    env = mj.make_env("point_mass")
    tasks = env.sample_tasks(jax.random.PRNGKey(0), 3)
    keys = jax.random.split(jax.random.PRNGKey(1), 3)
    demos = jax.vmap(lambda t, k: mj.optimal_demos(env, t, k, 2))(tasks, keys)
    meta = dataclasses.replace(
        mj.preset("quick", "point_mass").meta, meta_iterations=1, adapt_timesteps=20_000
    )
    return env, tasks, demos, meta


def _one(x):
    return jax.tree.map(lambda a: a[0], x)


def _meta_train(pm, **change):
    env, tasks, demos, meta = pm
    args = {"spec": mj.get_algorithm("airl"), "cfg": meta, "env": env, "tasks": tasks}
    args |= {"demos": demos, "key": jax.random.PRNGKey(0)} | change
    return mj.meta_train(**args)


def _adapt(pm, *, meta=None, task=None, demos=None, k=1, ms=None):
    env, tasks, all_demos, cfg = pm
    adapt = mj.make_adapt(mj.get_algorithm("airl"), meta or cfg, env)
    task = _one(tasks) if task is None else task
    demos = _one(all_demos) if demos is None else demos
    return adapt(ms, task, demos, k, jax.random.PRNGKey(0))


def _bad_obs(d, width=5):
    return d._replace(obs=jnp.zeros((*d.obs.shape[:-1], width)))


# (what is wrong, the call, the exception, the start of its message)
CASES = {
    "meta_train: fewer demo sets than tasks": (
        lambda pm: _meta_train(pm, demos=jax.tree.map(lambda a: a[:2], pm[2])),
        ConfigError,
        "tasks: 3 tasks, but demos has 2",
    ),
    "meta_train: observation width": (
        lambda pm: _meta_train(pm, demos=_bad_obs(pm[2])),
        ConfigError,
        "demos.obs: expected [n_tasks, K, T, ...] with T = 100 steps and 2 observation",
    ),
    "meta_train: episode length": (
        lambda pm: _meta_train(pm, demos=jax.tree.map(lambda a: a[:, :, :50], pm[2])),
        ConfigError,
        "demos.obs: expected [n_tasks, K, T, ...] with T = 100 steps",
    ),
    "meta_train: action width": (
        lambda pm: _meta_train(pm, demos=pm[2]._replace(action=pm[2].action[..., :1])),
        ConfigError,
        "demos.action: expected shape (3, 2, 100, 2), got (3, 2, 100, 1)",
    ),
    "meta_train: integer observations": (
        lambda pm: _meta_train(pm, demos=pm[2]._replace(obs=pm[2].obs.astype(jnp.int32))),
        ConfigError,
        "demos.obs: expected floating-point values, got int32",
    ),
    "meta_train: a NaN": (
        lambda pm: _meta_train(pm, demos=pm[2]._replace(obs=pm[2].obs.at[1, 0, 3, 0].set(jnp.nan))),
        ConfigError,
        "demos.obs: not finite at index (1, 0, 3, 0)",
    ),
    "meta_train: demos not a Demos": (
        lambda pm: _meta_train(pm, demos={"obs": pm[2].obs}),
        InputTypeError,
        "demos: expected a Demos (metairl_jax.Demos), got dict",
    ),
    "meta_train: tasks not the env's pytree": (
        lambda pm: _meta_train(pm, tasks=[1, 2, 3]),
        InputTypeError,
        "tasks: expected point_mass's task pytree",
    ),
    "meta_train: one task where several go": (
        lambda pm: _meta_train(pm, tasks=_one(pm[1])),
        ConfigError,
        "tasks: expected [n_tasks, ...]: several tasks",
    ),
    "meta_train: a config field out of range": (
        lambda pm: _meta_train(pm, cfg=dataclasses.replace(pm[3], meta_iterations=0)),
        ConfigError,
        "meta.meta_iterations must be a positive integer, got 0",
    ),
    "meta_train: Meta-AIRL's own reward step out of range": (
        lambda pm: _meta_train(
            pm,
            cfg=dataclasses.replace(pm[3], meta_airl=MetaAIRLOptions(reward_step=1.5)),
        ),
        ConfigError,
        "meta.meta_airl.reward_step=1.5 must be None or in (0, 1]",
    ),
    "meta_train: Meta-RNN's own reward step out of range": (
        lambda pm: _meta_train(
            pm, cfg=dataclasses.replace(pm[3], meta_rnn=MetaRNNOptions(reward_step=0.0))
        ),
        ConfigError,
        "meta.meta_rnn.reward_step=0.0 must be None or in (0, 1]",
    ),
    "meta_train: Meta-RNN-reward's own reward step out of range": (
        lambda pm: _meta_train(
            pm,
            cfg=dataclasses.replace(pm[3], meta_rnn_reward=MetaRNNRewardOptions(reward_step=2.0)),
        ),
        ConfigError,
        "meta.meta_rnn_reward.reward_step=2.0 must be None or in (0, 1]",
    ),
    "meta_train: not a MetaConfig": (
        lambda pm: _meta_train(pm, cfg=mj.preset("quick", "point_mass")),
        InputTypeError,
        "cfg: expected a MetaConfig, got ExperimentConfig",
    ),
    "meta_train: not an algorithm spec": (
        lambda pm: _meta_train(pm, spec="airl"),
        InputTypeError,
        "spec: expected an AlgorithmSpec",
    ),
    "adapt: k above the demos given": (
        lambda pm: _adapt(pm, k=3),
        ConfigError,
        "n_demos=3: expected 1 to 2 (the demos given)",
    ),
    "adapt: k = 0": (lambda pm: _adapt(pm, k=0), ConfigError, "n_demos=0: expected 1 to 2"),
    "adapt: k not an integer": (
        lambda pm: _adapt(pm, k=1.5),
        ConfigError,
        "n_demos: expected an integer number of demos",
    ),
    "adapt: every task where one goes": (
        lambda pm: _adapt(pm, task=pm[1]),
        ConfigError,
        "task: expected one task, no task axis",
    ),
    "adapt: one task's demos stacked over tasks": (
        lambda pm: _adapt(pm, demos=pm[2]),
        ConfigError,
        "demos.obs: expected [K, T, ...]",
    ),
    "optimal_demos: no demos": (
        lambda pm: mj.optimal_demos(pm[0], _one(pm[1]), jax.random.PRNGKey(0), 0),
        ConfigError,
        "n_demos: expected an integer >= 1, got 0",
    ),
    "optimal_demos: every task where one goes": (
        lambda pm: mj.optimal_demos(pm[0], pm[1], jax.random.PRNGKey(0), 2),
        ConfigError,
        "task: expected one task",
    ),
    "policy_loss: no episodes": (
        lambda pm: mj.policy_loss(None, None, pm[0], _one(pm[1]), None, n_episodes=0),
        ConfigError,
        "n_episodes: expected an integer >= 1, got 0",
    ),
    "make_env: an unknown env": (
        lambda pm: mj.make_env("pointmass"),
        ValueError,
        "unknown env 'pointmass'; valid envs: point_mass",
    ),
    "make_env: an unknown field": (
        lambda pm: mj.make_env("point_mass", horizon=3),
        ValueError,
        "point_mass has no field 'horizon'; its fields: name",
    ),
    "get_algorithm: an unknown name": (
        lambda pm: mj.get_algorithm("maml"),
        ValueError,
        "unknown algorithm 'maml'; valid: airl",
    ),
    "preset: an unknown preset": (
        lambda pm: mj.preset("fast", "point_mass"),
        ConfigError,
        "unknown preset 'fast'",
    ),
    "GymnasiumEnv: an index out of range": (
        lambda pm: pytest.importorskip("gymnasium") and mj.GymnasiumEnv(task_index=-1),
        ValueError,
        "task_index: expected an integer >= 0, got -1",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_raises_one_error_naming_the_argument(pm, case):
    call, kind, start = CASES[case]
    with pytest.raises(kind) as info:
        call(pm)
    assert str(info.value).startswith(start), str(info.value)
    assert "\n" not in str(info.value)


def test_the_checks_run_under_jit_and_vmap_on_shapes(pm):
    """Under a transform the shapes are still checked (the values are not concrete)."""
    env, tasks, demos, meta = pm
    adapt = mj.make_adapt(mj.get_algorithm("airl"), meta, env)
    with pytest.raises(ConfigError, match="demos.obs: expected"):
        jax.jit(adapt, static_argnums=3)(None, _one(tasks), _bad_obs(_one(demos)), 1, None)
    with pytest.raises(ConfigError, match="n_demos: expected"):
        jax.eval_shape(lambda t: mj.optimal_demos(env, t, jax.random.PRNGKey(0), 0), _one(tasks))


def test_good_input_passes_the_checks_and_runs(pm):
    env, tasks, demos, meta = pm
    ms, _ = _meta_train(pm)
    _, res = _adapt(pm, k=2, ms=ms)
    assert np.isfinite(float(res["loss"]))


def test_an_attribute_needing_a_missing_extra_names_it(monkeypatch):
    """``mj.GymnasiumEnv`` without gymnasium: one MissingDependency naming the extra."""
    import builtins
    import sys

    monkeypatch.delitem(mj.__dict__, "GymnasiumEnv", raising=False)
    for mod in [m for m in sys.modules if m == "gymnasium" or m.startswith("gymnasium.")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.delitem(sys.modules, "metairl_jax.envs.gym_adapter", raising=False)
    real = builtins.__import__

    def no_gym(name, *args, **kwargs):
        if name == "gymnasium" or name.startswith("gymnasium."):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_gym)
    with pytest.raises(MissingDependency, match=r"mj.GymnasiumEnv needs gymnasium.*\[gym\]"):
        mj.GymnasiumEnv  # noqa: B018
