"""Figure 3, Table 1 and a markdown report, rebuilt from a run folder's results alone.

``python -m experiments.report runs/NAME [runs/OTHER ...]`` (several folders: one panel per env).
An expert-only run folder (``--algo expert``) gets ``experts.md`` and ``experts.png`` instead.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # no pyplot: a caller's backend is left as it is
from scipy.stats import spearmanr

from metairl_jax.algorithms import ALGORITHMS
from metairl_jax.algorithms import label as algo_label
from metairl_jax.envs import label as env_label
from metairl_jax.fileio import atomic_write, atomic_write_text

from .claims import NEAR_OPTIMAL_TOL, claims_table, zero_shot_score

# A run below this normalised score ended worse than the zero action by more than the whole
# zero-to-optimum gap: a failure a mean ± std hides in its spread (the counts on the headline
# grids: docs/reports/fidelity.md, "Friction at its presets").
FAILED_SCORE = -1.0


def _contextual(name: str) -> bool:
    return name in ALGORITHMS and ALGORITHMS[name].contextual


def _zero_shot_reading(name: str) -> bool:
    return name in ALGORITHMS and ALGORITHMS[name].zero_shot_reading


def load(run_dir: str | Path) -> dict:
    path = Path(run_dir) / "results.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: not a finished run folder")
    return json.loads(path.read_text())


def _mean(xs):
    return float(np.mean(xs))


def _algo_rows(res: dict, shots, metric: str, fmt: str, theta_fixed: str = "") -> list[str]:
    """One table row per algorithm: ``fmt`` of the summary's ``metric`` at each k (— if absent).
    ``theta_fixed``: the metric of the θ-fixed reading (contextual policies, RL²-style; PEMIRL
    with m̂ inferred), given as a second row for each of them where the summary has it."""

    def row(algo, field, label):
        cells = []
        for k in shots:
            e = res["summary"][algo].get(str(k), {}).get(field)
            if e is not None and "best5" in e:  # "best": the expected best of 5 seeds
                e = {**e, "best": e["best5"]}
            cells.append("—" if e is None else fmt.format(**e))
        return f"| {label} | " + " | ".join(cells) + " |"

    rows = []
    for algo in res["algos"]:
        rows.append(row(algo, metric, algo_label(algo)))
        summ = res["summary"][algo].values()
        if theta_fixed and _zero_shot_reading(algo) and any(theta_fixed in e for e in summ):
            rows.append(row(algo, theta_fixed, f"{algo_label(algo)}, θ fixed"))
    return rows


def loss_table(res: dict) -> str:
    """Markdown: test-task loss per algorithm and k — mean ± std over seeds, best of seeds."""
    shots = res["config"]["shots"]
    ref = _mean(_eval_slice(res, res["experts"]["reference_loss"]))
    head = "| algorithm | " + " | ".join(f"k={k}" for k in shots) + " |"
    lines = [head, "|---|" + "---|" * len(shots)]
    lines += _algo_rows(
        res, shots, "loss", "{mean:.2f} ± {std:.2f} (best {best:.2f})", "zero_shot_loss"
    )
    lines.append(
        "| reference (optimum / expert) | " + " | ".join(f"{ref:.2f}" for _ in shots) + " |"
    )
    return "\n".join(lines) + "\n"


def score_table(res: dict) -> str:
    shots = res["config"]["shots"]
    lines = [
        "| algorithm | " + " | ".join(f"k={k}" for k in shots) + " |",
        "|---|" + "---|" * len(shots),
    ]
    lines += _algo_rows(
        res, shots, "score", "{mean:.3f} ± {std:.3f} (best {best:.3f})", "zero_shot_score"
    )
    return "\n".join(lines) + "\n"


def iqm_table(res: dict) -> str:
    """Markdown: the normalised score's IQM over every seed × task run with its 95 %
    stratified-bootstrap interval (rliable's estimate; empty for results without it)."""
    shots = res["config"]["shots"]
    if not any("score_iqm" in e for a in res["algos"] for e in res["summary"][a].values()):
        return ""
    lines = [
        "| algorithm | " + " | ".join(f"k={k}" for k in shots) + " |",
        "|---|" + "---|" * len(shots),
    ]
    lines += _algo_rows(res, shots, "score_iqm", "{iqm:.3f} [{low:.3f}, {high:.3f}]")
    return "\n".join(lines) + "\n"


def _eval_slice(res: dict, per_task: list) -> list:
    """The adaptation tasks' entries of a per-task list (test, or validation tasks)."""
    e = res["experts"]
    start = e.get("eval_start", e["n_train"])
    n = e.get("n_eval", len(per_task) - start)
    return per_task[start : start + n]


# The paper's Table 1 (AntVel, 100-shot: reoptimised ground-truth loss; shared/PAPER.md,
# "Experiment protocol"), read as ratios to its ground-truth row beside ours.
PAPER_TABLE1 = {
    "ant_vel": {
        "shots": 100,
        "ground_truth": 326.87,
        "airl": 952.40,
        "meta_airl": 615.07,
        "policy_meta_airl": 614.07,
    }
}


def table1_ratios(res: dict) -> str:
    """Markdown: each algorithm's mean reoptimised loss over the ground truth's, at each
    reoptimised k, with the paper's ratio where its Table 1 has the env and algorithm (empty
    without a ground-truth row)."""
    gt = res.get("reopt_ground_truth")
    if not res["config"]["reoptimize"] or gt is None or gt["mean"] <= 0:
        return ""
    shots = list(res["config"]["reoptimize_shots"])
    paper = PAPER_TABLE1.get(res["env"])
    head = "| algorithm | " + " | ".join(f"k={k}" for k in shots)
    head += f" | the paper ({paper['shots']}-shot) |" if paper else " |"
    lines = [head, "|---|" + "---|" * (len(shots) + bool(paper))]
    for algo in res["algos"]:
        cells = []
        for k in shots:
            e = res["summary"][algo].get(str(k), {}).get("reopt_loss")
            cells.append("—" if e is None else f"{e['mean'] / gt['mean']:.2f}×")
        if paper:
            theirs = paper.get(algo)
            cells.append("—" if theirs is None else f"{theirs / paper['ground_truth']:.2f}×")
        lines.append(f"| {algo_label(algo)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def table1(res: dict) -> str:
    """The paper's Table 1: ground-truth loss of a fresh PPO trained on each learned reward."""
    if not res["config"]["reoptimize"]:
        return (
            "No reoptimisation in this run (config `reoptimize` is false; "
            "`--set reoptimize=true` adds it).\n"
        )
    shots = list(res["config"]["reoptimize_shots"])
    env = env_label(res["env"])
    gt = res.get("reopt_ground_truth")
    if gt is not None:
        cell = f"{gt['mean']:.2f} ± {gt['std']:.2f} ({gt['best']:.2f})"
        gt_row = f"| ground truth (fresh PPO, {gt['iterations']} iterations) | "
        gt_row += " | ".join(cell for _ in shots) + " |"
    else:  # results written before the ground-truth reoptimisation existed
        ref = _mean(_eval_slice(res, res["experts"]["reference_loss"]))
        gt_row = "| ground truth (PPO expert reference) | "
        gt_row += " | ".join(f"{ref:.2f}" for _ in shots) + " |"
    lines = [
        f"Reoptimised loss on {env} (fresh PPO on the learned reward; mean ± std over "
        "seeds, best in brackets)",
        "",
        "| algorithm | " + " | ".join(f"k={k}" for k in shots) + " |",
        "|---|" + "---|" * len(shots),
        gt_row,
    ]
    lines += _algo_rows(res, shots, "reopt_loss", "{mean:.2f} ± {std:.2f} ({best:.2f})")
    return "\n".join(lines) + "\n"


def _spearman(x, y) -> float:
    """Spearman's rank correlation (average ranks for ties); NaN for fewer than 3 pairs or a
    constant side."""

    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan")
    return float(spearmanr(x, y).statistic)


def epic_correlations(rows: list) -> dict:
    """Spearman ρ of EPIC with the reoptimised score and with the adaptation score over every
    run that has both (all algorithms, seeds, tasks, k): a good reward metric is *negatively*
    correlated with the scores."""
    out = {}
    for other in ("reopt_score", "score"):
        pairs = [
            (r["epic"], r[other])
            for r in rows
            if r.get("epic") is not None and r.get(other) is not None
        ]
        x, y = (
            (np.array(v, float) for v in zip(*pairs, strict=True))
            if pairs
            else (np.zeros(0), np.zeros(0))
        )
        out[other] = {"rho": _spearman(x, y), "runs": len(pairs)}
    return out


def epic_table(res: dict) -> str:
    """EPIC distance of each algorithm's adapted reward to the true reward, per k, and how
    well it ranks the runs the way reoptimisation does."""
    if not any(r.get("epic") is not None for r in res.get("rows", [])):
        return ""
    shots = list(res["config"]["shots"])
    env = env_label(res["env"])
    lines = [
        f"EPIC distance of the learned reward g to the true reward on {env} (0 = the same "
        "reward up to potential shaping and positive scale, 1 = its negation; mean ± std over "
        "seeds, best in brackets; coverage distribution in docs/epic.md)",
        "",
        "| algorithm | " + " | ".join(f"k={k}" for k in shots) + " |",
        "|---|" + "---|" * len(shots),
    ]
    lines += _algo_rows(res, shots, "epic", "{mean:.3f} ± {std:.3f} ({best:.3f})")
    c = epic_correlations(res["rows"])
    lines += [
        "",
        f"Spearman ρ over runs: EPIC vs reoptimised score {c['reopt_score']['rho']:+.2f} "
        f"({c['reopt_score']['runs']} runs), EPIC vs adaptation score {c['score']['rho']:+.2f} "
        f"({c['score']['runs']} runs); negative = the closer reward gives the better policy.",
    ]
    return "\n".join(lines) + "\n"


def figure3(results: list[dict], path: Path) -> None:
    """Figure 3 against k, one line per algorithm (band: ± std over seeds; ★: best seed), one
    column per env. Top: the normalised score (1 = the optimum or PPO expert, dashed; 0 = the
    zero action, dotted), its axis just below the lowest mean, so that one diverged seed's band
    cannot flatten the rest; bottom: the loss on a log axis. PNG and, beside it, PDF."""
    n = len(results)
    fig = Figure(figsize=(5.2 * n, 7.2))
    axes = fig.subplots(2, n, squeeze=False, sharex="col")
    for col, res in enumerate(results):
        top, bottom = axes[0][col], axes[1][col]
        shots = res["config"]["shots"]
        ref = _mean(_eval_slice(res, res["experts"]["reference_loss"]))
        summ = res["summary"]
        means = [summ[a][str(k)]["score"]["mean"] for a in res["algos"] for k in shots]
        score_lo = min(-0.05, *means) - 0.1  # every mean in view, the bands cut there
        bests = [summ[a][str(k)]["loss"]["best"] for a in res["algos"] for k in shots]
        loss_lo = 0.5 * min(ref, *bests)  # a band's mean − std below 0 cannot be drawn in log
        for algo in res["algos"]:
            s = summ[algo]
            for ax, metric, floor in ((top, "score", score_lo), (bottom, "loss", loss_lo)):
                m = np.array([s[str(k)][metric]["mean"] for k in shots])
                sd = np.array([s[str(k)][metric]["std"] for k in shots])
                best = np.array([s[str(k)][metric]["best"] for k in shots])
                (line,) = ax.plot(shots, m, marker="o", label=algo_label(algo))
                low = np.maximum(m - sd, floor)
                ax.fill_between(shots, low, m + sd, alpha=0.2, color=line.get_color())
                ax.plot(shots, best, ls="none", marker="*", ms=9, color=line.get_color())
        top.axhline(1.0, ls="--", color="k", lw=1, label="optimal / PPO expert")
        top.axhline(0.0, ls=":", color="k", lw=1, label="zero action")
        top.set_ylim(score_lo, 1.05)
        bottom.set_ylim(bottom=loss_lo)
        top.set_ylabel("normalised score (mean over test tasks)")
        bottom.axhline(ref, ls="--", color="k", lw=1, label="optimal / PPO expert")
        bottom.set_yscale("log")
        bottom.set_ylabel("loss (− ground-truth return), log axis")
        bottom.set_xscale("log", base=2)
        bottom.set_xticks(shots, [str(k) for k in shots])
        bottom.set_xlabel("k (expert trajectories on the test task)")
        top.set_title(
            f"{env_label(res['env'])}: mean ± std over {res['config']['seeds']} seeds, ★ best"
        )
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=120))
    atomic_write(path.with_suffix(".pdf"), lambda f: fig.savefig(f, format="pdf"))


