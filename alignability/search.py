"""The search engine behind :mod:`alignability.reductions`: every reduction ``(phi, psi)`` from ``M_x`` to ``M_y``,
each once, exactly (eq. 1-3 of Definition 1, decided on exact rationals' ``O_M``).

The search chooses ``psi`` first (few actions), keeping a compatibility matrix ``C[s_x, s_y]`` (eq. 1
for the actions chosen so far), then assigns ``phi`` state by state, in a fixed order, trying each state's
candidates in ascending order; so the maps of one ``psi`` come in the lexicographic order of their images
along that order. Where eq. 1 is an inequality (reductions), every state's candidates are kept consistent
(:mod:`alignability.consistency`: eq. 3 forwards and backwards, eq. 2 as preimage counts) after each
assignment, which removes only candidates in no reduction, so the maps and their order are those of the plain
search (``pruning=False``), which propagates eq. 3 forwards only (``phi(P_x(s, a))`` is forced) and filters
candidates against assigned successors. Where eq. 1 is an equality (permutations with ``|O_x| = |O_y|``), the
signatures are refined to the stable colouring of both graphs (:mod:`alignability.refinement`); when that
leaves one candidate per state, the map is checked on arrays instead of searched. Counting
(:func:`alignability.reductions.count_reductions`) searches only the *core* states and counts the rest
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
from collections.abc import Iterator, Sequence
from fractions import Fraction
from functools import cache, cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .consistency import (
    Domains,
    Edges,
    Relation,
    bisimulation,
    consistent_domains,
    forward_relation,
    optimal_edges,
    row_ids,
)
from .covering import covering_count
from .maps import Reduction
from .mdp import FiniteMDP
from .progress import Progress
from .refinement import refine
from .solve import optimality

__all__ = ["Problem"]

# the most pairs (states of M_x times states of M_y) for which the search keeps its candidates consistent
# (the relation is a dense boolean array of the two quotients), and the most candidates per state on average
# (keeping wider candidate lists consistent costs more than the dead ends it saves)
MAX_PAIRS = 20_000_000
MAX_WIDTH = 16


class _Descend:
    """A subtree for :func:`_depth_first` to search before the rest of its parent."""

    __slots__ = ("child",)

    def __init__(self, child: Iterator):
        self.child = child


def _depth_first(root: Iterator, progress: Progress) -> Iterator:
    """The items of a tree of generators (each yields items and :class:`_Descend` subtrees), in the order nested
    ``yield from`` would give them, on an explicit stack: the tree is as deep as an MDP has actions, which can be
    more than Python's recursion limit. Each subtree entered counts in ``progress``, with its depth."""
    stack = [root]
    while stack:
        item = next(stack[-1], _Descend)
        if item is _Descend:
            stack.pop()
        elif isinstance(item, _Descend):
            stack.append(item.child)
            progress.update(depth=len(stack) - 1)
        else:
            yield item


