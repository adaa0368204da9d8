"""How long a whole paper grid (``--algo all --preset paper``, one env) would take on this
machine, projected from two short runs of the same grid with cut budgets, when the whole one
does not fit a session (on a 2-core CPU it takes hours).

    M="--set meta.meta_iterations=5 --set meta.adapt_timesteps=100000"
    METAIRL_COMPILE_CACHE=/tmp/gc python -m experiments.run --algo all --preset paper \\
        --env point_mass $M --out runs/cut_cold                      # fills the cache
    METAIRL_COMPILE_CACHE=/tmp/gc python -m experiments.run --algo all --preset paper \\
        --env point_mass $M --experts runs/cut_cold --out runs/cut_warm
    python benchmarks/grid_projection.py runs/cut_cold runs/cut_warm [--record FILE]

The first run's data stage (experts with their restarts, demos, ground-truth reoptimisation)
already has the full budget and is taken as measured. Per algorithm, from the second run
(compiled programs loaded from the cache, experts reused): meta-training seconds scaled by
the preset's meta-iterations over the cut ones, adaptation seconds by the preset's test-task
steps over the cut ones, the rest (reoptimisation at its full budget, EPIC, results) as
measured; plus the compilation the cache saved (first run's wall minus the second's). Both
budgets are linear in these counts: every meta-iteration and every evaluation block is the
same jitted call.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import append_record  # noqa: E402


def _read(run: Path) -> tuple[dict, dict]:
    try:
        cfg = json.loads((run / "config.json").read_text())["config"]
        timing = json.loads((run / "timing.json").read_text())
    except (OSError, KeyError, ValueError) as e:
        sys.exit(f"error: {run} is not a finished run folder ({e})")
    return cfg, timing


def project(cold: Path, warm: Path) -> dict:
    from metairl_jax.protocol import preset

    cfg_c, t_c = _read(cold)
    cfg_w, t_w = _read(warm)
    if cfg_c["meta"] != cfg_w["meta"] or cfg_c["env"] != cfg_w["env"]:
        sys.exit("error: the two runs must have the same env and meta config")
    full = preset(cfg_c["preset"], cfg_c["env"]).meta
    m_scale = full.meta_iterations / cfg_w["meta"]["meta_iterations"]
    a_scale = full.adapt_timesteps / cfg_w["meta"]["adapt_timesteps"]
    algos = {}
    for name, w in t_w["algos"].items():
        c = t_c["algos"][name]
        parts = {
            "meta_train_s": w["meta_train_s"] * m_scale,
            "adapt_s": w["adapt_s"] * a_scale,
            "rest_s": w["wall_s"] - w["meta_train_s"] - w["adapt_s"],
            "compile_s": max(0.0, c["wall_s"] - w["wall_s"]),
        }
        algos[name] = {**parts, "total_s": sum(parts.values())}
    total = t_c["data_s"] + sum(a["total_s"] for a in algos.values())
    return {
        "env": cfg_c["env"],
        "preset": cfg_c["preset"],
        "meta_scale": m_scale,
        "adapt_scale": a_scale,
        "data_s": t_c["data_s"],
        "algos": algos,
        "total_s": total,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("cold", type=Path, help="the first cut run (filled the compile cache)")
    p.add_argument("warm", type=Path, help="the second cut run (read it; --experts cold)")
    p.add_argument("--record", default=None, help="append the projection as one JSON line")
    args = p.parse_args()
    res = project(args.cold, args.warm)
    print(
        f"{res['env']}, {res['preset']} preset: meta-training × {res['meta_scale']:g}, "
        f"adaptation × {res['adapt_scale']:g}"
    )
    print(f"data (experts, demos, ground truth), measured: {res['data_s'] / 60:6.1f} min")
    for name, a in res["algos"].items():
        print(
            f"{name:>17}: meta-training {a['meta_train_s'] / 60:6.1f}, adaptation "
            f"{a['adapt_s'] / 60:6.1f}, rest {a['rest_s'] / 60:5.1f}, compile "
            f"{a['compile_s'] / 60:4.1f}, total {a['total_s'] / 60:6.1f} min"
        )
    print(f"projected whole grid: {res['total_s'] / 60:.1f} min")
    if args.record:
        append_record(args.record, {"bench": "grid_projection", **res})


if __name__ == "__main__":
    main()