def curves_figure(res: dict, path: Path) -> None:
    """Adaptation learning curves (deterministic loss vs test-task env steps), per algorithm."""
    shots = res["config"]["shots"]
    fig = Figure(figsize=(4 * len(shots), 3.4))
    axes = fig.subplots(1, len(shots), squeeze=False)
    for ax, k in zip(axes[0], shots, strict=True):
        for algo in res["algos"]:
            c = res["curves"][algo]
            ax.plot(c["steps"], c["loss"][str(k)], label=algo_label(algo))
        ax.set_title(f"k = {k}")
        ax.set_xlabel("test-task env steps")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("loss (mean over seeds and test tasks)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110))


def curve_table(res: dict, fractions=(0.0, 0.1, 0.3, 1.0)) -> str:
    """Mean loss after a fraction of the test-task budget (the adaptation curves at a few
    points: 0 = zero-shot), smallest and largest k: how fast each start adapts. Algorithms
    whose evaluation points fall elsewhere (a trial-based batch is another size) show their
    point nearest each column's step count; "—" where a column comes before an algorithm's
    first point (a separate single-task AIRL runs first: ``meta.context.source=airl``)."""
    shots = res["config"]["shots"]
    budget = max(c["steps"][-1] for c in res["curves"].values())
    targets = sorted({round(f * budget) for f in fractions})

    def nearest(steps, t):
        return min(range(len(steps)), key=lambda i: abs(steps[i] - t))

    head = " | ".join(f"{t:,}" for t in targets)
    late = False
    lines = []
    for k in sorted({min(shots), max(shots)}):  # --shots keeps the order it was given
        lines += [
            f"k = {k}, mean loss after N test-task env steps (each algorithm's nearest "
            "evaluation point):",
            "",
            f"| algorithm | {head} |",
            "|---|" + "---|" * len(targets),
        ]
        for algo in res["algos"]:
            c = res["curves"][algo]
            loss = c["loss"][str(k)]
            cells = [
                "—" if t < c["steps"][0] else f"{loss[nearest(c['steps'], t)]:.2f}" for t in targets
            ]
            late = late or "—" in cells
            lines.append(f"| {algo_label(algo)} | " + " | ".join(cells) + " |")
        lines.append("")
    if late:
        lines += [
            "— : before the algorithm's first evaluation; its single-task AIRL run for r̂ "
            "spends those test-task steps first, and its curve starts after them.",
            "",
        ]
    return "\n".join(lines)


_EXPERT_KEYS = {"task", "optimal_loss", "zero_action_loss", "expert_loss", "normalized_score"}


def _expert_columns(res: dict) -> dict:
    """An expert-only run's per-task columns, sorted by the task parameter the experts are
    plotted against: the one scalar task field (``goal_velocity`` for the MJX envs), else the
    task index. ``expert`` is the loss's mean over seeds; ``test`` marks the held-out tasks."""
    rows = res["experts"]
    scalar = [
        k for k, v in rows[0].items() if k not in _EXPERT_KEYS and isinstance(v, (int, float))
    ]
    name = scalar[0] if len(scalar) == 1 else "task"
    x = np.array([float(r[name]) for r in rows])
    order = np.argsort(x, kind="stable")
    expert = np.array([_mean(r["expert_loss"]) for r in rows])
    zero = np.array([r["zero_action_loss"] for r in rows], dtype=float)
    test = np.array([r["task"] >= res["config"]["n_train_tasks"] for r in rows])
    cols = {"x": x, "expert": expert, "zero": zero, "test": test}
    cols = {k: v[order] for k, v in cols.items()}
    cols["ratio"] = cols["expert"] / np.maximum(cols["zero"], 1e-12)
    return {"name": name, **cols}


def experts_table(res: dict) -> str:
    """An expert-only run (``--algo expert``), per task sorted by the task parameter: expert loss
    (mean over seeds), zero-action loss, their ratio; * marks the held-out test tasks."""
    c = _expert_columns(res)
    lines = [
        f"| {c['name']} | expert loss | zero-action loss | expert / zero |",
        "|---|---|---|---|",
    ]
    for x, e, z, q, t in zip(c["x"], c["expert"], c["zero"], c["ratio"], c["test"], strict=True):
        lines.append(f"| {x:.2f}{'*' if t else ''} | {e:.1f} | {z:.1f} | {q:.3f} |")
    r = c["ratio"]
    lines += ["", f"expert / zero, median {np.median(r):.3f}, max {r.max():.3f}.", ""]
    return "\n".join(lines)


def experts_figure(results: list[dict], path: Path) -> None:
    """Expert-only runs, one column per env: top, expert and zero-action loss against the task
    parameter (hollow markers: test tasks); bottom, the PPO training loss per iteration."""
    fig = Figure(figsize=(5 * len(results), 6.4))
    axes = fig.subplots(2, len(results), squeeze=False)
    for col, res in enumerate(results):
        c = _expert_columns(res)
        x, exp, test = c["x"], c["expert"], c["test"]
        ax = axes[0][col]
        ax.plot(x, c["zero"], color="0.5", ls="--", label="zero action")
        ax.plot(x, exp, color="C0", label="PPO expert")
        ax.plot(
            x[test], exp[test], ls="none", marker="o", mfc="none", color="C0", label="test tasks"
        )
        ax.plot(x[~test], exp[~test], ls="none", marker="o", color="C0")
        ax.set_xlabel(c["name"])
        ax.set_ylabel("loss (− ground-truth return)")
        seeds = len(res["experts"][0]["expert_loss"])
        ax.set_title(f"{env_label(res['env'])}: experts ({seeds} seed(s))")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax = axes[1][col]
        curve = res["loss_curve"]
        ax.plot(np.arange(1, len(curve) + 1), curve)
        ax.set_xlabel("PPO iteration")
        ax.set_ylabel("training loss (mean over tasks)")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110))


