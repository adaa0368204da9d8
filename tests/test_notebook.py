"""examples/meta_irl_point_mass.ipynb runs top to bottom (nbclient, Jupyter's own executor), at
the budget it cuts for CI (``METAIRL_NOTEBOOK_BUDGET=tiny``); the committed copy holds the
outputs of a full run."""

import re
from pathlib import Path

import nbformat
import numpy as np
import pytest

import metairl_jax as mj

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "meta_irl_point_mass.ipynb"
SCORE = re.compile(r"([\w ()]+): 1-shot loss ([-\d.]+), normalised score ([-\d.]+)")


def _outputs(nb) -> tuple[str, int]:
    text, images = "", 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            text += out.get("text", "")
            images += "image/png" in out.get("data", {})
    return text, images


def test_the_committed_notebook_holds_a_full_runs_outputs():
    text, images = _outputs(nbformat.read(NOTEBOOK, as_version=4))
    assert "10 meta-iterations" in text and images == 1
    scores = dict((m[0], float(m[2])) for m in SCORE.findall(text))
    assert set(scores) == {mj.get_algorithm(n).label for n in ("policy_meta_airl", "airl")}


def test_the_notebook_runs_top_to_bottom(monkeypatch, tmp_path):
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("METAIRL_NOTEBOOK_BUDGET", "tiny")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbclient.NotebookClient(
        nb, timeout=900, resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    text, images = _outputs(nb)
    assert "2 meta-iterations" in text and images == 1
    losses = [float(m[1]) for m in SCORE.findall(text)]
    assert len(losses) == 2 and np.isfinite(losses).all()
