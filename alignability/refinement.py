"""Colour refinement (1-dimensional Weisfeiler-Leman) of MDP states along optimal edges, on numpy arrays.

Where eq. 1 is an equality (a permutation with ``|O_x| = |O_y|``), a permutation ``(phi, psi)`` is an
isomorphism of the graphs of optimal edges labelled by action (``a`` in ``M_x``, ``psi(a)`` in
``M_y``), so ``phi`` preserves the stable colouring computed jointly on both graphs: a state may only map
to a state of its own colour. The search uses the colours as state signatures; where every colour holds
one state of each side, they leave one candidate map to check. Signatures are combined by 64-bit
hashing; a collision can only merge colours (a coarser colouring, still preserved by ``phi``), so the
search's answers never depend on the hash.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_MASK = np.uint64(0xFFFFFFFFFFFFFFFF)


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser: a bijection of uint64 that scatters nearby inputs."""
    with np.errstate(over="ignore"):
        x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return x ^ (x >> np.uint64(31))


def _relabel(old: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Colour ids ``0..k-1`` of the pairs ``(old, h)``: a refinement of ``old`` by construction."""
    order = np.lexsort((h, old))
    o, hh = old[order], h[order]
    new = np.empty(len(old), dtype=np.int64)
    new[order] = np.cumsum(np.concatenate(([False], (o[1:] != o[:-1]) | (hh[1:] != hh[:-1]))))
    return new


def refine(colours: np.ndarray, ok: Sequence[np.ndarray], nxt: Sequence[np.ndarray]) -> np.ndarray:
    """The stable refinement of ``colours`` (one int per node) along the labelled edges
    ``v -> nxt[k][v, a]`` where ``ok[k][v, a]``: a node's new colour is its colour, its successor's
    colour along each label, and the multiset of (label, colour) of its predecessors.

    Give the two MDPs as one graph (``M_y``'s nodes after ``M_x``'s, its labels permuted by ``psi``) so
    that equal colours on both sides mean the same thing.
    """
    n = len(colours)
    edges = [(k, a) for k in range(len(ok)) for a in range(ok[k].shape[1])]
    colours = _relabel(np.asarray(colours, dtype=np.int64), np.zeros(n, dtype=np.uint64))
    count = int(colours.max()) + 1 if n else 0
    while True:
        c = colours.astype(np.uint64)
        h = _mix(c)
        for i, (k, a) in enumerate(edges):
            on = ok[k][:, a]
            tag = np.uint64(2 * i + 1) << np.uint64(48)
            with np.errstate(over="ignore"):
                out = np.where(on, _mix(c[nxt[k][:, a]] + tag + np.uint64(1)), np.uint64(0))
                h = _mix(h + out * np.uint64(2 * i + 3))
                into = np.zeros(n, dtype=np.uint64)
                np.add.at(into, nxt[k][on, a], _mix(c[on] + (tag << np.uint64(1))))
                h = _mix(h ^ into)
        colours = _relabel(colours, h)
        new_count = int(colours.max()) + 1 if n else 0
        if new_count == count:
            return colours
        count = new_count
