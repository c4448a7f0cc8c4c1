"""Which state of ``M_y`` each state of ``M_x`` may map to, for the reduction search (:mod:`alignability.search`).

Eq. 1 of Definition 1 (``O_y(phi s, psi a) = 1 => O_x(s, a) = 1``), once ``psi`` is chosen, is a condition on
each pair ``(s_x, s_y)`` alone: the optimal pairs of ``s_y``, read through ``psi`` (a bit mask), must be optimal
at ``s_x``. Where eq. 1 is an equality (permutations with ``|O_x| = |O_y|``), ``phi`` is an isomorphism of the
graphs of optimal edges, so states may only meet where their isomorphism invariants (in-degrees, self-loops,
two-step words) agree: those are the *signatures*. :class:`Compat` holds both and answers the searches'
questions on them; the functions below compute the invariants.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from functools import cached_property

import numpy as np

from .consistency import row_ids

__all__ = ["Compat", "edge_invariants", "word_codes", "joint_ids"]


class Compat:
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


def edge_invariants(o: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def word_codes(o: list[np.ndarray], p: Sequence, pairs: list[int], actions: list[int]) -> list[np.ndarray]:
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


def joint_ids(x_cols: list[np.ndarray], y_cols: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Ids of the rows of ``x_cols`` and ``y_cols`` (one column per invariant), equal exactly where
    the rows are equal, on both sides alike."""
    n = len(x_cols[0])
    ids = row_ids([np.concatenate([x, y]) for x, y in zip(x_cols, y_cols)])
    return ids[:n], ids[n:]
