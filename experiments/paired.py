"""Two runs of the same algorithms on the same experts, demos and seeds, one option apart (a
reward's inputs, a step): per algorithm and k, each run's IQM and the paired IQM difference
with its 95 % interval and the probability of improvement (rliable's; experiments/stats.py).

    python -m experiments.paired runs/A runs/B [--field score|reopt_score|zero_shot_score]

The runs must differ in ``meta.*`` alone and hold the same experts (the demos' losses), so that
seed s of both saw the same demos on task p: that pairing is what the interval keeps. It is
what ``benchmarks/validate.py`` gives an option on validation tasks, for two finished folders
on any split.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from metairl_jax.algorithms import label as algo_label
from metairl_jax.protocol import ConfigError

from .claims import reading_matrix
from .hosts import config_differences, same_experts
from .stats import paired_comparison, stratified_bootstrap_ci

FIELDS = ("score", "reopt_score", "zero_shot_score")


def _load(run: Path) -> dict:
    path = Path(run) / "results.json"
    if not path.is_file():
        raise ConfigError(f"{path} not found (that run has not finished)")
    return json.loads(path.read_text())


def compare(a: dict, b: dict, field: str = "score") -> list[dict]:
    """Per algorithm both ran and k both have ``field`` for: the two IQMs with their
    intervals and ``paired_comparison(A, B)``; refuses runs that are not paired."""
    if field not in FIELDS:
        raise ConfigError(f"--field {field!r}: choose one of {', '.join(FIELDS)}")
    diff = config_differences(a["config"], b["config"])
    other = sorted(k for k in diff if not k.startswith("meta."))
    if other:
        raise ConfigError(f"the runs differ in {', '.join(other)}: not paired")
    if not same_experts(a["experts"], b["experts"]):
        raise ConfigError("the runs' experts (their demos' losses) differ: not paired")
    out = []
    for algo in (x for x in a["algos"] if x in b["algos"]):
        for k in a["config"]["shots"]:
            x, y = (reading_matrix(r["rows"], algo, k, field) for r in (a, b))
            if x is None or y is None or x.shape != y.shape:
                continue
            out.append(
                {
                    "algo": algo,
                    "k": k,
                    "a": stratified_bootstrap_ci(x),
                    "b": stratified_bootstrap_ci(y),
                    **paired_comparison(x, y),
                }
            )
    return out


def table(recs: list[dict], field: str, names: tuple[str, str]) -> str:
    """Markdown: one row per algorithm and k; the difference bold where it is decided."""
    a, b = names
    head = [
        f"{field}: A = {a}, B = {b} (IQM [95 % interval]; Δ = IQM(A) − IQM(B) [paired 95 % "
        "interval], bold where it excludes 0; P(A > B) [interval])",
        "",
        "| algorithm | k | A | B | Δ | P(A > B) |",
        "|---|---|---|---|---|---|",
    ]
    rows = []
    for r in recs:
        d = f"{r['iqm_diff']:+.3f} [{r['diff_low']:+.3f}, {r['diff_high']:+.3f}]"
        rows.append(
            f"| {algo_label(r['algo'])} | {r['k']} | {_ci(r['a'])} | {_ci(r['b'])} | "
            f"{f'**{d}**' if r['decided'] else d} | "
            f"{r['poi']:.2f} [{r['poi_low']:.2f}, {r['poi_high']:.2f}] |"
        )
    return "\n".join(head + rows) + "\n"


def _ci(c) -> str:
    return f"{c[0]:.3f} [{c[1]:.3f}, {c[2]:.3f}]"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.paired", description=__doc__)
    p.add_argument("a", metavar="RUN_A")
    p.add_argument("b", metavar="RUN_B")
    p.add_argument("--field", default="score", help=f"one of {', '.join(FIELDS)}")
    args = p.parse_args(argv)
    try:
        recs = compare(_load(args.a), _load(args.b), args.field)
    except (ConfigError, KeyError, json.JSONDecodeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if not recs:
        print(f"error: no algorithm and k with {args.field} in both runs", file=sys.stderr)
        return 2
    print(table(recs, args.field, (args.a, args.b)), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
