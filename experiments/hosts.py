"""Several hosts: each runs a block of the seeds on its own devices; host 0 merges.

Seeds are independent runs, so hosts need no collectives: process p of N takes the
contiguous seed block ``seed_block(seeds, N, p)`` (the same RNG keys as in a one-host run),
writes a complete run folder ``OUT/host-p/`` and, when finished, ``OUT/host-p/done.json``.
Process 0 then waits for every host's marker and merges their ``results.json`` into
``OUT/results.json`` / ``results.csv`` / report (``python -m experiments.hosts OUT`` does the
same by hand, e.g. after resuming one host with ``--resume OUT/host-p``). The run folder must
be on a file system all hosts share.

``jax.distributed.initialize`` is called with ``--coordinator HOST:PORT --num-processes N
--process-id P`` (or the env vars ``METAIRL_COORDINATOR``, ``METAIRL_NUM_PROCESSES``,
``METAIRL_PROCESS_ID``); each process meshes only its local devices.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

import jax
import numpy as np

from metairl_jax import algorithms as registry
from metairl_jax.algorithms.config import group_owner
from metairl_jax.fileio import atomic_write_json
from metairl_jax.protocol import ConfigError, flat_fields, from_dict, to_dict

from . import report as rep
from .results import summarize, timing_record, write_curves_csv, write_results_csv


@dataclasses.dataclass(frozen=True)
class Hosts:
    num_processes: int = 1
    process_id: int = 0
    coordinator: str | None = None

    @property
    def multi(self) -> bool:
        return self.num_processes > 1


def from_args(args) -> Hosts:
    def pick(flag, var, cast):
        v = getattr(args, flag, None)
        if v is None and os.environ.get(var):
            try:
                v = cast(os.environ[var])
            except ValueError:
                raise ConfigError(f"{var}={os.environ[var]!r} is not valid") from None
        return v

    n = pick("num_processes", "METAIRL_NUM_PROCESSES", int) or 1
    p = pick("process_id", "METAIRL_PROCESS_ID", int) or 0
    coord = pick("coordinator", "METAIRL_COORDINATOR", str)
    if n < 1 or not 0 <= p < n:
        raise ConfigError(f"--process-id {p} must be in [0, {n}) and --num-processes >= 1")
    if n > 1 and not coord:
        raise ConfigError("--num-processes > 1 needs --coordinator HOST:PORT (process 0's)")
    return Hosts(n, p, coord)


def seed_block(seeds: int, n: int, p: int) -> tuple[int, int]:
    """(first seed, count) of process ``p``: contiguous, sizes differing by at most one."""
    if seeds < n:
        raise ConfigError(f"{seeds} seeds cannot be split over {n} processes (one seed at least)")
    base, extra = divmod(seeds, n)
    first = p * base + min(p, extra)
    return first, base + (1 if p < extra else 0)


def initialize(h: Hosts) -> None:
    jax.distributed.initialize(
        h.coordinator, num_processes=h.num_processes, process_id=h.process_id
    )


def host_dir(out: Path, p: int) -> Path:
    return Path(out) / f"host-{p}"


def mark_done(out: Path, p: int) -> None:
    atomic_write_json(host_dir(out, p) / "done.json", {"process_id": p, "time": time.time()})


def wait_for(out: Path, n: int, timeout_s: float, poll_s: float = 2.0) -> None:
    deadline = time.time() + timeout_s
    missing = [p for p in range(n) if not (host_dir(out, p) / "done.json").is_file()]
    while missing and time.time() < deadline:
        time.sleep(poll_s)
        missing = [p for p in range(n) if not (host_dir(out, p) / "done.json").is_file()]
    if missing:
        raise ConfigError(
            f"hosts {missing} have not finished after {timeout_s:.0f}s; merge later with "
            f"python -m experiments.hosts {out}"
        )


def _write_csv_and_report(out: Path, merged: dict, algos_t: dict, report: bool) -> None:
    """The merged folder's results.csv, curves.csv and, if ``report``, its figure and tables."""

    write_results_csv(out, merged["rows"], algos_t)
    write_curves_csv(out, merged["rows"], merged["curves"])
    if report:
        rep.build(out)


def merge_timing(parts: list[dict]) -> dict:
    """One algorithm's timing over hosts that ran side by side: the longest of each time
    (``*_s``), the sum of each count; a host's resume point (``resumed_after``, only in a
    resumed host's timing) is kept per host, ``None`` for a host that was not resumed."""
    merged = {
        f: max(t[f] for t in parts) if f.endswith("_s") else sum(t[f] for t in parts)
        for f in parts[0]
        if f != "resumed_after"
    }
    if any("resumed_after" in t for t in parts):
        merged["resumed_after"] = [t.get("resumed_after") for t in parts]
    return merged


