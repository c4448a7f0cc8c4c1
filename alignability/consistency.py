"""The candidates a reduction can give each state of ``M_x``, for a fixed ``psi``: the greatest consistent
relation between the states of ``M_x`` and ``M_y`` (paper, Definition 1), kept as the search assigns states.

Which constraints bind where: eq. 1 and eq. 3 quantify over every pair ``(s, a)`` of ``M_x`` but bind only
where ``O_y(phi(s), psi(a)) = 1``, and there eq. 1 makes ``O_x(s, a) = 1``; so the transitions that matter
are the optimal pairs of ``M_y`` (read through ``psi``) and, under them, optimal pairs of ``M_x``. A
non-optimal pair of ``M_y`` constrains nothing, and eq. 2 asks a preimage only of the states of ``M_y``'s
optimal pairs. Given the relation ``D`` the search starts from (eq. 1 and the state signatures), the
greatest ``R ⊆ D`` with, for every pair of MDPs and every action ``a`` (``b = psi(a)``):

- forwards (eq. 3):  ``(s, t) ∈ R`` and ``O_y(t, b) = 1``  =>  ``(P_x(s, a), P_y(t, b)) ∈ R``;
- backwards (eq. 3): ``(s, t) ∈ R`` and ``O_x(p, a) = 1``, ``P_x(p, a) = s``  =>  some ``(p, u) ∈ R`` has
  ``O_y(u, b) = 0`` or ``P_y(u, b) = t``.

*Soundness.* Let ``(phi, psi)`` be a reduction and ``G = {(s, phi(s))}``. ``G ⊆ D``. Forwards: if
``O_y(phi(s), b) = 1`` then eq. 3 gives ``P_y(phi(s), b) = phi(P_x(s, a))``, so the successor pair is in ``G``.
Backwards: take ``u = phi(p)``; either ``O_y(u, b) = 0`` or eq. 3 gives ``P_y(u, b) = phi(P_x(p, a)) = phi(s)``.
So ``G`` is a post-fixed point of the monotone map whose greatest fixed point is ``R`` and, by Knaster-Tarski,
``G ⊆ R``. The same holds inside any ``D`` that contains ``G``, e.g. after the search fixed some states to
their images under ``phi``. So a candidate outside ``R`` is in no reduction: removing it changes neither the
reductions nor the order in which a search lists them. If a state of ``M_x`` keeps no candidate, or a state of
an optimal pair of ``M_y`` (eq. 2) is a candidate of no state, there is none; for bijections, neither is there
if two states keep the same one candidate. Where every state keeps one candidate, the candidates are a
reduction: eq. 1 holds inside ``D``, eq. 3 by the forward condition, eq. 2 for states by the test above (for
bijections, by injectivity where ``|S_x| = |S_y|``), and eq. 2 for actions is the caller's (its ``psi``).

*Computing it.* The forward part only depends on a state's forward behaviour: states of ``M_x`` that are
bisimilar along optimal edges (same row of ``D`` and of ``O_x``, bisimilar successors) have equal rows of
the forward fixed point, and likewise for columns on ``M_y``'s side. So the forward fixed point is iterated
on the two quotients, on numpy arrays (:func:`forward_relation`); then both conditions are propagated over a work
list of arcs (arc consistency, :func:`consistent_domains`), which :class:`Domains` also does after each of the
search's assignments, with an undo trail.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["Edges", "optimal_edges", "Relation", "bisimulation", "forward_relation", "Domains", "consistent_domains"]

QUOTIENT_FROM = 4096  # pairs of states above which the forward fixed point runs on the quotients


Edge = tuple[int, int, int]
Arc = tuple[int, bool, int, int, int]


class Edges(NamedTuple):
    """The optimal edges of ``M_x`` (of every pair of MDPs), per state: ``out[s]`` the (pair, action,
    successor), ``into[s]`` the (pair, action, predecessor), and ``watch[v]`` the arcs to revise when the
    candidates of ``v`` change: ``(s, forwards, pair, action, v)`` for the edges ``s -a-> v`` (forwards) and
    ``v -a-> s``. Tuples of ints, which the garbage collector stops tracking."""

    out: list[tuple[Edge, ...]]
    into: list[tuple[Edge, ...]]
    watch: list[tuple[Arc, ...]]


def optimal_edges(ox: Sequence[np.ndarray], px: Sequence[np.ndarray]) -> Edges:
    """:class:`Edges` of the pairs ``ox[k], px[k]``, per state in the order (pair, action)."""
    n = len(ox[0])
    found = []
    for k, (o, p) in enumerate(zip(ox, px)):
        rows, cols = np.nonzero(o)
        found.append((rows, np.full(len(rows), k), cols, p[rows, cols]))
    s, k, a, t = (np.concatenate(c) for c in zip(*found))

    def per_state(at: np.ndarray, other: np.ndarray) -> list[tuple[Edge, ...]]:
        order = np.lexsort((a, k, at))
        items = list(zip(k[order].tolist(), a[order].tolist(), other[order].tolist()))
        start = np.searchsorted(at[order], np.arange(n + 1)).tolist()
        return [tuple(items[start[i] : start[i + 1]]) for i in range(n)]

    out, into = per_state(s, t), per_state(t, s)
    watch = [
        tuple((p, True, k, a, v) for k, a, p in into[v]) + tuple((w, False, k, a, v) for k, a, w in out[v])
        for v in range(n)
    ]
    return Edges(out, into, watch)


class Relation(NamedTuple):
    """The forward fixed point on the quotients: ``pairs[i, j]`` for the classes ``x_class`` of ``M_x``'s states and
    ``y_class`` of ``M_y``'s; ``on[k][t, a] = O_y(t, psi a)``, ``to[k][t, a] = P_y(t, psi a)``."""

    x_class: np.ndarray
    y_class: np.ndarray
    pairs: np.ndarray
    on: list[np.ndarray]
    to: list[np.ndarray]

    def width(self) -> int:
        """The number of candidates, over all states of ``M_x``."""
        per_class = self.pairs.astype(np.int64) @ np.bincount(self.y_class, minlength=self.pairs.shape[1])
        return int(per_class[self.x_class].sum())

    def lists(self) -> list[list[int]]:
        """Per state of ``M_x``, its candidates, ascending (one list object per class)."""
        class_lists: list[list[int]] = [[] for _ in range(len(self.pairs))]
        for c, t in zip(*(ix.tolist() for ix in np.nonzero(self.pairs[:, self.y_class]))):
            class_lists[c].append(t)
        return [class_lists[c] for c in self.x_class.tolist()]


