"""Summarises ``experiments.trace`` outputs: does the learned reward separate the demos from the
policy, and does that go with the loss?

    python benchmarks/studies/reward_gap.py LABEL=GLOB [LABEL=GLOB ...]

For each group of trace JSON files (one adaptation each) prints, per evaluation block, the mean
over runs of the reward gap f(demos) − f(policy) (the shaped reward f averaged over the k demos
and over the policy's deterministic rollout) and of the ground-truth loss, the mean final log
std, and the correlation of gap and loss over blocks 4 to the end (where the late rise lives).
"""

from __future__ import annotations

import argparse
import glob
import json
import sys

import numpy as np


def load(pattern: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    files = sorted(glob.glob(pattern))
    if not files:
        sys.exit(f"error: no trace files match {pattern!r}")
    gaps, losses, stds = [], [], []
    for f in files:
        with open(f) as fh:
            rows = json.load(fh)["rows"]
        gaps.append([r["f_demos"] - r["f_policy"] for r in rows])
        losses.append([r["loss"] for r in rows])
        stds.append(np.mean(rows[-1]["log_std"]))
    return np.asarray(gaps), np.asarray(losses), np.asarray(stds)


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("groups", nargs="+", metavar="LABEL=GLOB", help="trace JSON files per label")
    groups = p.parse_args(argv).groups
    if any("=" not in a for a in groups):
        p.error("each group is LABEL=GLOB")
    for arg in groups:
        label, pattern = arg.split("=", 1)
        gap, loss, std = load(pattern)
        late = slice(4, None)
        r = np.corrcoef(gap[:, late].ravel(), loss[:, late].ravel())[0, 1]
        print(f"{label} ({len(gap)} runs): final log std {std.mean():.2f}; "
              f"corr(gap, loss) over blocks 4-{gap.shape[1] - 1}: {r:.2f}")  # fmt: skip
        print("  gap  " + " ".join(f"{x:6.2f}" for x in gap.mean(0)))
        print("  loss " + " ".join(f"{x:6.1f}" for x in loss.mean(0)))


if __name__ == "__main__":
    main(sys.argv[1:])
