"""Command line: ``python -m experiments.run --algo {expert,airl,meta_airl,policy_meta_airl,
meta_rnn,meta_rnn_reward,meta_attention,pemirl,all,extended} [--env ...] [--preset quick|paper]
[--out runs/NAME]``.

With no flags but ``--algo meta_rnn`` it runs PointMassFriction on the quick preset (the env
where a contextual policy can infer the task; also the default of the other two contextual
algorithms); the others default to PointMass. This
file only parses: the run itself is ``experiments.experiment.run_experiment``.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import signal
import sys

from metairl_jax import algorithms
from metairl_jax.checkpoint import CheckpointError
from metairl_jax.checks import ConfigError
from metairl_jax.demos import DemoFileError
from metairl_jax.envs import names as env_names
from metairl_jax.protocol import apply_sets, default_preset, flat_fields, preset, to_dict
from metairl_jax.protocol.stage import Stop

from . import hosts as hosts_mod
from .experiment import RunError, Sources, run_experiment
from .pipeline import algo_choices, with_option_groups
from .runtime import quiet, use_all_cpu_cores, use_compile_cache


def import_arg(p) -> None:
    p.add_argument(
        "--import",
        dest="imports",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first (repeatable): a plug-in whose import registers algorithms "
        "(metairl_jax.algorithms.register) or envs (envs.register); docs/add-an-algorithm.md",
    )


def import_plugins(argv) -> None:
    """Imports the ``--import`` modules of ``argv`` before the parser lists the registered
    algorithms and envs, so a plug-in's names are valid choices."""

    argv = sys.argv[1:] if argv is None else argv
    pre = argparse.ArgumentParser(add_help=False)
    import_arg(pre)
    for name in pre.parse_known_args(argv)[0].imports:
        try:
            importlib.import_module(name)
        except Exception as e:  # a plug-in's own error too: one line, not its traceback
            raise ConfigError(f"--import {name}: {type(e).__name__}: {e}") from None


def build_parser() -> argparse.ArgumentParser:

    p = argparse.ArgumentParser(
        prog="python -m experiments.run",
        description="Meta-IRL experiments: expert demos, meta-training, k-shot adaptation, "
        "reoptimisation; results.json/csv, figure and tables in the run folder.",
    )
    _what_args(p, algo_choices())
    import_arg(p)
    _data_args(p.add_argument_group("tasks, demos and config"))
    _run_args(p.add_argument_group("run folder and devices"))
    _host_args(p.add_argument_group("several hosts"))
    return p


def _what_args(p, algo_choices) -> None:
    p.add_argument(
        "--algo",
        default="meta_rnn",
        help=f"what to run: {', '.join(algo_choices)} (all = the paper's four meta-IRL "
        "algorithms; extended = those, its two future-work ideas (meta_rnn_reward, "
        "meta_attention) and every other registered one (pemirl, plug-ins); expert = PPO "
        "experts and demos only), or a comma-separated list, "
        "e.g. airl,meta_rnn. Default: meta_rnn",
    )
    p.add_argument(
        "--env",
        default=None,
        help="environment (point_mass, point_mass_friction, half_cheetah_vel, "
        "ant_vel). Default: point_mass_friction for meta_rnn, meta_rnn_reward and "
        "meta_attention, else point_mass",
    )
    p.add_argument(
        "--preset",
        default=None,
        help="budget preset: quick (minutes on a laptop CPU; PointMass envs), paper (the "
        "paper's budgets) or gpu (MuJoCo envs sized for one GPU). Default: quick where the "
        "env has it, else gpu",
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


def _data_args(g) -> None:
    g.add_argument(
        "--tasks",
        type=int,
        default=None,
        help="training tasks (for --algo expert: tasks to train experts on)",
    )
    g.add_argument(
        "--test-tasks",
        type=int,
        default=None,
        help="held-out test tasks (default: the preset's; 0 with --algo expert)",
    )
    g.add_argument(
        "--val-tasks",
        type=int,
        default=None,
        help="validation tasks, drawn from their own data stream (default: the preset's)",
    )
    g.add_argument(
        "--split",
        choices=("test", "validation"),
        default=None,
        help="adapt on the test tasks (default) or on the validation tasks: choose every "
        "hyperparameter with --split validation, report --split test (docs/protocol.md)",
    )
    g.add_argument(
        "--shots",
        default=None,
        help="comma-separated k values: expert demos available on a test task, e.g. 1,2,4,8",
    )
    g.add_argument(
        "--demos",
        default=None,
        help="an integer: expert demos per training task (with --algo expert: per "
        "task); or a PATH to a demo set (PATH.npz + PATH.json) to use instead of "
        "training experts",
    )
    g.add_argument(
        "--experts",
        default=None,
        metavar="RUN_DIR",
        help="reuse the PPO experts saved in RUN_DIR (by --algo expert or any run that trained "
        "them; same env, tasks, data seed and expert config) instead of training them: demos "
        "are rolled out again, as many as this run needs",
    )
    g.add_argument(
        "--data-seed",
        type=int,
        default=None,
        help="seed of the task sets, experts and demos (shared by all algorithms)",
    )
    g.add_argument(
        "--friction-range",
        default=None,
        help="point_mass_friction: κ range LOW,HIGH with 0 < LOW <= HIGH <= 1",
    )
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override any config field, dotted for nested ones, e.g. "
        "--set meta.inner_iterations=5 --set meta.airl.ppo.lr=1e-3 (repeatable)",
    )


