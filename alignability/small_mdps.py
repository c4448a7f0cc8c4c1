"""Every small deterministic MDP, one per optimality structure: the MDPs the audit (:mod:`alignability.audit`)
sweeps through Theorems 1-2 and the counterexample search draws from.

Every hypothesis and conclusion of Theorems 1-2 depends on an MDP only through its *optimality structure*:
its transitions, its initial state and its table of optimal actions (``Q* = V*``), up to relabelling states
and actions. So the classes are enumerated directly, as structures in canonical form, and each is given one
representative MDP.

Which structures do rewards realise? All of them, for every reward set with two values ``lo < hi`` and every
``gamma`` in (0, 1): give reward ``hi`` to the actions meant optimal and ``lo`` to the others. Then
``V = hi / (1 - gamma)`` at every state solves the Bellman equation (an optimal action earns ``hi + gamma V = V``,
any other ``lo + gamma V < V``), so the optimal actions are exactly the chosen ones, for any transitions.
Sweeping rewards in {0, 1} or {0, 1, 2}, with ``gamma = 1/2`` or ``9/10``, therefore sweeps the same classes;
:func:`structures_from_rewards` enumerates them the long way (every reward table, solved exactly), and the tests
check that both give the same classes.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from fractions import Fraction
from itertools import permutations, product

from .mdp import FiniteMDP
from .solve import optimal_actions

__all__ = ["GAMMA", "Structure", "canonical_structure", "mdps_of_size", "small_mdps", "structures_from_rewards"]

#: The discount of every representative.
GAMMA = Fraction(1, 2)

#: An optimality structure in canonical form: (transitions, optimal-action table as 0/1, start).
Structure = tuple[tuple[tuple[int, ...], ...], tuple[tuple[int, ...], ...], int]


def canonical_structure(
    transitions: Sequence[Sequence[int]], optimal: Sequence[Sequence[int]], start: int
) -> Structure:
    """The smallest encoding of (transitions, optimal-action table, start) over all relabellings of states and
    actions: two structures are isomorphic exactly when their canonical forms are equal."""
    n, k = len(transitions), len(transitions[0])
    best = None
    for sp in permutations(range(n)):
        inv = sorted(range(n), key=sp.__getitem__)
        for ap in permutations(range(k)):
            inv_a = sorted(range(k), key=ap.__getitem__)
            key = (
                tuple(tuple(sp[transitions[inv[s]][inv_a[a]]] for a in range(k)) for s in range(n)),
                tuple(tuple(optimal[inv[s]][inv_a[a]] for a in range(k)) for s in range(n)),
                sp[start],
            )
            if best is None or key < best:
                best = key
    return best


def _structures(n: int, k: int) -> list[Structure]:
    """Every optimality structure with ``n`` states and ``k`` actions (each state at least one optimal
    action), one per isomorphism class, in canonical form and sorted."""
    rows = [row for row in product((0, 1), repeat=k) if any(row)]
    seen = set()
    for flat in product(range(n), repeat=n * k):
        t = [flat[s * k : (s + 1) * k] for s in range(n)]
        for table in product(rows, repeat=n):
            for start in range(n):
                seen.add(canonical_structure(t, table, start))
    return sorted(seen)


def _representative(structure: Structure) -> FiniteMDP:
    """The MDP with reward 1 on the structure's optimal actions, 0 elsewhere, ``gamma = 1/2`` (module
    docstring); its optimal actions are checked exactly to be the structure's."""
    transitions, table, start = structure
    m = FiniteMDP(transitions, table, [int(s == start) for s in range(len(transitions))], GAMMA)
    if optimal_actions(m).astype(int).tolist() != [list(row) for row in table]:
        raise AssertionError(f"the representative of {structure} does not realise its optimal actions")
    return m


def mdps_of_size(n_states: int, n_actions: int) -> list[FiniteMDP]:
    """One MDP per optimality structure with exactly these sizes (a point-mass start), in canonical order."""
    return [_representative(s) for s in _structures(n_states, n_actions)]


def small_mdps(max_states: int = 2, max_actions: int = 2) -> list[FiniteMDP]:
    """:func:`mdps_of_size` for every size up to the bounds, smallest first."""
    return [m for n in range(1, max_states + 1) for k in range(1, max_actions + 1) for m in mdps_of_size(n, k)]


def structures_from_rewards(
    n_states: int, n_actions: int, rewards: Sequence[int], gamma: Fraction
) -> Iterator[Structure]:
    """The canonical structure of every MDP with these sizes, rewards from ``rewards``, discount ``gamma`` and
    a point-mass start, each solved exactly: the long way to the classes of :func:`mdps_of_size`."""
    n, k = n_states, n_actions
    for flat_t in product(range(n), repeat=n * k):
        t = [flat_t[s * k : (s + 1) * k] for s in range(n)]
        for flat_r in product(rewards, repeat=n * k):
            r = [flat_r[s * k : (s + 1) * k] for s in range(n)]
            for start in range(n):
                m = FiniteMDP(t, r, [int(s == start) for s in range(n)], gamma)
                yield canonical_structure(t, optimal_actions(m).astype(int).tolist(), start)