def _m(entry: dict, field: str) -> str:
    return f"{entry[field]['mean']:.2f}"


def _ms(entry: dict, field: str) -> str:
    return f"{entry[field]['mean']:.2f} ± {entry[field]['std']:.2f}"


def _k_table(shots, summary: dict, columns, cells) -> list[str]:
    """A markdown table with one row per k: ``cells(summary entry)`` after the k."""
    head = [f"| k | {' | '.join(columns)} |", "|---|" + "---|" * len(columns)]
    return head + [f"| {k} | {cells(summary[str(k)])} |" for k in shots]


def _per_algo_k_tables(res: dict, algos, columns, cells) -> list[str]:
    """One bold-titled ``_k_table`` per algorithm."""
    out: list[str] = []
    for a in algos:
        table = _k_table(res["config"]["shots"], res["summary"][a], columns, cells)
        out += [f"**{algo_label(a)}**", "", *table, ""]
    return out


def _overrides_lines(res: dict) -> list[str]:
    """The per-algorithm settings of a merged folder (``hosts.merge_algos``), if any."""
    if not res.get("algo_overrides"):
        return []
    each = (
        f"{algo_label(a)} " + ", ".join(f"{k}={v}" for k, v in sorted(d.items()))
        for a, d in res["algo_overrides"].items()
    )
    return ["Per-algorithm settings (the rest as above): " + "; ".join(each) + ".", ""]


