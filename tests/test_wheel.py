"""The wheel claims only ``metairl_jax``: the checkout's ``envs/`` and ``experiments/`` install
as ``metairl_jax.envs`` and ``metairl_jax.experiments`` (both top-level names are taken on
PyPI), with the MuJoCo assets and the console script's module inside."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_holds_one_top_level_name_and_its_assets(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("metairl_jax-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"metairl_jax"}, top
    for must in (
        "metairl_jax/envs/assets/custom_ant.xml",
        "metairl_jax/envs/point_mass.py",
        "metairl_jax/experiments/cli.py",
        "metairl_jax/experiments/run.py",
        "metairl_jax/algorithms/base.py",
    ):
        assert must in names, must
    info = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    entry = zipfile.ZipFile(wheel).read(info).decode()
    assert "metairl = metairl_jax.experiments.cli:main" in entry
    (record,) = [n for n in names if n.endswith("top_level.txt")]
    assert zipfile.ZipFile(wheel).read(record).decode().split() == ["metairl_jax"]


def test_an_uninstalled_checkout_finds_its_envs_and_experiments_under_metairl_jax():
    """With only the repo root on the path (a device machine's copy, no install and no
    editable finder: ``python -S``), ``metairl_jax.envs`` and ``metairl_jax.experiments`` are
    the checkout's folders."""
    import site

    code = (
        "import sys; sys.path[:0] = sys.argv[1:]\n"
        "import metairl_jax.envs, metairl_jax.experiments.rundir as e\n"
        "print(metairl_jax.envs.__file__); print(e.__file__)"
    )
    paths = [str(ROOT), *site.getsitepackages()]
    out = subprocess.run(
        [sys.executable, "-S", "-c", code, *paths], check=True, capture_output=True, text=True
    ).stdout.split()
    assert out == [str(ROOT / "envs" / "__init__.py"), str(ROOT / "experiments" / "rundir.py")]
