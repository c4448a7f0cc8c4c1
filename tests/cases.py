"""Non-vacuity checks for the property-based tests: a property is evidence only where its hypotheses held, so each
such test counts the cases of interest among hypothesis's generated examples and requires a minimum of each.

Hypothesis's generation changes between its releases (6.155 and 6.177 draw different cases from the same
derandomized seed), so each minimum is set with a margin below the counts measured on the range of versions
``pyproject.toml`` allows: about half the smallest count seen (docs/decisions.md, "Reproducible installs"). A
vacuous property still fails, since its count is zero. With ``CASE_COUNTS_LOG=FILE`` set, every check appends its
counts to FILE as one JSON line, which is how those margins are measured.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import Any

__all__ = ["require_cases"]


def require_cases(seen: Mapping[Any, float], minimums: Mapping[Any, float]) -> None:
    """Assert ``seen[key] >= minimum`` for each entry of ``minimums`` (a missing key counts 0)."""
    log = os.environ.get("CASE_COUNTS_LOG")
    if log:
        test = os.environ.get("PYTEST_CURRENT_TEST", "?").split(" ")[0]
        counts = {str(k): float(v) for k, v in seen.items()}
        line = {"test": test, "seen": counts, "minimums": {str(k): float(v) for k, v in minimums.items()}}
        with open(log, "a") as file:
            file.write(json.dumps(line) + "\n")
    short = {key: (seen.get(key, 0), need) for key, need in minimums.items() if seen.get(key, 0) < need}
    assert not short, f"too few generated cases of each kind, (seen, needed): {short}; all counts: {dict(seen)}"
