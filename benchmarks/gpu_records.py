"""The packs a device lease returned (``lease_queue.py pack``'s ``pack_*.tgz``) turned into a
records folder and the committed state, in one command (docs/reports/data/gpu/README.md,
"The next calls (MuJoCo)")::

    python benchmarks/gpu_records.py docs/reports/data/gpu/NAME DEVICE_FILES/pack_*.tgz

Into the records folder: ``card.txt`` (the first card the steps recorded), ``lease/`` (the
queue's step logs and status), and each step's results archive (``gpu_grid.py``'s
``PREFIX_TAG.tgz``: run folders without checkpoints or demos), named by its pack folder
(``pemirl_mj_pemirl.tgz``, ``mj_paper.tgz``, ``beyond_mj_beyond.tgz``,
``ant_mj_paper.tgz``). Then each tag's returned state (``state_TAG.tgz``, not the compile
cache) goes to ``commit_state.repack``, which keeps the committed folders that did not come
back. Later packs of one lease hold newer files of the
same names, so packs are read in the order given.
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks import commit_state, gpu_grid  # noqa: E402

STATE = re.compile(r"state_(?P<tag>[A-Za-z0-9]+)(_\d+)?\.tgz")  # not state_TAG_cache.tgz


def _unpack(packs: list[Path], into: Path) -> None:
    for p in packs:
        with tarfile.open(p) as t:
            try:
                t.extractall(into, filter="data")
            except TypeError:  # a Python without extraction filters
                t.extractall(into)


def record(records: Path, packs: list[Path], state_dir: Path) -> list[str]:
    """What was written, one line each; ValueError (nothing committed) where no pack holds a
    queue's pack folder."""
    with tempfile.TemporaryDirectory() as tmp:
        top = Path(tmp)
        _unpack(packs, top)
        lease = next(iter(top.rglob("steps.json")), None)
        cards = sorted(top.rglob("card.txt"), key=lambda c: (len(c.parts), str(c)))  # --out first
        outs = sorted({c.parent for c in cards} | {s.parent for s in top.rglob("state_*.tgz")})
        if not outs:
            raise ValueError("no pack holds a gpu_grid.py --out folder (card.txt, state_*.tgz)")
        base = min(outs, key=lambda d: len(d.parts))  # the queue's --out; steps' folders below
        done = []
        records.mkdir(parents=True, exist_ok=True)
        if cards:
            shutil.copy(cards[0], records / "card.txt")
            done.append(f"{records / 'card.txt'}: {cards[0].read_text().splitlines()[0]}")
        if lease is not None:
            shutil.copytree(lease.parent, records / "lease", dirs_exist_ok=True)
            done.append(f"{records / 'lease'}/: the queue's logs")
        states: dict[str, list[Path]] = {}
        for out in outs:
            prefix = "_".join(out.relative_to(base).parts)
            for f in sorted(out.glob("*.tgz")):
                m = STATE.fullmatch(f.name)
                if m:
                    states.setdefault(m["tag"], []).append(f)
                elif not f.name.startswith("state_"):  # a results archive, not a cache
                    name = f"{prefix}_{f.name}" if prefix else f.name
                    shutil.copy(f, records / name)
                    done.append(f"{records / name}: results, {f.stat().st_size:,} bytes")
        for tag, files in sorted(states.items()):
            for made in commit_state.repack(files, tag, state_dir):
                done.append(f"{made}: state of {tag}, {made.stat().st_size:,} bytes")
        return done


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("records", type=Path, help="the records folder, docs/reports/data/gpu/NAME")
    p.add_argument("packs", nargs="+", type=Path, help="pack_*.tgz, in the order they came")
    p.add_argument("--state-dir", type=Path, default=gpu_grid.STATE_DIR)
    args = p.parse_args(argv)
    return commit_state.cli_call(
        "packs", args.packs, lambda: record(args.records, args.packs, args.state_dir)
    )


if __name__ == "__main__":
    raise SystemExit(main())