def _run_args(g) -> None:
    g.add_argument(
        "--resume",
        default=None,
        metavar="RUN_DIR",
        help="continue the killed run in RUN_DIR with its stored config",
    )
    g.add_argument(
        "--meta-from",
        default=None,
        metavar="RUN_DIR",
        help="start adaptation from the meta-training finished in RUN_DIR (same config but "
        "for test-time fields, e.g. --split validation): meta-train once, adapt on validation "
        "and on test tasks",
    )
    g.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    g.add_argument(
        "--devices",
        type=int,
        default=None,
        help="devices to shard seeds/tasks/runs over (default: all; on the CPU one per core)",
    )
    g.add_argument(
        "--tensorboard",
        action="store_true",
        help="also write TensorBoard scalars (losses, env steps/s) to RUN/tensorboard "
        "(needs tensorboardX)",
    )
    g.add_argument(
        "--wandb",
        metavar="PROJECT",
        default=None,
        help="also log the scalars to Weights & Biases project PROJECT (needs wandb; "
        "WANDB_MODE=offline works without an account)",
    )
    g.add_argument("--no-report", action="store_true", help="skip the figure and tables")
    g.add_argument(
        "--print-config",
        action="store_true",
        help="print every config field (what --set can change) with its value for these "
        "flags, and exit without running or writing anything",
    )
    g.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    g.add_argument(
        "--stop-after",
        type=float,
        default=None,
        metavar="SECONDS",
        help="checkpoint and stop at the first chunk boundary after SECONDS (at least one "
        "chunk is done); continue with --resume",
    )


def _host_args(g) -> None:
    g.add_argument(
        "--num-processes",
        type=int,
        default=None,
        help="hosts taking part (multi-host; env METAIRL_NUM_PROCESSES): each runs a block "
        "of the seeds, process 0 merges (see experiments/hosts.py)",
    )
    g.add_argument(
        "--process-id", type=int, default=None, help="this host's index (METAIRL_PROCESS_ID)"
    )
    g.add_argument(
        "--coordinator",
        default=None,
        metavar="HOST:PORT",
        help="process 0's address for jax.distributed (METAIRL_COORDINATOR)",
    )
    g.add_argument(
        "--merge-timeout",
        type=float,
        default=7 * 24 * 3600,
        help="seconds process 0 waits for the other hosts before giving up the merge",
    )


def _int_list(text: str, name: str) -> tuple[int, ...]:

    try:
        vals = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ConfigError(f"{name} must be comma-separated integers, got {text!r}") from None
    if not vals:
        raise ConfigError(f"{name} is empty")
    return vals


