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
The rule's code is ``benchmarks/validate.py``'s (``verdicts``), which prints the same verdicts
after a sweep's table; this is its command line over stored sweeps.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.validate import markdown  # noqa: E402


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