def _late_start_lines(res: dict) -> list[str]:
    """Algorithms whose adaptation starts after other test-task interaction (a separate
    single-task AIRL for r̂: ``meta.context.source=airl``), with their totals."""
    late = {a: c["steps"] for a, c in res.get("curves", {}).items() if c["steps"][0] > 0}
    if not late:
        return []
    each = (
        f"{algo_label(a)} {s[-1]:,} in all, of them {s[0]:,} on a separate single-task "
        "AIRL for its r̂ before its adaptation"
        for a, s in late.items()
    )
    return ["Test-task interaction beyond the above: " + "; ".join(each) + ".", ""]


def _machine(mach: dict) -> str:
    return (
        f"{mach.get('platform', '?')}, {mach.get('cpu_count', '?')} CPUs, "
        f"jax {mach.get('jax', '?')} on {mach.get('backend', '?')} "
        f"({mach.get('device_kind', '?')})"
    )


def machine_lines(timing: dict) -> list[str]:
    """The machine of the timings, and of each merged algorithm that ran on another one (the
    times of a table are comparable only within one machine)."""
    first = timing.get("machine", {})
    lines = [f"Machine: {_machine(first)}."]
    other = {a: m for a, m in timing.get("machines", {}).items() if _machine(m) != _machine(first)}
    lines += [f"{algo_label(a)} ran on another machine: {_machine(m)}." for a, m in other.items()]
    return [*lines, ""]