def forward_relation(
    ox: Sequence[np.ndarray],
    px: Sequence[np.ndarray],
    oy: Sequence[np.ndarray],
    py: Sequence[np.ndarray],
    psi: Sequence[int],
    x_key: np.ndarray,
    y_key: np.ndarray,
    allowed: np.ndarray,
    required: np.ndarray,
    bisimulations: tuple[np.ndarray, np.ndarray] | None = None,
) -> Relation | None:
    """The greatest relation inside ``D[s, t] = allowed[x_key[s], y_key[t]]`` closed under the forward condition
    (module docstring), per pair ``k`` of MDPs ``ox[k], px[k]`` (``M_x``) and ``oy[k], py[k]`` (``M_y``); None
    where it shows there is no reduction with this ``psi``. ``bisimulations``: the :func:`bisimulation` of each
    side, which ``psi`` does not change (computed once by the caller, they leave less to refine)."""
    cols = list(psi)
    on = [o[:, cols] for o in oy]
    to = [p[:, cols] for p in py]
    if len(x_key) * len(y_key) > QUOTIENT_FROM:
        x_base, y_base = bisimulations or (np.zeros(len(x_key), np.int64), np.zeros(len(y_key), np.int64))
        xc, yc = _stable_classes(row_ids([x_key, x_base]), ox, px), _stable_classes(row_ids([y_key, y_base]), on, to)
    else:  # small: every state its own class (also stable)
        xc, yc = np.arange(len(x_key)), np.arange(len(y_key))
    xrep, yrep = _representatives(xc), _representatives(yc)
    r = allowed[x_key[xrep]][:, y_key[yrep]]
    r = _forward_fixed_point(r, [xc[p[xrep]] for p in px], [(o[yrep], yc[p[yrep]]) for o, p in zip(on, to)])
    if not r.any(axis=1).all() or not r.any(axis=0)[yc[required]].all():
        return None
    return Relation(xc, yc, r, on, to)


def consistent_domains(relation: Relation, edges: Edges, required: np.ndarray, injective: bool) -> Domains | None:
    """The greatest relation inside ``relation`` closed under both conditions (module docstring), ``edges`` those
    of ``M_x``; None where it shows there is no reduction."""
    domains = Domains(relation.lists(), edges, relation.on, relation.to, required, injective)
    if injective and max(domains.fixed, default=0) > 1:
        return None
    return domains if domains.propagate([arc for arcs in edges.watch for arc in arcs]) else None


