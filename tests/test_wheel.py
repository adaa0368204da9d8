"""The wheel claims only ``metairl_jax``: the checkout's ``envs/`` and ``experiments/`` install
as ``metairl_jax.envs`` and ``metairl_jax.experiments`` (both top-level names are taken on
PyPI), with the MuJoCo assets and the console script's module inside. It holds every module of
the checkout, and (a slow test) runs in a fresh virtualenv away from the checkout."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# where each checkout folder lands in the wheel
FOLDERS = {"metairl_jax": "metairl_jax", "envs": "metairl_jax/envs",
           "experiments": "metairl_jax/experiments"}  # fmt: skip


def _wheel(folder: Path) -> Path:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(folder), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = folder.glob("metairl_jax-*.whl")
    return wheel


def test_the_wheel_holds_every_module_of_the_checkout(tmp_path):
    """A package folder left out of pyproject's list would install without its modules (the
    wheel then fails on import, away from the checkout)."""
    names = set(zipfile.ZipFile(_wheel(tmp_path)).namelist())
    want = {
        f"{dest}/{p.relative_to(ROOT / src).as_posix()}"
        for src, dest in FOLDERS.items()
        for p in (ROOT / src).rglob("*.py")
        if "__pycache__" not in p.parts
    }
    assert want - names == set()


def test_the_wheel_holds_one_top_level_name_and_its_assets(tmp_path):
    wheel = _wheel(tmp_path)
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


@pytest.mark.slow  # a fresh virtualenv installs jax and the rest: minutes (docs/testing.md)
def test_the_wheel_runs_in_a_fresh_virtualenv_away_from_the_checkout(tmp_path):
    """The wheel alone, in a new virtualenv (no system packages, no checkout on the path, run
    from an empty folder): every public name resolves, ``metairl run`` finishes a tiny run,
    and the README's Python quickstart prints its 1-shot score."""
    from benchmarks.python_quickstart import readme_python_block
    from tests.conftest import TINY_CLI_ARGS

    wheel = _wheel(tmp_path / "dist")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py, metairl = venv / "bin" / "python", venv / "bin" / "metairl"
    pip = [str(py), "-m", "pip", "install", "-q", "-c", str(ROOT / "constraints.txt")]
    subprocess.run([*pip, str(wheel)], check=True, capture_output=True, timeout=1800)
    work = tmp_path / "work"
    work.mkdir()
    env = {"PATH": f"{venv / 'bin'}:{os.environ['PATH']}", "HOME": str(tmp_path)}

    def run(*cmd):
        out = subprocess.run(
            cmd, cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, timeout=1800,
        )  # fmt: skip
        assert out.returncode == 0, out.stdout[-3000:]
        return out.stdout

    check = (
        "import metairl_jax as mj\n"
        "from metairl_jax.checks import MissingDependency\n"
        "for n in mj.__all__:\n"
        "    try:\n"
        "        getattr(mj, n)\n"
        "    except MissingDependency as e:\n"
        "        assert n in mj._EXTRAS, n\n"
        "        print(e)\n"
        "print(mj.__file__)\n"
        "print(' '.join(mj.__all__))\n"
    )
    names = run(str(py), "-c", check).splitlines()[-2:]
    print("\n".join(names))
    assert str(venv) in names[0] and str(ROOT) not in names[0]
    assert "run_grid" in names[1].split()
    log = run(str(metairl), "run", "--algo", "airl", "--out", "tiny", *TINY_CLI_ARGS)
    print(log[-600:])
    assert (work / "tiny" / "results.json").is_file() and "done:" in log
    (work / "quickstart.py").write_text(readme_python_block())
    out = run(str(py), "quickstart.py")
    print(out)
    score = float(re.search(r"1-shot loss [-\d.]+, normalised score ([-\d.]+)", out).group(1))
    assert score == score  # a number, not nan: the quickstart's own check is the README's