def _timing_lines(timing: dict) -> list[str]:
    """The machine and each algorithm's seconds and env steps (a resumed one marked)."""
    parts = machine_lines(timing)
    parts += [
        "| algorithm | meta-train s | adapt s | reopt s | env steps | env steps/s |",
        "|---|---|---|---|---|---|",
    ]
    algos_t = timing.get("algos", {})
    for algo, t in algos_t.items():
        mark = " *" if t.get("resumed_after") else ""
        parts.append(
            f"| {algo_label(algo)}{mark} | {t['meta_train_s']:.1f} | "
            f"{t['adapt_s']:.1f} | {t['reopt_s']:.1f} | {t['env_steps']:,} | "
            f"{t['env_steps'] / max(t['wall_s'], 1e-9):,.0f} |"
        )
    if any(t.get("resumed_after") for t in algos_t.values()):
        parts.append("")
        parts.append("\\* resumed: the times and env steps are those of the last process only.")
    parts.append("")
    return parts


def _setup_lines(res: dict) -> list[str]:
    """What the numbers are over: tasks, split, seeds, budget, generator, demos, readings."""
    cfg = res["config"]
    split = cfg.get("eval_split", "test")
    n_eval = cfg.get("n_val_tasks", 0) if split == "validation" else cfg["n_test_tasks"]
    where = (
        "**validation tasks** (for choosing hyperparameters; not reportable)"
        if split == "validation"
        else "held-out test tasks (no hyperparameter was chosen on them: docs/protocol.md)"
    )
    return [
        f"{cfg['n_train_tasks']} training tasks, results on {n_eval} {where}, "
        f"{cfg['seeds']} seeds, test-task interaction {cfg['meta']['adapt_timesteps']:,} "
        f"steps; IRL generator {cfg['meta']['airl'].get('optimizer', 'ppo').upper()}; demos "
        f"from the {res['experts'].get('demo_policy', 'deterministic')} expert"
        f"{', each seed its own draw' if cfg.get('seed_demos') else ', shared by the seeds'}. "
        "Mean ± std: over seeds of each seed's mean over tasks (sample std); best: the "
        "expected best of 5 seeds (the best seed when there are at most 5). Contextual "
        "policies also under the θ-fixed reading (RL²-style: before any gradient step on "
        "the test task)." + _inferring_note(res),
        "",
    ]


