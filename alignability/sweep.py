"""The exhaustive sweep of Theorems 1-2: every statement over every case of every small MDP pair, exactly.

For each theorem and each variant of :func:`alignability.theorems.variants` (the paper's statement, the weakened
one, the weakened one with one hypothesis false) the sweep counts the cases (every combination of an MDP pair and
the theorem's maps and policies), how many met the variant's hypotheses, how many of those met its conclusions,
how many of those have a state map that merges states, and keeps the first counterexamples.

The unit of work is one expert MDP against a block of self MDPs of one size (:func:`expert_tallies`). Each
hypothesis and conclusion is a boolean table over a few axes of the cases (:mod:`alignability.case_tables`):
the self MDP ``m``, the state map ``p`` (``phi``) or ``f``, the action map ``q`` (``psi``) or ``g``, the expert
policy ``r``. A count is a sum of products of such tables (``numpy.einsum``), so no case is visited one by one.
Objective 2 is decided from supports where :func:`~alignability.alignments.sigma_matches` shows they decide it,
and by the exact distributions elsewhere. Each counterexample kept is re-checked by the exact checkers of
:mod:`alignability.theorems`, which must agree. :mod:`alignability.certificate` runs the units in parallel and
resumably.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from itertools import product
from typing import Any

import numpy as np

from .alignments import long_run_classes, optimally_reachable, policy_support, sigma_matches
from .case_tables import Tables, all_maps, equations, policy_graph, tables
from .chains import stochastic_policy
from .maps import Reduction
from .mdp import FiniteMDP
from .predicates import covering_policy, dummy_actions, dummy_states
from .reductions import action_section
from .solve import optimality
from .theorem_cases import satisfies_assumption1, theorem1_case, theorem2_converse_case
from .theorems import STATEMENTS, check_theorem1, check_theorem2_converse, check_theorem2_forward, variants

__all__ = ["Tally", "Block", "blocks", "expert_tallies", "merge", "sweep"]


# -- the policies swept ----------------------------------------------------------------------------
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


# -- tallies ---------------------------------------------------------------------------------------
@dataclass
class Tally:
    """Counts for one variant: cases swept, cases meeting the hypotheses, conclusions held, those whose state map
    merges states, and the first counterexamples (as :meth:`TheoremCheck.report` data)."""

    cases: int = 0
    met: int = 0
    held: int = 0
    nontrivial: int = 0
    counterexamples: list[dict[str, Any]] = field(default_factory=list)


def merge(parts: Sequence[dict[str, dict[str, Tally]]], keep: int) -> dict[str, dict[str, Tally]]:
    """Sum per-unit tallies; the counterexamples kept are the first ones in the given order."""
    out: dict[str, dict[str, Tally]] = {}
    for part in parts:
        for theorem, by_variant in part.items():
            for name, t in by_variant.items():
                total = out.setdefault(theorem, {}).setdefault(name, Tally())
                total.cases += t.cases
                total.met += t.met
                total.held += t.held
                total.nontrivial += t.nontrivial
                total.counterexamples += t.counterexamples[: max(0, keep - len(total.counterexamples))]
    return out


# -- counting over boolean tables ------------------------------------------------------------------
Factor = tuple[np.ndarray, str]  # a boolean table and the letters of its axes


def _count(factors: Sequence[Factor]) -> int:
    """How many index tuples make every factor true: the sum of their product."""
    spec = ",".join(axes for _, axes in factors) + "->"
    return int(np.einsum(spec, *(table.astype(np.int64) for table, _ in factors), optimize="greedy"))


def _full(factors: Sequence[Factor], axes: str, shape: tuple[int, ...]) -> np.ndarray:
    """The product of the factors as one boolean table over ``axes``."""
    out = np.ones(shape, dtype=bool)
    for table, letters in factors:
        order = sorted(letters, key=axes.index)
        view = np.transpose(table, [letters.index(a) for a in order])
        out &= view.reshape([shape[i] if a in letters else 1 for i, a in enumerate(axes)])
    return out


def _tally(
    theorem: str,
    space: dict[str, Factor],
    axes: str,
    shape: tuple[int, ...],
    merges: Factor,
    checker: Callable[[tuple[int, ...]], Any],
    out: dict[str, Tally],
    keep: int,
) -> None:
    """Add every variant's counts over one table ``space`` (name -> factor) of cases; ``checker`` re-checks the
    case at an index exactly (a :class:`TheoremCheck`)."""
    cases = int(np.prod(shape))
    for name, variant in variants(theorem).items():
        tally = out[name]
        tally.cases += cases
        factors = [
            (~space[h[4:]][0], space[h[4:]][1]) if h.startswith("not ") else space[h] for h in variant.hypotheses
        ]
        met = _count(factors)
        if not met:
            continue
        conclusions = [space[c] for c in variant.conclusions]
        held = _count(factors + conclusions)
        tally.met += met
        tally.held += held
        tally.nontrivial += _count([*factors, merges])
        if held < met and len(tally.counterexamples) < keep:
            refuted = _full(factors, axes, shape) & ~_full(conclusions, axes, shape)
            for flat in np.flatnonzero(refuted)[: keep - len(tally.counterexamples)]:
                report = checker(np.unravel_index(flat, shape)).report(name)
                if report["verdict"] != "counterexample":
                    raise AssertionError(f"{theorem} [{name}]: the exact checker disagrees with the sweep: {report}")
                tally.counterexamples.append(report)


# -- one expert MDP against one block of self MDPs --------------------------------------------------
@dataclass(frozen=True)
class Block:
    """Self MDPs of one size, with their stacked tables."""

    mdps: list[FiniteMDP]
    tables: Tables


def blocks(selves: Sequence[FiniteMDP]) -> list[Block]:
    """``selves`` grouped by size (each group in the given order)."""
    sizes = sorted({(m.n_states, m.n_actions) for m in selves})
    groups = [[m for m in selves if (m.n_states, m.n_actions) == size] for size in sizes]
    return [Block(group, tables(group)) for group in groups]


def _support_table(my: FiniteMDP, pi: tuple) -> tuple[np.ndarray, np.ndarray, int]:
    """A policy's supports as a bool table, its long-run support, and how many recurrent classes that has."""
    support = policy_support(pi)
    table = np.zeros((my.n_states, my.n_actions), dtype=bool)
    for s, actions in enumerate(support):
        table[s, list(actions)] = True
    classes = long_run_classes(my, support)
    return table, np.isin(np.arange(my.n_states), sorted(set().union(*classes))), len(classes)


