"""How the baselines that need correspondences pair unpaired, unaligned demonstrations.

Within each alignment task, self and expert episodes are paired at random (:func:`episode_pairs`);
inside an episode pair, states are matched either by time step (:func:`time_pairs`: the time-alignment
assumption CCA and IF's first round make) or by dynamic time warping (:func:`dtw_pairs`, Mueller 2007;
IF runs it in its learned feature space, IfO in the state space).
"""

from __future__ import annotations

import numpy as np
from dtaidistance import dtw_ndim

from gama.baselines.common import AlignmentData

__all__ = ["episode_pairs", "time_pairs", "dtw_pairs"]


def episode_pairs(data: AlignmentData, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """(self trajectory, expert trajectory) pairs: within each task, each episode of the larger side gets one
    of the other side's episodes, drawn as a random permutation (cycled when the sides differ in size)."""
    out = []
    for xs, ys in data.tasks.values():
        n = max(len(xs), len(ys))
        ix = np.resize(rng.permutation(len(xs)), n)
        iy = np.resize(rng.permutation(len(ys)), n)
        out.extend((xs[i], ys[j]) for i, j in zip(ix, iy))
    return out


def time_pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs matching step t of ``a`` with step t of ``b`` (the shorter length)."""
    t = np.arange(min(len(a), len(b)))
    return t, t


def dtw_pairs(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs on the DTW warping path between sequences ``a`` (n, d) and ``b`` (m, d), Euclidean cost."""
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(f"dtw_pairs needs two (length, d) sequences with the same d, got {a.shape} and {b.shape}")
    path = dtw_ndim.warping_path(np.ascontiguousarray(a, dtype=np.float64), np.ascontiguousarray(b, dtype=np.float64))
    ia, ib = np.asarray(path, dtype=np.int64).T
    return ia, ib