def _section(heading: str, table: str, extra: str, intro: str) -> list[str]:
    """A report section: heading and table, then ``extra`` after ``intro`` where there is one."""
    return [heading, "", table] + ([intro, "", extra] if extra else [])


def _score_lines(res: dict) -> list[str]:
    """The normalised score's table, then its IQM table where the results have one."""
    return _section(
        "## Normalised score (1 = reference, 0 = zero action)",
        score_table(res),
        iqm_table(res),
        "Interquartile mean over all seed × task runs, [95 % stratified-bootstrap "
        "interval] (rliable's estimate; experiments/stats.py):",
    )


def _table1_lines(res: dict) -> list[str]:
    """Table 1, then its ratios to the ground truth where there is a ground-truth row."""
    return _section(
        "## Table 1: reoptimisation",
        table1(res),
        table1_ratios(res),
        "Each reoptimised loss over the ground truth's (1× = as good as PPO on the true "
        "reward; lower is better):",
    )


def report_md(res: dict, timing: dict | None) -> str:
    epic = epic_table(res)
    parts = [f"# {env_label(res['env'])}: meta-IRL results ({res['preset']} preset)", ""]
    if timing:
        parts += _timing_lines(timing)
    parts += [
        *_setup_lines(res),
        *_overrides_lines(res),
        *_late_start_lines(res),
        "![Figure 3](figure3.png)",
        "",
        "## Loss (lower is better)",
        "",
        loss_table(res),
        *_score_lines(res),
        *_failed_lines(res),
        *_table1_lines(res),
        *(["## EPIC: learned vs true reward", "", epic] if epic else []),
        "![Adaptation curves](curves.png)",
        "",
        "## Adaptation speed",
        "",
        curve_table(res),
    ]
    parts += _contextual_lines(res)
    parts += _claims_lines(res)
    return "\n".join(parts)