class _Compat:
    """Which ``s_y`` each ``s_x`` may map to, from exact state signatures: the signatures (ids of
    isomorphism invariants, where eq. 1 is an equality) must agree, and the optimal pairs of ``s_y``
    (through ``psi``, as a bit mask) must be optimal at ``s_x`` (eq. 1)."""

    def __init__(self, x_sig: np.ndarray, x_mask: np.ndarray, y_sig: np.ndarray, y_mask: np.ndarray) -> None:
        self.x_sig_arr, self.x_mask_arr, self.y_sig_arr, self.y_mask_arr = x_sig, x_mask, y_sig, y_mask
        self._pools: dict[tuple[int, int], list[int]] = {}

    @cached_property
    def x_sig(self) -> list[int]:
        return self.x_sig_arr.tolist()

    @cached_property
    def y_sig(self) -> list[int]:
        return self.y_sig_arr.tolist()

    @cached_property
    def x_mask(self) -> list[int]:
        return self.x_mask_arr.tolist()

    @cached_property
    def y_mask(self) -> list[int]:
        return self.y_mask_arr.tolist()

    @cached_property
    def x_keys(self) -> tuple[np.ndarray, list[tuple[int, int]], np.ndarray]:
        return _key_table(self.x_sig_arr, self.x_mask_arr)

    @cached_property
    def y_keys(self) -> tuple[np.ndarray, list[tuple[int, int]], np.ndarray]:
        return _key_table(self.y_sig_arr, self.y_mask_arr)

    def matching(self) -> np.ndarray | None:
        """Where every signature holds exactly one state of each side and no mask is set: the one
        candidate ``phi`` (``phi[s_x]`` the ``s_y`` of the same signature); otherwise None."""
        x, y = self.x_sig_arr, self.y_sig_arr
        if len(x) != len(y) or self.x_mask_arr.any() or self.y_mask_arr.any():
            return None
        ox, oy = np.argsort(x, kind="stable"), np.argsort(y, kind="stable")
        xs = x[ox]
        if not np.array_equal(xs, y[oy]) or (xs[1:] == xs[:-1]).any():
            return None
        phi = np.empty(len(x), dtype=np.int64)
        phi[ox] = oy
        return phi

    @cached_property
    def groups(self) -> dict[int, dict[int, list[int]]]:
        """``groups[signature][mask]``: the states of ``M_y`` with that signature and mask."""
        groups: dict[int, dict[int, list[int]]] = defaultdict(lambda: defaultdict(list))
        for t, (g, m) in enumerate(zip(self.y_sig, self.y_mask)):
            groups[g][m].append(t)
        return groups

    def ok(self, s: int, t: int) -> bool:
        return self.x_sig[s] == self.y_sig[t] and not self.y_mask[t] & ~self.x_mask[s]

    def pool(self, s: int) -> list[int]:
        key = (self.x_sig[s], self.x_mask[s])
        found = self._pools.get(key)
        if found is None:
            masks = self.groups.get(key[0], {})
            found = self._pools[key] = sorted(t for m, ts in masks.items() if not m & ~key[1] for t in ts)
        return found

    def keys(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`ok` as a table: ids of the states' (signature, mask) on each side, and which ids may meet."""
        (x_ids, x_pairs, _), (y_ids, y_pairs, _) = self.x_keys, self.y_keys
        allowed = [[g == h and not m & ~n for h, m in y_pairs] for g, n in x_pairs]
        return x_ids, y_ids, np.array(allowed, dtype=bool).reshape(len(x_pairs), len(y_pairs))

    def feasible(self, required: np.ndarray, bijective: bool) -> bool:
        """Every ``s_x`` keeps a candidate; every ``required`` ``s_y`` (every one, for bijections) keeps a
        possible preimage; for bijections, signature classes have equal sizes on both sides."""
        if not self.x_mask_arr.any() and not self.y_mask_arr.any():  # signatures alone decide
            x, y = self.x_sig_arr, self.y_sig_arr
            if bijective:
                return len(x) == len(y) and np.array_equal(np.sort(x), np.sort(y))
            return bool(np.isin(x, y).all() and np.isin(y[required], x).all())
        (_, x_pairs, x_counts), (y_ids, y_pairs, y_counts) = self.x_keys, self.y_keys
        needed = [True] * len(y_pairs) if bijective else np.bincount(y_ids, weights=required, minlength=len(y_pairs))
        xs: dict[int, dict[int, int]] = defaultdict(dict)
        ys: dict[int, dict[int, tuple[int, bool]]] = defaultdict(dict)
        for (g, m), count in zip(x_pairs, x_counts.tolist()):
            xs[g][m] = count
        for (g, m), count, need in zip(y_pairs, y_counts.tolist(), needed):
            ys[g][m] = count, bool(need)
        for g, masks in xs.items():
            if g not in ys or any(all(ym & ~xm for ym in ys[g]) for xm in masks):
                return False
        for g, masks in ys.items():
            x_masks = xs.get(g, {})
            if any(need and all(ym & ~xm for xm in x_masks) for ym, (_, need) in masks.items()):
                return False
            if bijective and len(masks) == 1 and len(x_masks) == 1:
                (y_count, _), x_count = *masks.values(), *x_masks.values()
                if y_count != x_count:
                    return False
        return True


class Problem:
    """The constraints of one or more MDP pairs on shared maps ``(phi, psi)`` (Γ of a set of pairs)."""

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

    # -- psi ---------------------------------------------------------------------------------
    def psi_maps(self) -> Iterator[tuple[tuple[int, ...], _Compat]]:
        """Every ``psi`` meeting eq. 2 on actions with each state keeping a candidate, with its
        compatibility (eq. 1 as state signatures)."""
        if not self.feasible:
            return
        psi = [0] * self.ax
        req_a = self.req_actions.tolist()
        eq_pairs = [k for k, eq in enumerate(self.equal) if eq]
        ne_pairs = [k for k, eq in enumerate(self.equal) if not eq]
        # isomorphism invariants, used where eq. 1 is an equality: per action, the in-degree and
        # self-loop of every state along optimal edges, and the sorted in-degrees (a profile)
        inv_x = {k: _edge_invariants(self.ox[k], self.px_arr[k]) for k in eq_pairs}
        inv_y = {k: _edge_invariants(self.oy[k], self.py_arr[k]) for k in eq_pairs}

        def components(o, inv, b):  # per state: O, self-loop and in-degree along b, one column per pair
            return [o[k][:, b] + 2 * inv[k][1][:, b] + 4 * inv[k][0][:, b] for k in eq_pairs]

        comp_x = [components(self.ox, inv_x, a) for a in range(self.ax)]
        comp_y = [components(self.oy, inv_y, b) for b in range(self.ay)]

        # the masks as int64, or as Python ints where they need more than 63 bits
        mask_type = np.int64 if len(self.ox) * self.ax <= 63 else object

        @cache
        def mask_bits(side: int, a: int, b: int) -> np.ndarray:  # per state of a side: the bits (k, a) where O[k][:, b]
            o = self.oy if side else self.ox
            return sum(o[k][:, b].astype(mask_type) * (1 << (k * self.ax + a)) for k in ne_pairs)

        def extend(a, x_sig, x_mask, y_sig, y_mask, covered):
            if sum(req_a) - len(covered) > self.ax - a:
                return
            if a == self.ax:
                if eq_pairs and self.refinement:
                    x_sig, y_sig = self._refined(tuple(psi), eq_pairs, x_sig, y_sig)
                yield tuple(psi), _Compat(x_sig, x_mask, y_sig, y_mask)
                return
            nx_mask = x_mask | mask_bits(0, a, a) if ne_pairs else x_mask
            x_cols = [x_sig, *comp_x[a], *_word_codes(self.ox, self.px_arr, eq_pairs, list(range(a + 1)))]
            for ay in range(self.ay):
                if self.bijective and ay in psi[:a]:
                    continue
                if any(not np.array_equal(inv_x[k][2][:, a], inv_y[k][2][:, ay]) for k in eq_pairs):
                    continue
                ny_mask = y_mask | mask_bits(1, a, ay) if ne_pairs else y_mask
                y_cols = [y_sig, *comp_y[ay], *_word_codes(self.oy, self.py_arr, eq_pairs, [*psi[:a], ay])]
                nx_sig, ny_sig = _joint_ids(x_cols, y_cols)
                if not _Compat(nx_sig, nx_mask, ny_sig, ny_mask).feasible(self.req_states, self.bijective):
                    continue
                psi[a] = ay
                yield _Descend(
                    extend(a + 1, nx_sig, nx_mask, ny_sig, ny_mask, covered | {ay} if req_a[ay] else covered)
                )

        zero_x, zero_y = np.zeros(self.nx, dtype=np.int64), np.zeros(self.ny, dtype=np.int64)
        root = extend(0, zero_x, np.zeros(self.nx, mask_type), zero_y, np.zeros(self.ny, mask_type), frozenset())
        with Progress(f"searching psi over {self.ax:,} actions", unit="choice") as progress:
            yield from _depth_first(root, progress)

    def _refined(self, psi, pairs, x_sig, y_sig) -> tuple[np.ndarray, np.ndarray]:
        """The signatures refined to the stable colouring of both graphs of optimal edges, ``M_y``'s
        actions read through ``psi`` (:mod:`alignability.refinement`; sound where eq. 1 is an equality)."""
        cols = list(psi)
        ok = [np.concatenate([self.ox[k], self.oy[k][:, cols]]) for k in pairs]
        nxt = [np.concatenate([self.px_arr[k], self.py_arr[k][:, cols] + self.nx]) for k in pairs]
        colours = refine(np.concatenate([x_sig, y_sig]), ok, nxt)
        return colours[: self.nx], colours[self.nx :]

    # -- phi ---------------------------------------------------------------------------------
    def _forced(self, psi: tuple[int, ...]) -> list[list[tuple[int, int, int]]]:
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

    def phi_maps(
        self, psi: tuple[int, ...], compat: _Compat, free: frozenset[int] = frozenset()
    ) -> Iterator[list[int]]:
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
                    for leaf in self._leaves(domains, [s for s in self.order if s not in free]):
                        yield [-1 if s in free else d[0] for s, d in enumerate(leaf.lists)]
                return
        nx = self.nx
        ok, pool = compat.ok, compat.pool
        forced = self._forced(psi)
        # preds[k][(t', a_x)]: y-states t with O_y(t, psi a) and P_y(t, psi a) = t'
        preds: list[dict[tuple[int, int], list[int]]] = [defaultdict(list) for _ in self.py]
        for t in range(self.ny):
            for k, a, nxt in forced[t]:
                preds[k][(nxt, a)].append(t)
        phi = [-1] * nx
        used = [0] * self.ny
        trail: list[int] = []
        state = {"covered": 0}
        is_req, bij, px = self.is_req, self.bijective, self.px

        def assign(s0: int, t0: int) -> bool:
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
                    state["covered"] += 1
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

        def undo(mark: int) -> None:
            while len(trail) > mark:
                s = trail.pop()
                t = phi[s]
                phi[s] = -1
                used[t] -= 1
                if used[t] == 0 and is_req[t]:
                    state["covered"] -= 1

        def candidates(s: int) -> list[int]:
            base = None
            checks = []
            for k, a, nxt in self.out_x[s]:
                target = phi[nxt]
                if target < 0:
                    continue
                if self.equal[k]:
                    base = [t for t in preds[k].get((target, a), ()) if ok(s, t)]
                checks.append((k, psi[a], target))
            ts = pool(s) if base is None else base
            oyl, py = self.oyl, self.py
            return [
                t
                for t in ts
                if not (bij and used[t]) and all(not oyl[k][t][ay] or py[k][t][ay] == tg for k, ay, tg in checks)
            ]

        order = [s for s in self.order if s not in free]
        n_core = len(order)
        check_cover = not free

        def ok_cover() -> bool:
            return self.n_req - state["covered"] <= nx - len(trail)

        # iterative DFS: frames of (index in order, candidate list, next position, trail mark)
        frames: list[list] = []
        pos = 0

        def next_unassigned(i: int) -> int:
            while i < n_core and phi[order[i]] >= 0:
                i += 1
            return i

        i = next_unassigned(pos)
        if i == n_core:
            if not check_cover or state["covered"] == self.n_req:
                yield list(phi)
            return
        frames.append([i, candidates(order[i]), 0, len(trail)])
        while frames:
            frame = frames[-1]
            i, cands, j, mark = frame
            undo(mark)
            if j >= len(cands):
                frames.pop()
                continue
            frame[2] = j + 1
            if not assign(order[i], cands[j]) or not ok_cover():
                continue
            nxt = next_unassigned(i + 1)
            if nxt == n_core:
                if not check_cover or state["covered"] == self.n_req:
                    yield list(phi)
                continue
            frames.append([nxt, candidates(order[nxt]), 0, len(trail)])
        undo(0)

    def relation(self, psi: tuple[int, ...], compat: _Compat) -> Relation | None:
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

    def _leaves(self, domains: Domains, order: list[int]) -> Iterator[Domains]:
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
            forced = self._forced(psi) if classes else []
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
                for leaf in self._leaves(domains, searched):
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


def _key_table(sig: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]], np.ndarray]:
    """Ids ``0..c-1`` of the states' (signature, mask), equal exactly where both are; each id's pair and its number
    of states. By a dict on a few hundred states or fewer, where numpy's cost per call is more than the work."""
    if len(sig) < 512:
        table: dict[tuple[int, int], int] = {}
        ids = [table.setdefault(key, len(table)) for key in zip(sig.tolist(), mask.tolist())]
        return np.array(ids, dtype=np.int64), list(table), np.bincount(ids, minlength=len(table))
    masks, mask_ids = np.unique(mask, return_inverse=True)
    _, first, ids, counts = np.unique(
        sig * len(masks) + mask_ids.reshape(-1), return_index=True, return_inverse=True, return_counts=True
    )
    return ids.reshape(-1), [(int(sig[i]), int(mask[i])) for i in first.tolist()], counts


