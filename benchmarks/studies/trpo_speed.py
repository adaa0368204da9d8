"""Wall time of one paper-preset meta-iteration (10 AIRL iterations on the TRPO generator,
5 seeds vmapped) per variant of the TRPO implementation: Fisher-vector products by
Gauss-Newton or by the KL's Hessian, and the GRU's BPTT scan unrolled 1…N steps. The
variants compute the same numbers (tests/algorithms/test_trpo.py); only their speed differs.

    python benchmarks/studies/trpo_speed.py --algo meta_rnn \
        --variants gauss_newton:1 gauss_newton:10 hessian:1
    python benchmarks/studies/trpo_speed.py --algo airl --variants gauss_newton:1 hessian:1

Prints one line per variant: median seconds per meta-iteration (3 repeats after a compile
call), env steps/s, and the ratio to the first variant; with ``--out`` appends JSON lines.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import jax  # noqa: E402

from benchmarks._common import append_record, machine, timed  # noqa: E402
from metairl_jax import algorithms  # noqa: E402
from metairl_jax.demos import optimal_demos  # noqa: E402
from metairl_jax.envs import make  # noqa: E402
from metairl_jax.protocol import preset  # noqa: E402
from metairl_jax.trpo import FVP_KINDS  # noqa: E402


def variant_config(meta, fvp: str, unroll: int):
    airl = dataclasses.replace(
        meta.airl, bptt_unroll=unroll, trpo=dataclasses.replace(meta.airl.trpo, fvp=fvp)
    )
    return dataclasses.replace(meta, airl=airl)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="point_mass")
    p.add_argument("--algo", default="meta_rnn", choices=("meta_rnn", "airl", "policy_meta_airl"))
    p.add_argument(
        "--variants",
        nargs="+",
        default=["gauss_newton:1", "hessian:1"],
        help="FVP:UNROLL pairs, FVP one of " + ", ".join(FVP_KINDS),
    )
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--tasks", type=int, default=4, help="training tasks (demos per task: 10)")
    p.add_argument("--out", help="append one JSON line per variant")
    args = p.parse_args(argv)
    variants = []
    for v in args.variants:
        fvp, _, unroll = v.partition(":")
        if fvp not in FVP_KINDS or not unroll.isdigit() or int(unroll) < 1:
            p.error(f"bad variant {v!r}: FVP:UNROLL, FVP one of {', '.join(FVP_KINDS)}")
        variants.append((fvp, int(unroll)))
    cfg = preset("paper", args.env)
    env = make(args.env)
    spec = algorithms.get(args.algo)
    tasks = env.sample_tasks(jax.random.PRNGKey(0), args.tasks)
    demos = jax.vmap(lambda t, k: optimal_demos(env, t, k, 10))(
        tasks, jax.random.split(jax.random.PRNGKey(1), args.tasks)
    )
    seed_keys = jax.random.split(jax.random.PRNGKey(2), args.seeds)
    print(f"{machine()}; {args.algo} on {args.env}, paper preset, {args.seeds} seeds vmapped")
    base = None
    for fvp, unroll in variants:
        meta = variant_config(cfg.meta, fvp, unroll)
        acfg = algorithms.airl_config_for(spec, meta)
        steps = args.seeds * meta.inner_iterations * acfg.steps_per_iteration(env)
        ms = jax.vmap(lambda k, m=meta: algorithms.init_meta_state(spec, m, env, k, args.tasks))(
            seed_keys
        )
        chunk = algorithms.make_meta_chunk(spec, meta, env, 1)
        fn = jax.jit(jax.vmap(chunk, in_axes=(0, 0, None, None)))
        t0 = time.perf_counter()
        jax.block_until_ready(fn(ms, seed_keys, tasks, demos))
        compile_s = time.perf_counter() - t0
        sec, _ = timed(fn, ms, seed_keys, tasks, demos, warmup=False)
        base = base or sec
        rec = {
            "algo": args.algo,
            "env": args.env,
            "fvp": fvp,
            "unroll": unroll,
            "seeds": args.seeds,
            "s_per_meta_iteration": round(sec, 4),
            "first_call_s": round(compile_s, 2),
            "env_steps_per_s": round(steps / sec),
            "speedup": round(base / sec, 2),
        }
        print(
            f"fvp={fvp:12s} unroll={unroll:3d}: {sec:8.3f} s/meta-iter "
            f"(first call {compile_s:6.1f} s), {steps / sec:12,.0f} env steps/s, "
            f"×{base / sec:.2f}",
            flush=True,
        )
        if args.out:
            append_record(args.out, rec)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
