"""A paper grid inside one device call: experts per env, then every algorithm as its own process
on those experts, all at once on one card, each cut at the deadline and resumable; merged per
env and packed for the trip back (a device call returns only a few files of ≤ 16 MiB).

    python benchmarks/gpu_grid.py --deadline 540 --tag trpo \\
        --algos airl meta_airl policy_meta_airl meta_rnn [-- extra run.py flags]
    python benchmarks/gpu_grid.py --deadline 560 --tag paper --prefix mj --wheels .whl \\
        --envs half_cheetah_vel ant_vel --preset paper     # MuJoCo: the MJX wheels carried

Folders: experts in ``RUNS/PREFIX_exp_ENV``, algorithms in ``RUNS/PREFIX_TAG_ENV/ALGO``, each
algorithm's log beside its folder. ``--wheels DIR`` installs ``DIR/*.whl`` into /tmp/site for
the runs when ``--imports`` cannot be imported (the device image lacks mujoco-mjx and brax).

Each run folder's state (new, cut, finished) comes from ``experiments.rundir``: a finished run
is kept, a cut one resumed with ``--resume``, a new one started. ``--keep-state`` packs run
folders with their demos, and the cut ones with their checkpoints, into ``$OUT/state_TAG.tgz``
(in parts when too big, no more than a call returns; the compile cache into
``state_TAG_cache.tgz`` when it fits and a file is left); carry them back as
``runs/state_TAG*.tgz`` and the next call continues from them. Demo files over
``BIG_DEMOS`` bytes stay behind (MuJoCo's: 72 MB a seed): a resumed run rolls them out again
from the experts and goes on only where they come out as recorded (their sha256 in the .json;
``experiments.experiment``). ``--deterministic`` asks XLA for deterministic GPU kernels, which
that needs on a card. ``--extra ENV:ALGO='--set
...'`` adds flags to one run (a hyperparameter chosen on validation tasks for that pair
only). On a CPU the same command runs the same programs, slower
(tests/benchmarks/test_gpu_grid.py runs a tiny grid).

The device keeps nothing and a new checkout has no ``runs/``: copy a call's ``state_TAG*.tgz``
into ``--state-dir`` (benchmarks/results/gpu/state/) and commit them; the next call, in any
later session, unpacks from there the run folders its ``--runs`` lacks (``--state-from TAG``
adds another grid's, e.g. its experts for a rerun under a new tag). Each run is asked to
stop at a chunk boundary (``--stop-after``) ``STOP_BEFORE_S`` before the deadline, SIGINT
``GRACE_S`` before it.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tarfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._gpu import Deadline, install_wheels, machine_card, start, tail, wait_all  # noqa: E402
from experiments.rundir import CUT, FINISHED, RunDir  # noqa: E402
from metairl_jax.protocol import preset  # noqa: E402

ENVS = ("point_mass", "point_mass_friction")
ALGOS = ("airl", "meta_airl", "policy_meta_airl", "meta_rnn")
MIN_LEFT_S = 240  # less leaves no time past the unpacking, the demos and a compile
GRACE_S = 40  # a cut process gets SIGINT this long before the deadline, to checkpoint and exit
STOP_BEFORE_S = 60  # and is asked to stop at a chunk boundary (--stop-after) this long before it
# Neither the device machine nor a new checkout keeps ignored folders, so the state a grid
# continues from is committed here (docs/reports/data/gpu/README.md, "Grid state ...").
STATE_DIR = Path(__file__).resolve().parent / "results" / "gpu" / "state"
MAX_RETURNED = 16_000_000  # bytes: a device call returns no bigger file
MAX_FILES = 8  # and no more files than this
BIG_DEMOS = 2_000_000  # bytes: a demo file over this is left out of the state
DETERMINISTIC = "--xla_gpu_deterministic_ops=true"
ALL_RUN = "all"  # --one-process: the one run folder per env holding every algorithm


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python benchmarks/gpu_grid.py", description=__doc__)
    p.add_argument("--deadline", type=float, required=True, help="seconds for the whole call")
    p.add_argument("--tag", required=True, help="names runs/PREFIX_TAG_ENV/ALGO and the archives")
    p.add_argument("--envs", nargs="+", default=list(ENVS))
    p.add_argument("--algos", nargs="*", default=list(ALGOS), help="none given: experts only")
    p.add_argument("--preset", default="paper")
    p.add_argument("--prefix", default="pm", help="names the folders (PointMass records: pm)")
    p.add_argument("--wheels", action="append", default=[], metavar="DIR", help="wheels to add")
    p.add_argument("--imports", default="mujoco.mjx, brax", help="what the wheels provide")
    p.add_argument("--runs", default="runs", help="where the run folders live")
    p.add_argument("--out", default=os.environ.get("OUT", "/tmp/out"), help="what goes back")
    p.add_argument("--keep-state", action="store_true", help="pack checkpoints to carry back")
    p.add_argument(
        "--deterministic",
        action="store_true",
        help=f"runs with XLA_FLAGS={DETERMINISTIC} (rollouts repeat bit for bit on one card)",
    )
    p.add_argument(
        "--one-process",
        action="store_true",
        help="per env, one process runs the algorithms one after another (folder ALL_RUN) "
        "instead of one process each at once on the card",
    )
    p.add_argument(
        "--stop-after",
        type=float,
        default=None,
        metavar="S",
        help=f"ask every run to stop at a chunk boundary after S seconds (default: "
        f"{STOP_BEFORE_S} s before the deadline)",
    )
    p.add_argument(
        "--state-dir",
        default=str(STATE_DIR),
        help="committed state_TAG*.tgz to start from (run folders not in --runs are unpacked)",
    )
    p.add_argument(
        "--state-from",
        action="append",
        default=[],
        metavar="TAG",
        help="also unpack the committed state of grid TAG (its experts, for a new tag's runs)",
    )
    p.add_argument("--extra", action="append", default=[], metavar="ENV:ALGO=FLAGS")
    p.add_argument(
        "--expert-flags", default="", help="flags for the expert runs (default: the preset's)"
    )
    p.add_argument("run_flags", nargs=argparse.REMAINDER, help="after --: flags for every run")
    return p


def _extras(items: list[str]) -> dict[tuple[str, str], list[str]]:
    out = {}
    for item in items:
        pair, _, flags = item.partition("=")
        env, _, algo = pair.partition(":")
        if not (env and algo and flags):
            raise SystemExit(f"error: --extra {item!r}: write ENV:ALGO='--set FIELD=VALUE ...'")
        out[(env, algo)] = shlex.split(flags)
    return out


def _archives(folder: Path, tag: str) -> list[Path]:
    found = [*folder.glob(f"state_{tag}.tgz"), *folder.glob(f"state_{tag}_*.tgz")]
    return sorted(f for f in found if f.is_file())


def _under(name: str, top: str) -> str:
    """An archived path with its first part (the packing machine's runs folder) now ``top``."""
    rest = name.split("/", 1)[1:]
    return "/".join([top, *rest])


def _members(t: tarfile.TarFile, runs: Path) -> list[tarfile.TarInfo]:
    """The archive's members renamed into ``runs``: an archive packed from ``runs/`` unpacks
    into a ``--runs`` of any name (hard links, a run's demos, follow their files)."""
    members = t.getmembers()
    for m in members:
        m.name = _under(m.name, runs.name)
        if m.islnk():
            m.linkname = _under(m.linkname, runs.name)
    return members


def _extract(f: Path, runs: Path, members=None) -> None:
    with tarfile.open(f) as t:
        chosen = [m for m in _members(t, runs) if members is None or members(m)]
        base = runs.absolute().parent
        try:
            t.extractall(base, members=chosen, filter="tar")
        except TypeError:  # a Python without extraction filters
            t.extractall(base, members=chosen)


def _unpack_state(runs: Path, tag: str, committed: Path | None = None, also=()) -> None:
    """State carried into ``runs`` (renamed ``.done`` once unpacked), then the committed state
    in ``committed`` (left as it is) of ``tag`` and of the grids ``also``: from the latter only
    run folders that ``runs`` lacks, so a warm machine's newer folders are never replaced by an
    older commit."""
    base = runs.absolute().parent
    for f in _archives(runs, tag):
        _extract(f, runs)
        f.rename(f.with_name(f.name + ".done"))
        print(f"unpacked {f}", flush=True)
    if committed is None or not committed.is_dir():
        return
    present = {d.relative_to(base).as_posix() for d in _run_folders(runs)}
    archives = [a for t in dict.fromkeys((tag, *also)) for a in _archives(committed, t)]
    # over all archives: a run folder too big for one is committed split at its subfolders
    owners: set[str] = set()
    for f in archives:
        with tarfile.open(f) as t:
            ends = (m.name for m in _members(t, runs) if m.name.endswith("/config.json"))
            owners |= {n[: -len("/config.json")] for n in ends}
    folders = sorted(owners, key=len, reverse=True)

    def missing(m: tarfile.TarInfo) -> bool:
        own = next((d for d in folders if m.name == d or m.name.startswith(d + "/")), None)
        return own not in present if own else not (base / m.name).exists()

    for f in archives:
        _extract(f, runs, missing)
        print(f"unpacked the committed {f.name} (what {runs} lacks)", flush=True)


def _run_folders(runs: Path) -> list[Path]:
    """Every folder under ``runs`` that holds a config.json: a run or an expert run."""
    return [c.parent for c in runs.absolute().rglob("config.json")] if runs.is_dir() else []


def _demo_file(name: str) -> bool:
    """A run's demos: ``demos.npz``, or ``demos_seedN.npz`` when every seed draws its own."""
    name = Path(name).name
    return name.startswith("demos") and name.endswith(".npz")


def _big_demos(name: str, size: int) -> bool:
    return _demo_file(name) and size > BIG_DEMOS


def _spent_checkpoints(run: Path) -> list[Path]:
    """The resume points of what a cut run has finished (its results keep them): Table 1's
    ground-truth row's, and of each finished algorithm its adaptation, reoptimisation and
    context checkpoints and every meta-training step but the last, which holds the
    meta-learned parameters that ``--meta-from`` and ``experiments.trace`` read."""
    ckpts = run / "checkpoints"
    spent = []
    if (run / "reopt_ground_truth.json").exists():
        spent += sorted(ckpts.glob("ground_truth_reopt"))
    for a in RunDir(run).finished_algos():
        spent += sorted(ckpts.glob(f"{a}_adapt")) + sorted(ckpts.glob(f"{a}_reopt"))
        spent += sorted(ckpts.glob(f"{a}_context_*"))
        steps = sorted(
            (d for d in ckpts.glob(f"{a}/*") if d.name.isdigit()), key=lambda d: int(d.name)
        )
        spent += steps[:-1]
    return spent


def _pack(path: Path, folders: list[Path], base: Path, results_only: bool = True):
    """``results_only``: checkpoints and demo files left out wherever they are; ``.lock``
    files (a live process's), demo files too big to come back (``BIG_DEMOS``) and the spent
    checkpoints of finished algorithms (``_spent_checkpoints``) always."""
    left: list[int] = []
    spent = {
        str(c.absolute().relative_to(base))
        for d in folders
        if d.is_dir()
        for run in (d, *[s for s in d.iterdir() if s.is_dir()])
        for c in _spent_checkpoints(run)
    }

    def keep(info: tarfile.TarInfo):
        parts = Path(info.name).parts
        # a hard link (a run's demos linked to the experts' common ones) is packed with size 0:
        # judged by its file's size, it stays behind with the file it links to, else it would
        # point at a member the archive lacks and stop the unpacking
        size = (base / info.name).stat().st_size if info.islnk() else info.size
        if _big_demos(info.name, size):
            if not info.islnk():  # a link's data is the file's, counted once
                left.append(size)
            return None
        if results_only and ("checkpoints" in parts or _demo_file(info.name)):
            return None
        if any(info.name == s or info.name.startswith(s + "/") for s in spent):
            return None
        return None if parts[-1] == ".lock" else info

    with tarfile.open(path, "w:gz") as t:
        for d in folders:
            if d.exists():
                name = str(d.absolute().relative_to(base))  # --runs may be relative
                t.add(d, arcname=name, filter=keep)
    if left:
        print(
            f"{path.name}: {len(left)} demo files ({sum(left):,} bytes) left out; the runs roll "
            "them out again from the experts",
            flush=True,
        )


def _size(path: Path) -> int:
    """Bytes that ``_pack`` would take from ``path``."""
    files = (path.rglob("*") if path.is_dir() else [path]) if path.exists() else []
    sizes = [(f.name, f.stat().st_size) for f in files if f.is_file()]
    return sum(n for name, n in sizes if not _big_demos(name, n))


def _slots(out: Path) -> int:
    return MAX_FILES - sum(1 for f in out.iterdir() if f.is_file())


def _pieces(folders: list[Path]) -> list[Path]:
    """What the state holds, in the order it is packed while a call's files last: first what
    is small and needed by all, the finished runs' results without checkpoints or demos (the
    grid only reads their results) and the experts' folder (parameters and keys) without its
    training checkpoints; then each cut run whole, checkpoints and demos, to resume from."""
    small, runs = [], []
    for d in folders:
        if not d.exists():
            continue
        if not d.is_dir():
            small.append(d)
        elif RunDir(d).state == FINISHED:  # the experts' folder: every run reads it
            small += [f for f in sorted(d.iterdir()) if f.name != "checkpoints"]
        else:
            for s in sorted(d.iterdir()):
                if s.is_dir() and RunDir(s).state == FINISHED:
                    small += [
                        f for f in sorted(s.iterdir())
                        if f.name != "checkpoints" and not _demo_file(f.name)
                    ]  # fmt: skip
                else:
                    (runs if s.is_dir() else small).append(s)
    return small + runs


def _pack_state(out: Path, tag: str, folders: list[Path], base: Path, slots: int) -> None:
    """Checkpoints of the runs to resume in ``state_TAG.tgz``; when that is too big to come
    back (MuJoCo checkpoints: several MB per algorithm), in ``state_TAG_NN.tgz`` parts of whole
    runs. A call returns at most ``slots`` more files: parts beyond that are named and dropped."""
    pieces = _pieces(folders)
    whole = out / f"state_{tag}.tgz"
    _pack(whole, pieces, base, results_only=False)
    if whole.stat().st_size < MAX_RETURNED:
        return
    whole.unlink()
    groups: list[list[Path]] = [[]]
    for piece in pieces:  # greedy by uncompressed size: checkpoints hardly compress
        if groups[-1] and sum(map(_size, groups[-1])) + _size(piece) > 0.9 * MAX_RETURNED:
            groups.append([])
        groups[-1].append(piece)
    for i, group in enumerate(groups):
        part = out / f"state_{tag}_{i:02d}.tgz"
        if i >= slots:
            names = " ".join(str(p.absolute().relative_to(base)) for p in group)
            print(f"{part.name}: not packed, a call returns no more files: {names}", flush=True)
            continue
        _pack(part, group, base, results_only=False)
        if part.stat().st_size >= MAX_RETURNED:
            print(f"{part.name}: too big to come back ({part.stat().st_size:,} bytes)", flush=True)


def run_env(runs: Path, *, deterministic: bool, base=None) -> dict[str, str]:
    """The environment of the runs: this checkout importable, the compile cache in ``runs``."""
    env = dict(os.environ if base is None else base, PYTHONUNBUFFERED="1", METAIRL_NO_BAR="1")
    root = str(Path(__file__).resolve().parents[1])  # the runs import experiments from here
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [root, env.get("PYTHONPATH")]))
    env.setdefault("JAX_COMPILATION_CACHE_DIR", str((runs / "jax_cache").absolute()))
    if deterministic:
        env["XLA_FLAGS"] = " ".join(filter(None, [env.get("XLA_FLAGS"), DETERMINISTIC]))
    return env


