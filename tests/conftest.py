"""Shared fixtures: small envs and demos from the *analytic* optimum (no PPO needed)."""

from __future__ import annotations

import os
import shutil
import tempfile
import warnings

# Before jax is imported (here and in the tests' subprocesses, which inherit the environment):
# one persistent compilation cache for the session. The CLI tests run the same tiny pipelines
# in several processes (resume, SIGKILL, reuse of experts, reproducibility); on the 2-core CPU
# compiling dominates them, and this compiles each program once (docs/testing.md).
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    _CACHE = tempfile.mkdtemp(prefix="metairl-jax-cache-")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _CACHE
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
else:
    _CACHE = None
os.environ.setdefault("METAIRL_NO_BAR", "1")
# The tests compile at LLVM's optimisation level 1, not 2 (their subprocesses too): on the
# 2-core CPU compiling dominates many tests, and this takes a fifth off those while the
# programs run as fast (level 0 ran a PPO-bound test 2.4 times as long; docs/testing.md).
# The numbers move by rounding, so the golden record of a machine names these flags.
# METAIRL_TEST_FULL_OPT=1 tests the code as users compile it.
TEST_XLA_FLAGS = "--xla_backend_optimization_level=1"
if os.environ.get("METAIRL_TEST_FULL_OPT") != "1" and TEST_XLA_FLAGS not in os.environ.get(
    "XLA_FLAGS", ""
):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {TEST_XLA_FLAGS}".strip()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import pytest  # noqa: E402

from experiments.runtime import use_all_cpu_cores  # noqa: E402

use_all_cpu_cores()  # as the CLI does, whichever test touches jax first

warnings.filterwarnings("ignore")


def pytest_sessionfinish(session, exitstatus):
    if _CACHE is not None:
        shutil.rmtree(_CACHE, ignore_errors=True)


from metairl_jax.demos import optimal_demos  # noqa: E402,F401  (re-exported to tests)
from metairl_jax.envs import make  # noqa: E402


@pytest.fixture(scope="session")
def point_mass():
    return make("point_mass")


@pytest.fixture(scope="session")
def friction():
    return make("point_mass_friction")


@pytest.fixture(scope="session")
def pm_tasks(point_mass):
    return point_mass.sample_tasks(jax.random.PRNGKey(0), 4)


def take(tree, i):
    return jax.tree.map(lambda x: x[i], tree)


def stacked_optimal_demos(env, tasks, key, n_demos):
    n = jax.tree.leaves(tasks)[0].shape[0]
    return jax.vmap(lambda t, k: optimal_demos(env, t, k, n_demos))(tasks, jax.random.split(key, n))


def _small_meta():
    from metairl_jax import algorithms
    from metairl_jax.airl import AIRLConfig
    from metairl_jax.ppo import PPOConfig

    return algorithms.MetaConfig(
        airl=AIRLConfig(ppo=PPOConfig(n_envs=8, lr=3e-3, update_epochs=4, num_minibatches=4)),
        meta_iterations=4,
        inner_iterations=3,
        adapt_timesteps=16_000,
        eval_every=5,
        eval_episodes=4,
        recurrent=algorithms.RecurrentOptions(trials=4),
    )


# A meta-training and adaptation that take seconds (tests/algorithms).
SMALL_META = _small_meta()


def train_and_test_task(env_name: str, n_train: int, n_demos: int):
    """``(env, train tasks, their optimal demos, one test task, its demos)``."""
    from metairl_jax.envs import make

    env = make(env_name)
    tasks = env.sample_tasks(jax.random.PRNGKey(0), n_train + 1)
    demos = stacked_optimal_demos(env, tasks, jax.random.PRNGKey(1), n_demos)
    train = slice(0, n_train)
    return env, take(tasks, train), take(demos, train), take(tasks, n_train), take(demos, n_train)


# Flags that make a CLI run take seconds.
TINY_CLI_ARGS = (
    "--seeds",
    "2",
    "--tasks",
    "3",
    "--test-tasks",
    "2",
    "--shots",
    "1,2",
    "--set",
    "expert.iterations=10",
    "--set",
    "meta.meta_iterations=2",
    "--set",
    "meta.inner_iterations=2",
    "--set",
    "meta.adapt_timesteps=4000",
    "--set",
    "meta.eval_every=1",
    "--set",
    "reopt.iterations=2",
    "--set",
    "chunk=1",
    "--set",
    "meta.airl.ppo.n_envs=4",
    "--set",
    "meta.airl.ppo.num_minibatches=2",
    "--set",
    "expert.ppo.n_envs=4",
    "--set",
    "expert.ppo.num_minibatches=2",
    "--set",
    "reopt.ppo.n_envs=4",
    "--set",
    "meta.recurrent.trials=2",
    # the generator's PPO epochs the golden records were written with (tests/experiments/
    # test_golden.py): a preset's tuning is not a structural change, so they stay valid
    "--set",
    "meta.airl.ppo.update_epochs=4",
    "--set",
    "meta.eval_episodes=2",
    "--no-report",
)


@pytest.fixture
def tiny_cli_args():
    """Flags that make a CLI run take seconds."""
    return list(TINY_CLI_ARGS)


@pytest.fixture(scope="session")
def tiny_pma_run(tmp_path_factory):
    """One tiny PolicyMetaAIRL CLI run (with --tensorboard), shared read-only by the tests that
    inspect a finished run folder; copy it before changing anything in it. Under pytest-xdist
    the workers share one (the first builds it under a lock, the others wait and reuse it):
    it is CI's most expensive fixture."""
    import fcntl

    from experiments.run import main

    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the session's folder, above each worker's own
    out = root / "tiny_shared" / "policy_meta_airl"
    with open(root / "tiny_shared.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (out / "results.json").is_file():
            shutil.rmtree(out, ignore_errors=True)
            out.parent.mkdir(exist_ok=True)
            args = ["--algo", "policy_meta_airl", "--out", str(out), *TINY_CLI_ARGS]
            assert main([*args, "--tensorboard"]) == 0
    return out


def jnp_close(a, b, tol=1e-5):
    return bool(jnp.allclose(a, b, atol=tol, rtol=tol))
