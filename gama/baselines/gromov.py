"""A Gromov-Wasserstein baseline (not in the paper): couple the two domains' states by comparing their
internal distance structures, then read a state map off the coupling.

Equal numbers of states are drawn from each domain, spread evenly over the alignment tasks; the
intra-domain Euclidean distance matrices of the z-scored states (each matrix divided by its mean, so the
domains' scales need not agree; z-scoring keeps velocities from drowning angles and commutes with the
permutations and sign flips of Table 1's ground truths) are matched by POT's exact solver (square loss, uniform
weights). By default the alignment task
set's one piece of pairing information, which task a state came from, enters as a fused term
(fused Gromov-Wasserstein, Vayer et al. 2019): moving mass between states of different tasks costs 1,
traded off against the structure term by ``alpha`` (``task_weight=0`` gives plain GW). The problem is
non-convex, so the lowest-cost coupling of ``restarts`` starts is kept (the independent coupling, then
random permutations). The coupling ``T`` gives each self state its barycentric projection
``sum_j T_ij y_j / sum_j T_ij``, and a distance-weighted k-nearest-neighbour regression on the z-scored
self states carries that to new states.

GW sees only distances, so it recovers a correspondence only up to the isometries of the state cloud:
a pendulum's swing-up states are (nearly) symmetric under (theta, velocity) -> (-theta, -velocity), and
plain GW lands on the true map or its mirror image. Task labels break the symmetry when the tasks do
(pendulum targets +-0.1 rad are each other's mirror images); with one task (pen-cart) they cannot.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import ot
from scipy.spatial.distance import cdist
from sklearn.neighbors import KNeighborsRegressor

from gama.baselines.common import AlignmentData, FunctionStateMap, Standardizer, alignment_data

__all__ = ["fit", "coupling"]


def coupling(
    x: np.ndarray,
    y: np.ndarray,
    rng: np.random.Generator,
    restarts: int = 4,
    labels: tuple[np.ndarray, np.ndarray] | None = None,
    task_weight: float = 0.5,
) -> np.ndarray:
    """The lowest-cost (fused) GW coupling (n, m) of point clouds ``x`` (n, d_x) and ``y`` (m, d_y) found from
    ``restarts`` starts (the first the independent coupling; random permutations after, when n == m).
    ``labels``: task labels of the points of ``x`` and of ``y``; mass between different labels then costs
    ``task_weight`` (POT's ``1 - alpha``) against ``1 - task_weight`` for the GW term."""
    c_x, c_y = cdist(x, x), cdist(y, y)
    c_x, c_y = c_x / c_x.mean(), c_y / c_y.mean()
    p, q = ot.unif(len(x)), ot.unif(len(y))
    fused = labels is not None and task_weight > 0
    if fused:
        mismatch = (labels[0][:, None] != labels[1][None, :]).astype(np.float64)
    best, best_cost = None, np.inf
    for start in range(restarts if len(x) == len(y) else 1):
        if start > 0:
            g0 = np.eye(len(x))[rng.permutation(len(x))] / len(x)
        elif fused:  # independent within each task, nothing across tasks
            g0 = (1.0 - mismatch) * np.outer(p, q)
            g0 /= g0.sum(axis=1, keepdims=True) / p[:, None]
        else:
            g0 = np.outer(p, q)
        if fused:
            plan, log = ot.gromov.fused_gromov_wasserstein(
                mismatch, c_x, c_y, p, q, "square_loss", alpha=1 - task_weight, G0=g0, log=True
            )
            cost = log["fgw_dist"]
        else:
            plan, log = ot.gromov.gromov_wasserstein(c_x, c_y, p, q, "square_loss", G0=g0, log=True)
            cost = log["gw_dist"]
        if cost < best_cost:
            best, best_cost = plan, cost
    return best


def _sample(data: AlignmentData, side: int, per_task: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``per_task`` states of each alignment task from one side (0 self, 1 expert), and their task indices."""
    out = []
    for trajectories in data.tasks.values():
        states = np.concatenate(trajectories[side])
        out.append(states[rng.choice(len(states), size=per_task, replace=len(states) < per_task)])
    return np.concatenate(out), np.repeat(np.arange(len(out)), per_task)


def fit(
    task_set: Any,
    rng: np.random.Generator,
    *,
    n_points: int = 400,
    restarts: int = 4,
    task_weight: float = 0.5,
    n_neighbors: int = 5,
) -> FunctionStateMap:
    """Fit the (task-fused) GW state map on ``n_points`` states a side."""
    data = alignment_data(task_set)
    per_task = max(1, n_points // len(data.tasks))
    (x, task_x), (y, task_y) = _sample(data, 0, per_task, rng), _sample(data, 1, per_task, rng)
    scale_x, scale_y = Standardizer.fit(x), Standardizer.fit(y)
    plan = coupling(scale_x(x), scale_y(y), rng, restarts, labels=(task_x, task_y), task_weight=task_weight)
    projected = plan @ y / plan.sum(axis=1, keepdims=True)
    regression = KNeighborsRegressor(n_neighbors=min(n_neighbors, len(x)), weights="distance")
    regression.fit(scale_x(x), projected)
    return FunctionStateMap(data, lambda obs: regression.predict(scale_x(obs)), "GW")