def merge(out: Path, report: bool = True) -> dict:
    """Merges ``OUT/host-*/results.json`` into ``OUT/results.json`` (+ csv, timing, report)."""

    out = Path(out)
    parts = sorted(out.glob("host-*/results.json"), key=lambda p: int(p.parent.name[5:]))
    if not parts:
        raise ConfigError(f"no host-*/results.json under {out}")
    res = [json.loads(p.read_text()) for p in parts]
    timings = [json.loads((p.parent / "timing.json").read_text()) for p in parts]
    seeds = [r["config"]["seeds"] for r in res]
    first = res[0]
    cfg_d = {**first["config"], "seeds": sum(seeds), "first_seed": res[0]["config"]["first_seed"]}
    cfg = from_dict(cfg_d)
    cfg_d = to_dict(cfg)  # fields newer than the run folders take their defaults
    rows = sorted(
        (row for r in res for row in r["rows"]),
        key=lambda row: (
            first["algos"].index(row["algo"]),
            row["seed"],
            row["test_task"],
            row["k"],
        ),
    )
    curves = {}
    for algo in first["algos"]:
        loss = {
            k: [
                sum(w * r["curves"][algo]["loss"][k][i] for w, r in zip(seeds, res, strict=True))
                / sum(seeds)
                for i in range(len(v))
            ]
            for k, v in first["curves"][algo]["loss"].items()
        }
        curves[algo] = {"steps": first["curves"][algo]["steps"], "loss": loss}
    merged = {
        **first,
        "config": cfg_d,
        "rows": rows,
        "curves": curves,
        "summary": summarize(rows, cfg),
        "hosts": len(res),
    }
    atomic_write_json(out / "results.json", merged)
    algos_t = {a: merge_timing([t["algos"][a] for t in timings]) for a in timings[0]["algos"]}
    atomic_write_json(
        out / "timing.json",
        {
            "machine": timings[0]["machine"],
            "algos": algos_t,
            "hosts": [t["machine"] for t in timings],
        },
    )
    _write_csv_and_report(out, merged, algos_t, report)
    return merged


def same_experts(a: dict, b: dict, rel: float = 1e-4) -> bool:
    """Equal expert blocks, losses to ``rel``: processes on one GPU that roll out the same
    demos from the same experts may sum a float32 loss in another order (seen on an H200:
    HalfCheetahVel zero-action losses 253.38192 vs 253.38184; AntVel's, summed over a longer
    observation, 501.99292 vs 501.99304, 1.9e-5 apart)."""

    def same(x, y) -> bool:
        if isinstance(x, str | None) or isinstance(y, str | None):  # split, demo policy
            return x == y
        return np.shape(x) == np.shape(y) and np.allclose(x, y, rtol=rel, atol=rel)

    return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)


def config_differences(a: dict, b: dict) -> dict:
    """Dotted fields whose values differ, with ``b``'s value."""
    fa, fb = flat_fields(a), flat_fields(b)
    return {k: fb.get(k) for k in fa.keys() | fb.keys() if fa.get(k) != fb.get(k)}


def _reads(algo: str, field: str) -> bool:
    """Whether ``algo`` reads the dotted config ``field``: an option group that one algorithm
    alone reads (``meta.meta_rnn.*``, a plug-in's ``meta.NAME.*``) is no setting of the others,
    whom a merged report would otherwise list it for."""
    parts = field.split(".")
    owner = group_owner(parts[1]) if len(parts) > 2 and parts[0] == "meta" else None
    return owner is None or owner == algo


def algo_overrides(first: dict, configs: dict[str, dict]) -> dict[str, dict]:
    """Per algorithm (``configs``: its run's config), the fields it reads on which the runs
    differ, with its own value; none where they agree (``first``: the config a merged report
    prints, whose values the others are "the rest as above" of)."""
    own = {
        a: {k: v for k, v in config_differences(first, c).items() if _reads(a, k)}
        for a, c in configs.items()
    }
    fields = sorted({k for d in own.values() for k in d})
    flat0 = flat_fields(first)
    per_algo = {a: {k: own[a].get(k, flat0.get(k)) for k in fields if _reads(a, k)} for a in own}
    return {a: d for a, d in per_algo.items() if d}