def _edge_invariants(o: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per (state, action): in-degree along optimal edges of that action, optimal self-loop; per
    action: the sorted in-degrees. All are preserved by a permutation where ``O_y o r = O_x``."""
    n, na = o.shape
    indeg = np.zeros((n, na), dtype=np.int64)
    for a in range(na):
        np.add.at(indeg[:, a], p[o[:, a], a], 1)
    loop = o & (p == np.arange(n)[:, None])
    return indeg, loop, np.sort(indeg, axis=0)


def _word(ok: np.ndarray, nxt: np.ndarray, first: int, second: int) -> tuple[np.ndarray, np.ndarray]:
    """Where ``first`` then ``second`` runs along optimal edges, and where it ends."""
    mid = nxt[:, first]
    return ok[:, first] & ok[mid, second], nxt[mid, second]


def _word_codes(o: list[np.ndarray], p: Sequence, pairs: list[int], actions: list[int]) -> list[np.ndarray]:
    """Per state, invariants of two-step words through the last action ``b = actions[-1]`` and each
    earlier ``c``: does ``c b`` (``b c``) lead back along optimal edges, do ``b c`` and ``c b`` meet.
    Preserved by a permutation where ``O_y o r = O_x`` (``actions`` given in the images' order)."""
    b = actions[-1]
    codes = []
    for k in pairs:
        ok, nxt = o[k], p[k]
        here = np.arange(ok.shape[0])

        code = np.zeros(ok.shape[0], dtype=np.int64)
        for i, c in enumerate(actions):
            ok_cb, end_cb = _word(ok, nxt, c, b)
            ok_bc, end_bc = _word(ok, nxt, b, c)
            code |= (ok_cb & (end_cb == here)).astype(np.int64) << (3 * i)
            code |= (ok_bc & (end_bc == here)).astype(np.int64) << (3 * i + 1)
            code |= (ok_cb & ok_bc & (end_cb == end_bc)).astype(np.int64) << (3 * i + 2)
        codes.append(code)
    return codes


def _joint_ids(x_cols: list[np.ndarray], y_cols: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Ids of the rows of ``x_cols`` and ``y_cols`` (one column per invariant), equal exactly where
    the rows are equal, on both sides alike."""
    n = len(x_cols[0])
    ids = row_ids([np.concatenate([x, y]) for x, y in zip(x_cols, y_cols)])
    return ids[:n], ids[n:]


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
