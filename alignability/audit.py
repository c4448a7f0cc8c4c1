"""``alignability audit``: Theorems 1-2 checked on every small MDP pair, with the stored counterexamples.

The sweep (:mod:`alignability.sweep`, run over a range by :mod:`alignability.certificate`) counts, per theorem
and per statement (the paper's, the weakened one, and for every hypothesis of the weakened one the *drop-one*
variant: all other hypotheses, this one false, whose counterexamples show the hypothesis is needed) the cases,
how many met the hypotheses and how many of those met the conclusions. Stored minimal counterexamples
(``alignability/data/counterexamples/*.json``) are re-checked, and the literal Assumption 1 is tested for
satisfiability over all transition structures up to a size (:mod:`alignability.assumption1_census`).

The MDPs swept (:mod:`alignability.small_mdps`): every deterministic MDP up to a number of states and actions
with a point-mass initial state, one per optimality structure, which are the same classes for every reward set
with two values and every discount. The command line is in :mod:`alignability.cli`.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Sequence
from importlib import resources
from itertools import product
from pathlib import Path
from typing import Any

from tqdm import tqdm

from .assumption1_census import assumption1_census
from .certificate import Range, certify
from .mdp import FiniteMDP, write_text_atomically
from .small_mdps import mdps_of_size
from .sweep import blocks, expert_tallies
from .theorems import (
    STATEMENTS,
    check_theorem1,
    check_theorem2_converse,
    check_theorem2_forward,
    variants,
)

__all__ = [
    "search_counterexample",
    "write_counterexamples",
    "load_counterexamples",
    "recheck",
    "run_audit",
    "print_report",
]


# -- minimal counterexamples ------------------------------------------------------------------------
#: Sizes (states, actions) the counterexample search draws each MDP from, smallest first.
SEARCH_SIZES = ((1, 1), (1, 2), (2, 1), (1, 3), (2, 2), (3, 1), (3, 2))


def search_counterexample(
    theorem: str, variant: str, sizes: Sequence[tuple[int, int]] = SEARCH_SIZES, progress: bool = False
) -> dict[str, Any] | None:
    """The first counterexample to ``variant`` (as report data) over MDP pairs drawn from ``sizes``, trying size
    pairs in order of total states, then total actions: minimal in that order (every smaller pair was swept)."""
    order = sorted(product(sizes, sizes), key=lambda p: (p[0][0] + p[1][0], p[0][1] + p[1][1], p))
    cache: dict[tuple[int, int], list[FiniteMDP]] = {}
    for x_size, y_size in tqdm(order, desc=f"{theorem} [{variant}]", disable=not progress, leave=False):
        for size in (x_size, y_size):
            if size not in cache:
                cache[size] = mdps_of_size(*size)
        selves = blocks(cache[x_size])
        for my in cache[y_size]:
            found = expert_tallies(my, selves, [theorem])[theorem][variant].counterexamples
            if found:
                return found[0]
    return None


def write_counterexamples(
    folder: str | os.PathLike[str], sizes: Sequence[tuple[int, int]] = SEARCH_SIZES, progress: bool = True
) -> list[str]:
    """Search a minimal counterexample for every drop-one variant and every "paper-*" variant of the
    converse, and write each as ``<theorem>--<variant>.json`` (atomically); returns the names written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for theorem in STATEMENTS:
        for name in variants(theorem):
            if name in ("paper", "weakened"):
                continue
            path = folder / f"{theorem}--{name.replace(' ', '-')}.json"
            if path.exists():  # resume: keep what an earlier run found
                written.append(path.name)
                continue
            found = search_counterexample(theorem, name, sizes, progress=progress)
            if found is None:
                print(f"{theorem} [{name}]: no counterexample with MDP sizes {list(sizes)}", file=sys.stderr)
                continue
            write_text_atomically(path, json.dumps(found, indent=1) + "\n")
            written.append(path.name)
            print(f"{theorem} [{name}]: wrote {path.name}", file=sys.stderr)
    return written


# -- stored counterexamples -------------------------------------------------------------------------
def load_counterexamples() -> list[dict[str, Any]]:
    """The stored minimal counterexamples (``alignability/data/counterexamples/*.json``), sorted by name."""
    folder = resources.files("alignability") / "data" / "counterexamples"
    out = []
    for entry in sorted(folder.iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".json"):
            data = json.loads(entry.read_text())
            data["name"] = entry.name.removesuffix(".json")
            out.append(data)
    return out