def merge_algos(out: Path, parts: list[Path], report: bool = True, replace: bool = False) -> dict:
    """Merges run folders that ran *different algorithms* on the same config and data (e.g.
    one process per algorithm on one GPU, each with ``--experts`` from one expert run) into
    ``OUT/results.json`` (+ csv, timing, report). Rows keep their seeds; the demos' reference
    losses must be identical, the algorithms disjoint, and the configs identical but for
    ``meta.*`` hyperparameters (e.g. a Reptile step chosen per algorithm on validation tasks),
    which the merged file records per algorithm under ``algo_overrides``. ``replace``: an
    algorithm in several folders is taken from the last (one rerun after a value of its own
    changed), not refused."""

    out = Path(out)
    res, timings = [], []
    for p in parts:
        path = Path(p) / "results.json"
        if not path.is_file():
            raise ConfigError(f"{path} not found (that run has not finished an algorithm)")
        res.append(json.loads(path.read_text()))
        timings.append(json.loads((Path(p) / "timing.json").read_text()))
    for r in res:  # a folder from before a config field existed has that field's default
        r["config"] = to_dict(from_dict(r["config"]))
    first = res[0]
    for p, r in zip(parts, res, strict=True):
        if any(not k.startswith("meta.") for k in config_differences(first["config"], r["config"])):
            raise ConfigError(f"{p}: its config differs from {parts[0]}'s; cannot merge")
        if not same_experts(r["experts"], first["experts"]):
            raise ConfigError(f"{p}: its experts differ from {parts[0]}'s; cannot merge")
    every = [a for r in res for a in r["algos"]]
    shared = sorted({a for a in every if every.count(a) > 1})
    if shared and not replace:
        raise ConfigError(
            f"the folders share algorithms ({', '.join(shared)}); cannot merge (--replace takes "
            "each from the last folder that has it)"
        )
    owner = {a: i for i, r in enumerate(res) for a in r["algos"]}  # the last folder with each
    order = registry.names()
    algos = sorted(owner, key=lambda a: order.index(a) if a in order else len(order))
    per_algo = algo_overrides(first["config"], {a: res[i]["config"] for a, i in owner.items()})
    cfg = from_dict(first["config"])
    rows = sorted(
        (row for a, i in owner.items() for row in res[i]["rows"] if row["algo"] == a),
        key=lambda row: (algos.index(row["algo"]), row["seed"], row["test_task"], row["k"]),
    )
    merged = {
        **first,
        "algos": algos,
        "rows": rows,
        "curves": {a: res[owner[a]]["curves"][a] for a in algos},
        "summary": summarize(rows, cfg),
    }
    if per_algo:  # "config" is the first folder's; these algorithms ran with their own values
        merged["algo_overrides"] = {a: per_algo[a] for a in algos if a in per_algo}
    atomic_write_json(out / "results.json", merged)
    # each algorithm with its part's times and machine (a resumed part's own, where it names one)
    extras = {}
    for a in algos:
        t = timings[owner[a]]
        extras[a] = {"timing": t["algos"][a], "machine": t.get("machines", {}).get(a, t["machine"])}
    timing = timing_record(
        extras,
        timings[0]["machine"],
        {"parts": [str(p) for p in parts], "data_s": max(t.get("data_s", 0.0) for t in timings)},
    )
    atomic_write_json(out / "timing.json", timing)
    _write_csv_and_report(out, merged, timing["algos"], report)
    return merged


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m experiments.hosts",
        description="Merge the results of a multi-process run (RUN_DIR/host-*/) into RUN_DIR, "
        "or with --algos the run folders of other algorithms (same env, tasks and demos) "
        "into OUT.",
    )
    p.add_argument("out", metavar="RUN_DIR", help="the run folder to merge into")
    p.add_argument(
        "--algos", nargs="+", metavar="DIR", help="run folders of single algorithms to merge"
    )
    p.add_argument(
        "--replace",
        action="store_true",
        help="with --algos: an algorithm in several folders comes from the last of them",
    )
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)  # --help and bad usage exit before any disk access
    if args.replace and not args.algos:
        parser.error("--replace goes with --algos, the folders of algorithms to merge")
    target = Path(args.out)
    try:
        target.mkdir(parents=True, exist_ok=True)
        if args.algos:
            merge_algos(target, [Path(d) for d in args.algos], replace=args.replace)
        else:
            merge(target)
    except (ConfigError, FileNotFoundError, KeyError, json.JSONDecodeError) as e:
        print(f"error: cannot merge into {target}: {e}", file=sys.stderr)
        return 2
    print(f"merged into {target / 'results.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
