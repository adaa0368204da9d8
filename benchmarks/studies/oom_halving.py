"""Does ``parallel.halving_on_oom`` recover from a real accelerator's out-of-memory error? A
group of ``--runs`` runs, each holding ``--mib`` MiB of temporaries (a random vector and its
sorted copy: a sort needs its whole operand in memory), is first vmapped all at once, where the
card cannot hold it; the wrapper halves the group until it fits. A cumulative sum in its place
never ran out of memory (2,048 runs of 1 GiB in 14.9 s on an H200): XLA fused the random
numbers into the scan and kept only the strided slice. The record gives the groups
tried, the seconds taken and whether the runs equal a run of each alone.

    python benchmarks/studies/oom_halving.py [--runs 256] [--mib 1024] [--out FILE.jsonl]

On the CPU, with sizes that fit (``--runs 4 --mib 1``), nothing is halved: that checks the
script, not the recovery (docs/design.md, "Adaptation in groups").
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

MIB = 2**20


def run(runs: int, mib: int) -> dict:
    import jax
    import jax.numpy as jnp
    import numpy as np

    from metairl_jax.parallel import halving_on_oom, map_runs

    n = mib * MIB // 4  # float32 elements of one run's vector
    stride = max(n // 256, 1)

    def one(key):
        x = jax.random.normal(key, (n,))
        return jnp.sort(x)[::stride]  # the sort holds x and its sorted copy whole

    tried = []

    def build(group):
        tried.append(group or runs)
        return (jax.jit(map_runs(one, 1, group)),)

    keys = jax.random.split(jax.random.PRNGKey(0), runs)
    call = halving_on_oom(build, None, runs, log=lambda msg: print(msg, flush=True))
    t0 = time.perf_counter()
    out = np.asarray(call(0, keys))
    seconds = time.perf_counter() - t0
    ends = (0, runs - 1)
    alone = [np.asarray(jax.jit(one)(keys[i])) for i in ends]
    return {
        "device": jax.devices()[0].device_kind,
        "runs": runs,
        "mib_per_run": mib,
        "groups_tried": tried,
        "seconds": round(seconds, 2),
        "equal_to_runs_alone": all(
            bool(np.allclose(out[i], a, rtol=1e-5, atol=1e-3))
            for i, a in zip(ends, alone, strict=True)
        ),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=256)
    p.add_argument("--mib", type=int, default=1024, help="MiB of one run's vector")
    p.add_argument("--out", help="append the record to this JSONL file")
    args = p.parse_args(argv)
    import jax

    try:
        record = run(args.runs, args.mib)
    except jax.errors.JaxRuntimeError as e:  # what the wrapper let through is the finding
        record = {"runs": args.runs, "mib_per_run": args.mib, "escaped": str(e).splitlines()[0]}
    print(json.dumps(record))
    if args.out:
        with open(args.out, "a") as f:
            f.write(json.dumps(record) + "\n")
    return 1 if "escaped" in record else 0


if __name__ == "__main__":
    sys.exit(main())
