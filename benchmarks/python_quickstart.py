"""Wall time of the README's Python quickstart block, each run in a fresh process with the
persistent compilation cache off (what a first run pays), and the median::

    python benchmarks/python_quickstart.py [--runs 3]

The block is read from the README itself (``readme_python_block``, which the tests also run),
so the number is the one for the code a user copies.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_python_block() -> str:
    """The README's Python quickstart block (``## Python quickstart``), as written there."""
    readme = (ROOT / "README.md").read_text()
    body = readme[readme.index("## Python quickstart") :]
    return body[body.index("```python\n") + 10 : body.index("\n```", body.index("```python"))]


def one_run(code: str) -> float:
    env = {**os.environ, "METAIRL_COMPILE_CACHE": "0"}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, check=True)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error(f"--runs={args.runs} must be at least 1")
    code = readme_python_block()
    times = []
    for i in range(args.runs):
        times.append(one_run(code))
        print(f"run {i}: {times[-1]:.1f} s", flush=True)
    print(f"median over {args.runs} runs: {statistics.median(times):.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
