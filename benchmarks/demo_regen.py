"""Do demos rolled out again from stored experts equal the first ones? (The grid commits the
experts' parameters and the keys, not the demos: this says whether that is enough.)

    python benchmarks/demo_regen.py RUNS/EXPERT_DIR [--out docs/reports/data/demo_regen.jsonl]

EXPERT_DIR is a run folder of ``--algo expert`` (its config.json, experts/ and demos.npz). The
demos are rolled out again in this process from the stored experts, with the run's data keys,
exactly as ``--experts EXPERT_DIR`` does, and each array is compared with demos.npz: the max
absolute difference, and how many entries differ. On the CPU the rollout is deterministic; on a
card without XLA's deterministic kernels the first check found 97 % of the entries changed, and
with them two processes repeat to the bit (docs/reports/data/gpu/README.md, demo_regen.jsonl).

    export XLA_FLAGS=--xla_gpu_deterministic_ops=true
    python benchmarks/demo_regen.py DIR --save runs/a
    python benchmarks/demo_regen.py DIR --reference runs/a

asks the same of two processes under XLA's deterministic kernels: ``--save`` keeps this
process's rollout (a demo set), ``--reference`` compares with a saved one instead of demos.npz.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

warnings.filterwarnings("ignore")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks._common import append_record  # noqa: E402


def regenerate(folder: Path, reference: Path | None = None, save: Path | None = None) -> dict:
    """``{array name: (max |Δ|, fraction of entries that differ)}`` for ``folder``'s demos
    rolled out again, against ``reference`` (a demo set; default ``folder``'s demos.npz)."""
    from experiments import pipeline
    from experiments.rundir import RunDir
    from metairl_jax import protocol
    from metairl_jax.demos import load_demos, save_demos
    from metairl_jax.protocol import from_dict

    cfg = from_dict(RunDir(folder).stored()["config"])
    env = protocol.build_env(cfg)
    policy_vars, _ = pipeline.load_experts(cfg, env, folder)
    tasks = protocol.sample_all_tasks(cfg, env)
    again = protocol.expert_demos(
        cfg, env, policy_vars, tasks, cfg.demos_per_task, protocol.data_key(cfg, 2)
    )
    first, meta = load_demos(reference or folder / "demos", env)
    if save is not None:
        save_demos(save, again, meta)
    out = {}
    for name, a, b in zip(first._fields, first, again, strict=True):
        if a is None or b is None:
            continue
        a, b = np.asarray(a), np.asarray(b)
        diff = np.abs(a.astype(np.float64) - b.astype(np.float64))
        out[name] = (float(diff.max()) if diff.size else 0.0, float((diff > 0).mean()))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("folder", type=Path)
    p.add_argument("--out", default="docs/reports/data/demo_regen.jsonl")
    p.add_argument("--reference", type=Path, help="a demo set to compare with (not demos.npz)")
    p.add_argument("--save", type=Path, help="keep this rollout as a demo set")
    args = p.parse_args(argv)
    diffs = regenerate(args.folder, args.reference, args.save)
    print(f"{args.folder} on {jax.devices()[0].device_kind}")
    print("| array | max abs difference | entries that differ |")
    print("|---|---|---|")
    for name, (mx, frac) in diffs.items():
        print(f"| {name} | {mx:.3g} | {frac:.2%} |")
    flags = os.environ.get("XLA_FLAGS", "")
    record = {"folder": str(args.folder), "reference": str(args.reference or ""), "diffs": diffs}
    append_record(args.out, {**record, "xla_flags": flags})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
