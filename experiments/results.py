"""results.json, results.csv and timing.json of a run folder: one row per seed × task × k, the
per-algorithm summary over seeds, the machine record. Used by the CLI, the multi-host merge
and the report alike."""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

import jax
import numpy as np

from metairl_jax.evaluate import normalized_score
from metairl_jax.fileio import atomic_write, atomic_write_json
from metairl_jax.protocol import to_dict

from .stats import (
    expected_best_of,
    sample_std,
    seed_task_matrix,
    stratified_bootstrap_ci,
)

RESULTS_VERSION = 1


PACKAGES = ("jax", "jaxlib", "flax", "optax", "chex", "orbax-checkpoint", "mujoco", "mujoco-mjx",
            "brax", "numpy")  # fmt: skip


def package_versions() -> dict:
    out = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_revision() -> str | None:
    """The checkout's commit (``+dirty`` with uncommitted changes); None outside a git clone."""
    root = Path(__file__).resolve().parents[1]
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return rev + ("+dirty" if dirty.strip() else "")


def machine_info() -> dict:
    return {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "devices": [str(d) for d in jax.devices()],
        "device_kind": jax.devices()[0].device_kind,
        "packages": package_versions(),
        "git": git_revision(),
    }


def build_rows(
    algo, cfg, env, data, res, reopt, *, meta_steps: int, adapt_steps: int, epic=None
) -> list:
    zero, ref = data.test_reference()
    rows = []
    for s in range(cfg.seeds):
        for p in range(cfg.n_eval_tasks):
            for i, k in enumerate(cfg.shots):
                loss = float(res["loss"][s, p, i])
                ep = res["episode_losses"][s, p, i]
                row = {
                    "env": cfg.env,
                    "algo": algo,
                    "k": k,
                    "seed": cfg.first_seed + s,
                    "test_task": p,
                    "loss": loss,
                    "score": float(normalized_score(loss, zero[p], ref[p])),
                    "zero_shot_loss": float(res["curve"][s, p, i, 0]),
                    # the start's score before any gradient step (Meta-RNN's θ-fixed reading)
                    "zero_shot_score": float(
                        normalized_score(res["curve"][s, p, i, 0], zero[p], ref[p])
                    ),
                    "first_episode_loss": float(ep[0]),
                    "last_episode_loss": float(ep[-1]),
                    "reference_loss": float(ref[p]),
                    "zero_action_loss": float(zero[p]),
                    "reopt_loss": None,
                    "reopt_score": None,
                    # EPIC distance of the learned reward g to the true one (None: not defined
                    # for this env): metairl_jax/epic.py, docs/epic.md
                    "epic": None if epic is None else float(epic[s, p, i]),
                    "env_steps": meta_steps + adapt_steps,
                    # the adaptation curve of this run (loss at each evaluation point, the
                    # first before any adaptation): curves.csv, interval estimates over runs
                    "curve": [float(x) for x in res["curve"][s, p, i]],
                }
                if reopt is not None and k in cfg.reoptimize_shots:
                    r = float(reopt[s, p, cfg.reoptimize_shots.index(k)])
                    row["reopt_loss"] = r
                    row["reopt_score"] = float(normalized_score(r, zero[p], ref[p]))
                rows.append(row)
    return rows


def summarize(rows: list, cfg) -> dict:
    """Per algo × k: over seeds of the test-task mean — mean, sample std (ddof 1; 0 for one
    seed), best (lowest loss), best5 (the expected best of 5 seeds); and the normalised
    score's IQM over all seed × task runs with its stratified-bootstrap 95 % interval
    (``score_iqm``: experiments/stats.py)."""

    out: dict = {}
    for algo in sorted({r["algo"] for r in rows}):
        out[algo] = {}
        for k in cfg.shots:
            sel = [r for r in rows if r["algo"] == algo and r["k"] == k]
            if not sel:
                continue
            entry = {}
            for field in (
                "loss",
                "score",
                "reopt_loss",
                "reopt_score",
                "epic",
                "first_episode_loss",
                "last_episode_loss",
                "zero_shot_loss",
                "zero_shot_score",
            ):
                if any(r.get(field) is None for r in sel):
                    continue
                seeds = sorted({r["seed"] for r in sel})
                per_seed = np.array(
                    [np.mean([r[field] for r in sel if r["seed"] == s]) for s in seeds]
                )
                best = per_seed.max() if "score" in field else per_seed.min()
                entry[field] = {
                    "mean": float(per_seed.mean()),
                    "std": sample_std(per_seed),
                    "best": float(best),
                    # the paper's "best of 5" as an expectation over 5-seed subsets
                    "best5": expected_best_of(per_seed, 5, higher="score" in field),
                }
            m = seed_task_matrix(sel, "score")
            if m is not None:
                est, lo, hi = stratified_bootstrap_ci(m)
                entry["score_iqm"] = {"iqm": est, "low": lo, "high": hi, "runs": int(m.size)}
            out[algo][str(k)] = entry
    return out


