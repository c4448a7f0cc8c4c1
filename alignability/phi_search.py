"""The ``phi`` half of the reduction search (:mod:`alignability.search`): every state map ``phi`` completing one
``psi`` (eq. 1-3 of Definition 1), each once, in a fixed order.

``phi`` is assigned state by state, in :attr:`alignability.search_constraints.Constraints.order`, trying each
state's candidates in ascending order; so the maps of one ``psi`` come in the lexicographic order of their images
along that order. Where eq. 1 is an inequality (reductions), every state's candidates are kept consistent
(:mod:`alignability.consistency`: eq. 3 forwards and backwards, eq. 2 as preimage counts) after each
assignment, which removes only candidates in no reduction, so the maps and their order are those of the plain
search (:class:`PlainPhiSearch`, also used with ``pruning=False``), which propagates eq. 3 forwards only
(``phi(P_x(s, a))`` is forced) and filters candidates against assigned successors. Where the compatibility
leaves one candidate per state (refined signatures, eq. 1 an equality), the map is checked on arrays instead
of searched.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from functools import cached_property

import numpy as np

from .consistency import Domains, Relation, bisimulation, consistent_domains, forward_relation
from .search_constraints import Constraints
from .state_signatures import Compat

__all__ = ["PhiSearch", "PlainPhiSearch", "MAX_WIDTH"]

# the most candidates per state on average for which the search keeps them consistent (keeping wider candidate
# lists consistent costs more than the dead ends it saves)
MAX_WIDTH = 16


class PhiSearch(Constraints):
    """The constraints with the search for the ``phi`` completing a ``psi`` (:meth:`phi_maps`)."""

    def forced_successors(self, psi: tuple[int, ...]) -> list[list[tuple[int, int, int]]]:
        """``forced[t]``: the (pair, action_x, successor_y) with ``O_y(t, psi(a)) = 1`` (eq. 3 applies)."""
        return [
            [
                (k, a, self.py[k][t][psi[a]])
                for k in range(len(self.py))
                for a in range(self.ax)
                if self.oyl[k][t][psi[a]]
            ]
            for t in range(self.ny)
        ]

    def phi_maps(self, psi: tuple[int, ...], compat: Compat, free: frozenset[int] = frozenset()) -> Iterator[list[int]]:
        """Every ``phi`` completing ``psi`` (eq. 1-3, injective if bijective); ``free`` states stay -1
        and the surjectivity check is left to the caller when ``free`` is non-empty. Listed in the
        lexicographic order of ``(phi[s] for s in order)``, with or without pruning."""
        only = compat.matching() if not free else None
        if only is not None:  # one candidate per state: check it instead of searching
            if self._is_solution(only, psi):
                yield only.tolist()
            return
        if self.consistent:
            relation = self.relation(psi, compat)
            if relation is None:
                return
            if self.narrow(relation):
                domains = self.domains(relation)
                if domains is not None:
                    for leaf in self.leaves(domains, [s for s in self.order if s not in free]):
                        yield [-1 if s in free else d[0] for s, d in enumerate(leaf.lists)]
                return
        yield from PlainPhiSearch(self, psi, compat, free).maps()

    def relation(self, psi: tuple[int, ...], compat: Compat) -> Relation | None:
        """The candidates closed under eq. 3 forwards (:func:`alignability.consistency.forward_relation`)."""
        x_key, y_key, allowed = compat.keys()
        return forward_relation(
            self.ox, self.px_arr, self.oy, self.py_arr, psi, x_key, y_key, allowed, self.req_states, self.bisimulations
        )

    @cached_property
    def bisimulations(self) -> tuple[np.ndarray, np.ndarray]:
        """:func:`alignability.consistency.bisimulation` of ``M_x`` and of ``M_y`` (all pairs)."""
        return bisimulation(self.ox, self.px_arr), bisimulation(self.oy, self.py_arr)

    def narrow(self, relation: Relation) -> bool:
        """Whether the search keeps the candidates consistent (few enough of them, ``MAX_WIDTH``)."""
        return relation.width() <= MAX_WIDTH * self.nx

    def domains(self, relation: Relation) -> Domains | None:
        """The candidates kept consistent (:func:`alignability.consistency.consistent_domains`)."""
        return consistent_domains(relation, self.edges, self.req_states, self.bijective)

    def leaves(self, domains: Domains, order: list[int]) -> Iterator[Domains]:
        """:meth:`phi_maps` keeping every state's candidates consistent (:mod:`alignability.consistency`): a
        depth-first search over ``order`` that tries a state's candidates in ascending order and skips states
        left one, so it finds the same maps in the same order, without the dead ends the pruning rules out.
        Yields ``domains`` where every state of ``order`` has one candidate (valid until the next step), and
        leaves them as they were."""
        lists = domains.lists
        n = len(order)

        def branch(i: int) -> int:  # the next state from order[i] on that keeps more than one candidate
            while i < n and len(lists[order[i]]) == 1:
                i += 1
            return i

        # iterative DFS: frames of (index in order, candidate list, next position, trail mark)
        frames: list[list] = []
        i = branch(0)
        if i < n:
            frames.append([i, lists[order[i]], 0, domains.mark()])
        else:
            yield domains
        while frames:
            frame = frames[-1]
            i, cands, j, mark = frame
            domains.undo(mark)
            if j >= len(cands):
                frames.pop()
                continue
            frame[2] = j + 1
            if not domains.restrict(order[i], [cands[j]]):
                continue
            nxt = branch(i + 1)
            if nxt == n:
                yield domains
                continue
            frames.append([nxt, lists[order[nxt]], 0, domains.mark()])

    def _is_solution(self, phi: np.ndarray, psi: tuple[int, ...]) -> bool:
        """Eq. 1 and eq. 3 for a bijective ``phi`` (eq. 2 then holds: ``psi_maps`` covers the actions)."""
        cols = list(psi)
        for ox, oy, px, py in zip(self.ox, self.oy, self.px_arr, self.py_arr):
            hit = oy[phi][:, cols]
            if (hit & ~ox).any() or not (py[phi][:, cols] == phi[px])[hit].all():
                return False
        return True


class PlainPhiSearch:
    """The ``phi`` completing one ``psi``, searched without consistent candidates: a depth-first search over the
    states of :attr:`~alignability.search_constraints.Constraints.order` (but the ``free`` ones) that gives each
    unassigned state its candidates (:meth:`candidates`) in ascending order, assigns one and follows eq. 3
    forwards from it (:meth:`assign`), and backtracks by undoing assignments down to a mark on a trail
    (:meth:`undo`). :meth:`maps` lists the maps, each once, in the lexicographic order of their images along
    the order."""

    def __init__(self, search: PhiSearch, psi: tuple[int, ...], compat: Compat, free: frozenset[int]) -> None:
        self.search, self.psi = search, psi
        self.ok, self.pool = compat.ok, compat.pool
        self.px, self.py, self.out_x, self.equal = search.px, search.py, search.out_x, search.equal
        self.is_req, self.bijective, self.n_req, self.nx = search.is_req, search.bijective, search.n_req, search.nx
        self.forced = search.forced_successors(psi)
        # preds[k][(t', a_x)]: y-states t with O_y(t, psi a) and P_y(t, psi a) = t'
        self.preds: list[dict[tuple[int, int], list[int]]] = [defaultdict(list) for _ in search.py]
        for t in range(search.ny):
            for k, a, nxt in self.forced[t]:
                self.preds[k][(nxt, a)].append(t)
        self.order = [s for s in search.order if s not in free]
        self.n_core = len(self.order)
        self.check_cover = not free
        self.phi = [-1] * search.nx  # the map so far, -1 where unassigned
        self.used = [0] * search.ny  # preimages assigned so far, per state of M_y
        self.trail: list[int] = []  # the states assigned, in the order assigned
        self.covered = 0  # states of M_y that eq. 2 asks for and that have a preimage

    def assign(self, s0: int, t0: int) -> bool:
        """Set ``phi(s0) = t0`` and every image eq. 3 then forces (``phi(P_x(s, a)) = P_y(phi s, psi a)`` where
        ``O_y(phi s, psi a) = 1``), recording each on the trail; False at the first conflict (an image already
        different, a pair eq. 1 or the signatures rule out, an image used twice by a bijection), the
        assignments made so far left on the trail for :meth:`undo`."""
        phi, used, trail, forced = self.phi, self.used, self.trail, self.forced
        ok, is_req, bij, px = self.ok, self.is_req, self.bijective, self.px
        stack = [(s0, t0)]
        while stack:
            s, t = stack.pop()
            cur = phi[s]
            if cur >= 0:
                if cur != t:
                    return False
                continue
            if not ok(s, t) or (bij and used[t]):
                return False
            phi[s] = t
            if used[t] == 0 and is_req[t]:
                self.covered += 1
            used[t] += 1
            trail.append(s)
            for k, a, nxt in forced[t]:
                succ = px[k][s][a]
                cur = phi[succ]
                if cur < 0:
                    stack.append((succ, nxt))
                elif cur != nxt:
                    return False
        return True

    def undo(self, mark: int) -> None:
        """Unassign the states assigned since the trail had ``mark`` entries."""
        trail = self.trail
        if len(trail) <= mark:  # most calls: nothing assigned since
            return
        phi, used, is_req = self.phi, self.used, self.is_req
        while len(trail) > mark:
            s = trail.pop()
            t = phi[s]
            phi[s] = -1
            used[t] -= 1
            if used[t] == 0 and is_req[t]:
                self.covered -= 1

    def candidates(self, s: int) -> list[int]:
        """The images ``s`` may take given the assigned states: compatible (:class:`Compat`), unused by a
        bijection, and agreeing with eq. 3 on every optimal edge to an assigned successor. Where eq. 1 is an
        equality in the edge's pair, only the optimal predecessors of the successor's image qualify."""
        phi, psi, ok, preds, equal = self.phi, self.psi, self.ok, self.preds, self.equal
        base = None
        checks = []
        for k, a, nxt in self.out_x[s]:
            target = phi[nxt]
            if target < 0:
                continue
            if equal[k]:
                base = [t for t in preds[k].get((target, a), ()) if ok(s, t)]
            checks.append((k, psi[a], target))
        ts = self.pool(s) if base is None else base
        oyl, py, bij, used = self.search.oyl, self.py, self.bijective, self.used
        return [
            t
            for t in ts
            if not (bij and used[t]) and all(not oyl[k][t][ay] or py[k][t][ay] == tg for k, ay, tg in checks)
        ]

    def can_cover(self) -> bool:
        """Whether the unassigned states are still as many as the states eq. 2 asks to cover and no image covers."""
        return self.n_req - self.covered <= self.nx - len(self.trail)

    def covers(self) -> bool:
        """Whether a complete map meets eq. 2 on states (or the caller checks it: some states are ``free``)."""
        return not self.check_cover or self.covered == self.n_req

    def next_unassigned(self, i: int) -> int:
        """The first position from ``i`` on in the order whose state is unassigned (``len(order)`` if none)."""
        order, phi, n = self.order, self.phi, self.n_core
        while i < n and phi[order[i]] >= 0:
            i += 1
        return i

    def maps(self) -> Iterator[list[int]]:
        """Every ``phi`` (a new list each) with the ``free`` states left -1, in the search's order."""
        order, n_core, phi, trail = self.order, self.n_core, self.phi, self.trail
        assign, undo, candidates = self.assign, self.undo, self.candidates
        can_cover, covers, next_unassigned = self.can_cover, self.covers, self.next_unassigned
        i = next_unassigned(0)
        if i == n_core:
            if covers():
                yield list(phi)
            return
        # iterative DFS: frames of (index in order, candidate list, next position, trail mark)
        frames: list[list] = [[i, candidates(order[i]), 0, len(trail)]]
        while frames:
            frame = frames[-1]
            i, cands, j, mark = frame
            undo(mark)
            if j >= len(cands):
                frames.pop()
                continue
            frame[2] = j + 1
            if not assign(order[i], cands[j]) or not can_cover():
                continue
            nxt = next_unassigned(i + 1)
            if nxt == n_core:
                if covers():
                    yield list(phi)
                continue
            frames.append([nxt, candidates(order[nxt]), 0, len(trail)])
        undo(0)
