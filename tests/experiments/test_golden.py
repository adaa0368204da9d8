"""The numbers of a fixed-seed tiny PolicyMetaAIRL run are those recorded in
``tests/experiments/data/golden_tiny_pma.json``: a change meant to alter structure only (a
refactor, a speed-up of an exact computation) must leave them as they were. Bit for bit on the
machine and jax version that wrote the file. Elsewhere only to ``RTOL``: XLA's CPU code differs
by instruction set and RL training grows the rounding, so an AMD EPYC without AVX-512 gave
adaptation curves 1.2 % from the Intel Xeon's record (fresh-PPO losses 0.7 %, and the std of
4 runs 22 %, so the summary is left to the rows it is made of): there the test catches only
changes that move a number by more than 5 %.

Rewrite the file, after a change that is *meant* to change the numbers, with
``METAIRL_WRITE_GOLDEN=1 python -m pytest tests/experiments/test_golden.py`` and say why in
the commit.
"""

import json
import os
import platform
from pathlib import Path

import jax

GOLDEN = Path(__file__).parent / "data" / "golden_tiny_pma.json"
KEYS = ("curves", "experts", "reopt_ground_truth", "rows", "summary")
RTOL = 5e-2  # of max(|value|, 1), on another machine; rows and curves, not the summary


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _leaves(tree, path=""):
    if isinstance(tree, dict):
        for k in sorted(tree):
            yield from _leaves(tree[k], f"{path}/{k}")
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, tree


def test_tiny_run_numbers_match_the_golden_record(tiny_pma_run):
    res = json.loads((tiny_pma_run / "results.json").read_text())
    ours = {k: res.get(k) for k in KEYS}
    where = {
        "jax": jax.__version__,
        "cpu": _cpu(),
        "cores": os.cpu_count(),
        "backend": jax.default_backend(),
    }
    if os.environ.get("METAIRL_WRITE_GOLDEN") == "1":
        GOLDEN.write_text(json.dumps({"written_on": where, **ours}, indent=1, sort_keys=True))
    golden = json.loads(GOLDEN.read_text())
    exact = golden["written_on"] == where
    want, got = dict(_leaves({k: golden[k] for k in KEYS})), dict(_leaves(ours))
    assert want.keys() == got.keys()
    off = {}  # relative deviation of each float, where other machines may differ
    for path, w in want.items():
        g = got[path]
        if isinstance(w, float) and not exact:
            if not path.startswith("/summary/"):  # spreads of 4 runs: not to be compared
                off[path] = abs(g - w) / max(abs(w), 1.0)  # absolute below 1 (scores, EPIC)
        else:
            assert g == w, (path, g, w)
    worst = max(off, key=off.get, default=None)
    assert worst is None or off[worst] <= RTOL, (worst, got[worst], want[worst], off[worst])
