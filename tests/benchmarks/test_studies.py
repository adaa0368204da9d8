"""The one-off studies (benchmarks/studies/README.md) still import and print their --help, so
that a documented answer can be rerun; and each has its row in that README."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[2] / "benchmarks" / "studies"
SCRIPTS = sorted(p.name for p in STUDIES.glob("*.py"))


def test_every_study_has_its_row():
    readme = (STUDIES / "README.md").read_text()
    assert SCRIPTS and all(f"| `{name}` |" in readme for name in SCRIPTS)


@pytest.mark.parametrize("name", SCRIPTS)
def test_a_study_prints_its_help(name):
    out = subprocess.run(
        [sys.executable, str(STUDIES / name), "--help"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=STUDIES.parents[1],
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "usage" in out.stdout.lower()
