"""The docs site builds with warnings as errors, and its API reference covers every public name
(``mkdocs build --strict``: mkdocs.yml, docs/api.md)."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import metairl_jax as mj

ROOT = Path(__file__).resolve().parents[1]


def _target(name: str) -> str:
    mod, attr = mj._API[name]
    return f"{mod}.{attr}".replace("metairl_jax.envs.", "envs.")


def test_the_api_page_names_every_public_name():
    page = (ROOT / "docs" / "api.md").read_text()
    for name in mj._API:
        assert re.search(rf"`mj\.{name}`\n\n::: {re.escape(_target(name))}\n", page), name
    for sub in ("algorithms", "protocol"):
        assert f"::: metairl_jax.{sub}\n" in page
    assert "[API reference](api.md)" in (ROOT / "docs" / "index.md").read_text()


@pytest.mark.skipif(shutil.which("mkdocs") is None, reason="the docs extra is not installed")
def test_the_docs_build_strictly_with_every_docstring(tmp_path):
    site = tmp_path / "site"
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-q", "-d", str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={"NO_MKDOCS_2_WARNING": "1", "PATH": str(Path(sys.executable).parent)},
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    html = (site / "api" / "index.html").read_text()
    for name in mj._API:  # each entry rendered from its docstring, not left as `:::`
        assert f'id="{_target(name)}"' in html, name
    assert ":::" not in html
