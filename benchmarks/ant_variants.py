"""AntVel against inverse_rl's CustomAnt: what each remaining difference costs in MJX speed.

    python benchmarks/ant_variants.py [--envs 64]

For the stored AntVel (Euler, the four feet touching the floor) and inverse_rl's choices (RK4,
every geom touching the floor, both), random actions for one episode in ``--envs`` parallel
copies: env steps/s (median of 3 after a compile call), MJX's contact slots, and the achieved
forward velocity's max and 99.9th percentile (``mjx_solver.measure``). Ratios are to the
first row, measured in the same run.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

warnings.filterwarnings("ignore")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from mujoco import mjx  # noqa: E402

from benchmarks._common import append_record  # noqa: E402
from benchmarks.mjx_solver import measure  # noqa: E402
from envs import make  # noqa: E402

VARIANTS = {
    "stored (Euler, feet)": {},
    "RK4": {"integrator": "rk4"},
    "all geoms collide": {"all_geoms_collide": True},
    "RK4 + all geoms (inverse_rl)": {"integrator": "rk4", "all_geoms_collide": True},
}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--out", default="benchmarks/results/ant_variants.jsonl")
    args = p.parse_args(argv)
    print("| variant | contact slots | env steps/s | ratio | max abs v | p99.9 abs v |")
    print("|---|---|---|---|---|---|")
    base = None
    for name, kw in VARIANTS.items():
        env = make("ant_vel", **kw)
        slots = int(mjx.make_data(env.mjx_model).contact.dist.shape[0])
        r = measure(env, args.envs)
        base = base or r["steps_s"]
        print(
            f"| {name} | {slots} | {r['steps_s']:,.0f} | {r['steps_s'] / base:.2f} | "
            f"{r['max_abs_v']:.2f} | {r['p999_abs_v']:.2f} |",
            flush=True,
        )
        append_record(args.out, {"variant": name, **kw, "envs": args.envs, "slots": slots, **r})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