def failed_runs(rows: list, threshold: float = FAILED_SCORE) -> dict:
    """Per algorithm, its seed × task × k rows whose fine-tuned score is below ``threshold``:
    ``{algo: {"n", "of", "seeds", "worst", "theta_fixed"}}`` (``theta_fixed``: the mean θ-fixed
    score of those rows where the algorithm has that reading, else None); algorithms without
    any are left out."""
    out = {}
    for algo in dict.fromkeys(r["algo"] for r in rows):
        mine = [r for r in rows if r["algo"] == algo and r.get("score") is not None]
        bad = [r for r in mine if r["score"] < threshold]
        if not bad:
            continue
        fixed = [
            r["zero_shot_score"] if "zero_shot_score" in r else zero_shot_score(r)
            for r in bad
            if _zero_shot_reading(algo) and r.get("zero_shot_loss") is not None
        ]
        out[algo] = {
            "n": len(bad),
            "of": len(mine),
            "seeds": sorted({r["seed"] for r in bad}),
            "worst": float(min(r["score"] for r in bad)),
            "theta_fixed": float(np.mean(fixed)) if fixed else None,
        }
    return out


def _failed_lines(res: dict) -> list[str]:
    """The failed runs' table, where there are any."""
    failed = failed_runs(res["rows"])
    if not failed:
        return []
    lines = [
        f"Failed runs: seed × task × k runs whose fine-tuned score is below {FAILED_SCORE:g} "
        "(worse than the zero action by more than its gap to the reference), which the means "
        "above carry and the IQM mostly leaves out:",
        "",
        "| algorithm | failed runs | seeds | worst score | θ fixed on those runs (mean score) |",
        "|---|---|---|---|---|",
    ]
    for algo, f in failed.items():
        theta = "—" if f["theta_fixed"] is None else f"{f['theta_fixed']:.3f}"
        seeds = ", ".join(str(s) for s in f["seeds"])
        lines.append(
            f"| {algo_label(algo)} | {f['n']} of {f['of']} | {seeds} | {f['worst']:.2f} | {theta} |"
        )
    return [*lines, ""]


