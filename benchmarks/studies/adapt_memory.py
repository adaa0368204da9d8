"""What the adaptation's vmapped groups really take: one adaptation block (``eval_every`` AIRL
iterations) of ``--algo`` vmapped over G runs, for each G in ``--groups``, each in a fresh
process: XLA's estimate for one unbatched run (what ``parallel.run_group`` counts), XLA's
estimate for the vmapped group, and the process's peak resident memory growth while it runs.

    python benchmarks/studies/adapt_memory.py [--preset paper] [--env point_mass_friction]
        [--algo meta_attention] [--groups 1 4 8] [--out FILE.jsonl]

On the CPU the measured growth per run over the one-run estimate is the scale that
``parallel.CPU_MEMORY_SCALE`` must cover (docs/design.md, "Adaptation in groups").
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

MIB = 2**20


def measure(preset_name: str, env_name: str, algo: str, group: int) -> dict:
    import jax
    import jax.numpy as jnp

    from metairl_jax import algorithms
    from metairl_jax.demos import optimal_demos
    from metairl_jax.envs import make as make_env
    from metairl_jax.parallel import xla_bytes
    from metairl_jax.protocol import preset

    cfg = preset(preset_name, env_name)
    env = make_env(env_name)
    spec = algorithms.get(algo)
    adapter = algorithms.make_adapter(spec, cfg.meta, env)
    key = jax.random.PRNGKey(0)
    task = jax.tree.map(lambda x: x[0], env.sample_tasks(key, 1))
    demos = optimal_demos(env, task, key, max(cfg.shots))
    ms = algorithms.init_meta_state(spec, cfg.meta, env, key, 1, tasks=None, demos=None)
    state = adapter.init(ms, task, demos, 1, key)
    one = (state, task, demos, jnp.asarray(1), key, jnp.asarray(0))
    single = xla_bytes(jax.jit(adapter.block).lower(*one).compile().memory_analysis())
    stack = lambda x: jnp.stack([x] * group)  # noqa: E731
    many = [jax.tree.map(stack, a) for a in one[:5]] + [one[5]]
    fn = jax.jit(jax.vmap(adapter.block, in_axes=(0, 0, 0, 0, 0, None)))
    compiled = fn.lower(*many).compile()
    vmapped = xla_bytes(compiled.memory_analysis())
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    jax.block_until_ready(compiled(*many))
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - before
    return {
        "algo": algo,
        "preset": preset_name,
        "env": env_name,
        "group": group,
        "one_run_estimate_mib": round(single / MIB, 1),
        "group_estimate_mib": round(vmapped / MIB, 1),
        "measured_growth_mib": round(grown / MIB, 1),
        "measured_per_run_over_one_run_estimate": round(grown / group / single, 2),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="paper")
    p.add_argument("--env", default="point_mass_friction")
    p.add_argument("--algo", default="meta_attention")
    p.add_argument("--groups", type=int, nargs="+", default=[1, 4, 8])
    p.add_argument("--out", default=None, help="append the records to this JSONL file")
    p.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)  # the child
    a = p.parse_args()
    if a.one is not None:
        print(json.dumps(measure(a.preset, a.env, a.algo, a.one)))
        return
    from benchmarks._common import append_record

    for g in a.groups:  # a fresh process each: the peak resident memory starts clean
        cmd = [sys.executable, __file__, "--preset", a.preset, "--env", a.env]
        cmd += ["--algo", a.algo, "--one", str(g)]
        r = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if r.returncode != 0:
            raise SystemExit(f"group {g} failed: {r.stderr.strip().splitlines()[-1:]}")
        rec = json.loads(r.stdout.strip().splitlines()[-1])
        print(json.dumps(rec), flush=True)
        if a.out:
            append_record(a.out, rec)


if __name__ == "__main__":
    main()
