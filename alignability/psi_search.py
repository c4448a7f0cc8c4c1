"""The ``psi`` half of the reduction search (:mod:`alignability.search`): every action map ``psi`` that can
still be completed, each with its state compatibility (:class:`alignability.state_signatures.Compat`).

The search chooses ``psi`` first (few actions), action by action, keeping a compatibility matrix
``C[s_x, s_y]``: eq. 1 of Definition 1 for the actions chosen so far, and eq. 2 on actions (every action
optimal somewhere in ``M_y`` keeps a preimage). Where eq. 1 is an equality (permutations with
``|O_x| = |O_y|``), the signatures are isomorphism invariants, refined at the end to the stable colouring of
both graphs (:mod:`alignability.refinement`). The choices form a tree as deep as ``M_x`` has actions, walked on
an explicit stack.
"""

from __future__ import annotations

from collections.abc import Iterator
from functools import cache

import numpy as np

from .progress import Progress
from .refinement import refine
from .search_constraints import Constraints
from .state_signatures import Compat, edge_invariants, joint_ids, word_codes

__all__ = ["PsiSearch"]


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


class PsiSearch(Constraints):
    """The constraints with the search for ``psi`` (:meth:`psi_maps`)."""

    def psi_maps(self) -> Iterator[tuple[tuple[int, ...], Compat]]:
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
        inv_x = {k: edge_invariants(self.ox[k], self.px_arr[k]) for k in eq_pairs}
        inv_y = {k: edge_invariants(self.oy[k], self.py_arr[k]) for k in eq_pairs}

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
                yield tuple(psi), Compat(x_sig, x_mask, y_sig, y_mask)
                return
            nx_mask = x_mask | mask_bits(0, a, a) if ne_pairs else x_mask
            x_cols = [x_sig, *comp_x[a], *word_codes(self.ox, self.px_arr, eq_pairs, list(range(a + 1)))]
            for ay in range(self.ay):
                if self.bijective and ay in psi[:a]:
                    continue
                if any(not np.array_equal(inv_x[k][2][:, a], inv_y[k][2][:, ay]) for k in eq_pairs):
                    continue
                ny_mask = y_mask | mask_bits(1, a, ay) if ne_pairs else y_mask
                y_cols = [y_sig, *comp_y[ay], *word_codes(self.oy, self.py_arr, eq_pairs, [*psi[:a], ay])]
                nx_sig, ny_sig = joint_ids(x_cols, y_cols)
                if not Compat(nx_sig, nx_mask, ny_sig, ny_mask).feasible(self.req_states, self.bijective):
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
