"""The non-vacuity counts of the property-based tests under several hypothesis versions, against the minimums the
tests require (``tests/cases.py``): the margin each minimum keeps below the smallest count measured.

Run the tests once per version with ``CASE_COUNTS_LOG`` set, then summarise, e.g.::

    for v in 6.100.0 6.155.2 6.177.3; do
        pip install --no-deps --target /tmp/hyp-$v hypothesis==$v attrs sortedcontainers
        CASE_COUNTS_LOG=counts-$v.jsonl PYTHONPATH=/tmp/hyp-$v python -m pytest -q tests/test_solve.py ...
    done
    python -m benchmarks.case_counts counts-*.jsonl

Prints one row per (test, kind of case): the count under each log (one per version, named by its file), the
minimum required, and the smallest count over the minimum (a ratio; below 1 the test fails on that version).
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("logs", nargs="+", type=Path, help="CASE_COUNTS_LOG files, one per hypothesis version")
    args = parser.parse_args()
    counts: dict[tuple[str, str], dict[str, tuple[float, float]]] = defaultdict(dict)
    for log in args.logs:
        for line in log.read_text().splitlines():
            entry = json.loads(line)
            for key, minimum in entry["minimums"].items():
                counts[entry["test"].split("::")[-1], key][log.stem] = (entry["seen"].get(key, 0), minimum)
    names = [log.stem for log in args.logs]
    print("| test | case | " + " | ".join(names) + " | minimum | smallest count / minimum |")
    print("|---|---|" + "---:|" * (len(names) + 2))
    for row in sorted(counts):
        found = [counts[row].get(name) for name in names]
        cells = " | ".join("-" if f is None else f"{f[0]:g}" for f in found)
        minimums = sorted({f"{f[1]:g}" for f in found if f is not None})
        ratio = min(f[0] / f[1] for f in found if f is not None)
        print(f"| {row[0]} | {row[1]} | {cells} | {', '.join(minimums)} | {ratio:.2f} |")


if __name__ == "__main__":
    main()
