"""Canonical correlation analysis (Hotelling 1936) as a state-map baseline.

CCA needs paired samples; with unpaired, unaligned demonstrations the only pairing available without
learning is the time step, so states at the same step of randomly paired same-task episodes are
paired (:func:`gama.baselines.pairing.time_pairs`). Each domain is z-scored, scikit-learn's CCA finds
the projections ``z = W_x^T x``, ``z = W_y^T y`` onto ``min(dim_x, dim_y)`` maximally correlated
components, and the state map is ``y = (W_y^T)^+ W_x^T x`` with ``+`` the Moore-Penrose pseudo-inverse
(paper, appendix "Baseline Implementation Details").
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.cross_decomposition import CCA

from gama.baselines.common import FunctionStateMap, Standardizer, alignment_data
from gama.baselines.pairing import episode_pairs, time_pairs

__all__ = ["fit"]


def fit(task_set: Any, rng: np.random.Generator, *, max_iter: int = 2000) -> FunctionStateMap:
    """Fit the CCA state map on time-step pairs of ``task_set``'s alignment demonstrations."""
    data = alignment_data(task_set)
    xs, ys = [], []
    for a, b in episode_pairs(data, rng):
        ia, ib = time_pairs(a, b)
        xs.append(a[ia])
        ys.append(b[ib])
    x, y = np.concatenate(xs), np.concatenate(ys)
    scale_x, scale_y = Standardizer.fit(x), Standardizer.fit(y)
    n_components = min(x.shape[1], y.shape[1])
    cca = CCA(n_components=n_components, scale=False, max_iter=max_iter).fit(scale_x(x), scale_y(y))
    # Canonical variates scaled to unit variance on both sides (scikit-learn's rotations leave the scale free),
    # so a correlation-1 pair of variates is equal; pinv maps expert variates back to z-scored states.
    to_scores = cca.x_rotations_ / (scale_x(x) @ cca.x_rotations_).std(axis=0)
    from_scores = np.linalg.pinv(cca.y_rotations_ / (scale_y(y) @ cca.y_rotations_).std(axis=0))

    def state_map(obs: np.ndarray) -> np.ndarray:
        return scale_y.inverse(scale_x(obs) @ to_scores @ from_scores)

    return FunctionStateMap(data, state_map, "CCA")