def config_from_args(args):
    """Preset + flags + ``--set`` overrides → (ExperimentConfig, algos, demo path or None)."""

    names_given = tuple(a.strip() for a in args.algo.split(","))
    choices = algo_choices()
    for a in names_given:
        if a not in choices:
            raise ConfigError(f"unknown algo {a!r}; valid: {', '.join(choices)}")
    if len(names_given) > 1 and {"all", "extended", "expert"} & set(names_given):
        raise ConfigError(
            "--algo: 'all', 'extended' and 'expert' cannot be combined with other algorithms"
        )
    if names_given == ("all",):
        algos = algorithms.names("paper")
    elif names_given == ("extended",):
        algos = algorithms.names()
    else:  # in registry order, so a subset has the full run's report order
        algos = tuple(a for a in (*algorithms.names(), "expert") if a in names_given)
    contextual = args.algo in algorithms.ALGORITHMS and algorithms.get(args.algo).contextual
    env = args.env or ("point_mass_friction" if contextual else "point_mass")

    if env not in env_names():
        raise ConfigError(f"unknown env {env!r}; valid envs: {', '.join(env_names())}")
    cfg = preset(args.preset or default_preset(env), env)
    rep: dict = {}
    if args.seeds is not None:
        rep["seeds"] = args.seeds
    if args.tasks is not None:
        rep["n_train_tasks"] = args.tasks
    if args.test_tasks is not None:
        rep["n_test_tasks"] = args.test_tasks
    elif args.algo == "expert":
        rep["n_test_tasks"] = 0
        if args.val_tasks:  # such experts serve neither split: both need every task's
            print(
                f"note: --algo expert trains no test tasks without --test-tasks; these experts "
                f"(with --val-tasks {args.val_tasks}) cannot serve a test or validation run, "
                f"which needs every task's expert: add --test-tasks N",
                file=sys.stderr,
            )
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


def config_listing(cfg, algos=()) -> str:
    """``FIELD = VALUE`` for every (dotted) field of ``cfg``, the option groups of the plug-ins
    among ``algos`` included: the names ``--set`` takes."""
    cfg = with_option_groups(cfg, algos)
    return "\n".join(f"{k} = {v!r}" for k, v in flat_fields(to_dict(cfg)).items())


def run(args) -> int:

    common = dict(
        make_report=not args.no_report,
        tensorboard=args.tensorboard,
        wandb_project=args.wandb,
        devices=args.devices,
        merge_timeout=args.merge_timeout,
    )
    if args.resume is not None:
        run_experiment(None, (), args.resume, resume=True, **common)
        return 0
    cfg, algos, demo_path = config_from_args(args)
    if args.print_config:
        print(config_listing(cfg, algos))
        return 0
    sources = Sources(demos=demo_path, experts=args.experts, meta_from=args.meta_from)
    out = args.out or f"runs/{args.algo.replace(',', '+')}-{cfg.env}-{cfg.preset}"
    hosts = hosts_mod.from_args(args)
    run_experiment(
        cfg, algos, out, sources=sources, overwrite=args.overwrite, hosts=hosts, **common
    )
    return 0


def main(argv=None) -> int:

    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        import_plugins(argv)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    args = build_parser().parse_args(argv)

    use_all_cpu_cores()  # before any jax operation (building an env runs some)
    use_compile_cache()

    quiet()
    previous = Stop.install()
    if args.stop_after is not None and args.stop_after < 0:
        print(f"error: --stop-after must be >= 0 seconds, got {args.stop_after}", file=sys.stderr)
        return 2
    Stop.stop_after(args.stop_after)
    try:
        return run(args)
    except (ConfigError, DemoFileError, CheckpointError, RunError) as e:
        if args.debug:
            raise
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a full disk, a folder without write permission
        if args.debug:
            raise
        print(f"error: {e}; finished results and checkpoints are kept", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        term = Stop.signum == signal.SIGTERM
        how = "interrupted" if Stop.signum is not None or not Stop.due() else "stopped"
        print(
            f"{'terminated (SIGTERM)' if term else how}: finished results and "
            f"checkpoints are kept; continue with --resume {args.resume or args.out or 'RUN_DIR'}",
            file=sys.stderr,
        )
        return 143 if term else 130
    finally:
        Stop.restore(previous)
        Stop.stop_after(None)


if __name__ == "__main__":
    sys.exit(main())
