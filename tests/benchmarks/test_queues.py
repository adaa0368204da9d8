"""The committed card queues (benchmarks/queues/*.sh, for benchmarks/lease_queue.py) name files
that exist, options that validate.py has and flags that gpu_grid.py takes: a stale queue
would otherwise fail only on a card, where a failed step costs device time."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest

from benchmarks import gpu_grid, validate
from benchmarks import lease_queue as lq
from metairl_jax.envs import make

ROOT = Path(__file__).resolve().parents[2]
QUEUES = sorted((ROOT / "benchmarks" / "queues").glob("*.sh"))


def _commands(queue: Path) -> list[list[str]]:
    """Each command of each step: steps chain commands with ``&&`` and run them side by side
    with ``&`` (then ``wait``)."""
    parts = [p for step in lq.steps_of(queue) for part in step.split("&&") for p in part.split("&")]
    return [cmd for cmd in map(shlex.split, parts) if cmd and cmd != ["wait"]]


def test_there_are_queues():
    assert len(QUEUES) >= 2


@pytest.mark.parametrize("queue", QUEUES, ids=lambda q: q.name)
def test_a_queue_names_what_exists(queue):
    assert lq.steps_of(queue)
    for cmd in _commands(queue):
        if cmd[:2] == ["tar", "xzf"]:
            assert (ROOT / cmd[2]).is_file(), cmd
        elif cmd[:2] == ["cp", "-rn"]:
            assert (ROOT / cmd[2]).is_dir(), cmd
        elif cmd[:2] == ["python", "benchmarks/validate.py"]:
            args = validate.parse_args(cmd[2:])  # its flags, options and algorithms exist
            make(args.env)  # a known env
        elif cmd[:2] == ["python", "benchmarks/gpu_grid.py"]:
            args = gpu_grid.build_parser().parse_args(cmd[2:])
            for env in args.envs:
                make(env)
            state = ROOT / "benchmarks" / "results" / "gpu" / "state"
            for tag in args.state_from or [args.tag]:  # it resumes, or starts from experts
                assert gpu_grid._archives(state, tag), tag  # the names gpu_grid unpacks
        else:
            assert cmd[0] in ("mkdir",), cmd  # a step this test does not check
