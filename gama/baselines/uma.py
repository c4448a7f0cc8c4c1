"""Unsupervised manifold alignment (Wang & Mahadevan 2009, "Manifold alignment without correspondence"),
as Ammar et al. (2015) use it for cross-domain transfer.

1. Subsample states (every ``stride``-th step of ``n_trajectories`` trajectories per domain; the paper
   used 20 for pendulum/cartpole, 50 for the reachers, stride 5) and z-score each domain.
2. Local geometry: for each state, the (k+1) x (k+1) distance matrix R of the state and its k nearest
   neighbours (k = 3). Cross-domain similarity ``W_ij = exp(-dist(R_xi, R_yj) / delta)`` with
   ``dist = min over the k! neighbour orders h of min(||R_yj^h - k1 R_xi||, ||R_xi - k2 R_yj^h||)``
   (k1, k2 the least-squares scales) and ``delta`` the median distance.
3. Joint Laplacian embedding: with ``Z = diag(X, Y)`` (features x points) and the joint graph
   ``Omega = [[W_x, mu W], [mu W^T, W_y]]`` (W_x, W_y heat-kernel k-NN graphs), the projections
   ``gamma = [alpha; beta]`` are the ``d = min(dim_x, dim_y)`` generalised eigenvectors of
   ``Z L Z^T gamma = lambda Z D Z^T gamma`` with the smallest eigenvalues.
4. State map ``y = (beta^T)^+ alpha^T x`` (Moore-Penrose pseudo-inverse, as the paper evaluates it).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import scipy.linalg
from sklearn.neighbors import NearestNeighbors

from gama.baselines.common import FunctionStateMap, Standardizer, alignment_data

__all__ = ["fit", "local_geometry", "geometry_distance"]


def local_geometry(points: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(R, neighbours): R[i] the (k+1) x (k+1) distance matrix of point i and its k nearest neighbours
    (point i first), neighbours[i] their indices (i first)."""
    if len(points) <= k:
        raise ValueError(f"UMA needs more than k={k} states per domain, got {len(points)}")
    _, neighbours = NearestNeighbors(n_neighbors=k + 1).fit(points).kneighbors(points)
    local = points[neighbours]  # (n, k+1, d)
    return np.linalg.norm(local[:, :, None] - local[:, None, :], axis=-1), neighbours


def geometry_distance(r_x: np.ndarray, r_y: np.ndarray) -> np.ndarray:
    """Wang & Mahadevan's dist(R_xi, R_yj) for all i, j: (n_x, n_y), minimised over neighbour orders."""
    k = r_x.shape[1] - 1
    flat_x = r_x.reshape(len(r_x), -1)
    norm_x, norm_y = (flat_x**2).sum(1)[:, None], (r_y.reshape(len(r_y), -1) ** 2).sum(1)[None, :]
    best = np.full((len(r_x), len(r_y)), np.inf)
    for order in itertools.permutations(range(1, k + 1)):
        h = [0, *order]
        inner = flat_x @ r_y[:, h][:, :, h].reshape(len(r_y), -1).T
        # ||A - c B||^2 at the best scale c = <A, B> / ||B||^2 is ||A||^2 - <A, B>^2 / ||B||^2.
        dist1 = norm_y - inner**2 / np.maximum(norm_x, 1e-12)
        dist2 = norm_x - inner**2 / np.maximum(norm_y, 1e-12)
        best = np.minimum(best, np.sqrt(np.maximum(np.minimum(dist1, dist2), 0.0)))
    return best


def _knn_graph(points: np.ndarray, neighbours: np.ndarray) -> np.ndarray:
    """Symmetric heat-kernel k-NN adjacency, bandwidth the median neighbour distance."""
    n = len(points)
    rows = np.repeat(np.arange(n), neighbours.shape[1] - 1)
    cols = neighbours[:, 1:].ravel()
    d2 = ((points[rows] - points[cols]) ** 2).sum(1)
    w = np.zeros((n, n))
    w[rows, cols] = np.exp(-d2 / max(np.median(d2), 1e-12))
    return np.maximum(w, w.T)


def _subsample(trajectories: list[np.ndarray], n_trajectories: int, stride: int, rng: np.random.Generator):
    chosen = rng.choice(len(trajectories), size=min(n_trajectories, len(trajectories)), replace=False)
    return np.concatenate([trajectories[i][::stride] for i in chosen])


def fit(
    task_set: Any,
    rng: np.random.Generator,
    *,
    n_trajectories: int = 20,
    stride: int = 5,
    k: int = 3,
    mu: float = 1.0,
) -> FunctionStateMap:
    """Fit UMA on ``n_trajectories`` trajectories per domain, spread over the alignment tasks."""
    data = alignment_data(task_set)
    per_task = max(1, n_trajectories // len(data.tasks))
    x = np.concatenate([_subsample(xs, per_task, stride, rng) for xs, _ in data.tasks.values()])
    y = np.concatenate([_subsample(ys, per_task, stride, rng) for _, ys in data.tasks.values()])
    scale_x, scale_y = Standardizer.fit(x), Standardizer.fit(y)
    x, y = scale_x(x), scale_y(y)
    (r_x, nb_x), (r_y, nb_y) = local_geometry(x, k), local_geometry(y, k)
    dist = geometry_distance(r_x, r_y)
    cross = np.exp(-dist / max(np.median(dist), 1e-12))
    omega = np.block([[_knn_graph(x, nb_x), mu * cross], [mu * cross.T, _knn_graph(y, nb_y)]])
    degree = np.diag(omega.sum(1))
    z = scipy.linalg.block_diag(x.T, y.T)  # (dim_x + dim_y, n_x + n_y)
    lhs = z @ (degree - omega) @ z.T
    rhs = z @ degree @ z.T
    rhs += 1e-9 * np.trace(rhs) * np.eye(len(rhs))
    d = min(x.shape[1], y.shape[1])
    _, vectors = scipy.linalg.eigh(lhs, rhs, subset_by_index=[0, d - 1])
    alpha, beta = vectors[: x.shape[1]], vectors[x.shape[1] :]
    to_embedding, from_embedding = alpha, np.linalg.pinv(beta)

    def state_map(obs: np.ndarray) -> np.ndarray:
        return scale_y.inverse(scale_x(obs) @ to_embedding @ from_embedding)

    return FunctionStateMap(data, state_map, "UMA")