def run_grid(args) -> int:
    deadline = Deadline(args.deadline)
    if deadline.left() < MIN_LEFT_S:  # a queue's later step with the lease nearly spent
        print(f"{deadline.left():.0f} s left of the lease, under {MIN_LEFT_S}: nothing run")
        return 0
    runs, out = Path(args.runs), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs.mkdir(parents=True, exist_ok=True)
    base = runs.absolute().parent
    extras = _extras(args.extra)
    flags = [f for f in args.run_flags if f != "--"]
    env = run_env(runs, deterministic=args.deterministic)
    py = [sys.executable, "-m", "experiments.run"]
    _unpack_state(runs, args.tag, Path(args.state_dir), args.state_from)
    t0 = time.monotonic()
    install_wheels(args.wheels, args.imports, env, out / "pip.log")
    (out / "card.txt").write_text(machine_card(env))
    print((out / "card.txt").read_text().strip().replace("\n", " | "), flush=True)
    pre = args.prefix

    def stop_flag() -> list[str]:
        after = args.stop_after
        after = max(deadline.left() - STOP_BEFORE_S, 0) if after is None else after
        return ["--stop-after", f"{after:.0f}"]

    def experts_dir(e: str) -> Path:
        return runs / f"{pre}_exp_{e}"

    def grid_dir(e: str) -> Path:
        return runs / f"{pre}_{args.tag}_{e}"

    # experts, one process per env, the card's memory split between them
    todo = [e for e in args.envs if RunDir(experts_dir(e)).state != FINISHED]
    mem = {"XLA_PYTHON_CLIENT_MEM_FRACTION": f"{0.9 / max(len(todo), 1):.3f}"}
    procs = []
    for e in todo:
        exp = experts_dir(e)
        if RunDir(exp).state == CUT:
            cmd = py + ["--resume", str(exp), "--no-report"]
        else:  # the preset's test tasks, so that the algorithms' runs accept these experts
            n_test = preset(args.preset, e).n_test_tasks
            cmd = py + [
                "--algo", "expert", "--env", e, "--preset", args.preset, "--seeds", "1",
                "--test-tasks", str(n_test), "--demos", "1", "--out", str(exp), "--no-report",
                *shlex.split(args.expert_flags),
            ]  # fmt: skip
        procs.append(start(cmd + stop_flag(), runs / f"{exp.name}.log", {**env, **mem}))
    wait_all(procs, deadline, GRACE_S)
    ready = [e for e in args.envs if RunDir(experts_dir(e)).state == FINISHED]
    print(f"[{time.monotonic() - t0:.0f}s] experts ready: {' '.join(ready) or 'none'}", flush=True)

    # every algorithm of every env with experts, at once, the card's memory split between them
    # one unit per (env, algorithm), or with --one-process per env: (env, folder name, algos)
    if args.one_process and extras:
        raise SystemExit("error: --extra sets one algorithm's flags: not with --one-process")
    units = (
        [(e, ALL_RUN, args.algos) for e in ready if args.algos]
        if args.one_process
        else [(e, a, [a]) for e in ready for a in args.algos]
    )
    left = [u for u in units if RunDir(grid_dir(u[0]) / u[1]).state != FINISHED]
    mem = env.get("XLA_PYTHON_CLIENT_MEM_FRACTION") or f"{0.9 / max(len(left), 1):.3f}"
    procs = []
    for e, name, algos in left:
        folder = grid_dir(e) / name
        if RunDir(folder).state == CUT:
            cmd = py + ["--resume", str(folder), "--no-report"]
        else:
            cmd = py + [
                "--algo", ",".join(algos), "--env", e, "--preset", args.preset, "--experts",
                str(experts_dir(e)), "--out", str(folder), "--no-report",
                *flags, *extras.get((e, name), []),
            ]  # fmt: skip
        log = grid_dir(e) / f"{name}.log"
        procs.append(start(cmd + stop_flag(), log, {**env, "XLA_PYTHON_CLIENT_MEM_FRACTION": mem}))
    wait_all(procs, deadline, GRACE_S)
    print(f"[{time.monotonic() - t0:.0f}s] algorithms done", flush=True)
    for e, name, _ in units:
        print(f"--- {e} {name} ({RunDir(grid_dir(e) / name).state})", flush=True)
        print(tail(grid_dir(e) / f"{name}.log"), flush=True)

    # merge what finished, pack results (no checkpoints, no demos) and the experts' records
    packed = []
    for e in args.envs:
        top = grid_dir(e)
        names = [ALL_RUN] if args.one_process else args.algos
        parts = [str(top / a) for a in names if RunDir(top / a).state == FINISHED]
        print(f"{e}: finished {' '.join(parts) or 'none'}", flush=True)
        if parts:
            with open(top / "merge.log", "w") as f:
                subprocess.run(
                    [sys.executable, "-m", "experiments.hosts", str(top), "--algos", *parts],
                    stdout=f, stderr=subprocess.STDOUT, env=env, check=False,
                )  # fmt: skip
        packed += [top, experts_dir(e), runs / f"{experts_dir(e).name}.log"]
    results = out / f"{pre}_{args.tag}.tgz"  # first: what a call must never lose
    _pack(results, packed, base)
    if results.stat().st_size >= MAX_RETURNED:
        size = results.stat().st_size
        print(f"{results.name}: too big to come back ({size:,} bytes)", flush=True)
    if args.keep_state:
        _pack_state(out, args.tag, packed, base, _slots(out))
        cache = out / f"state_{args.tag}_cache.tgz"
        if _slots(out) > 0:  # the compile cache only saves time: it comes last
            _pack(cache, [runs / "jax_cache"], base, results_only=False)
            if cache.stat().st_size >= MAX_RETURNED:
                cache.unlink()
    for f in sorted(out.iterdir()):
        print(f"{f.name} {f.stat().st_size:,} bytes", flush=True)
    return 0


def main(argv=None) -> int:
    return run_grid(build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
