"""The ``metairl`` console script: one command over the entry points.

metairl run --algo meta_rnn            # = python -m experiments.run
metairl run --preset paper --env point_mass --print-config
metairl report RUN_DIR ...             # = python -m experiments.report
metairl trace RUN_DIR --algo ALGO ...  # = python -m experiments.trace
metairl merge OUT --algos RUN ...      # = python -m experiments.hosts
metairl state RUN_DIR                  # = python -m experiments.rundir
metairl claims RUN_DIR ...             # = python -m experiments.claims
metairl paired RUN_A RUN_B             # = python -m experiments.paired
"""

from __future__ import annotations

import importlib
import sys

COMMANDS = {
    "run": ("run", "meta-train, adapt and report (the main job)"),
    "report": ("report", "rebuild tables and figures from results.json"),
    "trace": ("trace", "rerun one adaptation block by block"),
    "merge": ("hosts", "merge host folders or per-algorithm run folders"),
    "state": ("rundir", "print whether a run folder is new, cut or finished"),
    "claims": ("claims", "decide the paper's claims on run folders"),
    "paired": ("paired", "compare two runs one option apart, paired by seed and task"),
}


def _usage() -> str:
    lines = ["usage: metairl COMMAND [ARGS...]   (metairl COMMAND --help for its flags)", ""]
    lines += [f"  {name:<7} {help_}" for name, (_, help_) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"error: unknown command {name!r}\n{_usage()}", file=sys.stderr)
        return 2
    # relative: the checkout's experiments package or the wheel's metairl_jax.experiments
    module = importlib.import_module(f".{COMMANDS[name][0]}", __package__)
    return module.main(rest)


if __name__ == "__main__":
    sys.exit(main())