def _composite(
    block: Block, y: Tables, my: FiniteMDP, fs: np.ndarray, g: tuple, pi: tuple, objective2: bool = True
) -> dict[str, np.ndarray]:
    """:func:`policy_graph` for one ``(g, pi_y)``; with ``objective2``, objective 2 decided exactly where supports
    do not decide it (the expert's long-run support has several recurrent classes)."""
    table, long_run, n_classes = _support_table(my, pi)
    out = policy_graph(block.tables, y, fs, g, table, long_run)
    if objective2 and n_classes > 1:
        out["objective2"] = out["objective2"].copy()
        for i, j in zip(*np.nonzero(out["objective2"])):
            out["objective2"][i, j] = sigma_matches(block.mdps[i], my, tuple(map(int, fs[j])), g, pi)
    return out


def _per_policy(case: Any, policies: Sequence[tuple], names: Sequence[str]) -> dict[str, Factor]:
    """Hypotheses that depend on the expert policy alone, from the exact case definitions."""
    return {n: (np.array([case.but(pi_y=p).value(n) for p in policies]), "r") for n in names}


def _reduction_space(
    block: Block, my: FiniteMDP, y: Tables, shared: dict[str, Any]
) -> tuple[np.ndarray, np.ndarray, dict[str, Factor]]:
    """Every ``(phi, psi)`` and the hypotheses they decide, computed once per block for Theorem 1 and Theorem 2
    (=>) (``shared``); each caller gets its own copy of the table dict to add to."""
    if "reductions" not in shared:
        shared["reductions"] = _reductions(block, my, y)
    phis, psis, space = shared["reductions"]
    return phis, psis, dict(space)


def _reductions(block: Block, my: FiniteMDP, y: Tables) -> tuple[np.ndarray, np.ndarray, dict[str, Factor]]:
    x = block.tables
    (n_x, k_x), (n_y, k_y) = x.transitions.shape[1:], y.transitions.shape[1:]
    phis, psis = all_maps(n_x, n_y), all_maps(k_x, k_y)
    space = {name: (t, "mpq") for name, t in equations(x, y, phis[None], psis[None]).items()}
    both = [satisfies_assumption1(mx) and satisfies_assumption1(my) for mx in block.mdps]
    space["assumption1"] = (np.array(both), "m")
    return phis, psis, space


