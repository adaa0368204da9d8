"""A run, end to end, from Python: experts (or a demo file), then per algorithm meta-training,
k-shot adaptation on the test (or validation) tasks and the reoptimisation of Table 1, each a
checkpointed ``Stage``; results, timings and the report in one run folder.

``experiments/run.py`` only turns command-line flags into the arguments of
``run_experiment``; a script can call it directly:

    from experiments.experiment import run_experiment
    from metairl_jax.protocol import preset
    run_experiment(preset("quick", "point_mass"), ("airl",), "runs/airl-pm")
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path

import jax
import numpy as np

from metairl_jax import algorithms, protocol
from metairl_jax.checkpoint import Checkpointer
from metairl_jax.checks import MissingDependency
from metairl_jax.demos import save_demos, task_dict
from metairl_jax.evaluate import normalized_score
from metairl_jax.fileio import atomic_write_json
from metairl_jax.parallel import make_mesh
from metairl_jax.protocol import ConfigError, ExperimentConfig, from_dict, to_dict
from metairl_jax.protocol.stage import Stop, has_checkpoint

from . import common, pipeline, report
from . import hosts as hosts_mod
from .progress import (
    ContextProgress,
    Log,
    Scalars,
    bar,
    check_sinks,
    expert_progress,
)
from .results import (
    RESULTS_VERSION,
    build_rows,
    git_revision,
    machine_info,
    package_versions,
    summarize,
    write_results,
)
from .rundir import RunDir
from .stats import sample_std


class RunError(RuntimeError):
    """The run cannot go on (NaN, interrupted state); results so far are kept."""


@dataclasses.dataclass(frozen=True)
class Sources:
    """Where a run's demos and meta-training come from instead of its own work."""

    demos: str | None = None  # a demo set (PATH.npz + PATH.json) instead of experts
    experts: str | None = None  # a run folder whose trained experts roll out the demos
    meta_from: str | None = None  # a run folder whose finished meta-training is reused


@dataclasses.dataclass(frozen=True)
class Context:
    """What every stage of one run folder shares."""

    cfg: ExperimentConfig
    env: object
    out: Path
    log: Log
    mesh: object = None