def recheck(fixture: dict[str, Any]) -> dict[str, Any]:
    """Re-run a stored counterexample's checker; it must still refute its variant."""
    w = fixture["witness"]
    mx, my = FiniteMDP.from_dict(w["mx"]), FiniteMDP.from_dict(w["my"])
    theorem = fixture["theorem"]
    if theorem == "theorem1":
        check = check_theorem1(mx, my, w["reduction"], w["g"], w["pi_y"])
    elif theorem == "theorem2-forward":
        check = check_theorem2_forward(mx, my, w["reduction"], w["pi_y"])
    else:
        check = check_theorem2_converse(mx, my, w["f"], w["g"], w["pi_y"])
    report = check.report(fixture["variant"])
    return {
        "hypotheses": report["hypotheses"],
        "conclusions": report["conclusions"],
        "refutes": report["verdict"] == "counterexample",
    }


# -- the audit ---------------------------------------------------------------------------------------
def run_audit(
    sweep_range: Range | None = None,
    census_states: int = 3,
    census_actions: int = 2,
    keep: int = 1,
    jobs: int = 1,
    state: str | os.PathLike[str] | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Run the whole audit and return it as JSON-ready data: the certificate of ``sweep_range``
    (:func:`alignability.certificate.certify`, in ``jobs`` processes, resumable from ``state``), the
    Assumption 1 census and the stored counterexamples re-checked. ``sweep_range`` defaults to ``Range()``:
    both MDPs up to 2 states and 2 actions."""
    fixtures = [
        {"name": f["name"], "theorem": f["theorem"], "variant": f["variant"], **recheck(f)}
        for f in load_counterexamples()
    ]
    return {
        "certificate": certify(sweep_range or Range(), jobs, state, keep, progress),
        "assumption1": assumption1_census(census_states, census_actions),
        "fixtures": fixtures,
    }


def print_report(data: dict[str, Any], out: Any) -> None:
    """:func:`run_audit`'s data as the text ``alignability audit`` prints, to the stream ``out``."""
    census, cert = data["assumption1"], data["certificate"]
    (sx, ax), (sy, ay) = cert["range"]["self"], cert["range"]["expert"]
    print(
        f"Sweep: self MDPs up to {sx} states x {ax} actions ({cert['self_classes']} classes) against expert MDPs up "
        f"to {sy} x {ay} ({cert['expert_classes']} classes): {cert['pairs']} ordered pairs, one MDP per optimality "
        "structure (every reward set with two values and every gamma give these classes), point-mass start.\n",
        file=out,
    )
    print("Assumption 1 (literal): ", file=out, end="")
    print(
        f"{census['transition_structures']} transition structures up to sizes {census['sizes'][-1]}: "
        f"{census['every_policy_irreducible']} have every policy irreducible "
        f"({census['of_which_single_successor_cycle']} of them a single cycle with one successor per state); "
        f"{census['mdps_tested']} MDPs built on them, {len(census['satisfying'])} satisfy Assumption 1.\n",
        file=out,
    )
    for theorem, by_variant in cert["statements"].items():
        print(f"== {theorem}", file=out)
        for name, row in by_variant.items():
            print(f"  [{name}] {row['statement']}", file=out)
            print(f"    hypotheses: {', '.join(row['hypotheses'])}", file=out)
            print(
                f"    cases {row['cases']}, met hypotheses {row['met']} (state map merging states: "
                f"{row['nontrivial']}), conclusions held {row['held']}, counterexamples {row['counterexamples']}",
                file=out,
            )
            for ce in row["first_counterexamples"]:
                failed = [c for c, ok in ce["conclusions"].items() if not ok]
                objects = {k: v for k, v in ce["witness"].items() if k not in ("mx", "my")}
                mx, my = ce["witness"]["mx"], ce["witness"]["my"]
                print(f"      e.g. fails {failed}: Mx={mx} My={my} {objects}", file=out)
    print("\nStored minimal counterexamples (re-checked):", file=out)
    for f in data["fixtures"]:
        status = "still refutes" if f["refutes"] else "NO LONGER REFUTES"
        print(f"  {f['name']}: {f['theorem']} [{f['variant']}] {status}", file=out)