def _theorem1(block: Block, my: FiniteMDP, y: Tables, out: dict[str, Tally], keep: int, shared: dict[str, Any]) -> None:
    phis, psis, space = _reduction_space(block, my, y, shared)
    k_x, k_y = block.tables.transitions.shape[2], my.n_actions
    sections = list(product(range(k_x), repeat=k_y))
    policies = my.memo(("sweep", "policies"), lambda: _policies(my))
    optimal_somewhere = np.flatnonzero(optimality(my).any(axis=0))
    space["g_inverts_psi"] = (
        np.array([[all(q[g[a]] == a for a in optimal_somewhere) for g in sections] for q in psis]),
        "qg",
    )
    probe = theorem1_case(block.mdps[0], my, (phis[0], psis[0]), sections[0], policies[0])
    space |= _per_policy(probe, policies, ("pi_y_optimal", "pi_y_optimal_on_R_y"))
    plays = np.zeros((len(block.mdps), len(phis), len(sections), len(policies)), dtype=bool)
    for gi, g in enumerate(sections):
        for r, pi in enumerate(policies):
            plays[:, :, gi, r] = _composite(block, y, my, phis, g, pi, objective2=False)["objective1"]
    space["pi_x_optimal"] = (plays, "mpgr")

    def checker(index: tuple[int, ...]) -> Any:
        m, p, q, gi, r = index
        return check_theorem1(block.mdps[m], my, (phis[p], psis[q]), sections[gi], policies[r])

    shape = (len(block.mdps), len(phis), len(psis), len(sections), len(policies))
    _tally("theorem1", space, "mpqgr", shape, (_merges(phis), "p"), checker, out, keep)


def _theorem2_forward(
    block: Block, my: FiniteMDP, y: Tables, out: dict[str, Tally], keep: int, shared: dict[str, Any]
) -> None:
    phis, psis, space = _reduction_space(block, my, y, shared)
    policies = my.memo(("sweep", "covering policies"), lambda: _covering_policies(my))
    probe = theorem1_case(block.mdps[0], my, (phis[0], psis[0]), [0] * my.n_actions, policies[0])
    space |= _per_policy(probe, policies, ("pi_y_covering", "single_optimal_class"))
    # the proof's g: a section of psi (it does not depend on phi)
    sections = [action_section(Reduction(tuple(phis[0]), tuple(map(int, q))), my.n_actions) for q in psis]
    shape = (len(block.mdps), len(phis), len(psis), len(policies))
    objective1, objective2 = np.zeros(shape, dtype=bool), np.zeros(shape, dtype=bool)
    for g in set(sections):
        columns = [q for q, section in enumerate(sections) if section == g]
        for r, pi in enumerate(policies):
            values = _composite(block, y, my, phis, g, pi)
            objective1[:, :, columns, r] = values["objective1"][:, :, None]
            objective2[:, :, columns, r] = values["objective2"][:, :, None]
    space["objective1"], space["objective2"] = (objective1, "mpqr"), (objective2, "mpqr")

    def checker(index: tuple[int, ...]) -> Any:
        m, p, q, r = index
        return check_theorem2_forward(block.mdps[m], my, (phis[p], psis[q]), policies[r])

    _tally("theorem2-forward", space, "mpqr", shape, (_merges(phis), "p"), checker, out, keep)