def meta_train(ctx: Context, spec, data, meta_from: str | None = None):
    """Reptile meta-training of ``spec`` (``protocol.meta_train_all``: a checkpoint after each
    chunk of ``cfg.chunk`` meta-iterations) with its progress, or the final meta-state of the
    run folder ``meta_from``.

    Returns ``(meta_state, chunks restored, seconds, the fraction of the training tasks'
    single-task AIRL for r̂ that this process ran)``.
    """
    cfg, env, out, log, algo, m = ctx.cfg, ctx.env, ctx.out, ctx.log, spec.name, ctx.cfg.meta
    n_chunks = protocol.meta_chunks(spec, cfg)
    if meta_from is not None and spec.meta_trains:
        log(f"{algo}: meta-training restored from {meta_from}")
        like = protocol.MetaTrainer(spec, cfg, env, data, ctx.mesh).like()
        return _restore_meta(Path(meta_from), algo, like, n_chunks), n_chunks, 0.0, 0.0
    ckpt_dir = out / "checkpoints" / algo  # a new run folder has none: resume is implied
    t0 = time.perf_counter()
    context = ContextProgress(log, f"{algo} single-task AIRL (training tasks)")
    steps = pipeline.budget(spec, cfg, env).context_run
    if steps and not has_checkpoint(ckpt_dir):
        log(
            f"{algo}: single-task AIRL on each of {cfg.n_train_tasks} training tasks "
            f"({steps:,} steps each, {cfg.seeds} seeds) for the frozen r̂"
        )
    steps_per_it = pipeline.budget(spec, cfg, env).inner / max(m.meta_iterations, 1)
    shown = bar(m.meta_iterations, f"{algo} meta-train")

    def check(c, n, metrics):
        if _finite(metrics):
            return
        bad = [k for k, v in metrics.items() if not np.all(np.isfinite(v))]
        kept = f"last good checkpoint: chunk {c} in {ckpt_dir}" if c > 0 else "no checkpoint yet"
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

    def progress(c, info, dt):
        it = min(c * cfg.chunk, m.meta_iterations)
        if dt is None:
            shown.update(it)
            log(f"{algo}: resumed meta-training after chunk {c}/{n_chunks}")
            return
        n, metrics = info
        loss, dl = float(metrics["loss"][:, -1].mean()), float(metrics["disc_loss"][:, -1].mean())
        sps = n * steps_per_it * cfg.seeds / dt
        shown.set_postfix(steps_s=f"{sps:,.0f}", loss=f"{loss:.2f}", disc=f"{dl:.3f}")
        shown.update(n)
        for tag, v in (("loss", loss), ("disc_loss", dl), ("env_steps_s", sps)):
            log.scalars(f"{algo}/meta_train/{tag}", v, it)
        if c == 1 or c % max(1, n_chunks // 10) == 0 or c == n_chunks:  # the first: its compile
            log(
                f"{algo} meta-iter {it}/{m.meta_iterations}: loss {loss:.3f} "
                f"disc_loss {dl:.3f} env steps/s {sps:,.0f}"
            )

    ms, restored = protocol.meta_train_all(
        spec,
        cfg,
        env,
        data,
        mesh=ctx.mesh,
        progress=progress,
        ckpt_dir=ckpt_dir,
        context_progress=context,
        context_ckpt_dir=pipeline.context_ckpt(out, algo, "train"),
        check=check,
        init_progress=lambda s: log(
            f"{algo}: initial meta-state (with any pretraining) in {s:.1f}s"
        ),
    )
    shown.close()
    return ms, restored, time.perf_counter() - t0, context.ran()


def _finite(metrics: dict) -> bool:
    return all(bool(np.all(np.isfinite(np.asarray(v)))) for v in metrics.values())


def adapt(ctx: Context, spec, data, ms):
    """k-shot adaptation of every seed × evaluation task × k (``protocol.adapt_all``), with its
    progress; returns ``(states, results, blocks restored, env steps timed, seconds)``."""
    cfg, env, log, algo = ctx.cfg, ctx.env, ctx.log, spec.name
    budget = pipeline.budget(spec, cfg, env)
    adapt_steps = budget.adapt
    n_runs = cfg.seeds * cfg.n_eval_tasks * len(cfg.shots)
    log(f"{algo}: adapting {n_runs} runs (seeds × test tasks × k) × {adapt_steps:,} steps")
    t0 = time.perf_counter()
    shown = bar(0, f"{algo} adapt")
    restored = [0]  # blocks restored from the adaptation checkpoint (not timed here)

    def progress(j, n, sps, loss):
        shown.total = n
        if sps is None:
            restored[0] = j
            shown.update(j)
            log(f"{algo}: resumed adaptation after block {j}/{n} (mean loss {loss:.2f})")
            return
        shown.set_postfix(steps_s=f"{sps:,.0f}", loss=f"{loss:.2f}")
        shown.update(1)
        log.scalars(f"{algo}/adapt/loss", loss, j)
        log.scalars(f"{algo}/adapt/env_steps_s", sps, j)
        if j % max(1, n // 10) == 0 or j == n:  # run.log shows progress where no bar does
            log(f"{algo} adapt block {j}/{n}: mean loss {loss:.2f}, env steps/s {sps:,.0f}")

    context = ContextProgress(log, f"{algo} single-task AIRL (k demos)")
    states, res = protocol.adapt_all(
        spec,
        cfg,
        env,
        data,
        ms,
        mesh=ctx.mesh,
        progress=progress,
        ckpt_dir=pipeline.adapt_ckpt(ctx.out, algo),
        context_progress=context,
        context_ckpt_dir=pipeline.context_ckpt(ctx.out, algo, "adapt"),
        log=log,
    )
    shown.close()
    res = jax.tree.map(np.asarray, res)
    adapt_s = time.perf_counter() - t0
    n_blocks, block_steps = budget.adapt_blocks, budget.adapt - budget.context_run
    # this process's steps: the blocks and single-task AIRL iterations not restored
    timed = n_runs * (
        budget.context_run * context.ran() + block_steps * (n_blocks - restored[0]) / n_blocks
    )
    if timed:
        log(f"{algo}: adapted in {adapt_s:.1f}s ({timed / adapt_s:,.0f} env steps/s)")
    else:  # every block restored: the time is the restore's, and no step ran to rate
        log(f"{algo}: adaptation restored whole in {adapt_s:.1f}s")
    return states, res, restored[0], timed, adapt_s, adapt_steps


def _reopt_report(log, label: str, reward: str = "the learned rewards"):
    """Table 1's reoptimisation in the log: the PPO iterations done after each block, and
    where a checkpoint was resumed."""

    def report(done, n_it, restored):
        how = "resumed after" if restored else "reoptimisation:"
        log(f"{label} {how} {done}/{n_it} PPO iterations on {reward}")

    return report


def run_algo(ctx: Context, spec, data, meta_from: str | None = None):
    """Meta-trains (or restores from ``meta_from``), adapts and reoptimises one algorithm;
    returns its results rows and ``{"timing", "curves"}``."""
    cfg, env, algo = ctx.cfg, ctx.env, spec.name
    ms, start, meta_s, context_run = meta_train(ctx, spec, data, meta_from)
    states, res, restored, timed, adapt_s, adapt_steps = adapt(ctx, spec, data, ms)
    reopt, reopt_s = None, 0.0
    if cfg.reoptimize and cfg.reoptimize_shots:
        t0 = time.perf_counter()
        reopt = protocol.reoptimize_all(
            spec, cfg, env, data, states, ctx.mesh,
            ckpt_dir=pipeline.reopt_ckpt(ctx.out, algo), progress=_reopt_report(ctx.log, algo),
        )  # fmt: skip
        reopt_s = time.perf_counter() - t0
        ctx.log(f"{algo}: reoptimised PPO on learned rewards in {reopt_s:.1f}s")
    t0 = time.perf_counter()
    epic = protocol.epic_all(spec, cfg, env, data, states, ctx.mesh)
    if epic is not None:
        ctx.log(f"{algo}: EPIC distances to the true reward in {time.perf_counter() - t0:.1f}s")
    budget = pipeline.budget(spec, cfg, env)
    meta_steps = budget.meta_train
    rows = build_rows(
        algo, cfg, env, data, res, reopt, meta_steps=meta_steps, adapt_steps=adapt_steps, epic=epic
    )
    n_chunks = protocol.meta_chunks(spec, cfg)
    # the times and env steps of this process: a resumed run does not count what it restored
    inner = budget.inner * (n_chunks - start) / max(n_chunks, 1)
    this_meta = inner + budget.context_train * context_run
    timing = {
        "meta_train_s": meta_s,
        "adapt_s": adapt_s,
        "reopt_s": reopt_s,
        "wall_s": meta_s + adapt_s + reopt_s,
        "env_steps": round(cfg.seeds * this_meta + timed),
    }
    if start or restored:
        timing["resumed_after"] = {"meta_chunk": start, "adapt_block": restored}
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

    try:
        stored = RunDir(Path(path)).stored()
    except ConfigError as e:
        raise ConfigError(f"--meta-from: not a readable run folder ({e})") from None
    other, other_algos = from_dict(stored["config"]), stored["algos"]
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


def ground_truth_reopt(ctx: Context, data, shared: Path | None = None) -> None:
    """Table 1's ground-truth row (``protocol.reoptimize_ground_truth``), computed once per
    run folder into ``reopt_ground_truth.json`` (kept on resume), and once for every run on
    the same experts where ``shared`` is their common folder (``common``)."""
    path = ctx.out / common.GROUND_TRUTH
    if path.exists():
        return
    with common.locked(shared) as ok:
        if ok and common.take(shared, ctx.out, common.GROUND_TRUTH):
            ctx.log(f"ground truth: taken from {shared} (one fresh PPO for every run there)")
            return
        _ground_truth_here(ctx, data, path)
        if ok:
            common.give(ctx.out, shared, common.GROUND_TRUTH)


def _ground_truth_here(ctx: Context, data, path: Path) -> None:
    cfg = ctx.cfg
    t0 = time.perf_counter()
    loss = protocol.reoptimize_ground_truth(
        cfg, ctx.env, data, ctx.mesh, ckpt_dir=pipeline.reopt_ckpt(ctx.out, "ground_truth"),
        progress=_reopt_report(ctx.log, "ground truth:", "the true reward"),
    )  # fmt: skip
    per_seed = loss.mean(1)
    atomic_write_json(
        path,
        {
            "loss": loss.tolist(),
            "mean": float(per_seed.mean()),
            "std": sample_std(per_seed),
            "best": float(per_seed.min()),
            "iterations": cfg.reopt.iterations,
        },
    )
    ctx.log(
        f"ground truth: fresh PPO on the true reward ({cfg.reopt.iterations} iterations) loss "
        f"{per_seed.mean():.2f} ± {sample_std(per_seed):.2f} in {time.perf_counter() - t0:.1f}s"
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


def run_expert_only(ctx: Context) -> None:
    """``--algo expert``: experts for seeds × tasks in one jitted call, demos, results.json."""
    cfg, env, out, log, mesh = ctx.cfg, ctx.env, ctx.out, ctx.log, ctx.mesh
    tasks = protocol.sample_all_tasks(cfg, env)
    shown_bar = bar(cfg.expert.iterations, f"experts ({cfg.seeds} seeds × {cfg.n_tasks} tasks)")
    shown, restored = expert_progress(shown_bar, log), {"n": 0}

    def progress(n, sps, m):
        if sps is None:  # iterations restored from a checkpoint: not timed in this process
            restored["n"] = n
        shown(n, sps, m)

    t0 = time.perf_counter()
    states, final, curves, tries = protocol.train_best_experts(
        cfg,
        env,
        tasks,
        protocol.seed_keys(cfg, 10),
        progress=progress,
        mesh=mesh,
        ckpt_dir=pipeline.expert_ckpt(out),
    )
    shown_bar.close()
    wall = time.perf_counter() - t0
    zero, ref = protocol.reference_losses(env, tasks, final.min(0))
    experts = protocol.take(states, 0).policy  # seed 0's experts give the demos
    pipeline.save_experts(out, cfg, experts, final[0], tries[0])
    demos = protocol.expert_demos(
        cfg,
        env,
        experts,
        tasks,
        cfg.demos_per_task,
        protocol.data_key(cfg, 2),
        mesh=mesh,
    )
    save_demos(out / "demos", demos, protocol.demo_meta(cfg, env, tasks, final[0], zero, ref))
    score = normalized_score(final, zero[None], ref[None])
    per_task = _expert_rows(
        cfg, task_dict(tasks), final=final, score=score, tries=tries, zero=zero, ref=ref
    )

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
        f"({steps / wall:,.0f} env steps/s); {protocol.expert_quality(env, final, zero, ref)}; "
        f"demos in {out / 'demos.npz'}"
    )


def wandb_run_id(folder: Path) -> str:
    """A W&B run id that a resume of the same run folder finds again."""

    return hashlib.sha1(str(Path(folder).resolve()).encode()).hexdigest()[:16]


def _check_sources(cfg, algos, sources: Sources) -> Sources:
    if sources.experts is not None and sources.demos is not None:
        raise ConfigError("--experts and --demos PATH exclude each other (both give demos)")
    if sources.experts is not None and algos == ("expert",):
        raise ConfigError("--experts reuses trained experts; --algo expert trains them")
    if sources.meta_from is not None:
        meta_source(sources.meta_from, cfg, algos)
    return sources


def _load_data(ctx: Context, sources: Sources, data, experts, resume: bool):
    cfg, env, out, log = ctx.cfg, ctx.env, ctx.out, ctx.log
    if data is not None:
        log(f"demos read from {sources.demos}")
        return data
    if resume and (out / "demos.npz").exists():
        log("demos reloaded from the run folder")
        return pipeline.read_data(cfg, env, str(out / "demos"))
    if experts is not None:
        before = _demo_digests(out) if resume else {}
        data = _demos_from_experts(ctx, sources, experts)
        _check_same_demos(ctx, before)
        return data
    shown = bar(cfg.expert.iterations, f"experts ({cfg.n_tasks} tasks)")
    data = pipeline.make_data(
        cfg, env, out, progress=expert_progress(shown, log), log=log, mesh=ctx.mesh
    )
    shown.close()
    return data


def _demos_from_experts(ctx: Context, sources: Sources, experts):
    """The demo set of these experts for this config: taken from their common folder where
    another run made it, else rolled out here and left there for the next (``common``)."""
    cfg, env, out, log = ctx.cfg, ctx.env, ctx.out, ctx.log
    shared = common.folder(sources.experts, cfg)
    with common.locked(shared) as ok:
        if ok and common.take_demos(shared, out):
            log(f"demos taken from {shared} (rolled out once for every run on these experts)")
            return pipeline.read_data(cfg, env, str(out / "demos"))
        log(f"experts restored from {sources.experts}; rolling out demos")
        data = pipeline.make_data(cfg, env, out, log=log, mesh=ctx.mesh, experts=experts)
        if ok:
            common.give_demos(out, shared)
        return data


def _demo_digests(out: Path) -> dict[str, str]:
    """Each demo file's recorded digest (its .json stays where the .npz was left behind)."""
    return {
        name: json.loads((out / name).read_text()).get("sha256", "")
        for name in common.demo_files(out)
        if name.endswith(".json")
    }


def _check_same_demos(ctx: Context, before: dict[str, str]) -> None:
    """A resumed run whose demo files were left behind (too big to carry) rolls them out
    again; its checkpoints hold only if they come out the same."""
    after = _demo_digests(ctx.out)
    if not before or before == after:
        return
    if any(has_checkpoint(d) for d in (ctx.out / "checkpoints").glob("*")):
        raise ConfigError(
            f"--resume {ctx.out}: its demos.npz was not kept and the demos rolled out again from "
            "the experts differ from those its checkpoints learned from; carry the demo files "
            "with the run, or start it anew with --overwrite"
        )
    ctx.log("demos rolled out again differ from the recorded ones; nothing had used them yet")


def _finished_so_far(out: Path, resume: bool) -> tuple[list, dict]:
    if not (resume and (out / "results.json").exists()):
        return [], {}
    prev = json.loads((out / "results.json").read_text())
    timing = json.loads((out / "timing.json").read_text())
    machines = timing.get("machines", {})  # a finished algorithm keeps the machine it ran on
    extras = {
        a: {
            "curves": prev["curves"][a],
            "timing": timing["algos"][a],
            "machine": machines.get(a, timing.get("machine")),
        }
        for a in prev["algos"]
    }
    return prev["rows"], extras


def _checked_env(cfg: ExperimentConfig, algos) -> tuple:
    """``(env, notes)``: the env built and the budgets checked against it (ConfigError)."""
    try:
        env = protocol.build_env(cfg)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    except ModuleNotFoundError as e:  # the env's own modules (envs.registry names them)
        raise MissingDependency(str(e)) from None
    notes = pipeline.check_adaptation_budget(cfg, env, algos)
    return env, notes + pipeline.check_context_settings(cfg, algos)


def run_experiment(
    cfg: ExperimentConfig,
    algos: tuple[str, ...],
    out: str | Path,
    *,
    sources: Sources = Sources(),
    resume: bool = False,
    overwrite: bool = False,
    make_report: bool = True,
    tensorboard: bool = False,
    wandb_project: str | None = None,
    devices: int | None = None,
    hosts: hosts_mod.Hosts = hosts_mod.Hosts(),
    merge_timeout: float = 7 * 24 * 3600,
) -> Path:
    """Runs ``algos`` (or ``("expert",)``) under ``cfg`` into the run folder ``out`` (with
    ``resume``: continues the cut run there under its stored config) and returns the folder
    holding ``results.json``. Bad input raises ``ConfigError`` before anything is written."""
    top = Path(out)
    if resume:
        stored = RunDir(top).stored()
        cfg, algos = from_dict(stored["config"]), stored["algos"]
        sources = Sources(stored.get("demos"), stored.get("experts"), stored.get("meta_from"))
    else:
        sources = _check_sources(cfg, algos, sources)
        cfg = pipeline.with_option_groups(cfg, algos)
    if hosts.multi:
        if algos == ("expert",):
            raise ConfigError("--algo expert runs on one host; multi-host runs the meta-IRL algos")
        first, count = hosts_mod.seed_block(cfg.seeds, hosts.num_processes, hosts.process_id)
        cfg = dataclasses.replace(cfg, seeds=count, first_seed=cfg.first_seed + first)
        # before anything touches a jax backend (building an MJX env does)
        hosts_mod.initialize(hosts)
    pipeline.validate(cfg, algos)
    check_sinks(tensorboard, wandb_project)
    env, budget_notes = _checked_env(cfg, algos)
    # A user's demo file and experts are checked before anything is written or compiled.
    data = None if sources.demos is None else pipeline.read_data(cfg, env, sources.demos)
    experts = None if sources.experts is None else pipeline.load_experts(cfg, env, sources.experts)
    try:
        mesh = make_mesh(devices)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    # each host of a multi-host run writes a complete run folder of its seeds
    run_dir = RunDir(hosts_mod.host_dir(top, hosts.process_id) if hosts.multi else top)
    if resume:
        run_dir.lock()
    else:
        run_dir.create(overwrite).lock()
        run_dir.write_config(
            to_dict(cfg),
            algos,
            demos=sources.demos,
            experts=sources.experts,
            meta_from=sources.meta_from,
            provenance={"git": git_revision(), "packages": package_versions()},
        )
    scalars = Scalars(
        run_dir.path / "tensorboard" if tensorboard else None,
        wandb_project,
        run_name=run_dir.path.name,
        config={"algos": list(algos), **to_dict(cfg)},
        run_id=wandb_run_id(run_dir.path),
    )
    log = Log(run_dir.path / "run.log", scalars)
    ctx = Context(cfg, env, run_dir.path, log, mesh)
    try:
        _run_in(
            ctx, algos, sources, data, experts, budget_notes, resume=resume, make_report=make_report
        )
    finally:
        run_dir.unlock()
    if hosts.multi:
        _merge_hosts(top, run_dir, hosts, merge_timeout, make_report)
    return top


def _merge_hosts(top: Path, run_dir: RunDir, hosts, merge_timeout: float, report: bool) -> None:
    """A multi-host run's end: this host marks its folder done; host 0 waits for the others
    and merges every host's folder into ``top``."""
    hosts_mod.mark_done(top, hosts.process_id)
    if hosts.process_id != 0:
        return
    log = Log(run_dir.path / "run.log")
    log(f"waiting for {hosts.num_processes - 1} other host(s) to finish")
    hosts_mod.wait_for(top, hosts.num_processes, merge_timeout)
    hosts_mod.merge(top, report=report)
    log(f"merged {hosts.num_processes} hosts into {top / 'results.json'}")
    log.close()


def _run_in(
    ctx: Context, algos, sources: Sources, data, experts, notes, *, resume: bool, make_report: bool
) -> None:
    cfg, out, log = ctx.cfg, ctx.out, ctx.log
    log(
        f"run folder {out}: algos {', '.join(algos)} on {cfg.env} ({cfg.preset} preset), "
        f"{cfg.seeds} seeds, {ctx.mesh.size} {ctx.mesh.devices.flat[0].platform} device(s)"
    )
    for note in notes:
        log(note)
    try:
        if algos == ("expert",):
            run_expert_only(ctx)
            if make_report:
                report.build(out)
                log(f"report: {out / 'experts.md'}, {out / 'experts.png'}")
            return
        t_data = time.perf_counter()
        data = _load_data(ctx, sources, data, experts, resume)
        data_s = time.perf_counter() - t_data
        if cfg.reoptimize and cfg.reoptimize_shots:
            shared = common.folder(sources.experts, cfg) if sources.experts else None
            ground_truth_reopt(ctx, data, shared)
        rows, extras = _finished_so_far(out, resume)
        for algo in algos:
            Stop.check()
            if algo in extras:
                log(f"{algo}: already finished, kept")
                continue
            algo_rows, extra = run_algo(ctx, algorithms.get(algo), data, sources.meta_from)
            rows += algo_rows
            extras[algo] = extra
            write_results(
                out, cfg, tuple(extras), data, rows, extras, timing_extra={"data_s": data_s}
            )
            summary = summarize(algo_rows, cfg)[algo]
            log(
                f"{algo}: "
                + ", ".join(
                    f"k={k} loss {v['loss']['mean']:.2f}±{v['loss']['std']:.2f} "
                    f"score {v['score']['mean']:.3f} (best {v['score']['best']:.3f})"
                    for k, v in summary.items()
                )
            )
        if make_report:
            try:
                report.build(out)
            except Exception as e:  # a report bug must not hide the results written above
                raise RunError(
                    f"the report failed ({type(e).__name__}: {e}); the results are in "
                    f"{out / 'results.json'}, rebuild it with python -m experiments.report "
                    f"{out} (--debug shows the traceback)"
                ) from e
            log(f"report: {out / 'report.md'}, {out / 'figure3.png'}, {out / 'table1.md'}")
        log(f"done: {out / 'results.json'}")
    finally:
        log.close()
