"""Table 1's reoptimised losses task by task, against each test task's goal velocity: what do
fresh PPO policies on a learned velocity reward do, read from the losses alone?

    python benchmarks/studies/reopt_by_task.py RUN_DIR [RUN_DIR ...]

On a velocity env (HalfCheetahVel, AntVel) the loss per step is |v − v_g| + c‖a‖², so a
policy that settles at a velocity v independent of the task loses about v_g − v a step where
v ≤ 0 (the slope over v_g is +1) and v − v_g where it overshoots every goal (slope −1); the
expert and the zero action bound it (the zero action loses ≈ v_g a step). For each algorithm
this prints, per test task (means over seeds and the reoptimised k), the goal velocity (the
tasks are sampled again from the run's config), the zero action's, the fine-tuned and the
reoptimised loss per step, and then the least-squares line of the reoptimised loss per step
over v_g (the intercept is −v where the slope is near +1).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from metairl_jax.protocol.config import from_dict  # noqa: E402
from metairl_jax.protocol.data import build_env, sample_all_tasks, take  # noqa: E402


def goal_velocities(run: Path) -> tuple[np.ndarray, str, int]:
    """The run's adaptation tasks' goal velocities, sampled as the run sampled them, its env's
    name and episode length."""
    cfg = from_dict(json.loads((run / "config.json").read_text())["config"])
    env = build_env(cfg)
    tasks = sample_all_tasks(cfg, env)
    tasks = take(tasks, slice(cfg.eval_start, cfg.eval_start + cfg.n_eval_tasks))
    if not hasattr(tasks, "goal_velocity"):
        sys.exit(f"error: {run}: {cfg.env} has no goal velocity (a velocity env is needed)")
    return np.asarray(tasks.goal_velocity), cfg.env, int(env.episode_length)


def table(run: Path) -> list[str]:
    res = json.loads((run / "results.json").read_text())
    v_g, env, T = goal_velocities(run)
    lines = [f"{run} ({env}, {T}-step episodes): loss per step"]
    for algo in res["algos"]:
        rows = [r for r in res["rows"] if r["algo"] == algo and r["reopt_loss"] is not None]
        if not rows:
            continue
        lines += [f"  {algo}", "    task   v_g  zero  fine-tuned  reoptimised (± over seeds, k)"]
        per_task = []
        for t, v in enumerate(v_g):
            rs = [r for r in rows if r["test_task"] == t]
            reopt = np.array([r["reopt_loss"] for r in rs]) / T
            per_task.append(reopt.mean())
            lines.append(
                f"    {t:4d} {v:5.2f} {rs[0]['zero_action_loss'] / T:5.2f} "
                f"{np.mean([r['loss'] for r in rs]) / T:11.2f} "
                f"{reopt.mean():12.2f} ± {reopt.std():.2f}"
            )
        slope, intercept = np.polyfit(v_g, per_task, 1)
        lines.append(f"    reoptimised per step ≈ {intercept:.2f} + {slope:.2f} · v_g")
    return lines


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="run folders with results.json")
    for run in p.parse_args(argv).runs:
        if not (run / "results.json").exists():
            sys.exit(f"error: {run} has no results.json")
        print("\n".join(table(run)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
