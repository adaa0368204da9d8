"""The numbers of a fixed-seed tiny PolicyMetaAIRL run are those recorded in
``tests/experiments/data/golden_tiny_pma*.json``: a change meant to alter structure only (a
refactor, a speed-up of an exact computation) must leave them as they were. Each record notes
the machine that wrote it (CPU model, AVX-512, cores, jax), and there the run must give it bit
for bit; elsewhere the test compares with the first record to ``RTOL`` only, since XLA's CPU
code rounds differently by instruction set and RL training grows it (docs/testing.md, "The
golden record"). The summary (spreads of 4 runs) is left to the rows it is made of.

Rewrite the record of this machine (or add one), after a change that is *meant* to change the
numbers, with ``METAIRL_WRITE_GOLDEN=1 python -m pytest tests/experiments/test_golden.py``,
rewrite the others on their machines, and say why in the commit.
"""

import json
import os
import platform
import re
from pathlib import Path

import jax

DATA = Path(__file__).parent / "data"
GOLDEN = DATA / "golden_tiny_pma.json"  # the first record; others: golden_tiny_pma_*.json
KEYS = ("curves", "experts", "reopt_ground_truth", "rows", "summary")
# of max(|value|, 1), on a machine without a record: over twice the largest spread between two
# machines' records (docs/testing.md)
RTOL = 0.12


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _avx512() -> bool:
    try:
        return " avx512f" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


def _records() -> list[Path]:
    return [GOLDEN, *sorted(DATA.glob("golden_tiny_pma_*.json"))]


def _slug(where: dict) -> str:
    cpu = "".join(c if c.isalnum() else "_" for c in where["cpu"].lower()).strip("_")
    level = re.search(r"optimization_level=(\d)", where.get("xla_flags", ""))
    opt = f"_xla_o{level.group(1)}" if level else ""
    return (
        f"{cpu}{'_avx512' if where['avx512'] else ''}_{where['cores']}core_jax{where['jax']}{opt}"
    )


def _compile_flags() -> str:
    """The session's XLA flags that change the compiled code (tests/conftest.py), not the
    device count; records without any were written at XLA's default optimisation."""
    flags = os.environ.get("XLA_FLAGS", "").split()
    return " ".join(f for f in flags if "device_count" not in f)


def test_each_record_names_a_machine_of_its_own():
    """Two records of one machine would leave which one binds to the file order."""
    machines = [
        json.dumps(json.loads(p.read_text())["written_on"], sort_keys=True) for p in _records()
    ]
    assert len(set(machines)) == len(machines)


def _spread(a: dict, b: dict) -> dict:
    """Relative deviation of each compared number (rows and curves) between two records."""
    la, lb = dict(_leaves({k: a[k] for k in KEYS})), dict(_leaves({k: b[k] for k in KEYS}))
    return {
        k: abs(lb[k] - v) / max(abs(v), 1.0)
        for k, v in la.items()
        if isinstance(v, float) and not k.startswith("/summary/")
    }


def test_the_tolerance_is_over_twice_the_spread_between_the_records():
    """``RTOL`` stands for how far machines' records lie apart (docs/testing.md quotes these
    numbers): a record from a machine further off must move it."""
    first, *others = (json.loads(p.read_text()) for p in _records())
    for other in others:
        spread = _spread(first, other)
        worst = max(spread.values())
        print(other["written_on"], f"{sum(v > 0 for v in spread.values())}/{len(spread)} differ")
        print(f"worst {max(spread, key=spread.get)}: {worst:.4f}")
        assert worst <= RTOL / 2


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
        "avx512": _avx512(),
        "backend": jax.default_backend(),
    }
    if _compile_flags():
        where["xla_flags"] = _compile_flags()
    records = {path: json.loads(path.read_text()) for path in _records()}
    mine = [path for path, r in records.items() if r["written_on"] == where]
    if os.environ.get("METAIRL_WRITE_GOLDEN") == "1":
        path = mine[0] if mine else DATA / f"golden_tiny_pma_{_slug(where)}.json"
        path.write_text(json.dumps({"written_on": where, **ours}, indent=1, sort_keys=True))
        records[path], mine = json.loads(path.read_text()), [path]
    exact = bool(mine)
    golden = records[mine[0] if mine else GOLDEN]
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
