"""A device call's grid state made ready to commit: the archives ``gpu_grid.py --keep-state``
packed (``state_TAG.tgz`` or its parts) are repacked one archive per top-level run folder,
each under ``--max-bytes``, and **replace** the committed ``state_TAG*.tgz`` in ``--state-dir``::

    python benchmarks/commit_state.py --tag paper PACKED.tgz [PACKED_01.tgz ...]

A top-level folder the call packed replaces the committed one whole; the committed folders it
did not pack (another env's grid of the same tag, say) are kept as they were.
Why whole folders: ``gpu_grid._unpack_state`` decides once, before the first archive, which
run folders ``runs/`` lacks, so an older copy of a folder beside a newer one would mix files.
Why one folder an archive: the archives then hold disjoint folders, and a finished experts'
folder stays byte-for-byte what was committed before (``git`` stores it once). The compile
cache (``state_TAG_cache.tgz``) is not state and is refused. Before anything is replaced, the
new archives are unpacked as a fresh checkout would (``_unpack_state``) and checked to give
back every file. A run folder too big for one archive is split at its subfolders (the split
parts unpack as one folder, ``_unpack_state``); a single file too big is one line and exit
status 2.
"""

from __future__ import annotations

import argparse
import gzip
import sys
import tarfile
import tempfile
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks import gpu_grid  # noqa: E402

MAX_BYTES = 5_000_000  # a committed file stays under this


def _same_bytes(info: tarfile.TarInfo) -> tarfile.TarInfo:
    """Times and owners dropped: a card rewrites unchanged files on every resume."""
    info.mtime, info.uid, info.gid, info.uname, info.gname = 0, 0, 0, "", ""
    return info


def _files(top: Path) -> dict[str, bytes]:
    return {
        p.relative_to(top).as_posix(): p.read_bytes() for p in sorted(top.rglob("*")) if p.is_file()
    }


def _groups(runs: Path) -> list[list[Path]]:
    """The top-level entries of ``runs``, one group per run folder with its ``NAME.log``."""
    folders = sorted(p for p in runs.iterdir() if p.is_dir())
    loose = [p for p in runs.iterdir() if p.is_file()]
    groups = []
    for d in folders:
        logs = [f for f in loose if f.name == f"{d.name}.log"]
        groups.append([d, *logs])
    placed = {f for g in groups for f in g}
    groups += [[f] for f in sorted(loose) if f not in placed]
    return groups


def _pack(part: Path, entries: list[Path], runs: Path) -> int:
    """``entries`` (paths under ``runs``) in one archive; its size in bytes."""
    # no time in the gzip header nor the members: the same folder, the same bytes
    with gzip.GzipFile(part, "wb", mtime=0) as z, tarfile.open(fileobj=z, mode="w") as t:
        for entry in entries:
            t.add(entry, arcname=f"runs/{entry.relative_to(runs).as_posix()}", filter=_same_bytes)
    return part.stat().st_size


def _split(entries: list[Path], runs: Path, trial: Path, max_bytes: int) -> list[list[Path]]:
    """``entries`` in consecutive parts that each pack under ``max_bytes``: a folder too big for
    one part is split at its children, so a run with a large checkpoint still commits, and a
    finished algorithm's checkpoints keep an archive of their own where they fit one. Each
    entry is packed once to learn its size; a part holds entries whose sizes sum under the
    limit (one stream compresses no worse than its pieces apart; ``repack`` checks each part)."""
    parts: list[list[Path]] = []
    current: list[Path] = []
    total = 0
    for entry in entries:
        size = _pack(trial, [entry], runs)
        if current and total + size < max_bytes:
            current.append(entry)
            total += size
            continue
        if current:
            parts.append(current)
        current, total = [], 0
        if size < max_bytes:
            current, total = [entry], size
        elif entry.is_dir() and any(entry.iterdir()):
            parts += _split(sorted(entry.iterdir()), runs, trial, max_bytes)
        else:
            raise ValueError(
                f"{entry.relative_to(runs).as_posix()}: {size:,} bytes packed, not under "
                f"{max_bytes:,}; leave out what it need not keep and pack it again"
            )
    return [*parts, current] if current else parts


def repack(packed: list[Path], tag: str, state_dir: Path, max_bytes: int = MAX_BYTES) -> list[Path]:
    """The new committed archives (the old ones of ``tag`` removed); ValueError, with nothing
    replaced, where an archive would be ``max_bytes`` or more or would not unpack whole."""
    cache = [p for p in packed if p.name == f"state_{tag}_cache.tgz"]
    if cache:
        raise ValueError(f"{cache[0].name} is the compile cache, not grid state")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        src = work / "src" / "runs"
        src.mkdir(parents=True)
        for p in packed:
            gpu_grid._extract(p, src)
        kept = work / "kept" / "runs"
        kept.mkdir(parents=True)
        for p in gpu_grid._archives(state_dir, tag):  # the committed: what the call did not pack
            gpu_grid._extract(p, kept)
        for entry in sorted(kept.iterdir()):
            if not (src / entry.name).exists():
                entry.rename(src / entry.name)
        new = work / "new"
        new.mkdir()
        parts = [
            part
            for group in _groups(src)
            for part in _split(group, src, work / "try.tgz", max_bytes)
        ]
        made = []
        for i, entries in enumerate(parts):
            made.append(new / f"state_{tag}_{i:02d}.tgz")
            if _pack(made[-1], entries, src) >= max_bytes:  # sizes summed were under it
                raise ValueError(f"{made[-1].name}: packed to {max_bytes:,} bytes or more")
        check = work / "check" / "runs"
        check.mkdir(parents=True)
        gpu_grid._unpack_state(check, tag, new)
        if _files(check) != _files(src):
            raise ValueError("the repacked archives do not unpack to the packed state")
        for old in gpu_grid._archives(state_dir, tag):
            old.unlink()
        state_dir.mkdir(parents=True, exist_ok=True)
        return [Path(p.replace(state_dir / p.name)) for p in made]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("packed", nargs="+", type=Path, help="the state archives a call returned")
    p.add_argument("--tag", required=True, help="the grid's --tag")
    p.add_argument("--state-dir", type=Path, default=ROOT / "benchmarks/results/gpu/state")
    p.add_argument("--max-bytes", type=int, default=MAX_BYTES)
    args = p.parse_args(argv)

    def work() -> list[str]:
        made = repack(args.packed, args.tag, args.state_dir, args.max_bytes)
        return [f"{f} {f.stat().st_size:,} bytes" for f in made]

    return cli_call("packed", args.packed, work)


def cli_call(name: str, files: list[Path], work: Callable[[], list[str]]) -> int:
    """``work()``'s lines printed and exit 0; one ``error:`` line and exit 2 where one of
    ``files`` (the argument ``name``) is missing or ``work`` finds an archive it cannot use."""
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        print(f"error: {name}: no such file {', '.join(missing)}", file=sys.stderr)
        return 2
    try:
        lines = work()
    except (ValueError, tarfile.TarError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
