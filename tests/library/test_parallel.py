"""8 simulated CPU devices: the run axis really is sharded, and results equal one device's.

XLA's host device count is fixed when jax starts, so these run in subprocesses with
``XLA_FLAGS=--xla_force_host_platform_device_count=8``.
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
ENV8 = {
    **os.environ,
    "XLA_FLAGS": f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=8",
    "METAIRL_NO_BAR": "1",
}


def _python(code: str) -> str:
    r = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=ROOT,
        env=ENV8,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_run_axis_is_sharded_over_8_devices():
    out = _python(
        """
        import jax, jax.numpy as jnp
        from jax.sharding import PartitionSpec as P
        from metairl_jax.envs import make
        from metairl_jax.expert import ExpertConfig, make_expert
        from metairl_jax.parallel import make_mesh, sharded
        from metairl_jax.ppo import PPOConfig

        assert jax.device_count() == 8
        mesh = make_mesh(8)
        env = make("point_mass")
        cfg = ExpertConfig(ppo=PPOConfig(n_envs=4, num_minibatches=2, update_epochs=1))
        init, chunk, _ = make_expert(cfg, env)
        keys = jax.random.split(jax.random.PRNGKey(0), 16)
        tasks = env.sample_tasks(jax.random.PRNGKey(1), 16)
        states = jax.vmap(init)(keys)
        run = sharded(
            jax.vmap(lambda s, t, k: chunk(s, t, k, 2)), 3, mesh, to_host=False
        )
        new, metrics = run(states, tasks, keys)
        for leaf in jax.tree.leaves((new, metrics)):
            assert leaf.sharding.spec == P("batch"), leaf.sharding
            assert len(leaf.sharding.device_set) == 8
            shards = leaf.addressable_shards
            assert len({s.device for s in shards}) == 8
            assert all(s.data.shape[0] == 2 for s in shards)  # 16 runs / 8 devices
        # Each device's slice is what a single-device vmap over those runs gives.
        ref = jax.jit(jax.vmap(lambda s, t, k: chunk(s, t, k, 2)))(states, tasks, keys)
        for a, b in zip(jax.tree.leaves((new, metrics)), jax.tree.leaves(ref)):
            assert jnp.allclose(jnp.asarray(a), b, rtol=1e-5, atol=1e-6)
        print("ok", len(jax.tree.leaves(new)))
        """
    )
    assert out.startswith("ok")


# slow (two CLI runs, ~100 s on 2 cores): the sharding test above keeps the 8-device path in CI
# (test budgets: docs/testing.md)
@pytest.mark.slow
def test_8_devices_give_the_same_results_as_1(tmp_path, tiny_cli_args):
    rows = {}
    for n in (1, 8):
        out = tmp_path / f"d{n}"
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "experiments.run",
                "--algo",
                "policy_meta_airl",
                *tiny_cli_args,
                "--seeds",
                "3",  # 3 seeds × 2 test tasks × 2 k = 12 runs: padded to 16 on 8 devices
                "--devices",
                str(n),
                "--out",
                str(out),
            ],
            cwd=ROOT,
            env=ENV8,
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stderr
        assert f"{n} cpu device(s)" in (out / "run.log").read_text()
        rows[n] = json.loads((out / "results.json").read_text())["rows"]
    assert len(rows[1]) == len(rows[8]) == 3 * 2 * 2
    for a, b in zip(rows[1], rows[8], strict=True):
        assert (a["seed"], a["test_task"], a["k"]) == (b["seed"], b["test_task"], b["k"])
        # Meta-training (whose outputs the zero-shot loss measures) agrees to float rounding;
        # 8 devices run other XLA kernel shapes (2 runs each instead of 12), and the rounding
        # differences then grow through the many AIRL steps of adaptation to a few per cent
        # (seen: at most 3.4 %), as any change of kernel would.
        np.testing.assert_allclose(a["zero_shot_loss"], b["zero_shot_loss"], rtol=1e-5)
        np.testing.assert_allclose(a["loss"], b["loss"], rtol=0.1)


@pytest.mark.slow  # ~50 s: docs/testing.md
def test_single_task_airl_for_r_hat_is_the_same_on_8_devices():
    """``protocol.fit_contexts`` (``meta.context.source=airl``) per seed on the shared training
    set, 2 seeds padded to 8 devices, equals the single-device run (the adaptation's layout,
    one run per key, is sharded as the adaptation's other calls are)."""
    out = _python(
        """
        import dataclasses, sys, jax, numpy as np
        sys.path.insert(0, "tests")
        from conftest import train_and_test_task
        from metairl_jax import protocol
        from metairl_jax.protocol import preset
        from metairl_jax import algorithms
        from metairl_jax.parallel import make_mesh

        cfg = preset("quick", "point_mass")
        context = algorithms.ContextOptions(source="airl", airl_timesteps=4_000)
        meta = dataclasses.replace(cfg.meta, context=context, eval_every=2)
        cfg = dataclasses.replace(cfg, meta=meta)
        env, tasks, demos, _, _ = train_and_test_task("point_mass", 3, 2)
        seeds = jax.random.split(jax.random.PRNGKey(3), 2)
        keys = jax.vmap(lambda k: algorithms.context_keys(k, 3))(seeds)
        args = (cfg, env, keys, tasks, demos, 2)
        one = protocol.fit_contexts(*args, per_seed=True)
        many = protocol.fit_contexts(*args, mesh=make_mesh(8), per_seed=True)
        for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(many), strict=True):
            assert a.shape[:2] == (2, 3)
            assert np.allclose(a, b, rtol=1e-4, atol=1e-5)
        assert not np.allclose(jax.tree.leaves(one)[0][0], jax.tree.leaves(one)[0][1])
        print("ok")
        """
    )
    assert out.startswith("ok")
