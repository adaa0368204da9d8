"""Writes constraints.txt: the installed version of every package that ``metairl-jax[test]``
needs, directly or not, as the last green CI run had them. CI installs with
``-c constraints.txt`` so that a new release upstream cannot change a tested result; rerun
this after changing a dependency range and commit both.

    python .ci/freeze.py [extras...]        # default: test
"""

from __future__ import annotations

import re
import sys
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]


def closure(name: str, extras: set[str]) -> dict[str, str]:
    """``{distribution: version}`` of ``name[extras]`` and everything it requires."""
    seen: dict[str, str] = {}
    todo = [(name, frozenset(extras))]
    while todo:
        dist_name, wanted = todo.pop()
        try:
            dist = metadata.distribution(dist_name)
        except metadata.PackageNotFoundError:
            continue  # an optional platform-specific requirement not installed here
        key = re.sub(r"[-_.]+", "-", dist.metadata["Name"]).lower()
        if key in seen and not wanted:
            continue
        seen[key] = dist.version
        for line in dist.requires or []:
            req = Requirement(line)
            env = [{"extra": e} for e in wanted] or [{"extra": ""}]
            if req.marker is None or any(req.marker.evaluate(e) for e in env):
                todo.append((req.name, frozenset(req.extras)))
    return seen


def main(argv: list[str]) -> int:
    extras = set(argv) or {"test"}
    pins = closure("metairl-jax", extras)
    pins.pop("metairl-jax", None)
    lines = [f"{k}=={v}" for k, v in sorted(pins.items())]
    head = f"# python .ci/freeze.py {' '.join(sorted(extras))}: what CI installs (pip -c)\n"
    (ROOT / "constraints.txt").write_text(head + "\n".join(lines) + "\n")
    print(f"constraints.txt: {len(lines)} packages")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