def timing_record(extras: dict, here: dict, timing_extra: dict | None = None) -> dict:
    """timing.json's content: each algorithm's times, this machine, and, where an algorithm ran
    on another one (kept from a resumed folder, or a merged part's), every algorithm's machine."""
    record = {"machine": here, "algos": {a: e["timing"] for a, e in extras.items()}}
    machines = {a: e.get("machine") or here for a, e in extras.items()}
    if any(m != here for m in machines.values()):
        record["machines"] = machines
    return {**record, **(timing_extra or {})}


def write_results(out: Path, cfg, algos, data, rows, extras, *, timing_extra=None) -> None:
    zero, ref = data.test_reference()
    results = {
        "format_version": RESULTS_VERSION,
        "env": cfg.env,
        "preset": cfg.preset,
        "algos": list(algos),
        "config": to_dict(cfg),
        "experts": {
            "expert_loss": data.meta["expert_loss"],
            "reference_loss": data.meta["reference_loss"],
            "zero_action_loss": data.meta["zero_action_loss"],
            "n_train": data.meta["n_train"],
            "eval_start": data.eval_start,
            "n_eval": cfg.n_eval_tasks,
            "eval_split": cfg.eval_split,
            "demo_policy": data.meta.get("demo_policy", "deterministic"),
        },
        "rows": rows,
        "curves": {a: e["curves"] for a, e in extras.items()},
        "summary": summarize(rows, cfg),
    }
    gt = out / "reopt_ground_truth.json"
    if gt.exists():
        results["reopt_ground_truth"] = json.loads(gt.read_text())
    atomic_write_json(out / "results.json", results)
    timing = timing_record(extras, machine_info(), timing_extra)
    atomic_write_json(out / "timing.json", timing)
    if rows:
        write_results_csv(out, rows, timing["algos"])
        write_curves_csv(out, rows, results["curves"])


def write_results_csv(out: Path, rows: list, timing: dict) -> None:
    """``out/results.csv``: one line per row, with its algorithm's wall time (the curves are
    in curves.csv)."""

    buf = io.StringIO()
    fields = [f for f in rows[0] if f != "curve"]
    w = csv.DictWriter(buf, fieldnames=[*fields, "wall_s"], extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({**r, "wall_s": round(timing[r["algo"]]["wall_s"], 3)})
    atomic_write(out / "results.csv", lambda f: f.write(buf.getvalue().encode()))


CURVE_FIELDS = ("env", "algo", "seed", "test_task", "k", "test_env_steps", "loss", "score")


def write_curves_csv(out: Path, rows: list, curves: dict) -> None:
    """``out/curves.csv``, tidy: one line per run (algorithm, seed, task, k) and evaluation
    point — the test-task env steps so far, the loss and the normalised score. Rows written
    before runs kept their curves contribute nothing."""

    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(CURVE_FIELDS)
    for r in rows:
        steps = curves.get(r["algo"], {}).get("steps", [])
        curve = np.asarray(r.get("curve") or [], np.float32)
        # in float32, as the rows' scores: a run's last point has exactly its row's score
        zero, ref = np.float32(r["zero_action_loss"]), np.float32(r["reference_loss"])
        scores = normalized_score(curve, zero, ref)
        for n, loss, score in zip(steps, r.get("curve") or [], scores.tolist(), strict=False):
            w.writerow([r["env"], r["algo"], r["seed"], r["test_task"], r["k"], n, loss, score])
    atomic_write(out / "curves.csv", lambda f: f.write(buf.getvalue().encode()))
