"""The paper's qualitative claims (shared/PAPER.md, "Experiment protocol"), decided on one run's
rows by paired intervals (experiments/stats.py).

A claim is *decided* when the 95 % interval that tests it excludes the threshold: the paired
IQM difference against every other algorithm it names (0), or the IQM's own interval
(``near_optimal``: 1 − ``NEAR_OPTIMAL_TOL``). Otherwise it is *undecided*, whatever the means
say. Meta-RNN's claims are decided under both of its readings: fine-tuned (the adapted
policy's score) and θ fixed (RL²-style: the meta-trained policy before any gradient step on the
test task, ``zero_shot_score``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from metairl_jax.algorithms import ALGORITHMS
from metairl_jax.algorithms import label as algo_label
from metairl_jax.envs import label as env_label
from metairl_jax.evaluate import normalized_score

from .stats import paired_comparison, seed_task_matrix, stratified_bootstrap_ci

# "≈ optimal" read as a normalised score within 0.05 of the reference (1 = analytic optimum on
# PointMass, the PPO expert on MuJoCo): our reading, the paper gives no tolerance.
NEAR_OPTIMAL_TOL = 0.05
READINGS = {"fine-tuned": "score", "θ fixed": "zero_shot_score"}


def has_theta_fixed(algo: str) -> bool:
    """Whether ``algo`` has a θ-fixed reading (``AlgorithmSpec.zero_shot_reading``: the
    contextual policies and the algorithms that infer the task, PEMIRL)."""
    spec = ALGORITHMS.get(algo)
    return spec is not None and spec.zero_shot_reading


@dataclasses.dataclass(frozen=True)
class Claim:
    """``kind``: ``"near_optimal"`` (``algo``'s IQM score ≥ 1 − tol) or ``"below"`` (``algo``
    scores lower than each of ``others``). ``envs``: where the paper makes it (None: every
    env); ``shots``: at which k (None: every k of the run)."""

    text: str
    kind: str
    algo: str
    others: tuple[str, ...] = ()
    envs: tuple[str, ...] | None = None
    shots: tuple[int, ...] | None = None


CLAIMS = (
    Claim(
        "PolicyMetaAIRL ≈ optimal at 1-shot",
        "near_optimal",
        "policy_meta_airl",
        envs=("point_mass", "ant_vel", "half_cheetah_vel"),
        shots=(1,),
    ),
    Claim(
        "Meta-AIRL's fine-tuning degrades on the test task",
        "below",
        "meta_airl",
        ("airl", "policy_meta_airl"),
    ),
    Claim(
        "single-task AIRL sub-optimal",
        "below",
        "airl",
        ("policy_meta_airl",),
        envs=("point_mass_friction", "half_cheetah_vel"),
    ),
    Claim(
        "Meta-RNN worst on PointMassFriction",
        "below",
        "meta_rnn",
        ("airl", "meta_airl", "policy_meta_airl"),
        envs=("point_mass_friction",),
    ),
)


def zero_shot_score(row: dict) -> float:
    """``zero_shot_score`` of a row written before it was stored: the same normalisation
    (evaluate.normalized_score) of its ``zero_shot_loss``."""
    zero, ref = row["zero_action_loss"], row["reference_loss"]
    return float(normalized_score(row["zero_shot_loss"], zero, ref))


def reading_matrix(rows: list, algo: str, k: int, field: str):
    """``[seeds, tasks]`` of ``field`` (``score``, or ``zero_shot_score`` derived where a row
    lacks it) for ``algo`` at ``k``; None without rows."""
    sel = [r for r in rows if r["algo"] == algo and r["k"] == k]
    if field == "zero_shot_score":
        sel = [r if field in r else {**r, field: zero_shot_score(r)} for r in sel]
    return seed_task_matrix(sel, field) if sel else None


def _field(algo: str, reading: str) -> str:
    return READINGS[reading] if has_theta_fixed(algo) else "score"


def decide(claim: Claim, rows: list, k: int, reading: str = "fine-tuned") -> dict | None:
    """The verdict of ``claim`` at ``k`` (None when the rows lack an algorithm it needs):
    ``verdict`` "reproduced" | "refuted" | "undecided", and the intervals behind it."""
    mine = reading_matrix(rows, claim.algo, k, _field(claim.algo, reading))
    if mine is None:
        return None
    if claim.kind == "near_optimal":
        est, lo, hi = stratified_bootstrap_ci(mine)
        bar = 1.0 - NEAR_OPTIMAL_TOL
        verdict = "reproduced" if lo >= bar else "refuted" if hi < bar else "undecided"
        return {"verdict": verdict, "iqm": est, "low": lo, "high": hi, "against": {}}
    against = {}
    for other in claim.others:
        theirs = reading_matrix(rows, other, k, _field(other, reading))
        if theirs is None or theirs.shape != mine.shape:
            return None
        against[other] = paired_comparison(mine, theirs)
    signs = [c["sign"] for c in against.values()]
    if all(s == -1 for s in signs):
        verdict = "reproduced"
    elif any(s == 1 for s in signs):
        verdict = "refuted"
    else:
        verdict = "undecided"
    return {"verdict": verdict, "against": against}


def evaluate(rows: list, env: str, shots) -> list[dict]:
    """Every claim that applies to ``env`` at each of its k, under each reading that changes
    it (θ fixed only where a contextual algorithm takes part)."""
    out = []
    for claim in CLAIMS:
        if claim.envs is not None and env not in claim.envs:
            continue
        involved = (claim.algo, *claim.others)
        readings = ["fine-tuned"] + (["θ fixed"] if any(map(has_theta_fixed, involved)) else [])
        for k in claim.shots or shots:
            if k not in shots:
                continue
            for reading in readings:
                d = decide(claim, rows, k, reading)
                if d is not None:
                    out.append({"claim": claim.text, "k": k, "reading": reading, **d})
    return out


def _evidence(d: dict, labels) -> str:
    if not d["against"]:
        return f"IQM {d['iqm']:.3f} [{d['low']:.3f}, {d['high']:.3f}] vs {1 - NEAR_OPTIMAL_TOL}"
    parts = []
    for other, c in d["against"].items():
        parts.append(
            f"vs {labels(other)}: Δ {c['iqm_diff']:+.3f} "
            f"[{c['diff_low']:+.3f}, {c['diff_high']:+.3f}], "
            f"P(better) {c['poi']:.2f} [{c['poi_low']:.2f}, {c['poi_high']:.2f}]"
        )
    return "; ".join(parts)


def claims_table(rows: list, env: str, shots, labels=str) -> str:
    """Markdown: one line per claim, k and reading (empty when no claim applies)."""
    found = evaluate(rows, env, shots)
    if not found:
        return ""
    lines = [
        "| claim | k | reading | verdict | evidence (IQM difference [95 % paired interval], "
        "probability of improvement [interval]) |",
        "|---|---|---|---|---|",
    ]
    for d in found:
        verdict = d["verdict"] if d["verdict"] == "undecided" else f"**{d['verdict']}**"
        lines.append(
            f"| {d['claim']} | {d['k']} | {d['reading']} | {verdict} | {_evidence(d, labels)} |"
        )
    return "\n".join(lines) + "\n"


def summary_table(runs: list[dict], labels=str) -> str:
    """Markdown: one row per claim and reading, one column per run (env): its verdict at each
    k, e.g. ``1 ✓ · 2 ? · 4 ✗`` (✓ reproduced, ✗ refuted, ? undecided)."""
    mark = {"reproduced": "✓", "refuted": "✗", "undecided": "?"}
    cells: dict = {}
    for res in runs:
        for d in evaluate(res["rows"], res["env"], res["config"]["shots"]):
            key = (d["claim"], d["reading"])
            cells.setdefault(key, {}).setdefault(res["env"], []).append(
                f"{d['k']} {mark[d['verdict']]}"
            )
    envs = [r["env"] for r in runs]
    lines = [
        "| claim | reading | " + " | ".join(labels(e) for e in envs) + " |",
        "|---|---|" + "---|" * len(envs),
    ]
    for (claim, reading), by_env in cells.items():
        row = [" · ".join(by_env.get(e, ["—"])) for e in envs]
        lines.append(f"| {claim} | {reading} | " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """``python -m experiments.claims RUN_DIR ...``: every claim's verdict per k in each run
    (✓ reproduced, ✗ refuted, ? undecided), then each run's full table."""

    p = argparse.ArgumentParser(description=main.__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", help="run folders holding results.json")
    args = p.parse_args(argv)
    runs = []
    for run in args.runs:
        path = Path(run) / "results.json"
        if not path.is_file():
            print(f"error: {path} not found (not a finished run folder)")
            return 2
        runs.append(json.loads(path.read_text()))
    print(summary_table(runs, env_label))
    for run, res in zip(args.runs, runs, strict=True):
        table = claims_table(res["rows"], res["env"], res["config"]["shots"], algo_label)
        print(f"{run} ({len({r['seed'] for r in res['rows']})} seeds)\n\n{table}")
    return 0


__all__ = ["CLAIMS", "Claim", "claims_table", "decide", "evaluate", "summary_table"]


if __name__ == "__main__":
    raise SystemExit(main())
