"""The CLI's persistent compilation cache: where it goes, how it is turned off, and that a
second process loads a program the first one compiled instead of compiling it again."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# One process: set the cache up as the CLI does, compile a program, say where the cache is
# and whether jax took the program from it.
PROBE = """
import logging, sys
import jax
from experiments.runtime import use_compile_cache
path = use_compile_cache()
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0)
hits = []
class H(logging.Handler):
    def emit(self, record):
        if "cache hit" in record.getMessage().lower():
            hits.append(record.getMessage())
logging.getLogger("jax._src.compiler").addHandler(H())
logging.getLogger("jax._src.compiler").setLevel(logging.DEBUG)
jax.jit(lambda x: jax.numpy.tanh(x) @ x.T + 3.0)(jax.numpy.ones((7, 5))).block_until_ready()
print(path, jax.config.jax_compilation_cache_dir, bool(hits), sep="|")
"""


def _probe(env_extra: dict, home: Path) -> tuple[str, str, bool]:
    env = {k: v for k, v in os.environ.items() if "COMPIL" not in k and k != "XDG_CACHE_HOME"}
    env.update(HOME=str(home), PYTHONPATH=str(ROOT), **env_extra)
    out = (
        subprocess.run(
            [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True
        )
        .stdout.strip()
        .splitlines()[-1]
    )
    path, jax_dir, hit = out.split("|")
    return path, jax_dir, hit == "True"


def test_default_cache_is_used_and_hit_by_a_second_process(tmp_path):
    path, jax_dir, hit = _probe({}, tmp_path)
    expected = str(tmp_path / ".cache" / "metairl_jax" / "xla")
    assert path == jax_dir == expected
    assert not hit and any(Path(expected).iterdir())  # compiled and written
    assert _probe({}, tmp_path)[2]  # the second process loads it


def test_cache_folder_from_env_off_and_unwritable(tmp_path):
    mine = tmp_path / "mine"
    assert _probe({"METAIRL_COMPILE_CACHE": str(mine)}, tmp_path)[:2] == (str(mine),) * 2
    assert any(mine.iterdir())
    path, jax_dir, _ = _probe({"METAIRL_COMPILE_CACHE": "0"}, tmp_path / "h2")
    assert (path, jax_dir) == ("None", "None")
    assert not (tmp_path / "h2" / ".cache").exists()
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    path, jax_dir, _ = _probe({"METAIRL_COMPILE_CACHE": str(blocker / "x")}, tmp_path)
    assert (path, jax_dir) == ("None", "None")  # no cache, and the run goes on
    # jax's own setting is left alone
    theirs = tmp_path / "theirs"
    path, jax_dir, _ = _probe({"JAX_COMPILATION_CACHE_DIR": str(theirs)}, tmp_path / "h3")
    assert path == jax_dir == str(theirs)
