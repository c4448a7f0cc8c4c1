"""The constraints of one or more MDP pairs on shared maps ``(phi, psi)``, as tables for the reduction search.

A reduction of every pair at once (Definition 1 for each pair; Γ of a set of pairs, after Definition 3) is decided
on each pair's optimality function ``O_M`` and its transitions. :class:`Constraints` holds them per pair, what
eq. 2 asks to be covered, where eq. 1 is an equality, and the order in which the ``phi`` search assigns states.
The searches (:mod:`alignability.psi_search`, :mod:`alignability.phi_search`) and the counting
(:mod:`alignability.search`) read these tables and add no constraint of their own.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property

import numpy as np

from .consistency import Edges, optimal_edges
from .mdp import FiniteMDP
from .solve import optimality

__all__ = ["Constraints", "MAX_PAIRS"]

# the most pairs (states of M_x times states of M_y) for which the search keeps its candidates consistent
# (the relation is a dense boolean array of the two quotients)
MAX_PAIRS = 20_000_000


class Constraints:
    """The constraints of one or more MDP pairs on shared maps ``(phi, psi)`` (Γ of a set of pairs): per pair,
    ``O_M``, the transitions (as lists and as arrays), and which states and actions of ``M_y`` eq. 2 asks for."""

    def __init__(
        self,
        pairs: Sequence[tuple[FiniteMDP, FiniteMDP]],
        bijective: bool,
        refinement: bool = True,
        pruning: bool = True,
    ) -> None:
        if len(pairs) == 0:
            raise ValueError("pairs: is empty; give at least one (M_x, M_y) pair")
        mx0, my0 = pairs[0]
        self.nx, self.ax, self.ny, self.ay = mx0.n_states, mx0.n_actions, my0.n_states, my0.n_actions
        for i, (mx, my) in enumerate(pairs):
            if (mx.n_states, mx.n_actions, my.n_states, my.n_actions) != (self.nx, self.ax, self.ny, self.ay):
                raise ValueError(
                    f"pairs[{i}]: sizes {mx.n_states}x{mx.n_actions} -> {my.n_states}x{my.n_actions} differ from "
                    f"pairs[0] ({self.nx}x{self.ax} -> {self.ny}x{self.ay}); joint reductions share one state "
                    "and one action space per side"
                )
        self.bijective, self.refinement, self.pruning = bijective, refinement, pruning
        self.ox = [optimality(mx) for mx, _ in pairs]
        self.oy = [optimality(my) for _, my in pairs]
        self.px = [mx.transitions for mx, _ in pairs]
        self.py = [my.transitions for _, my in pairs]
        self.px_arr = [mx.next_state for mx, _ in pairs]
        self.py_arr = [my.next_state for _, my in pairs]
        self.req_states = np.zeros(self.ny, dtype=bool)
        self.req_actions = np.zeros(self.ay, dtype=bool)
        for o in self.oy:
            self.req_states |= o.any(axis=1)
            self.req_actions |= o.any(axis=0)
        self.is_req = self.req_states.tolist()
        self.n_req = int(self.req_states.sum())
        # For bijections with |O_x| = |O_y| in a pair, eq. 1 is an equality: O_y(phi s, psi a) = O_x(s, a).
        self.equal = [bijective and int(a.sum()) == int(b.sum()) for a, b in zip(self.ox, self.oy)]
        self.feasible = not bijective or (self.nx == self.ny and self.ax == self.ay)
        # Where eq. 1 is an inequality, the search keeps the candidates consistent (alignability.consistency);
        # where it is an equality, the refined signatures prune instead.
        self.consistent = pruning and not any(self.equal) and self.nx * self.ny <= MAX_PAIRS

    # Per-state Python lists, built only when the state-by-state search runs.
    @cached_property
    def oyl(self) -> list[list[list[bool]]]:
        return [o.tolist() for o in self.oy]

    @cached_property
    def edges(self) -> Edges:
        """Optimal edges of M_x, per state."""
        return optimal_edges(self.ox, self.px_arr)

    @cached_property
    def out_x(self) -> list[tuple[tuple[int, int, int], ...]]:
        """Optimal out-edges of M_x, per state: (pair, action, successor)."""
        return self.edges.out

    @cached_property
    def order(self) -> list[int]:
        """States in BFS order over optimal edges (either direction), so most have an assigned neighbour: roots
        by decreasing out-degree, neighbours in increasing order."""
        n = self.nx
        ends = [(np.nonzero(o)[0], p[o]) for o, p in zip(self.ox, self.px_arr)]
        s, t = (np.concatenate(c) for c in zip(*ends))
        s, t = s[s != t], t[s != t]
        codes = np.unique(np.concatenate([s * n + t, t * n + s]))  # (s, t) sorted, both directions
        start = np.searchsorted(codes // n, np.arange(n + 1)).tolist()
        adj = (codes % n).tolist()
        out_degree = sum(o.sum(axis=1) for o in self.ox)
        seen = [False] * self.nx
        order: list[int] = []
        for root in np.argsort(-out_degree, kind="stable").tolist():
            if seen[root]:
                continue
            seen[root] = True
            head = len(order)
            order.append(root)
            while head < len(order):
                s = order[head]
                head += 1
                for t in adj[start[s] : start[s + 1]]:
                    if not seen[t]:
                        seen[t] = True
                        order.append(t)
        return order