class Domains:
    """Per state of ``M_x`` its candidates (a sorted list and a set, replaced, never changed in place), kept
    consistent by :meth:`restrict`; :meth:`undo` returns to an earlier :meth:`mark`."""

    def __init__(
        self,
        lists: list[list[int]],
        edges: Edges,
        oyp: Sequence[np.ndarray],
        pyp: Sequence[np.ndarray],
        required: np.ndarray,
        injective: bool,
    ) -> None:
        self.lists, self.edges = lists, edges
        shared: dict[int, set[int]] = {}
        self.sets = [shared.setdefault(id(d), set(d)) for d in lists]
        self.on = [o.tolist() for o in oyp]  # on[k][t][a]: O_y(t, psi a)
        self.to = [p.tolist() for p in pyp]  # to[k][t][a]: P_y(t, psi a)
        self.required = required.tolist()
        # reductions: per state of M_y, how many candidate lists hold it (eq. 2); bijections: how many states
        # have it as their one candidate (injectivity, which covers every state where |S_x| = |S_y|)
        self.cover = None if injective else _counts(lists, len(self.required))
        self.fixed = _counts([d for d in lists if len(d) == 1], len(self.required)) if injective else None
        self.trail: list[tuple[int, list[int], set[int]]] = []

    def mark(self) -> int:
        return len(self.trail)

    def undo(self, mark: int) -> None:
        lists, sets, cover, fixed = self.lists, self.sets, self.cover, self.fixed
        while len(self.trail) > mark:
            s, old, old_set = self.trail.pop()
            if cover is not None:
                cur = sets[s]
                for t in old:
                    if t not in cur:
                        cover[t] += 1
            else:
                if len(lists[s]) == 1:
                    fixed[lists[s][0]] -= 1
                if len(old) == 1:
                    fixed[old[0]] += 1
            lists[s], sets[s] = old, old_set

    def restrict(self, s: int, keep: list[int]) -> bool:
        """Leave ``s`` only the candidates ``keep`` (a sorted sublist) and propagate; False if that shows there is
        no reduction (the caller then undoes to its mark)."""
        return self._set(s, keep) and self.propagate(list(self.edges.watch[s]))

    def propagate(self, arcs: list[Arc]) -> bool:
        """Revise the ``arcs`` (:class:`Edges`), and those watching every state that loses candidates, to the
        fixed point: forwards, ``O_y(t, b) = 1`` needs ``P_y(t, b)`` among the candidates of ``v``; backwards,
        ``t`` needs a candidate ``u`` of ``v`` with ``O_y(u, b) = 0`` or ``P_y(u, b) = t``."""
        lists, sets, on, to, watch = self.lists, self.sets, self.on, self.to, self.edges.watch
        while arcs:
            s, forwards, k, a, v = arcs.pop()
            cur, o, tt = lists[s], on[k], to[k]
            if forwards:
                sv = sets[v]
                keep = [t for t in cur if not o[t][a] or tt[t][a] in sv]
            elif len(lists[v]) == 1:  # one candidate u: P_y(u, b) is the only support, if O_y(u, b) = 1
                u = lists[v][0]
                if not o[u][a]:
                    continue
                t = tt[u][a]
                keep = [t] if t in sets[s] else []
            else:
                lv = lists[v]
                if not all(o[u][a] for u in lv):
                    continue
                images = {tt[u][a] for u in lv}
                keep = [t for t in cur if t in images]
            if len(keep) == len(cur):
                continue
            if not self._set(s, keep):
                return False
            arcs.extend(watch[s])
        return True

    def alone(self, s: int) -> list[int]:
        """The candidates of ``s`` that are exact where every other state has one candidate and ``s`` no optimal
        in-edge from another state: then only ``s``'s own loops are read loosely, and here exactly (eq. 3:
        ``P_y(t, b) = t``)."""
        loops = [(k, a) for k, a, v in self.edges.out[s] if v == s]
        on, to = self.on, self.to
        return [t for t in self.lists[s] if all(not on[k][t][a] or to[k][t][a] == t for k, a in loops)]

    def _set(self, s: int, keep: list[int]) -> bool:
        """Replace the candidates of ``s`` by ``keep`` (on the trail); False where eq. 2, a non-empty domain or
        injectivity fails."""
        old, old_set = self.lists[s], self.sets[s]
        self.trail.append((s, old, old_set))
        new = set(keep)
        self.lists[s], self.sets[s] = keep, new
        cover, fixed = self.cover, self.fixed
        ok = bool(keep)
        if cover is not None:
            required = self.required
            for t in old:
                if t not in new:
                    cover[t] -= 1
                    if not cover[t] and required[t]:
                        ok = False
        else:
            if len(old) == 1:
                fixed[old[0]] -= 1
            if len(keep) == 1:
                fixed[keep[0]] += 1
                ok = ok and fixed[keep[0]] == 1
        return ok


