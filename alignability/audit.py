"""``alignability audit``: an exhaustive sweep of Theorems 1-2 over every small MDP pair.

For each theorem and each variant in :data:`alignability.theorems.STATEMENTS` the sweep counts the
cases (every combination of MDP pair and maps/policies of the theorem), how many met the variant's
hypotheses, how many of those met its conclusions, and keeps the counterexamples. For every
hypothesis of a weakened statement it also runs the *drop-one* variant (all other hypotheses, this one
false): counterexamples there show the hypothesis is needed. Stored minimal counterexamples
(``alignability/data/counterexamples/*.json``) are re-checked, and the literal Assumption 1 is tested
for satisfiability over all transition structures up to a size (:mod:`alignability.assumption1_census`).

The MDPs swept (:mod:`alignability.small_mdps`): every deterministic MDP with at most ``max_states`` states and
``max_actions`` actions, rewards in ``rewards``, ``gamma = 1/2`` and a point-mass initial state, one per
isomorphism class (states and actions relabelled). The command line is in :mod:`alignability.cli`.
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from importlib import resources
from itertools import product
from pathlib import Path
from typing import Any

from tqdm import tqdm

from .alignments import alignment_from_reduction, optimally_reachable
from .assumption1_census import assumption1_census
from .chains import stochastic_policy
from .mdp import FiniteMDP
from .predicates import covering_policy
from .small_mdps import mdps_of_size, small_mdps
from .theorem_cases import Case, theorem1_case, theorem2_converse_case, theorem2_forward_case
from .theorems import (
    STATEMENTS,
    TheoremCheck,
    Variant,
    check_theorem1,
    check_theorem2_converse,
    check_theorem2_forward,
    variants,
)

__all__ = [
    "sweep",
    "search_counterexample",
    "write_counterexamples",
    "load_counterexamples",
    "recheck",
    "run_audit",
    "print_report",
]


# -- the cases swept -------------------------------------------------------------------------------
def _policies(m: FiniteMDP) -> list[tuple]:
    """Expert policies swept: every deterministic policy, the uniform one and the covering one."""
    k = m.n_actions
    out = {stochastic_policy(m, list(d)) for d in product(range(k), repeat=m.n_states)}
    out.add(tuple(tuple(Fraction(1, k) for _ in range(k)) for _ in range(m.n_states)))
    out.add(stochastic_policy(m, covering_policy(m)))
    return sorted(out)


def _covering_policies(m: FiniteMDP) -> list[tuple]:
    """Covering policies swept: on R_M uniform over the optimal actions or weighted 1 : 2 : ..., on every
    other state each deterministic choice or the uniform row."""
    reach = optimally_reachable(m)
    base = stochastic_policy(m, covering_policy(m))
    k = m.n_actions
    rows: list[list[tuple]] = []
    for s in range(m.n_states):
        if s in reach:
            options = [base[s]]
            support = [a for a, p in enumerate(base[s]) if p]
            if len(support) > 1:  # unequal weights 1 : 2 : ... on the optimal actions
                total = len(support) * (len(support) + 1) // 2
                weights = dict(zip(support, range(1, len(support) + 1)))
                options.append(tuple(Fraction(weights.get(a, 0), total) for a in range(k)))
        else:
            options = [tuple(Fraction(int(a == b)) for b in range(k)) for a in range(k)]
            options.append(tuple(Fraction(1, k) for _ in range(k)))
        rows.append(sorted(set(options)))
    return [tuple(choice) for choice in product(*rows)]


# -- the sweep -------------------------------------------------------------------------------------
#: At which loop depth each hypothesis becomes computable (0: the MDP pair alone).
LEVELS: dict[str, dict[str, int]] = {
    "theorem1": {
        "assumption1": 0,
        "reduction": 1,
        "eq1_optimality": 1,
        "eq2_surjectivity": 1,
        "eq3_dynamics": 1,
        "phi_onto_optimal_states": 1,
        "psi_onto_optimal_actions": 1,
        "initial_into_R_y": 1,
        "g_inverts_psi": 2,
        "pi_y_optimal": 3,
        "pi_y_optimal_on_R_y": 3,
    },
    "theorem2-forward": {
        "assumption1": 0,
        "reduction": 2,
        "eq1_optimality": 2,
        "eq2_surjectivity": 2,
        "eq3_dynamics": 2,
        "phi_onto_optimal_states": 2,
        "psi_onto_optimal_actions": 2,
        "initial_into_R_y": 2,
        "pi_y_covering": 1,
        "single_optimal_class": 1,
    },
    "theorem2-converse": {
        "assumption1": 0,
        "g_injective": 1,
        "dummy_action_if_needed": 1,
        "pi_y_covering": 2,
        "pi_y_covers_O_y": 2,
        "pi_y_optimal": 2,
        "R_y_recurrent": 2,
        "objective1": 3,
        "objective2": 3,
        "dummy_state_if_needed": 3,
    },
}


@dataclass
class Tally:
    """Counts for one variant: cases swept, cases meeting the hypotheses, conclusions held, examples."""

    variant: Variant
    cases: int = 0
    met: int = 0
    held: int = 0
    nontrivial: int = 0
    counterexamples: list[dict[str, Any]] = field(default_factory=list)


def _is_nontrivial(case: Case) -> bool:
    """The state map merges states (the MDPs are not just relabelled copies)."""
    state_map = getattr(case, "phi", None) or case.f
    return len(set(state_map)) < len(state_map)


def _walk(case: Case, loops: list[tuple[str, list]], depth: int, alive: list[tuple[Tally, list]], keep: int):
    """Depth-first over the loops; a variant leaves ``alive`` at the first hypothesis that fails.
    ``alive`` pairs each tally with its hypotheses grouped by the depth they become computable."""
    still = []
    for tally, by_depth in alive:
        if all(case.value(h) for h in by_depth[depth]):
            still.append((tally, by_depth))
        else:
            tally.cases += math.prod(len(values) for _, values in loops[depth:])
    if depth == len(loops):
        for tally, _ in still:
            tally.cases += 1
            tally.met += 1
            tally.nontrivial += _is_nontrivial(case)
            if all(case.value(c) for c in tally.variant.conclusions):
                tally.held += 1
            elif len(tally.counterexamples) < keep:
                tally.counterexamples.append(case)
        return
    if not still:
        return
    fields, values = loops[depth]
    for value in values:
        _walk(case.but(**dict(zip(fields.split(","), value))), loops, depth + 1, still, keep)


def _loops(theorem: str, mx: FiniteMDP, my: FiniteMDP) -> tuple[Case, list[tuple[str, list]]]:
    """The case skeleton for a pair and the loops over the theorem's maps and policies."""
    state_maps = list(product(range(my.n_states), repeat=mx.n_states))
    action_maps = list(product(range(my.n_actions), repeat=mx.n_actions))
    sections = list(product(range(mx.n_actions), repeat=my.n_actions))
    if theorem == "theorem1":
        skeleton = theorem1_case(mx, my, ([0] * mx.n_states, [0] * mx.n_actions), [0] * my.n_actions, _policies(my)[0])
        maps = [(phi, psi) for phi in state_maps for psi in action_maps]
        return skeleton, [("phi,psi", maps), ("g", [(g,) for g in sections]), ("pi_y", [(p,) for p in _policies(my)])]
    if theorem == "theorem2-forward":
        skeleton = theorem2_forward_case(mx, my, ([0] * mx.n_states, [0] * mx.n_actions))
        maps = [
            (phi, psi, alignment_from_reduction(mx, my, (phi, psi))[1]) for phi in state_maps for psi in action_maps
        ]
        return skeleton, [("pi_y", [(p,) for p in _covering_policies(my)]), ("phi,psi,g", maps)]
    skeleton = theorem2_converse_case(mx, my, [0] * mx.n_states, [0] * my.n_actions, _policies(my)[0])
    return skeleton, [
        ("g", [(g,) for g in sections]),
        ("pi_y", [(p,) for p in sorted(set(_policies(my)) | set(_covering_policies(my)))]),
        ("f", [(f,) for f in state_maps]),
    ]