def _theorem2_converse(
    block: Block, my: FiniteMDP, y: Tables, out: dict[str, Tally], keep: int, shared: dict[str, Any]
) -> None:
    if not all("g_injective" in v.hypotheses for v in variants("theorem2-converse").values()):
        raise AssertionError("the converse's tables assume that every statement has an injective g")
    x = block.tables
    (n_x, k_x), (n_y, k_y) = x.transitions.shape[1:], y.transitions.shape[1:]
    fs, sections = all_maps(n_x, n_y), list(product(range(k_x), repeat=k_y))
    policies = my.memo(("sweep", "all policies"), lambda: sorted(set(_policies(my)) | set(_covering_policies(my))))
    probe = theorem2_converse_case(block.mdps[0], my, fs[0], sections[0], policies[0])
    d_states, d_actions = dummy_states(my), dummy_actions(my)
    space = {
        "assumption1": (np.array([satisfies_assumption1(mx) and satisfies_assumption1(my) for mx in block.mdps]), "m")
    }
    space["g_injective"] = (np.array([len(set(g)) == k_y for g in sections]), "g")
    space["dummy_action_if_needed"] = (np.array([bool(d_actions) or len(set(g)) == k_x for g in sections]), "g")
    space |= _per_policy(probe, policies, ("pi_y_covering", "pi_y_covers_O_y", "pi_y_optimal", "R_y_recurrent"))
    shape = (len(block.mdps), len(sections), len(policies), len(fs))
    names = ("objective1", "objective2", "dummy_state_if_needed", "constructed_is_reduction")
    names += ("paper_construction_is_reduction", "paper_psi_inverts_g")
    tables_mgrf = {n: np.zeros(shape, dtype=bool) for n in names}
    inverts = np.zeros(len(sections), dtype=bool)  # psi_inverts_g
    phi_f = np.zeros((len(block.mdps), len(sections), len(fs)), dtype=bool)  # reduction_with_phi_equal_f
    for gi, g in enumerate(sections):
        if len(set(g)) != k_y:  # every statement of the converse assumes an injective g (the tables stay false)
            continue
        image_psi = np.array([g.index(a) if a in g else (d_actions[0] if d_actions else 0) for a in range(k_x)])
        inverts[gi] = all(image_psi[g[a]] == a for a in range(k_y))
        extending = np.array([q for q in all_maps(k_x, k_y) if all(q[g[a]] == a for a in range(k_y))])
        phi_f[:, gi] = equations(x, y, fs[None], extending[None])["reduction"].any(axis=2)
        for r, pi in enumerate(policies):
            values = _composite(block, y, my, fs, g, pi)
            visited = values["visited"]
            phi = np.where(visited, fs[None], d_states[0]) if d_states else np.broadcast_to(fs[None], visited.shape)
            kept = values["plays"].any(axis=1)  # (F, A_x): the self actions pi_x plays anywhere
            paper_psi = np.where(kept, image_psi[None], d_actions[0] if d_actions else 0)
            tables_mgrf["objective1"][:, gi, r] = values["objective1"]
            tables_mgrf["objective2"][:, gi, r] = values["objective2"]
            tables_mgrf["dummy_state_if_needed"][:, gi, r] = visited.all(axis=2) | bool(d_states)
            constructed = equations(x, y, phi, image_psi[None, None])["reduction"][:, :, 0]
            paper = equations(x, y, phi, paper_psi[:, None, :])["reduction"][:, :, 0]
            tables_mgrf["constructed_is_reduction"][:, gi, r] = constructed
            tables_mgrf["paper_construction_is_reduction"][:, gi, r] = paper
            tables_mgrf["paper_psi_inverts_g"][:, gi, r] = (paper_psi[:, list(g)] == np.arange(k_y)).all(axis=1)[None]
    space |= {n: (t, "mgrf") for n, t in tables_mgrf.items()}
    space["psi_inverts_g"] = (inverts, "g")
    space["reduction_with_phi_equal_f"] = (phi_f, "mgf")

    def checker(index: tuple[int, ...]) -> Any:
        m, gi, r, f = index
        return check_theorem2_converse(block.mdps[m], my, fs[f], sections[gi], policies[r])

    _tally("theorem2-converse", space, "mgrf", shape, (_merges(fs), "f"), checker, out, keep)


def _merges(maps: np.ndarray) -> np.ndarray:
    """Per state map: it sends two states to one."""
    return np.array([len(set(row)) < len(row) for row in maps.tolist()])


THEOREMS = {"theorem1": _theorem1, "theorem2-forward": _theorem2_forward, "theorem2-converse": _theorem2_converse}


def expert_tallies(
    my: FiniteMDP, selves: Sequence[Block], theorems: Sequence[str] = tuple(STATEMENTS), keep: int = 1
) -> dict[str, dict[str, Tally]]:
    """Every variant of ``theorems`` (drop-one variants included) over every case of ``(mx, my)``, ``mx`` in the
    blocks; counterexamples as report data."""
    out = {t: {name: Tally() for name in variants(t)} for t in theorems}
    y = tables([my])
    for block in selves:
        shared: dict[str, Any] = {}  # what two theorems share for this block
        for theorem in theorems:
            THEOREMS[theorem](block, my, y, out[theorem], keep, shared)
    return out


def sweep(
    selves: Sequence[FiniteMDP],
    experts: Sequence[FiniteMDP],
    theorems: Sequence[str] = tuple(STATEMENTS),
    keep: int = 1,
) -> dict[str, dict[str, Tally]]:
    """:func:`expert_tallies` over every expert MDP, merged: every pair ``(mx, my)`` in ``selves x experts``."""
    self_blocks = blocks(selves)
    return merge([expert_tallies(my, self_blocks, theorems, keep) for my in experts], keep)
