"""The torch reference's gymnasium PointMass equals ours step for step; the comparison runs.

The gymnasium ports run with the test extra; what needs the ``bench`` extra (imitation, torch,
stable-baselines3, gymnasium's MuJoCo envs) is skipped without it. The end-to-end comparison is
slow-marked (out of CI).
"""

import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from metairl_jax.envs import make
from metairl_jax.envs.point_mass import PointMassTask

pytest.importorskip("gymnasium")

from benchmarks.torch_reference.envs import PointMassGym  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["point_mass", "point_mass_friction"])
def test_gym_port_matches_jax_env(name):
    env = make(name)
    tasks = env.sample_tasks(jax.random.PRNGKey(3), 3)
    rng = np.random.default_rng(0)
    step = jax.jit(env.step)
    for i in range(3):
        task = jax.tree.map(lambda x, i=i: x[i], tasks)
        gym_env = PointMassGym(np.asarray(task.goal_velocity), float(task.friction))
        s = env.reset(jax.random.PRNGKey(i), task)
        gym_env.reset(seed=i)
        gym_env.set_state(np.asarray(s.obs))
        for _ in range(env.episode_length):
            # actions inside and outside the bound ±10, so clipping is compared too
            a = rng.normal(0.0, 6.0, size=2).astype(np.float32)
            s = step(s, jnp.asarray(a), task)
            obs, r, term, trunc, _ = gym_env.step(a)
            np.testing.assert_allclose(obs, np.asarray(s.obs), rtol=1e-5, atol=1e-5)
            np.testing.assert_allclose(r, float(s.reward), rtol=1e-5, atol=1e-5)
            assert term == bool(s.terminated) and trunc == bool(s.truncated)
        assert trunc


def test_gym_reset_distribution_matches():
    env = PointMassGym((0.5, 0.0))
    starts = np.stack([env.reset(seed=s)[0] for s in range(200)])
    assert np.all(np.abs(starts) <= 0.1) and starts.std() > 0.04  # U[−0.1, 0.1]² like ours


def test_demo_export_round_trip():
    pytest.importorskip("imitation")
    from benchmarks.torch_reference.export import demos_to_trajectories
    from metairl_jax.demos import optimal_demos

    env = make("point_mass")
    task = PointMassTask(jnp.array([0.6, -0.3]), jnp.array(1.0))
    demos = optimal_demos(env, task, jax.random.PRNGKey(0), 3)
    trajs = demos_to_trajectories(demos)
    assert len(trajs) == 3
    for i, tr in enumerate(trajs):
        # PointMass episodes end by the time limit: not terminal (imitation's AIRL then keeps
        # the shaping potential of the last state, as ours does)
        assert tr.obs.shape == (101, 2) and tr.acts.shape == (100, 2) and not tr.terminal
        np.testing.assert_array_equal(tr.obs[:-1], np.asarray(demos.obs[i]))
        np.testing.assert_array_equal(tr.obs[1:], np.asarray(demos.next_obs[i]))
    with pytest.raises(ValueError, match="one task"):
        demos_to_trajectories(jax.tree.map(lambda x: x[None], demos))


@pytest.mark.slow
def test_tiny_comparison_end_to_end(tmp_path):
    pytest.importorskip("imitation")
    out = tmp_path / "compare.jsonl"
    r = subprocess.run(
        [
            sys.executable,
            "benchmarks/compare.py",
            "--timesteps",
            "20000",
            "--torch-seeds",
            "1",
            "--jax-seeds",
            "2",
            "--repeats",
            "1",
            "--scaling-iterations",
            "1",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert "| AIRL env steps/s (one run) |" in r.stdout
    assert "rollout ceiling" in r.stdout
    import json

    rec = json.loads(out.read_text().splitlines()[-1])
    assert rec["ratio_steps_s"] > 1 and len(rec["torch"]["runs"]) == 1


def test_compare_picks_a_task_of_a_saved_demo_set(tmp_path):
    """compare.py's MuJoCo path reads one task, its demos and its score bounds from a demo set
    (here a PointMass one: the reader is env-agnostic); bad sets give a DemoFileError."""
    from benchmarks.compare import demo_set_task
    from metairl_jax.demos import DemoFileError, optimal_demos, save_demos, task_dict

    env = make("point_mass")
    tasks = env.sample_tasks(jax.random.PRNGKey(0), 3)
    demos = jax.vmap(lambda t, k: optimal_demos(env, t, k, 2))(
        tasks, jax.random.split(jax.random.PRNGKey(1), 3)
    )
    meta = {"env": "point_mass", "n_train": 2, "tasks": task_dict(tasks)}
    save_demos(tmp_path / "bare", demos, meta)
    with pytest.raises(DemoFileError, match="zero_action_loss"):
        demo_set_task(env, tmp_path / "bare", None)
    meta.update(zero_action_loss=[10.0, 20.0, 30.0], reference_loss=[1.0, 2.0, 3.0])
    save_demos(tmp_path / "d", demos, meta)
    task, d, zero, expert = demo_set_task(env, tmp_path / "d", None)  # first test task: 2
    np.testing.assert_array_equal(task.goal_velocity, tasks.goal_velocity[2])
    np.testing.assert_array_equal(d.obs, demos.obs[2])
    assert (zero, expert) == (30.0, 3.0)
    assert demo_set_task(env, tmp_path / "d", 0)[2:] == (10.0, 1.0)
    with pytest.raises(DemoFileError, match="outside"):
        demo_set_task(env, tmp_path / "d", 3)


def test_half_cheetah_gym_twin_reward_and_observation():
    pytest.importorskip("imageio")  # gymnasium[mujoco], in the bench extra
    from benchmarks.torch_reference.envs import HalfCheetahVelGym

    env = HalfCheetahVelGym(1.2)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (make("half_cheetah_vel").observation_size,)
    a = np.linspace(-1.0, 1.0, 6)
    _, r, term, trunc, info = env.step(a)
    assert r == pytest.approx(-abs(info["x_velocity"] - 1.2) - 0.05 * float(np.sum(a * a)))
    assert not term and not trunc
    for _ in range(149):
        *_, term, trunc, _ = env.step(np.zeros(6))
    assert trunc and not term  # 150-step episodes, no early termination
