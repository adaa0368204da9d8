"""The validation rule of docs/protocol.md, applied to the finished runs of stored sweeps.

    python benchmarks/validation_rule.py docs/reports/data/validation/NAME [...] [--out FILE]

An option passes when both parts hold:

1. *IQM*: at k = 1 its paired IQM difference to its reference (``benchmarks/validate.py``: the
   same seeds, tasks and demos) is decidedly above for one algorithm it ran, under either
   reading of a contextual policy, and decidedly below for none;
2. *failures*: for no algorithm it ran, at no k, does it fail more runs than its reference. A
   failed run is a seed × task row whose fine-tuned score is below the reports' threshold
   (``experiments.report.FAILED_SCORE``), which the IQM trims away when few seeds fail.

Part 2 was added after the quick preset's unclipped value passed part 1 on validation tasks and
then failed a seed on the test tasks; like part 1 it reads validation runs alone
(docs/protocol.md, "The rule"). Prints a Markdown table of every option's verdict under part 1
alone and under both; the options that only serve as references get none.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks import validate  # noqa: E402
from experiments.report import FAILED_SCORE  # noqa: E402


def failed_by_k(rows: list, algo: str, threshold: float = FAILED_SCORE) -> dict[int, int]:
    """``{k: number of algo's rows at k whose fine-tuned score is below threshold}``, every k
    of the rows present (0 where none failed)."""
    out: dict[int, int] = {}
    for r in rows:
        if r["algo"] == algo and r.get("score") is not None:
            out[r["k"]] = out.get(r["k"], 0) + (r["score"] < threshold)
    return out


def iqm_part(recs: list[dict]) -> tuple[bool, list[str]]:
    """Part 1 on one option's table records: (passes, the decided readings at k = 1)."""
    k1 = min(r["k"] for r in recs)
    above, below, decided = False, False, []
    for r in recs:
        if r["k"] != k1:
            continue
        readings = (("", r.get("vs_reference")), (" θ fixed", r.get("theta_fixed_vs_reference")))
        for reading, c in readings:
            if c is None or not c["decided"]:
                continue
            above |= c["iqm_diff"] > 0
            below |= c["iqm_diff"] < 0
            decided.append(f"{r['algo']}{reading} {c['iqm_diff']:+.3f}")
    return above and not below, decided


def failure_part(out: Path, name: str, res: dict) -> list[str]:
    """Part 2: each algorithm × k where the option fails more runs than its reference, as
    ``"algo k=K: n vs m"`` (empty: the part holds)."""
    worse = []
    for algo in res["algos"]:
        ref = validate.reference_run(out, name, algo)
        if ref is None:
            continue
        mine, theirs = failed_by_k(res["rows"], algo), failed_by_k(ref["rows"], algo)
        for k in sorted(mine):
            if mine[k] > theirs.get(k, 0):
                worse.append(f"{algo} k={k}: {mine[k]} vs {theirs.get(k, 0)}")
    return worse


def verdicts(out: Path, recs: list[dict] | None = None) -> list[dict]:
    """One verdict per option of the sweep folder ``out`` that is compared with a reference:
    ``{"option", "iqm_passes", "decided", "worse_failures", "passes"}``. ``recs``: the sweep's
    table (``validate.table``) where the caller has it, else built from every finished option
    in ``out``."""
    if recs is None:
        recs = validate.table(out, [p.parent.name for p in sorted(out.glob("*/results.json"))])
    names = list(dict.fromkeys(r["option"] for r in recs))
    # the preset's own runs, there only to be compared with
    only_references = {"previous", *validate.REFERENCES.values()} - set(validate.REFERENCES)
    found = []
    for name in names:
        mine = [r for r in recs if r["option"] == name]
        if name in only_references or not mine or all(r["vs_reference"] is None for r in mine):
            continue
        if any(r.get("same_config") for r in mine):  # a repeat varied nothing
            continue
        res = json.loads((out / name / "results.json").read_text())
        iqm, decided = iqm_part(mine)
        worse = failure_part(out, name, res)
        found.append({
            "option": name, "iqm_passes": iqm, "decided": decided,
            "worse_failures": worse, "passes": iqm and not worse,
        })  # fmt: skip
    return found


def markdown(folders: list[Path], tables: dict | None = None) -> str:
    """The verdicts of every sweep folder as one table; ``tables``: a folder's table
    records where the caller has them (``validate.main``), so they are not built again."""
    lines = [
        f"Failed run: fine-tuned score below {FAILED_SCORE:g}. "
        "`python benchmarks/validation_rule.py` (this file's docstring).",
        "",
        "| sweep | option | decided at k = 1 (IQM Δ) | part 1 (IQM) | more failed runs than "
        "the reference (algorithm, k: option vs reference) | the rule |",
        "|---|---|---|---|---|---|",
    ]
    for folder in folders:
        for v in verdicts(folder, (tables or {}).get(folder)):
            lines.append(
                f"| {folder.name} | {v['option']} | {', '.join(v['decided']) or '—'} | "
                f"{'passes' if v['iqm_passes'] else 'kept'} | "
                f"{'; '.join(v['worse_failures']) or '—'} | "
                f"{'**passes**' if v['passes'] else 'kept'} |"
            )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("folders", nargs="+", help="sweep folders of benchmarks/validate.py")
    p.add_argument("--out", default=None, help="also write the table to this file")
    args = p.parse_args(argv)
    folders = [Path(f) for f in args.folders]
    missing = [str(f) for f in folders if not any(f.glob("*/results.json"))]
    if missing:
        print(f"error: folders: no finished option in {', '.join(missing)}", file=sys.stderr)
        return 2
    text = markdown(folders)
    if args.out:
        Path(args.out).write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