def _inferring_note(res: dict) -> str:
    """The θ-fixed reading of the algorithms that infer the task from the demos (PEMIRL)."""
    names = [algo_label(a) for a in res["algos"] if _zero_shot_reading(a) and not _contextual(a)]
    if not names:
        return ""
    return f" {', '.join(names)} too: the task inferred from the k demos, no gradient step."


def _contextual_lines(res: dict) -> list[str]:
    """The contextual policies' first vs last trial episode and their two readings."""
    contextual = [a for a in res["algos"] if _contextual(a)]
    if not contextual:
        return []
    parts: list[str] = []
    parts += [
        "## Contextual policies: first vs last episode of the evaluation trial",
        "",
        "Does the policy infer the task within a trial? Its last episode should then beat "
        "its first.",
        "",
    ]
    parts += _per_algo_k_tables(
        res,
        contextual,
        ("first-episode loss", "last-episode loss"),
        lambda e: f"{_m(e, 'first_episode_loss')} | {_m(e, 'last_episode_loss')}",
    )
    parts += [
        "## Contextual policies: RL²-style (θ fixed) vs fine-tuned",
        "",
        "RL²-style: the meta-trained policy adapts through its context alone (the "
        "zero-shot evaluation, last episode of the trial, no gradient step on the test "
        "task). Fine-tuned: after the AIRL adaptation on the k demos. The headline is the "
        "fine-tuned loss, as for the other algorithms: the paper's protocol fine-tunes every "
        "method within the same test-task budget.",
        "",
    ]
    parts += _per_algo_k_tables(
        res,
        contextual,
        ("RL²-style loss", "fine-tuned loss"),
        lambda e: f"{_ms(e, 'zero_shot_loss')} | {_ms(e, 'loss')}",
    )
    parts.append("")
    return parts


def _claims_lines(res: dict) -> list[str]:
    """The paper's claims decided by paired intervals (experiments/claims.py)."""

    table = claims_table(res["rows"], res["env"], res["config"]["shots"], algo_label)
    if not table:
        return []
    seeds = len({r["seed"] for r in res["rows"]})
    return [
        "## The paper's claims",
        "",
        f"Decided when the 95 % interval excludes the threshold ({seeds} seeds × tasks, paired "
        "by seed: the same demos; stratified bootstrap): the IQM score difference against each "
        f"algorithm named, or for '≈ optimal' the IQM against 1 − {NEAR_OPTIMAL_TOL}. "
        "Meta-RNN under both readings: fine-tuned, and θ fixed (RL²-style, before any gradient "
        "step on the test task).",
        "",
        table,
    ]


def build(run_dir: str | Path) -> None:
    run_dir = Path(run_dir)
    res = load(run_dir)
    if res["algos"] == ["expert"]:  # an expert-only run: the experts' table and figure
        experts_figure([res], run_dir / "experts.png")
        atomic_write_text(run_dir / "experts.md", experts_table(res))
        return
    tpath = run_dir / "timing.json"
    timing = json.loads(tpath.read_text()) if tpath.is_file() else None
    figure3([res], run_dir / "figure3.png")
    curves_figure(res, run_dir / "curves.png")
    atomic_write_text(run_dir / "table1.md", table1(res))
    atomic_write_text(run_dir / "report.md", report_md(res, timing))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m experiments.report",
        description="Rebuild report.md, table1.md and the figures of finished run folders from "
        "their results.json; with several folders also one figure of them all in the first.",
    )
    p.add_argument("runs", nargs="+", metavar="RUN_DIR")
    argv = p.parse_args(argv).runs  # --help and bad usage exit before any disk access
    try:
        for d in argv:
            build(d)
        if len(argv) > 1:
            results = [load(d) for d in argv]
            if all(r["algos"] == ["expert"] for r in results):
                experts_figure(results, Path(argv[0]) / "experts_all.png")
            else:
                figure3(
                    [r for r in results if r["algos"] != ["expert"]],
                    Path(argv[0]) / "figure3_all.png",
                )
    except (FileNotFoundError, KeyError, json.JSONDecodeError) as e:
        print(f"error: cannot build the report: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
