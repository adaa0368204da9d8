"""Command line: ``python -m experiments.run --algo {expert,airl,meta_airl,policy_meta_airl,
meta_rnn,all} [--env ...] [--preset quick|paper] [--out runs/NAME]``.

With no flags but ``--algo meta_rnn`` it runs PointMassFriction on the quick preset (the env
where a contextual policy can infer the task); other algorithms default to PointMass.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

# On the CPU, one XLA host device per core: every batched stage shards its runs over them
# (metairl_jax/parallel.py). Must be set before jax is imported; an explicit XLA_FLAGS wins.
if "xla_force_host_platform_device_count" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (
        os.environ.get("XLA_FLAGS", "")
        + f" --xla_force_host_platform_device_count={os.cpu_count() or 1}"
    ).strip()


from experiments.results import (  # noqa: E402  (after XLA_FLAGS: imports no jax at import)
    RESULTS_VERSION,
    build_rows,
    machine_info,
    summarize,
    write_results,
)
from experiments.runtime import quiet as _quiet  # noqa: E402


class RunError(RuntimeError):
    """The run cannot go on (NaN, interrupted state); results so far are kept."""


class _Stop:
    """SIGINT/SIGTERM that cannot be lost. Python raises ``KeyboardInterrupt`` wherever the
    main thread happens to be, and where that is a garbage-collector or ``__del__`` callback
    (jax registers one) the exception is printed and dropped, so the run went on until
    ``timeout -k`` killed it (benchmarks/results/gpu/README.md). The handler also records the
    signal, and ``check()`` raises again at the run's safe points: between meta-training
    chunks, adaptation blocks and algorithms."""

    signum: int | None = None

    @classmethod
    def handler(cls, signum, frame):
        cls.signum = signum
        raise KeyboardInterrupt

    @classmethod
    def check(cls) -> None:
        if cls.signum is not None:
            raise KeyboardInterrupt

    @classmethod
    def install(cls) -> dict:
        """Installs the handler (main thread only); returns the handlers it replaced."""
        cls.signum = None
        if threading.current_thread() is not threading.main_thread():
            return {}
        sigs = (signal.SIGINT, signal.SIGTERM)
        return {s: signal.signal(s, cls.handler) for s in sigs}


def build_parser() -> argparse.ArgumentParser:
    from experiments.pipeline import ALGO_CHOICES

    p = argparse.ArgumentParser(
        prog="python -m experiments.run",
        description="Meta-IRL experiments: expert demos, meta-training, k-shot adaptation, "
        "reoptimisation; results.json/csv, figure and tables in the run folder.",
    )
    p.add_argument(
        "--algo",
        default="meta_rnn",
        help=f"what to run: {', '.join(ALGO_CHOICES)} (all = the four meta-IRL "
        "algorithms; expert = PPO experts and demos only), or a comma-separated subset of "
        "the four, e.g. airl,meta_rnn. Default: meta_rnn",
    )
    p.add_argument(
        "--env",
        default=None,
        help="environment (point_mass, point_mass_friction, half_cheetah_vel, "
        "ant_vel). Default: point_mass_friction for meta_rnn, else point_mass",
    )
    p.add_argument(
        "--preset",
        default="quick",
        help="budget preset: quick (minutes on a laptop CPU; PointMass envs), paper (the "
        "paper's budgets) or gpu (MuJoCo envs sized for one GPU). Default quick",
    )
    p.add_argument(
        "--out",
        default=None,
        help="run folder (default runs/ALGO-ENV-PRESET); refused if it holds a run, "
        "unless --overwrite",
    )
    p.add_argument(
        "--seeds",
        type=int,
        default=None,
        help="learning seeds, run as one vmapped axis (default: the preset's, 5)",
    )
    p.add_argument(
        "--tasks",
        type=int,
        default=None,
        help="training tasks (for --algo expert: tasks to train experts on)",
    )
    p.add_argument(
        "--test-tasks",
        type=int,
        default=None,
        help="held-out test tasks (default: the preset's; 0 with --algo expert)",
    )
    p.add_argument(
        "--val-tasks",
        type=int,
        default=None,
        help="validation tasks, drawn from their own data stream (default: the preset's)",
    )
    p.add_argument(
        "--split",
        choices=("test", "validation"),
        default=None,
        help="adapt on the test tasks (default) or on the validation tasks: choose every "
        "hyperparameter with --split validation, report --split test (docs/protocol.md)",
    )
    p.add_argument(
        "--shots",
        default=None,
        help="comma-separated k values: expert demos available on a test task, e.g. 1,2,4,8",
    )
    p.add_argument(
        "--demos",
        default=None,
        help="an integer: expert demos per training task (with --algo expert: per "
        "task); or a PATH to a demo set (PATH.npz + PATH.json) to use instead of "
        "training experts",
    )
    p.add_argument(
        "--experts",
        default=None,
        metavar="RUN_DIR",
        help="reuse the PPO experts saved in RUN_DIR (by --algo expert or any run that trained "
        "them; same env, tasks, data seed and expert config) instead of training them: demos "
        "are rolled out again, as many as this run needs",
    )
    p.add_argument(
        "--data-seed",
        type=int,
        default=None,
        help="seed of the task sets, experts and demos (shared by all algorithms)",
    )
    p.add_argument(
        "--friction-range",
        default=None,
        help="point_mass_friction: κ range LOW,HIGH with 0 < LOW <= HIGH <= 1",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override any config field, dotted for nested ones, e.g. "
        "--set meta.inner_iterations=5 --set meta.airl.ppo.lr=1e-3 (repeatable)",
    )
    p.add_argument(
        "--resume",
        default=None,
        metavar="RUN_DIR",
        help="continue the killed run in RUN_DIR with its stored config",
    )
    p.add_argument(
        "--meta-from",
        default=None,
        metavar="RUN_DIR",
        help="start adaptation from the meta-training finished in RUN_DIR (same config but "
        "for test-time fields, e.g. --split validation): meta-train once, adapt on validation "
        "and on test tasks",
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    p.add_argument(
        "--devices",
        type=int,
        default=None,
        help="devices to shard seeds/tasks/runs over (default: all; on the CPU one per core)",
    )
    p.add_argument(
        "--num-processes",
        type=int,
        default=None,
        help="hosts taking part (multi-host; env METAIRL_NUM_PROCESSES): each runs a block "
        "of the seeds, process 0 merges (see experiments/hosts.py)",
    )
    p.add_argument(
        "--process-id", type=int, default=None, help="this host's index (METAIRL_PROCESS_ID)"
    )
    p.add_argument(
        "--coordinator",
        default=None,
        metavar="HOST:PORT",
        help="process 0's address for jax.distributed (METAIRL_COORDINATOR)",
    )
    p.add_argument(
        "--merge-timeout",
        type=float,
        default=7 * 24 * 3600,
        help="seconds process 0 waits for the other hosts before giving up the merge",
    )
    p.add_argument(
        "--tensorboard",
        action="store_true",
        help="also write TensorBoard scalars (losses, env steps/s) to RUN/tensorboard "
        "(needs tensorboardX)",
    )
    p.add_argument("--no-report", action="store_true", help="skip the figure and tables")
    p.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    return p


def _int_list(text: str, name: str) -> tuple[int, ...]:
    from experiments.presets import ConfigError

    try:
        vals = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ConfigError(f"{name} must be comma-separated integers, got {text!r}") from None
    if not vals:
        raise ConfigError(f"{name} is empty")
    return vals


def config_from_args(args):
    """Preset + flags + ``--set`` overrides → (ExperimentConfig, algos, demo path or None)."""
    from experiments.pipeline import ALGO_CHOICES
    from experiments.presets import ALL_ALGOS, ConfigError, apply_sets, preset

    names_given = tuple(a.strip() for a in args.algo.split(","))
    for a in names_given:
        if a not in ALGO_CHOICES:
            raise ConfigError(f"unknown algo {a!r}; valid: {', '.join(ALGO_CHOICES)}")
    if len(names_given) > 1 and ("all" in names_given or "expert" in names_given):
        raise ConfigError("--algo: 'all' and 'expert' cannot be combined with other algorithms")
    if names_given == ("all",):
        algos = ALL_ALGOS
    else:  # in ALL_ALGOS order, so a subset shares the full run's seeds and report order
        algos = tuple(a for a in (*ALL_ALGOS, "expert") if a in names_given)
    env = args.env or ("point_mass_friction" if args.algo == "meta_rnn" else "point_mass")
    from envs import names

    if env not in names():
        raise ConfigError(f"unknown env {env!r}; valid envs: {', '.join(names())}")
    cfg = preset(args.preset, env)
    rep: dict = {}
    if args.seeds is not None:
        rep["seeds"] = args.seeds
    if args.tasks is not None:
        rep["n_train_tasks"] = args.tasks
    if args.test_tasks is not None:
        rep["n_test_tasks"] = args.test_tasks
    elif args.algo == "expert":
        rep["n_test_tasks"] = 0
    if args.val_tasks is not None:
        rep["n_val_tasks"] = args.val_tasks
    if args.split is not None:
        rep["eval_split"] = args.split
    if args.shots is not None:
        rep["shots"] = _int_list(args.shots, "--shots")
        rep["reoptimize_shots"] = tuple(k for k in cfg.reoptimize_shots if k in rep["shots"]) or (
            rep["shots"][0],
        )
    if args.data_seed is not None:
        rep["data_seed"] = args.data_seed
    if args.friction_range is not None:
        lo_hi = args.friction_range.split(",")
        try:
            lo, hi = (float(v) for v in lo_hi)
        except ValueError:
            raise ConfigError(
                f"--friction-range must be LOW,HIGH (two numbers), got {args.friction_range!r}"
            ) from None
        rep["friction_range"] = (lo, hi)
    demo_path = None
    if args.demos is not None:
        try:
            rep["train_demos"] = int(args.demos)
        except ValueError:
            demo_path = args.demos
    cfg = dataclasses.replace(cfg, **rep)
    if args.algo == "expert" and args.shots is None:
        cfg = dataclasses.replace(cfg, shots=(cfg.train_demos,), reoptimize_shots=())
    return apply_sets(cfg, args.set), algos, demo_path


class Scalars:
    """Optional TensorBoard scalars under ``RUN/tensorboard`` (``--tensorboard``)."""

    def __init__(self, path: Path | None = None):
        self.writer = None
        if path is not None:
            from experiments.presets import ConfigError

            try:
                from tensorboardX import SummaryWriter
            except ImportError:
                raise ConfigError(
                    "--tensorboard needs tensorboardX: pip install tensorboardX"
                ) from None
            self.writer = SummaryWriter(str(path))

    def __call__(self, tag: str, value: float, step: int) -> None:
        if self.writer is not None:
            self.writer.add_scalar(tag, float(value), int(step))
            self.writer.flush()


class Log:
    """Lines to stderr and to ``run.log`` in the run folder; ``scalars`` for TensorBoard."""

    def __init__(self, path: Path, scalars: Scalars | None = None):
        self.path = path
        self.f = open(path, "a")  # noqa: SIM115
        self.scalars = scalars or Scalars()

    def __call__(self, msg: str) -> None:
        line = f"[{time.strftime('%H:%M:%S')}] {msg}"
        print(line, file=sys.stderr, flush=True)
        self.f.write(line + "\n")
        self.f.flush()


def prepare_out(args, cfg_json_default: str) -> Path:
    from experiments.presets import ConfigError

    out = Path(args.out or cfg_json_default)
    if out.exists() and any(out.iterdir()):
        if not args.overwrite:
            raise ConfigError(
                f"run folder {out} already holds files; pass --overwrite to replace it or "
                f"--resume {out} to continue it"
            )
        if not (out / "config.json").exists():
            raise ConfigError(
                f"refusing to --overwrite {out}: it holds files but no config.json, so it "
                "is not a run folder; choose another --out"
            )
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def _finite(metrics: dict) -> bool:
    import numpy as np

    return all(bool(np.all(np.isfinite(np.asarray(v)))) for v in metrics.values())


def _bar(total: int, desc: str):
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit="it",
        file=sys.stderr,
        dynamic_ncols=True,
        disable=os.environ.get("METAIRL_NO_BAR") == "1",
    )


def _expert_progress(bar, log: Log, lines: int = 10):
    """Expert-training progress: the bar, TensorBoard scalars, and about ``lines`` lines in
    run.log (iteration, env steps/s of the last chunk, mean batch loss). ``sps`` None: the
    first ``n`` iterations were restored from a checkpoint. The count is kept here: a
    disabled bar (``METAIRL_NO_BAR=1``, as on the device) does not count."""
    total = bar.total
    every = max(1, total // lines)
    state = {"done": 0, "next": every}

    def progress(n, sps, m):
        bar.update(n)
        state["done"] += n
        done = state["done"]
        if sps is None:
            state["next"] = done + every
            log(f"experts: resumed at iteration {done}/{total}, loss {m['loss']:.2f}")
            return
        bar.set_postfix(steps_s=f"{sps:,.0f}", loss=f"{m['loss']:.2f}")
        log.scalars("experts/loss", m["loss"], done)
        if done >= state["next"] or done == total:
            state["next"] = done + every
            log(f"experts: iteration {done}/{total}, {sps:,.0f} env steps/s, loss {m['loss']:.2f}")

    return progress


def run_algo(
    algo, cfg, env, data, out: Path, log: Log, resume: bool, mesh=None, meta_from=None
) -> tuple[list, dict]:
    """Meta-trains (chunked, checkpointed; or restores the meta-training finished in the run
    folder ``meta_from``), adapts and reoptimises one algorithm."""
    import jax
    import numpy as np

    from experiments import pipeline
    from metairl_jax.checkpoint import Checkpointer

    trainer = pipeline.MetaTrainer(algo, cfg, env, data, mesh)
    ms = trainer.init()
    spec = trainer.spec
    m = cfg.meta
    n_chunks = math.ceil(m.meta_iterations / cfg.chunk) if spec.meta_trains else 0
    ckpt = Checkpointer(out / "checkpoints" / algo)
    start = 0
    latest = ckpt.latest_step() if resume else None
    if meta_from is not None and spec.meta_trains:
        ms, start = _restore_meta(Path(meta_from), algo, ms, n_chunks), n_chunks
        log(f"{algo}: meta-training restored from {meta_from}")
    elif latest is not None:
        ms = ckpt.restore(latest, ms)
        start = latest
        log(f"{algo}: resumed meta-training after chunk {start}/{n_chunks}")
    t_meta = time.perf_counter()
    steps_per_chunk_it = pipeline.meta_train_steps(spec, cfg, env) / max(m.meta_iterations, 1)
    bar = _bar(m.meta_iterations, f"{algo} meta-train")
    bar.update(min(start * cfg.chunk, m.meta_iterations))
    for c in range(start, n_chunks):
        _Stop.check()
        n = min(cfg.chunk, m.meta_iterations - c * cfg.chunk)
        t0 = time.perf_counter()
        new_ms, metrics = trainer.run_chunk(ms, c, n)
        metrics = jax.tree.map(np.asarray, metrics)
        dt = time.perf_counter() - t0
        if not _finite(metrics):
            bad = [k for k, v in metrics.items() if not np.all(np.isfinite(v))]
            kept = (
                f"last good checkpoint: chunk {c} in {ckpt.directory}"
                if c > 0
                else "no checkpoint yet"
            )
            done = (
                f"; results of finished algorithms are in {out}/results.json"
                if (out / "results.json").exists()
                else ""
            )
            raise RunError(
                f"{algo}: NaN/inf in {', '.join(bad)} during meta-iterations "
                f"{c * cfg.chunk}-{c * cfg.chunk + n}; {kept}{done} (lower the learning "
                "rates, e.g. --set meta.airl.ppo.lr=...)"
            )
        ms = new_ms
        ckpt.save(c + 1, ms)
        sps = n * steps_per_chunk_it * cfg.seeds / dt
        loss, dl = float(metrics["loss"][:, -1].mean()), float(metrics["disc_loss"][:, -1].mean())
        bar.set_postfix(steps_s=f"{sps:,.0f}", loss=f"{loss:.2f}", disc=f"{dl:.3f}")
        bar.update(n)
        it = min((c + 1) * cfg.chunk, m.meta_iterations)
        for tag, v in (("loss", loss), ("disc_loss", dl), ("env_steps_s", sps)):
            log.scalars(f"{algo}/meta_train/{tag}", v, it)
        log_fn = log if (c + 1) % max(1, n_chunks // 10) == 0 or c + 1 == n_chunks else None
        if log_fn:
            log_fn(
                f"{algo} meta-iter {min((c + 1) * cfg.chunk, m.meta_iterations)}/"
                f"{m.meta_iterations}: loss {loss:.3f} disc_loss {dl:.3f} "
                f"env steps/s {sps:,.0f}"
            )
    bar.close()
    ckpt.close()
    meta_s = time.perf_counter() - t_meta
    from metairl_jax import algorithms

    n_adapt = algorithms.adapt_iterations(spec, m, env)
    adapt_steps = n_adapt * algorithms.airl_config_for(spec, m).steps_per_iteration(env)
    n_runs = cfg.seeds * cfg.n_eval_tasks * len(cfg.shots)
    log(f"{algo}: adapting {n_runs} runs (seeds × test tasks × k) × {adapt_steps:,} steps")
    t0 = time.perf_counter()
    abar = _bar(0, f"{algo} adapt")

    restored = [0]  # blocks restored from the adaptation checkpoint (not timed here)

    def adapt_progress(j, n, sps, loss):
        _Stop.check()
        abar.total = n
        if sps is None:
            restored[0] = j
            abar.update(j)
            log(f"{algo}: resumed adaptation after block {j}/{n} (mean loss {loss:.2f})")
            return
        abar.set_postfix(steps_s=f"{sps:,.0f}", loss=f"{loss:.2f}")
        abar.update(1)
        log.scalars(f"{algo}/adapt/loss", loss, j)
        log.scalars(f"{algo}/adapt/env_steps_s", sps, j)

    states, res = pipeline.adapt_all(
        algo, cfg, env, data, ms, mesh, adapt_progress, pipeline.adapt_ckpt(out, algo)
    )
    abar.close()
    res = jax.tree.map(np.asarray, res)
    adapt_s = time.perf_counter() - t0
    n_blocks = n_adapt // m.eval_every
    timed = n_runs * adapt_steps * (n_blocks - restored[0]) / n_blocks  # this process's steps
    log(f"{algo}: adapted in {adapt_s:.1f}s ({timed / adapt_s:,.0f} env steps/s)")
    reopt = None
    reopt_s = 0.0
    if cfg.reoptimize and cfg.reoptimize_shots:
        t0 = time.perf_counter()
        reopt = pipeline.reoptimize_all(algo, cfg, env, data, states, mesh)
        reopt_s = time.perf_counter() - t0
        log(f"{algo}: reoptimised PPO on learned rewards in {reopt_s:.1f}s")
    rows = build_rows(
        algo,
        cfg,
        env,
        data,
        res,
        reopt,
        meta_steps=pipeline.meta_train_steps(spec, cfg, env),
        adapt_steps=adapt_steps,
    )
    # the times and env steps of this process: a resumed run does not count what it restored
    meta_steps = cfg.seeds * pipeline.meta_train_steps(spec, cfg, env)
    timing = {
        "meta_train_s": meta_s,
        "adapt_s": adapt_s,
        "reopt_s": reopt_s,
        "wall_s": meta_s + adapt_s + reopt_s,
        "env_steps": round(meta_steps * (n_chunks - start) / max(n_chunks, 1) + timed),
    }
    if start or restored[0]:
        timing["resumed_after"] = {"meta_chunk": start, "adapt_block": restored[0]}
    curves = {
        "steps": res["curve_steps"][0, 0, 0].tolist(),
        "loss": {
            str(k): res["curve"][:, :, i].mean(axis=(0, 1)).tolist()
            for i, k in enumerate(cfg.shots)
        },
    }
    return rows, {"timing": timing, "curves": curves}


def _restore_meta(src: Path, algo: str, like, n_chunks: int):
    """The final meta-state of ``algo`` in the run folder ``src``."""
    from experiments.presets import ConfigError
    from metairl_jax.checkpoint import Checkpointer

    ckpt = Checkpointer(src / "checkpoints" / algo)
    last = ckpt.latest_step()
    if last != n_chunks:
        ckpt.close()
        got = "none" if last is None else f"{last}/{n_chunks}"
        raise ConfigError(
            f"--meta-from {src}: {algo} has not finished meta-training there "
            f"(checkpoint {got}); finish it with --resume {src}"
        )
    try:
        return ckpt.restore(last, like)
    finally:
        ckpt.close()


def meta_source(path: str, cfg, algos) -> str:
    """Checks that the run folder ``path`` meta-trained ``algos`` under this config (test-time
    fields aside) and returns it."""
    from experiments import pipeline
    from experiments.presets import ConfigError, from_dict

    try:
        stored = json.loads((Path(path) / "config.json").read_text())
        other, other_algos = from_dict(stored["config"]), stored["algos"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as e:
        raise ConfigError(f"--meta-from {path}: not a readable run folder ({e})") from None
    missing = [a for a in algos if a not in other_algos]
    if missing:
        raise ConfigError(f"--meta-from {path}: it did not run {', '.join(missing)}")
    diff = pipeline.meta_training_differences(cfg, other)
    if diff:
        raise ConfigError(
            f"--meta-from {path}: its meta-training config differs in {', '.join(diff[:6])}"
            + (" …" if len(diff) > 6 else "")
        )
    return str(path)


def ground_truth_reopt(cfg, env, data, out: Path, log, mesh=None) -> None:
    """Table 1's ground-truth row (``pipeline.reoptimize_ground_truth``), computed once per
    run folder into ``reopt_ground_truth.json`` (kept on resume)."""

    from experiments import pipeline
    from metairl_jax.fileio import atomic_write_json

    path = out / "reopt_ground_truth.json"
    if path.exists():
        return
    t0 = time.perf_counter()
    loss = pipeline.reoptimize_ground_truth(cfg, env, data, mesh)
    per_seed = loss.mean(1)
    atomic_write_json(
        path,
        {
            "loss": loss.tolist(),
            "mean": float(per_seed.mean()),
            "std": float(per_seed.std()),
            "best": float(per_seed.min()),
            "iterations": cfg.reopt.iterations,
        },
    )
    log(
        f"ground truth: fresh PPO on the true reward ({cfg.reopt.iterations} iterations) loss "
        f"{per_seed.mean():.2f} ± {per_seed.std():.2f} in {time.perf_counter() - t0:.1f}s"
    )


def _expert_rows(cfg, columns: dict, *, final, score, tries, zero, ref) -> list[dict]:
    """``--algo expert``'s results rows: per task its parameters (``columns``), references,
    and per seed the expert's loss and score (and each restart's loss)."""
    return [
        {
            "task": i,
            **{k: v[i] for k, v in columns.items()},
            "optimal_loss": float(ref[i]),
            "zero_action_loss": float(zero[i]),
            "expert_loss": [float(x) for x in final[:, i]],
            "normalized_score": [float(x) for x in score[:, i]],
            **(
                {"restart_losses": [[float(x) for x in r] for r in tries[:, :, i]]}
                if cfg.expert.restarts > 1
                else {}
            ),
        }
        for i in range(cfg.n_tasks)
    ]


def run_expert_only(cfg, env, out: Path, log: Log, mesh=None) -> None:
    """``--algo expert``: experts for seeds × tasks in one jitted call, demos, results.json."""
    import numpy as np

    from experiments import pipeline
    from metairl_jax.demos import save_demos, task_dict
    from metairl_jax.evaluate import normalized_score
    from metairl_jax.fileio import atomic_write_json

    tasks = pipeline.sample_all_tasks(cfg, env)
    bar = _bar(cfg.expert.iterations, f"experts ({cfg.seeds} seeds × {cfg.n_tasks} tasks)")
    shown, restored = _expert_progress(bar, log), {"n": 0}

    def progress(n, sps, m):
        if sps is None:  # iterations restored from a checkpoint: not timed in this process
            restored["n"] = n
        shown(n, sps, m)

    t0 = time.perf_counter()
    states, final, curves, tries = pipeline.train_best_experts(
        cfg, env, tasks, pipeline.seed_keys(cfg, 10), progress, mesh, pipeline.expert_ckpt(out)
    )
    bar.close()
    wall = time.perf_counter() - t0
    zero, ref = pipeline.reference_losses(env, tasks, final.min(0))
    experts = pipeline._take(states, 0).policy  # seed 0's experts give the demos
    pipeline.save_experts(out, cfg, experts, final[0], tries[0])
    demos = pipeline.expert_demos(
        cfg,
        env,
        experts,
        tasks,
        cfg.demos_per_task,
        pipeline.data_key(cfg, 2),
        mesh,
    )
    save_demos(out / "demos", demos, pipeline.demo_meta(cfg, env, tasks, final[0], zero, ref))
    score = normalized_score(final, zero[None], ref[None])
    per_task = _expert_rows(
        cfg, task_dict(tasks), final=final, score=score, tries=tries, zero=zero, ref=ref
    )
    from experiments.presets import to_dict

    iterations = cfg.expert.iterations - restored["n"]  # trained (and timed) in this process
    steps = (
        cfg.seeds
        * cfg.expert.restarts
        * cfg.n_tasks
        * iterations
        * cfg.expert.steps_per_iteration(env)
    )
    atomic_write_json(
        out / "results.json",
        {
            "format_version": RESULTS_VERSION,
            "env": cfg.env,
            "algos": ["expert"],
            "config": to_dict(cfg),
            "experts": per_task,
            "summary": {"min_score": float(score.min()), "mean_score": float(score.mean())},
            "loss_curve": np.asarray(curves).mean(axis=(0, 1)).tolist(),
        },
    )
    atomic_write_json(
        out / "timing.json",
        {
            "machine": machine_info(),
            "wall_s": wall,
            "env_steps": steps,
            "steps_per_s": steps / wall,
            "resumed_at_iteration": restored["n"],
        },
    )
    log(
        f"experts: {cfg.seeds} seeds × {cfg.n_tasks} tasks in {wall:.1f}s "
        f"({steps / wall:,.0f} env steps/s); {pipeline.expert_quality(env, final, zero, ref)}; "
        f"demos in {out / 'demos.npz'}"
    )


def run(args) -> int:
    _quiet()
    from experiments import pipeline
    from experiments.presets import ConfigError, from_dict, to_dict
    from metairl_jax.fileio import atomic_write_json

    resume = args.resume is not None
    if resume:
        out = Path(args.resume)
        cfg_path = out / "config.json"
        if not cfg_path.is_file():
            raise ConfigError(f"--resume {out}: no config.json there (not a run folder)")
        try:
            stored = json.loads(cfg_path.read_text())
            cfg = from_dict(stored["config"])
            algos = tuple(stored["algos"])
            demo_path = stored.get("demos")
            experts_path = stored.get("experts")
            meta_from = stored.get("meta_from")
        except (json.JSONDecodeError, KeyError, TypeError) as e:
            raise ConfigError(f"--resume {out}: config.json is unreadable ({e})") from None
    else:
        cfg, algos, demo_path = config_from_args(args)
        experts_path = args.experts
        if experts_path is not None and demo_path is not None:
            raise ConfigError("--experts and --demos PATH exclude each other (both give demos)")
        if experts_path is not None and algos == ("expert",):
            raise ConfigError("--experts reuses trained experts; --algo expert trains them")
        meta_from = args.meta_from and meta_source(args.meta_from, cfg, algos)
    from experiments import hosts as hosts_mod

    hosts = hosts_mod.Hosts() if resume else hosts_mod.from_args(args)
    if hosts.multi:
        if algos == ("expert",):
            raise ConfigError("--algo expert runs on one host; multi-host runs the meta-IRL algos")
        first, count = hosts_mod.seed_block(cfg.seeds, hosts.num_processes, hosts.process_id)
        cfg = dataclasses.replace(cfg, seeds=count, first_seed=cfg.first_seed + first)
        # before anything touches a jax backend (building an MJX env does)
        hosts_mod.initialize(hosts)
    pipeline.validate(cfg, algos)
    try:
        env = pipeline.build_env(cfg)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    pipeline.check_budget_divisible(cfg, env)
    budget_notes = pipeline.check_adaptation_budget(cfg, env, algos)
    # A user's demo file is checked before anything is written or compiled.
    data = pipeline.read_data(cfg, env, demo_path) if demo_path is not None else None
    experts = None if experts_path is None else pipeline.load_experts(cfg, env, experts_path)
    if not resume:
        default = f"runs/{args.algo.replace(',', '+')}-{cfg.env}-{cfg.preset}"
        top = Path(args.out or default)
        if hosts.multi:  # each host writes a complete run folder of its seeds
            args.out = str(hosts_mod.host_dir(top, hosts.process_id))
        out = prepare_out(args, default)
        atomic_write_json(
            out / "config.json",
            {
                "config": to_dict(cfg),
                "algos": list(algos),
                "demos": demo_path,
                "experts": experts_path,
                "meta_from": meta_from,
            },
        )
    from metairl_jax.parallel import make_mesh

    try:
        mesh = make_mesh(getattr(args, "devices", None))
    except ValueError as e:
        raise ConfigError(str(e)) from None
    log = Log(out / "run.log", Scalars(out / "tensorboard" if args.tensorboard else None))
    log(
        f"run folder {out}: algos {', '.join(algos)} on {cfg.env} ({cfg.preset} preset), "
        f"{cfg.seeds} seeds, {mesh.size} {mesh.devices.flat[0].platform} device(s)"
    )
    for note in budget_notes:
        log(note)
    if algos == ("expert",):
        run_expert_only(cfg, env, out, log, mesh)
        if not args.no_report:
            from experiments import report

            report.build(out)
            log(f"report: {out / 'experts.md'}, {out / 'experts.png'}")
        return 0
    t_data = time.perf_counter()
    if data is not None:
        log(f"demos read from {demo_path}")
    elif resume and (out / "demos.npz").exists():
        data = pipeline.read_data(cfg, env, str(out / "demos"))
        log("demos reloaded from the run folder")
    elif experts is not None:
        log(f"experts restored from {experts_path}; rolling out demos")
        data = pipeline.make_data(cfg, env, out, None, log, mesh, experts)
    else:
        bar = _bar(cfg.expert.iterations, f"experts ({cfg.n_tasks} tasks)")
        data = pipeline.make_data(cfg, env, out, _expert_progress(bar, log), log, mesh)
        bar.close()
    data_s = time.perf_counter() - t_data
    if cfg.reoptimize and cfg.reoptimize_shots:
        ground_truth_reopt(cfg, env, data, out, log, mesh)
    rows, extras = [], {}
    if resume and (out / "results.json").exists():
        prev = json.loads((out / "results.json").read_text())
        rows = prev["rows"]
        prev_timing = json.loads((out / "timing.json").read_text())["algos"]
        extras = {a: {"curves": prev["curves"][a], "timing": prev_timing[a]} for a in prev["algos"]}
    for algo in algos:
        _Stop.check()
        if algo in extras:
            log(f"{algo}: already finished, kept")
            continue
        algo_rows, extra = run_algo(algo, cfg, env, data, out, log, resume, mesh, meta_from)
        rows += algo_rows
        extras[algo] = extra
        write_results(out, cfg, tuple(extras), data, rows, extras, {"data_s": data_s})
        s = summarize(algo_rows, cfg)[algo]
        log(
            f"{algo}: "
            + ", ".join(
                f"k={k} loss {v['loss']['mean']:.2f}±{v['loss']['std']:.2f} "
                f"score {v['score']['mean']:.3f} (best {v['score']['best']:.3f})"
                for k, v in s.items()
            )
        )
    if not args.no_report:
        from experiments import report

        report.build(out)
        log(f"report: {out / 'report.md'}, {out / 'figure3.png'}, {out / 'table1.md'}")
    log(f"done: {out / 'results.json'}")
    if hosts.multi:
        hosts_mod.mark_done(top, hosts.process_id)
        if hosts.process_id == 0:
            log(f"waiting for {hosts.num_processes - 1} other host(s) to finish")
            hosts_mod.wait_for(top, hosts.num_processes, args.merge_timeout)
            hosts_mod.merge(top, report=not args.no_report)
            log(f"merged {hosts.num_processes} hosts into {top / 'results.json'}")
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from experiments.presets import ConfigError
    from metairl_jax.checkpoint import CheckpointError
    from metairl_jax.demos import DemoFileError

    previous = _Stop.install()
    try:
        return run(args)
    except (ConfigError, DemoFileError, CheckpointError, RunError) as e:
        if args.debug:
            raise
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        term = _Stop.signum == signal.SIGTERM
        print(
            f"{'terminated (SIGTERM)' if term else 'interrupted'}: finished results and "
            f"checkpoints are kept; continue with --resume {args.resume or args.out or 'RUN_DIR'}",
            file=sys.stderr,
        )
        return 143 if term else 130
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)


if __name__ == "__main__":
    sys.exit(main())