CHECKERS = {
    "theorem1": lambda c: check_theorem1(c.mx, c.my, (c.phi, c.psi), c.g, c.pi_y),
    "theorem2-forward": lambda c: check_theorem2_forward(c.mx, c.my, (c.phi, c.psi), c.pi_y),
    "theorem2-converse": lambda c: check_theorem2_converse(c.mx, c.my, c.f, c.g, c.pi_y),
}


def sweep(
    theorem: str,
    pairs: Sequence[tuple[FiniteMDP, FiniteMDP]],
    keep: int = 2,
    drop_one: bool = True,
    progress: bool = False,
    only: Sequence[str] | None = None,
) -> dict[str, Tally]:
    """Tally every variant (and, with ``drop_one``, every drop-one variant; or the variants named in
    ``only``) of ``theorem`` over all cases of ``pairs``."""
    chosen = variants(theorem, drop_one or only is not None)
    tallies = {name: Tally(v) for name, v in chosen.items() if only is None or name in only}
    levels = LEVELS[theorem]
    depth = 1 + max(levels.values())
    plan = [
        (t, [[h for h in t.variant.hypotheses if levels[h.removeprefix("not ")] == d] for d in range(depth)])
        for t in tallies.values()
    ]
    for mx, my in tqdm(pairs, desc=theorem, disable=not progress, leave=False):
        skeleton, loops = _loops(theorem, mx, my)
        _walk(skeleton, loops, 0, plan, keep)
    for tally in tallies.values():
        tally.counterexamples = [CHECKERS[theorem](c) for c in tally.counterexamples]
    return tallies


