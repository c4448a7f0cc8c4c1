"""Every small deterministic MDP, one per optimality structure: the MDPs the audit (:mod:`alignability.audit`)
sweeps through Theorems 1-2 and the counterexample search draws from.

Every hypothesis and conclusion of Theorems 1-2 depends on an MDP only through its transitions, its initial state
and its table of optimal actions (``Q* = V*``), up to relabelling states and actions: one MDP per class of equal
structure (rewards from a small set, ``gamma = 1/2``, a point-mass initial state) stands for the whole class.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from itertools import permutations, product

from .mdp import FiniteMDP
from .solve import optimal_actions

__all__ = ["GAMMA", "mdps_of_size", "small_mdps"]

#: The discount of every MDP swept.
GAMMA = Fraction(1, 2)


def _canonical(transitions: Sequence[Sequence[int]], labels: Sequence[Sequence[int]], start: int) -> tuple:
    """The smallest encoding of (transitions, a label per state-action, start) over all relabellings."""
    n, k = len(transitions), len(transitions[0])
    best = None
    for sp in permutations(range(n)):
        inv = sorted(range(n), key=sp.__getitem__)
        for ap in permutations(range(k)):
            inv_a = sorted(range(k), key=ap.__getitem__)
            key = (
                tuple(tuple(sp[transitions[inv[s]][inv_a[a]]] for a in range(k)) for s in range(n)),
                tuple(tuple(labels[inv[s]][inv_a[a]] for a in range(k)) for s in range(n)),
                sp[start],
            )
            if best is None or key < best:
                best = key
    return best


def mdps_of_size(n_states: int, n_actions: int, rewards: Sequence[int] = (0, 1)) -> list[FiniteMDP]:
    """Every deterministic MDP with exactly these sizes (rewards from ``rewards``, ``gamma = 1/2``, a
    point-mass initial state), one per class of equal *optimality structure*: same transitions, initial
    state and table of optimal actions (``Q* = V*``) up to relabelling states and actions. Every
    hypothesis and conclusion of Theorems 1-2 depends on an MDP only through that structure, so one
    representative (the first in enumeration order) stands for its class."""
    n, k = n_states, n_actions
    out, seen = [], set()
    for flat_t in product(range(n), repeat=n * k):
        t = [flat_t[s * k : (s + 1) * k] for s in range(n)]
        for flat_r in product(rewards, repeat=n * k):
            r = [flat_r[s * k : (s + 1) * k] for s in range(n)]
            for start in range(n):
                m = FiniteMDP(t, r, [int(s == start) for s in range(n)], GAMMA)
                key = _canonical(t, optimal_actions(m).astype(int).tolist(), start)
                if key not in seen:
                    seen.add(key)
                    out.append(m)
    return out


def small_mdps(max_states: int = 2, max_actions: int = 2, rewards: Sequence[int] = (0, 1)) -> list[FiniteMDP]:
    """:func:`mdps_of_size` for every size up to the bounds, smallest first."""
    return [m for n in range(1, max_states + 1) for k in range(1, max_actions + 1) for m in mdps_of_size(n, k, rewards)]