def _counts(lists: list[list[int]], n: int) -> list[int]:
    """Per value ``0..n-1``: in how many of ``lists`` it is (a list shared by several states counted once each)."""
    counts = [0] * n
    times = Counter(map(id, lists))
    for d in {id(d): d for d in lists}.values():
        m = times[id(d)]
        for t in d:
            counts[t] += m
    return counts


def _representatives(classes: np.ndarray) -> np.ndarray:
    """One state per class (the first)."""
    rep = np.empty(int(classes.max()) + 1, dtype=np.int64)
    rep[classes[::-1]] = np.arange(len(classes))[::-1]
    return rep


def bisimulation(ok: Sequence[np.ndarray], nxt: Sequence[np.ndarray]) -> np.ndarray:
    """The coarsest partition of an MDP's states by their optimal actions that is stable along its optimal edges
    (of every pair ``ok[k]``, ``nxt[k]``). It does not depend on ``psi``: stable for every action, it is stable for
    the actions ``psi`` reads, so :func:`forward_relation` refines it instead of starting over."""
    return _stable_classes(np.zeros(len(ok[0]), dtype=np.int64), ok, nxt)


def _stable_classes(key: np.ndarray, ok: Sequence[np.ndarray], nxt: Sequence[np.ndarray]) -> np.ndarray:
    """The coarsest partition finer than ``key`` and the optimal actions of every pair, stable along the
    optimal edges ``v -> nxt[k][v, a]`` (a bisimulation), as class ids ``0..c-1``; exact (no hashing)."""
    fixed = [np.asarray(key, dtype=np.int64), *(o[:, a].astype(np.int64) for o in ok for a in range(o.shape[1]))]
    classes = row_ids(fixed)
    count = int(classes.max()) + 1
    while True:
        succ = [np.where(o[:, a], classes[p[:, a]], -1) for o, p in zip(ok, nxt) for a in range(o.shape[1])]
        new = row_ids([classes, *succ])
        new_count = int(new.max()) + 1
        if new_count == count:
            return classes
        classes, count = new, new_count


def row_ids(cols: list[np.ndarray]) -> np.ndarray:
    """Ids ``0..c-1`` of the rows of ``cols`` (one array per column), equal exactly where the rows are."""
    order = np.lexsort(cols[::-1])
    change = np.zeros(len(order), dtype=bool)
    for c in cols:
        s = c[order]
        change[1:] |= s[1:] != s[:-1]
    ids = np.empty(len(order), dtype=np.int64)
    ids[order] = np.cumsum(change)
    return ids


def _forward_fixed_point(
    r: np.ndarray, x_next: list[np.ndarray], y_edges: list[tuple[np.ndarray, np.ndarray]]
) -> np.ndarray:
    """The greatest ``R ⊆ r`` closed under the forward condition, on the quotients: per pair of MDPs,
    ``x_next[k]`` the successor classes of ``M_x``'s classes, ``y_edges[k]`` the optimal actions and the
    successor classes of ``M_y``'s. Stops early, with a class left without candidates, where the fixed point has
    one (the search's wrong ``psi`` are mostly found out in the first passes). Works on ``R`` transposed (a row per
    class of ``M_y``), revising in place the rows of each action's optimal pairs, over the whole matrix while over
    a tenth of it holds, then over the pairs left (revising in place only removes pairs outside the fixed point, so
    it reaches the same one, in fewer passes)."""
    rt = np.ascontiguousarray(r.T)
    actions = []  # per pair and action: the classes of M_y where it is optimal, their successors, M_x's successors
    for nx, (oy, ny) in zip(x_next, y_edges):
        for a in range(oy.shape[1]):
            rows = np.flatnonzero(oy[:, a])
            if len(rows):
                actions.append((rows, ny[rows, a], nx[:, a]))
    count = np.count_nonzero(rt)
    while 10 * count > rt.size:
        for rows, y_next, x_succ in actions:
            rt[rows] &= rt[y_next][:, x_succ]
        new_count = np.count_nonzero(rt)
        if new_count == count or not rt.any(axis=0).all():
            return rt.T
        count = new_count
    j, i = np.nonzero(rt)
    while True:
        keep = np.ones(len(i), dtype=bool)
        for nx, (oy, ny) in zip(x_next, y_edges):
            for a in range(oy.shape[1]):
                keep &= ~oy[j, a] | rt[ny[j, a], nx[i, a]]
        if keep.all():
            return rt.T
        rt[j[~keep], i[~keep]] = False
        if not rt[:, np.unique(i[~keep])].any(axis=0).all():  # a class without candidates stays so: no reduction
            return rt.T
        i, j = i[keep], j[keep]