# -- minimal counterexamples ------------------------------------------------------------------------
#: Sizes (states, actions) the counterexample search draws each MDP from, smallest first.
SEARCH_SIZES = ((1, 1), (1, 2), (2, 1), (1, 3), (2, 2), (3, 1), (3, 2))


def search_counterexample(
    theorem: str, variant: str, sizes: Sequence[tuple[int, int]] = SEARCH_SIZES, progress: bool = False
) -> TheoremCheck | None:
    """The first counterexample to ``variant`` over MDP pairs drawn from ``sizes``, trying pairs in order
    of total states, then total actions: minimal in that order (every smaller pair was swept)."""
    order = sorted(product(sizes, sizes), key=lambda p: (p[0][0] + p[1][0], p[0][1] + p[1][1], p))
    cache: dict[tuple[int, int], list[FiniteMDP]] = {}
    for x_size, y_size in tqdm(order, desc=f"{theorem} [{variant}]", disable=not progress, leave=False):
        for size in (x_size, y_size):
            if size not in cache:
                cache[size] = mdps_of_size(*size)
        for pair in product(cache[x_size], cache[y_size]):
            found = sweep(theorem, [pair], keep=1, only=[variant])[variant].counterexamples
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
            tmp = path.with_name(f".{path.name}.tmp")
            tmp.write_text(json.dumps(found.report(name), indent=1) + "\n")
            os.replace(tmp, path)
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
    max_states: int = 2,
    max_actions: int = 2,
    rewards: Sequence[int] = (0, 1),
    census_states: int = 3,
    census_actions: int = 2,
    keep: int = 1,
    drop_one: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Run the whole audit and return it as JSON-ready data (see the module docstring). ``drop_one``
    adds the drop-one variants (about three times slower)."""
    mdps = small_mdps(max_states, max_actions, rewards)
    pairs = [(mx, my) for mx in mdps for my in mdps]
    theorems = []
    for theorem in STATEMENTS:
        for name, tally in sweep(theorem, pairs, keep=keep, drop_one=drop_one, progress=progress).items():
            theorems.append(
                {
                    "theorem": theorem,
                    "variant": name,
                    "statement": tally.variant.statement,
                    "hypotheses": list(tally.variant.hypotheses),
                    "conclusions": list(tally.variant.conclusions),
                    "cases": tally.cases,
                    "met": tally.met,
                    "held": tally.held,
                    "nontrivial": tally.nontrivial,
                    "counterexamples": [c.report(name) for c in tally.counterexamples],
                }
            )
    fixtures = [
        {"name": f["name"], "theorem": f["theorem"], "variant": f["variant"], **recheck(f)}
        for f in load_counterexamples()
    ]
    return {
        "sizes": {"max_states": max_states, "max_actions": max_actions, "rewards": list(rewards), "gamma": "1/2"},
        "mdps": len(mdps),
        "pairs": len(pairs),
        "assumption1": assumption1_census(census_states, census_actions, rewards),
        "theorems": theorems,
        "fixtures": fixtures,
    }


def print_report(data: dict[str, Any], out: Any) -> None:
    """:func:`run_audit`'s data as the text ``alignability audit`` prints, to the stream ``out``."""
    census = data["assumption1"]
    sizes = data["sizes"]
    print(
        f"Sweep: {data['mdps']} MDPs (<= {sizes['max_states']} states, <= {sizes['max_actions']} actions, "
        f"rewards {sizes['rewards']}, gamma {sizes['gamma']}, point-mass start, up to relabelling), "
        f"{data['pairs']} ordered pairs.\n",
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
    current = None
    for row in data["theorems"]:
        if row["theorem"] != current:
            current = row["theorem"]
            print(f"== {current}", file=out)
        print(f"  [{row['variant']}] {row['statement']}", file=out)
        print(f"    hypotheses: {', '.join(row['hypotheses'])}", file=out)
        print(
            f"    cases {row['cases']}, met hypotheses {row['met']} (state map merging states: {row['nontrivial']}), "
            f"conclusions held {row['held']}, counterexamples {row['met'] - row['held']}",
            file=out,
        )
        for ce in row["counterexamples"]:
            failed = [c for c, ok in ce["conclusions"].items() if not ok]
            objects = {k: v for k, v in ce["witness"].items() if k not in ("mx", "my")}
            print(f"      e.g. fails {failed}: Mx={ce['witness']['mx']} My={ce['witness']['my']} {objects}", file=out)
    print("\nStored minimal counterexamples (re-checked):", file=out)
    for f in data["fixtures"]:
        status = "still refutes" if f["refutes"] else "NO LONGER REFUTES"
        print(f"  {f['name']}: {f['theorem']} [{f['variant']}] {status}", file=out)
