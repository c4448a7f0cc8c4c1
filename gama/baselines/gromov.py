"""A Gromov-Wasserstein baseline (not in the paper): couple the two domains' states by comparing their
internal distance structures, then read a state map off the coupling.

Equal numbers of states are drawn from each domain, spread evenly over the alignment tasks; the
intra-domain Euclidean distance matrices (each divided by its mean, so the domains' scales need not
agree) are matched by POT's exact Gromov-Wasserstein solver (square loss, uniform weights; the lowest
GW cost of ``restarts`` initialisations: the independent coupling, then random permutations, since the
problem is non-convex). The coupling ``T`` gives each self state its barycentric projection
``sum_j T_ij y_j / sum_j T_ij``, and a distance-weighted k-nearest-neighbour regression on the z-scored
self states carries that to new states.

GW sees only distances, so it can recover a correspondence only up to the isometries of the state
cloud: a symmetric cloud (a pendulum's (cos, sin, velocity) swing-up traces are close to symmetric under
(theta, velocity) -> (-theta, -velocity)) leaves the map determined only up to that symmetry.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import ot
from scipy.spatial.distance import cdist
from sklearn.neighbors import KNeighborsRegressor

from gama.baselines.common import AlignmentData, FunctionStateMap, Standardizer, alignment_data

__all__ = ["fit", "coupling"]


def coupling(x: np.ndarray, y: np.ndarray, rng: np.random.Generator, restarts: int = 4) -> np.ndarray:
    """The lowest-cost GW coupling (n, m) of point clouds ``x`` (n, d_x) and ``y`` (m, d_y) found from
    ``restarts`` starts (the first the independent coupling; random permutations after, when n == m)."""
    c_x, c_y = cdist(x, x), cdist(y, y)
    c_x, c_y = c_x / c_x.mean(), c_y / c_y.mean()
    p, q = ot.unif(len(x)), ot.unif(len(y))
    best, best_cost = None, np.inf
    for start in range(restarts if len(x) == len(y) else 1):
        g0 = np.outer(p, q) if start == 0 else np.eye(len(x))[rng.permutation(len(x))] / len(x)
        plan, log = ot.gromov.gromov_wasserstein(c_x, c_y, p, q, "square_loss", G0=g0, log=True)
        if log["gw_dist"] < best_cost:
            best, best_cost = plan, log["gw_dist"]
    return best


def _sample(data: AlignmentData, side: int, per_task: int, rng: np.random.Generator) -> np.ndarray:
    out = []
    for trajectories in data.tasks.values():
        states = np.concatenate(trajectories[side])
        out.append(states[rng.choice(len(states), size=per_task, replace=len(states) < per_task)])
    return np.concatenate(out)


def fit(
    task_set: Any, rng: np.random.Generator, *, n_points: int = 400, restarts: int = 4, n_neighbors: int = 5
) -> FunctionStateMap:
    """Fit the GW state map on ``n_points`` states a side (about 1 s at 400 points, 8 s at 1,000)."""
    data = alignment_data(task_set)
    per_task = max(1, n_points // len(data.tasks))
    x, y = _sample(data, 0, per_task, rng), _sample(data, 1, per_task, rng)
    plan = coupling(x, y, rng, restarts)
    projected = plan @ y / plan.sum(axis=1, keepdims=True)
    scale_x = Standardizer.fit(x)
    regression = KNeighborsRegressor(n_neighbors=min(n_neighbors, len(x)), weights="distance")
    regression.fit(scale_x(x), projected)
    return FunctionStateMap(data, lambda obs: regression.predict(scale_x(obs)), "GW")
