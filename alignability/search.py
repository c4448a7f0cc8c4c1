"""The search engine behind :mod:`alignability.reductions`: every reduction ``(phi, psi)`` from ``M_x`` to ``M_y``,
each once, exactly (eq. 1-3 of Definition 1, decided on exact rationals' ``O_M``), and their number.

:class:`Problem` joins the two halves of the search on the constraints of the pairs
(:mod:`alignability.search_constraints`): ``psi`` first (:mod:`alignability.psi_search`), then every ``phi``
completing it (:mod:`alignability.phi_search`); this module adds the counting.

Counting (:func:`alignability.reductions.count_reductions`) searches only the *core* states and counts the rest
combinatorially. Reductions: the states left several candidates split into independent parts (joined by optimal
edges and by the states of ``M_y`` that eq. 2 asks them to cover), whose counts multiply; within a part, the states
without an optimal in-edge from another state choose their images independently given the rest, and the choices
that meet eq. 2 are counted by inclusion-exclusion (:mod:`alignability.covering`). Otherwise *twins* (states
with identical optimal rows and no optimal in-edge from another state) are interchangeable, so given the core
they choose their images independently from one common domain, and the number of ways that also meet eq. 2 (or
injectivity) is a closed-form sum.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterator
from fractions import Fraction
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .consistency import Domains
from .covering import covering_count
from .maps import Reduction
from .phi_search import PhiSearch
from .psi_search import PsiSearch

__all__ = ["Problem"]


class Problem(PsiSearch, PhiSearch):
    """The constraints of one or more MDP pairs on shared maps ``(phi, psi)`` (Γ of a set of pairs), with the
    search for every solution (:meth:`solutions`) and their number (:meth:`count`)."""

    def solutions(self) -> Iterator[Reduction]:
        for psi, compat in self.psi_maps():
            for phi in self.phi_maps(psi, compat):
                yield Reduction(tuple(phi), psi)

    # -- counting ----------------------------------------------------------------------------
    @cached_property
    def sources(self) -> np.ndarray:
        """The states without an optimal in-edge from another state, ascending."""
        here = np.arange(self.nx)[:, None]
        has_in = np.zeros(self.nx, dtype=bool)
        for o, p in zip(self.ox, self.px_arr):
            has_in[p[o & (p != here)]] = True
        return np.flatnonzero(~has_in)

    def twin_classes(self) -> list[list[int]]:
        """Groups (size >= 2) of states with equal optimal rows and no optimal in-edge from another state."""
        here = np.arange(self.nx)[:, None]
        # per state and action: the successor, -1 itself, -2 not optimal
        rows = [np.where(o, np.where(p == here, -1, p), -2) for o, p in zip(self.ox, self.px_arr)]
        cand = self.sources
        if len(cand) < 2:
            return []
        _, inverse, counts = np.unique(np.hstack(rows)[cand], axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        groups: dict[int, list[int]] = defaultdict(list)
        for s, g in zip(cand.tolist(), inverse.tolist()):
            if counts[g] >= 2:
                groups[g].append(s)
        return sorted(groups.values())

    def count(self, max_states: int = 200_000) -> int:
        """The number of solutions: for reductions searched consistently, by :meth:`_count_sources`; otherwise
        with twin classes counted in closed form (by :meth:`_count_classes`), or by listing."""
        if self.consistent and not self.bijective:
            ways = self._count_sources()
            if ways is not None:
                return ways
        classes = self.twin_classes()
        free = frozenset(s for c in classes for s in c)
        total = 0
        for psi, compat in self.psi_maps():
            forced = self.forced_successors(psi) if classes else []
            for phi in self.phi_maps(psi, compat, free):
                ways = self._count_classes(phi, classes, compat, forced, max_states)
                if ways is None:  # too many value groups to count in closed form: enumerate instead
                    return sum(1 for _ in self.solutions())
                total += ways
        return total

    def _count_sources(self) -> int | None:
        """Reductions counted as a product over independent :meth:`_parts`; within a part, by searching its states
        but the :attr:`sources`, whose images are then independent choices that must cover what eq. 2 still asks
        of the part (:mod:`alignability.covering`). None where a ``psi``'s candidates are too wide to keep
        consistent or a sum too long."""
        total = 0
        for psi, compat in self.psi_maps():
            relation = self.relation(psi, compat)
            if relation is None:
                continue
            if not self.narrow(relation):
                return None
            domains = self.domains(relation)
            if domains is None:
                continue
            ways = 1
            for searched, sources, cover in self._parts(domains):
                part = 0
                for leaf in self.leaves(domains, searched):
                    image = {leaf.lists[s][0] for s in searched}
                    choices = covering_count([leaf.alone(s) for s in sources], cover - image)
                    if choices is None:
                        return None
                    part += choices
                ways *= part
                if not ways:
                    break
            total += ways
        return total

    def _parts(self, domains: Domains) -> list[tuple[list[int], list[int], set[int]]]:
        """The states with several candidates, split into parts whose choices are independent: two states are in
        one part if an optimal edge joins them (eq. 3) or both may take a state of ``M_y`` that eq. 2 asks for and
        no state with one candidate takes. Per part: its states that are not :attr:`sources` (in :attr:`order`),
        its sources, and the states of ``M_y`` it must cover. The number of reductions is the product of the
        parts' counts: the states with one candidate are consistent with any choice of the others (the candidates
        are consistent), and each part's choices meet eq. 2 on its own states to cover alone."""
        lists = domains.lists
        several = np.array([len(d) > 1 for d in lists])
        image = {d[0] for d in lists if len(d) == 1}
        to_cover = set(np.flatnonzero(self.req_states).tolist()) - image
        ends = [(s, v) for s in np.flatnonzero(several).tolist() for _, _, v in self.edges.out[s] if several[v]]
        holders: dict[int, list[int]] = defaultdict(list)
        for s in np.flatnonzero(several).tolist():
            for t in lists[s]:
                if t in to_cover:
                    holders[t].append(s)
        ends += [(held[0], s) for held in holders.values() for s in held[1:]]
        a, b = np.array(ends, dtype=np.int64).reshape(-1, 2).T
        graph = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(self.nx, self.nx))
        label = connected_components(graph, directed=False)[1].tolist()
        is_source = np.zeros(self.nx, dtype=bool)
        is_source[self.sources] = True
        parts: dict[int, tuple[list[int], list[int], set[int]]] = {}
        for s in self.order:
            if several[s]:
                part = parts.setdefault(label[s], ([], [], set()))
                part[1 if is_source[s] else 0].append(s)
        for t, held in holders.items():
            parts[label[held[0]]][2].add(t)
        return list(parts.values())

    def _count_classes(self, phi, classes, compat, forced, max_states) -> int | None:
        used = set(t for t in phi if t >= 0)
        domains = []
        for c in classes:
            rep = c[0]
            dom = []
            for t in compat.pool(rep):
                if self.bijective and t in used:
                    continue
                if all(nxt == (t if self.px[k][rep][a] == rep else phi[self.px[k][rep][a]]) for k, a, nxt in forced[t]):
                    dom.append(t)
            if not dom:
                return 0
            domains.append(set(dom))
        if self.bijective:
            required = set(range(self.ny)) - used
        else:
            required = {t for t in range(self.ny) if self.is_req[t]} - used
        # group the values by (which class domains hold them, required?)
        groups: dict[tuple, int] = defaultdict(int)
        for t in set().union(*domains) | required:
            sig = tuple(t in d for d in domains)
            if not any(sig):
                return 0  # a required value nobody can reach
            groups[(sig, t in required)] += 1
        keys = list(groups)
        sizes = [groups[g] for g in keys]

        def load_weight(g: int, m: int) -> int:
            n, req = sizes[g], keys[g][1]
            if self.bijective:
                if req:
                    return math.factorial(n) if m == n else 0
                return math.perm(n, m)
            if req:
                return sum((-1) ** j * math.comb(n, j) * (n - j) ** m for j in range(n + 1))
            return n**m

        # DP over classes: state = members placed in each group; weight = prod_c k_c! / prod_g x_cg!
        layer: dict[tuple[int, ...], Fraction] = {tuple(0 for _ in keys): Fraction(1)}
        for ci, c in enumerate(classes):
            k = len(c)
            allowed = [g for g, key in enumerate(keys) if key[0][ci]]
            if math.comb(k + len(allowed) - 1, len(allowed) - 1) * len(layer) > max_states:
                return None
            nxt: dict[tuple[int, ...], Fraction] = defaultdict(Fraction)
            for load, w in layer.items():
                for split in _compositions(k, len(allowed)):
                    new = list(load)
                    coef = Fraction(math.factorial(k))
                    for g, x in zip(allowed, split):
                        new[g] += x
                        coef /= math.factorial(x)
                    nxt[tuple(new)] += w * coef
            layer = nxt
        total = Fraction(0)
        for load, w in layer.items():
            prod = 1
            for g, m in enumerate(load):
                prod *= load_weight(g, m)
                if prod == 0:
                    break
            total += w * prod
        assert total.denominator == 1
        return int(total)


def _compositions(total: int, parts: int) -> Iterator[tuple[int, ...]]:
    """All tuples of ``parts`` non-negative ints summing to ``total``."""
    if parts == 0:
        if total == 0:
            yield ()
        return
    if parts == 1:
        yield (total,)
        return
    for first in range(total + 1):
        for rest in _compositions(total - first, parts - 1):
            yield (first, *rest)
